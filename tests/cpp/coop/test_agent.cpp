// Cooperative agent: the real cycle over real links, allocation-free, and robust to bad messages.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <uvms_msgs/coop_twist_mu_t.hpp>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/coop/agent.hpp"
#include "uvms/coop/scenario.hpp"
#include "uvms/icat/two_run.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

// Two agents built like the shipped 2-vehicle scenario, on links we own.
struct Pair {
  ScenarioConfig sc = loadScenario(cfg("coop_2.yaml"));
  std::unique_ptr<CoopScenario> ref;  // only to get the start states
  std::vector<std::unique_ptr<CoopAgent>> agents;
  std::vector<UvmsState> states;

  explicit Pair(PolicyKind kind, OptimumKind optimum = OptimumKind::OneRun) {
    sc.policy.kind = kind;
    sc.optimum = optimum;
    ScenarioOptions o;
    o.duration = 1.0;
    ref = std::make_unique<CoopScenario>(sc, o);
    for (int i = 0; i < 2; ++i) {
      AgentConfig ac;
      ac.mission_file = sc.agent_config;
      ac.id = sc.agents[static_cast<std::size_t>(i)].id;
      ac.partners = {sc.agents[static_cast<std::size_t>(1 - i)].id};
      ac.object = sc.object;
      ac.policy = sc.policy;
      ac.optimum = sc.optimum;
      ac.has_goal = true;
      ac.goal = sc.goal;
      const double yaw =
          sc.agents[static_cast<std::size_t>(i)].grasp_yaw_deg * 3.14159265358979323846 / 180.0;
      ac.tool_to_object.linear() = Eigen::AngleAxisd(-yaw, Vector3::UnitZ()).toRotationMatrix();
      agents.push_back(std::make_unique<CoopAgent>(ac));
      states.push_back(ref->state(i));
    }
  }

  // One synchronous cycle over the given links; returns the first error.
  Status cycle(double t, Link& la, Link& lb, double dt) {
    Status first = Status::Ok;
    auto note = [&](Status s) {
      if (ok(first) && !ok(s)) first = s;
    };
    const Vector3 pa = states[0].wTv.translation(), pb = states[1].wTv.translation();
    agents[0]->setPartnerPositions(&pb, 1);
    agents[1]->setPartnerPositions(&pa, 1);
    Link* links[2] = {&la, &lb};
    for (int i = 0; i < 2; ++i)
      note(agents[static_cast<std::size_t>(i)]->optimise(t, states[static_cast<std::size_t>(i)]));
    for (int i = 0; i < 2; ++i) agents[static_cast<std::size_t>(i)]->sendProposal(*links[i], t);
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
  for (PolicyKind k : {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected}) {
    Pair p(k);
    LcmBus bus("memq://");
    LcmLink la(bus), lb(bus);
    for (int n = 0; n < 300; ++n) {
      ASSERT_EQ(p.cycle(0.01 * n, la, lb, 0.01), Status::Ok) << n;
      const AgentCycle& a = p.agents[0]->last();
      const AgentCycle& b = p.agents[1]->last();
      ASSERT_EQ(a.partners_fresh, 1);
      if (k != PolicyKind::Projected) {
        EXPECT_TRUE(bitEqual(a.xc, b.xc)) << n;  // fixed order, same numbers: same bits
      } else {
        EXPECT_LE((a.xc - b.xc).norm(), 1e-9) << n;  // own halves of a regularised projection
      }
      EXPECT_EQ(a.scale, b.scale);
      // Check 17 (per step): both agents realise the same object twist, s xdot_c.
      EXPECT_LE((a.realised_twist - b.realised_twist).norm(), 1e-9) << n;
      EXPECT_LE((a.realised_twist - a.scale * a.xc).norm(), 1e-12) << n;
      // Re-tune is the first run's affine map: qdot = s (rho + P xdot_c).
      const icat::TwoRunData& tr = p.agents[0]->twoRun();
      EXPECT_LE((a.qdot - a.scale * (tr.rho + tr.P * a.xc)).norm(), 1e-12);
    }
    EXPECT_EQ(p.agents[0]->exchange().counters().rejected(), 0u);
    EXPECT_EQ(p.agents[0]->exchange().counters().held, 0u);
  }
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
      EXPECT_EQ(p.cycle(t, la, lb, 0.01), Status::Ok);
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
  AcousticParams ap;
  ap.loss_probability = 0.2;
  ap.seed = 3;
  AcousticMedium medium(ap);
  AcousticLink la(medium), lb(medium);
  int stale = 0;
  for (int n = 0; n < 500; ++n) {
    ASSERT_EQ(p.cycle(0.01 * n, la, lb, 0.01), Status::Ok);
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
  // The real agent cycle (kinematics, tasks, both runs, exchange encode/decode/validation, combine,
  // re-tune, scale) over the simulated acoustic link, which does not allocate. Over LCM the same
  // cycle allocates only inside liblcm's publish/handle (CoopLink.MemqAllocatesInsideLiblcm).
  for (OptimumKind opt : {OptimumKind::OneRun, OptimumKind::TwoRun})
    for (PolicyKind k : {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected}) {
      Pair p(k, opt);
      AcousticMedium medium(AcousticParams{});
      AcousticLink la(medium), lb(medium);
      for (int n = 0; n < 20; ++n) ASSERT_EQ(p.cycle(0.01 * n, la, lb, 0.01), Status::Ok);
      uvms::testing::AllocationCounter counter;
      for (int n = 20; n < 120; ++n) p.cycle(0.01 * n, la, lb, 0.01);
      EXPECT_EQ(counter.count(), 0u) << policyName(k)
                                     << (opt == OptimumKind::OneRun ? " one_run" : " two_run");
    }
  // And the whole scenario step (all agents, records, metrics) without a log.
  ScenarioConfig sc = loadScenario(cfg("coop_3.yaml"));
  sc.link = "acoustic";
  ScenarioOptions o;
  o.duration = 2.0;
  CoopScenario s(sc, o);
  s.run(10);
  uvms::testing::AllocationCounter counter;
  s.run(50);
  EXPECT_EQ(counter.count(), 0u);
}

TEST(CoopAgent, NonFiniteStateGivesZeroCommand) {
  Pair p(PolicyKind::Weighted);
  AcousticMedium medium(AcousticParams{});
  AcousticLink la(medium), lb(medium);
  ASSERT_EQ(p.cycle(0.0, la, lb, 0.01), Status::Ok);
  UvmsState bad = p.states[0];
  bad.q(3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(p.agents[0]->optimise(0.01, bad), Status::Ok);
  EXPECT_NE(p.agents[0]->coordinate(), Status::Ok);
  EXPECT_NE(p.agents[0]->finish(), Status::Ok);
  EXPECT_EQ(p.agents[0]->last().ydot.norm(), 0.0);
  EXPECT_TRUE(p.agents[0]->last().ydot.allFinite());
  // Nothing invalid was sent: the partner's exchange saw no new message from agent 0.
  EXPECT_EQ(p.agents[0]->sendProposal(la, 0.01), Status::NotConfigured);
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
}
