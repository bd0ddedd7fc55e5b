// Vehicle actuation configuration from the vehicle YAML (config/vehicle_single.yaml, schema of the model
// loader): `thrusters:` (name, position, direction, max_thrust_forward, max_thrust_reverse, time_constant,
// curve {speed, thrust}) and `dynamics:` (mass, inertia, added_mass, linear_damping, quadratic_damping).
// The velocity controller takes its damping feed-forward from `dynamics` and, unless an optional
// `velocity_controller:` section {kp, ki, integral_limit, bandwidth, max_dt} gives them, its gains from a
// critically damped design of each axis: with M = rigid-body + added mass (diagonal) and bandwidth w
// (default 2 rad/s), Kp = max(0, 2 M w - D_lin) and Ki = M w^2; integral_limit defaults to half the
// largest wrench the thrusters can produce on that axis. Other top-level keys belong to the model
// loader and are ignored here. Loading throws std::invalid_argument with "FILE: key: problem".
#pragma once
#include <string>

#include "uvms/vehicle/thrusters.hpp"
#include "uvms/vehicle/velocity_controller.hpp"

namespace uvms::vehicle {

struct VehicleActuationConfig {
  ThrusterLayout layout;
  VelocityControllerConfig controller;
};

VehicleActuationConfig loadVehicleActuation(const std::string& yaml_file);
// Same from YAML text; `source` names it in messages.
VehicleActuationConfig loadVehicleActuationString(const std::string& yaml, const std::string& source);

constexpr double kDefaultVelocityBandwidth = 2.0;  // rad/s

}  // namespace uvms::vehicle
