// Priority-2/3 tasks of Table I and today's additions (alma/control/tasks.py), and the task
// registry: one class per task, one line per task in `task_registry`.
#include <algorithm>
#include <cmath>

#include "alma/tasks.hpp"

namespace alma {

const Task* make_eom();
const Task* make_torque_limits();
const Task* make_joint_speed_limits();
const Task* make_friction_cone();
const Task* make_no_contact_motion();

namespace {

using Rows = std::pair<int, int>;
using LimbCols = std::vector<std::vector<int>>;

// P a (the feedback scaled along floored directions), or a.
template <class V>
VectorXd scaled(const Limb& limb, const V& a) {
  return limb.floored ? VectorXd(limb.P * a) : VectorXd(a);
}

class ComXY : public Task {
 public:
  const char* name() const override { return "com_xy"; }
  Rows rows(const Structure&, const LimbCols&) const override { return {2, 0}; }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const Terms& t = k.t;
    v.A().leftCols(c.n_u) = t.J_com.topRows(2);
    auto b = v.b();
    for (int i = 0; i < 2; ++i)
      b[i] = k.r.com_a[i] + c.kd_(i) * (k.r.com_v[i] - t.v_com[i]) + c.kp_(i) * (k.r.com_p[i] - t.p_com[i]) -
             t.Jdu_com[i];
  }
};

// v_WB,z is a generalized velocity (u[5]): J = e_5ᵀ, J̇ = 0.
class TorsoHeight : public Task {
 public:
  const char* name() const override { return "torso_height"; }
  Rows rows(const Structure&, const LimbCols&) const override { return {1, 0}; }
  void init(View& v, const Structure&, const TaskContext&) const override { select_columns(v, {5}); }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const auto& h = k.r.height;
    v.b()[0] = h[2] + c.kd_(0) * (h[1] - k.t.u[5]) + c.kp_(0) * (h[0] - k.t.p_WB[2]);
  }
};

// ω_WB (world) is u[0:3]: J = [I 0], J̇ = 0.
class TorsoOrientation : public Task {
 public:
  const char* name() const override { return "torso_orientation"; }
  Rows rows(const Structure&, const LimbCols&) const override { return {3, 0}; }
  void init(View& v, const Structure&, const TaskContext&) const override { select_columns(v, {0, 1, 2}); }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const Vector3d e = rotation_error(k.r.torso_quat, k.t.quat_WB);
    auto b = v.b();
    for (int i = 0; i < 3; ++i)
      b[i] = k.r.torso_dw[i] + c.kd_(i) * (k.r.torso_w[i] - k.t.u[i]) + c.kp_(i) * e[i];
  }
};

class SwingFoot : public Task {
 public:
  const char* name() const override { return "swing_foot"; }
  Rows rows(const Structure& S, const LimbCols&) const override { return {3 * static_cast<int>(S.swing.size()), 0}; }
  int gain_rows(int) const override { return 3; }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const Terms& t = k.t;
    auto A = v.A();
    auto b = v.b();
    for (std::size_t row = 0; row < c.S->swing.size(); ++row) {
      const int i = c.S->swing[row];
      const Limb& limb = k.limbs[i];
      // the velocity through the floored Jacobian: damping also acts along singular directions
      const Vector3d Ju = limb.J * t.u;
      Vector3d a;
      for (int j = 0; j < 3; ++j)
        a[j] = k.r.foot_a[i][j] + c.kd_(j) * (k.r.foot_v[i][j] - Ju[j]) + c.kp_(j) * (k.r.foot_p[i][j] - t.p_feet(i, j));
      const auto r0 = static_cast<Eigen::Index>(3 * row);
      A.block(r0, 0, 3, c.n_u) = limb.J;
      b.segment(r0, 3) = scaled(limb, a) - t.Jdu_feet.segment(3 * i, 3);
    }
  }
};

// Eq. (3): shoulder velocity k_p r̂_SG mapped to base ω_x, ω_y; ω_z = c ω_x (frame B);
// ω_des = (r_BS × v_des)/|r_BS|², task J_Br u̇ = k_d(ω_des − ω), J_Br = R_WBᵀ [I 0].
class TorsoAdaptation : public Task {
 public:
  const char* name() const override { return "torso_adaptation"; }
  Rows rows(const Structure& S, const LimbCols&) const override { return S.adaptation ? Rows{3, 0} : Rows{0, 0}; }
  int gain_rows(int) const override { return 3; }
  bool scalar_kp() const override { return true; }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const Terms& t = k.t;
    const Matrix3d& R = t.R_WB;
    const Vector3d r_SG = R.transpose() * (t.p_WG - t.p_WS);
    const Vector3d r = R.transpose() * (t.p_WS - t.p_WB);  // r_BS
    const Vector3d v_des = c.kp[0] * r_SG / std::max(std::sqrt(r_SG.dot(r_SG)), 1e-9);
    const Vector3d w = r.cross(v_des) / r.dot(r);
    const Vector3d w_des(w[0], w[1], k.cfg.adaptation_min_norm_yaw ? w[2] : k.cfg.adaptation_yaw_ratio * w[0]);
    v.A().leftCols(3) = R.transpose();
    const Vector3d wB = R.transpose() * t.u.head(3);
    auto b = v.b();
    for (int i = 0; i < 3; ++i) b[i] = c.kd_(i) * (w_des[i] - wB[i]);
  }
};

// Eq. (2): [J_G 0] ξ = ẍ_ref − J̇_G u, rows [angular; linear].
class GripperMotion : public Task {
 public:
  const char* name() const override { return "gripper_motion"; }
  Rows rows(const Structure& S, const LimbCols&) const override { return S.wrench_mode ? Rows{0, 0} : Rows{6, 0}; }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const Terms& t = k.t;
    const Limb& limb = k.limbs[kLegs];
    Vector6d e, de, a;
    e.head(3) = rotation_error(k.r.grip_quat, t.quat_WG);
    e.tail(3) = k.r.grip_p - t.p_WG;
    de.head(3) = k.r.grip_w;
    de.tail(3) = k.r.grip_v;
    de.noalias() -= limb.J * t.u;
    for (int i = 0; i < 6; ++i) a[i] = (i < 3 ? k.r.grip_dw[i] : k.r.grip_a[i - 3]) + c.kd_(i) * de[i] + c.kp_(i) * e[i];
    // rung b: the reference relaxed toward the gripper, to within arm_yield_error_m / _rad of it
    // (tasks.yield_fraction, wbc_ladder.py)
    double y = 0.0;
    if (k.arm_yield > 0.0) {
      const double n_r = std::sqrt(e.head(3).dot(e.head(3))), n_p = std::sqrt(e.tail(3).dot(e.tail(3)));
      if (n_p > k.cfg.arm_yield_error_m) y = 1.0 - k.cfg.arm_yield_error_m / n_p;
      if (n_r > k.cfg.arm_yield_error_rad) y = std::max(y, 1.0 - k.cfg.arm_yield_error_rad / n_r);
    }
    if (y > 0.0)
      for (int i = 0; i < 6; ++i) {
        const double ff = i < 3 ? k.r.grip_dw[i] : k.r.grip_a[i - 3];
        const double vr = i < 3 ? k.r.grip_w[i] : k.r.grip_v[i - 3];
        a[i] -= y * (ff + c.kd_(i) * vr + c.kp_(i) * e[i]);
      }
    v.A().leftCols(c.n_u) = limb.J;
    v.b() = scaled(limb, a) - t.Jdu_G;
  }
};

// [0 S_G] ξ = w_ref (only with the gripper in contact).
class GripperWrench : public Task {
 public:
  const char* name() const override { return "gripper_wrench"; }
  Rows rows(const Structure& S, const LimbCols&) const override { return S.wrench_mode ? Rows{6, 0} : Rows{0, 0}; }
  void init(View& v, const Structure& S, const TaskContext&) const override {
    std::vector<int> cols;
    for (int i = 0; i < 6; ++i) cols.push_back(S.L.gripper() + i);
    select_columns(v, cols);
  }
  void fill(View& v, const Tick& k, const TaskContext&) const override { v.b() = k.r.wrench; }
};

// Along a singular limb's floored directions v_i (IV-C): w_i v_iᵀ u̇_limb = −w_i K_d v_iᵀ u_limb.
class SingularityDamping : public Task {
 public:
  const char* name() const override { return "singularity_damping"; }
  Rows rows(const Structure& S, const LimbCols&) const override {
    int m = 0;
    for (int i : S.damped_limbs()) m += S.floored[i];
    return {m, 0};
  }
  int gain_rows(int) const override { return 1; }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    auto A = v.A();
    auto b = v.b();
    Eigen::Index row = 0;
    for (int i : c.S->damped_limbs()) {
      const Limb& limb = k.limbs[i];
      const auto& cols = (*c.limb_cols)[i];
      const Eigen::Index m = limb.w.size();
      A.middleRows(row, m).setZero();
      VectorXd u_limb(static_cast<Eigen::Index>(cols.size()));
      for (std::size_t j = 0; j < cols.size(); ++j) u_limb[static_cast<Eigen::Index>(j)] = k.t.u[cols[j]];
      const VectorXd Vu = limb.V * u_limb;
      for (Eigen::Index r = 0; r < m; ++r) {
        for (std::size_t j = 0; j < cols.size(); ++j) A(row + r, cols[j]) = limb.w[r] * limb.V(r, static_cast<Eigen::Index>(j));
        b[row + r] = -c.kd_(0) * limb.w[r] * Vu[r];
      }
      row += m;
    }
  }
};

// u̇_j = K_p (q_j,0 − q_j) − K_d q̇_j on the free limbs (arm, swing legs): a weak posture damper.
class JointDamping : public Task {
 public:
  const char* name() const override { return "joint_damping"; }
  Rows rows(const Structure& S, const LimbCols& lc) const override { return {static_cast<int>(free_cols(S, lc).size()), 0}; }
  void init(View& v, const Structure&, const TaskContext& c) const override { select_columns(v, c.free_cols); }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    auto b = v.b();
    for (std::size_t i = 0; i < c.free_cols.size(); ++i) {
      const int col = c.free_cols[i], j = col - 6;
      const auto r = static_cast<int>(i);
      b[r] = c.kp_(r) * (k.q_nominal[j] - k.t.q[7 + j]) - c.kd_(r) * k.t.u[col];
    }
  }
};

class ContactWrenchMin : public Task {
 public:
  const char* name() const override { return "contact_wrench_min"; }
  Rows rows(const Structure& S, const LimbCols&) const override { return {S.L.n_lambda(), 0}; }
  void init(View& v, const Structure& S, const TaskContext&) const override {
    std::vector<int> cols;
    for (int i = S.L.n_u; i < S.L.n(); ++i) cols.push_back(i);
    select_columns(v, cols);
  }
  void fill(View&, const Tick&, const TaskContext&) const override {}
};

}  // namespace

const std::vector<const Task*>& task_registry() {
  static ComXY com_xy;
  static TorsoHeight torso_height;
  static TorsoOrientation torso_orientation;
  static SwingFoot swing_foot;
  static TorsoAdaptation torso_adaptation;
  static GripperMotion gripper_motion;
  static GripperWrench gripper_wrench;
  static SingularityDamping singularity_damping;
  static JointDamping joint_damping;
  static ContactWrenchMin contact_wrench_min;
  static const std::vector<const Task*> tasks = {
      make_eom(), make_torque_limits(), make_friction_cone(), make_no_contact_motion(),
      &com_xy, &torso_height, &torso_orientation, &swing_foot, &torso_adaptation,
      &gripper_motion, &gripper_wrench, &singularity_damping, &joint_damping, &contact_wrench_min,
      make_joint_speed_limits(),
  };
  return tasks;
}

int task_index(const std::string& name) {
  const auto& reg = task_registry();
  for (std::size_t i = 0; i < reg.size(); ++i)
    if (name == reg[i]->name()) return static_cast<int>(i);
  return -1;
}

}  // namespace alma
