// alma._native: the compiled whole-body control core's Python module (nanobind).
// The model and the WBC tick here; the hierarchical QP's own binding in bindings_hqp.cpp.
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>
#include <nanobind/stl/pair.h>

#include <limits>

#include "alma/arrays.hpp"
#include "alma/robot_model.hpp"
#include "alma/wbc_bindings.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace alma::py {

template <class T>
static T item(const nb::dict& d, const char* key) {
  if (!d.contains(key)) throw nb::key_error((std::string("robot index: missing '") + key + "'").c_str());
  return nb::cast<T>(d[key]);
}

RobotIndex robot_index(const nb::dict& d) {
  RobotIndex ix;
  ix.joint_names = item<std::vector<std::string>>(d, "joint_names");
  ix.drake_q = item<std::vector<int>>(d, "drake_q");
  ix.drake_v = item<std::vector<int>>(d, "drake_v");
  ix.actuator = item<std::vector<int>>(d, "actuator");
  ix.legs = item<std::vector<std::string>>(d, "legs");
  ix.foot_frames = item<std::vector<std::string>>(d, "foot_frames");
  auto c = item<std::vector<double>>(d, "foot_sphere_center");
  if (c.size() != 3) throw nb::value_error("robot index: foot_sphere_center must have 3 entries");
  ix.foot_sphere_center = {c[0], c[1], c[2]};
  ix.gripper_frame = item<std::string>(d, "gripper_frame");
  ix.shoulder_frame = item<std::string>(d, "shoulder_frame");
  ix.base_body = item<std::string>(d, "base_body");
  ix.limb_cols = item<std::vector<std::vector<int>>>(d, "limb_cols");
  auto e = item<std::vector<double>>(d, "effort_limit");
  ix.effort_limit = Eigen::Map<VectorXd>(e.data(), static_cast<Eigen::Index>(e.size()));
  if (d.contains("velocity_limit")) {  // (optional: no speed bound without it)
    auto vl = item<std::vector<double>>(d, "velocity_limit");
    ix.velocity_limit = Eigen::Map<VectorXd>(vl.data(), static_cast<Eigen::Index>(vl.size()));
  } else {
    ix.velocity_limit.setConstant(ix.effort_limit.size(), std::numeric_limits<double>::infinity());
  }
  auto qn = item<std::vector<double>>(d, "q_nominal_joints");
  ix.q_nominal_joints = Eigen::Map<VectorXd>(qn.data(), static_cast<Eigen::Index>(qn.size()));
  ix.nq = item<int>(d, "nq");
  ix.nv = item<int>(d, "nv");
  const std::size_t nj = ix.joint_names.size();
  if (ix.drake_q.size() != nj || ix.drake_v.size() != nj || ix.actuator.size() != nj ||
      static_cast<std::size_t>(ix.effort_limit.size()) != nj || static_cast<std::size_t>(ix.q_nominal_joints.size()) != nj ||
      static_cast<std::size_t>(ix.velocity_limit.size()) != nj)
    throw nb::value_error("robot index: per-joint lists must all have one entry per joint");
  if (ix.legs.size() != static_cast<std::size_t>(kLegs) || ix.foot_frames.size() != ix.legs.size() ||
      ix.limb_cols.size() != static_cast<std::size_t>(kLimbs))
    throw nb::value_error("robot index: the core expects 4 legs (LF, RF, LH, RH) and an arm");
  for (std::size_t k = 0; k < nj; ++k)
    if (ix.drake_q[k] < 7 || ix.drake_q[k] >= ix.nq || ix.drake_v[k] < 6 || ix.drake_v[k] >= ix.nv ||
        ix.actuator[k] < 0 || ix.actuator[k] >= static_cast<int>(nj))
      throw nb::value_error("robot index: a joint index is out of range");
  for (const auto& cols : ix.limb_cols)
    for (int col : cols)
      if (col < 6 || col >= ix.nv) throw nb::value_error("robot index: a limb column is out of range");
  return ix;
}

// The model alone (tests: terms against Drake's).
struct NativeModel {
  RobotIndex index;
  std::unique_ptr<RobotModelPin> model;
  Terms t;
  NativeModel(const std::string& xml, const nb::dict& d) : index(robot_index(d)) {
    model.reset(new RobotModelPin(xml, index));
    resize_terms(t, index.nq, index.nv, kLegs);
  }
  nb::dict terms(nb::handle q, nb::handle u) {
    CArray qa = array(q, "q", 1, index.nq), ua = array(u, "u", 1, index.nv);
    model->update(vec(qa), vec(ua), t);
    nb::dict out;
    out["M"] = to_numpy(t.M);
    out["h"] = to_numpy(t.h);
    out["g"] = to_numpy(t.g);
    out["R_WB"] = to_numpy(t.R_WB);
    out["p_WB"] = to_numpy(t.p_WB);
    out["p_com"] = to_numpy(t.p_com);
    out["v_com"] = to_numpy(t.v_com);
    out["J_com"] = to_numpy(t.J_com);
    out["Jdu_com"] = to_numpy(t.Jdu_com);
    out["R_WG"] = to_numpy(t.R_WG);
    out["p_WG"] = to_numpy(t.p_WG);
    out["V_WG"] = to_numpy(t.V_WG);
    out["J_G"] = to_numpy(t.J_G);
    out["Jdu_G"] = to_numpy(t.Jdu_G);
    out["p_WS"] = to_numpy(t.p_WS);
    out["mass"] = t.mass;
    out["J_feet_all"] = to_numpy(t.J_feet);
    out["Jdu_feet_all"] = to_numpy(t.Jdu_feet);
    out["p_feet_all"] = to_numpy(t.p_feet);
    out["v_feet_all"] = to_numpy(t.v_feet);
    return out;
  }
};

}  // namespace alma::py

NB_MODULE(_native, m) {
  using namespace alma::py;
  m.doc() = "ALMA's compiled whole-body control core (Pinocchio, Eigen, eiquadprog)";
  nb::class_<NativeModel>(m, "Model")
      .def(nb::init<const std::string&, const nb::dict&>(), "urdf_xml"_a, "index"_a)
      .def("terms", &NativeModel::terms, "q"_a, "u"_a, "All dynamics terms at Drake's (q, u)")
      .def_prop_ro("pin_q", [](const NativeModel& s) { return s.index.pin_q; })
      .def_prop_ro("pin_v", [](const NativeModel& s) { return s.index.pin_v; })
      .def_prop_ro("mass", [](const NativeModel& s) { return s.model->total_mass(); });
  // (objects alive at interpreter exit, e.g. in lru caches, are not leaks of ours)
  nb::set_leak_warnings(false);
  bind_wbc(m);
  bind_hqp(m);
  bind_estimator(m);
}
