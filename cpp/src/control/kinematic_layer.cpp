#include "uvms/control/kinematic_layer.hpp"

namespace uvms::control {

Status ControllerLayer::command(double t, const UvmsState& state, VectorRef ydot) noexcept {
  const Status s = ctrl_.update(t, state, ydot);
  // The tool twist the command realises (telemetry): J_t ydot of the first arm (J qdot + S v).
  const UvmsData& d = ctrl_.data();
  if (s == Status::Ok && !d.arm.empty() && d.arm[0].Jt.cols() == ydot.size()) {
    status_.object_twist.noalias() = d.arm[0].Jt * ydot;
  } else {
    status_.object_twist.setZero();
  }
  return s;
}

}  // namespace uvms::control
