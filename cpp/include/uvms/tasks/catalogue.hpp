// The task catalogue of algorithm.md sections 5.1-5.9 and 6. Each task has a parameter struct whose
// defaults are those of section 5 (every threshold, band, gain and saturation configurable) and a
// factory; the YAML type name of each is given next to it. The same factories back the registry.
//
// Inequality tasks compute the internal activation first, then the target and reference (3.1).
// Saturation "saturation" of scalar tasks bounds |xdot_bar| (infinity = none); vector references use
// the direction-preserving Sat of 1.4.
#pragma once
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "uvms/tasks/task.hpp"

namespace uvms::tasks {

inline constexpr double kNoSaturation = std::numeric_limits<double>::infinity();

// "joint_limits" (5.1): rows = joints of the arm; J = [0 .. I (arm columns) .. 0]. Interval rows: the
// target is q_lo + band while the lower bell is active, q_hi - band while the upper one is; a row with no
// active bell has no target and reports error 0.
// Soft bounds q_lo = q_min + margin, q_hi = q_max - margin from the model's (URDF) limits.
struct JointLimitsParams {
  int arm = 0;
  double margin = 0.05;     // rad inside the physical limits
  double band = 0.25;       // beta [rad]
  double gain = 1.0;        // gamma [1/s]
  double saturation = 0.5;  // rad/s
};

// "manipulability" (5.2): 1 row, mu = sqrt(det(Je Je^T)) of the arm's geometric Jacobian bJe
// (variant Full: 6xn; variant Position: linear rows only, 3xn). Analytic gradient
// dmu/dq_k = mu tr(dJe/dq_k Je^#) with the exact derivative of the geometric Jacobian (revolute joints).
// At an exactly singular Jacobian (Je Je^T not positive definite) mu = 0 and the gradient is reported as 0;
// the task activates from mu_m + band on, so it keeps the arm away from that point.
// Threshold mu_m = min if min > 0, else min_ratio * mu(nominal) (nominal: the arm's q0 from the
// vehicle YAML when empty); band = band_ratio * mu_m if band <= 0.
struct ManipulabilityParams {
  enum class Variant { Full, Position };
  int arm = 0;
  Variant variant = Variant::Full;
  double min = 0.0;
  double min_ratio = 0.4;
  Vector nominal;  // joint positions of the nominal posture q0 (size = arm joints or empty)
  double band = 0.0;
  double band_ratio = 0.3;
  double gain = 0.5;
  double saturation = kNoSaturation;
};

// "horizontal_attitude" (5.3): 1 row, tilt = angle(z_w, z_v) <= max; band [max - band, max].
struct HorizontalAttitudeParams {
  double max = 0.2;
  double band = 0.1;
  double gain = 0.5;
  double saturation = kNoSaturation;
};

// "camera_centring_transport" (5.4; default targets {goal}) and "camera_centring_positioning" (5.5;
// default targets {goal, object}): one row per target, the line-of-sight angle between the camera's
// optical axis (its z axis) and the target, <= cone. The object target moves with the arm(s): its point
// Jacobian is the linear part of the object Jacobian. cone = cone_ratio * half_fov when cone <= 0.
struct CameraCentringParams {
  enum class Target { Goal, Object };
  std::string camera;           // camera name in the vehicle description
  std::vector<Target> targets;  // empty -> the default of the task type
  double cone = 0.0;            // rad; <= 0 -> cone_ratio * half_fov of the camera (vehicle YAML)
  double cone_ratio = 0.8;
  double band = 0.1;
  double gain = 0.5;
  double saturation = kNoSaturation;
};

// "camera_height_distance" (5.6): row 0 height h = u_up^T (p_p - p_g) >= height_min,
// row 1 horizontal distance d_h = |Pi (p_p - p_g)| <= distance_max (NED, u_up = -e3).
struct CameraHeightDistanceParams {
  std::string camera;
  double height_min = 0.8;
  double height_band = 0.2;
  double distance_max = 0.5;
  double distance_band = 0.2;
  double gain = 0.5;
  double saturation = kNoSaturation;
};

// "object_pose" (5.7, 6): 6 rows, equality, e = [p_g - p_o; rho(R_o, R_g)], reference
// [Sat(gp e_p, max_linear); Sat(go e_o, max_angular)]. J = [J S] (one arm) or [Ja/2 Jb/2 S_o]
// (the average over `arms` of the arm Jacobians plus S_o); the object pose is the average position and
// the arm-a orientation (exact while the grasp constraint holds).
struct ObjectPoseParams {
  std::vector<int> arms;  // empty -> every arm of the model
  double gain_position = 0.3;
  double gain_orientation = 0.3;
  double max_linear = 0.25;   // m/s
  double max_angular = 0.15;  // rad/s
};

// "vehicle_motion_minimality" (5.8): equality, reference 0; 6 rows J = [0 I6], or 3 rows [0 I3 0]
// with linear_only.
struct VehicleMotionMinimalityParams {
  bool linear_only = false;
};

// "vehicle_distance" (5.9): one row per partner slot (context.partner_position[0..partners-1]),
// d >= d_min, partner treated as static. d_min = min if min > 0, else min_ratio * d(0) where d(0) is
// latched at the first update that sees the partner. A row whose partner is absent from the context
// (slot >= num_partners, or partner_missing) is inactive (activation 0, J 0) and its value is 0.
struct VehicleDistanceParams {
  int partners = 1;
  double min = 0.0;
  double min_ratio = 0.6;
  double band = 0.3;
  double gain = 0.5;
  double saturation = kNoSaturation;
};

// "rigid_grasp" (6): 6 rows, equality, J = [Ja -Jb 0] (Jacobians of the object frame through each arm),
// reference -drift_gain (x_a - x_b) with x_a - x_b = [p_o^a - p_o^b; rho(R_o^b, R_o^a)]; drift_gain = 0
// (default) is the paper formulation.
struct RigidGraspParams {
  int arm_a = 0;
  int arm_b = 1;
  double drift_gain = 0.0;
};

// Factories. They validate the parameters against the model and throw std::invalid_argument with a
// message naming the parameter and the problem (the YAML layer prefixes file and key).
std::unique_ptr<Task> makeJointLimits(const std::string& name, const UvmsModel& m,
                                      const JointLimitsParams& p);
std::unique_ptr<Task> makeManipulability(const std::string& name, const UvmsModel& m,
                                         const ManipulabilityParams& p);
std::unique_ptr<Task> makeHorizontalAttitude(const std::string& name, const UvmsModel& m,
                                             const HorizontalAttitudeParams& p);
std::unique_ptr<Task> makeCameraCentring(const std::string& name, const std::string& type, const UvmsModel& m,
                                         const CameraCentringParams& p);
std::unique_ptr<Task> makeCameraHeightDistance(const std::string& name, const UvmsModel& m,
                                               const CameraHeightDistanceParams& p);
std::unique_ptr<Task> makeObjectPose(const std::string& name, const UvmsModel& m, const ObjectPoseParams& p);
std::unique_ptr<Task> makeVehicleMotionMinimality(const std::string& name, const UvmsModel& m,
                                                  const VehicleMotionMinimalityParams& p);
std::unique_ptr<Task> makeVehicleDistance(const std::string& name, const UvmsModel& m,
                                          const VehicleDistanceParams& p);
std::unique_ptr<Task> makeRigidGrasp(const std::string& name, const UvmsModel& m, const RigidGraspParams& p);

}  // namespace uvms::tasks
