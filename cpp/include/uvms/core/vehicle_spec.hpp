// The vehicle file (config/vehicle_*.yaml; config/README.md says where every number comes from) read
// once, by one schema, into plain data that every component takes: the kinematic model (UvmsModel: arms,
// cameras, start; it loads the URDFs and checks postures and full actuation), the vehicle layer
// (thrusters, dynamics and velocity_controller for allocation and the body-velocity controller) and,
// through the same keys, the Python HIL simulator (uvms.hil.vehicle_file).
//
// Schema (every key checked; unknown or duplicated keys, wrong types or sizes, non-finite or absurd
// numbers are errors "FILE: KEY: problem"). Units SI, body frame <v> (x forward, y starboard, z down),
// rpy in radians, R = Rz(yaw) Ry(pitch) Rx(roll):
//   name: string (default "uvms")
//   arms: 1 or 2 of {name, urdf (relative to the file), base_link, tip_link,
//                    mount {xyz, rpy}, tool {xyz, rpy}, q0 [n]}
//   cameras: list of {name, pose {xyz, rpy}, half_fov (0, pi/2)}
//   start: {position [3], rpy [3]}                       vehicle pose in the world (NED)
//   dynamics: {mass, inertia 3x3 (symmetric positive definite), added_mass [6], linear_damping [6],
//              quadratic_damping [6], weight, buoyancy, centre_of_gravity [3], centre_of_buoyancy [3],
//              water_density (default 1025)}
//   thrusters: non-empty list of {name, position, direction, max_thrust_forward, max_thrust_reverse,
//              curve {speed, thrust}, time_constant (default 0)}
//   velocity_controller: {kp [6], ki [6], integral_limit [6], bandwidth, max_dt}   (vehicle/config.hpp)
// Sections are optional here; a component that needs one (the model: arms; the vehicle layer: dynamics
// and thrusters) says so naming the file. Positions on <v> are within +-kMaxVehicleOffset.
#pragma once
#include <cstddef>
#include <optional>
#include <string>
#include <vector>

#include "uvms/core/config_map.hpp"
#include "uvms/core/types.hpp"

namespace uvms {

inline constexpr double kMaxVehicleOffset = 100.0;  // m: any point of the vehicle from its origin

struct ArmSpec {
  std::string name;
  std::string urdf_file;  // resolved against the vehicle file's directory
  std::string base_link, tip_link;
  Isometry vTb = Isometry::Identity();  // arm mount on the vehicle
  Isometry eTt = Isometry::Identity();  // tool / grasped-object frame on the end effector
  Vector q0;                            // as written; empty if not given (the model checks its size)
};

struct CameraModel {
  std::string name;
  Isometry vTc = Isometry::Identity();  // z axis = optical axis
  double half_fov = 0.0;                // [rad], half of the (narrowest) field of view
};

// Rigid-body parameters for the dynamic (HIL) simulator and the vehicle controller. SI units, body frame
// <v>, [linear; angular] order for 6-vectors.
struct VehicleDynamics {
  double mass = 0.0;                             // [kg] rigid-body mass incl. arms
  Matrix3 inertia = Matrix3::Zero();             // [kg m^2] about the centre of gravity, on <v>
  Vector6 added_mass = Vector6::Zero();          // [kg, kg m^2] diagonal of M_A (positive)
  Vector6 linear_damping = Vector6::Zero();      // [N s/m, N m s/rad] diagonal, positive
  Vector6 quadratic_damping = Vector6::Zero();   // [N s^2/m^2, N m s^2/rad^2] diagonal, positive
  double weight = 0.0;                           // [N]
  double buoyancy = 0.0;                         // [N]
  Vector3 centre_of_gravity = Vector3::Zero();   // [m] on <v>
  Vector3 centre_of_buoyancy = Vector3::Zero();  // [m] on <v>
  double water_density = 1025.0;                 // [kg/m^3]
};

struct ThrusterModel {
  std::string name;
  Vector3 position = Vector3::Zero();    // [m] on <v>
  Vector3 direction = Vector3::UnitX();  // unit thrust direction for positive thrust, on <v>
  double max_thrust_forward = 0.0;       // [N] > 0
  double max_thrust_reverse = 0.0;       // [N] > 0 (magnitude)
  // Static thrust-to-speed curve: strictly increasing speed [rad/s] (negative = reverse) and
  // thrust [N], containing (0, 0). Interpolate linearly.
  Vector curve_speed, curve_thrust;
  double time_constant = 0.0;  // [s] first-order motor response
};

// The optional `velocity_controller:` section; entries not given are designed by the vehicle layer.
struct VelocityControllerSpec {
  std::optional<Vector6> kp, ki, integral_limit;
  std::optional<double> bandwidth;  // rad/s, > 0
  std::optional<double> max_dt;     // s
};

struct VehicleSpec {
  std::string source = "<programmatic>";  // the file (or the name given to the text), for messages
  std::string name = "uvms";
  bool has_arms = false;  // `arms:` present (then 1 or 2 entries)
  std::vector<ArmSpec> arms;
  std::vector<CameraModel> cameras;
  Isometry start_pose = Isometry::Identity();
  std::optional<VehicleDynamics> dynamics;
  std::vector<ThrusterModel> thrusters;  // empty: no `thrusters:` section
  std::optional<VelocityControllerSpec> velocity_controller;

  // Throws ConfigError "source: key: problem" (for the checks of the components).
  [[noreturn]] void fail(const std::string& key, const std::string& problem) const;
};

// Read and validate a vehicle file / text (`source` names it, `base_dir` resolves relative URDF paths).
VehicleSpec loadVehicleSpec(const std::string& file);
VehicleSpec loadVehicleSpecString(const std::string& yaml, const std::string& source,
                                  const std::string& base_dir);

// The one check of a static thrust curve (also used for programmatic thruster layouts): strictly
// increasing speeds, non-decreasing thrusts, the point (0, 0), reaching both maximum thrusts. Returns
// nullptr, or the problem with *key set to "curve.speed" or "curve.thrust".
const char* thrustCurveProblem(const double* speed, const double* thrust, std::size_t n, double max_forward,
                               double max_reverse, const char** key) noexcept;

}  // namespace uvms
