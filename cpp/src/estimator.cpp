// The state estimator's tick (see estimator.hpp; the maths in alma/estimation/state_estimator.py,
// which this follows operation by operation so that both agree to rounding).
#include "alma/estimator.hpp"

#include <algorithm>
#include <cmath>

namespace alma {

namespace {

using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
using HMat = Eigen::Matrix<double, Eigen::Dynamic, kEstNe, Eigen::RowMajor, kEstMaxRows, kEstNe>;
using SMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kEstMaxRows,
                           kEstMaxRows>;
using PHtMat = Eigen::Matrix<double, kEstNe, Eigen::Dynamic, Eigen::ColMajor, kEstNe, kEstMaxRows>;
using RhsMat =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kEstMaxRows, kEstNe + 1>;
using YVec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kEstMaxRows, 1>;

// indices in x and δ
constexpr int kXp = 0, kXv = 3, kXR = 6, kXc = 15, kXba = 27, kXbg = 30;
constexpr int kEp = 0, kEv = 3, kEth = 6, kEc = 9, kEba = 21, kEbg = 24;

Matrix3d skew(const Vector3d& a) {
  Matrix3d K;
  K << 0.0, -a.z(), a.y(), a.z(), 0.0, -a.x(), -a.y(), a.x(), 0.0;
  return K;
}

// Exp(φ) = I + sin θ [u]× + (1 − cos θ) [u]×² (second order below 1e-8 rad)
Matrix3d exp_so3(const Vector3d& phi) {
  const double t2 = phi.dot(phi);
  const Matrix3d K = skew(phi);
  if (t2 < 1e-16) return Matrix3d::Identity() + K + 0.5 * (K * K);
  const double t = std::sqrt(t2);
  return Matrix3d::Identity() + (std::sin(t) / t) * K + ((1.0 - std::cos(t)) / t2) * (K * K);
}

// one Newton step of the polar decomposition: R (3I − RᵀR)/2
Matrix3d orthonormal(const Matrix3d& R) {
  return R * (1.5 * Matrix3d::Identity() - 0.5 * (R.transpose() * R));
}

bool finite(const double* p, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(p[i])) return false;
  return true;
}

}  // namespace

void StateEstimatorCore::step(const double* mem_in, const EstimatorSample& u, double* mem_out) {
  const EstimatorLayout& L = layout_;
  const int n = n_joints_;
  x_ = Eigen::Map<const Vec33>(mem_in + L.x);
  P_ = Eigen::Map<const Mat27>(mem_in + L.P);
  book_ = Eigen::Map<const VectorXd>(mem_in + L.book, book_.size());
  double* b = book_.data();
  b[L.ticks] += 1.0;
  const bool imu_ok = finite(u.imu, 6);
  b[L.imu_rejected_now] = imu_ok ? 0.0 : 1.0;
  if (imu_ok)
    std::copy(u.imu, u.imu + 6, b + L.last_imu);
  else
    b[L.imu_rejected] += 1.0;
  double imu[6];
  std::copy(b + L.last_imu, b + L.last_imu + 6, imu);  // this sample, or the last finite one
  const bool enc_ok = finite(u.q_j, n) && finite(u.qd_j, n) && finite(u.foot_p, 3 * kLegs) &&
                      finite(u.foot_J, 9 * kLegs) && finite(u.foot_Jw, 9 * kLegs);
  b[L.encoder_rejected_now] = enc_ok ? 0.0 : 1.0;
  if (enc_ok) {
    std::copy(u.q_j, u.q_j + n, b + L.last_q);
    std::copy(u.qd_j, u.qd_j + n, b + L.last_qd);
  } else {
    b[L.encoder_rejected] += 1.0;
  }
  const Vec33 x0 = x_;
  const Mat27 P0 = P_;
  // the memory holds the estimate at the previous tick's time: predict over the interval this
  // IMU sample ends (not at the first tick), then update with this tick's kinematics
  double sink[kLegs];  // a stance contact point's sink rate: ṡ = (ground_sink_rate +
                       // ground_compliance f_z) exp(−τ/ground_settling_time), τ its stance time
  for (int i = 0; i < kLegs; ++i) {
    sink[i] = p_.ground_sink_rate + p_.ground_compliance * std::max(u.force_z[i], 0.0);
    if (p_.ground_settling_time > 0)
      sink[i] *= std::exp(-std::max(b[L.stance_time + i], 0.0) / p_.ground_settling_time);
  }
  if (b[L.ticks] != 1.0) predict(imu, sink);
  for (int i = 0; i < kLegs; ++i) b[L.slipped_now + i] = 0.0;
  b[L.nis] = b[L.rows] = 0.0;
  if (enc_ok) {
    contacts_and_update(imu, u, sink);
  } else {
    for (int i = 0; i < kLegs; ++i)
      if (b[L.stance_time + i] >= 0) b[L.stance_time + i] += p_.dt;
  }
  bound_unobservable();
  if (!(x_.allFinite() && P_.allFinite())) {
    x_ = x0;  // keep the last finite state
    P_ = P0;
    if (b[L.diverged] == 0.0) b[L.diverged] = kDivergedNonFinite;
  }
  check_divergence();
  Eigen::Map<Vec33>(mem_out + L.x) = x_;
  Eigen::Map<Mat27>(mem_out + L.P) = P_;
  Eigen::Map<VectorXd>(mem_out + L.book, book_.size()) = book_;
}

void StateEstimatorCore::predict(const double* imu, const double* sink) {
  const double dt = p_.dt;
  const Matrix3d R = Eigen::Map<const RowMat3>(x_.data() + kXR);
  const Vector3d f = Vector3d(imu[0], imu[1], imu[2]) - x_.segment<3>(kXba);
  const Vector3d w = Vector3d(imu[3], imu[4], imu[5]) - x_.segment<3>(kXbg);
  const Vector3d Rf = R * f;
  const Vector3d a = Rf + p_.g;
  x_.segment<3>(kXp) += x_.segment<3>(kXv) * dt + 0.5 * a * dt * dt;
  x_.segment<3>(kXv) += a * dt;
  const Matrix3d Rn = orthonormal(R * exp_so3(w * dt));
  Eigen::Map<RowMat3>(x_.data() + kXR) = Rn;
  // F = I + E, E non-zero in the rows of δp, δv, δθ: F P Fᵀ = P + EP + (EP)ᵀ + EPEᵀ (the
  // reference's E takes the attitude after the step)
  Eigen::Matrix<double, 9, kEstNe, Eigen::RowMajor> E;
  E.setZero();
  const Matrix3d S = skew(Rf);
  E.block<3, 3>(0, kEv) = dt * Matrix3d::Identity();
  E.block<3, 3>(0, kEth) = -0.5 * dt * dt * S;
  E.block<3, 3>(0, kEba) = -0.5 * dt * dt * Rn;
  E.block<3, 3>(3, kEth) = -dt * S;
  E.block<3, 3>(3, kEba) = -dt * Rn;
  E.block<3, 3>(6, kEbg) = -dt * Rn;
  const Eigen::Matrix<double, 9, kEstNe, Eigen::RowMajor> EP = E * P_;
  P_.topRows<9>() += EP;
  P_.leftCols<9>() += EP.transpose();
  P_.topLeftCorner<9, 9>() += EP * E.transpose();
  Vec27 q = p_.q_diag;
  const double* st = book_.data() + layout_.stance_time;
  for (int i = 0; i < kLegs; ++i) {
    if (st[i] < 0) continue;
    q.segment<3>(kEc + 3 * i).setConstant(p_.q_foot);
    x_[kXc + 3 * i + 2] -= sink[i] * dt;
  }
  P_.diagonal() += q;
}

void StateEstimatorCore::trust(const EstimatorSample& u, std::array<double, kLegs>& tr) {
  bool sched[kLegs], force[kLegs];
  int n_sched = 0;
  for (int i = 0; i < kLegs; ++i) {
    sched[i] = u.schedule[i] > 0.5;
    n_sched += sched[i] ? 1 : 0;
  }
  const double share = p_.stance_force_fraction * p_.robot_weight / std::max(1, n_sched);
  const double limit =
      p_.robot_weight > 0 ? std::min(p_.stance_force_threshold, share) : p_.stance_force_threshold;
  double* st = book_.data() + layout_.stance_time;
  for (int i = 0; i < kLegs; ++i) {
    force[i] = u.force_z[i] >= limit;
    const bool stance = sched[i] && force[i];
    if (!stance)
      st[i] = -1.0;
    else if (st[i] < 0)
      st[i] = 0.0;  // touchdown
    else
      st[i] += p_.dt;
    const double ramp =
        p_.trust_ramp_s > 0 ? std::clamp(st[i] / p_.trust_ramp_s, p_.uncertain_trust, 1.0) : 1.0;
    tr[i] = stance ? ramp : 0.0;
    if (sched[i] != force[i]) tr[i] = p_.uncertain_trust;
  }
}

void StateEstimatorCore::contacts_and_update(const double* imu, const EstimatorSample& u,
                                             const double* sink) {
  const EstimatorLayout& L = layout_;
  std::array<double, kLegs> tr;
  trust(u, tr);
  int feet[kLegs], nf = 0;
  for (int i = 0; i < kLegs; ++i)
    if (tr[i] > 0.0) feet[nf++] = i;
  if (nf == 0) return;
  double* b = book_.data();
  double* st = b + L.stance_time;
  const Matrix3d R = Eigen::Map<const RowMat3>(x_.data() + kXR);
  const Matrix3d RT = R.transpose();
  const Vector3d w = Vector3d(imu[3], imu[4], imu[5]) - x_.segment<3>(kXbg);
  const Vector3d up = R.row(2).transpose();  // Rᵀ e_z
  // the stance legs in S: Jacobians, sphere centres, contact points,
  // u_i = ω × s + J q̇ − r ω_f × up
  Matrix3d J[kLegs], RJ[kLegs];
  Vector3d s[kLegs], s_c[kLegs], ui[kLegs];
  for (int k = 0; k < nf; ++k) {
    const int i = feet[k];
    J[k] = R_BS_.transpose() * Eigen::Map<const RowMat3>(u.foot_J + 9 * i);
    s[k] = R_BS_.transpose() * (Eigen::Map<const Vector3d>(u.foot_p + 3 * i) - p_BS_);
    const double sink =
        p_.foot_stiffness > 0 ? std::max(u.force_z[i], 0.0) / p_.foot_stiffness : 0.0;
    s_c[k] = s[k] - (p_.radius + sink) * up;
    const Vector3d qd(u.qd_j[legs_[i][0]], u.qd_j[legs_[i][1]], u.qd_j[legs_[i][2]]);
    const Vector3d w_f =
        w + R_BS_.transpose() * (Eigen::Map<const RowMat3>(u.foot_Jw + 9 * i) * qd);
    ui[k] = w.cross(s[k]) + J[k] * qd + p_.radius * up.cross(w_f);
    RJ[k] = R * J[k];
  }
  int conf[kLegs], nc = 0;
  for (int k = 0; k < nf; ++k) {
    const double t = st[feet[k]];
    if (t >= 0 && t < p_.trust_ramp_s)
      anchor(feet[k], R, s_c[k], RJ[k]);  // touchdown, until the foot has settled
    else if (t >= 0)
      conf[nc++] = k;  // confirmed stance: the contact point too
  }
  const int nb = nf + nc, m = 3 * nb;
  HMat H = HMat::Zero(m, kEstNe);
  YVec y(m);
  Matrix3d blocks[2 * kLegs];
  int owner[2 * kLegs];
  const Vector3d v = x_.segment<3>(kXv), p = x_.segment<3>(kXp);
  for (int k = 0; k < nf; ++k) {
    const int i = feet[k];
    const Vector3d Rui = R * ui[k];
    H.block<3, 3>(3 * k, kEv).setIdentity();
    H.block<3, 3>(3 * k, kEth) = -skew(Rui);
    H.block<3, 3>(3 * k, kEbg) = R * skew(s[k]);
    Vector3d yv = -(v + Rui);  // the contact point's velocity: 0, or sinking
    yv.z() -= st[i] >= 0 ? sink[i] : 0.0;
    y.segment<3>(3 * k) = yv;
    blocks[k] = (p_.Rv + RJ[k] * RJ[k].transpose() * p_.sqd2) / tr[i];
    owner[k] = i;
  }
  for (int j = 0; j < nc; ++j) {
    const int k = conf[j], i = feet[k], r = nf + j;
    const Vector3d d = x_.segment<3>(kXc + 3 * i) - p;
    H.block<3, 3>(3 * r, kEp) = -RT;
    H.block<3, 3>(3 * r, kEth) = RT * skew(d);
    H.block<3, 3>(3 * r, kEc + 3 * i) = RT;
    y.segment<3>(3 * r) = s_c[k] - RT * d;
    blocks[r] = (p_.Rp + J[k] * J[k].transpose() * p_.sq2) / tr[i];
    owner[r] = i;
  }
  PHtMat PHt = P_ * H.transpose();
  SMat S = H * PHt;
  // slip: a stance foot with a 3-row block beyond the χ²(3) gate is left out and re-anchored;
  // gated at full trust (a foot that slipped stays out while its trust ramps up again)
  bool out[2 * kLegs], slipped[kLegs] = {false, false, false, false}, any_out = false;
  for (int r = 0; r < nb; ++r) {
    const int i = owner[r];
    const Matrix3d Sbb = S.block<3, 3>(3 * r, 3 * r);
    const Matrix3d gate_S = Sbb + blocks[r] * (st[i] >= 0 ? tr[i] : 1.0);
    S.block<3, 3>(3 * r, 3 * r) = Sbb + blocks[r];
    const Vector3d yb = y.segment<3>(3 * r);
    const double d2 = yb.dot(gate_S.partialPivLu().solve(yb));
    out[r] = d2 > p_.slip_gate;
    any_out = any_out || out[r];
    if (out[r] && st[i] >= 0) slipped[i] = true;
  }
  // every stance foot left out: no leg agrees with the prediction (beyond the gate too)
  int n_stance = 0, n_stance_out = 0;
  for (int k = 0; k < nf; ++k) {
    if (st[feet[k]] < 0) continue;
    ++n_stance;
    if (slipped[feet[k]]) ++n_stance_out;
  }
  const bool all_out = n_stance > 0 && n_stance_out == n_stance;
  int keep[2 * kLegs], nk = 0;
  for (int r = 0; r < nb; ++r)
    if (!(out[r] || slipped[owner[r]])) keep[nk++] = r;
  if (any_out) {  // compact the kept blocks (rows of H, y, PHt's columns, S)
    for (int a = 0; a < nk; ++a) {
      H.middleRows<3>(3 * a) = H.middleRows<3>(3 * keep[a]);
      y.segment<3>(3 * a) = y.segment<3>(3 * keep[a]);
      PHt.middleCols<3>(3 * a) = PHt.middleCols<3>(3 * keep[a]);
      for (int c = 0; c < nk; ++c)
        S.block<3, 3>(3 * a, 3 * c) = S.block<3, 3>(3 * keep[a], 3 * keep[c]);
    }
    H.conservativeResize(3 * nk, kEstNe);
    y.conservativeResize(3 * nk);
    PHt.conservativeResize(kEstNe, 3 * nk);
    S.conservativeResize(3 * nk, 3 * nk);
  }
  const int mk = 3 * nk;
  if (mk > 0) {
    Eigen::LLT<SMat> llt(S);                   // S = L Lᵀ
    if (llt.info() != Eigen::Success) return;  // not positive definite: keep the prediction
    RhsMat rhs(mk, kEstNe + 1);
    rhs.leftCols(kEstNe) = PHt.transpose();
    rhs.col(kEstNe) = y;
    const RhsMat sol = llt.solve(rhs);  // S⁻¹ [H P, y]
    const PHtMat K = sol.leftCols(kEstNe).transpose();
    const double nis = y.dot(sol.col(kEstNe));
    inject(K * y);
    P_ = P_ - K * PHt.transpose();
    P_ = 0.5 * (P_ + P_.transpose()).eval();
    b[L.nis] = nis;
    b[L.rows] = mk;
    const bool beyond = nis > p_.gate[static_cast<std::size_t>(mk - 1)] || all_out;
    b[L.gate_streak] = beyond ? b[L.gate_streak] + 1.0 : 0.0;
  } else if (all_out) {
    b[L.gate_streak] += 1.0;
  }
  int n_slipped = 0;
  const Matrix3d Rn = Eigen::Map<const RowMat3>(x_.data() + kXR);
  for (int k = 0; k < nf; ++k) {
    const int i = feet[k];
    if (!slipped[i]) continue;
    anchor(i, Rn, s_c[k], Rn * J[k]);
    b[L.slipped_now + i] = 1.0;
    st[i] = 0.0;  // the trust ramps up again
    ++n_slipped;
  }
  b[L.slips] += n_slipped;
}

// Re-anchors foot i's contact point at c_i = p + R s_c, its covariance from
// δc_i = δp − [R s_c]× δθ plus the kinematic noise.
void StateEstimatorCore::anchor(int i, const Matrix3d& R, const Vector3d& s_c, const Matrix3d& RJ) {
  const Vector3d Rs = R * s_c;
  x_.segment<3>(kXc + 3 * i) = x_.segment<3>(kXp) + Rs;
  Eigen::Matrix<double, 3, 9> G = Eigen::Matrix<double, 3, 9>::Zero();
  G.leftCols<3>().setIdentity();
  G.rightCols<3>() = -skew(Rs);
  const Eigen::Matrix<double, 3, kEstNe> row = G * P_.topRows<9>();
  const int ci = kEc + 3 * i;
  P_.middleRows<3>(ci) = row;
  P_.middleCols<3>(ci) = row.transpose();
  P_.block<3, 3>(ci, ci) = row.leftCols<9>() * G.transpose() + p_.Rp + RJ * RJ.transpose() * p_.sq2;
}

void StateEstimatorCore::inject(const Vec27& dx) {
  x_.segment<3>(kXp) += dx.segment<3>(kEp);
  x_.segment<3>(kXv) += dx.segment<3>(kEv);
  const Matrix3d R = Eigen::Map<const RowMat3>(x_.data() + kXR);
  Eigen::Map<RowMat3>(x_.data() + kXR) = orthonormal(exp_so3(dx.segment<3>(kEth)) * R);
  x_.segment<3 * kLegs>(kXc) += dx.segment<3 * kLegs>(kEc);
  x_.segment<3>(kXba) += dx.segment<3>(kEba);
  x_.segment<3>(kXbg) += dx.segment<3>(kEbg);
}

// Absolute x, y and yaw are unobservable: their σ capped by a congruence P ← D P D.
void StateEstimatorCore::bound_unobservable() {
  for (int axis = 0; axis < 2; ++axis) {
    const double var = P_(axis, axis);
    if (!(var > p_.max_xy_sigma * p_.max_xy_sigma)) continue;
    const double s = p_.max_xy_sigma / std::sqrt(var);
    int idx[1 + kLegs] = {axis, kEc + axis, kEc + 3 + axis, kEc + 6 + axis, kEc + 9 + axis};
    for (int k : idx) P_.row(k) *= s;
    for (int k : idx) P_.col(k) *= s;
  }
  const int k = kEth + 2;
  if (P_(k, k) > p_.max_yaw_sigma * p_.max_yaw_sigma) {
    const double s = p_.max_yaw_sigma / std::sqrt(P_(k, k));
    P_.row(k) *= s;
    P_.col(k) *= s;
  }
}

void StateEstimatorCore::check_divergence() {
  const EstimatorLayout& L = layout_;
  double* b = book_.data();
  if (b[L.diverged] != 0.0) return;
  const Vec27 d = P_.diagonal();
  const double vs2 = p_.divergence_velocity_sigma * p_.divergence_velocity_sigma;
  const double as2 = p_.divergence_attitude_sigma * p_.divergence_attitude_sigma;
  if (d.segment<3>(kEv).maxCoeff() > vs2 || std::max(d[kEth], d[kEth + 1]) > as2)
    b[L.diverged] = kDivergedCovariance;
  else if (b[L.gate_streak] >= p_.divergence_ticks)
    b[L.diverged] = kDivergedInnovation;
}

}  // namespace alma
