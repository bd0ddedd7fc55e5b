#include "uvms/coop/agent_layer.hpp"

#include <cmath>
#include <limits>

namespace uvms::coop {

AgentLayer::AgentLayer(CoopAgent& agent, Link& link) : agent_(agent), link_(link) {
  status_.partners = static_cast<int>(agent_.config().partners.size());
  status_.mode = coopModeName(CoopMode::Cooperating);
}

Status AgentLayer::command(double t, const UvmsState& state, VectorRef ydot) noexcept {
  const double period = agent_.config().period;
  const double k = std::isfinite(t) && period > 0.0 ? std::floor(t / period + 0.5) : -1.0;
  if (!(k >= 0.0 && k < double(std::numeric_limits<std::int32_t>::max()))) {
    ydot.setZero();
    return Status::NonFiniteInput;
  }
  std::int32_t slot = static_cast<std::int32_t>(k);
  if (slot <= last_slot_) slot = last_slot_ + 1;  // strictly increasing, whatever the clock did
  last_slot_ = slot;
  const Status s = agent_.cycle(t, state, slot, link_);
  const AgentCycle& c = agent_.last();
  if (s == Status::Ok && c.ydot.size() == ydot.size()) {
    ydot = c.ydot;
    status_.object_twist = c.realised_twist;
  } else {
    ydot.setZero();
    status_.object_twist.setZero();
  }
  status_.mode = coopModeName(c.mode);
  status_.hold_object = c.mode == CoopMode::HoldingObject;
  status_.partners_fresh = c.partners_fresh;
  status_.silent_partner = c.silent_partner;
  status_.silent_age = c.silent_age;
  status_.fade = c.fade;
  status_.link_dropped = link_.counters().dropped_overflow + link_.counters().dropped_oversize;
  return s;
}

void AgentLayer::idle(double t) noexcept {
  (void)agent_.receive(link_, t);
}

void AgentLayer::setGoal(const Isometry& wTo_goal) noexcept {
  (void)agent_.setGoal(wTo_goal);
}

Status AgentLayer::setAction(int action, double t) noexcept {
  return agent_.controller().setAction(action, t);
}

Status AgentLayer::setPartnerPositions(const Vector3*, int) noexcept {
  return Status::NotConfigured;  // partner positions come over the exchange (coop_position_t)
}

}  // namespace uvms::coop
