#include "uvms/coop/agent_layer.hpp"

#include <cmath>
#include <limits>

namespace uvms::coop {

AgentLayer::AgentLayer(CoopAgent& agent, Link& link) : agent_(agent), link_(link) {
  status_.partners = static_cast<int>(agent_.config().partners.size());
  status_.mode = coopModeName(CoopMode::Cooperating);
}

namespace {
// The slot of time t on the shared clock (AgentConfig::period), -1 if t gives none.
std::int32_t slotOf(double t, double period) noexcept {
  const double k = std::isfinite(t) && period > 0.0 ? std::floor(t / period + 0.5) : -1.0;
  return k >= 0.0 && k < double(std::numeric_limits<std::int32_t>::max()) ? static_cast<std::int32_t>(k) : -1;
}
}  // namespace

Status AgentLayer::command(double t, const UvmsState& state, VectorRef ydot) noexcept {
  std::int32_t slot = slotOf(t, agent_.config().period);
  if (slot < 0) {
    ydot.setZero();
    return Status::NonFiniteInput;
  }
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
  status_.exchange_out_of_bounds = agent_.exchange().counters().out_of_bounds;
  status_.packet_bad_tag = agent_.exchange().counters().bad_tag;
  status_.packet_replayed = agent_.exchange().counters().replayed;
  return s;
}

void AgentLayer::idle(double t) noexcept {
  // The shared clock goes on while the daemon holds: the partners' slot numbers are checked against it.
  const std::int32_t slot = slotOf(t, agent_.config().period);
  if (slot > last_slot_) agent_.exchange().setExpectedSlot(slot);
  (void)agent_.receive(link_, t);
  status_.exchange_out_of_bounds = agent_.exchange().counters().out_of_bounds;
  status_.packet_bad_tag = agent_.exchange().counters().bad_tag;
  status_.packet_replayed = agent_.exchange().counters().replayed;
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
