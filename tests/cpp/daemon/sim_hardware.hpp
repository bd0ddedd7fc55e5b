// In-process hardware for daemon tests: ideal joint drives (q integrates the commanded velocity over the
// period), thrusters that report their commanded speed, and fault injection on any drive. Deterministic,
// allocation-free in read()/write().
#pragma once
#include <cmath>

#include "uvms/daemon/hardware.hpp"

namespace uvms::daemon::testing {

class SimHardware final : public Hardware {
 public:
  SimHardware(int joints, int thrusters, double period) : nj_(joints), nt_(thrusters), period_(period) {
    for (int i = 0; i < nj_; ++i) {
      fb.joint_drive[i].node_id = std::uint8_t(1 + i);
      fb.q_valid[i] = true;
    }
    for (int i = 0; i < nt_; ++i) fb.thruster_drive[i].node_id = std::uint8_t(11 + i);
  }
  int numJoints() const noexcept override { return nj_; }
  int numThrusters() const noexcept override { return nt_; }
  void start(double t) noexcept override { start_t_ = t; }
  Status read(double t, HardwareFeedback& out) noexcept override {
    ++reads;
    fb.ready = t - start_t_ >= ready_after;
    for (int i = 0; i < nj_; ++i) fb.joint_drive[i].operational = fb.ready && !fb.joint_drive[i].faulted();
    for (int i = 0; i < nt_; ++i)
      fb.thruster_drive[i].operational = fb.ready && !fb.thruster_drive[i].faulted();
    out = fb;
    if (nan_joint >= 0) out.q[nan_joint] = std::nan("");
    return Status::Ok;
  }
  Status write(double, const HardwareCommand& c) noexcept override {
    ++writes;
    last = c;
    for (int i = 0; i < nj_; ++i) {
      fb.qdot[i] = c.enable ? c.qdot[i] : 0.0;
      fb.q[i] += fb.qdot[i] * period_;
    }
    for (int i = 0; i < nt_; ++i) fb.thruster_speed[i] = c.enable ? c.thruster_speed[i] : 0.0;
    if (c.fault_reset) {
      ++fault_resets;
      if (clear_on_reset)
        for (int i = 0; i < nj_; ++i) fb.joint_drive[i] = DriveReport{fb.joint_drive[i].node_id};
    }
    return Status::Ok;
  }
  void setJoints(const double* q) {
    for (int i = 0; i < nj_; ++i) fb.q[i] = q[i];
  }

  HardwareFeedback fb;  // the "physical" state; tests poke faults here
  HardwareCommand last;
  double ready_after = 0.0;
  int nan_joint = -1;
  bool clear_on_reset = true;
  int reads = 0, writes = 0, fault_resets = 0;

 private:
  int nj_, nt_;
  double period_;
  double start_t_ = 0.0;
};

}  // namespace uvms::daemon::testing
