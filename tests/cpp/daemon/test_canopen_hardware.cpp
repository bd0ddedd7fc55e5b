// CanopenHardware with one CAN bus per arm (config/uvmsd_dual.yaml): each bus URL is an in-memory medium
// with scripted CiA 402 drives on it, so the routing of every joint to its bus and node, the start-up on
// both buses and the allocation-free cycle are checked without a kernel CAN interface.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "canopen/sim_drive.hpp"
#include "support/alloc_counter.hpp"
#include "uvms/control/controller.hpp"
#include "uvms/daemon/canopen_hardware.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/vehicle/config.hpp"

using namespace uvms;
using namespace uvms::daemon;
using uvms::testing::MemBus;
using uvms::testing::MemMedium;
using uvms::testing::SimDrive;

namespace {
const std::string kConfig = std::string(UVMS_SOURCE_DIR) + "/config";

struct DualRig {
  DaemonConfig cfg = loadDaemonConfig(kConfig + "/uvmsd_dual.yaml");
  control::Controller ctl{cfg.mission_file};
  vehicle::VehicleActuationConfig act = vehicle::loadVehicleActuation(ctl.model().source());
  std::map<std::string, std::unique_ptr<MemMedium>> media;
  std::vector<std::unique_ptr<SimDrive>> joint_drives, thruster_drives;  // model joint / thruster order
  std::unique_ptr<CanopenHardware> hw;
  HardwareFeedback fb;
  HardwareCommand cmd;
  double t = 0.0;

  MemMedium& medium(const std::string& url) {
    auto& m = media[url];
    if (!m) m = std::make_unique<MemMedium>();
    return *m;
  }
  // The drives where the configuration puts them; joint k starts at 1000 (k + 1) counts.
  explicit DualRig(const std::string& bus_override = "") {
    for (const ArmDrivesConfig& g : cfg.can.arms)
      for (const JointAxisConfig& j : g.joints) {
        joint_drives.push_back(std::make_unique<SimDrive>(
            medium(bus_override.empty() ? g.drives.bus : bus_override), std::uint8_t(j.node_id)));
        joint_drives.back()->position = std::int32_t(1000 * joint_drives.size());
      }
    for (int id : cfg.can.thruster_node_ids)
      thruster_drives.push_back(std::make_unique<SimDrive>(
          medium(bus_override.empty() ? cfg.can.thrusters.bus : bus_override), std::uint8_t(id)));
    hw = std::make_unique<CanopenHardware>(cfg, ctl.model(), act.layout, bus_override,
                                           [this](const std::string& url) -> std::unique_ptr<can::Bus> {
                                             return std::make_unique<MemBus>(medium(url));
                                           });
  }
  void cycle() {
    (void)hw->read(t, fb);
    (void)hw->write(t, cmd);
    stepDrives();
  }
  void stepDrives() {
    for (auto& d : joint_drives) d->step(t);
    for (auto& d : thruster_drives) d->step(t);
    t += cfg.period();
  }
  bool allOperational() const {
    for (int k = 0; k < hw->numJoints(); ++k)
      if (!fb.joint_drive[k].operational) return false;
    for (int k = 0; k < hw->numThrusters(); ++k)
      if (!fb.thruster_drive[k].operational) return false;
    return fb.ready;
  }
  void startUp() {
    cmd.enable = true;
    hw->start(t);
    for (int i = 0; i < 1000 && !allOperational(); ++i) cycle();
    ASSERT_TRUE(allOperational()) << "drives not operational after the start-up";
  }
};
}  // namespace

TEST(CanopenHardware, OneBusPerArmRoutesEveryJointToItsNode) {
  DualRig rig;
  ASSERT_EQ(rig.hw->numJoints(), 14);
  ASSERT_EQ(rig.hw->numThrusters(), 8);
  ASSERT_EQ(rig.hw->masterCount(), 2u) << "arm a and the thrusters share can0, arm b has can1";
  EXPECT_EQ(rig.hw->masterUrl(0), "socketcan:can0");
  EXPECT_EQ(rig.hw->masterUrl(1), "socketcan:can1");
  EXPECT_EQ(rig.hw->master(0).driveCount(), 15u);
  EXPECT_EQ(rig.hw->master(1).driveCount(), 7u);
  rig.startUp();
  for (int k = 0; k < 14; ++k) {
    EXPECT_EQ(rig.fb.joint_drive[k].node_id, k < 7 ? 1 + k : 21 + k - 7) << "joint " << k;
    EXPECT_TRUE(rig.fb.q_valid[k]);
    EXPECT_NEAR(rig.fb.q[k], 0.1 * (k + 1), 1e-12) << "joint " << k;  // 10000 counts/rad
  }
  for (int k = 0; k < 8; ++k) EXPECT_EQ(rig.fb.thruster_drive[k].node_id, 11 + k);
  // Velocity commands reach the drive of their joint, on its bus.
  for (int k = 0; k < 14; ++k) rig.cmd.qdot[k] = 0.01 * (k + 1) * (k % 2 ? -1.0 : 1.0);
  for (int k = 0; k < 8; ++k) rig.cmd.thruster_speed[k] = 10.0 * (k + 1);
  for (int i = 0; i < 3; ++i) rig.cycle();
  for (int k = 0; k < 14; ++k)
    EXPECT_EQ(rig.joint_drives[std::size_t(k)]->target(), std::lround(rig.cmd.qdot[k] * 10000))
        << "joint " << k;
  for (int k = 0; k < 8; ++k)
    EXPECT_EQ(rig.thruster_drives[std::size_t(k)]->target(),
              std::lround(10.0 * (k + 1) * rig.cfg.can.thruster_velocity_counts_per_rad_s))
        << "thruster " << k;
  // A heartbeat lost on arm b's bus is reported for that joint only.
  rig.joint_drives[9]->heartbeat = false;
  for (int i = 0; i < 30; ++i) rig.cycle();
  for (int k = 0; k < 14; ++k) EXPECT_EQ(rig.fb.joint_drive[k].heartbeat_lost, k == 9) << "joint " << k;
}

TEST(CanopenHardware, NonFiniteCommandOnOneArmStopsBothArms) {
  DualRig rig;
  rig.startUp();
  for (int k = 0; k < 14; ++k) rig.cmd.qdot[k] = 0.05;
  for (int i = 0; i < 3; ++i) rig.cycle();
  ASSERT_EQ(rig.joint_drives[0]->target(), 500);
  rig.cmd.qdot[10] = std::nan("");  // arm b
  (void)rig.hw->read(rig.t, rig.fb);
  EXPECT_EQ(rig.hw->write(rig.t, rig.cmd), Status::NonFiniteInput);
  rig.stepDrives();
  for (int i = 0; i < 2; ++i) rig.cycle();
  for (int k = 0; k < 14; ++k) EXPECT_EQ(rig.joint_drives[std::size_t(k)]->target(), 0) << "joint " << k;
  EXPECT_EQ(rig.joint_drives[0]->state(), canopen::cia402::State::OperationEnabled) << "held, not disabled";
}

TEST(CanopenHardware, ReadAndWriteDoNotAllocateWithTwoArmBuses) {
  DualRig rig;
  rig.startUp();
  std::size_t allocations = 0;
  for (int i = 0; i < 200; ++i) {
    for (int k = 0; k < 14; ++k) rig.cmd.qdot[k] = 0.01 * std::sin(0.1 * i + k);
    {
      uvms::testing::AllocationCounter c;
      (void)rig.hw->read(rig.t, rig.fb);
      (void)rig.hw->write(rig.t, rig.cmd);
      allocations += c.count();
    }
    rig.stepDrives();  // the simulated drives allocate; outside the counted region
  }
  EXPECT_TRUE(rig.allOperational());
  EXPECT_EQ(allocations, 0u);
}

TEST(CanopenHardware, BusOverrideMergesTheBusesAndChecksNodeIds) {
  DualRig one("mem:hil");
  EXPECT_EQ(one.hw->masterCount(), 1u);
  one.startUp();
  EXPECT_NEAR(one.fb.q[13], 1.4, 1e-12);
  // Node ids reused on separate buses are valid on the vehicle, but not once --can merges the buses.
  DaemonConfig cfg = loadDaemonConfig(kConfig + "/uvmsd_dual.yaml");
  cfg.can.arms[1].joints[0].node_id = 1;
  control::Controller ctl(cfg.mission_file);
  const auto act = vehicle::loadVehicleActuation(ctl.model().source());
  std::vector<std::unique_ptr<MemMedium>> media;  // outlive the buses (a MemBus stays attached)
  auto mem = [&media](const std::string&) -> std::unique_ptr<can::Bus> {
    media.push_back(std::make_unique<MemMedium>());
    return std::make_unique<MemBus>(*media.back());
  };
  EXPECT_NO_THROW(CanopenHardware(cfg, ctl.model(), act.layout, "", mem));
  try {
    CanopenHardware h(cfg, ctl.model(), act.layout, "mem:hil", mem);
    FAIL() << "duplicate node id on the merged bus accepted";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(
        m.find("can.arms[1].joints[0]: node id 1 is also can.arms[0].joints[0] on bus mem:hil (--can puts "
               "every drive on this one bus)"),
        std::string::npos)
        << m;
  }
}
