#include "uvms/coop/agent.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "uvms/icat/hierarchy.hpp"
#include "uvms/icat/two_run.hpp"

namespace uvms::coop {

namespace {
ExchangeConfig exchangeConfig(const AgentConfig& c) {
  ExchangeConfig e;
  e.object = c.object;
  e.self_id = c.id;
  e.partners = c.partners;
  e.policy = c.policy.kind;
  return e;
}
}  // namespace

CoopAgent::CoopAgent(const AgentConfig& cfg) : cfg_(cfg) {
  const std::string where = cfg.mission_file + ": ";
  ctrl_ = std::make_unique<control::Controller>(cfg.mission_file);
  const UvmsModel& m = ctrl_->model();
  if (m.numArms() != 1)
    throw std::invalid_argument(where + "vehicle: a cooperating agent needs exactly one arm (got " +
                                std::to_string(m.numArms()) + ")");
  objectTask_ = ctrl_->objectTaskIndex();
  if (objectTask_ < 0)
    throw std::invalid_argument(where + "tasks: no object_pose task (the shared object velocity)");
  const icat::HierarchyModel& hm = ctrl_->hierarchyModel();
  if (hm.levelIndex(cfg.object_level) < 0)
    throw std::invalid_argument(where + "levels: no level named '" + cfg.object_level + "' (object level)");
  if (!cfg.vehicle_velocity_max.allFinite() || (cfg.vehicle_velocity_max.array() <= 0.0).any())
    throw std::invalid_argument(where + "vehicle_velocity_max: every entry must be finite and > 0");
  twoModel_ = std::make_unique<icat::TwoRunModel>(hm, cfg.object_level);
  two_ = std::make_unique<icat::TwoRunData>(*twoModel_, hm);
  exchange_ = std::make_unique<Exchange>(exchangeConfig(cfg));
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
}

CoopAgent::~CoopAgent() = default;

const UvmsModel& CoopAgent::model() const noexcept {
  return ctrl_->model();
}

Status CoopAgent::setPartnerPositions(const Vector3* positions, int count) noexcept {
  return ctrl_->setPartnerPositions(positions, count);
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

Status CoopAgent::optimise(double t, const UvmsState& state) noexcept {
  optimised_ = coordinated_ = false;
  cyc_.seq = seq_++;  // one sequence number per cycle, whatever happens in it
  cyc_.t = t;
  Status s = ctrl_->prepare(t, state);
  if (!ok(s)) return fail(s);
  const UvmsData& d = ctrl_->data();
  const ArmData& arm = d.arm[0];
  s = icat::changeOfVariables(arm.J, arm.S, two_->M, two_->Nq);
  if (!ok(s)) return fail(s);
  s = icat::firstRun(*twoModel_, ctrl_->hierarchyModel(), ctrl_->hierarchyData(), *two_);
  if (!ok(s)) return fail(s);
  s = icat::secondRun(*twoModel_, ctrl_->hierarchyModel(), ctrl_->hierarchyData(), *two_);
  if (!ok(s)) return fail(s);
  if (!two_->xdot.allFinite()) return fail(Status::NonFiniteInput);
  if (cfg_.optimum == OptimumKind::OneRun) {
    s = ctrl_->solve();
    if (!ok(s)) return fail(s);
    cyc_.xstar.noalias() = arm.Jt * ctrl_->ydot();
  } else {
    cyc_.xstar = two_->xdot;
  }
  cyc_.xref = ctrl_->taskOutput(objectTask_).reference.head<6>();
  cyc_.object_pose = arm.wTt * cfg_.tool_to_object;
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
  own_.agent_id = cfg_.id;
  own_.seq = cyc_.seq;
  own_.xdot = cyc_.xstar;
  own_.mu = cyc_.mu;
  own_.H = cyc_.H;
  s = exchange_->packProposal(own_);
  if (!ok(s)) return fail(s);
  optimised_ = true;
  return Status::Ok;
}

Status CoopAgent::sendProposal(Link& link, double t) noexcept {
  if (!optimised_) return Status::NotConfigured;
  return link.send(exchange_->twistChannel().c_str(), exchange_->proposalBytes(), exchange_->proposalSize(),
                   t);
}

int CoopAgent::receive(Link& link, double t) noexcept {
  return link.receive(t, *sink_);
}

Status CoopAgent::coordinate() noexcept {
  if (!optimised_) return fail(Status::NotConfigured);
  int self = 0;
  const int n = exchange_->gather(cyc_.seq, own_, gathered_.data(), &self);
  cyc_.agents_combined = n;
  cyc_.partners_fresh = exchange_->freshProposals(cyc_.seq);
  Status s = coord_->combine(gathered_.data(), n, self, cyc_.xc);
  if (!ok(s)) return fail(s);
  // Re-tune (R-a): qdot = rho + P xdot_c, ydot = M xdot_c + Nq qdot (v = S^-1 (xdot_c - J qdot)).
  s = icat::compose(*twoModel_, *two_, cyc_.xc);
  if (!ok(s)) return fail(s);
  const int nq = ctrl_->model().nq();
  qdotRaw_ = two_->ydot.head(nq);
  vRaw_ = two_->ydot.tail(6);
  if (!qdotRaw_.allFinite() || !vRaw_.allFinite()) return fail(Status::NonFiniteInput);
  double si = 1.0;
  if (cfg_.output_scaling) {
    s = outputScale(qdotRaw_, vRaw_, qdotMax_, vMax_, si);
    if (!ok(s)) return fail(s);
  }
  cyc_.own_scale = si;
  s = exchange_->packScale(cyc_.seq, si);
  if (!ok(s)) return fail(s);
  coordinated_ = true;
  return Status::Ok;
}

Status CoopAgent::sendScale(Link& link, double t) noexcept {
  if (!coordinated_) return Status::NotConfigured;
  if (!cfg_.output_scaling) return Status::Ok;
  return link.send(exchange_->scaleChannel().c_str(), exchange_->scaleBytes(), exchange_->scaleSize(), t);
}

Status CoopAgent::finish() noexcept {
  if (!coordinated_) return fail(cyc_.status == Status::Ok ? Status::NotConfigured : cyc_.status);
  const double s = cfg_.output_scaling ? exchange_->commonScale(cyc_.seq, cyc_.own_scale) : 1.0;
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

Status CoopAgent::cycle(double t, const UvmsState& state, Link& link) noexcept {
  Status s = optimise(t, state);
  if (!ok(s)) return s;
  sendProposal(link, t);
  receive(link, t);
  s = coordinate();
  if (!ok(s)) return s;
  sendScale(link, t);
  receive(link, t);
  return finish();
}

}  // namespace uvms::coop
