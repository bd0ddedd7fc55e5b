// Vehicle actuation from the vehicle file (config/vehicle_single.yaml; one schema for the whole file,
// uvms/core/vehicle_spec.hpp): the `thrusters:` layout and the body-velocity controller. The controller
// takes its damping feed-forward from `dynamics` and, unless the optional `velocity_controller:` section
// {kp, ki, integral_limit, bandwidth, max_dt} gives them, its gains from a critically damped design of
// each axis: with M = rigid-body + added mass (diagonal) and bandwidth w (default 2 rad/s),
// Kp = max(0, 2 M w - D_lin) and Ki = M w^2; integral_limit defaults to half the largest wrench the
// thrusters can produce on that axis. Both `thrusters` and `dynamics` are required here. Errors throw
// std::invalid_argument "FILE: key: problem" (a file that cannot be opened: std::runtime_error).
#pragma once
#include <string>

#include "uvms/core/vehicle_spec.hpp"
#include "uvms/vehicle/thrusters.hpp"
#include "uvms/vehicle/velocity_controller.hpp"

namespace uvms::vehicle {

struct VehicleActuationConfig {
  ThrusterLayout layout;
  VelocityControllerConfig controller;
};

// From an already read vehicle file (e.g. UvmsModel::spec(): the file is read once).
VehicleActuationConfig vehicleActuation(const VehicleSpec& spec);
VehicleActuationConfig loadVehicleActuation(const std::string& yaml_file);
// Same from YAML text; `source` names it in messages.
VehicleActuationConfig loadVehicleActuationString(const std::string& yaml, const std::string& source);

constexpr double kDefaultVelocityBandwidth = 2.0;  // rad/s

}  // namespace uvms::vehicle
