// The state estimator's memory layout, its initial memory and its outputs (mirrors
// alma/estimation/estimator_layout.py and StateEstimator.initial_memory / output).
#include <cmath>
#include <stdexcept>

#include "alma/estimator.hpp"

namespace alma {

EstimatorLayout::EstimatorLayout(int n_joints) {
  if (n_joints < 1) throw std::invalid_argument("estimator: n_joints must be >= 1");
  const int book_size = kLegs + 6 + 2 * n_joints + 10 + kLegs;
  fields = {{"x", 0, kEstNx},
            {"P", kEstNx, kEstNe * kEstNe},
            {"book", kEstNx + kEstNe * kEstNe, book_size}};
  x = 0;
  P = kEstNx;
  book = kEstNx + kEstNe * kEstNe;
  size = book + book_size;
  // book-keeping offsets are relative to the book (estimator_layout.BOOK)
  stance_time = add_book("stance_time", kLegs);
  last_imu = add_book("last_imu", 6);
  last_q = add_book("last_q_j", n_joints);
  last_qd = add_book("last_qd_j", n_joints);
  ticks = add_book("ticks", 1);
  imu_rejected = add_book("imu_rejected", 1);
  encoder_rejected = add_book("encoder_rejected", 1);
  slips = add_book("slips", 1);
  gate_streak = add_book("gate_streak", 1);
  diverged = add_book("diverged", 1);
  nis = add_book("nis", 1);
  rows = add_book("rows", 1);
  imu_rejected_now = add_book("imu_rejected_now", 1);
  encoder_rejected_now = add_book("encoder_rejected_now", 1);
  slipped_now = add_book("slipped_now", kLegs);
  if (book_fields.back().offset + kLegs != book_size)
    throw std::logic_error("estimator: book layout");
}

int EstimatorLayout::add_book(const std::string& name, int n) {
  const int at = book_fields.empty() ? 0 : book_fields.back().offset + book_fields.back().size;
  book_fields.push_back({name, at, n});
  return at;
}

const std::vector<std::string>& estimator_status_names() {
  static const std::vector<std::string> names = {"ticks",
                                                 "imu_rejected",
                                                 "encoder_rejected",
                                                 "imu_rejected_now",
                                                 "encoder_rejected_now",
                                                 "slips",
                                                 "feet_in_stance",
                                                 "gate_streak",
                                                 "nis",
                                                 "diverged"};
  return names;
}

StateEstimatorCore::StateEstimatorCore(const EstimatorParams& params, const Matrix3d& R_BS,
                                       const Vector3d& p_BS, const LegJoints& leg_joints,
                                       int n_joints)
    : p_(params),
      R_BS_(R_BS),
      p_BS_(p_BS),
      legs_(leg_joints),
      n_joints_(n_joints),
      layout_(n_joints) {
  if (!(p_.dt > 0 && std::isfinite(p_.dt)))
    throw std::invalid_argument("estimator: dt must be finite and > 0");
  if (p_.gate.size() != static_cast<std::size_t>(kEstMaxRows))
    throw std::invalid_argument("estimator: gate must have one χ² bound per row count 1..24");
  for (const auto& leg : legs_)
    for (int j : leg)
      if (j < 0 || j >= n_joints)
        throw std::invalid_argument("estimator: a leg joint index is out of range");
  book_.setZero(layout_.fields[2].size);
  x_.setZero();
  P_.setZero();
}

static Matrix3d rotation_of(const double* wxyz) {
  Eigen::Quaterniond quat(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
  quat.normalize();
  return quat.toRotationMatrix();
}

void StateEstimatorCore::initial_memory(const double* q0, const double* v0, double* mem) const {
  const EstimatorLayout& L = layout_;
  Eigen::Map<VectorXd>(mem, L.size).setZero();
  const Matrix3d R_WB = rotation_of(q0);
  const Matrix3d R_WS = R_WB * R_BS_;
  const Vector3d w_W(v0[0], v0[1], v0[2]);
  const Vector3d r_W = R_WB * p_BS_;
  double* x = mem + L.x;
  Eigen::Map<Vector3d>(x + 0) = Vector3d(q0[4], q0[5], q0[6]) + r_W;
  Eigen::Map<Vector3d>(x + 3) = Vector3d(v0[3], v0[4], v0[5]) + w_W.cross(r_W);
  Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(x + 6) = R_WS;
  Eigen::Map<Mat27>(mem + L.P).diagonal() = p_.p0_diag;
  double* b = mem + L.book;
  for (int i = 0; i < kLegs; ++i) b[L.stance_time + i] = -1.0;
  Eigen::Map<Vector3d>(b + L.last_imu) = -(R_WS.transpose() * p_.g);
  Eigen::Map<Vector3d>(b + L.last_imu + 3) = R_WS.transpose() * w_W;
  for (int k = 0; k < n_joints_; ++k) {
    b[L.last_q + k] = q0[7 + k];
    b[L.last_qd + k] = v0[6 + k];
  }
}

// wxyz of a rotation, w ≥ 0 (Drake's RotationMatrix::ToQuaternion up to rounding)
static Vector4d wxyz_of(const Matrix3d& R) {
  Eigen::Quaterniond quat(R);
  quat.normalize();
  Vector4d q(quat.w(), quat.x(), quat.y(), quat.z());
  return q[0] >= 0 ? q : Vector4d(-q);
}

void StateEstimatorCore::output(const double* mem, EstimatorOutput& out) const {
  const EstimatorLayout& L = layout_;
  const int n = n_joints_;
  out.q.resize(7 + n);
  out.v.resize(6 + n);
  out.covariance_diagonal.resize(kEstNe);
  out.status.resize(static_cast<Eigen::Index>(estimator_status_names().size()));
  const double* x = mem + L.x;
  const double* b = mem + L.book;
  const Matrix3d R_WS = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(x + 6);
  const Matrix3d R_WB = R_WS * R_BS_.transpose();
  const Vector3d r_W = R_WB * p_BS_;
  const Vector3d w_W =
      R_WS * (Eigen::Map<const Vector3d>(b + L.last_imu + 3) - Eigen::Map<const Vector3d>(x + 30));
  out.q.head<4>() = wxyz_of(R_WB);
  out.q.segment<3>(4) = Eigen::Map<const Vector3d>(x) - r_W;
  out.v.head<3>() = w_W;
  out.v.segment<3>(3) = Eigen::Map<const Vector3d>(x + 3) - w_W.cross(r_W);
  for (int k = 0; k < n; ++k) {
    out.q[7 + k] = b[L.last_q + k];
    out.v[6 + k] = b[L.last_qd + k];
  }
  out.covariance_diagonal = Eigen::Map<const Mat27>(mem + L.P).diagonal();
  int in_stance = 0;
  for (int i = 0; i < kLegs; ++i) in_stance += b[L.stance_time + i] >= 0 ? 1 : 0;
  const double status[] = {b[L.ticks],
                           b[L.imu_rejected],
                           b[L.encoder_rejected],
                           b[L.imu_rejected_now],
                           b[L.encoder_rejected_now],
                           b[L.slips],
                           static_cast<double>(in_stance),
                           b[L.gate_streak],
                           b[L.nis],
                           b[L.diverged]};
  for (Eigen::Index k = 0; k < out.status.size(); ++k) out.status[k] = status[k];
}

}  // namespace alma
