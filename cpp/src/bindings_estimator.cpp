// alma._native.StateEstimatorCore: the state estimator's pure tick (memory in, memory out) for
// alma.estimation.native_estimator. Malformed arguments (dtype, shape, a non-finite memory,
// schedule or force) raise naming the argument; a non-finite IMU or encoder SAMPLE is the
// filter's business (rejected, counted, flagged on the status).
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <stdexcept>

#include "alma/arrays.hpp"
#include "alma/estimator_kinematics.hpp"
#include "alma/wbc_bindings.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace alma::py {

template <class T>
static T param(const nb::dict& d, const char* key) {
  if (!d.contains(key))
    throw nb::key_error((std::string("estimator params: missing '") + key + "'").c_str());
  return nb::cast<T>(d[key]);
}

template <int N>
static Eigen::Matrix<double, N, 1> fixed(const nb::dict& d, const char* key) {
  auto v = param<std::vector<double>>(d, key);
  if (v.size() != static_cast<std::size_t>(N))
    throw nb::value_error(
        (std::string("estimator params: '") + key + "' must have " + std::to_string(N) + " entries")
            .c_str());
  return Eigen::Map<Eigen::Matrix<double, N, 1>>(v.data());
}

static EstimatorParams estimator_params(const nb::dict& d) {
  EstimatorParams p;
  p.dt = param<double>(d, "dt");
  p.g = fixed<3>(d, "g");
  p.q_diag = fixed<kEstNe>(d, "q_diag");
  p.q_foot = param<double>(d, "q_foot");
  p.Rv = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(fixed<9>(d, "Rv").data());
  p.Rp = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(fixed<9>(d, "Rp").data());
  p.sq2 = param<double>(d, "sq2");
  p.sqd2 = param<double>(d, "sqd2");
  p.gate = param<std::vector<double>>(d, "gate");
  p.p0_diag = fixed<kEstNe>(d, "p0_diag");
  p.radius = param<double>(d, "radius");
  p.foot_stiffness = param<double>(d, "foot_stiffness");
  p.ground_sink_rate = param<double>(d, "ground_sink_rate");
  p.ground_compliance = param<double>(d, "ground_compliance");
  p.ground_settling_time = param<double>(d, "ground_settling_time");
  p.stance_force_threshold = param<double>(d, "stance_force_threshold");
  p.stance_force_fraction = param<double>(d, "stance_force_fraction");
  p.robot_weight = param<double>(d, "robot_weight");
  p.uncertain_trust = param<double>(d, "uncertain_trust");
  p.trust_ramp_s = param<double>(d, "trust_ramp_s");
  p.slip_gate = param<double>(d, "slip_gate");
  p.divergence_ticks = param<int>(d, "divergence_ticks");
  p.divergence_velocity_sigma = param<double>(d, "divergence_velocity_sigma");
  p.divergence_attitude_sigma = param<double>(d, "divergence_attitude_sigma");
  p.max_xy_sigma = param<double>(d, "max_xy_sigma");
  p.max_yaw_sigma = param<double>(d, "max_yaw_sigma");
  return p;
}

// A (rows, 3, 3) float64 array (entries may be non-finite: a sample).
static CArray array3(nb::handle h, const char* name, long rows) {
  const std::string msg = std::string("argument '") + name + "' must have shape (" +
                          std::to_string(rows) + ", 3, 3), got " + describe(h);
  CArray a;
  if (!nb::try_cast(h, a, false)) return array(h, name, 3, rows, -1, false);  // (raises: the dtype)
  if (a.ndim() != 3 || static_cast<long>(a.shape(0)) != rows) throw nb::value_error(msg.c_str());
  if (a.shape(1) != 3 || a.shape(2) != 3) throw nb::value_error(msg.c_str());
  return a;
}

static nb::object numpy3(const double* data, std::size_t n0, std::size_t n1, std::size_t n2) {
  const std::size_t size = n0 * n1 * (n2 == 0 ? 1 : n2);  // n2 = 0: a 2-D (n0, n1) array
  double* buf = new double[size];
  std::copy(data, data + size, buf);
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  std::size_t shape[3] = {n0, n1, n2};
  return nb::cast(nb::ndarray<nb::numpy, double>(buf, n2 == 0 ? 2 : 3, shape, owner));
}

struct PyEstimator {
  std::unique_ptr<StateEstimatorCore> core;
  std::unique_ptr<LegKinematicsPin> kin;
  EstimatorOutput out;
  int n = 0;
  double foot_p[3 * kLegs], foot_J[9 * kLegs], foot_Jw[9 * kLegs];

  PyEstimator(const nb::dict& params, nb::handle R_BS, nb::handle p_BS,
              const std::vector<std::vector<int>>& leg_joints, int n_joints, nb::handle urdf_xml,
              nb::handle index)
      : n(n_joints) {
    CArray R = array(R_BS, "R_BS", 2, 3, 3), p = array(p_BS, "p_BS", 1, 3);
    if (leg_joints.size() != static_cast<std::size_t>(kLegs))
      throw nb::value_error("argument 'leg_joints' must list 4 legs of 3 joints");
    StateEstimatorCore::LegJoints legs;
    for (int i = 0; i < kLegs; ++i) {
      if (leg_joints[i].size() != 3)
        throw nb::value_error("argument 'leg_joints' must list 4 legs of 3 joints");
      for (int j = 0; j < 3; ++j) legs[i][j] = leg_joints[i][j];
    }
    try {
      core.reset(new StateEstimatorCore(estimator_params(params), mat(R), vec(p), legs, n_joints));
      if (!urdf_xml.is_none()) {
        RobotIndex ix = robot_index(nb::borrow<nb::dict>(index));
        if (ix.n_joints() != n_joints)
          throw std::invalid_argument("index: joint count differs from n_joints");
        kin.reset(new LegKinematicsPin(nb::cast<std::string>(urdf_xml), ix, legs));
      }
    } catch (const std::invalid_argument& e) {
      throw nb::value_error(e.what());
    }
  }
  int mem_size() const { return core->layout().size; }
  CArray memory_arg(nb::handle memory) const {
    return array(memory, "memory", 1, mem_size(), -1, true);
  }

  nb::tuple result(const VectorXd* mem) {
    nb::object m = mem ? to_numpy(*mem, true) : nb::none();
    return nb::make_tuple(m, to_numpy(out.q, true), to_numpy(out.v, true),
                          to_numpy(out.covariance_diagonal, true), to_numpy(out.status, true));
  }

  nb::tuple run(nb::handle memory, nb::handle imu, nb::handle qd_j, const double* p,
                const double* J, const double* Jw, nb::handle schedule, nb::handle force_z,
                CArray& qa) {
    CArray ma = memory_arg(memory);
    CArray ia = array(imu, "imu", 1, 6, -1, false);
    CArray va = array(qd_j, "joint_velocities", 1, n, -1, false);
    CArray sa = array(schedule, "contact_schedule", 1, kLegs);
    CArray fa = array(force_z, "foot_force_z", 1, kLegs);
    EstimatorSample u{ia.data(), qa.data(), va.data(), p, J, Jw, sa.data(), fa.data()};
    VectorXd mem(mem_size());
    core->step(ma.data(), u, mem.data());
    core->output(mem.data(), out);
    return result(&mem);
  }

  nb::tuple step(nb::handle memory, nb::handle imu, nb::handle q_j, nb::handle qd_j,
                 nb::handle foot_positions, nb::handle foot_jacobians,
                 nb::handle foot_rotational_jacobians, nb::handle schedule, nb::handle force_z) {
    CArray qa = array(q_j, "joint_positions", 1, n, -1, false);
    CArray pa = array(foot_positions, "foot_positions", 2, kLegs, 3, false);
    CArray ja = array3(foot_jacobians, "foot_jacobians", kLegs);
    CArray wa = array3(foot_rotational_jacobians, "foot_rotational_jacobians", kLegs);
    return run(memory, imu, qd_j, pa.data(), ja.data(), wa.data(), schedule, force_z, qa);
  }

  // The same tick with the leg kinematics computed here (Pinocchio) from the encoders.
  nb::tuple step_encoders(nb::handle memory, nb::handle imu, nb::handle q_j, nb::handle qd_j,
                          nb::handle schedule, nb::handle force_z) {
    if (!kin)
      throw nb::value_error("this StateEstimatorCore was built without a model (urdf_xml, index)");
    CArray qa = array(q_j, "joint_positions", 1, n, -1, false);
    bool ok = true;
    for (int k = 0; k < n; ++k) ok = ok && std::isfinite(qa.data()[k]);
    if (ok) {
      kin->compute(qa.data(), foot_p, foot_J, foot_Jw);
    } else {  // a rejected encoder sample: no kinematics
      std::fill(foot_p, foot_p + 3 * kLegs, std::nan(""));
      std::fill(foot_J, foot_J + 9 * kLegs, std::nan(""));
      std::fill(foot_Jw, foot_Jw + 9 * kLegs, std::nan(""));
    }
    return run(memory, imu, qd_j, foot_p, foot_J, foot_Jw, schedule, force_z, qa);
  }

  nb::tuple leg_kinematics(nb::handle q_j) {
    if (!kin)
      throw nb::value_error("this StateEstimatorCore was built without a model (urdf_xml, index)");
    CArray qa = array(q_j, "joint_positions", 1, n);
    kin->compute(qa.data(), foot_p, foot_J, foot_Jw);
    return nb::make_tuple(numpy3(foot_p, kLegs, 3, 0), numpy3(foot_J, kLegs, 3, 3),
                          numpy3(foot_Jw, kLegs, 3, 3));
  }

  nb::object initial_memory(nb::handle q0, nb::handle v0) const {
    CArray qa = array(q0, "q0", 1, 7 + n), va = array(v0, "v0", 1, 6 + n);
    VectorXd m(mem_size());
    core->initial_memory(qa.data(), va.data(), m.data());
    return to_numpy(m, true);
  }

  nb::tuple output(nb::handle memory) {
    CArray ma = memory_arg(memory);
    core->output(ma.data(), out);
    return nb::make_tuple(to_numpy(out.q, true), to_numpy(out.v, true),
                          to_numpy(out.covariance_diagonal, true), to_numpy(out.status, true));
  }
};

static std::vector<std::pair<std::string, std::pair<int, int>>> fields(
    const std::vector<EstimatorLayout::Field>& fs) {
  std::vector<std::pair<std::string, std::pair<int, int>>> out;
  for (const auto& f : fs) out.push_back({f.name, {f.offset, f.size}});
  return out;
}

void bind_estimator(nb::module_& m) {
  nb::class_<PyEstimator>(m, "StateEstimatorCore")
      .def(nb::init<const nb::dict&, nb::handle, nb::handle, const std::vector<std::vector<int>>&,
                    int, nb::handle, nb::handle>(),
           "params"_a, "R_BS"_a, "p_BS"_a, "leg_joints"_a, "n_joints"_a,
           "urdf_xml"_a.none() = nb::none(), "index"_a.none() = nb::none())
      .def("step", &PyEstimator::step, "memory"_a, "imu"_a, "joint_positions"_a,
           "joint_velocities"_a, "foot_positions"_a, "foot_jacobians"_a,
           "foot_rotational_jacobians"_a, "contact_schedule"_a, "foot_force_z"_a,
           "One pure tick: (memory_out, q, v, covariance_diagonal, status)")
      .def("step_encoders", &PyEstimator::step_encoders, "memory"_a, "imu"_a, "joint_positions"_a,
           "joint_velocities"_a, "contact_schedule"_a, "foot_force_z"_a,
           "One pure tick, the leg kinematics from the encoders: (memory_out, q, v, "
           "covariance_diagonal, status)")
      .def("leg_kinematics", &PyEstimator::leg_kinematics, "joint_positions"_a,
           "(foot centres in B (4, 3), their leg Jacobians (4, 3, 3), angular-velocity Jacobians "
           "(4, 3, 3))")
      .def("initial_memory", &PyEstimator::initial_memory, "q0"_a, "v0"_a)
      .def("output", &PyEstimator::output, "memory"_a,
           "(q, v, covariance_diagonal, status) of a memory")
      .def_prop_ro("memory_size", &PyEstimator::mem_size)
      .def_prop_ro("memory_layout",
                   [](const PyEstimator& s) { return fields(s.core->layout().fields); })
      .def_prop_ro("book_layout",
                   [](const PyEstimator& s) { return fields(s.core->layout().book_fields); })
      .def_prop_ro("status_names", [](const PyEstimator&) { return estimator_status_names(); })
      .def_prop_ro("has_kinematics", [](const PyEstimator& s) { return static_cast<bool>(s.kin); });
}

}  // namespace alma::py
