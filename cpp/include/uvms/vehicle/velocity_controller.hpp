// Body-velocity controller of the vehicle: the kinematic layer's velocity reference nu_ref (6, body frame
// <v>, [v; omega]) becomes a wrench
//   tau = D(nu_ref) nu_ref + Kp (nu_ref - nu) + Ki * integral(nu_ref - nu) dt
// with the damping feed-forward D(nu_ref) nu_ref = (D_lin + D_quad |nu_ref|) nu_ref (diagonal, the
// vehicle's hydrodynamic damping), per-axis integral clamped to +-integral_limit, and conditional
// integration (anti-windup): while the allocation saturated in the previous cycle, the integral does not
// grow in the direction of the error. Time is an argument; dt = t - t_prev (first call: no integration).
#pragma once
#include <string>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::vehicle {

struct VelocityControllerConfig {
  Vector6 kp = Vector6::Zero();                     // N/(m/s), Nm/(rad/s), >= 0
  Vector6 ki = Vector6::Zero();                     // per s, >= 0
  Vector6 integral_limit = Vector6::Constant(1e9);  // N, Nm (bound on Ki * integral), > 0
  Vector6 linear_damping = Vector6::Zero();         // D_lin diagonal, >= 0
  Vector6 quadratic_damping = Vector6::Zero();      // D_quad diagonal, >= 0
  double max_dt = 0.5;                              // s: larger gaps (stall, restart) do not integrate
  // Throws std::invalid_argument "<context>.<key>[i]: <problem>".
  void validate(const std::string& context = "velocity_controller") const;
};

class VelocityController {
 public:
  explicit VelocityController(const VelocityControllerConfig& c);  // validates (throws)

  // One cycle. saturated: the allocation of the previous output had to scale down (AllocationData).
  // Non-finite nu_ref/nu/t -> tau = 0, integral kept, NonFiniteInput. No allocation.
  Status update(double t, const Vector6& nu_ref, const Vector6& nu, bool saturated, Vector6& tau) noexcept;
  void reset() noexcept;  // integral to zero, next update starts fresh
  const Vector6& integralTerm() const noexcept { return integral_; }  // Ki * integral, N / Nm
  const VelocityControllerConfig& config() const noexcept { return c_; }

 private:
  VelocityControllerConfig c_;
  Vector6 integral_ = Vector6::Zero();
  double t_prev_ = 0.0;
  bool has_prev_ = false;
};

}  // namespace uvms::vehicle
