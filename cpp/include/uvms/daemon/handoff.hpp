// Plain, trivially copyable records exchanged between the LCM I/O thread and the control thread through
// SpscQueue (no locks, no allocation). Decoding/validation of LCM messages happens on the I/O thread;
// the control thread only sees well-formed, finite samples.
#pragma once
#include <cstdint>

#include "uvms/coop/messages.hpp"
#include "uvms/daemon/hardware.hpp"
#include "uvms/daemon/spsc_queue.hpp"

namespace uvms::daemon {

constexpr int kMaxTaskRows = 160;
constexpr int kMaxTasks = 24;
constexpr int kMaxLevels = 16;
constexpr int kMaxArms = 4;

struct NavSample {
  double t_rx = 0.0;    // daemon time of reception
  double t_meas = 0.0;  // daemon time of the measurement (its utime; checked: not in the future, fresh)
  std::int64_t seq = 0;
  double position[3] = {};
  double orientation[4] = {1, 0, 0, 0};  // w, x, y, z (unit, validated)
  double velocity[6] = {};               // body twist
};

struct SupervisorSample {
  double t_rx = 0.0;
  std::int64_t seq = 0;
  std::int8_t command = 0;  // supervisor_command_t constants
  bool has_goal = false;
  std::int16_t action = -1;  // SET_ACTION: index of the controller's action (resolved by the I/O thread)
  double goal_position[3] = {};
  double goal_orientation[4] = {1, 0, 0, 0};
};

constexpr int kMaxPartnerAgents = 8;  // = tasks::kMaxPartners

struct PartnerSample {
  double t_rx = 0.0;
  int index = 0;            // position in DaemonConfig::partners
  double position[3] = {};  // partner vehicle origin, world frame
};

// One cooperative exchange message (coop_*_t bytes as on the wire) between the control thread's agent
// and the LCM I/O thread, which only moves bytes; the agent's Exchange validates them.
struct ExchangeRecord {
  char channel[48] = {};
  std::uint8_t data[coop::kMaxMessageBytes] = {};
  int size = 0;
};

struct FaultEvent {
  // Every drive of the daemon can fail at once (a bus cable pulled): room for all of them.
  static constexpr int kMaxDrives = kMaxJoints + kMaxThrusters;
  double t = 0.0;
  std::int16_t code = 0;     // fault_report_t constants
  std::int16_t node_id = 0;  // the first failing drive (fault_report_t.node_id, .detail)
  std::int32_t detail = 0;
  bool active = true;
  // Drive faults (heartbeat lost, EMCY, drive fault): every drive failing when reported, node and
  // code-specific detail each; n_drives = 0 for the other codes.
  int n_drives = 0;
  std::int16_t drive_node[kMaxDrives] = {};
  std::int32_t drive_detail[kMaxDrives] = {};
};

struct LockstepAck {
  std::int64_t seq = 0;  // tick answered
  double t = 0.0;
  std::int64_t cycles = 0;
};

// One cycle's telemetry and health (the I/O thread turns it into vehicle_state_t, task_state_t,
// action_state_t and daemon_status_t).
struct CycleSample {
  double t = 0.0;
  std::int64_t cycle = 0;
  std::int8_t mode = 0;
  std::int8_t hold_reason = 0;  // HoldReason
  std::int32_t active_faults = 0;
  std::int8_t controller_status = 0;
  std::int16_t action = -1;
  std::int16_t previous_action = -1;
  double switch_time = 0.0;
  bool in_transition = false;
  int nq = 0;
  double q[kMaxJoints] = {}, qdot_cmd[kMaxJoints] = {};
  int n_thrusters = 0;
  double thruster_speed_cmd[kMaxThrusters] = {};
  double vehicle_position[3] = {}, vehicle_orientation[4] = {1, 0, 0, 0};
  double vehicle_velocity_cmd[6] = {};
  // The object frame: with one arm its tool frame; with several the mean of the per-arm estimates (the
  // frame the object task drives to the goal, algorithm.md 6), which are sent too (closed-chain check).
  double tool_position[3] = {}, tool_orientation[4] = {1, 0, 0, 0};
  double tool_twist[6] = {};  // commanded object (tool-frame) twist J qdot + S v on <w>
  int n_tool_estimates = 0;   // 0 with one arm, else one per arm
  double tool_estimate_position[kMaxArms][3] = {}, tool_estimate_orientation[kMaxArms][4] = {};
  double constraint_residual = 0.0;  // two arms: |Ja qdot_a - Jb qdot_b| of the joint command (eqs. 1-3)
  double goal_position_error[3] = {}, goal_orientation_error[3] = {};
  bool goal_commanded =
      false;  // the supervisor set the goal (echoed so that it knows the errors are its goal's)
  double goal_position[3] = {}, goal_orientation[4] = {1, 0, 0, 0};
  // tasks (rows concatenated in task order)
  int n_tasks = 0;
  int task_rows[kMaxTasks] = {};
  double task_level_activation[kMaxTasks] = {};
  double activation[kMaxTaskRows] = {}, reference[kMaxTaskRows] = {}, error[kMaxTaskRows] = {},
         value[kMaxTaskRows] = {};
  double velocity[kMaxTaskRows] = {};  // J_row ydot of the executed command [qdot_cmd; nu_ref]
  int n_levels = 0;
  double level_activation[kMaxLevels] = {};
  // loop
  std::int64_t cycles = 0, deadline_misses = 0, skipped = 0;
  double cycle_time_last = 0, cycle_time_mean = 0, cycle_time_max = 0;
  double wakeup_p50 = 0, wakeup_p99 = 0, wakeup_max = 0;
  double navigation_age = -1, supervisor_age = -1;
  std::int64_t cycle_allocations = -1;  // heap allocations counted inside cycles (-1: not monitored)
  BusTotals bus;
  // cooperation (kinematic layer status)
  const char* coop_mode = "";  // static string ("" for a single vehicle)
  std::int16_t coop_partners = 0, coop_partners_fresh = 0;
  std::int16_t coop_silent_partner = -1;
  double coop_silent_age = 0.0, coop_fade = 1.0;
  std::uint64_t exchange_dropped = 0;                     // exchange messages lost in the hand-off queues
  std::uint64_t exchange_out_of_bounds = 0;               // exchange messages rejected by the agent's bounds
  std::uint64_t packet_bad_tag = 0, packet_replayed = 0;  // compact packets refused by the agent
};

// The queues shared by one daemon's control thread and its I/O thread.
struct Handoff {
  SpscQueue<NavSample, 64> navigation;         // I/O -> control
  SpscQueue<SupervisorSample, 64> supervisor;  // I/O -> control
  SpscQueue<PartnerSample, 64> partners;       // I/O -> control
  SpscQueue<ExchangeRecord, 64> exchange_in;   // I/O -> control (cooperative exchange)
  SpscQueue<ExchangeRecord, 64> exchange_out;  // control -> I/O
  SpscQueue<CycleSample, 16> cycles;           // control -> I/O
  SpscQueue<FaultEvent, 256> faults;           // control -> I/O
  SpscQueue<LockstepAck, 256> acks;            // control -> I/O
};

}  // namespace uvms::daemon
