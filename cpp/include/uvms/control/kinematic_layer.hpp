// The kinematic layer of a vehicle: what the daemon's control cycle asks for once per period,
// ydot = [qdot; nu; omega] from the time and the measured state. Two implementations:
//   ControllerLayer  one vehicle on its own: the mission's control::Controller (iCAT hierarchy);
//   coop::AgentLayer one vehicle of a cooperating team: the cooperative agent of the paper (two-run
//                    optimisation, exchange, coordination, re-tune), its exchange through a coop::Link.
// The daemon knows only this interface, so the same cycle, safety logic and drivers serve both.
// Every call is noexcept and allocation-free (the control cycle calls them).
#pragma once
#include <cstdint>

#include "uvms/control/controller.hpp"
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::control {

// What the layer reports besides ydot (for the daemon's status and telemetry). Strings are static.
struct LayerStatus {
  const char* mode = "";                     // layer mode ("" for a single vehicle; coop::coopModeName())
  bool hold_object = false;                  // the layer commands the object hold: the daemon holds the pose
  int partners = 0;                          // partners configured
  int partners_fresh = 0;                    // partners whose message of the combined cycle had arrived
  int silent_partner = -1;                   // partner that caused a fade (-1: none)
  double silent_age = 0.0;                   // s since its last accepted message
  double fade = 1.0;                         // cooperation factor in [0, 1]
  Vector6 object_twist = Vector6::Zero();    // commanded object (tool-frame) twist J qdot + S v on <w>
  std::uint64_t link_dropped = 0;            // outgoing exchange messages the link could not take
  std::uint64_t exchange_out_of_bounds = 0;  // partner messages beyond the exchange bounds (rejected)
  // compact packets of a link (their own 32-bit tag, coop/compact_auth.hpp): tag wrong or sender unknown,
  // and slot replayed or outside the window
  std::uint64_t packet_bad_tag = 0, packet_replayed = 0;
};

class KinematicLayer {
 public:
  virtual ~KinematicLayer() = default;
  // One cycle: ydot (controller().dof() entries) for time t and state. Non-Ok: ydot is zero.
  virtual Status command(double t, const UvmsState& state, VectorRef ydot) noexcept = 0;
  // A cycle in which the daemon does not run the layer (HOLD, FAULT): keep message intake going.
  virtual void idle(double t) noexcept { (void)t; }
  // Goal of the tool frame (single vehicle) or of the object frame (cooperation).
  virtual void setGoal(const Isometry& wTg) noexcept = 0;
  // Mission phase (action index of the controller), with the configured transition.
  virtual Status setAction(int action, double t) noexcept = 0;
  // Partner vehicle positions for the vehicle-distance task from the daemon's partner channels; a
  // cooperative layer takes them from its own exchange and returns NotConfigured.
  virtual Status setPartnerPositions(const Vector3* positions, int count) noexcept = 0;
  virtual const LayerStatus& status() const noexcept = 0;
  // The controller behind the layer (model, tasks, levels, actions: telemetry and configuration).
  virtual const Controller& controller() const noexcept = 0;
};

// The single-vehicle kinematic layer: the mission controller as it is.
class ControllerLayer final : public KinematicLayer {
 public:
  explicit ControllerLayer(Controller& controller) : ctrl_(controller) {}
  Status command(double t, const UvmsState& state, VectorRef ydot) noexcept override;
  void setGoal(const Isometry& wTg) noexcept override { ctrl_.setGoal(wTg); }
  Status setAction(int action, double t) noexcept override { return ctrl_.setAction(action, t); }
  Status setPartnerPositions(const Vector3* positions, int count) noexcept override {
    return ctrl_.setPartnerPositions(positions, count);
  }
  const LayerStatus& status() const noexcept override { return status_; }
  const Controller& controller() const noexcept override { return ctrl_; }

 private:
  Controller& ctrl_;
  LayerStatus status_;
};

}  // namespace uvms::control
