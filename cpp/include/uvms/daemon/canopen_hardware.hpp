// Hardware over CANopen: one Bus and one Master per distinct bus URL (arm(s) and thrusters may share a
// bus, or each arm has its own, see drive_layout.hpp), one AxisGroup per configured drive group (the
// joints of can.arm or of each can.arms entry: position feedback, velocity commands; the thrusters:
// propeller speed commands and feedback), all CiA 402 drives in cyclic synchronous velocity.
#pragma once
#include <functional>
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
  using BusOpener = std::function<std::unique_ptr<can::Bus>(const std::string& url)>;
  // Opens the buses (throws std::runtime_error when the OS refuses, std::invalid_argument on bad
  // configuration). bus_override, when not empty, replaces every configured bus URL (HIL runs).
  // open_bus opens one bus per distinct URL (default can::openBus; tests pass in-memory buses).
  CanopenHardware(const DaemonConfig& config, const UvmsModel& model, const vehicle::ThrusterLayout& layout,
                  const std::string& bus_override = "", const BusOpener& open_bus = can::openBus);
  ~CanopenHardware() override;

  int numJoints() const noexcept override { return int(joint_refs_.size()); }
  int numThrusters() const noexcept override { return int(thrusters_->size()); }
  void start(double t) noexcept override;
  Status read(double t, HardwareFeedback& fb) noexcept override;
  Status write(double t, const HardwareCommand& cmd) noexcept override;

  std::size_t masterCount() const noexcept { return masters_.size(); }
  const canopen::Master& master(std::size_t i) const noexcept { return *masters_[i].master; }
  const std::string& masterUrl(std::size_t i) const noexcept { return masters_[i].url; }

 private:
  struct BusMaster {
    std::string url;
    std::unique_ptr<can::Bus> bus;
    std::unique_ptr<canopen::Master> master;
  };
  struct AxisRef {  // a drive: its master and its index there
    std::size_t bus = 0;
    std::size_t drive = 0;
  };
  struct GroupRef {  // a joint: its entry in arms_ and its axis there
    std::size_t group = 0;
    std::size_t axis = 0;
  };
  struct JointGroup {
    std::unique_ptr<canopen::AxisGroup> axes;
    Eigen::Index first = 0;  // its first joint in the model's joint vector
  };
  void fillReport(const AxisRef& a, DriveReport& r) const noexcept;

  std::vector<BusMaster> masters_;
  std::vector<JointGroup> arms_;  // an AxisGroup addresses one master: one group per joint bus entry
  std::unique_ptr<canopen::AxisGroup> thrusters_;
  std::vector<AxisRef> joint_refs_, thruster_refs_;  // per model joint / thruster: its drive
  std::vector<GroupRef> joint_axes_;                 // per model joint
  Vector q_, qdot_, cmd_q_, speed_, cmd_speed_;
  bool ready_latched_ = false;
};

}  // namespace uvms::daemon
