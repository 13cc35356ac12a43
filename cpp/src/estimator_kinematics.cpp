// The state estimator's leg kinematics (the estimator's only Pinocchio translation unit).
// Pinocchio's free flyer at the origin, q_p = [0, 0, 0, (0, 0, 0, 1), q_j permuted]; a foot's
// sphere centre P = F + R_WF p_F moves at v_P = v_F + ω_F × (R_WF p_F), so its Jacobian is
// J_v − [R_WF p_F]× J_ω in the world-aligned frame (= B here), columns of the leg's joints.
#include "alma/estimator_kinematics.hpp"

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/parsers/urdf.hpp>
#include <pinocchio/spatial/skew.hpp>
#include <stdexcept>

namespace alma {

namespace pin = pinocchio;

struct LegKinematicsPin::Impl {
  pin::Model model;
  std::unique_ptr<pin::Data> data;
  std::vector<pin::FrameIndex> feet;
  std::vector<int> pin_q;                      // joint -> Pinocchio q index
  std::array<std::array<int, 3>, kLegs> cols;  // leg joint -> Pinocchio v column
  VectorXd q_p;
  Eigen::Matrix<double, 6, Eigen::Dynamic> Jframe;
  Vector3d p_F;
};

LegKinematicsPin::LegKinematicsPin(const std::string& urdf_xml, const RobotIndex& index,
                                   const StateEstimatorCore::LegJoints& legs)
    : impl_(new Impl) {
  Impl& I = *impl_;
  pin::urdf::buildModelFromXML(urdf_xml, pin::JointModelFreeFlyer(), I.model);
  I.data.reset(new pin::Data(I.model));
  if (I.model.nq != index.nq || I.model.nv != index.nv)
    throw std::invalid_argument("Pinocchio model has nq " + std::to_string(I.model.nq) + ", nv " +
                                std::to_string(I.model.nv) + "; Drake's has " +
                                std::to_string(index.nq) + ", " + std::to_string(index.nv));
  std::vector<int> pin_v;
  for (const std::string& name : index.joint_names) {
    if (!I.model.existJointName(name))
      throw std::invalid_argument("Pinocchio model has no joint '" + name + "'");
    const auto id = I.model.getJointId(name);
    if (I.model.joints[id].nq() != 1 || I.model.joints[id].nv() != 1)
      throw std::invalid_argument("joint '" + name + "' is not a 1-DOF joint in Pinocchio");
    I.pin_q.push_back(I.model.joints[id].idx_q());
    pin_v.push_back(I.model.joints[id].idx_v());
  }
  if (index.foot_frames.size() != static_cast<std::size_t>(kLegs))
    throw std::invalid_argument("leg kinematics: 4 foot frames expected");
  for (const auto& f : index.foot_frames) {
    if (!I.model.existFrame(f))
      throw std::invalid_argument("Pinocchio model has no frame '" + f + "'");
    I.feet.push_back(I.model.getFrameId(f));
  }
  for (int i = 0; i < kLegs; ++i)
    for (int j = 0; j < 3; ++j) {
      const int k = legs[i][j];
      if (k < 0 || k >= static_cast<int>(pin_v.size()))
        throw std::invalid_argument("leg kinematics: a leg joint index is out of range");
      I.cols[i][j] = pin_v[k];
    }
  I.q_p = pin::neutral(I.model);
  I.q_p.head<7>() << 0, 0, 0, 0, 0, 0, 1;
  I.Jframe.setZero(6, I.model.nv);
  I.p_F = Vector3d(index.foot_sphere_center[0], index.foot_sphere_center[1],
                   index.foot_sphere_center[2]);
}

LegKinematicsPin::~LegKinematicsPin() = default;

void LegKinematicsPin::compute(const double* q_j, double* p, double* J, double* Jw) {
  Impl& I = *impl_;
  const pin::Model& m = I.model;
  pin::Data& d = *I.data;
  for (std::size_t k = 0; k < I.pin_q.size(); ++k) I.q_p[I.pin_q[k]] = q_j[k];
  pin::computeJointJacobians(m, d, I.q_p);  // (placements oMi and the joint Jacobians)
  for (int i = 0; i < kLegs; ++i) {
    const auto fid = I.feet[i];
    pin::updateFramePlacement(m, d, fid);
    const pin::SE3& X = d.oMf[fid];
    const Vector3d r = X.rotation() * I.p_F;
    I.Jframe.setZero();
    pin::getFrameJacobian(m, d, fid, pin::LOCAL_WORLD_ALIGNED, I.Jframe);
    const Matrix3d S = pin::skew(r);
    Eigen::Map<Vector3d>(p + 3 * i) = X.translation() + r;
    for (int j = 0; j < 3; ++j) {
      const auto c = I.Jframe.col(I.cols[i][j]);
      const Vector3d jv = c.head<3>() - S * c.tail<3>();
      const Vector3d jw = c.tail<3>();
      for (int a = 0; a < 3; ++a) {
        J[9 * i + 3 * a + j] = jv[a];
        Jw[9 * i + 3 * a + j] = jw[a];
      }
    }
  }
}

}  // namespace alma
