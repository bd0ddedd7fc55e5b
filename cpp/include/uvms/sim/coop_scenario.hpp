// N-agent cooperative transport scenario (algorithm.md 8, 9, 10 checks 16-21): N >= 2 single-arm
// UVMS agents grasp one rigid object and carry it to a goal. Each agent is a coop::CoopAgent with its
// own model, estimate and hierarchy; they exchange only encoded LCM messages over a link (LCM memq://
// in this process, or the link model of link_model.hpp), the partner vehicle positions of the
// vehicle-distance task included (no oracle). The cycle is synchronous, as in the paper (agreement
// delay 0, slot = step index): all agents optimise, publish their proposal (and position when due),
// receive, coordinate, publish their scale factor, receive, finish; then each agent's state is
// integrated with its own command (kinematic step of section 4) and, with rigid_object, the vehicles are
// placed so that every arm holds the one rigid object (the closed chain of the paper's section IV, as
// the hardware-in-the-loop fleet does).
//
// Scenario YAML (config/coop_2.yaml, config/coop_3.yaml document every key):
//   agent_config: FILE           the agents' controller YAML (relative to the scenario file)
//   object: NAME                 channel prefix COOP_<NAME>_*
//   policy: mean|weighted|projected   mu0, mu_length_m, output_scaling, vehicle_velocity_max [6]
//   law: paper|constrained       the cooperative law (agent.hpp Law)
//   position_period, position_timeout, exchange_timeout, transition_time   [s] (agent.hpp AgentConfig)
//   extrapolate_positions: true|false   carry a partner's position with the object (agent.hpp)
//   rigid_object: true|false     the object holds the grasps together (default true; see holdRigidObject)
//   dt, duration                 [s]
//   object_start: {position, rpy_deg}   goal: {position, rpy_deg}
//   goal_tolerance_m, goal_tolerance_rad
//   link: {type: memq|model, profile, rate_hz, bitrate_bps, latency_s, jitter_s, loss, burst, tdma, seed}
//                                memq (the default without a profile) or the link model; the profile
//                                (link_model.hpp linkProfile) gives the defaults, every other key overrides
//   agents: [{id, grasp_yaw_deg}, ...]  agent i grasps the object rotated by grasp_yaw about the
//           object z axis; its vehicle starts where its arm, at the nominal posture q0, holds it.
//
// Outputs: preallocated per-cycle records for every agent, the acceptance metrics (ScenarioMetrics,
// per agent AgentMetrics: definitions there), and optionally
// one LCM log holding every agent's telemetry (UVMS_*_<id>, readable by uvms.summary / uvms.plot)
// and every exchanged message (COOP_*), in time order.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "uvms/coop/agent.hpp"
#include "uvms/coop/link.hpp"
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::sim {

class TelemetryLog;

struct ScenarioAgent {
  int id = 0;
  double grasp_yaw_deg = 0.0;
  // Navigation error of this vehicle: its navigation reports the vehicle origin at the true position +
  // nav_position_bias_m + nav_position_drift_mps t (world frame). The agent controls with what its
  // navigation reports; the object and the other vehicles move as they truly do.
  Vector3 nav_position_bias_m = Vector3::Zero();
  Vector3 nav_position_drift_mps = Vector3::Zero();
};

struct ScenarioConfig {
  std::string file;          // the scenario YAML (for messages)
  std::string agent_config;  // absolute path of the agents' controller YAML
  std::string object = "OBJ";
  coop::PolicyParams policy;
  coop::Law law = coop::Law::Constrained;  // the shipped default (config/README.md)
  bool output_scaling = true;
  double position_period = 1.0, position_timeout = 5.0;  // s (agent.hpp AgentConfig)
  bool extrapolate_positions = true;
  bool rigid_object = true;
  double exchange_timeout = 0.5, transition_time = 1.0;  // s
  // Shared object estimate (agent.hpp): period of the estimate messages (0: not shared) and time constant.
  double estimate_period = 1.0, estimate_time_constant = 2.0;  // s
  // Over a link with delay or a message rate below the control rate the agents use the delayed exchange
  // (agent.hpp): the proposals of the agreed slots as they came (false, measured better: config/README.md)
  // or predicted partner proposals (true).
  bool predict_partners = false;
  // A partner silent for this many of its message intervals (plus the link's delay) fades the agents out
  // into the object hold (the timeout is never shorter than exchange_timeout).
  double exchange_timeout_intervals = 4.0;
  // Delayed exchange: the team acts at full speed on information up to this old; on older information
  // (agreement delay + message interval of the link) its common velocity is scaled by this / that age.
  double delay_tolerance_s = 1.0;
  Vector6 vehicle_velocity_max = (Vector6() << 1.0, 1.0, 1.0, 0.5, 0.5, 0.5).finished();
  double dt = 0.01;
  double duration = 150.0;
  Isometry object_start = Isometry::Identity();
  Isometry goal = Isometry::Identity();
  double goal_tolerance_m = 0.01, goal_tolerance_rad = 0.01;
  std::string link = "memq";    // memq | model
  coop::LinkParams link_model;  // type model
  std::vector<ScenarioAgent> agents;
};

// Loads and validates a scenario YAML; throws std::invalid_argument "FILE: KEY: problem".
ScenarioConfig loadScenario(const std::string& path);

// Per-agent records, one column per cycle, preallocated for the whole run.
struct AgentRecords {
  int id = 0;
  Matrix q, qdot;                           // nq x N
  Matrix vehicle_position;                  // 3 x N
  Matrix vehicle_velocity;                  // 6 x N (body)
  Matrix object_position;                   // 3 x N own estimate
  Matrix position_error;                    // 3 x N  p_g - p_o (own estimate)
  Matrix orientation_error;                 // 3 x N  rho(R_o, R_g)
  Matrix xstar, xc, realised;               // 6 x N
  Vector mu, scale, tilt;                   // N
  Eigen::VectorXi partners_fresh, status;   // N
  Eigen::VectorXi partner_positions, mode;  // N: positions fed to the VVD task, coop::CoopMode
  Vector fade;                              // N: cooperation factor c
  Matrix true_object_position;              // 3 x N: where the object truly is (this agent's grasp)
};

// Per-agent figures of a run (the README's law table; all over the whole run unless stated).
struct AgentMetrics {
  int id = 0;
  double final_position_error_m = 0.0, final_orientation_error_rad = 0.0;  // own estimate, last cycle
  // The first record time from which on |p_g - p_o| < 1 cm in every later cycle of the run; NaN when
  // the last cycle is not below 1 cm.
  double time_to_1cm_s = 0.0;
  // Mean over the cycles of |linear part of the realised object twist| and of |linear part of xref|
  // (the object task's reference); speed_ratio = the first / the second (NaN if the latter is 0).
  double mean_speed_mps = 0.0, mean_ref_speed_mps = 0.0, speed_ratio = 0.0;
  double min_joint_margin_rad = 1e300;  // min over joints and cycles to the URDF limits
  double max_tilt_rad = 0.0;            // max over cycles of the vehicle's tilt
  // Worst safety-row violation: over the cycles where an inequality row's effective activation
  // (task activation x level a_T) is >= 0.5 and its reference xref_row != 0, the largest
  // max(0, -sign(xref_row) J_row ydot) with ydot the command as executed: the velocity with which the
  // row moves against its own reference. Task (index in the agent's controller), row and time of the
  // worst one (-1: none).
  double max_safety_row_violation = 0.0;
  int violation_task = -1;
  int violation_row = -1;
  double violation_t = 0.0;
  // End-of-run activation (task activation x level a_T) of every row of every inequality task
  // (JL, MAN, HA, VVD), by task name.
  std::vector<std::pair<std::string, Vector>> final_safety_activations;
  double time_in_hold_s = 0.0;  // cycles in CoopMode::HoldingObject x dt
  int64_t bytes_sent = 0;       // over the link, every message of this agent
  // Of the true object pose (the object as it is, not as the agent's navigation sees it), last cycle.
  double true_final_position_error_m = 0.0, true_final_orientation_error_rad = 0.0;
};

struct ScenarioMetrics {
  double max_object_twist_mismatch = 0.0;  // max over steps and pairs |xdot_real,i - xdot_real,j|
  // Estimate disagreement: |p_o,i - p_o,j| of the estimates the agents steer (shared estimate applied),
  // max over steps and pairs, and at the last step.
  double max_estimate_drift_m = 0.0;
  double max_estimate_drift_rad = 0.0;  // same for the orientation estimates
  double final_estimate_disagreement_m = 0.0, final_estimate_disagreement_rad = 0.0;
  // Object stretch: max over steps and pairs of |integral of (v_i - v_j) dt|, v the linear part of the
  // object twist each agent's command realises: the relative displacement of the grasp frames that the
  // commands demand from the rigid object (what would separate the grasps if the object gave way).
  double max_object_stretch_m = 0.0;
  double min_vehicle_distance_m = 1e300;  // min over steps and pairs of vehicle origin distances
  double vvd_min_distance_m = 0.0;        // d_m of the vehicle-distance task (0.6 d(0) of the closest pair)
  double max_tilt_after_2s_rad = 0.0;     // over agents
  double min_joint_margin_rad = 1e300;    // min over agents, joints and steps to the URDF limits
  double max_ydot_step = 0.0;             // max over agents and steps |ydot_k+1 - ydot_k|
  double max_xc_step = 0.0;               // max over steps |xdot_c,k+1 - xdot_c,k| (agent 0)
  double max_halves_mismatch = 0.0;       // projected policy: max |xt_i - xt_j| of the agents' halves
  double min_scale = 1.0;                 // smallest common scale factor applied
  int failed_cycles = 0;                  // cycles in which some agent returned an error
  std::vector<AgentMetrics> agent;        // per agent, in scenario order
};

struct ScenarioOptions {
  std::string log_path;  // one LCM log of all agents and every exchanged message; empty = none
  // Overrides (< 0 / empty: keep the YAML's)
  int agents = -1;  // use the first N agents of the file
  std::string policy;
  std::string law;  // paper | constrained
  double dt = -1.0, duration = -1.0;
  bool has_goal = false;
  Isometry goal = Isometry::Identity();
  // The link: a named profile of the link model (link_model.hpp; "": the YAML's link) and single numbers
  // overriding it (< 0: the profile's / the YAML's).
  std::string link_profile;
  double link_latency_s = -1.0, link_loss = -1.0, link_bitrate_bps = -1.0;
  int64_t link_seed = -1;
  // The run lasts the duration paced by the link (coop::linkPacedDuration with the link's stale gain), so
  // that a slow link has the time the mission needs over it.
  bool link_paced = false;
};

class CoopScenario {
 public:
  CoopScenario(const ScenarioConfig& cfg, const ScenarioOptions& opt = {});
  ~CoopScenario();
  CoopScenario(const CoopScenario&) = delete;
  CoopScenario& operator=(const CoopScenario&) = delete;

  // One synchronous cycle of every agent. InvalidArgument when the run is finished; otherwise the
  // first non-Ok agent status (the run goes on with that agent's zero command).
  Status step() noexcept;
  int run(int max_steps = -1) noexcept;
  // Flushes and merges the log (end of run; allocates). Called by the destructor if not done.
  void finishLog();

  bool done() const noexcept { return k_ >= total_; }
  int stepsDone() const noexcept { return k_; }
  int totalSteps() const noexcept { return total_; }
  double dt() const noexcept { return cfg_.dt; }
  const ScenarioConfig& config() const noexcept { return cfg_; }
  int numAgents() const noexcept { return static_cast<int>(agents_.size()); }
  const coop::CoopAgent& agent(int i) const noexcept { return *agents_[static_cast<std::size_t>(i)]; }
  coop::CoopAgent& agent(int i) noexcept { return *agents_[static_cast<std::size_t>(i)]; }
  const UvmsState& state(int i) const noexcept { return states_[static_cast<std::size_t>(i)]; }
  const AgentRecords& records(int i) const noexcept { return rec_[static_cast<std::size_t>(i)]; }
  const Vector& time() const noexcept { return t_; }
  const ScenarioMetrics& metrics() const noexcept { return met_; }
  const Isometry& goal() const noexcept { return goal_; }
  const Isometry& objectStart() const noexcept { return cfg_.object_start; }
  double tiltBound() const noexcept { return tiltMax_; }
  const coop::Link& link(int i) const noexcept { return *links_[static_cast<std::size_t>(i)]; }
  // Bytes of one exchange message of the configured policy (62 / 70 / 238) and of the scale message.
  int bytesPerExchangeMessage() const noexcept { return coop::encodedSize(cfg_.policy.kind); }
  int64_t exchangeMessagesLogged() const noexcept { return exLogged_; }
  // The agents' exchange timing: agreement delay [cycles] (0: synchronous, as in the paper) and the
  // exchange timeout they use [s].
  int agreementDelay() const noexcept { return timing_.agreement_delay; }
  double exchangeTimeout() const noexcept { return timing_.exchange_timeout; }
  double fadeLead() const noexcept { return timing_.fade_lead; }
  // Delayed exchange: the largest compact packet one transmission may carry (0: no limit).
  int maxPacketBytes() const noexcept { return timing_.max_packet_bytes; }
  double staleGain() const noexcept { return timing_.stale_gain; }

 private:
  void logMessage(const char* channel, const uint8_t* data, int size, double t) noexcept;
  void record(Status s) noexcept;
  void logCycle() noexcept;
  void recordAgentMetrics(int i) noexcept;
  void finishMetrics() noexcept;  // the end-of-run figures as of the last step
  void holdRigidObject() noexcept;

  ScenarioConfig cfg_;
  ScenarioOptions opt_;
  Isometry goal_ = Isometry::Identity();
  std::vector<std::unique_ptr<coop::CoopAgent>> agents_;
  std::vector<UvmsState> states_;
  std::unique_ptr<coop::LcmBus> bus_;
  std::unique_ptr<coop::ModelMedium> medium_;
  std::vector<std::unique_ptr<coop::Link>> links_;
  std::vector<AgentRecords> rec_;
  std::vector<std::unique_ptr<TelemetryLog>> tlogs_;
  std::vector<std::string> tlogPaths_;
  void* exLog_ = nullptr;  // lcm_eventlog_t of the exchanged messages
  std::string exLogPath_;
  int64_t exLogged_ = 0;
  bool logFinished_ = false;
  Vector t_;
  ScenarioMetrics met_;
  double tiltMax_ = 0.0;
  int total_ = 0, k_ = 0;
  coop::ExchangeTiming timing_;  // of the scenario's link (link_setup.hpp)
  std::vector<Vector> prevYdot_;
  Vector6 prevXc_ = Vector6::Zero();
  std::vector<int> lastAbove1cm_;  // per agent: last step with |e_p| >= 1 cm (-1: none)
  std::vector<double> speedSum_, refSpeedSum_;
  std::vector<std::vector<int>> safetyTasks_;  // per agent: indices of its inequality tasks
  std::vector<UvmsData> kin_;                  // per agent: kinematics for holdRigidObject
  std::vector<Isometry> toolToObject_;         // per agent: its grasp
  std::vector<UvmsState> measured_;            // per agent: the state its navigation reports
  std::vector<Vector3> stretch_;               // per pair (i < j, row-major): integral of v_i - v_j
  std::vector<int64_t> holdCycles_;
};

}  // namespace uvms::sim
