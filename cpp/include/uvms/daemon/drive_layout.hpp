// The drives uvmsd runs, resolved against the mission model and the vehicle's thrusters: which bus
// carries which joint or thruster drive, its node id, heartbeat and unit conversion. This checks what the
// configuration file alone cannot (one drive per model joint, arm names and sizes of `can.arms`, a node
// id per thruster, node ids unique on each bus after a --can override). `uvmsd --check-config` and
// CanopenHardware both build it, so a configuration that passes the check opens exactly these drives.
#pragma once
#include <string>
#include <vector>

#include "uvms/canopen/axis_group.hpp"
#include "uvms/canopen/master.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/model/uvms_model.hpp"
#include "uvms/vehicle/thrusters.hpp"

namespace uvms::daemon {

// The drives of one configuration entry (can.arm, can.arms[i] or can.thrusters), all on one bus.
struct AxisGroupSpec {
  std::string key;  // configuration key, for messages
  std::string url;  // the bus (after the override)
  int first = 0;    // joints: index of drives[0] in the model's joint vector; thrusters: 0
  std::vector<canopen::DriveConfig> drives;
  std::vector<canopen::AxisConversion> axes;  // same order as drives
};

struct DriveLayout {
  std::vector<AxisGroupSpec> joints;  // in the configuration's order; together they cover every joint once
  AxisGroupSpec thrusters;            // in the vehicle file's thruster order
};

// Throws std::invalid_argument "FILE: KEY: problem". bus_override, when not empty, replaces every bus URL.
DriveLayout resolveDrives(const DaemonConfig& config, const UvmsModel& model,
                          const vehicle::ThrusterLayout& layout, const std::string& bus_override = "");

}  // namespace uvms::daemon
