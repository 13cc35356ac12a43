// The base state estimator's tick (issue 15): the Bloesch RSS-2012 EKF of
// alma/estimation/state_estimator.py (the reference; its docstring has the maths), a pure step
// over a flat memory vector (EstimatorLayout, the same order as estimator_layout.MEMORY):
//
//     memory = [ x (33) | P (27 × 27, row-major) | book-keeping ]
//     x = [p_WS, v_WS, R_WS (row-major), c_1..c_4, b_a, b_g],  δ = [δp, δv, δθ, δc_1..4, δb_a,
//     δb_g]
//
// Each tick: reject a non-finite IMU sample (the last finite one stands in) or encoder sample
// (no update), predict with the IMU (F P Fᵀ + Q over 9 rows), contact trust from the schedule
// and the normal forces, re-anchor settling feet, the stacked leg-velocity and foothold update
// with the χ²(3) slip gate, the unobservable directions' σ caps, divergence checks.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "alma/types.hpp"

namespace alma {

constexpr int kEstNx = 33;              // nominal state
constexpr int kEstNe = 27;              // error state
constexpr int kEstMaxRows = 6 * kLegs;  // measurement rows: velocity + foothold per foot

enum EstimatorDiverged {
  kDivergedNone = 0,
  kDivergedCovariance = 1,
  kDivergedInnovation = 2,
  kDivergedNonFinite = 3
};

// The filter's constants, resolved by the Python reference (StateEstimator.__init__): the
// native core takes them as given, so both filters run on the very same numbers.
struct EstimatorParams {
  double dt = 0.0025;
  Vector3d g{0.0, 0.0, -9.81};
  Eigen::Matrix<double, kEstNe, 1> q_diag;   // Q's diagonal (feet in swing: 0)
  double q_foot = 0.0;                       // a stance foothold's random walk per tick
  Matrix3d Rv, Rp;                           // leg-velocity and foothold noise
  double sq2 = 0.0, sqd2 = 0.0;              // encoder position / rate variances
  std::vector<double> gate;                  // χ²(m) at divergence_probability, m = 1..24
  Eigen::Matrix<double, kEstNe, 1> p0_diag;  // the initial covariance's diagonal
  double radius = 0.0, foot_stiffness = 0.0, ground_sink_rate = 0.0, ground_compliance = 0.0;
  double ground_settling_time = 0.0;  // s: the sink rate decays as exp(−τ/T) over the stance
  double stance_force_threshold = 82.0, stance_force_fraction = 0.5, robot_weight = 0.0;
  double uncertain_trust = 0.01, trust_ramp_s = 0.02, slip_gate = 16.27;
  int divergence_ticks = 40;
  double divergence_velocity_sigma = 1.0, divergence_attitude_sigma = 0.17;
  double max_xy_sigma = 1.0, max_yaw_sigma = 0.52;
};

// Named offsets of the memory (MEMORY = [x, P, book]; book = estimator_layout.BOOK).
struct EstimatorLayout {
  struct Field {
    std::string name;
    int offset, size;
  };
  std::vector<Field> fields, book_fields;  // memory's blocks; the book's, offsets in memory
  int size = 0, x = 0, P = 0, book = 0;
  int stance_time, last_imu, last_q, last_qd, ticks, imu_rejected, encoder_rejected, slips,
      gate_streak;
  int diverged, nis, rows, imu_rejected_now, encoder_rejected_now, slipped_now;
  explicit EstimatorLayout(int n_joints);

 private:
  int add_book(const std::string& name, int n);
};

// The status output's names (estimator_layout.STATUS), in order.
const std::vector<std::string>& estimator_status_names();

// One tick's measurements (the caller's views; foot arrays row-major: positions (4, 3), the
// legs' translational and rotational Jacobians (4, 3, 3), all in the base frame B).
struct EstimatorSample {
  const double* imu = nullptr;  // [f_S; ω_S]
  const double* q_j = nullptr;
  const double* qd_j = nullptr;
  const double* foot_p = nullptr;
  const double* foot_J = nullptr;
  const double* foot_Jw = nullptr;
  const double* schedule = nullptr;  // (4) the planner's contact flags
  const double* force_z = nullptr;   // (4) normal forces, N
};

struct EstimatorOutput {
  VectorXd q, v, covariance_diagonal, status;
};

class StateEstimatorCore {
 public:
  using Mat27 = Eigen::Matrix<double, kEstNe, kEstNe, Eigen::RowMajor>;
  using Vec27 = Eigen::Matrix<double, kEstNe, 1>;
  using Vec33 = Eigen::Matrix<double, kEstNx, 1>;
  using LegJoints = std::array<std::array<int, 3>, kLegs>;

  // R_BS, p_BS: the IMU frame S in the base frame B; leg_joints: each leg's joints in q_j.
  StateEstimatorCore(const EstimatorParams& params, const Matrix3d& R_BS, const Vector3d& p_BS,
                     const LegJoints& leg_joints, int n_joints);
  // The filter at base state q0 (nq), v0 (nv), no foot anchored.
  void initial_memory(const double* q0, const double* v0, double* mem) const;
  // One tick; mem_in and mem_out may be the same buffer.
  void step(const double* mem_in, const EstimatorSample& u, double* mem_out);
  // [q; v] of the base (Drake's layout), diag(P), status.
  void output(const double* mem, EstimatorOutput& out) const;
  const EstimatorLayout& layout() const { return layout_; }
  int n_joints() const { return n_joints_; }
  const LegJoints& leg_joints() const { return legs_; }

 private:
  void predict(const double* imu, const double* sink);
  void trust(const EstimatorSample& u, std::array<double, kLegs>& trust);
  void contacts_and_update(const double* imu, const EstimatorSample& u, const double* sink);
  void anchor(int foot, const Matrix3d& R, const Vector3d& s_c, const Matrix3d& RJ);
  void inject(const Vec27& dx);
  void bound_unobservable();
  void check_divergence();

  EstimatorParams p_;
  Matrix3d R_BS_;
  Vector3d p_BS_;
  LegJoints legs_;
  int n_joints_;
  EstimatorLayout layout_;
  // the tick's working copies (no heap in the tick)
  Vec33 x_;
  Mat27 P_;
  VectorXd book_;
};

}  // namespace alma
