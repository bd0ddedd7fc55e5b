// Cooperative agent: the real cycle over real links, allocation-free, and robust to bad messages.
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <uvms_msgs/coop_twist_mu_t.hpp>
#include <uvms_msgs/coop_twist_t.hpp>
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

namespace {

// Forwards cooperation channels to an agent's exchange and records partner positions sent on a
// side channel (the "low-rate exchange" of the partner position for the vehicle-distance task).
struct ProcessSink final : MessageSink {
  Exchange* ex = nullptr;
  int partner = -1;
  int32_t posSeq = -1;
  Vector3 pos = Vector3::Zero();
  void onMessage(const char* ch, const uint8_t* d, int n) noexcept override {
    if (std::strcmp(ch, "TEST_POSITION") == 0) {
      uvms_msgs::coop_twist_t m;
      if (m.decode(d, 0, n) == n && m.agent_id == partner && m.seq > posSeq) {
        posSeq = m.seq;
        pos = Vector3(m.xdot[0], m.xdot[1], m.xdot[2]);
      }
      return;
    }
    ex->receive(ch, d, n);
  }
};

// Runs agent `me` of a Pair alone in this process over udpm for `cycles` cycles, waiting (bounded)
// for the partner's messages of each cycle. While waiting it re-sends every message of the current
// cycle (and the previous cycle's scale), so a partner that subscribed late or lost a datagram still
// gets them; the receivers drop the repeats as duplicates. Returns 0 and the final state, or an error.
int runOneAgentProcess(int me, int cycles, UvmsState* finalState) {
  Pair p(PolicyKind::Weighted);
  CoopAgent& a = *p.agents[static_cast<std::size_t>(me)];
  LcmBus bus("udpm://239.255.76.67:7668?ttl=0", ".*");
  LcmLink link(bus);
  ProcessSink sink;
  sink.ex = &a.exchange();
  sink.partner = p.agents[static_cast<std::size_t>(1 - me)]->id();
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
    uvms_msgs::coop_twist_t pm{};
    pm.agent_id = static_cast<int16_t>(a.id());
    pm.seq = n;
    for (int i = 0; i < 3; ++i) pm.xdot[i] = s.wTv.translation()(i);
    std::vector<uint8_t> buf(static_cast<std::size_t>(pm.getEncodedSize()));
    pm.encode(buf.data(), 0, static_cast<int>(buf.size()));
    post("TEST_POSITION", buf.data(), static_cast<int>(buf.size()));
    if (!waitFor([&] { return sink.posSeq >= n; })) return 100 + n % 100;
    a.setPartnerPositions(&sink.pos, 1);
    if (!ok(a.optimise(t, s))) return 2;
    const Exchange& ex = a.exchange();
    post(ex.twistChannel(), ex.proposalBytes(), ex.proposalSize());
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
    for (int n = 0; n < kCycles; ++n) ASSERT_EQ(ref.cycle(0.01 * n, la, lb, 0.01), Status::Ok);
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
