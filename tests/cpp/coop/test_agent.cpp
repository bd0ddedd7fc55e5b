// Cooperative agent: the real cycle over real links, allocation-free, and robust to bad messages.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <uvms_msgs/coop_twist_mu_t.hpp>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/coop/agent.hpp"
#include "uvms/coop/grasp.hpp"
#include "uvms/icat/two_run.hpp"
#include "uvms/tasks/task.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

constexpr double kPi = 3.14159265358979323846;

// Two agents built like the shipped 2-vehicle scenario (config/coop_2.yaml: object BAR at the origin,
// grasp yaws 0 / 180 deg, goal (8, 5, 1) m and 30 deg about X), on links we own.
struct Pair {
  std::vector<std::unique_ptr<CoopAgent>> agents;
  std::vector<UvmsState> states;

  explicit Pair(PolicyKind kind, Law law = Law::Paper, int delay = 0) {
    Isometry goal = Isometry::Identity();
    goal.translation() << 8.0, 5.0, 1.0;
    goal.linear() = Eigen::AngleAxisd(30.0 * kPi / 180.0, Vector3::UnitX()).toRotationMatrix();
    const int ids[2] = {1, 2};
    const double yaw[2] = {0.0, kPi};
    for (int i = 0; i < 2; ++i) {
      AgentConfig ac;
      ac.mission_file = cfg("agent_coop.yaml");
      ac.id = ids[i];
      ac.partners = {ids[1 - i]};
      ac.object = "BAR";
      ac.policy.kind = kind;
      ac.law = law;
      ac.agreement_delay = delay;
      ac.has_goal = true;
      ac.goal = goal;
      ac.tool_to_object = graspRotation(yaw[i]);
      agents.push_back(std::make_unique<CoopAgent>(ac));
      states.push_back(graspStartState(agents.back()->model(), Isometry::Identity(), ac.tool_to_object));
    }
  }

  // One synchronous cycle (slot n) over the given links; returns the first error.
  Status cycle(int n, Link& la, Link& lb, double dt) {
    const double t = dt * n;
    Status first = Status::Ok;
    auto note = [&](Status s) {
      if (ok(first) && !ok(s)) first = s;
    };
    Link* links[2] = {&la, &lb};
    for (int i = 0; i < 2; ++i)
      note(agents[static_cast<std::size_t>(i)]->optimise(t, states[static_cast<std::size_t>(i)], n));
    for (int i = 0; i < 2; ++i) {
      agents[static_cast<std::size_t>(i)]->sendProposal(*links[i], t);
      agents[static_cast<std::size_t>(i)]->sendPosition(*links[i], t);
    }
    for (int i = 0; i < 2; ++i) agents[static_cast<std::size_t>(i)]->receive(*links[i], t);
    for (int i = 0; i < 2; ++i) note(agents[static_cast<std::size_t>(i)]->coordinate());
    for (int i = 0; i < 2; ++i) agents[static_cast<std::size_t>(i)]->sendScale(*links[i], t);
    for (int i = 0; i < 2; ++i) agents[static_cast<std::size_t>(i)]->receive(*links[i], t);
    for (int i = 0; i < 2; ++i) note(agents[static_cast<std::size_t>(i)]->finish());
    for (int i = 0; i < 2; ++i)
      note(integrate(agents[static_cast<std::size_t>(i)]->model(), states[static_cast<std::size_t>(i)],
                     agents[static_cast<std::size_t>(i)]->last().ydot, dt));
    return first;
  }
};

bool bitEqual(const Vector6& a, const Vector6& b) {
  return std::memcmp(a.data(), b.data(), 6 * sizeof(double)) == 0;
}

}  // namespace

TEST(CoopAgent, CommonVelocityBitIdenticalAndConstraintByConstruction) {
  for (Law law : {Law::Paper, Law::Constrained})
    for (PolicyKind k : {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected}) {
      SCOPED_TRACE(std::string(lawName(law)) + " " + policyName(k));
      Pair p(k, law);
      LcmBus bus("memq://");
      LcmLink la(bus), lb(bus);
      double worst = 0.0;
      for (int n = 0; n < 300; ++n) {
        ASSERT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok) << n;
        const AgentCycle& a = p.agents[0]->last();
        const AgentCycle& b = p.agents[1]->last();
        ASSERT_EQ(a.partners_fresh, 1);
        ASSERT_EQ(a.mode, CoopMode::Cooperating);
        if (k != PolicyKind::Projected) {
          EXPECT_TRUE(bitEqual(a.xc, b.xc)) << n;  // fixed order, same numbers: same bits
        } else {
          EXPECT_LE((a.xc - b.xc).norm(), 1e-9) << n;  // own halves of a regularised projection
        }
        EXPECT_EQ(a.scale, b.scale);
        // Check 17 (per step): both agents realise the same object twist, s xdot_c (Paper: exactly,
        // by construction; Constrained: up to the cooperation level's regularisation).
        EXPECT_LE((a.realised_twist - b.realised_twist).norm(), 1e-9) << n;
        for (const AgentCycle* c : {&a, &b}) {
          const double e = (c->realised_twist - c->scale * c->xc).norm();
          worst = std::max(worst, e);
          EXPECT_LE(e, law == Law::Paper ? 1e-12 : 1e-9) << n;
        }
        if (law == Law::Paper) {
          // Re-tune is the first run's affine map: qdot = s (rho + P xdot_c).
          const icat::TwoRunData& tr = p.agents[0]->twoRun();
          EXPECT_LE((a.qdot - a.scale * (tr.rho + tr.P * a.xc)).norm(), 1e-12);
        }
      }
      std::printf("[%s %s] max |J_t ydot - s xdot_c| = %.3g\n", lawName(law), policyName(k), worst);
      EXPECT_EQ(p.agents[0]->exchange().counters().rejected(), 0u);
      EXPECT_EQ(p.agents[0]->exchange().counters().held, 0u);
    }
}

namespace {

// Largest max(0, -sign(xref_row) J_row ydot) over the inequality rows of `c` whose effective
// activation (task activation x level a_T) is >= 0.5: how fast a command drives a safety row the
// wrong way (the definition of max_safety_row_violation, sim/coop_scenario.hpp).
double worstSafetyViolation(const control::Controller& c, const Vector& ydot) {
  double worst = 0.0;
  for (int ti = 0; ti < c.numTasks(); ++ti) {
    if (c.task(ti).kind() != tasks::TaskKind::Inequality) continue;
    const tasks::TaskOutput& o = c.taskOutput(ti);
    const double aT = c.levelTransition()(c.taskLevel(ti));
    for (int r = 0; r < o.activation.size(); ++r) {
      const double ref = o.reference(r);
      if (o.activation(r) * aT < 0.5 || ref == 0.0) continue;
      worst = std::max(worst, -(ref > 0 ? 1.0 : -1.0) * o.J.row(r).dot(ydot));
    }
  }
  return worst;
}

}  // namespace

TEST(CoopAgent, ConstrainedRetuneMeetsTheConstraintAndKeepsSafetyRows) {
  // Over 60 s of the 2-vehicle scenario (projected policy, so that both runs are computed every cycle
  // and the paper-style command can be formed from the same cycle's rho, P), at every cycle:
  //   constrained  the agent's command (J_t ydot = xdot_c on top of its own hierarchy);
  //   one-run      the agent's own one-run solve (its proposal; what its hierarchy does alone);
  //   hybrid       the one-run proposal's xdot_c through the first run, M xdot_c + Nq (rho + P xdot_c).
  // The constraint holds to rounding, and the safety rows under the constrained command move as
  // under the agent's own solve (partially active rows are not held exactly by iCAT itself: the
  // manipulability row at a ~ 0.5 yields to the object task in every scheme, algorithm.md 3.1).
  Pair p(PolicyKind::Projected, Law::Constrained);
  ModelMedium medium(LinkParams{}, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  double worstConstraint = 0.0, worstConstrained = 0.0, worstOneRun = 0.0, worstHybrid = 0.0;
  for (int n = 0; n < 6000; ++n) {
    ASSERT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok) << n;
    for (const auto& ag : p.agents) {
      const AgentCycle& c = ag->last();
      if (c.scale <= 0.0) continue;
      const Vector raw = c.ydot / c.scale;
      const Matrix& Jt = ag->controller().data().arm[0].Jt;
      worstConstraint = std::max(worstConstraint, (Jt * raw - c.xc).norm());
      const icat::TwoRunData& tr = ag->twoRun();
      const Vector hybrid = tr.M * c.xc + tr.Nq * (tr.rho + tr.P * c.xc);
      worstConstrained = std::max(worstConstrained, worstSafetyViolation(ag->controller(), raw));
      worstOneRun = std::max(worstOneRun, worstSafetyViolation(ag->controller(), ag->controller().ydot()));
      worstHybrid = std::max(worstHybrid, worstSafetyViolation(ag->controller(), hybrid));
    }
  }
  std::printf(
      "constraint |J_t ydot - xdot_c| <= %.3g; worst safety-row velocity against its reference: "
      "constrained %.3g, own one-run %.3g, hybrid %.3g\n",
      worstConstraint, worstConstrained, worstOneRun, worstHybrid);
  EXPECT_LE(worstConstraint, 1e-9);
  EXPECT_GT(worstOneRun, 0.0);  // the run does have partially active safety rows
  EXPECT_LE(worstConstrained, 1.5 * worstOneRun);
}

TEST(CoopAgent, AgreementDelayCombinesTheSameSlotOutOfPhase) {
  // Lockstep daemons: agent 2 runs its whole cycle k before agent 1 runs its cycle k, so agent 1
  // already holds agent 2's proposal of slot k when it combines. With agreement_delay 1 both combine
  // slot k - 1 and obtain the same bits; with 0 they do not (agent 2 lacks agent 1's slot k).
  for (int delay : {1, 0}) {
    Pair p(PolicyKind::Weighted, Law::Constrained, delay);
    LcmBus bus("memq://");
    LcmLink la(bus), lb(bus);
    Link* links[2] = {&la, &lb};
    int identical = 0, compared = 0;
    uint64_t heldBefore = 0;
    for (int n = 0; n < 200; ++n) {
      for (int i : {1, 0}) {
        CoopAgent& a = *p.agents[static_cast<std::size_t>(i)];
        const bool drop = delay == 1 && i == 1 && n == 120;  // agent 2's proposal of slot 120 is lost
        ASSERT_EQ(a.optimise(0.01 * n, p.states[static_cast<std::size_t>(i)], n), Status::Ok);
        if (!drop) a.sendProposal(*links[i], 0.01 * n);
        a.sendPosition(*links[i], 0.01 * n);
        a.receive(*links[i], 0.01 * n);
        ASSERT_EQ(a.coordinate(), Status::Ok);
        a.sendScale(*links[i], 0.01 * n);
        a.receive(*links[i], 0.01 * n);
        ASSERT_EQ(a.finish(), Status::Ok);
        ASSERT_EQ(a.last().combined_slot, n - delay);
      }
      for (int i = 0; i < 2; ++i)
        ASSERT_EQ(
            integrate(p.agents[static_cast<std::size_t>(i)]->model(), p.states[static_cast<std::size_t>(i)],
                      p.agents[static_cast<std::size_t>(i)]->last().ydot, 0.01),
            Status::Ok);
      const AgentCycle& a = p.agents[0]->last();
      const AgentCycle& b = p.agents[1]->last();
      if (n == 100) heldBefore = p.agents[0]->exchange().counters().held;
      if (n < 2) continue;
      ++compared;
      const bool same = bitEqual(a.xc, b.xc) && a.scale == b.scale;
      identical += same;
      if (delay == 1 && n != 121) {
        EXPECT_TRUE(same) << n;
        EXPECT_LE((a.realised_twist - b.realised_twist).norm(), 1e-9) << n;
      }
    }
    if (delay == 1) {
      EXPECT_EQ(identical, compared - 1);  // all but the slot of the lost proposal
      EXPECT_EQ(p.agents[0]->exchange().counters().held - heldBefore, 1u);  // held and counted
      EXPECT_EQ(p.agents[0]->exchange().counters().missing, 0u);
    } else {
      EXPECT_LT(identical, compared / 2);
    }
  }
}

TEST(CoopAgent, SilentPartnerFadesIntoTheObjectHoldAndBack) {
  const double dt = 0.01;
  Pair p(PolicyKind::Weighted, Law::Constrained, 0);
  ModelMedium medium(LinkParams{}, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  Link* links[2] = {&la, &lb};
  const AgentConfig& cfg = p.agents[0]->config();
  const double maxStep = 3.14159265358979323846 / 2.0 * dt / cfg.transition_time + 1e-12;  // bell slope
  int fadeOutAt = -1, holdAt = -1, fadeInAt = -1, backAt = -1;
  double prevFade = 1.0;
  for (int n = 0; n < 700; ++n) {
    const bool silent = n >= 100 && n < 400;  // agent 2 sends nothing (it still hears agent 1)
    for (int i = 0; i < 2; ++i) {
      CoopAgent& a = *p.agents[static_cast<std::size_t>(i)];
      ASSERT_EQ(a.optimise(dt * n, p.states[static_cast<std::size_t>(i)], n), Status::Ok);
      if (!(silent && i == 1)) {
        a.sendProposal(*links[i], dt * n);
        a.sendPosition(*links[i], dt * n);
      }
    }
    for (int i = 0; i < 2; ++i) p.agents[static_cast<std::size_t>(i)]->receive(*links[i], dt * n);
    for (int i = 0; i < 2; ++i) ASSERT_EQ(p.agents[static_cast<std::size_t>(i)]->coordinate(), Status::Ok);
    for (int i = 0; i < 2; ++i)
      if (!(silent && i == 1)) p.agents[static_cast<std::size_t>(i)]->sendScale(*links[i], dt * n);
    for (int i = 0; i < 2; ++i) p.agents[static_cast<std::size_t>(i)]->receive(*links[i], dt * n);
    for (int i = 0; i < 2; ++i) ASSERT_EQ(p.agents[static_cast<std::size_t>(i)]->finish(), Status::Ok);
    for (int i = 0; i < 2; ++i)
      ASSERT_EQ(
          integrate(p.agents[static_cast<std::size_t>(i)]->model(), p.states[static_cast<std::size_t>(i)],
                    p.agents[static_cast<std::size_t>(i)]->last().ydot, dt),
          Status::Ok);
    const AgentCycle& a = p.agents[0]->last();
    const AgentCycle& b = p.agents[1]->last();
    EXPECT_LE(std::abs(a.fade - prevFade), maxStep) << n;  // continuous, bell-shaped
    prevFade = a.fade;
    EXPECT_LE(b.scale, a.fade + 1e-15) << n;  // agent 2 hears agent 1's faded scale and follows it
    if (fadeOutAt < 0 && a.mode == CoopMode::FadingOut) fadeOutAt = n;
    if (holdAt < 0 && a.mode == CoopMode::HoldingObject) holdAt = n;
    if (fadeInAt < 0 && a.mode == CoopMode::FadingIn) fadeInAt = n;
    if (fadeInAt >= 0 && backAt < 0 && a.mode == CoopMode::Cooperating) backAt = n;
    if (a.mode == CoopMode::FadingOut || a.mode == CoopMode::HoldingObject) {
      EXPECT_EQ(a.silent_partner, 2);
      EXPECT_GT(a.silent_age, cfg.exchange_timeout);
    }
    if (a.mode == CoopMode::HoldingObject) {
      EXPECT_EQ(a.fade, 0.0);
      EXPECT_EQ(a.ydot.norm(), 0.0) << n;  // the object hold: zero output
      EXPECT_EQ(b.ydot.norm(), 0.0) << n;  // and the partner that still hears it holds too
    }
  }
  // Last accepted proposal of agent 2: slot 99; silent when the age exceeds 0.5 s (slot 150).
  EXPECT_EQ(fadeOutAt, 150);
  EXPECT_EQ(holdAt, 250);  // transition_time 1 s later
  EXPECT_EQ(fadeInAt, 400);
  EXPECT_EQ(backAt, 500);
  EXPECT_EQ(p.agents[0]->last().mode, CoopMode::Cooperating);
  EXPECT_EQ(p.agents[0]->last().fade, 1.0);
}

TEST(CoopAgent, FadeReversedMidwayContinuesFromTheCurrentFactor) {
  const double dt = 0.01;
  Pair p(PolicyKind::Mean, Law::Paper, 0);
  ModelMedium medium(LinkParams{}, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  Link* links[2] = {&la, &lb};
  double prev = 1.0, lowest = 1.0;
  for (int n = 0; n < 400; ++n) {
    const bool silent = n >= 100 && n < 200;  // back after 0.5 s of fade (timeout at 150)
    CoopAgent& a = *p.agents[0];
    CoopAgent& b = *p.agents[1];
    ASSERT_EQ(a.optimise(dt * n, p.states[0], n), Status::Ok);
    ASSERT_EQ(b.optimise(dt * n, p.states[1], n), Status::Ok);
    a.sendProposal(*links[0], dt * n);
    if (!silent) b.sendProposal(*links[1], dt * n);
    a.receive(*links[0], dt * n);
    ASSERT_EQ(a.coordinate(), Status::Ok);
    ASSERT_EQ(a.finish(), Status::Ok);
    b.receive(*links[1], dt * n);
    const double c = a.last().fade;
    EXPECT_LE(std::abs(c - prev), 3.14159265358979323846 / 2.0 * dt + 1e-12) << n;
    prev = c;
    lowest = std::min(lowest, c);
  }
  EXPECT_GT(lowest, 0.2);  // half-way down (bell at 0.5 s of 1 s: c = 0.5), never jumped to 0
  EXPECT_LT(lowest, 0.8);
  EXPECT_EQ(p.agents[0]->last().mode, CoopMode::Cooperating);
}

TEST(CoopAgent, BadMessagesNeverReachTheSolver) {
  // Reference run without an intruder, then the same run with an intruder on the same bus sending
  // malformed, truncated, duplicated, out-of-order, foreign-agent, other-object and NaN messages
  // every cycle. The agents' commands must be bit-identical and every bad message counted.
  auto run = [](bool intruder, std::vector<Vector>* out, ExchangeCounters* counters) {
    Pair p(PolicyKind::Weighted);
    LcmBus bus("memq://");
    LcmLink la(bus), lb(bus), li(bus);
    std::vector<uint8_t> last;  // agent 1's previous proposal, replayed (duplicate / out of order)
    for (int n = 0; n < 200; ++n) {
      const double t = 0.01 * n;
      if (intruder && n > 0) {
        const std::string ch = p.agents[1]->exchange().twistChannel();
        const uint8_t junk[9] = {0xde, 0xad, 0xbe, 0xef, 0, 1, 2, 3, 4};
        li.send(ch.c_str(), junk, 9, t);                                         // malformed
        li.send(ch.c_str(), last.data(), static_cast<int>(last.size()) - 5, t);  // truncated
        li.send(ch.c_str(), last.data(), static_cast<int>(last.size()), t);      // duplicate / old
        uvms_msgs::coop_twist_mu_t m{};
        m.agent_id = 9;  // not a partner
        m.seq = n;
        m.mu = 1.0;
        std::vector<uint8_t> buf(static_cast<std::size_t>(m.getEncodedSize()));
        m.encode(buf.data(), 0, static_cast<int>(buf.size()));
        li.send(ch.c_str(), buf.data(), static_cast<int>(buf.size()), t);             // foreign agent
        li.send("COOP_CRATE_TWIST_MU", buf.data(), static_cast<int>(buf.size()), t);  // other object
        m.agent_id = static_cast<int16_t>(p.agents[0]->id());
        m.seq = n + 1000;  // would be "fresh" forever if it got through
        m.xdot[2] = std::numeric_limits<double>::quiet_NaN();
        m.encode(buf.data(), 0, static_cast<int>(buf.size()));
        li.send(ch.c_str(), buf.data(), static_cast<int>(buf.size()), t);  // NaN payload
      }
      EXPECT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok);
      const Exchange& e0 = p.agents[0]->exchange();
      last.assign(e0.proposalBytes(), e0.proposalBytes() + e0.proposalSize());
      out->push_back(p.agents[1]->last().ydot);
    }
    *counters = p.agents[1]->exchange().counters();
  };
  std::vector<Vector> ref, attacked;
  ExchangeCounters cref, catt;
  run(false, &ref, &cref);
  run(true, &attacked, &catt);
  ASSERT_EQ(ref.size(), attacked.size());
  for (std::size_t i = 0; i < ref.size(); ++i)
    ASSERT_EQ(std::memcmp(ref[i].data(), attacked[i].data(),
                          sizeof(double) * static_cast<std::size_t>(ref[i].size())),
              0)
        << "cycle " << i;
  EXPECT_EQ(cref.rejected(), 0u);
  EXPECT_EQ(catt.malformed, 199u);
  EXPECT_EQ(catt.truncated, 199u);
  EXPECT_EQ(catt.duplicate + catt.out_of_order, 199u);
  EXPECT_EQ(catt.foreign_agent, 199u);
  EXPECT_EQ(catt.unknown_channel, 199u);
  EXPECT_EQ(catt.non_finite, 199u);
  EXPECT_EQ(catt.accepted, cref.accepted);
}

TEST(CoopAgent, LostPacketsAreHeldAndCounted) {
  Pair p(PolicyKind::Weighted);
  LinkParams ap;
  ap.loss = 0.2;
  ap.seed = 3;
  ModelMedium medium(ap, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  int stale = 0;
  for (int n = 0; n < 500; ++n) {
    ASSERT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok);
    stale += p.agents[0]->last().partners_fresh == 0;
    EXPECT_TRUE(p.agents[0]->last().ydot.allFinite());
  }
  const ExchangeCounters& c = p.agents[0]->exchange().counters();
  EXPECT_GT(stale, 50);
  EXPECT_EQ(c.held + c.missing, static_cast<uint64_t>(stale));
  EXPECT_GT(c.scale_held + c.scale_missing, 50u);
  EXPECT_EQ(c.rejected(), 0u);
}

TEST(CoopAgent, CycleIsAllocationFree) {
  // The real agent cycle (positions, kinematics, tasks, the law's proposal and re-tune, exchange
  // encode/decode/validation, history, combine, fade, scale) over the model link, which
  // does not allocate. Over LCM the same cycle allocates only inside liblcm's publish/handle
  // (CoopLink.MemqAllocatesInsideLiblcm). Both laws, synchronous and with one cycle of delay, and a
  // run through a fade (a silent partner) so that every branch of the cycle is measured.
  for (Law law : {Law::Paper, Law::Constrained})
    for (int delay : {0, 1})
      for (PolicyKind k : {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected}) {
        Pair p(k, law, delay);
        ModelMedium medium(LinkParams{}, 2);
        ModelLink la(medium, 0), lb(medium, 1);
        for (int n = 0; n < 20; ++n) ASSERT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok);
        uvms::testing::AllocationCounter counter;
        for (int n = 20; n < 220; ++n) p.cycle(n, la, lb, 0.01);
        EXPECT_EQ(counter.count(), 0u) << policyName(k) << " " << lawName(law) << " d=" << delay;
      }
  Pair p(PolicyKind::Weighted, Law::Constrained, 1);
  ModelMedium medium(LinkParams{}, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  for (int n = 0; n < 20; ++n) ASSERT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok);
  CoopAgent& a = *p.agents[0];
  uvms::testing::AllocationCounter counter;
  for (int n = 20; n < 250; ++n) {  // the partner is silent: fade out into the hold
    ASSERT_EQ(a.optimise(0.01 * n, p.states[0], n), Status::Ok);
    ASSERT_EQ(a.coordinate(), Status::Ok);
    ASSERT_EQ(a.finish(), Status::Ok);
  }
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_EQ(a.last().mode, CoopMode::HoldingObject);
}

TEST(CoopAgent, NonFiniteStateGivesZeroCommand) {
  Pair p(PolicyKind::Weighted);
  ModelMedium medium(LinkParams{}, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  ASSERT_EQ(p.cycle(0, la, lb, 0.01), Status::Ok);
  UvmsState bad = p.states[0];
  bad.q(3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(p.agents[0]->optimise(0.01, bad, 1), Status::Ok);
  EXPECT_NE(p.agents[0]->coordinate(), Status::Ok);
  EXPECT_NE(p.agents[0]->finish(), Status::Ok);
  EXPECT_EQ(p.agents[0]->last().ydot.norm(), 0.0);
  EXPECT_TRUE(p.agents[0]->last().ydot.allFinite());
  // Nothing invalid was sent: the partner's exchange saw no new message from agent 0.
  EXPECT_EQ(p.agents[0]->sendProposal(la, 0.01), Status::NotConfigured);
}

TEST(CoopAgent, PartnerPositionsComeFromTheLinkAndMoveWithTheObject) {
  // position_period 1 s: the partner's positions of slots 0, 100 and 200 arrive; at slot 250 the
  // vehicle-distance task sees p200 carried along the object's motion from slot 200 to the last cycle
  // (249), by agent 0's own estimate: wTo(249) wTo(200)^-1 p200.
  Pair p(PolicyKind::Weighted);
  ModelMedium medium(LinkParams{}, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  Vector3 sent[3];
  Isometry obj200 = Isometry::Identity(), obj249 = Isometry::Identity();
  for (int n = 0; n <= 250; ++n) {
    if (n % 100 == 0) sent[n / 100] = p.states[1].wTv.translation();
    ASSERT_EQ(p.cycle(n, la, lb, 0.01), Status::Ok);
    if (n == 200) obj200 = p.agents[0]->last().own_object_pose;
    if (n == 249) obj249 = p.agents[0]->last().own_object_pose;
  }
  const tasks::TaskContext& ctx = p.agents[0]->controller().context();
  EXPECT_EQ(p.agents[0]->last().partner_positions, 1);
  const Vector3 expect = obj249 * (obj200.inverse() * sent[2]);
  EXPECT_LE((ctx.partner_position[0] - expect).norm(), 1e-12);
  EXPECT_GT((sent[2] - sent[1]).norm(), 1e-3);                            // the partner did move
  EXPECT_GT((obj249.translation() - obj200.translation()).norm(), 1e-3);  // and the object estimate
  EXPECT_EQ(p.agents[0]->exchange().counters().positions_accepted, 3u);
}

TEST(CoopAgent, ConfigurationErrorsThrow) {
  AgentConfig ac;
  ac.mission_file = cfg("agent_coop.yaml");
  ac.id = 1;
  ac.partners = {};
  EXPECT_THROW(CoopAgent{ac}, std::invalid_argument);  // no partner
  ac.partners = {2};
  ac.object_level = "NOPE";
  EXPECT_THROW(CoopAgent{ac}, std::invalid_argument);
  ac.object_level = "OBJ";
  ac.mission_file = cfg("mission_dual.yaml");
  EXPECT_THROW(CoopAgent{ac}, std::invalid_argument);  // two arms
  ac.mission_file = cfg("no_such_file.yaml");
  EXPECT_THROW(CoopAgent{ac}, std::invalid_argument);
  ac.mission_file = cfg("agent_coop.yaml");
  ac.agreement_delay = kMaxAgreementDelay + 1;
  EXPECT_THROW(CoopAgent{ac}, std::invalid_argument);
  ac.agreement_delay = 0;
  ac.period = 0.0;
  EXPECT_THROW(CoopAgent{ac}, std::invalid_argument);
  ac.period = 0.01;
  EXPECT_NO_THROW(CoopAgent{ac});
}

TEST(CoopAgent, MorePartnersThanVehicleDistanceSlotsIsAnError) {
  // config/agent_coop.yaml has 2 partner slots: a third partner would not be kept at a distance.
  AgentConfig ac;
  ac.mission_file = cfg("agent_coop.yaml");
  ac.id = 1;
  ac.partners = {2, 3};
  EXPECT_NO_THROW(CoopAgent{ac});
  ac.partners = {2, 3, 4};
  try {
    CoopAgent a(ac);
    FAIL() << "no error for 3 partners and 2 slots";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("agent_coop.yaml"), std::string::npos) << m;
    EXPECT_NE(m.find("vehicle_distance: partners"), std::string::npos) << m;
  }
}

namespace {

// Runs agent `me` of a Pair alone in this process over udpm for `cycles` cycles, waiting (bounded)
// for the partner's messages of each cycle (its position too, in the cycles that send one). While
// waiting it re-sends every message of the current cycle (and the previous cycle's scale), so a
// partner that subscribed late or lost a datagram still gets them; the receivers drop the repeats as
// duplicates. Returns 0 and the final state, or an error.
int runOneAgentProcess(int me, int cycles, UvmsState* finalState) {
  Pair p(PolicyKind::Weighted);
  CoopAgent& a = *p.agents[static_cast<std::size_t>(me)];
  LcmBus bus("udpm://239.255.76.67:7668?ttl=0", ".*");
  LcmLink link(bus);
  ExchangeSink sink(a.exchange());
  UvmsState& s = p.states[static_cast<std::size_t>(me)];
  std::vector<std::pair<std::string, std::vector<uint8_t>>> outbox;
  auto post = [&](const std::string& ch, const uint8_t* d, int n) {
    outbox.emplace_back(ch, std::vector<uint8_t>(d, d + n));
    link.send(ch.c_str(), d, n, 0.0);
  };
  auto waitFor = [&](auto done) {
    for (int k = 0; k < 20000; ++k) {
      link.receive(0.0, sink);
      if (done()) return true;
      if (k % 50 == 49)
        for (const auto& m : outbox)
          link.send(m.first.c_str(), m.second.data(), static_cast<int>(m.second.size()), 0.0);
      usleep(200);
    }
    return false;
  };
  for (int n = 0; n < cycles; ++n) {
    const double t = 0.01 * n;
    if (!outbox.empty()) outbox.erase(outbox.begin(), outbox.end() - 1);  // keep the previous scale
    if (!ok(a.optimise(t, s, n))) return 2;
    const Exchange& ex = a.exchange();
    post(ex.twistChannel(), ex.proposalBytes(), ex.proposalSize());
    const uint64_t sent = link.counters().sent;
    if (!ok(a.sendPosition(link, t))) return 8;
    if (link.counters().sent > sent) {  // a position cycle (the same for both agents)
      outbox.emplace_back(ex.positionChannel(),
                          std::vector<uint8_t>(ex.positionBytes(), ex.positionBytes() + ex.positionSize()));
      PartnerPosition pp;
      if (!waitFor([&] { return ex.partnerPosition(0, n + 1, pp) && pp.seq == n; })) return 100 + n % 100;
    }
    if (!waitFor([&] { return ex.freshProposals(n) == 1; })) return 3;
    if (!ok(a.coordinate())) return 4;
    post(ex.scaleChannel(), ex.scaleBytes(), ex.scaleSize());
    if (!waitFor([&] { return ex.freshScales(n) == 1; })) return 5;
    if (!ok(a.finish())) return 6;
    if (!ok(integrate(a.model(), s, a.last().ydot, 0.01))) return 7;
  }
  // Linger: the partner may still wait for our last scale.
  for (int k = 0; k < 10; ++k) {
    for (const auto& m : outbox)
      link.send(m.first.c_str(), m.second.data(), static_cast<int>(m.second.size()), 0.0);
    link.receive(0.0, sink);
    usleep(20000);
  }
  *finalState = s;
  return 0;
}

}  // namespace

TEST(CoopAgent, TwoProcessesOverUdpmMatchOneProcess) {
  // The same agents, one per process, talking over udpm:// inside a private network namespace, give
  // bit-identical states to the in-process run over memq:// (only bytes cross the link).
  constexpr int kCycles = 150;
  Pair ref(PolicyKind::Weighted);
  {
    LcmBus bus("memq://");
    LcmLink la(bus), lb(bus);
    for (int n = 0; n < kCycles; ++n) ASSERT_EQ(ref.cycle(n, la, lb, 0.01), Status::Ok);
  }
  int pipefd[2];
  ASSERT_EQ(pipe(pipefd), 0);
  const uid_t uid = getuid();
  const gid_t gid = getgid();
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    close(pipefd[0]);
    if (unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0) _exit(10);
    {
      std::ofstream("/proc/self/setgroups") << "deny";
      std::ofstream("/proc/self/uid_map") << "0 " << uid << " 1";
      std::ofstream("/proc/self/gid_map") << "0 " << gid << " 1";
    }
    if (std::system("ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo") !=
        0)
      _exit(11);
    const pid_t other = fork();
    if (other < 0) _exit(12);
    UvmsState fin;
    const int me = other == 0 ? 1 : 0;
    int rc = 0;
    try {
      rc = runOneAgentProcess(me, kCycles, &fin);
    } catch (const std::exception&) {
      rc = 13;
    }
    if (rc == 0) {
      // Each process reports its own final state: q then the 4x4 pose.
      const int n = static_cast<int>(fin.q.size());
      std::vector<double> out(static_cast<std::size_t>(n + 16 + 1));
      out[0] = me;
      for (int i = 0; i < n; ++i) out[static_cast<std::size_t>(1 + i)] = fin.q(i);
      for (int i = 0; i < 16; ++i) out[static_cast<std::size_t>(1 + n + i)] = fin.wTv.matrix().data()[i];
      if (write(pipefd[1], out.data(), out.size() * sizeof(double)) !=
          static_cast<ssize_t>(out.size() * sizeof(double)))
        rc = 14;
    }
    if (other != 0) {
      int st = 0;
      waitpid(other, &st, 0);
      if (rc == 0 && (!WIFEXITED(st) || WEXITSTATUS(st) != 0))
        rc = WIFEXITED(st) ? 200 + WEXITSTATUS(st) % 50 : 250;
    }
    _exit(rc);
  }
  close(pipefd[1]);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  ASSERT_EQ(WEXITSTATUS(status), 0)
      << "10/11: namespace setup, 100+n: no partner position at cycle n, 2-7: cycle "
         "phase failed, 2xx: the other process failed";
  const int nq = static_cast<int>(ref.states[0].q.size());
  std::vector<double> rec(static_cast<std::size_t>(nq + 17));
  int seen = 0;
  while (read(pipefd[0], rec.data(), rec.size() * sizeof(double)) ==
         static_cast<ssize_t>(rec.size() * sizeof(double))) {
    const int me = static_cast<int>(rec[0]);
    ASSERT_TRUE(me == 0 || me == 1);
    const UvmsState& r = ref.states[static_cast<std::size_t>(me)];
    for (int i = 0; i < nq; ++i)
      EXPECT_EQ(rec[static_cast<std::size_t>(1 + i)], r.q(i)) << "agent " << me << " q" << i;
    for (int i = 0; i < 16; ++i)
      EXPECT_EQ(rec[static_cast<std::size_t>(1 + nq + i)], r.wTv.matrix().data()[i])
          << "agent " << me << " pose " << i;
    ++seen;
  }
  close(pipefd[0]);
  EXPECT_EQ(seen, 2);
}
