// WholeBodyControl.step (alma/control/wbc.py) as a pure step over the memory vector.
#include "alma/wbc.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "alma/payload.hpp"

namespace alma {

static double now_s() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
static std::string g3(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

WholeBodyCore::WholeBodyCore(const std::string& urdf_xml, const RobotIndex& index, const WbcConfig& cfg)
    : index_(index), cfg_(cfg), layout_(index.n_joints(), index.nv, static_cast<int>(index.limb_cols.at(kLegs).size())) {
  for (const auto& level : cfg_.levels)
    for (const auto& name : level)
      if (task_index(name) < 0) throw std::invalid_argument("controller.levels: unknown task '" + name + "'");
  for (const auto& cols : index_.limb_cols)
    if (cols.empty() || cols.size() > 6) throw std::invalid_argument("a limb must have 1 to 6 joints");
  model_.reset(new RobotModelPin(urdf_xml, index_));
  resize_terms(t_, index_.nq, index_.nv, kLegs);
  limbs_.resize(kLimbs);
  tau_max_ = index_.effort_limit;
  v_max_ = cfg_.joint_speed_limit_fraction * index_.velocity_limit;
  tau_tol_ = tau_max_ * (1 + 1e-6);
  tau_tol_.array() += 1e-6;
  tau_u_.setZero(index_.nv);
  // the arm's joints: their columns in u and their entries in τ
  for (int col : index_.limb_cols[kLegs])
    for (int k = 0; k < index_.n_joints(); ++k)
      if (index_.drake_v[k] == col) {
        arm_act_.push_back(index_.actuator[k]);
        arm_joints_.push_back(k);
      }
  cos_abort_tilt_ = std::cos(cfg_.abort_tilt);
  const PayloadConfig& pc = cfg_.payload;
  if (pc.enabled && !(pc.observer_gain > 0 && pc.time_constant_s > 0 && pc.max_mass_kg > 0 && pc.max_offset_m > 0 &&
                      pc.until_s >= 0))
    throw std::invalid_argument("controller.payload: parameters out of range");
}

void WholeBodyCore::initial_memory(double* mem) const {
  std::memset(mem, 0, sizeof(double) * static_cast<std::size_t>(layout_.size));
  Eigen::Map<VectorXd>(mem + layout_.q_hold, index_.n_joints()) = index_.q_nominal_joints;
}

bool WholeBodyCore::payload_wants_update(const double* mem, double now) const {
  if (!cfg_.payload.enabled) return false;
  double* m = const_cast<double*>(mem);  // (read only)
  PayloadState s{m + layout_.pay_started, m + layout_.pay_t, m + layout_.pay_mass, m + layout_.pay_c,
                 m + layout_.pay_N, m + layout_.pay_b};
  return alma::payload_wants_update(s, cfg_.payload, now);
}

void WholeBodyCore::carry_payload(const References& r, const double* tau_measured, double now, double* mem) {
  const MemoryLayout& L = layout_;
  PayloadState ps{mem + L.pay_started, mem + L.pay_t, mem + L.pay_mass, mem + L.pay_c, mem + L.pay_N, mem + L.pay_b};
  if (alma::payload_wants_update(ps, cfg_.payload, now)) {
    const int nj = index_.n_joints();
    const double* tau = tau_measured ? tau_measured : mem + L.tau_last;
    double sum = 0.0;
    for (int i = 0; i < nj; ++i) sum += tau[i];
    if (!std::isfinite(sum)) tau = mem + L.tau_last;
    const auto& arm = index_.limb_cols[kLegs];
    for (std::size_t i = 0; i < arm.size(); ++i) tau_u_[arm[i]] = tau[arm_act_[i]];
    ArmObserverState os{mem + L.obs_running, mem + L.obs_t, mem + L.obs_M, mem + L.obs_h, mem + L.obs_u, mem + L.obs_r};
    observer_update(os, arm, cfg_.payload.observer_gain, now, t_.M, t_.h, t_.u, tau_u_);
    const bool free = r.mode == 0 && !r.contact[kLegs];
    payload_update(ps, cfg_.payload, now, observer_force(os, arm, t_.J_G, 0.02), t_.R_WG, free);
  }
  if (*ps.mass > 0.0) add_payload_point_mass(t_, *ps.mass, Eigen::Map<const Vector3d>(ps.c_G));
}

// Rung a: why the top level's optimum is not exact (empty: it is), naming its worst row; the
// task's registry index and row in `task_row` (wbc.py's _priority_one_violation).
std::string WholeBodyCore::priority_one_violation(const LevelReport& rep, const LevelInput& task,
                                                  const LevelAssembly& level, std::pair<int, int>& task_row) const {
  const double tol = 1e-6;
  if (rep.status != LevelStatus::Optimal) return "";
  auto owner = [&](int row, bool eq) {
    task_row = level.row_owner(row, eq);
    return std::string(task_registry()[task_row.first]->name()) + "[" + std::to_string(task_row.second) + "]";
  };
  if (rep.eq_error.size()) {
    Eigen::Index i;
    const double e = rep.eq_error.cwiseAbs().maxCoeff(&i);
    if (e > tol * (1.0 + task.b->cwiseAbs().maxCoeff()))
      return "priority 1 relaxed: equality residual " + g3(e) + " at " + owner(static_cast<int>(i), true);
  }
  if (rep.slacks.size()) {
    const Eigen::ArrayXd rel = rep.slacks.array() / (1.0 + task.d->array().abs());
    if (rel.maxCoeff() > tol) {
      Eigen::Index i;
      const double w = rep.slacks.maxCoeff(&i);
      const long n = (rel > tol).count();
      return "priority 1 relaxed: inequality violation " + g3(w) + " at " + owner(static_cast<int>(i), false) + " (" +
             std::to_string(n) + " rows)";
    }
  }
  return "";
}

// Rung b: the arm yields next tick when an arm joint is on its speed or torque limit and the
// gripper task's residual exceeds arm_yield_residual (wbc_ladder.arm_yield_update).
void WholeBodyCore::arm_yield(const VectorXd& udot, const VectorXd& tau_demand, const VectorXd& errors, bool wrench_mode,
                              double* mem) const {
  static const int gripper_motion = task_index("gripper_motion");
  bool saturated = false;
  if (!wrench_mode && errors[gripper_motion] > cfg_.arm_yield_residual)
    for (int j : arm_joints_) {
      const double speed = std::abs(t_.u[6 + j] + udot[6 + j] / cfg_.rate_hz);
      if (speed >= v_max_[j] * (1.0 - 1e-3) || std::abs(tau_demand[j]) >= tau_max_[j] * (1.0 - 1e-3)) saturated = true;
    }
  mem[layout_.arm_yield] = saturated ? 1.0 : 0.0;
}

void WholeBodyCore::fallback(const VectorXd* q, const VectorXd* u, const std::string& message, const double* mem_in,
                             double* mem_out, WbcOutput& out) {
  const double t0 = now_s();
  if (mem_out != mem_in) std::memcpy(mem_out, mem_in, sizeof(double) * static_cast<std::size_t>(layout_.size));
  if (q && u) model_->update(*q, *u, t_);
  fallback_terms(q && u, message, mem_out, out);
  out.t_total = now_s() - t0;
}

// Rung c: the highest level's solver failed; the last command, held (and said so).
void WholeBodyCore::hold_last(const std::string& message, double* mem, WbcOutput& out) const {
  const int nj = index_.n_joints();
  mem[layout_.solver_hold_ticks] += 1.0;
  out.tau = Eigen::Map<const VectorXd>(mem + layout_.tau_last, nj);
  out.tau_demand = out.tau;
  out.wrenches.setZero(3 * kLegs + 6);
  out.udot.setZero(index_.nv);
  out.task_errors.setZero(static_cast<Eigen::Index>(task_registry().size()));
  out.status = kStatusSolverHold;
  out.message = "last command held: " + message;
  out.solve_time_s = 0.0;
  out.clamped = 0;
  out.level_times.clear();
  out.paths.clear();
  out.t_terms = out.t_tasks = out.t_solve = 0.0;
}

void WholeBodyCore::step(const VectorXd& q, const VectorXd& u, const double* refs, const double* tau_measured,
                         double now, bool now_given, const double* mem_in, double* mem, WbcOutput& out) {
  const double t0 = now_s();
  const MemoryLayout& L = layout_;
  if (mem != mem_in) std::memcpy(mem, mem_in, sizeof(double) * static_cast<std::size_t>(L.size));
  mem[L.ticks] += 1.0;
  auto finish = [&](bool have_terms, const std::string& msg) {
    fallback_terms(have_terms, msg, mem, out);
    out.t_total = now_s() - t0;
  };
  if (!std::isfinite(q.sum()) || !std::isfinite(u.sum())) return finish(false, "non-finite estimated state");
  model_->update(q, u, t_);
  const int nj = index_.n_joints();
  if (u.tail(nj).cwiseAbs().maxCoeff() > cfg_.abort_joint_speed) {  // (counted, not acted on: rung c)
    mem[L.over_speed] += 1.0;
  } else if (mem[L.over_speed] != 0.0) {
    mem[L.spikes] += mem[L.over_speed];
    mem[L.over_speed] = 0.0;
  }
  if (t_.R_WB(2, 2) < cos_abort_tilt_) return finish(true, "falling: base tilt beyond the abort limit");
  refs_.read(refs);
  if (cfg_.payload.enabled) carry_payload(refs_, tau_measured, now_given ? now : (mem[L.ticks] - 1) / cfg_.rate_hz, mem);
  const double t1 = now_s();
  Structure S;
  S.L.n_u = index_.nv;
  for (int i = 0; i < kLegs; ++i) (refs_.contact[i] ? S.L.stance : S.swing).push_back(i);
  S.L.gripper_contact = refs_.contact[kLegs];
  S.wrench_mode = refs_.mode == 1 && S.L.gripper_contact;
  S.adaptation = cfg_.torso_adaptation;
  floor_limbs();
  for (int i = 0; i < kLimbs; ++i) S.floored[i] = limbs_[i].floored ? static_cast<int>(limbs_[i].w.size()) : 0;
  // J_s: the stance feet's contact Jacobians (and the gripper's in contact), unfloored
  const int n_lambda = S.L.n_lambda(), nv = index_.nv;
  J_s_.resize(n_lambda, nv);
  for (std::size_t k = 0; k < S.L.stance.size(); ++k)
    J_s_.middleRows(3 * static_cast<Eigen::Index>(k), 3) = t_.J_feet.middleRows(3 * S.L.stance[k], 3);
  if (S.L.gripper_contact) J_s_.bottomRows(6) = t_.J_G;
  const Tick tick{t_, refs_, J_s_, limbs_, tau_max_, index_.q_nominal_joints, cfg_, v_max_, mem[L.arm_yield]};
  mem[L.arm_yield_ticks] += mem[L.arm_yield];
  std::vector<std::unique_ptr<LevelAssembly>>* assembled = nullptr;
  try {
    const auto key = S.key();
    auto it = assemblies_.find(key);
    if (it == assemblies_.end()) {
      if (assemblies_.size() > 256) assemblies_.clear();  // (bounded: singular patterns could vary a lot)
      auto levels = assemble(cfg_, S, index_.limb_cols);
      it = assemblies_.emplace(key, std::move(levels)).first;
    }
    assembled = &it->second;
    inputs_.resize(assembled->size());  // (assigned in place: the names' storage is reused)
    for (std::size_t k = 0; k < assembled->size(); ++k) inputs_[k] = (*assembled)[k]->fill(tick);
  } catch (const std::invalid_argument& e) {  // a non-finite reference (or bad gains): say so, stay safe
    return finish(true, std::string("bad reference: ") + e.what());
  }
  const double t2 = now_s();
  const int n = S.L.n();
  auto& solver = solvers_[n];
  if (!solver) {
    HqpOptions opt;
    opt.reg = cfg_.regularization;
    solver.reset(new HierarchicalQP(n, opt));
  }
  solver->solve(inputs_, result_);
  const double t3 = now_s();
  if (!result_.ok && result_.failed_level == 0) {  // rung c: hold, then the fallback
    mem[L.solver_errors] += 1.0;
    if (mem[L.solver_errors] > cfg_.solver_error_ticks) return finish(true, result_.message);
    hold_last(result_.message, mem, out);
    out.t_total = now_s() - t0;
    return;
  }
  mem[L.solver_errors] = 0.0;
  std::pair<int, int> task_row{0, 0};
  const std::string relaxed =
      result_.levels.empty() ? "" : priority_one_violation(result_.levels[0], inputs_[0], *(*assembled)[0], task_row);
  if (!relaxed.empty()) {  // rung a: its minimum-violation solution, the rows named
    mem[L.relaxed_ticks] += 1.0;
    mem[L.relaxed_task] = task_row.first;
    mem[L.relaxed_row] = task_row.second;
  }
  const VectorXd& xi = result_.xi;
  const int n_u = S.L.n_u;
  const auto udot = xi.head(n_u);
  const auto lam = xi.tail(n_lambda);
  VectorXd tau = t_.M.bottomRows(nj) * udot + t_.h.tail(nj);
  tau.noalias() -= J_s_.rightCols(nj).transpose() * lam;
  if (!std::isfinite(tau.sum()))
    return finish(true, "non-finite torques from the solution (" + (result_.ok ? std::string("ok") : result_.message) + ")");
  // the torque-limit task lets τ sit on its limit up to the solver's tolerance: only a real
  // excess (a failed or softened level) counts as clamping
  out.tau_demand = tau;
  int clamped = 0;
  for (int i = 0; i < nj; ++i) clamped += std::abs(tau[i]) > tau_tol_[i] ? 1 : 0;
  if (cfg_.torque_clamp) tau = tau.cwiseMax(-tau_max_).cwiseMin(tau_max_);
  out.task_errors.setZero(static_cast<Eigen::Index>(task_registry().size()));
  for (std::size_t k = 0; k < result_.levels.size() && k < assembled->size(); ++k)
    if (result_.reports_at_xi) (*assembled)[k]->errors(result_.levels[k], out.task_errors);
    else (*assembled)[k]->errors(xi, out.task_errors);
  arm_yield(udot, out.tau_demand, out.task_errors, S.wrench_mode, mem);
  Eigen::Map<VectorXd>(mem + L.q_hold, nj) = q.tail(nj);
  Eigen::Map<VectorXd>(mem + L.tau_last, nj) = tau;
  out.tau = tau;
  out.wrenches.setZero(3 * kLegs + 6);
  for (std::size_t k = 0; k < S.L.stance.size(); ++k)
    out.wrenches.segment(3 * S.L.stance[k], 3) = lam.segment(3 * static_cast<Eigen::Index>(k), 3);
  if (S.L.gripper_contact) out.wrenches.tail(6) = lam.tail(6);
  out.udot = udot;
  out.status = result_.ok ? kStatusOk : kStatusLowerLevelFailed;
  out.message = result_.ok ? "" : result_.message;
  if (!relaxed.empty()) {
    out.status = kStatusPriority1Relaxed;
    out.message = relaxed + (out.message.empty() ? "" : "; " + out.message);
  }
  out.solve_time_s = t3 - t2;
  out.clamped = clamped;
  out.level_times.clear();
  out.paths.clear();
  for (const auto& rep : result_.levels) {
    out.level_times.push_back(rep.time_s);
    out.paths.push_back(rep.path != LevelPath::None ? path_name(rep.path) : status_name(rep.status));
  }
  out.t_terms = t1 - t0;
  out.t_tasks = t2 - t1;
  out.t_solve = t3 - t2;
  out.t_total = now_s() - t0;
}

}  // namespace alma
