// One cooperating UVMS agent (algorithm.md 8.2-8.5): its own model and kinematics, its own estimate
// of the object pose (its own forward kinematics: the tool frame of its arm is the object frame),
// its own hierarchy (the control::Controller from its mission YAML, e.g. config/agent_coop.yaml:
// JL, MAN, HA, VVD, OBJ, VMM, damping), the two-run scheme of section 7 and an Exchange. It talks to
// the other agents only through a Link of encoded LCM messages.
//
// One control cycle at time t (slot k) is split at the exchange points so that the same code serves a
// synchronous in-process simulation, several processes, and several vehicles:
//   optimise(t, state, k) partner positions from the link -> the vehicle-distance task; kinematics,
//                        tasks; the law's proposal xdot_i* (Paper: FIRST_RUN -> (rho, P), SECOND_RUN;
//                        Constrained: J_t ydot of the one-run solve); mu = mu0 + |xdot_ref - xdot*|,
//                        H = H(Q~_s); packs the proposal message of slot k
//   sendProposal(link)   publishes it                                         (link I/O)
//   sendPosition(link)   the vehicle position, every position_period            (link I/O)
//   receive(link)        hands every arrived message to the Exchange          (link I/O)
//   coordinate()         cooperation mode and fade factor c from the partners' ages; xdot_c from every
//                        agent's proposal of slot k - agreement_delay (fixed id order, ZOH if
//                        missing); the law's re-tune on xdot_c; own scale c s_i; packs the scale
//   sendScale(link), receive(link)                                             (link I/O)
//   finish()             s = min over the agents' scales of slot k - agreement_delay; ydot = s [qdot; v]
// cycle(t, state, k, link) runs the whole sequence for one agent (non-blocking receives: messages that
// have not arrived are held and counted).
//
// Over a slow link (delayed_exchange, with agreement_delay >= 1) the agent sends at the link's pace, in the
// cycles its schedule allows (schedule.due), one exchange of proposal and scale after coordinate() (the
// proposal then goes with the scale, sendProposal sends nothing); the common velocity of slot k combines
// every agent's newest SENT proposal of a slot <= k - agreement_delay (own included), so that every
// agent combines the same numbers and applies the same common velocity in the same cycle. With
// predict_partners each of those proposals x_j*(n_j) is carried forward to slot k by how the own object
// reference moved since: x_j*(n_j) + xref(k) - xref(n_j) (predicted partner proposals); that part is
// then not delayed, but it comes from each agent's own estimate, so the agents' common velocities differ
// while the estimates disagree (measured worse on the shipped scenarios: config/README.md). With
// agreement_delay 0 and every cycle due, the exchange is the paper's synchronous one.
//
// Shared object estimate (estimate_period > 0): every agent sends its own estimate of the object pose at
// a low rate; each compares a partner's estimate of slot n with its own estimate of the same slot n and
// moves a correction C (a small world-frame pose offset, wTo = C wTo_own) towards the mean offset of all
// agents, with a first-order filter of time constant estimate_time_constant, so every agent converges to
// the mean estimate without a jump in any velocity; the object task steers the corrected estimate.
//
// optimise(), coordinate() and finish() allocate nothing, lock nothing, throw nothing. LCM link I/O
// allocates inside liblcm (see link.hpp); the model link (ModelLink) does not. NaN/Inf anywhere -> an error
// status and a zero command.
#pragma once
#include <array>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uvms/control/controller.hpp"
#include "uvms/coop/compact.hpp"
#include "uvms/coop/fade_plan.hpp"
#include "uvms/coop/link.hpp"
#include "uvms/coop/link_model.hpp"
#include "uvms/coop/link_setup.hpp"
#include "uvms/coop/messages.hpp"
#include "uvms/coop/policy.hpp"
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::icat {
class HierarchyModel;
class HierarchyData;
class TwoRunModel;
class TwoRunData;
}  // namespace uvms::icat

namespace uvms::coop {

// The cooperative law: how an agent proposes its object twist xdot_i* and how it re-tunes on the
// common xdot_c. Each pairs a proposal with the re-tune of the same scheme (algorithm.md 8.3,
// "Consistency rule"):
//   Paper        proposal = SECOND_RUN optimum (paper eqs. 11-12), re-tune in closed form
//                qdot = rho + P xdot_c, v = S^-1 (xdot_c - J qdot) (eqs. 13-14).
//   Constrained  proposal = J_t ydot of the agent's one-run iCAT solve; re-tune by a second iCAT solve
//                over ydot with the cooperation constraint J_t ydot = xdot_c at top priority (A = I)
//                and the agent's own hierarchy below it (JOE17 style, 8.3 R-b).
enum class Law { Paper, Constrained };
// "paper" | "constrained"; throws std::invalid_argument naming the value otherwise.
Law parseLaw(const std::string& name);
const char* lawName(Law l) noexcept;

// Cooperation state of an agent (reported by the daemon in daemon_status_t).
//   Cooperating    every partner's proposal younger than the exchange timeout
//   FadingOut      a partner went silent: the cooperation factor c ramps 1 -> 0 (bell, transition_time)
//   HoldingObject  c = 0: the agent commands zero output (arm stopped, vehicle velocity 0; the daemon
//                  then holds the vehicle's pose), so the object is not moved and the grasp not pulled
//   FadingIn       every partner is back: c ramps 0 -> 1
// Synchronous exchange: the factor c multiplies the agent's own output scale s_i before it is sent, so
// the common scale min_j s_j fades every agent that still hears this one at the same time (the realised
// object twists stay equal during the fade). Delayed exchange: every agent announces the decisions that
// start its ramps ahead of time (fade_plan.hpp) and all apply the min of the announced factors; the mode
// then reports that team factor (a partner's announced fade-out fades this agent too).
enum class CoopMode { Cooperating = 0, FadingOut = 1, HoldingObject = 2, FadingIn = 3 };
const char* coopModeName(CoopMode m) noexcept;

struct AgentConfig {
  std::string mission_file;          // the agent's controller YAML (config/agent_coop.yaml)
  int id = 0;                        // agent id (exchange sender id)
  std::vector<int> partners;         // ids of the other agents carrying the object
  std::string object = "OBJ";        // object name (exchange channels COOP_<object>_*)
  PolicyParams policy;               // mean | weighted | projected, mu0, regularisations
  std::string object_level = "OBJ";  // hierarchy level of the object task (H is taken before it)
  Law law = Law::Constrained;        // the shipped default, chosen by measurement (config/README.md)
  bool output_scaling = true;        // common output scale (8.5); off: s_i = 1, the scale still carries c
  Vector6 vehicle_velocity_max = (Vector6() << 1.0, 1.0, 1.0, 0.5, 0.5, 0.5).finished();  // |v| bounds
  bool has_goal = false;  // true: goal (of the object frame) overrides the mission's goal
  Isometry goal = Isometry::Identity();
  // The object frame <o> seen from this agent's tool frame <t> (its grasp): wTo = wTt tTo. A pure
  // rotation (same origin), so twists of <t> and <o> on <w> are identical and every agent exchanges
  // the twist of the same physical frame; the agent's object task steers <t> to wTg tTo^-1.
  Isometry tool_to_object = Isometry::Identity();

  // ---- timing of the exchange (one implementation for the simulation and the daemons) ----
  // Every cycle has a slot number shared by all agents (the simulation's step index; a daemon's
  // llround(t / period) on a common time base). The common velocity of slot k combines every agent's
  // proposal of slot k - agreement_delay (own included, kept by the agent), so all agents combine the
  // same numbers although a message sent in one cycle reaches the partners only in a later one:
  // 0 = synchronous, as in the paper (the in-process simulation), 1 = the daemons. The common output
  // scale of slot k is the min of the scales of slot k - agreement_delay likewise.
  // A partner whose proposal of that slot is missing contributes its newest older one (held, counted);
  // over a slow link a transmission of the partner's that was lost is predicted (own_trend below).
  double period = 0.01;           // s: control period
  int agreement_delay = 0;        // cycles (0 .. kMaxAgreementDelay)
  double exchange_timeout = 0.5;  // s: a partner silent longer than this -> fade out into the object hold
  double transition_time = 1.0;   // s: duration of the fade out / fade in (bell of algorithm.md 3.5)
  // Partner vehicle positions for the vehicle-distance task (5.9) travel over the link as a low-rate
  // message (coop_position_t, channel COOP_<object>_POS), never from an oracle.
  double position_period = 1.0;  // s between two position messages of this agent
  // s: an older partner position is not used. Over a slow link whose packets carry a position only every
  // low_rate_every-th transmission the agent raises it to what the link allows (positionTimeout()).
  double position_timeout = 5.0;
  // Between messages, a partner's position moves with the object since it was measured (the partner
  // holds the same object: p(k) = wTo(k) wTo(n)^-1 p(n), by this agent's own estimate); false: hold it.
  bool extrapolate_positions = true;
  // ---- the delayed exchange over a slow link (see the top of this file) ----
  bool delayed_exchange = false;  // false: proposal before coordinate(), scale after, every cycle
  ExchangeSchedule schedule;      // the cycles in which this agent transmits (default: every cycle)
  bool predict_partners = false;  // carry the combined proposals forward to the current slot
  // A partner's transmission lost: extrapolate its proposal along the slope of its newest two to the
  // slot of the lost one instead of holding the newest (messages.hpp ExchangeConfig; false: hold).
  bool extrapolate_missed = true;
  // ... and along this agent's own proposal since the partner's newest (messages.hpp OwnProposalTrend):
  // the agents steer the same object to the same goal, so their proposals change alike, through the
  // deceleration before the goal that no straight line follows. A packet that carries the position or
  // estimate instead of the proposal is then predicted the same way, and its sender combines its current
  // proposal (false: the sender held its previous one, and so do the partners). With extrapolate_missed
  // (messages.hpp ExchangeConfig::own_trend); the same in every agent of a team: a sender and its
  // partners must agree on what a packet without a proposal stands for.
  bool own_trend = true;
  // Delayed exchange: the cooperation factor c is not sent as a number but as the decision that starts
  // its ramp (fade_plan.hpp, "fades announced ahead"): a ramp starts fade_lead seconds after the decision
  // and lasts transition_time; every agent applies min over the team's announced factors of its slot.
  // link_setup.hpp derives fade_lead from the link (a few transmission intervals).
  double fade_lead = 0.0;
  // Factor on the common velocity of the delayed exchange (0, 1]: the older the information the team
  // acts on, the more slowly it acts (the scenario derives it from the link: delay_tolerance_s over
  // the oldest a combined proposal can be), so the delayed loop stays damped.
  double stale_gain = 1.0;
  // Compact packets (messages.hpp ExchangeConfig::compact): over a link that takes one transmission per
  // slot the delayed exchange sends one signed packet per due cycle: the proposal and scale, and the
  // position and estimate when due and when they fit into max_packet_bytes (0: no limit). When they do
  // not fit, every low_rate_every-th packet carries them instead of the proposal (the partners then
  // predict this agent's proposal as for a lost packet, own_trend).
  bool compact = false;
  std::shared_ptr<const CompactLayout> compact_layout;  // null: compact.hpp's defaults
  std::map<std::uint32_t, crypto::KeyBytes> keys;       // every agent's key (own included)
  int max_packet_bytes = 0;
  int low_rate_every = 4;
  // ---- shared object estimate ----
  double estimate_period = 0.0;         // s between two estimate messages of this agent; 0: not shared
  double estimate_time_constant = 2.0;  // s: first-order convergence of the correction
};
// What a link's exchange timing (link_setup.hpp) sets in an agent's configuration, the same for the
// simulator and the daemons: agreement delay, exchange timeout and, over a slow link, the delayed
// exchange of compact packets with its packet size, stale gain and fade lead. The keys and the
// transmission schedule stay the caller's.
void applyExchangeTiming(const ExchangeTiming& x, AgentConfig& a);

// Agreement delay bounds [cycles]: of the synchronous-order exchange (proposal before coordinate(), kept
// every cycle) and of the delayed exchange over a slow link (20 s at 100 Hz).
inline constexpr int kMaxSyncAgreementDelay = 4;
inline constexpr int kMaxAgreementDelay = 2000;

// Everything the agent computed in its last cycle (for logging, tests and the scenario runner).
struct AgentCycle {
  int32_t seq = -1;
  double t = 0.0;
  Status status = Status::NotConfigured;
  Vector6 xref = Vector6::Zero();   // desired object twist of the object task (this agent)
  Vector6 xstar = Vector6::Zero();  // own proposal xdot_i* (the law's)
  double mu = 1.0;
  Matrix6 H = Matrix6::Identity();                  // admissible subspace (projected policy; else I)
  Vector6 xc = Vector6::Zero();                     // common object twist (own half)
  int agents_combined = 0;                          // proposals in the combination (self included)
  int partners_fresh = 0;                           // partners whose proposal of combined_slot had arrived
  double own_scale = 1.0, scale = 1.0;              // s_i and the common s
  Vector qdot;                                      // commanded joint velocities (s applied)
  Vector6 v = Vector6::Zero();                      // commanded vehicle body twist (s applied)
  Vector ydot;                                      // [qdot; v]
  Vector6 realised_twist = Vector6::Zero();         // J qdot + S v of the command (= s xdot_c)
  Isometry object_pose = Isometry::Identity();      // the estimate the agent steers: C wTo_own
  Isometry own_object_pose = Isometry::Identity();  // own estimate wTo_own = wTt tTo (navigation + FK)
  Vector6 estimate_correction = Vector6::Zero();    // C as [translation; rotation vector] (world)
  int estimates_shared = 0;                         // partner estimates in the correction's target
  int32_t slot = -1;                                // the cycle's slot number
  int32_t combined_slot = -1;                       // slot whose proposals made xc (slot - agreement_delay)
  CoopMode mode = CoopMode::Cooperating;
  double fade = 1.0;          // cooperation factor c in [0, 1] applied to the output
  int silent_partner = -1;    // id of the partner that caused the fade (-1: none)
  double silent_age = 0.0;    // s since that partner's last accepted proposal
  int partner_positions = 0;  // partner positions fed to the vehicle-distance task
};

class CoopAgent : private OwnProposalTrend {
 public:
  // Throws std::invalid_argument (naming the file/key) on configuration errors: mission file,
  // partner set, object level missing, a model with other than one arm.
  explicit CoopAgent(const AgentConfig& cfg);
  ~CoopAgent();
  CoopAgent(const CoopAgent&) = delete;
  CoopAgent& operator=(const CoopAgent&) = delete;

  const AgentConfig& config() const noexcept { return cfg_; }
  int id() const noexcept { return cfg_.id; }
  const control::Controller& controller() const noexcept { return *ctrl_; }
  control::Controller& controller() noexcept { return *ctrl_; }
  const UvmsModel& model() const noexcept;
  Exchange& exchange() noexcept { return *exchange_; }
  const Exchange& exchange() const noexcept { return *exchange_; }
  const Coordinator& coordinator() const noexcept { return *coord_; }
  const icat::TwoRunData& twoRun() const noexcept { return *two_; }
  const AgentCycle& last() const noexcept { return cyc_; }
  const Isometry& goal() const noexcept { return goal_; }  // of the object frame
  // s: a partner position older than this is not used (position_timeout, raised to what a slow link allows)
  double positionTimeout() const noexcept { return positionTimeout_; }

  // Phase commands of the supervisor address the agent's own controller (same actions, same
  // transitions); the goal is of the object frame.
  Status setGoal(const Isometry& wTo_goal) noexcept;

  // One cycle, split at the exchange points (see the top of this file). slot: the cycle's common slot
  // number (strictly increasing). optimise() also feeds the controller the partner positions that the
  // link brought (fresh within positionTimeout()).
  Status optimise(double t, const UvmsState& state, int32_t slot) noexcept;
  Status sendProposal(Link& link, double t) noexcept;
  // Sends this agent's vehicle position when position_period has elapsed since the last one (no-op
  // otherwise): the low-rate message of the vehicle-distance task.
  Status sendPosition(Link& link, double t) noexcept;
  // Sends this agent's object estimate when estimate_period has elapsed (and, delayed, in a due cycle);
  // no-op when the estimate is not shared.
  Status sendEstimate(Link& link, double t) noexcept;
  int packetsSent() const noexcept { return static_cast<int>(packetsSent_); }
  int receive(Link& link, double t) noexcept;
  Status coordinate() noexcept;
  Status sendScale(Link& link, double t) noexcept;
  Status finish() noexcept;
  // optimise, sendProposal, sendPosition, sendEstimate, receive, coordinate, sendScale, receive, finish.
  Status cycle(double t, const UvmsState& state, int32_t slot, Link& link) noexcept;

 private:
  Status fail(Status s) noexcept;
  void feedPartnerPositions(int32_t slot) noexcept;
  void updateFade() noexcept;
  Status retune() noexcept;
  // Own entry of slot `slot` in the history (exact, else the newest older one); -1: none.
  int ownEntry(int32_t slot) const noexcept;
  bool delayed() const noexcept { return cfg_.delayed_exchange; }
  void keepOwnProposal(int32_t slot) noexcept;  // into the ring of sent proposals
  void keepOwnScale() noexcept;                 // this cycle's scale into the ring of sent scales
  void applyGoal() noexcept;                    // the controller's goal from goal_ and the correction
  bool positionDue(int32_t slot) const noexcept;
  bool estimateDue(int32_t slot) const noexcept;
  Status sendPacket(Link& link, double t) noexcept;  // delayed + compact: the packet of a due cycle
  // The object task's reference and the own estimate of slot `slot` (false: older than the history).
  int historyIndex(int32_t slot) const noexcept;
  bool change(int32_t from, int32_t to, Vector6& d) const noexcept override;  // OwnProposalTrend
  void predictProposals(int n) noexcept;
  void updateEstimateCorrection() noexcept;

  AgentConfig cfg_;
  std::unique_ptr<control::Controller> ctrl_;
  std::unique_ptr<icat::TwoRunModel> twoModel_;
  std::unique_ptr<icat::TwoRunData> two_;
  // Constrained law: the re-tune hierarchy (cooperation constraint, then the controller's levels).
  std::unique_ptr<icat::HierarchyModel> retuneModel_;
  std::unique_ptr<icat::HierarchyData> retune_;
  std::unique_ptr<Exchange> exchange_;
  std::unique_ptr<Coordinator> coord_;
  std::unique_ptr<ExchangeSink> sink_;
  Isometry goal_ = Isometry::Identity();
  AgentCycle cyc_;
  // Rings of the own sent proposals and scales (seq -1 = empty): the combined slot lags by
  // agreement_delay cycles, in each of which the agent may have sent.
  int ownCap_ = 1;
  std::vector<Proposal> ownHist_;
  std::vector<int32_t> ownScaleSeq_;
  std::vector<double> ownScale_;
  int64_t ownSent_ = 0, ownScalesSent_ = 0;
  // Per slot, over the last history_ slots: the object task's reference and the own estimate.
  int history_ = 1;
  std::vector<Vector6> xrefHist_, xstarHist_;
  std::vector<Isometry> ownPoseHist_;
  std::vector<int32_t> histSlot_;
  int32_t lastEstimateSlot_ = -1;
  double positionTimeout_ = 5.0;  // s: cfg.position_timeout, or what the link allows (positionTimeout())
  int64_t packetsSent_ = 0;
  CompactPacket packet_;  // the packet being sent (compact)
  std::array<Proposal, kMaxAgents> gathered_{};
  std::array<Vector3, kMaxAgents> partnerPos_{};
  std::array<bool, kMaxAgents> partnerMissing_{};
  int objectTask_ = -1;
  int32_t firstSlot_ = -1, lastSlot_ = -1, lastPositionSlot_ = -1;
  double fadeStart_ = 1.0, fadeGoal_ = 1.0;  // current ramp of c (algorithm.md 3.5, from the current c)
  int32_t fadeSlot_ = 0;                     // slot at which that ramp started
  FadeHistory ownFade_;                      // delayed exchange: own announced decisions (fade_plan.hpp)
  Vector qdotMax_;
  Vector vMax_;
  Vector qdotRaw_;
  Vector vRaw_;
  bool optimised_ = false, coordinated_ = false;
};

}  // namespace uvms::coop
