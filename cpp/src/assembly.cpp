// Level assembly (alma/control/assembly.py) and the resolution of a task's gains
// (tasks.task_context, tasks.gain).
#include "alma/assembly.hpp"

#include <cmath>
#include <stdexcept>

namespace alma {

const TaskGains& WbcConfig::gains_of(const std::string& name) const {
  static const TaskGains none;
  for (const auto& g : gains)
    if (g.first == name) return g.second;
  return none;
}

// A task's gain: one value (broadcast over rows) or one per row.
static VectorXd gain(const std::vector<double>& values, int n) {
  if (values.size() == 1) return VectorXd::Constant(1, values[0]);
  if (static_cast<int>(values.size()) != n)
    throw std::invalid_argument("a gain has " + std::to_string(values.size()) + " values for a task of " +
                                std::to_string(n) + " rows");
  return Eigen::Map<const VectorXd>(values.data(), n);
}

LevelAssembly::LevelAssembly(const std::vector<std::string>& names, const Structure& S_in, const WbcConfig& cfg,
                             const std::vector<std::vector<int>>& limb_cols)
    : S_(new Structure(S_in)) {
  const Structure& S = *S_;
  const int n = S.L.n();
  int me = 0, mi = 0;
  struct Active { const Task* task; int index, e, i; };
  std::vector<Active> active;
  for (const auto& nm : names) {
    const int idx = task_index(nm);
    if (idx < 0) throw std::invalid_argument("controller.levels: unknown task '" + nm + "'");
    const Task* task = task_registry()[idx];
    const auto r = task->rows(S, limb_cols);
    if (r.first || r.second) {
      active.push_back({task, idx, r.first, r.second});
      me += r.first;
      mi += r.second;
    }
  }
  A.setZero(me, n);
  b.setZero(me);
  C.setZero(mi, n);
  d.setZero(mi);
  VectorXd w_eq = VectorXd::Ones(me), w_in = VectorXd::Ones(mi);
  const double mu = cfg.inner_pyramid ? cfg.friction_coefficient / std::sqrt(2.0) : cfg.friction_coefficient;
  int ie = 0, ii = 0;
  for (const auto& a : active) {
    Entry en{a.task, a.index, View{&A, &b, &C, &d, ie, a.e, ii, a.i}, TaskContext{}};
    TaskContext& c = en.ctx;
    const TaskGains& g = cfg.gains_of(a.task->name());
    const int gn = a.task->gain_rows(a.e + a.i);
    c.S = S_.get();
    c.weight = g.weight;
    c.kp = a.task->scalar_kp() ? VectorXd::Constant(1, g.kp.at(0)) : gain(g.kp, gn);
    c.kd = gain(g.kd, gn);
    c.mu = mu;
    c.f_min = cfg.min_normal_force;
    c.free_cols = free_cols(S, limb_cols);
    c.limb_cols = &limb_cols;
    c.n_u = S.L.n_u;
    a.task->init(en.view, S, c);
    w_eq.segment(ie, a.e).setConstant(g.weight);
    w_in.segment(ii, a.i).setConstant(g.weight);
    tasks_.push_back(en);
    name_ += (name_.empty() ? "" : "+") + std::string(a.task->name());
    ie += a.e;
    ii += a.i;
  }
  if (!((w_eq.array() > 0).all() && (w_in.array() > 0).all()))
    throw std::invalid_argument("levels: task weights must be > 0 (level " + name_ + ")");
  unit_ = (w_eq.array() == 1.0).all() && (w_in.array() == 1.0).all();
  w_eq_ = w_eq;
  sw_eq_ = w_eq.cwiseSqrt();
  sw_in_ = w_in.cwiseSqrt();
  input_.A = &A;
  input_.b = &b;
  input_.C = &C;
  input_.d = &d;
  input_.sw_eq = unit_ ? nullptr : &sw_eq_;
  input_.sw_in = unit_ ? nullptr : &sw_in_;
  input_.name = name_;
}

const LevelInput& LevelAssembly::fill(const Tick& tick) {
  for (auto& en : tasks_) en.task->fill(en.view, tick, en.ctx);
  if (!std::isfinite(A.sum() + b.sum() + C.sum() + d.sum())) {
    for (auto& en : tasks_) {
      const char* labels[] = {"A", "b", "C", "d"};
      const bool bad[] = {!en.view.A().allFinite(), !en.view.b().allFinite(), !en.view.C().allFinite(),
                          !en.view.d().allFinite()};
      for (int j = 0; j < 4; ++j)
        if (bad[j])
          throw std::invalid_argument(std::string("task '") + en.task->name() + "': " + labels[j] +
                                      " contains non-finite values");
    }
    throw std::invalid_argument("level '" + name_ + "': values too large for float64 arithmetic");
  }
  input_.fro2 = unit_ ? A.squaredNorm() : w_eq_.dot(A.rowwise().squaredNorm());
  return input_;
}

void LevelAssembly::errors(const VectorXd& xi, VectorXd& out) const {
  for (const auto& en : tasks_) {
    const View& v = en.view;
    if (v.me) out[en.index] = (A.middleRows(v.e0, v.me) * xi - b.segment(v.e0, v.me)).norm();
    if (v.mi) out[en.index] = std::max(out[en.index], (C.middleRows(v.i0, v.mi) * xi - d.segment(v.i0, v.mi)).maxCoeff());
  }
}

std::pair<int, int> LevelAssembly::row_owner(int row, bool equality) const {
  for (const auto& en : tasks_) {
    const View& v = en.view;
    const int r0 = equality ? v.e0 : v.i0, m = equality ? v.me : v.mi;
    if (row >= r0 && row < r0 + m) return {en.index, row - r0};
  }
  throw std::out_of_range("level " + name_ + ": no such row");
}

void LevelAssembly::errors(const LevelReport& rep, VectorXd& out) const {
  for (const auto& en : tasks_) {
    const View& v = en.view;
    if (v.me && rep.eq_error.size()) out[en.index] = rep.eq_error.segment(v.e0, v.me).norm();
    // (max(0, worst violation): the slacks are max(0, C ξ − d))
    if (v.mi && rep.slacks.size()) out[en.index] = std::max(out[en.index], rep.slacks.segment(v.i0, v.mi).maxCoeff());
  }
}

std::vector<std::unique_ptr<LevelAssembly>> assemble(const WbcConfig& cfg, const Structure& S,
                                                     const std::vector<std::vector<int>>& limb_cols) {
  std::vector<std::unique_ptr<LevelAssembly>> out;
  for (const auto& names : cfg.levels) {
    std::unique_ptr<LevelAssembly> lv(new LevelAssembly(names, S, cfg, limb_cols));
    if (!lv->empty()) out.push_back(std::move(lv));
  }
  return out;
}

}  // namespace alma
