// UVMS kinematic model (algorithm.md section 4, dual arm section 6), Pinocchio style:
//   UvmsModel  immutable, built and validated at configuration from the vehicle YAML;
//   UvmsState  q (all arms stacked, arm a first) and the vehicle pose wTv (NED world);
//   UvmsData   preallocated per-cycle results of updateKinematics (no heap allocation in the cycle).
// System velocity ydot = [qdot_a; (qdot_b;) nu; omega]: arms first, vehicle body twist last (6 columns
// starting at UvmsModel::vehicleColumn()). Twists [linear; angular]; Jacobians project on <w>.
#pragma once
#include <kdl/chain.hpp>
#include <string>
#include <vector>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/core/vehicle_spec.hpp"

namespace uvms {

struct ArmModel {
  std::string name;
  std::string urdf_file, base_link, tip_link;
  KDL::Chain chain;  // one segment per revolute joint, base_link -> tip_link (<b> -> <e>)
  std::vector<std::string> joint_names;
  int joints = 0;                       // n
  int column = 0;                       // first column of this arm in ydot (and first index in UvmsState::q)
  Vector q_min, q_max, qdot_max;        // URDF limits [rad], [rad/s]
  Vector q0;                            // nominal start posture [rad]
  Isometry vTb = Isometry::Identity();  // arm mount on the vehicle
  Isometry eTt = Isometry::Identity();  // tool / grasped-object frame on the end effector
  // Precomputed from `chain` at configuration for allocation-free, thread-safe FK: segment i rotates
  // about seg_axis.col(i) through seg_origin.col(i) (components in the segment's root frame) and
  // its tip frame at q_i = 0 is seg_tip[i].
  Eigen::Matrix<double, 3, Eigen::Dynamic> seg_origin, seg_axis;
  std::vector<Isometry> seg_tip;
};

// CameraModel, VehicleDynamics and ThrusterModel are plain data of the vehicle file:
// uvms/core/vehicle_spec.hpp.

class UvmsModel {
 public:
  // Load and validate a vehicle YAML (schema: uvms/core/vehicle_spec.hpp). Relative URDF paths resolve
  // against the YAML's directory. Throws std::invalid_argument "FILE: KEY: problem" on any error
  // (unknown or duplicate key, wrong type or size, absurd number, inverted limits, URDF problems, a
  // thruster layout that does not actuate all six axes).
  static UvmsModel fromYamlFile(const std::string& path);
  // Same from text; `source` names it in messages, `base_dir` resolves relative URDF paths.
  static UvmsModel fromYamlString(const std::string& yaml, const std::string& source,
                                  const std::string& base_dir);
  // From an already read vehicle file: loads the URDFs and checks what needs them (q0 within the
  // limits, the closed chain of two arms) and full actuation of the thrusters. Requires `arms`.
  static UvmsModel fromSpec(const VehicleSpec& spec);
  // Programmatic construction (tests): validates like the loader.
  UvmsModel(std::string name, std::vector<ArmModel> arms, std::vector<CameraModel> cameras);
  UvmsModel() = default;

  const std::string& name() const { return name_; }
  const std::string& source() const { return source_; }
  int numArms() const { return static_cast<int>(arms_.size()); }
  const ArmModel& arm(int i) const { return arms_[static_cast<std::size_t>(i)]; }
  const std::vector<ArmModel>& arms() const { return arms_; }
  int armIndex(const std::string& name) const;  // -1 if unknown
  const std::vector<CameraModel>& cameras() const { return cameras_; }
  int cameraIndex(const std::string& name) const;  // -1 if unknown
  int nq() const { return nq_; }                   // total arm joints
  int dof() const { return nq_ + 6; }              // columns of ydot
  int vehicleColumn() const { return nq_; }        // first vehicle column in ydot
  Vector qMin() const;                             // stacked limits (configuration-time helpers)
  Vector qMax() const;
  Vector qdotMax() const;

  // Shipped start: stacked q0 and vehicle pose (`start:` section; identity pose if absent).
  const Vector& q0() const { return q0_; }
  const Isometry& startPose() const { return start_pose_; }

  bool hasDynamics() const { return spec_.dynamics.has_value(); }
  const VehicleDynamics& dynamics() const;  // zeros if the file has no `dynamics:` section
  const std::vector<ThrusterModel>& thrusters() const { return spec_.thrusters; }
  // The vehicle file this model was built from (the vehicle layer takes its actuation from it).
  const VehicleSpec& spec() const { return spec_; }

 private:
  void finalise(const std::string& ctx);
  std::string name_, source_;
  std::vector<ArmModel> arms_;
  std::vector<CameraModel> cameras_;
  int nq_ = 0;
  Vector q0_;
  Isometry start_pose_ = Isometry::Identity();
  VehicleSpec spec_;
};

struct UvmsState {
  Vector q;                             // nq, arm a then arm b
  Isometry wTv = Isometry::Identity();  // vehicle pose in NED world
  UvmsState() = default;
  explicit UvmsState(const UvmsModel& model);  // q = q0, wTv = start pose
};

struct ArmData {
  Isometry bTe, wTb, wTe, wTt;  // poses
  Matrix bJe;                   // 6 x n geometric Jacobian of <e> w.r.t. <b>, on <b>, [lin; ang]
  Matrix J;   // 6 x n arm tool Jacobian R6(wRv) Phi(v r_et) R6(vRb) bJe, on <w>, at the origin of <t>
  Matrix6 S;  // 6 x 6 vehicle tool Jacobian R6(wRv) Phi(v r_vt)
  Matrix Jt;  // 6 x dof full tool Jacobian: J in the arm's columns, S in the vehicle columns
  // workspace: joint origins and axes on <b> (3 x n)
  Eigen::Matrix<double, 3, Eigen::Dynamic> joint_origin, joint_axis;
};

struct CameraData {
  Isometry wTc;  // camera pose
  Matrix J;      // 6 x dof twist Jacobian of <c> (linear velocity of its origin, angular) on <w>
};

struct UvmsData {
  explicit UvmsData(const UvmsModel& model);
  UvmsData() = default;
  UvmsState state;  // input of updateKinematics
  Matrix3 wRv;      // = state.wTv.linear()
  Matrix Jv;        // 6 x dof twist Jacobian of <v> at its origin on <w>: [0 R6(wRv)]
  std::vector<ArmData> arm;
  std::vector<CameraData> camera;
};

// Computes every pose and Jacobian in `data` from data.state. No heap allocation, no exceptions.
// Non-finite or wrongly sized state -> NonFiniteInput / SizeMismatch and zeroed Jacobians.
Status updateKinematics(const UvmsModel& model, UvmsData& data) noexcept;
// Copies `state` into data.state (no allocation when sizes match) and updates.
Status updateKinematics(const UvmsModel& model, const UvmsState& state, UvmsData& data) noexcept;

// 3 x dof Jacobian of a point fixed on the vehicle at v r_vc: [0, wRv, -wRv [v r_vc]x].
Status vehiclePointJacobian(const UvmsModel& model, const UvmsData& data, const Vector3& v_r_vc,
                            MatrixRef out) noexcept;

// Closed-chain error of the grasped object (two arms): [p_t(a) - p_t(b); rho(R_t(b), R_t(a))] on <w>.
Vector6 closedChainError(const UvmsData& data) noexcept;

// Vehicle pose that puts arm `arm`'s tool frame at wTt with the arm joints at q (nq, all arms):
// wTv = wTt (vTb bTe(q) eTt)^-1. Configuration-time helper (start poses, placing a second vehicle on a
// shared object); allocates. Throws std::invalid_argument on a bad size, index or non-finite input.
Isometry vehiclePoseForToolPose(const UvmsModel& model, const Vector& q, const Isometry& wTt, int arm = 0);

// Kinematic step of section 4: q += qdot dt; p += wRv nu dt; wRv <- orthonormalise(wRv exp([omega]x dt)).
// Non-finite or wrongly sized ydot, or dt < 0 -> state unchanged and an error status.
Status integrate(const UvmsModel& model, UvmsState& state, ConstVectorRef ydot, double dt) noexcept;

}  // namespace uvms
