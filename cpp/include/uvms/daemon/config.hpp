// uvmsd configuration (YAML; config/uvmsd_single.yaml documents every key, config/uvmsd_dual.yaml the
// per-arm buses of `can.arms`, config/uvmsd_coop.yaml the `cooperation:` section), read by the core
// reader (uvms/core/config_map.hpp: duplicate keys, non-finite and absurd numbers are errors too).
// Loading validates every key and throws std::invalid_argument "FILE: KEY: problem" (unknown keys
// included). Referenced files (mission, vehicle actuation) resolve relative to the configuration
// file's directory.
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "uvms/coop/agent.hpp"
#include "uvms/crypto/hmac.hpp"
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

// The joint drives of one CAN bus: `can.arm` (one bus for every joint of the mission model, in its
// order) or one entry of `can.arms` (one bus per arm of the vehicle file, as on a dual-arm vehicle).
struct ArmDrivesConfig {
  std::string arm;  // the vehicle file's arm name (can.arms); empty for can.arm: every joint, in order
  std::string key;  // "can.arm" or "can.arms[i]", to name this group in error messages
  DriveGroupConfig drives;
  std::vector<JointAxisConfig> joints;  // in the order of the URDF chain(s)
};

struct CanConfig {
  std::vector<ArmDrivesConfig> arms;  // can.arm: one entry; can.arms: one per arm
  DriveGroupConfig thrusters;
  double thruster_velocity_counts_per_rad_s = 1.0;  // unit of 0x60FF on the thruster drives
  std::vector<int> thruster_node_ids;               // per thruster of the vehicle file, in its order
  double sdo_timeout_s = 0.05;
  bool reset_communication = true;
  double boot_wait_s = 1.0;
  double startup_timeout_s = 5.0;
  // can.master_heartbeat: the daemon's heartbeat and every drive's consumer heartbeat time on it, so the
  // drives stop on their own when the daemon dies (canopen::MasterConfig). node_id 0: off.
  int master_node_id = 127;
  int master_heartbeat_period_ms = 20;
  int drive_consumer_time_ms = 100;
  bool bus_off_fault = true;  // can.bus_off: fault | hold (CoreConfig::bus_off_fault)
  int numJoints() const noexcept {
    int n = 0;
    for (const ArmDrivesConfig& a : arms) n += int(a.joints.size());
    return n;
  }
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

// The vehicle as one agent of a cooperating team (paper section IV; algorithm.md 8): the mission file is
// then the agent's controller YAML (config/agent_coop.yaml) and the kinematic layer is the cooperative
// agent, exchanging on the daemon's LCM (channels COOP_<object>_*).
struct CooperationConfig {
  bool enabled = false;
  std::string object = "OBJ";
  coop::Law law = coop::Law::Paper;
  coop::PolicyParams policy;
  bool output_scaling = true;
  Vector6 vehicle_velocity_max = (Vector6() << 1.0, 1.0, 1.0, 0.5, 0.5, 0.5).finished();
  double grasp_yaw_deg = 0.0;  // this vehicle's grasp: the object rotated by this about its z axis
  bool has_goal = false;       // object goal; default: the mission's goal
  Isometry goal = Isometry::Identity();
  std::vector<int> partners;  // the other agents' ids
  double exchange_timeout_s = 0.5;
  double fade_time_s = 1.0;
  int agreement_delay = 1;
  double position_period_s = 1.0;
  double position_timeout_s = 5.0;
  double estimate_period_s = 1.0;  // shared object estimate (coop/agent.hpp); 0: not shared
  double estimate_time_constant_s = 2.0;
  // link: the inter-vehicle link (coop/link_setup.hpp, README "Cooperation over a real link"). Absent:
  // LCM between the daemons every cycle (agreement_delay). Present: the delayed exchange with one
  // signed compact packet per transmission (COOP_<object>_PKT), timed for the link's profile, on the
  // LCM network `link.url` (the modem's; default lcm.url) that uvms-linkd bridges in simulation.
  bool has_link = false;
  coop::LinkParams link;
  std::string link_url;
  double delay_tolerance_s = 1.0;           // age of combined information at full speed (agent.hpp)
  double exchange_timeout_intervals = 4.0;  // transmission intervals a partner may be silent
};

// Authentication of the LCM channels (uvms/daemon/auth.hpp; README "Security model").
struct SecurityConfig {
  std::string key_file;   // absolute; empty: not configured (uvmsd then needs --insecure)
  std::string state_dir;  // absolute; where our boot counter lives (empty: the key file's directory)
  int tag_bytes = 16;
  std::uint32_t supervisor_id = 0x20000;  // the only sender allowed on the supervisor channel
  std::uint32_t clock_id = 0x30000;       // lockstep clock (simulation)
  std::uint32_t navigation_id = 0;        // default: 0x10000 + agent_id
};

// Where the supervisor may send the vehicle: a goal (SET_GOAL, RUN with a goal) outside this box of the
// world frame is rejected with the reason in daemon_status_t (goals_rejected, last_rejection).
struct OperatingArea {
  bool enabled = false;
  Vector3 min = Vector3::Zero(), max = Vector3::Zero();
  bool contains(const double* p) const noexcept {
    if (!enabled) return true;
    for (int i = 0; i < 3; ++i)
      if (!(p[i] >= min[i] && p[i] <= max[i])) return false;
    return true;
  }
};

struct DaemonConfig {
  std::string source;  // the configuration file
  int agent_id = 0;
  std::string mission_file;  // absolute
  std::string vehicle_file;  // absolute (thrusters + velocity controller); default: the mission's vehicle
  double rate_hz = 100.0;
  RealtimeRequest realtime;
  bool lockstep = false;   // clock.mode: lockstep (HIL), monotonic (vehicle) or utc (cooperating vehicles)
  bool utc_clock = false;  // clock.mode utc: UtcClock, a time base shared by the vehicles
  // clock.max_tick_step_s (lockstep only): after the first tick (which sets the daemon's time, so that a
  // restarted daemon joins the running simulation) a tick further ahead of the daemon's time is refused. One
  // far-future tick would otherwise make the control thread run every cycle up to it at once (a frozen
  // daemon), and every real tick after it would be out of order.
  double max_tick_step_s = 1.0;
  LcmConfig lcm;
  CanConfig can;
  CoreConfig core;                      // timeouts, hold gains, feedback ranges, auto_run
  std::vector<PartnerConfig> partners;  // at most kMaxPartnerAgents (single vehicle: vehicle_state_t)
  CooperationConfig cooperation;
  SecurityConfig security;
  OperatingArea operating_area;
  double period() const noexcept { return 1.0 / rate_hz; }
};

DaemonConfig loadDaemonConfig(const std::string& path);

// The agent configuration of a cooperating daemon: its mission file, agent id and control period and
// the cooperation section.
// With cooperation.link, the compact packets are signed with the team's keys: `keys` (the key file,
// read by uvmsd at start) must hold every team member's; null (uvmsd --check-config, which does not read
// the private key file) gives placeholder keys that only let the agent be built and checked.
coop::AgentConfig agentConfig(const DaemonConfig& c,
                              const std::map<std::uint32_t, crypto::KeyBytes>* keys = nullptr);
DaemonConfig loadDaemonConfigString(const std::string& yaml, const std::string& source,
                                    const std::string& base_dir);

}  // namespace uvms::daemon
