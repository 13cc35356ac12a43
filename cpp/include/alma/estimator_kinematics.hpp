// The state estimator's leg kinematics in Pinocchio, on the very URDF the Drake plant loads:
// the caller's share of a tick (alma.estimation.estimator_layout.EstimatorInputs) from the
// encoders alone, with the base at the origin (so world = base frame B).
#pragma once

#include <memory>
#include <string>

#include "alma/estimator.hpp"

namespace alma {

class LegKinematicsPin {
 public:
  // `index`: names and Drake indices from RobotModel; `legs`: each leg's joints in q_j.
  LegKinematicsPin(const std::string& urdf_xml, const RobotIndex& index,
                   const StateEstimatorCore::LegJoints& legs);
  ~LegKinematicsPin();
  LegKinematicsPin(const LegKinematicsPin&) = delete;
  LegKinematicsPin& operator=(const LegKinematicsPin&) = delete;

  // At joint positions q_j (RobotModel.joint_names order), row-major: the foot sphere centres
  // in B (4 × 3), their Jacobians w.r.t. the leg's three joints (4 × 3 × 3) and the foot links'
  // angular-velocity Jacobians (4 × 3 × 3), both in B.
  void compute(const double* q_j, double* p, double* J, double* Jw);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace alma
