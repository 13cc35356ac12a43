// Layout, structure and references of a tick, shared task helpers, and the priority-1 tasks
// of Table I: eom, torque_limits, friction_cone, no_contact_motion (alma/control/tasks.py).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "alma/tasks.hpp"

namespace alma {

int Layout::foot(int leg) const {
  const auto it = std::find(stance.begin(), stance.end(), leg);
  return n_u + 3 * static_cast<int>(it - stance.begin());
}

bool Structure::in_stance(int leg) const {
  return std::find(L.stance.begin(), L.stance.end(), leg) != L.stance.end();
}

std::vector<int> Structure::damped_limbs() const {
  std::vector<int> out;
  for (int i = 0; i < kLimbs; ++i)
    if (floored[i] && (i == kLegs || !in_stance(i))) out.push_back(i);
  return out;
}

unsigned long long Structure::key() const {
  unsigned long long k = 0;
  for (int leg : L.stance) k |= 1ull << leg;
  k |= (L.gripper_contact ? 1ull : 0ull) << 4;
  k |= (wrench_mode ? 1ull : 0ull) << 5;
  k |= (adaptation ? 1ull : 0ull) << 6;
  for (int i = 0; i < kLimbs; ++i) k |= static_cast<unsigned long long>(floored[i] & 0xF) << (8 + 4 * i);
  return k;
}

void References::read(const double* v) {
  for (int i = 0; i < kLimbs; ++i) contact[i] = v[i] > 0.5;
  const double* c = v + 5;
  com_p = Vector3d(c[0], c[1], c[2]);
  com_v = Vector3d(c[3], c[4], c[5]);
  com_a = Vector3d(c[6], c[7], c[8]);
  const double* t = v + 14;
  height = Vector3d(t[0], t[1], t[2]);
  torso_quat = Vector4d(t[3], t[4], t[5], t[6]);
  torso_w = Vector3d(t[7], t[8], t[9]);
  torso_dw = Vector3d(t[10], t[11], t[12]);
  for (int i = 0; i < kLegs; ++i) {
    const double* f = v + 27 + 9 * i;
    foot_p[i] = Vector3d(f[0], f[1], f[2]);
    foot_v[i] = Vector3d(f[3], f[4], f[5]);
    foot_a[i] = Vector3d(f[6], f[7], f[8]);
  }
  const double* g = v + 63;
  grip_p = Vector3d(g[0], g[1], g[2]);
  grip_quat = Vector4d(g[3], g[4], g[5], g[6]);
  grip_w = Vector3d(g[7], g[8], g[9]);
  grip_v = Vector3d(g[10], g[11], g[12]);
  grip_dw = Vector3d(g[13], g[14], g[15]);
  grip_a = Vector3d(g[16], g[17], g[18]);
  for (int i = 0; i < 6; ++i) wrench[i] = v[82 + i];
  mode = static_cast<int>(std::nearbyint(v[88]));
}

Vector3d rotation_error(const Vector4d& q_des, const Eigen::Quaterniond& quat) {
  // rotation vector of R_des Rᵀ via q_des q⁻¹ (Eigen's AngleAxis, as Drake's)
  const double n = std::sqrt(q_des.dot(q_des));
  const Eigen::Quaterniond qd(q_des[0] / n, q_des[1] / n, q_des[2] / n, q_des[3] / n);
  const Eigen::AngleAxisd aa(qd * quat.inverse());
  return aa.angle() * aa.axis();
}

std::vector<int> free_cols(const Structure& S, const std::vector<std::vector<int>>& limb_cols) {
  std::vector<int> cols = limb_cols[kLegs];
  for (int leg = 0; leg < kLegs; ++leg)
    if (!S.in_stance(leg)) cols.insert(cols.end(), limb_cols[leg].begin(), limb_cols[leg].end());
  return cols;
}

void select_columns(View& v, const std::vector<int>& cols) {
  auto A = v.A();
  for (std::size_t i = 0; i < cols.size(); ++i) A(static_cast<Eigen::Index>(i), cols[i]) = 1.0;
}

namespace {

int n_joints(const std::vector<std::vector<int>>& limb_cols) {
  int n = 0;
  for (const auto& c : limb_cols) n += static_cast<int>(c.size());
  return n;
}

// The 6 unactuated rows: M_b u̇ − J_s,bᵀ λ = −h_b.
class Eom : public Task {
 public:
  const char* name() const override { return "eom"; }
  std::pair<int, int> rows(const Structure&, const std::vector<std::vector<int>>&) const override { return {6, 0}; }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    auto A = v.A();
    const int n_u = c.n_u, nl = static_cast<int>(k.J_s.rows());
    A.leftCols(n_u) = k.t.M.topRows(6);
    A.middleCols(n_u, nl) = -k.J_s.leftCols(6).transpose();
    v.b() = -k.t.h.head(6);
  }
};

// −τ_max ≤ M_j u̇ + h_j − J_s,jᵀ λ ≤ τ_max (upper rows, then lower rows).
class TorqueLimits : public Task {
 public:
  const char* name() const override { return "torque_limits"; }
  std::pair<int, int> rows(const Structure&, const std::vector<std::vector<int>>& lc) const override {
    return {0, 2 * n_joints(lc)};
  }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const int n_u = c.n_u, nj = static_cast<int>(k.tau_max.size()), nl = static_cast<int>(k.J_s.rows());
    auto C = v.C();
    auto T = C.topRows(nj);
    T.leftCols(n_u) = k.t.M.bottomRows(nj);
    T.middleCols(n_u, nl) = -k.J_s.rightCols(nj).transpose();
    C.bottomRows(nj) = -C.topRows(nj);
    auto d = v.d();
    d.head(nj) = k.tau_max - k.t.h.tail(nj);
    d.tail(nj) = k.tau_max + k.t.h.tail(nj);
  }
};

// |q̇_j + q̈_j Δt| ≤ v_max,j as ±q̈_j ≤ (v_max,j ∓ q̇_j)/Δt (upper rows, then lower rows).
class JointSpeedLimits : public Task {
 public:
  const char* name() const override { return "joint_speed_limits"; }
  std::pair<int, int> rows(const Structure&, const std::vector<std::vector<int>>& lc) const override {
    return {0, 2 * n_joints(lc)};
  }
  void init(View& v, const Structure&, const TaskContext& c) const override {
    const int nj = c.n_u - 6;
    auto C = v.C();
    for (int j = 0; j < nj; ++j) {
      C(j, 6 + j) = 1.0;
      C(nj + j, 6 + j) = -1.0;
    }
  }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    const int nj = c.n_u - 6;
    auto d = v.d();
    const auto u_j = k.t.u.tail(nj);
    d.head(nj) = (k.v_max - u_j) * k.cfg.rate_hz;
    d.tail(nj) = (k.v_max + u_j) * k.cfg.rate_hz;
  }
};

// Per stance foot, normal z: |f_x|, |f_y| ≤ μ' f_z (pyramid), f_z ≥ f_min (constant rows).
class FrictionCone : public Task {
 public:
  const char* name() const override { return "friction_cone"; }
  std::pair<int, int> rows(const Structure& S, const std::vector<std::vector<int>>&) const override {
    return S.L.stance.empty() ? std::pair<int, int>{0, 0} : std::pair<int, int>{0, 5 * static_cast<int>(S.L.stance.size())};
  }
  void init(View& v, const Structure& S, const TaskContext& c) const override {
    const double mu = c.mu;
    Eigen::Matrix<double, 5, 3> face;
    face << 1, 0, -mu, -1, 0, -mu, 0, 1, -mu, 0, -1, -mu, 0, 0, -1.0;
    auto C = v.C();
    auto d = v.d();
    for (std::size_t i = 0; i < S.L.stance.size(); ++i) {
      const auto r0 = static_cast<Eigen::Index>(5 * i);
      C.block(r0, S.L.foot(S.L.stance[i]), 5, 3) = face;
      d[r0 + 4] = -c.f_min;
    }
  }
  void fill(View&, const Tick&, const TaskContext&) const override {}
};

// J_c u̇ = −J̇_c u for the stance feet (and the gripper in contact); J_c floored (IV-C).
class NoContactMotion : public Task {
 public:
  const char* name() const override { return "no_contact_motion"; }
  std::pair<int, int> rows(const Structure& S, const std::vector<std::vector<int>>&) const override {
    return {3 * static_cast<int>(S.L.stance.size()) + (S.L.gripper_contact ? 6 : 0), 0};
  }
  void fill(View& v, const Tick& k, const TaskContext& c) const override {
    auto A = v.A();
    auto b = v.b();
    const int n_u = c.n_u;
    const auto& st = c.S->L.stance;
    for (std::size_t row = 0; row < st.size(); ++row) {
      const int i = st[row];
      const auto r0 = static_cast<Eigen::Index>(3 * row);
      A.block(r0, 0, 3, n_u) = k.limbs[i].J;
      b.segment(r0, 3) = -k.t.Jdu_feet.segment(3 * i, 3);
    }
    if (c.S->L.gripper_contact) {
      A.bottomRows(6).leftCols(n_u) = k.limbs[kLegs].J;
      b.tail(6) = -k.t.Jdu_G;
    }
  }
};

}  // namespace

const Task* make_eom() { static Eom t; return &t; }
const Task* make_torque_limits() { static TorqueLimits t; return &t; }
const Task* make_friction_cone() { static FrictionCone t; return &t; }
const Task* make_no_contact_motion() { static NoContactMotion t; return &t; }
const Task* make_joint_speed_limits() { static JointSpeedLimits t; return &t; }

}  // namespace alma
