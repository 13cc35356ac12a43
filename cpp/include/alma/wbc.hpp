// One tick of the whole-body controller (Table I, Sec. IV), a pure step over a flat memory
// vector; mirrors alma/control/wbc.py (WholeBodyControl.step).
//
// Each tick: abort checks (non-finite state, joint over-speed on consecutive ticks, base tilt),
// the dynamics terms (Pinocchio, Drake's coordinates), the payload observer and identification,
// the limb Jacobians' σ floor (IV-C), the task hierarchy of this contact structure (cached),
// the cascade for ξ* = [u̇*; λ*], priority-1 infeasibility detection,
//     τ_d = M_j u̇* + h_j − J_s,jᵀ λ*,
// the clamp count and clamp, the task errors; else the fallback (posture hold + gravity
// compensation through the feet). All persistent state is the memory vector (MemoryLayout).
#pragma once

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "alma/assembly.hpp"
#include "alma/hqp.hpp"
#include "alma/robot_model.hpp"

namespace alma {

// (3, 4: the degradation ladder's rungs a and c, alma/control/wbc_status.py)
enum WbcStatus {
  kStatusOk = 0,
  kStatusLowerLevelFailed = 1,
  kStatusFallback = 2,
  kStatusPriority1Relaxed = 3,
  kStatusSolverHold = 4
};
constexpr double kFallbackKp = 60.0;  // N·m/rad
constexpr double kFallbackKd = 3.0;   // N·m·s/rad

// Named offsets of the persistent memory (one flat vector, for the LeafSystem's Context).
struct MemoryLayout {
  struct Field {
    std::string name;
    int offset, size;
  };
  std::vector<Field> fields;
  int size = 0;
  int q_hold, tau_last, over_speed, spikes, ticks;
  int obs_running, obs_t, obs_M, obs_h, obs_u, obs_r;
  int pay_started, pay_t, pay_mass, pay_c, pay_N, pay_b;
  int solver_errors, relaxed_ticks, relaxed_task, relaxed_row, solver_hold_ticks, arm_yield, arm_yield_ticks;
  MemoryLayout(int n_joints, int nv, int n_arm);
  int add(const std::string& name, int n);
};

struct WbcOutput {
  VectorXd tau, wrenches, udot, task_errors;
  VectorXd tau_demand;  // τ_d as computed, before the clamp (the fallback's too)
  int status = kStatusOk;
  std::string message;
  double solve_time_s = 0.0;
  int clamped = 0;
  double t_terms = 0.0, t_tasks = 0.0, t_solve = 0.0, t_total = 0.0;
  std::vector<double> level_times;
  std::vector<std::string> paths;  // per level: its path, or its status when it has none
};

class WholeBodyCore {
 public:
  WholeBodyCore(const std::string& urdf_xml, const RobotIndex& index, const WbcConfig& cfg);
  // One tick. `tau_measured` may be null (the last command stands in); `now` < 0 … use
  // `now_given` false for ticks / rate. mem_in and mem_out may be the same buffer.
  void step(const VectorXd& q, const VectorXd& u, const double* refs, const double* tau_measured, double now,
            bool now_given, const double* mem_in, double* mem_out, WbcOutput& out);
  // The safe output alone (e.g. a non-finite reference port): q, u may be null (zero torque).
  void fallback(const VectorXd* q, const VectorXd* u, const std::string& message, const double* mem_in,
                double* mem_out, WbcOutput& out);
  void initial_memory(double* mem) const;
  const MemoryLayout& layout() const { return layout_; }
  const RobotIndex& index() const { return index_; }
  const Terms& last_terms() const { return t_; }
  const HqpResult& last_result() const { return result_; }
  bool payload_wants_update(const double* mem, double now) const;
  std::size_t cached_structures() const { return assemblies_.size(); }

 private:
  void fallback_terms(bool have_terms, const std::string& message, double* mem, WbcOutput& out);
  void floor_limbs();
  std::string priority_one_violation(const LevelReport& rep, const LevelInput& task, const LevelAssembly& level,
                                     std::pair<int, int>& task_row) const;
  void arm_yield(const VectorXd& udot, const VectorXd& tau_demand, const VectorXd& errors, bool wrench_mode,
                 double* mem) const;
  void hold_last(const std::string& message, double* mem, WbcOutput& out) const;
  void carry_payload(const References& r, const double* tau_measured, double now, double* mem);

  RobotIndex index_;
  WbcConfig cfg_;
  std::unique_ptr<RobotModelPin> model_;
  MemoryLayout layout_;
  Terms t_;
  References refs_;
  std::vector<Limb> limbs_;
  MatrixXd J_s_;
  VectorXd tau_max_, tau_tol_, tau_u_, v_max_;
  std::vector<int> arm_act_;
  std::vector<int> arm_joints_;  // the arm's joints (joint order)
  double cos_abort_tilt_;
  std::map<unsigned long long, std::vector<std::unique_ptr<LevelAssembly>>> assemblies_;
  std::map<int, std::unique_ptr<HierarchicalQP>> solvers_;
  std::vector<LevelInput> inputs_;
  HqpResult result_;
};

}  // namespace alma
