#include "uvms/vehicle/velocity_controller.hpp"

#include <cmath>
#include <stdexcept>

namespace uvms::vehicle {

void VelocityControllerConfig::validate(const std::string& context) const {
  auto check = [&](const Vector6& v, const char* key, bool strictly) {
    for (int i = 0; i < 6; ++i)
      if (!std::isfinite(v[i]) || v[i] < 0.0 || (strictly && v[i] == 0.0))
        throw std::invalid_argument(context + "." + key + "[" + std::to_string(i) + "]: must be " +
                                    (strictly ? "> 0" : ">= 0") + " and finite, got " + std::to_string(v[i]));
  };
  check(kp, "kp", false);
  check(ki, "ki", false);
  check(integral_limit, "integral_limit", true);
  check(linear_damping, "linear_damping", false);
  check(quadratic_damping, "quadratic_damping", false);
  if (!(max_dt > 0.0) || !std::isfinite(max_dt))
    throw std::invalid_argument(context + ".max_dt: must be > 0 s");
}

VelocityController::VelocityController(const VelocityControllerConfig& c) : c_(c) {
  c_.validate();
}

void VelocityController::reset() noexcept {
  integral_.setZero();
  has_prev_ = false;
}

Status VelocityController::update(double t, const Vector6& nu_ref, const Vector6& nu, bool saturated,
                                  Vector6& tau) noexcept {
  if (!std::isfinite(t) || !nu_ref.allFinite() || !nu.allFinite()) {
    tau.setZero();
    return Status::NonFiniteInput;
  }
  const Vector6 e = nu_ref - nu;
  if (has_prev_) {
    const double dt = t - t_prev_;
    if (dt > 0.0 && dt <= c_.max_dt) {
      for (int i = 0; i < 6; ++i) {
        const double inc = c_.ki[i] * e[i] * dt;
        // Anti-windup: while saturated, only let the integral shrink.
        if (saturated && (integral_[i] == 0.0 || inc * integral_[i] > 0.0)) continue;
        integral_[i] = std::fmax(-c_.integral_limit[i], std::fmin(c_.integral_limit[i], integral_[i] + inc));
      }
    }
  }
  t_prev_ = t;
  has_prev_ = true;
  for (int i = 0; i < 6; ++i) {
    const double ff = (c_.linear_damping[i] + c_.quadratic_damping[i] * std::fabs(nu_ref[i])) * nu_ref[i];
    tau[i] = ff + c_.kp[i] * e[i] + integral_[i];
  }
  return Status::Ok;
}

}  // namespace uvms::vehicle
