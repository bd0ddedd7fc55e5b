// One cooperating UVMS agent (algorithm.md 8.2-8.5): its own model and kinematics, its own estimate
// of the object pose (its own forward kinematics: the tool frame of its arm is the object frame),
// its own hierarchy (the control::Controller from its mission YAML, e.g. config/agent_coop.yaml:
// JL, MAN, HA, VVD, OBJ, VMM, damping), the two-run scheme of section 7 and an Exchange. It talks to
// the other agents only through a Link of encoded LCM messages.
//
// One control cycle at time t is split at the two exchange points so that the same code serves a
// synchronous in-process simulation, several processes, and several vehicles:
//   optimise(t, state)   kinematics, tasks, FIRST_RUN -> (rho, P), SECOND_RUN -> xdot*, Q~_s;
//                        mu = mu0 + |xdot_ref - xdot*|, H = H(Q~_s); packs the proposal message
//   sendProposal(link)   publishes it                                         (link I/O)
//   receive(link)        hands every arrived message to the Exchange          (link I/O)
//   coordinate()         xdot_c from every agent's last proposal (fixed id order, ZOH if late),
//                        re-tune qdot = rho + P xdot_c, v = S^-1 (xdot_c - J qdot), own scale s_i,
//                        packs the scale message
//   sendScale(link), receive(link)                                             (link I/O)
//   finish()             s = min over agents; command ydot = s [qdot; v]
// cycle(t, state, link) runs the whole sequence for one agent (non-blocking receives: messages that
// have not arrived are held from the previous cycle and counted).
//
// optimise(), coordinate() and finish() allocate nothing, lock nothing, throw nothing. LCM link I/O
// allocates inside liblcm (see link.hpp); the acoustic link does not. NaN/Inf anywhere -> an error
// status and a zero command.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "uvms/control/controller.hpp"
#include "uvms/coop/link.hpp"
#include "uvms/coop/messages.hpp"
#include "uvms/coop/policy.hpp"
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::icat {
class TwoRunModel;
class TwoRunData;
}  // namespace uvms::icat

namespace uvms::coop {

// How an agent computes its optimal object twist xdot_i* ("as if it were the sole one acting on the
// object"). TwoRun: the paper's SECOND_RUN (algorithm.md 7). OneRun: the object twist J_t ydot of the
// agent's full one-run iCAT solution (identical to TwoRun when activations are 0/1 and VMM removes the
// residual redundancy, check 13; it weights partially active safety tasks once instead of in both
// runs). The re-tune is the FIRST_RUN map qdot = rho + P xdot_c in both cases.
enum class OptimumKind { TwoRun, OneRun };

struct AgentConfig {
  std::string mission_file;          // the agent's controller YAML (config/agent_coop.yaml)
  int id = 0;                        // agent id (exchange sender id)
  std::vector<int> partners;         // ids of the other agents carrying the object
  std::string object = "OBJ";        // object name (exchange channels COOP_<object>_*)
  PolicyParams policy;               // mean | weighted | projected, mu0, regularisations
  std::string object_level = "OBJ";  // hierarchy level of the object task (H is taken before it)
  OptimumKind optimum = OptimumKind::TwoRun;
  bool output_scaling = true;  // common output scale factor (8.5)
  Vector6 vehicle_velocity_max = (Vector6() << 1.0, 1.0, 1.0, 0.5, 0.5, 0.5).finished();  // |v| bounds
  bool has_goal = false;  // true: goal (of the object frame) overrides the mission's goal
  Isometry goal = Isometry::Identity();
  // The object frame <o> seen from this agent's tool frame <t> (its grasp): wTo = wTt tTo. A pure
  // rotation (same origin), so twists of <t> and <o> on <w> are identical and every agent exchanges
  // the twist of the same physical frame; the agent's object task steers <t> to wTg tTo^-1.
  Isometry tool_to_object = Isometry::Identity();
};

// Everything the agent computed in its last cycle (for logging, tests and the scenario runner).
struct AgentCycle {
  int32_t seq = -1;
  double t = 0.0;
  Status status = Status::NotConfigured;
  Vector6 xref = Vector6::Zero();   // desired object twist of the object task (this agent)
  Vector6 xstar = Vector6::Zero();  // own optimum xdot_i* (second run)
  double mu = 1.0;
  Matrix6 H = Matrix6::Identity();              // admissible subspace (projected policy; else I)
  Vector6 xc = Vector6::Zero();                 // common object twist (own half)
  int agents_combined = 0;                      // proposals in the combination (self included)
  int partners_fresh = 0;                       // partners whose proposal of this cycle had arrived
  double own_scale = 1.0, scale = 1.0;          // s_i and the common s
  Vector qdot;                                  // commanded joint velocities (s applied)
  Vector6 v = Vector6::Zero();                  // commanded vehicle body twist (s applied)
  Vector ydot;                                  // [qdot; v]
  Vector6 realised_twist = Vector6::Zero();     // J qdot + S v of the command (= s xdot_c)
  Isometry object_pose = Isometry::Identity();  // own estimate wTo = wTt tTo (forward kinematics)
};

class CoopAgent {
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

  // Partner vehicle positions for the vehicle-distance task (oracle / low-rate exchange; 5.9, 8.6).
  Status setPartnerPositions(const Vector3* positions, int count) noexcept;

  Status optimise(double t, const UvmsState& state) noexcept;
  Status sendProposal(Link& link, double t) noexcept;
  int receive(Link& link, double t) noexcept;
  Status coordinate() noexcept;
  Status sendScale(Link& link, double t) noexcept;
  Status finish() noexcept;
  Status cycle(double t, const UvmsState& state, Link& link) noexcept;

 private:
  Status fail(Status s) noexcept;

  AgentConfig cfg_;
  std::unique_ptr<control::Controller> ctrl_;
  std::unique_ptr<icat::TwoRunModel> twoModel_;
  std::unique_ptr<icat::TwoRunData> two_;
  std::unique_ptr<Exchange> exchange_;
  std::unique_ptr<Coordinator> coord_;
  std::unique_ptr<ExchangeSink> sink_;
  Isometry goal_ = Isometry::Identity();
  AgentCycle cyc_;
  Proposal own_;
  std::array<Proposal, kMaxAgents> gathered_{};
  int objectTask_ = -1;
  int32_t seq_ = 0;
  Vector qdotMax_;
  Vector vMax_;
  Vector qdotRaw_;
  Vector vRaw_;
  bool optimised_ = false, coordinated_ = false;
};

}  // namespace uvms::coop
