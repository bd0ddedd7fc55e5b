// Vehicle actuation configuration from the vehicle YAML (config/vehicle_single.yaml, section
// `thrusters:` and the controller gains). Loading throws std::invalid_argument / std::runtime_error with
// "FILE: key: problem".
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

}  // namespace uvms::vehicle
