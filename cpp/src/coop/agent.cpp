#include "uvms/coop/agent.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/retune.hpp"
#include "uvms/icat/bells.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/icat/two_run.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::coop {

namespace {

// The fade timing in slots (fade_plan.hpp): the lead rounded up, so a decision is never applied early.
FadeTiming fadeTimingOf(const AgentConfig& c) noexcept {
  FadeTiming t;
  if (!(c.period > 0.0)) return t;
  t.lead = static_cast<int32_t>(std::ceil(std::max(0.0, c.fade_lead) / c.period - 1e-9));
  t.ramp = static_cast<int32_t>(std::llround(std::max(0.0, c.transition_time) / c.period));
  return t;
}

// Bounds of a plausible partner proposal, from this agent's own configuration (the team shares the
// vehicle model, its velocity limits and the policy): twice the largest object twist a vehicle could
// realise, its linear and angular velocity limits plus every joint at its speed limit, each rotation
// acting over an upper bound R of the distance from the vehicle origin to the tool (mount, every
// segment, tool offset); mu of algorithm.md 8.3 step 3 between mu0 and mu0 + |xref| + |xstar| with both
// twists within these bounds; slot numbers at most one exchange timeout ahead of the receiver's.
ExchangeConfig exchangeConfig(const AgentConfig& c, const UvmsModel& m) {
  ExchangeConfig e;
  e.object = c.object;
  e.self_id = c.id;
  e.partners = c.partners;
  e.policy = c.policy.kind;
  const Vector6& vmax = c.vehicle_velocity_max;
  double reach = 0.0, joint_speed = 0.0;
  for (const ArmModel& a : m.arms()) {
    double r = a.vTb.translation().norm() + a.eTt.translation().norm();
    for (int i = 0; i < a.joints; ++i)
      r += a.seg_tip[static_cast<std::size_t>(i)].translation().norm() + 2.0 * a.seg_origin.col(i).norm();
    reach = std::max(reach, r);
    joint_speed = std::max(joint_speed, a.qdot_max.cwiseAbs().sum());
  }
  const double angular = vmax.tail<3>().norm() + joint_speed;
  e.max_angular_speed = 2.0 * angular;
  e.max_linear_speed = 2.0 * (vmax.head<3>().norm() + angular * reach);
  const double L = c.policy.mu_length_m > 0.0 ? c.policy.mu_length_m : 1.0;
  e.mu_min = c.policy.mu0;
  e.mu_max = c.policy.mu0 + 2.0 * std::hypot(e.max_linear_speed, L * e.max_angular_speed);
  e.max_lead_slots = static_cast<int32_t>(std::ceil(c.exchange_timeout / c.period)) + 1;
  e.compact = c.compact;
  e.layout = c.compact_layout;
  e.keys = c.keys;
  e.period = c.period;
  // A packet arrives at most the agreement delay after its slot; older ones are replays.
  e.max_age_slots = c.agreement_delay + 2;
  e.fade_timing = fadeTimingOf(c);
  if (c.delayed_exchange && c.extrapolate_missed) {
    e.transmit_interval_slots =
        static_cast<int32_t>(std::llround(c.schedule.interval() / c.schedule.cycle_s));
    e.own_trend = c.own_trend;
  }
  return e;
}

// A partner position is used while younger than cfg.position_timeout, and over a link whose packets
// carry a position only every low_rate_every-th transmission (alternating with the estimate when both do
// not fit together) while younger than kFadeLeadLosses + 1 of those intervals plus the agreement delay:
// a partner's distance row stays active through as many lost position packets in a row as a fade
// decision survives (link_setup.hpp). The packet layout is the one sendPacket chooses.
double linkPositionTimeout(const AgentConfig& c, const Exchange& x) {
  if (!c.delayed_exchange || c.max_packet_bytes <= 0 ||
      x.packetBytesFor(true, true, false) <= c.max_packet_bytes)
    return c.position_timeout;
  const bool alternate = c.estimate_period > 0.0 && x.packetBytesFor(false, true, true) > c.max_packet_bytes;
  const double interval = c.schedule.interval() * c.low_rate_every * (alternate ? 2 : 1);
  return std::max(c.position_timeout, static_cast<double>(kFadeLeadLosses + 1) * interval +
                                          static_cast<double>(c.agreement_delay) * c.period);
}

void checkTiming(const AgentConfig& c, const std::string& where) {
  auto positive = [&](double v, const char* key) {
    if (!(std::isfinite(v) && v > 0.0))
      throw std::invalid_argument(where + key + " must be finite and > 0 (got " + std::to_string(v) + ")");
  };
  positive(c.period, "period");
  positive(c.exchange_timeout, "exchange_timeout");
  positive(c.position_period, "position_period");
  positive(c.position_timeout, "position_timeout");
  if (!(std::isfinite(c.transition_time) && c.transition_time >= 0.0))
    throw std::invalid_argument(where + "transition_time must be finite and >= 0");
  if (c.agreement_delay < 0 || c.agreement_delay > kMaxAgreementDelay)
    throw std::invalid_argument(where + "agreement_delay must be in 0.." +
                                std::to_string(kMaxAgreementDelay) + " (got " +
                                std::to_string(c.agreement_delay) + ")");
  if (!c.delayed_exchange && c.agreement_delay > kMaxSyncAgreementDelay)
    throw std::invalid_argument(where + "agreement_delay above " + std::to_string(kMaxSyncAgreementDelay) +
                                " needs the delayed exchange");
  if (c.delayed_exchange && c.agreement_delay < 1)
    throw std::invalid_argument(where +
                                "the delayed exchange needs agreement_delay >= 1 (a message sent after "
                                "coordinate() reaches the partners in a later cycle)");
  if (!(std::isfinite(c.stale_gain) && c.stale_gain > 0.0 && c.stale_gain <= 1.0))
    throw std::invalid_argument(where + "stale_gain must be in (0, 1]");
  if (!(std::isfinite(c.estimate_period) && c.estimate_period >= 0.0))
    throw std::invalid_argument(where + "estimate_period must be finite and >= 0");
  if (c.estimate_period > 0.0 && !(std::isfinite(c.estimate_time_constant) && c.estimate_time_constant > 0.0))
    throw std::invalid_argument(where + "estimate_time_constant must be finite and > 0");
  if (c.schedule.count < 1 || c.schedule.index < 0 || c.schedule.index >= c.schedule.count)
    throw std::invalid_argument(where + "schedule: index must be in 0..count-1");
  if (c.delayed_exchange) {
    if (!c.compact)
      throw std::invalid_argument(where +
                                  "the delayed exchange sends compact packets (compact must be true)");
    if (!(std::isfinite(c.fade_lead) && c.fade_lead >= 0.0))
      throw std::invalid_argument(where + "fade_lead must be finite and >= 0");
    // A packet carries the age of a decision up to kCompactMaxFadeAge slots: its ramp must be over by then.
    const double longest = (c.fade_lead + c.transition_time) / c.period;
    if (longest >= kCompactMaxFadeAge)
      throw std::invalid_argument(where + "fade_lead + transition_time is " + std::to_string(longest) +
                                  " control periods, a compact packet carries fade decisions up to " +
                                  std::to_string(kCompactMaxFadeAge) + " (a longer period or shorter fades)");
  }
}

// The correction c = [dp; dr] of an estimate, applied at the object's own origin: p + dp, exp(dr) R (a
// rotation about the world origin would move a distant object by |p| |dr|). exp(-dr) undoes exp(dr).
Isometry corrected(const Isometry& wTo, const Vector6& c) noexcept {
  Isometry out = wTo;
  out.translation() += c.head<3>();
  out.linear() = expSO3(c.tail<3>()) * wTo.linear();
  return out;
}

}  // namespace

void applyExchangeTiming(const ExchangeTiming& x, AgentConfig& a) {
  a.agreement_delay = x.agreement_delay;
  a.exchange_timeout = x.exchange_timeout;
  a.delayed_exchange = x.delayed && x.agreement_delay > 0;
  if (!x.delayed) return;
  a.compact = true;
  a.max_packet_bytes = x.max_packet_bytes;
  a.stale_gain = x.stale_gain;
  a.fade_lead = x.fade_lead;
}

Law parseLaw(const std::string& name) {
  if (name == "paper") return Law::Paper;
  if (name == "constrained") return Law::Constrained;
  throw std::invalid_argument("coop law: unknown value '" + name + "' (expected paper or constrained)");
}

const char* lawName(Law l) noexcept {
  switch (l) {
    case Law::Paper:
      return "paper";
    case Law::Constrained:
      return "constrained";
  }
  return "?";
}

const char* coopModeName(CoopMode m) noexcept {
  switch (m) {
    case CoopMode::Cooperating:
      return "cooperating";
    case CoopMode::FadingOut:
      return "fading_out";
    case CoopMode::HoldingObject:
      return "holding_object";
    case CoopMode::FadingIn:
      return "fading_in";
  }
  return "?";
}

CoopAgent::CoopAgent(const AgentConfig& cfg) : cfg_(cfg) {
  const std::string where = cfg.mission_file + ": ";
  checkTiming(cfg, "coop agent " + std::to_string(cfg.id) + ": ");
  ctrl_ = std::make_unique<control::Controller>(cfg.mission_file);
  const UvmsModel& m = ctrl_->model();
  if (m.numArms() != 1)
    throw std::invalid_argument(where + "vehicle: a cooperating agent needs exactly one arm (got " +
                                std::to_string(m.numArms()) + ")");
  objectTask_ = ctrl_->objectTaskIndex();
  if (objectTask_ < 0)
    throw std::invalid_argument(where + "tasks: no object_pose task (the shared object velocity)");
  const icat::HierarchyModel& hm = ctrl_->hierarchyModel();
  const int objectLevel = hm.levelIndex(cfg.object_level);
  if (objectLevel < 0)
    throw std::invalid_argument(where + "levels: no level named '" + cfg.object_level + "' (object level)");
  if (!cfg.vehicle_velocity_max.allFinite() || (cfg.vehicle_velocity_max.array() <= 0.0).any())
    throw std::invalid_argument(where + "vehicle_velocity_max: every entry must be finite and > 0");
  // Every partner needs its own slot of the vehicle-distance task, else some pairs of vehicles are
  // not kept apart at all.
  const int slots = ctrl_->partnerSlots();
  const int partners = static_cast<int>(cfg.partners.size());
  if (slots > 0 && partners > slots) {
    std::string task = "vehicle_distance";
    for (int i = 0; i < ctrl_->numTasks(); ++i)
      if (ctrl_->task(i).partnerSlots() == slots) task = ctrl_->task(i).name();
    throw std::invalid_argument(where + "tasks: " + task + ": partners: " + std::to_string(slots) +
                                " partner slots, but the agent has " + std::to_string(partners) +
                                " partners (raise `partners` to at least " + std::to_string(partners) + ")");
  }
  twoModel_ = std::make_unique<icat::TwoRunModel>(hm, cfg.object_level);
  two_ = std::make_unique<icat::TwoRunData>(*twoModel_, hm);
  if (cfg.law == Law::Constrained) {
    retuneModel_ = std::make_unique<icat::HierarchyModel>(constrainedRetuneSpec(hm, objectLevel));
    retune_ = std::make_unique<icat::HierarchyData>(*retuneModel_);
  }
  exchange_ = std::make_unique<Exchange>(exchangeConfig(cfg, m));
  coord_ = std::make_unique<Coordinator>(cfg.policy, exchange_->numAgents());
  sink_ = std::make_unique<ExchangeSink>(*exchange_);
  if (!cfg.tool_to_object.matrix().allFinite() || cfg.tool_to_object.translation().norm() > 1e-12 ||
      (cfg.tool_to_object.linear().transpose() * cfg.tool_to_object.linear() - Matrix3::Identity()).norm() >
          1e-9 ||
      cfg.tool_to_object.linear().determinant() < 0.0)
    throw std::invalid_argument(where + "tool_to_object must be a rotation about the tool origin");
  goal_ = cfg.has_goal ? cfg.goal : ctrl_->defaultGoal();
  ctrl_->setGoal(goal_ * cfg.tool_to_object.inverse());
  const int nq = m.nq();
  qdotMax_ = m.qdotMax();
  vMax_ = cfg.vehicle_velocity_max;
  qdotRaw_ = Vector::Zero(nq);
  vRaw_ = Vector::Zero(6);
  cyc_.qdot = Vector::Zero(nq);
  cyc_.ydot = Vector::Zero(m.dof());
  if (cfg.delayed_exchange) {  // start in the object hold (fade_plan.hpp: no decision yet is the hold)
    cyc_.fade = 0.0;
    cyc_.mode = CoopMode::HoldingObject;
  }
  ownCap_ = cfg.agreement_delay + kExchangeHistory;
  ownHist_.assign(static_cast<std::size_t>(ownCap_), Proposal{});
  for (auto& p : ownHist_) p.seq = -1;
  ownScaleSeq_.assign(static_cast<std::size_t>(ownCap_), -1);
  ownScale_.assign(static_cast<std::size_t>(ownCap_), 1.0);
  positionTimeout_ = linkPositionTimeout(cfg, *exchange_);
  // The slots a combined proposal can be old (a partner silent longer fades out), a partner estimate can
  // lag behind its arrival and a partner position can be carried with the object.
  const double horizon =
      std::max({cfg.exchange_timeout, cfg.estimate_period > 0.0 ? 2.0 * cfg.estimate_period : 0.0,
                cfg.extrapolate_positions ? positionTimeout_ : 0.0});
  history_ = static_cast<int>(std::ceil(horizon / cfg.period)) + cfg.agreement_delay + 2;
  xrefHist_.assign(static_cast<std::size_t>(history_), Vector6::Zero());
  xstarHist_.assign(static_cast<std::size_t>(history_), Vector6::Zero());
  ownPoseHist_.assign(static_cast<std::size_t>(history_), Isometry::Identity());
  histSlot_.assign(static_cast<std::size_t>(history_), -1);
}

CoopAgent::~CoopAgent() = default;

const UvmsModel& CoopAgent::model() const noexcept {
  return ctrl_->model();
}

Status CoopAgent::setGoal(const Isometry& wTo_goal) noexcept {
  if (!wTo_goal.matrix().allFinite()) return Status::NonFiniteInput;
  goal_ = wTo_goal;
  applyGoal();
  return Status::Ok;
}

// The object task steers the corrected estimate to the goal, i.e. the own estimate to the goal with the
// correction undone.
void CoopAgent::applyGoal() noexcept {
  ctrl_->setGoal(corrected(goal_, -cyc_.estimate_correction) * cfg_.tool_to_object.inverse());
}

Status CoopAgent::fail(Status s) noexcept {
  cyc_.status = s;
  cyc_.qdot.setZero();
  cyc_.v.setZero();
  cyc_.ydot.setZero();
  cyc_.realised_twist.setZero();
  cyc_.xc.setZero();
  optimised_ = false;
  coordinated_ = false;
  return s;
}

void CoopAgent::keepOwnProposal(int32_t slot) noexcept {
  Proposal& own = ownHist_[static_cast<std::size_t>(ownSent_ % ownCap_)];
  own.agent_id = cfg_.id;
  own.seq = slot;
  own.xdot = cyc_.xstar;
  own.mu = cyc_.mu;
  own.H = cyc_.H;
  ++ownSent_;
}

int CoopAgent::historyIndex(int32_t slot) const noexcept {
  if (slot < 0) return -1;
  const auto i = static_cast<std::size_t>(slot % history_);
  return histSlot_[i] == slot ? static_cast<int>(i) : -1;
}

bool CoopAgent::change(int32_t from, int32_t to, Vector6& d) const noexcept {
  const int a = historyIndex(from), b = historyIndex(to);
  if (a < 0 || b < 0) return false;
  d = xstarHist_[static_cast<std::size_t>(b)] - xstarHist_[static_cast<std::size_t>(a)];
  return true;
}

// The predicted partner proposal: every combined proposal of slot n_j moved to this slot by the change of
// the object task's reference since n_j (own included, so every agent combines the same predictions).
void CoopAgent::predictProposals(int n) noexcept {
  const int now = historyIndex(cyc_.slot);
  if (now < 0) return;
  const Vector6& xrefNow = xrefHist_[static_cast<std::size_t>(now)];
  for (int j = 0; j < n; ++j) {
    Proposal& p = gathered_[static_cast<std::size_t>(j)];
    const int then = historyIndex(p.seq);
    if (then >= 0) p.xdot += xrefNow - xrefHist_[static_cast<std::size_t>(then)];
  }
}

// Target: the mean over the agents of (their estimate of slot n_j) - (own estimate of slot n_j), self
// contributing 0; C follows it with a first-order filter (exact discretisation), so it never jumps.
void CoopAgent::updateEstimateCorrection() noexcept {
  if (cfg_.estimate_period <= 0.0) return;
  Vector6 target = Vector6::Zero();
  int shared = 0;
  for (int k = 0; k < exchange_->numPartners(); ++k) {
    PartnerEstimate e;
    if (!exchange_->partnerEstimate(k, e)) continue;
    const int h = historyIndex(e.seq);
    if (h < 0) continue;  // older than the history, or a slot this agent has not been through
    const Isometry& own = ownPoseHist_[static_cast<std::size_t>(h)];
    target.head<3>() += e.position - own.translation();
    target.tail<3>() += versorLemma(own.linear(), expSO3(e.rotation));
    ++shared;
  }
  cyc_.estimates_shared = shared;
  if (shared == 0) return;  // keep the correction as it is until there is news
  target /= static_cast<double>(shared + 1);
  const double a = 1.0 - std::exp(-cfg_.period / cfg_.estimate_time_constant);
  cyc_.estimate_correction += a * (target - cyc_.estimate_correction);
}

int CoopAgent::ownEntry(int32_t slot) const noexcept {
  int best = -1;
  for (int i = 0; i < ownCap_; ++i) {
    const int32_t q = ownHist_[static_cast<std::size_t>(i)].seq;
    if (q < 0 || q > slot) continue;
    if (best < 0 || q > ownHist_[static_cast<std::size_t>(best)].seq) best = i;
  }
  return best;
}

// Partner k of the exchange (ascending id) occupies slot k of the vehicle-distance task; a partner
// whose newest position is older than position_timeout (or never came) leaves its slot inactive.
void CoopAgent::feedPartnerPositions(int32_t slot) noexcept {
  const int n = exchange_->numPartners();
  int fresh = 0;
  for (int k = 0; k < n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    PartnerPosition pp, prev;
    const int n2 = exchange_->partnerPositions(k, slot, pp, prev);
    const bool have = n2 > 0 && static_cast<double>(slot - pp.seq) * cfg_.period <= positionTimeout_;
    partnerMissing_[i] = !have;
    partnerPos_[i] = have ? pp.position : Vector3::Zero();
    // Between two messages the partner moves on with the object it holds: carry its position along the
    // object's motion since the position was measured (own estimate of the last cycle and of that slot),
    // so the distance task's reference neither lags nor steps by a whole period of travel at every
    // message. Over a slow link that is seconds of travel, which no straight line through the last two
    // positions follows through a turn or a stop.
    const int then = historyIndex(pp.seq), now = historyIndex(slot - 1);
    if (have && cfg_.extrapolate_positions && then >= 0 && now >= 0)
      partnerPos_[i] = ownPoseHist_[static_cast<std::size_t>(now)] *
                       (ownPoseHist_[static_cast<std::size_t>(then)].inverse() * pp.position);
    fresh += have ? 1 : 0;
  }
  cyc_.partner_positions = fresh;
  ctrl_->setPartnerPositions(partnerPos_.data(), partnerMissing_.data(), n);
}

Status CoopAgent::optimise(double t, const UvmsState& state, int32_t slot) noexcept {
  optimised_ = coordinated_ = false;
  cyc_.t = t;
  if (slot < 0 || (lastSlot_ >= 0 && slot <= lastSlot_) || !std::isfinite(t))
    return fail(Status::InvalidArgument);
  cyc_.seq = cyc_.slot = slot;
  exchange_->setExpectedSlot(slot);
  cyc_.combined_slot = slot - cfg_.agreement_delay;
  lastSlot_ = slot;
  if (firstSlot_ < 0) firstSlot_ = slot;
  feedPartnerPositions(slot);
  updateEstimateCorrection();
  if (cfg_.estimate_period > 0.0) applyGoal();
  Status s = ctrl_->prepare(t, state);
  if (!ok(s)) return fail(s);
  const UvmsData& d = ctrl_->data();
  const ArmData& arm = d.arm[0];
  // The two-run scheme: the Paper law's proposal and re-tune, and Q~_s for the projected policy.
  if (cfg_.law == Law::Paper || cfg_.policy.kind == PolicyKind::Projected) {
    s = icat::changeOfVariables(arm.J, arm.S, two_->M, two_->Nq);
    if (!ok(s)) return fail(s);
    s = icat::firstRun(*twoModel_, ctrl_->hierarchyModel(), ctrl_->hierarchyData(), *two_);
    if (!ok(s)) return fail(s);
    s = icat::secondRun(*twoModel_, ctrl_->hierarchyModel(), ctrl_->hierarchyData(), *two_);
    if (!ok(s)) return fail(s);
    if (!two_->xdot.allFinite()) return fail(Status::NonFiniteInput);
  }
  if (cfg_.law == Law::Constrained) {
    s = ctrl_->solve();
    if (!ok(s)) return fail(s);
    cyc_.xstar.noalias() = arm.Jt * ctrl_->ydot();
  } else {
    cyc_.xstar = two_->xdot;
  }
  if (!cyc_.xstar.allFinite()) return fail(Status::NonFiniteInput);
  cyc_.xref = ctrl_->taskOutput(objectTask_).reference.head<6>();
  cyc_.own_object_pose = arm.wTt * cfg_.tool_to_object;
  cyc_.object_pose = corrected(cyc_.own_object_pose, cyc_.estimate_correction);
  const auto hi = static_cast<std::size_t>(slot % history_);
  histSlot_[hi] = slot;
  xrefHist_[hi] = cyc_.xref;
  xstarHist_[hi] = cyc_.xstar;
  ownPoseHist_[hi] = cyc_.own_object_pose;
  cyc_.mu = cfg_.policy.kind == PolicyKind::Mean
                ? 1.0
                : computeMu(cyc_.xref, cyc_.xstar, cfg_.policy.mu0, cfg_.policy.mu_length_m);
  if (cfg_.policy.kind == PolicyKind::Projected) {
    const Matrix6 Qs = two_->Qs;
    s = admissibleSubspace(Qs, cfg_.policy.subspace, cyc_.H);
    if (!ok(s)) return fail(s);
  } else {
    cyc_.H.setIdentity();
  }
  Proposal own;
  own.agent_id = cfg_.id;
  own.seq = slot;
  own.xdot = cyc_.xstar;
  own.mu = cyc_.mu;
  own.H = cyc_.H;
  s = exchange_->packProposal(own);
  if (!ok(s)) return fail(s);  // never combine what could not be sent
  // Synchronous: every cycle's proposal goes out now. Delayed: only a due cycle's, with its scale.
  if (!delayed()) keepOwnProposal(slot);
  optimised_ = true;
  return Status::Ok;
}

Status CoopAgent::sendProposal(Link& link, double t) noexcept {
  if (!optimised_) return Status::NotConfigured;
  if (delayed()) return Status::Ok;  // goes with the scale (sendScale)
  return link.send(exchange_->twistChannel().c_str(), exchange_->proposalBytes(), exchange_->proposalSize(),
                   t);
}

Status CoopAgent::sendPosition(Link& link, double t) noexcept {
  if (!optimised_) return Status::NotConfigured;
  const int32_t slot = cyc_.slot;
  if (cfg_.compact || !positionDue(slot)) return Status::Ok;  // compact: in the packet
  Status s = exchange_->packPosition(slot, cyc_.t, ctrl_->data().state.wTv.translation());
  if (!ok(s)) return s;
  s = link.send(exchange_->positionChannel().c_str(), exchange_->positionBytes(), exchange_->positionSize(),
                t);
  if (ok(s)) lastPositionSlot_ = slot;  // a failed send is retried in the next cycle
  return s;
}

Status CoopAgent::sendEstimate(Link& link, double t) noexcept {
  if (!optimised_) return Status::NotConfigured;
  const int32_t slot = cyc_.slot;
  if (cfg_.compact || !estimateDue(slot)) return Status::Ok;  // compact: in the packet
  // The own estimate (not the corrected one): the partners compare it with theirs of the same slot.
  Status s = exchange_->packEstimate(slot, cyc_.t, cyc_.own_object_pose);
  if (!ok(s)) return s;
  s = link.send(exchange_->estimateChannel().c_str(), exchange_->estimateBytes(), exchange_->estimateSize(),
                t);
  if (ok(s)) lastEstimateSlot_ = slot;
  return s;
}

// Due when the period has elapsed on the slot clock (half a period of tolerance for rounding); over a
// slow link only in a cycle in which this agent may transmit.
bool CoopAgent::positionDue(int32_t slot) const noexcept {
  if (lastPositionSlot_ >= 0 &&
      static_cast<double>(slot - lastPositionSlot_) * cfg_.period < cfg_.position_period - 0.5 * cfg_.period)
    return false;
  return !delayed() || cfg_.schedule.due(slot);
}

bool CoopAgent::estimateDue(int32_t slot) const noexcept {
  if (cfg_.estimate_period <= 0.0) return false;
  if (lastEstimateSlot_ >= 0 &&
      static_cast<double>(slot - lastEstimateSlot_) * cfg_.period < cfg_.estimate_period - 0.5 * cfg_.period)
    return false;
  return !delayed() || cfg_.schedule.due(slot);
}

Status CoopAgent::sendPacket(Link& link, double t) noexcept {
  const int32_t slot = cyc_.slot;
  const bool wantPos = positionDue(slot), wantEst = estimateDue(slot);
  auto fits = [&](bool prop, bool pos, bool est) {
    return cfg_.max_packet_bytes <= 0 || exchange_->packetBytesFor(prop, pos, est) <= cfg_.max_packet_bytes;
  };
  bool prop = true, pos = wantPos, est = wantEst;
  if (!fits(prop, pos, est)) {
    const bool lowRate =
        (wantPos || wantEst) && packetsSent_ % cfg_.low_rate_every == cfg_.low_rate_every - 1;
    if (lowRate) {  // both if they fit together, else the one sent longer ago (the position for the
                    // partners' vehicle-distance task, the estimate for the team's agreement)
      prop = false;
      if (!fits(false, pos, est)) {
        const bool positionFirst = wantPos && (!wantEst || lastPositionSlot_ <= lastEstimateSlot_);
        pos = positionFirst && fits(false, true, false);
        est = !positionFirst && wantEst && fits(false, false, true);
      }
      if (!pos && !est) prop = true;  // neither fits alone: the proposal as usual
    } else {  // the position first (the partners' vehicle-distance task), then the estimate
      pos = wantPos && fits(true, true, false);
      est = wantEst && fits(true, pos, true);
    }
  }
  CompactPacket& pk = packet_;
  pk.slot = slot;
  pk.has_proposal = prop;
  pk.xdot = cyc_.xstar;
  pk.mu = cyc_.mu;
  pk.scale = cyc_.own_scale;
  pk.H = cyc_.H;
  const FadeDecision& fd = ownFade_.newest();
  pk.fade_goal = fd.goal;
  pk.fade_age = fd.decided == FadeDecision::kNever
                    ? kCompactMaxFadeAge
                    : static_cast<int>(std::min<int64_t>(int64_t(slot) - fd.decided, kCompactMaxFadeAge));
  pk.has_position = pos;
  pk.position = ctrl_->data().state.wTv.translation();
  pk.has_estimate = est;
  pk.estimate_position = cyc_.own_object_pose.translation();  // own, not corrected (see sendEstimate)
  pk.estimate_rotation = logSO3(cyc_.own_object_pose.linear());
  Status s = exchange_->packPacket(pk);
  if (!ok(s)) return s;
  s = link.send(exchange_->packetChannel().c_str(), exchange_->packetBytes(), exchange_->packetSize(), t);
  if (!ok(s)) return s;
  ++packetsSent_;
  if (prop) {  // own entries as the partners decode them, so that everybody combines the same numbers
    const CompactPacket& sent = exchange_->sentPacket();
    keepOwnProposal(slot);
    Proposal& own = ownHist_[static_cast<std::size_t>((ownSent_ - 1) % ownCap_)];
    own.xdot = sent.xdot;
    if (cfg_.policy.kind != PolicyKind::Mean) own.mu = sent.mu;
    if (cfg_.policy.kind == PolicyKind::Projected) own.H = sent.H;
    keepOwnScale();
    ownScale_[static_cast<std::size_t>((ownScalesSent_ - 1) % ownCap_)] = sent.scale;
  }
  if (!prop && exchange_->config().own_trend) keepOwnProposal(slot);  // the partners predict it
  if (pos) lastPositionSlot_ = slot;
  if (est) lastEstimateSlot_ = slot;
  return Status::Ok;
}

int CoopAgent::receive(Link& link, double t) noexcept {
  return link.receive(t, *sink_);
}

// The cooperation factor c (algorithm.md 3.5 bell, ramped from the current value, as an action
// transition): towards 0 while some partner is silent longer than exchange_timeout, towards 1 otherwise.
void CoopAgent::updateFade() noexcept {
  const int32_t slot = cyc_.slot;
  int silent = -1;
  double silentAge = 0.0;
  for (int k = 0; k < exchange_->numPartners(); ++k) {
    const int32_t newest = exchange_->newestProposalSeq(k);
    // Never heard from: silent only exchange_timeout after this agent's first cycle; over a slow link
    // silent from the start (the team fades in once everybody has spoken).
    const int32_t since = newest >= 0 ? newest : firstSlot_;
    double age = std::max(0.0, static_cast<double>(slot - since) * cfg_.period);
    if (newest < 0 && delayed()) age = std::max(age, cfg_.exchange_timeout + cfg_.period);
    if (age > cfg_.exchange_timeout && age > silentAge) {
      silent = exchange_->partnerId(k);
      silentAge = age;
    }
  }
  cyc_.silent_partner = silent;
  cyc_.silent_age = silentAge;
  if (delayed()) {
    // Announced ahead (fade_plan.hpp): decide when the last ramp is over, apply the team's factor.
    const FadeTiming& timing = exchange_->config().fade_timing;
    if (ownFade_.settled(slot, timing) && ownFade_.newest().goal != (silent < 0))
      ownFade_.decide(slot, silent < 0);
    const double before = cyc_.fade;
    cyc_.fade = exchange_->commonFade(slot, ownFade_.at(slot, timing));
    if (cyc_.fade >= 1.0)
      cyc_.mode = CoopMode::Cooperating;
    else if (cyc_.fade <= 0.0)
      cyc_.mode = CoopMode::HoldingObject;
    else if (cyc_.fade != before)
      cyc_.mode = cyc_.fade < before ? CoopMode::FadingOut : CoopMode::FadingIn;
    return;
  }
  const double goal = silent >= 0 ? 0.0 : 1.0;
  if (goal != fadeGoal_) {
    fadeStart_ = cyc_.fade;
    fadeGoal_ = goal;
    fadeSlot_ = slot;
  }
  const double tau = static_cast<double>(slot - fadeSlot_) * cfg_.period;
  cyc_.fade = cfg_.transition_time > 0.0
                  ? fadeStart_ + (fadeGoal_ - fadeStart_) * icat::incBell(tau, 0.0, cfg_.transition_time)
                  : fadeGoal_;
  if (fadeGoal_ == 0.0)
    cyc_.mode = cyc_.fade <= 0.0 ? CoopMode::HoldingObject : CoopMode::FadingOut;
  else
    cyc_.mode = cyc_.fade >= 1.0 ? CoopMode::Cooperating : CoopMode::FadingIn;
}

Status CoopAgent::retune() noexcept {
  const int nq = ctrl_->model().nq();
  if (cfg_.law == Law::Paper) {
    // R-a: qdot = rho + P xdot_c, ydot = M xdot_c + Nq qdot (v = S^-1 (xdot_c - J qdot)).
    const Status s = icat::compose(*twoModel_, *two_, cyc_.xc);
    if (!ok(s)) return s;
    qdotRaw_ = two_->ydot.head(nq);
    vRaw_ = two_->ydot.tail(6);
    return Status::Ok;
  }
  // R-b: J_t ydot = xdot_c on top (A = I, a_T = 1), then this cycle's own levels unchanged.
  const Status s =
      constrainedRetune(*retuneModel_, *retune_, ctrl_->hierarchyData(), ctrl_->data().arm[0].Jt, cyc_.xc);
  if (!ok(s)) return s;
  qdotRaw_ = retune_->ydot.head(nq);
  vRaw_ = retune_->ydot.tail(6);
  return Status::Ok;
}

Status CoopAgent::coordinate() noexcept {
  if (!optimised_) return fail(Status::NotConfigured);
  updateFade();
  const int32_t combined = cyc_.combined_slot;
  const int e = combined >= firstSlot_ ? ownEntry(combined) : -1;
  if (e < 0) {
    // Before this agent's first proposal of the combined slot: every agent agrees on standing still.
    cyc_.xc.setZero();
    cyc_.agents_combined = 0;
    cyc_.partners_fresh = 0;
  } else {
    int self = 0;
    const int n =
        exchange_->gather(combined, ownHist_[static_cast<std::size_t>(e)], gathered_.data(), &self, this);
    cyc_.agents_combined = n;
    cyc_.partners_fresh = exchange_->freshProposals(combined);
    if (delayed() && cfg_.predict_partners) predictProposals(n);
    const Status s = coord_->combine(gathered_.data(), n, self, cyc_.xc);
    if (!ok(s)) return fail(s);
    // Over a slow link a partner may not have spoken yet for seconds: until everybody has, every agent
    // agrees on standing still (instead of each moving on its own proposal).
    if (delayed() && n < exchange_->numAgents()) cyc_.xc.setZero();
    if (delayed()) cyc_.xc *= cfg_.stale_gain;
  }
  Status s = retune();
  if (!ok(s)) return fail(s);
  if (!qdotRaw_.allFinite() || !vRaw_.allFinite()) return fail(Status::NonFiniteInput);
  double si = 1.0;
  if (cfg_.output_scaling) {
    s = outputScale(qdotRaw_, vRaw_, qdotMax_, vMax_, si);
    if (!ok(s)) return fail(s);
  }
  // Synchronous: the fade factor enters the scale that the partners see, so they fade together with
  // this agent. Delayed: the fade travels as announced decisions and is applied in finish().
  cyc_.own_scale = delayed() ? si : cyc_.fade * si;
  s = exchange_->packScale(cyc_.slot, cyc_.own_scale);
  if (!ok(s)) return fail(s);
  if (!delayed()) keepOwnScale();
  coordinated_ = true;
  return Status::Ok;
}

void CoopAgent::keepOwnScale() noexcept {
  const auto h = static_cast<std::size_t>(ownScalesSent_ % ownCap_);
  ownScaleSeq_[h] = cyc_.slot;
  ownScale_[h] = cyc_.own_scale;
  ++ownScalesSent_;
}

Status CoopAgent::sendScale(Link& link, double t) noexcept {
  if (!coordinated_) return Status::NotConfigured;
  if (delayed()) {
    // A due cycle sends its proposal and its scale; only what was sent is combined (by everybody).
    if (!cfg_.schedule.due(cyc_.slot)) return Status::Ok;
    return sendPacket(link, t);
  }
  // Without output scaling the fade still travels as the scale (it is what keeps the agents together).
  return link.send(exchange_->scaleChannel().c_str(), exchange_->scaleBytes(), exchange_->scaleSize(), t);
}

Status CoopAgent::finish() noexcept {
  if (!coordinated_) return fail(cyc_.status == Status::Ok ? Status::NotConfigured : cyc_.status);
  // Own scale of the combined slot (exact, else newest older; before the first: this cycle's).
  const int32_t combined = cyc_.combined_slot;
  double own = cyc_.own_scale;
  int best = -1;
  for (int i = 0; i < ownCap_; ++i) {
    const int32_t q = ownScaleSeq_[static_cast<std::size_t>(i)];
    if (q >= 0 && q <= combined && (best < 0 || q > ownScaleSeq_[static_cast<std::size_t>(best)])) best = i;
  }
  if (best >= 0) own = ownScale_[static_cast<std::size_t>(best)];
  // Delayed exchange too: the scale every agent applies is the min of the SENT scales of the combined
  // slot, own included, so that all scale alike (an own scale applied at once would make this agent's
  // object twist differ from its partners' for the agreement delay, which the object does not allow).
  double s = exchange_->commonScale(combined, own);
  if (delayed()) s *= cyc_.fade;  // the team's announced factor of this slot (updateFade)
  cyc_.scale = s;
  const int nq = ctrl_->model().nq();
  cyc_.qdot = s * qdotRaw_;
  cyc_.v = s * vRaw_;
  cyc_.ydot.head(nq) = cyc_.qdot;
  cyc_.ydot.tail<6>() = cyc_.v;
  const ArmData& arm = ctrl_->data().arm[0];
  cyc_.realised_twist.noalias() = arm.J * cyc_.qdot;
  cyc_.realised_twist.noalias() += arm.S * cyc_.v;
  cyc_.status = Status::Ok;
  coordinated_ = optimised_ = false;
  return Status::Ok;
}

Status CoopAgent::cycle(double t, const UvmsState& state, int32_t slot, Link& link) noexcept {
  Status s = optimise(t, state, slot);
  if (!ok(s)) return s;
  sendProposal(link, t);
  sendPosition(link, t);
  sendEstimate(link, t);
  receive(link, t);
  s = coordinate();
  if (!ok(s)) return s;
  sendScale(link, t);
  receive(link, t);
  return finish();
}

}  // namespace uvms::coop
