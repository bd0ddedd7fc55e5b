// uvmsd configuration (YAML; config/uvmsd_single.yaml documents every key), read by the core reader
// (uvms/core/config_map.hpp: duplicate keys, non-finite and absurd numbers are errors too). Loading
// validates every key and throws std::invalid_argument "FILE: KEY: problem" (unknown keys included).
// Referenced files (mission, vehicle actuation) resolve relative to the configuration file's directory.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "uvms/daemon/core.hpp"
#include "uvms/daemon/loop.hpp"

namespace uvms::daemon {

struct JointAxisConfig {
  std::string name;
  int node_id = 0;
  double counts_per_rad = 0.0;
  double offset_counts = 0.0;
  double velocity_counts_per_rad_s = 0.0;
  double max_velocity = 0.0;  // rad/s; 0 = from the URDF limit
};

struct DriveGroupConfig {
  std::string bus;  // socketcan:IFACE or udpmc:GROUP:PORT
  int heartbeat_period_ms = 20;
  double heartbeat_timeout_s = 0.1;
};

struct CanConfig {
  DriveGroupConfig arm;
  std::vector<JointAxisConfig> joints;  // in the mission model's joint order
  DriveGroupConfig thrusters;
  double thruster_velocity_counts_per_rad_s = 1.0;  // unit of 0x60FF on the thruster drives
  std::vector<int> thruster_node_ids;               // per thruster of the vehicle file, in its order
  double sdo_timeout_s = 0.05;
  bool reset_communication = true;
  double boot_wait_s = 1.0;
  double startup_timeout_s = 5.0;
};

struct LcmChannels {
  std::string supervisor = "UVMS_SUPERVISOR";
  std::string navigation = "UVMS_NAV";
  std::string status = "UVMS_DAEMON_STATUS";
  std::string faults = "UVMS_FAULT";
  std::string state = "UVMS_STATE";
  std::string tasks = "UVMS_TASKS";
  std::string action = "UVMS_ACTION";
  std::string clock = "UVMS_CLOCK";
  std::string clock_ack = "UVMS_CLOCK_ACK";
};

struct LcmConfig {
  std::string url = "udpm://239.255.76.67:7667?ttl=0";
  double status_rate_hz = 10.0;
  double telemetry_rate_hz = 0.0;  // 0: every cycle
  bool publish_tasks = true;
  LcmChannels channels;
};

// A cooperating vehicle: its uvmsd's vehicle_state_t channel (our own state channel is the exchange out).
struct PartnerConfig {
  int agent_id = 0;
  std::string channel;
};

struct DaemonConfig {
  std::string source;  // the configuration file
  int agent_id = 0;
  std::string mission_file;  // absolute
  std::string vehicle_file;  // absolute (thrusters + velocity controller); default: the mission's vehicle
  double rate_hz = 100.0;
  RealtimeRequest realtime;
  bool lockstep = false;  // clock.mode: lockstep (HIL) or monotonic (vehicle)
  LcmConfig lcm;
  CanConfig can;
  CoreConfig core;                      // timeouts, hold gains, feedback ranges, auto_run
  std::vector<PartnerConfig> partners;  // at most kMaxPartnerAgents
  double period() const noexcept { return 1.0 / rate_hz; }
};

DaemonConfig loadDaemonConfig(const std::string& path);
DaemonConfig loadDaemonConfigString(const std::string& yaml, const std::string& source,
                                    const std::string& base_dir);

}  // namespace uvms::daemon
