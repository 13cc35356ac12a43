// alma._native.WholeBodyCore: the pure tick (memory in, memory out) for alma.control.native.
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include "alma/arrays.hpp"
#include "alma/wbc.hpp"
#include "alma/wbc_bindings.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace alma::py {

static WbcConfig wbc_config(const nb::dict& d) {
  WbcConfig c;
  c.rate_hz = nb::cast<double>(d["rate_hz"]);
  c.levels = nb::cast<std::vector<std::vector<std::string>>>(d["levels"]);
  for (auto item : nb::borrow<nb::dict>(d["gains"])) {
    nb::dict g = nb::borrow<nb::dict>(item.second);
    TaskGains tg;
    tg.weight = nb::cast<double>(g["weight"]);
    tg.kp = nb::cast<std::vector<double>>(g["kp"]);
    tg.kd = nb::cast<std::vector<double>>(g["kd"]);
    c.gains.emplace_back(nb::cast<std::string>(item.first), tg);
  }
  c.friction_coefficient = nb::cast<double>(d["friction_coefficient"]);
  c.inner_pyramid = nb::cast<bool>(d["inner_pyramid"]);
  c.min_normal_force = nb::cast<double>(d["min_normal_force"]);
  c.sigma_min = nb::cast<double>(d["sigma_min"]);
  c.torque_clamp = nb::cast<bool>(d["torque_clamp"]);
  c.joint_speed_limit_fraction = nb::cast<double>(d["joint_speed_limit_fraction"]);
  c.regularization = nb::cast<double>(d["regularization"]);
  c.torso_adaptation = nb::cast<bool>(d["torso_adaptation"]);
  c.adaptation_min_norm_yaw = nb::cast<bool>(d["adaptation_min_norm_yaw"]);
  c.adaptation_yaw_ratio = nb::cast<double>(d["adaptation_yaw_ratio"]);
  c.abort_joint_speed = nb::cast<double>(d["abort_joint_speed"]);
  c.abort_after_ticks = nb::cast<int>(d["abort_after_ticks"]);
  c.abort_tilt = nb::cast<double>(d["abort_tilt"]);
  c.solver_error_ticks = nb::cast<int>(d["solver_error_ticks"]);
  c.arm_yield_residual = nb::cast<double>(d["arm_yield_residual"]);
  c.arm_yield_error_m = nb::cast<double>(d["arm_yield_error_m"]);
  c.arm_yield_error_rad = nb::cast<double>(d["arm_yield_error_rad"]);
  nb::dict p = nb::borrow<nb::dict>(d["payload"]);
  c.payload.enabled = nb::cast<bool>(p["enabled"]);
  c.payload.until_s = nb::cast<double>(p["until_s"]);
  c.payload.observer_gain = nb::cast<double>(p["observer_gain"]);
  c.payload.time_constant_s = nb::cast<double>(p["time_constant_s"]);
  c.payload.max_mass_kg = nb::cast<double>(p["max_mass_kg"]);
  c.payload.max_offset_m = nb::cast<double>(p["max_offset_m"]);
  return c;
}

struct PyCore {
  std::unique_ptr<WholeBodyCore> core;
  WbcOutput out;
  VectorXd q, u;
  PyCore(const std::string& xml, const nb::dict& index, const nb::dict& config) {
    RobotIndex ix = robot_index(index);
    try {
      core.reset(new WholeBodyCore(xml, ix, wbc_config(config)));
    } catch (const std::invalid_argument& e) {
      throw nb::value_error(e.what());
    }
    q.setZero(ix.nq);
    u.setZero(ix.nv);
  }
  int mem_size() const { return core->layout().size; }
  nb::object new_memory() const {
    VectorXd m(mem_size());
    core->initial_memory(m.data());
    return to_numpy(m, true);
  }
  // (tau, wrenches, udot, task_errors, tau_demand) stacked in one new array: one allocation per tick
  nb::tuple output(const VectorXd& mem) const {
    VectorXd flat(out.tau.size() + out.wrenches.size() + out.udot.size() + out.task_errors.size() +
                  out.tau_demand.size());
    flat << out.tau, out.wrenches, out.udot, out.task_errors, out.tau_demand;
    nb::object paths = nb::none(), times = nb::none();
    if (!out.paths.empty()) {
      nb::list p, t;
      for (const auto& s : out.paths) p.append(s);
      for (double x : out.level_times) t.append(x);
      paths = p;
      times = t;
    }
    return nb::make_tuple(to_numpy(flat, true), out.status, out.message, out.solve_time_s, out.clamped,
                          nb::make_tuple(out.t_terms, out.t_tasks, out.t_solve, out.t_total), times, paths,
                          to_numpy(mem, true));
  }
  CArray memory_arg(nb::handle memory) const { return array(memory, "memory", 1, mem_size(), -1, true); }
  nb::tuple step(nb::handle qh, nb::handle uh, nb::handle refs, nb::handle tau_measured, nb::handle now,
                 nb::handle memory) {
    const RobotIndex& ix = core->index();
    CArray qa = array(qh, "q", 1, ix.nq, -1, false), ua = array(uh, "u", 1, ix.nv, -1, false);
    CArray ra = array(refs, "refs", 1, References::kSize, -1, false);
    CArray ma = memory_arg(memory);
    CArray ta;
    const double* tau = nullptr;
    if (!tau_measured.is_none()) {
      ta = array(tau_measured, "tau_measured", 1, ix.n_joints(), -1, false);
      tau = ta.data();
    }
    const bool now_given = !now.is_none();
    const double t_now = now_given ? nb::cast<double>(now) : 0.0;
    q = vec(qa);
    u = vec(ua);
    VectorXd mem(mem_size());
    core->step(q, u, ra.data(), tau, t_now, now_given, ma.data(), mem.data(), out);
    return output(mem);
  }
  nb::tuple fallback(nb::handle qh, nb::handle uh, const std::string& message, nb::handle memory) {
    const RobotIndex& ix = core->index();
    CArray ma = memory_arg(memory);
    VectorXd mem(mem_size());
    if (qh.is_none() || uh.is_none()) {
      core->fallback(nullptr, nullptr, message, ma.data(), mem.data(), out);
    } else {
      CArray qa = array(qh, "q", 1, ix.nq), ua = array(uh, "u", 1, ix.nv);
      q = vec(qa);
      u = vec(ua);
      core->fallback(&q, &u, message, ma.data(), mem.data(), out);
    }
    return output(mem);
  }
};

void bind_wbc(nb::module_& m) {
  nb::class_<PyCore>(m, "WholeBodyCore")
      .def(nb::init<const std::string&, const nb::dict&, const nb::dict&>(), "urdf_xml"_a, "index"_a, "config"_a)
      .def("step", &PyCore::step, "q"_a, "u"_a, "refs"_a, "tau_measured"_a.none(), "now"_a.none(), "memory"_a,
           "One pure tick: returns ([tau; wrenches; udot; task_errors], status, message, solve_time_s, clamped, "
           "(t_terms, t_tasks, t_solve, t_total), level_times | None, paths | None, memory_out)")
      .def("fallback", &PyCore::fallback, "q"_a.none(), "u"_a.none(), "message"_a, "memory"_a,
           "The safe output alone (same tuple as step)")
      .def("initial_memory", &PyCore::new_memory)
      .def("payload_wants_update",
           [](const PyCore& s, nb::handle memory, double now) {
             CArray ma = s.memory_arg(memory);
             return s.core->payload_wants_update(ma.data(), now);
           },
           "memory"_a, "now"_a)
      .def_prop_ro("memory_size", &PyCore::mem_size)
      .def_prop_ro("memory_layout",
                   [](const PyCore& s) {
                     std::vector<std::pair<std::string, std::pair<int, int>>> out;
                     for (const auto& f : s.core->layout().fields) out.push_back({f.name, {f.offset, f.size}});
                     return out;
                   })
      .def_prop_ro("cached_structures", [](const PyCore& s) { return s.core->cached_structures(); });
  m.def("task_names", []() {
    std::vector<std::string> out;
    for (const Task* t : task_registry()) out.push_back(t->name());
    return out;
  });
}

}  // namespace alma::py
