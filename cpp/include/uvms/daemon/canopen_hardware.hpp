// Hardware over CANopen: one Bus and one Master per distinct bus URL (arm and thrusters may share a
// bus), an AxisGroup for the arm joints (position feedback, velocity commands) and one for the
// thrusters (propeller speed commands and feedback), all CiA 402 drives in cyclic synchronous velocity.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "uvms/can/bus.hpp"
#include "uvms/canopen/axis_group.hpp"
#include "uvms/canopen/master.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/daemon/hardware.hpp"
#include "uvms/model/uvms_model.hpp"
#include "uvms/vehicle/thrusters.hpp"

namespace uvms::daemon {

class CanopenHardware final : public Hardware {
 public:
  // Opens the buses (throws std::runtime_error when the OS refuses, std::invalid_argument on bad
  // configuration). bus_override, when not empty, replaces every configured bus URL (HIL runs).
  CanopenHardware(const DaemonConfig& config, const UvmsModel& model, const vehicle::ThrusterLayout& layout,
                  const std::string& bus_override = "");
  ~CanopenHardware() override;

  int numJoints() const noexcept override { return int(arm_->size()); }
  int numThrusters() const noexcept override { return int(thrusters_->size()); }
  void start(double t) noexcept override;
  Status read(double t, HardwareFeedback& fb) noexcept override;
  Status write(double t, const HardwareCommand& cmd) noexcept override;

  std::size_t masterCount() const noexcept { return masters_.size(); }
  const canopen::Master& master(std::size_t i) const noexcept { return *masters_[i].master; }

 private:
  struct BusMaster {
    std::string url;
    std::unique_ptr<can::Bus> bus;
    std::unique_ptr<canopen::Master> master;
  };
  struct AxisRef {
    std::size_t bus = 0;
    std::size_t drive = 0;
  };
  void fillReport(const AxisRef& a, DriveReport& r) const noexcept;

  std::vector<BusMaster> masters_;
  std::unique_ptr<canopen::AxisGroup> arm_, thrusters_;
  std::vector<AxisRef> joint_refs_, thruster_refs_;
  Vector q_, qdot_, cmd_q_, speed_, cmd_speed_;
  bool ready_latched_ = false;
};

}  // namespace uvms::daemon
