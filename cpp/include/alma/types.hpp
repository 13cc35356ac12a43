// Shared value types of the compiled whole-body control core (Sec. IV of the ALMA paper).
//
// Every vector follows Drake's floating-base layout, as the Python reference does:
//   q = [q_WB (w, x, y, z), p_WB, q_j]   u = [ω_WB in W, v_WB in W, q̇_j]
// so that M(q) u̇ + h(q, u) = Sᵀτ + J_sᵀλ with h = C u − τ_g. Pinocchio's conventions stay
// inside robot_model.cpp (the index maps of `RobotIndex`).
#pragma once

#include <Eigen/Dense>
#include <array>
#include <string>
#include <vector>

namespace alma {

using Eigen::Matrix3d;
using Eigen::MatrixXd;
using Eigen::Vector3d;
using Eigen::Vector4d;
using Eigen::VectorXd;
using Eigen::VectorXi;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

constexpr int kLegs = 4;           // LF, RF, LH, RH: the λ layout's order
constexpr int kLimbs = kLegs + 1;  // the legs, then the arm
constexpr double kGravity = 9.81;  // the payload model's g (alma.estimation.payload.GRAVITY)

// The robot's facts the core needs, from `alma.robot.model.RobotModel` (Drake's names and
// orders), and the maps from Drake's to Pinocchio's q and v (filled by RobotModelPin).
struct RobotIndex {
  std::vector<std::string> joint_names;  // order of q_j, q̇_j (Drake)
  std::vector<int> drake_q;              // joint -> index in Drake's q
  std::vector<int> drake_v;              // joint -> index in Drake's u
  std::vector<int> actuator;             // joint -> index in τ (the actuation vector)
  std::vector<int> pin_q, pin_v;         // joint -> index in Pinocchio's q / v (filled)
  std::vector<std::string> legs;         // leg names, λ order
  std::vector<std::string> foot_frames;  // per leg
  std::array<double, 3> foot_sphere_center{0, 0, 0};  // contact point in the foot frame
  std::string gripper_frame, shoulder_frame, base_body;
  std::vector<std::vector<int>> limb_cols;  // per limb (legs, arm): columns in u
  VectorXd effort_limit;                    // τ_max, joint order
  VectorXd velocity_limit;                  // v_lim (the description's), joint order
  VectorXd q_nominal_joints;                // q_j of the nominal pose, joint order
  int nq = 25, nv = 24;
  int n_joints() const { return static_cast<int>(joint_names.size()); }
};

// The dynamics terms of one tick in Drake's layout (mirrors alma.control.terms.Terms).
struct Terms {
  VectorXd q, u;
  MatrixXd M;       // nv × nv
  VectorXd h, g;    // h = C u − τ_g; g = −τ_g
  Matrix3d R_WB;
  Eigen::Quaterniond quat_WB, quat_WG;
  Vector3d p_WB, p_com, v_com, Jdu_com, p_WG, p_WS;
  MatrixXd J_com;   // 3 × nv
  Matrix3d R_WG;
  Vector6d V_WG, Jdu_G;  // [ω; v], [α; a]
  MatrixXd J_G;          // 6 × nv, rows [ω; v]
  double mass = 0.0;
  MatrixXd J_feet;       // 3·n_legs × nv, contact points at the foot sphere centres
  VectorXd Jdu_feet, v_feet;
  Eigen::Matrix<double, Eigen::Dynamic, 3> p_feet;  // n_legs × 3
};

struct TaskGains {
  double weight = 1.0;
  std::vector<double> kp{0.0}, kd{0.0};
};

struct PayloadConfig {
  bool enabled = true;
  double until_s = 2.0, observer_gain = 25.0, time_constant_s = 0.15;
  double max_mass_kg = 6.0, max_offset_m = 0.3;
};

// The scenario's `!Wbc` (alma.control.wbc_config.Wbc): the hierarchy is data.
struct WbcConfig {
  double rate_hz = 400.0;
  std::vector<std::vector<std::string>> levels;
  std::vector<std::pair<std::string, TaskGains>> gains;  // resolved per task name
  double friction_coefficient = 0.6;
  bool inner_pyramid = true;
  double min_normal_force = 5.0, sigma_min = 0.05;
  bool torque_clamp = true;
  double joint_speed_limit_fraction = 0.9;  // joint_speed_limits: |q̇ + q̈Δt| ≤ f·v_lim
  double regularization = 1e-8;
  bool torso_adaptation = false;
  bool adaptation_min_norm_yaw = true;  // eq. (3): keep the minimum-norm ω_z (else ratio·ω_x)
  double adaptation_yaw_ratio = 0.0;
  double abort_joint_speed = 25.0;
  int abort_after_ticks = 3;
  double abort_tilt = 1.2;
  int solver_error_ticks = 3;  // the degradation ladder (alma/control/wbc_config.py)
  double arm_yield_residual = 20.0, arm_yield_error_m = 0.05, arm_yield_error_rad = 0.5;
  PayloadConfig payload;
  const TaskGains& gains_of(const std::string& name) const;
};

}  // namespace alma
