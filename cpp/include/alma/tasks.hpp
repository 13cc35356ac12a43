// The tasks of Table I (+ singularity_damping, joint_damping, torso_adaptation of eq. 3), each a
// named block of rows (A, b, C, d) over ξ = [u̇; λ] (mirrors alma/control/tasks.py).
//
// ξ has n_u accelerations, then λ: 3-D forces of the stance feet (legs order), then the
// gripper's wrench [moment; force] when it is in contact. Motion tasks use PD feedback
// ẍ_ref = ẍ_des + K_d(ẋ_des − ẋ) + K_p(x_des − x); orientation errors are rotation vectors.
// A task is one class: `rows` for a contact structure, `init` (constant entries, once per
// structure) and `fill` (per tick, in place). Adding a task = one class + one registry line
// (task_registry in tasks_motion.cpp), in the order of wbc_config.TASK_NAMES.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

#include "alma/types.hpp"

namespace alma {

// Where each block of ξ lives, for one contact configuration.
struct Layout {
  int n_u = 24;
  std::vector<int> stance;  // stance legs (indices into the legs), in λ order
  bool gripper_contact = false;
  int n_lambda() const { return 3 * static_cast<int>(stance.size()) + (gripper_contact ? 6 : 0); }
  int n() const { return n_u + n_lambda(); }
  int foot(int leg) const;  // first column of that stance foot's force
  int gripper() const { return n_u + 3 * static_cast<int>(stance.size()); }
};

// What fixes the shape of every task this tick (assemblies are cached per Structure).
struct Structure {
  Layout L;
  bool wrench_mode = false, adaptation = false;
  std::array<int, kLimbs> floored{};  // per limb (legs, arm): floored singular directions
  std::vector<int> swing;             // legs not in stance
  bool in_stance(int leg) const;
  std::vector<int> damped_limbs() const;  // limbs whose floored directions get damping
  unsigned long long key() const;
};

// A limb's end-effector Jacobian with its singular values floored (Sec. IV-C).
struct Limb {
  MatrixXd J;              // rows × nv
  bool floored = false;
  MatrixXd P;              // feedback scaling along floored directions (floored only)
  MatrixXd V;              // floored right singular vectors (rows, limb joint coordinates)
  VectorXd w;              // their damping weights 1 − σ/σ_min
};

// The references of one tick (the reference ports, alma.control.references).
struct References {
  std::array<bool, kLimbs> contact{};
  Vector3d com_p, com_v, com_a, height;  // height: z, ż, z̈
  Vector4d torso_quat;                   // (w, x, y, z)
  Vector3d torso_w, torso_dw;
  std::array<Vector3d, kLegs> foot_p, foot_v, foot_a;
  Vector3d grip_p, grip_v, grip_a, grip_w, grip_dw;
  Vector4d grip_quat;
  Vector6d wrench;
  int mode = 0;  // 0 motion, 1 wrench
  static constexpr int kSize = 89;  // contact 5, com 9, torso 13, feet 36, gripper 19, wrench 6, mode 1
  void read(const double* v);
};

struct Tick {
  const Terms& t;
  const References& r;
  const MatrixXd& J_s;             // stacked contact Jacobians (unfloored)
  const std::vector<Limb>& limbs;  // legs, then the arm
  const VectorXd& tau_max;
  const VectorXd& q_nominal;       // joint order
  const WbcConfig& cfg;
  const VectorXd& v_max;           // joint_speed_limits' bound, joint order
  double arm_yield = 0.0;          // 1: the arm yields this tick (rung b; wbc_ladder.py)
};

// A task's rows inside its level's arrays.
struct View {
  MatrixXd* A_;
  VectorXd* b_;
  MatrixXd* C_;
  VectorXd* d_;
  int e0 = 0, me = 0, i0 = 0, mi = 0;
  auto A() { return A_->middleRows(e0, me); }
  auto b() { return b_->segment(e0, me); }
  auto C() { return C_->middleRows(i0, mi); }
  auto d() { return d_->segment(i0, mi); }
};

// Per structure and task: the gains and robot facts a fill needs (resolved once).
struct TaskContext {
  const Structure* S = nullptr;
  double weight = 1.0;
  VectorXd kp, kd;  // one value (broadcast) or one per row
  double mu = 0.0, f_min = 0.0;
  std::vector<int> free_cols;
  const std::vector<std::vector<int>>* limb_cols = nullptr;
  int n_u = 24;
  double kp_(int i) const { return kp.size() == 1 ? kp[0] : kp[i]; }
  double kd_(int i) const { return kd.size() == 1 ? kd[0] : kd[i]; }
};

class Task {
 public:
  virtual ~Task() = default;
  virtual const char* name() const = 0;
  // (equality rows, inequality rows) for a structure; (0, 0) = inactive
  virtual std::pair<int, int> rows(const Structure& S, const std::vector<std::vector<int>>& limb_cols) const = 0;
  virtual void init(View&, const Structure&, const TaskContext&) const {}
  virtual void fill(View& v, const Tick& k, const TaskContext& c) const = 0;
  // rows one gain vector spans (a swing foot's 3, ...), and whether kp is a plain scalar
  virtual int gain_rows(int rows) const { return std::max(rows, 1); }
  virtual bool scalar_kp() const { return false; }
};

// The registry: tasks in the order of alma.control.wbc_config.TASK_NAMES.
const std::vector<const Task*>& task_registry();
int task_index(const std::string& name);  // −1 if unknown

// Shared helpers of the task fills.
Vector3d rotation_error(const Vector4d& quat_des_wxyz, const Eigen::Quaterniond& quat);
std::vector<int> free_cols(const Structure& S, const std::vector<std::vector<int>>& limb_cols);
void select_columns(View& v, const std::vector<int>& cols);

}  // namespace alma
