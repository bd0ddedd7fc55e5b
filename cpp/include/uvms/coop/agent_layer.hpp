// The cooperative agent as a vehicle's kinematic layer (control/kinematic_layer.hpp): what uvmsd runs
// on each vehicle of a cooperating team. One CoopAgent cycle per control cycle (optimise, publish the
// proposal, take the partners' latest, coordinate, re-tune, common output scale; algorithm.md 8.4),
// its exchange through a Link that the daemon backs with lock-free queues to its LCM I/O thread. The
// slot number of a cycle is llround(t / period) of the daemon clock: the vehicles must share a time
// base (the lockstep clock in hardware-in-the-loop runs, synchronised clocks at sea).
#pragma once
#include <cstdint>

#include "uvms/control/kinematic_layer.hpp"
#include "uvms/coop/agent.hpp"
#include "uvms/coop/link.hpp"

namespace uvms::coop {

class AgentLayer final : public control::KinematicLayer {
 public:
  // The agent and the link must outlive the layer.
  AgentLayer(CoopAgent& agent, Link& link);
  Status command(double t, const UvmsState& state, VectorRef ydot) noexcept override;
  void idle(double t) noexcept override;
  void setGoal(const Isometry& wTo_goal) noexcept override;
  Status setAction(int action, double t) noexcept override;
  Status setPartnerPositions(const Vector3* positions, int count) noexcept override;
  const control::LayerStatus& status() const noexcept override { return status_; }
  const control::Controller& controller() const noexcept override { return agent_.controller(); }
  const CoopAgent& agent() const noexcept { return agent_; }

 private:
  CoopAgent& agent_;
  Link& link_;
  control::LayerStatus status_;
  std::int32_t last_slot_ = -1;
};

}  // namespace uvms::coop
