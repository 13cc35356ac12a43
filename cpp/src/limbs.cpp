// The limb Jacobians' σ floor of Sec. IV-C (tasks.floor_limb_jacobians, WholeBodyControl._limbs),
// the fallback output (wbc._fallback, gravity.contact_gravity_compensation) and the memory layout.
#include <Eigen/Cholesky>
#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

#include "alma/wbc.hpp"

namespace alma {

MemoryLayout::MemoryLayout(int n_joints, int nv, int n_arm) {
  q_hold = add("q_hold", n_joints);
  tau_last = add("tau_last", n_joints);
  over_speed = add("over_speed", 1);
  spikes = add("abort_speed_spikes", 1);
  ticks = add("ticks", 1);
  obs_running = add("observer_running", 1);
  obs_t = add("observer_t", 1);
  obs_M = add("observer_M", n_arm * nv);
  obs_h = add("observer_h", nv);
  obs_u = add("observer_u", nv);
  obs_r = add("observer_r", n_arm);
  pay_started = add("payload_started", 1);
  pay_t = add("payload_t", 1);
  pay_mass = add("payload_mass", 1);
  pay_c = add("payload_c_G", 3);
  pay_N = add("payload_N", 9);
  pay_b = add("payload_b", 3);
  solver_errors = add("solver_errors", 1);
  relaxed_ticks = add("relaxed_ticks", 1);
  relaxed_task = add("relaxed_task", 1);
  relaxed_row = add("relaxed_row", 1);
  solver_hold_ticks = add("solver_hold_ticks", 1);
  arm_yield = add("arm_yield", 1);
  arm_yield_ticks = add("arm_yield_ticks", 1);
}

int MemoryLayout::add(const std::string& name, int n) {
  fields.push_back({name, size, n});
  size += n;
  return size - n;
}

// One limb block B (rows × n) of J: floored in place when σ_min(B) < σ (the common case, nothing
// to floor, is proven by a Cholesky factorisation of BᵀB − σ² I).
using Block6 = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6>;  // (no heap: limbs ≤ 6 × 6)

static void floor_limb(Limb& limb, const std::vector<int>& cols, double sigma) {
  const auto n = static_cast<Eigen::Index>(cols.size()), rows = limb.J.rows();
  if (n > 6 || rows > 6) throw std::invalid_argument("a limb block larger than 6 × 6");
  Block6 B(rows, n);
  for (Eigen::Index j = 0; j < n; ++j) B.col(j) = limb.J.col(cols[j]);
  if (rows >= n) {
    Block6 G = B.transpose() * B;
    G.diagonal().array() -= sigma * sigma;
    Eigen::LLT<Block6> llt(G);
    if (llt.info() == Eigen::Success) return;
  }
  Eigen::JacobiSVD<MatrixXd> svd(B, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const VectorXd& s = svd.singularValues();
  int low = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i) low += s[i] < sigma ? 1 : 0;
  if (!low) return;
  const VectorXd fl = s.cwiseMax(sigma);
  const MatrixXd& U = svd.matrixU();
  const MatrixXd& V = svd.matrixV();
  const MatrixXd Bf = U * fl.asDiagonal() * V.transpose();
  for (Eigen::Index j = 0; j < n; ++j) limb.J.col(cols[j]) = Bf.col(j);
  limb.P = U * (s.cwiseQuotient(fl)).asDiagonal() * U.transpose();
  limb.V.resize(low, n);
  limb.w.resize(low);
  int k = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s[i] < sigma) {
      limb.V.row(k) = V.col(i).transpose();
      limb.w[k] = 1.0 - s[i] / sigma;
      ++k;
    }
  limb.floored = true;
}

void WholeBodyCore::floor_limbs() {
  for (int i = 0; i < kLimbs; ++i) {
    Limb& limb = limbs_[i];
    if (i < kLegs) limb.J = t_.J_feet.middleRows(3 * i, 3);
    else limb.J = t_.J_G;
    limb.floored = false;
    if (cfg_.sigma_min > 0) floor_limb(limb, index_.limb_cols[i], cfg_.sigma_min);
  }
}

void WholeBodyCore::fallback_terms(bool have_terms, const std::string& message, double* mem, WbcOutput& out) {
  const int nj = index_.n_joints();
  VectorXd tau = VectorXd::Zero(nj);
  if (have_terms) {
    // g = Sᵀτ + J_cᵀλ: the base rows fix λ (minimum norm), the joint rows give τ
    const MatrixXd& J_c = t_.J_feet;
    const MatrixXd Jb_T = J_c.leftCols(6).transpose();
    const VectorXd lam = Jb_T.completeOrthogonalDecomposition().solve(VectorXd(t_.g.head(6)));
    const VectorXd tau_g = t_.g.tail(nj) - J_c.rightCols(nj).transpose() * lam;
    Eigen::Map<const VectorXd> q_hold(mem + layout_.q_hold, nj);
    tau = tau_g + kFallbackKp * (q_hold - t_.q.tail(nj)) - kFallbackKd * t_.u.tail(nj);
    for (int i = 0; i < nj; ++i)
      if (!std::isfinite(tau[i])) tau[i] = 0.0;
  }
  // the demand before the clamp, counted like the tick's (wbc._fallback)
  out.tau_demand = tau;
  int clamped = 0;
  for (int i = 0; i < nj; ++i) {
    clamped += std::abs(tau[i]) > tau_tol_[i] ? 1 : 0;
    tau[i] = std::min(std::max(tau[i], -tau_max_[i]), tau_max_[i]);
  }
  Eigen::Map<VectorXd>(mem + layout_.tau_last, nj) = tau;
  out.tau = tau;
  out.wrenches.setZero(3 * kLegs + 6);
  out.udot.setZero(index_.nv);
  out.status = kStatusFallback;
  out.message = message;
  out.solve_time_s = 0.0;
  out.task_errors.setZero(static_cast<Eigen::Index>(task_registry().size()));
  out.clamped = clamped;
  out.level_times.clear();
  out.paths.clear();
  out.t_terms = out.t_tasks = out.t_solve = 0.0;
}

}  // namespace alma
