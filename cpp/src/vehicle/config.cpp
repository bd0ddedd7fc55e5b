// Vehicle actuation from the vehicle file (see config.hpp).
#include "uvms/vehicle/config.hpp"

#include <cmath>
#include <fstream>
#include <stdexcept>

namespace uvms::vehicle {

VehicleActuationConfig vehicleActuation(const VehicleSpec& spec) {
  if (spec.thrusters.empty())
    spec.fail("thrusters", "missing required section (the thruster layout of the vehicle controller)");
  if (!spec.dynamics)
    spec.fail("dynamics", "missing required section (masses and damping of the controller)");
  const VehicleDynamics& d = *spec.dynamics;
  VehicleActuationConfig out;
  for (const ThrusterModel& t : spec.thrusters) {
    ThrusterSpec s;
    s.name = t.name;
    s.position = t.position;
    s.direction = t.direction;
    s.max_forward_thrust = t.max_thrust_forward;
    s.max_reverse_thrust = t.max_thrust_reverse;
    s.time_constant = t.time_constant;
    s.curve_speed.assign(t.curve_speed.data(), t.curve_speed.data() + t.curve_speed.size());
    s.curve_thrust.assign(t.curve_thrust.data(), t.curve_thrust.data() + t.curve_thrust.size());
    out.layout.thrusters.push_back(std::move(s));
  }
  try {
    out.layout.finalise("thrusters");
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(spec.source + ": " + e.what());
  }

  VelocityControllerConfig& vc = out.controller;
  vc.linear_damping = d.linear_damping;
  vc.quadratic_damping = d.quadratic_damping;
  Vector6 M;
  M << d.mass + d.added_mass[0], d.mass + d.added_mass[1], d.mass + d.added_mass[2],
      d.inertia(0, 0) + d.added_mass[3], d.inertia(1, 1) + d.added_mass[4], d.inertia(2, 2) + d.added_mass[5];
  const VelocityControllerSpec given = spec.velocity_controller.value_or(VelocityControllerSpec{});
  const double w = given.bandwidth.value_or(kDefaultVelocityBandwidth);
  for (int i = 0; i < 6; ++i) {
    vc.kp[i] = std::fmax(0.0, 2.0 * M[i] * w - vc.linear_damping[i]);
    vc.ki[i] = M[i] * w * w;
  }
  // Largest wrench per axis: every thruster at its larger limit, in the helpful direction.
  for (int a = 0; a < 6; ++a) {
    double sum = 0.0;
    for (const ThrusterSpec& t : out.layout.thrusters) {
      const Vector3 lin = t.direction, ang = t.position.cross(t.direction);
      const double coef = a < 3 ? lin[a] : ang[a - 3];
      sum += std::fabs(coef) * std::fmax(t.max_forward_thrust, t.max_reverse_thrust);
    }
    vc.integral_limit[a] = sum > 0.0 ? 0.5 * sum : 1.0;
  }
  if (given.kp) vc.kp = *given.kp;
  if (given.ki) vc.ki = *given.ki;
  if (given.integral_limit) vc.integral_limit = *given.integral_limit;
  if (given.max_dt) vc.max_dt = *given.max_dt;
  try {
    vc.validate("velocity_controller");
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(spec.source + ": " + e.what());
  }
  return out;
}

VehicleActuationConfig loadVehicleActuationString(const std::string& yaml, const std::string& source) {
  return vehicleActuation(loadVehicleSpecString(yaml, source, "."));
}

VehicleActuationConfig loadVehicleActuation(const std::string& yaml_file) {
  if (!std::ifstream(yaml_file)) throw std::runtime_error(yaml_file + ": cannot open the vehicle file");
  return vehicleActuation(loadVehicleSpec(yaml_file));
}

}  // namespace uvms::vehicle
