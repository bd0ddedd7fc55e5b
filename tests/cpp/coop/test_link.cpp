// Links: LCM memq:// (one process), file:// (deterministic, across processes), udpm:// (only inside a
// private network namespace created by the test), and the link model's ModelLink (more in
// test_link_model.cpp).
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "support/temp_path.hpp"
#include "uvms/coop/link.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

ExchangeConfig cfg(int self, std::vector<int> partners, PolicyKind p = PolicyKind::Weighted) {
  ExchangeConfig c;
  c.object = "BAR";
  c.self_id = self;
  c.partners = std::move(partners);
  c.policy = p;
  return c;
}

Proposal prop(int id, int seq) {
  Proposal p;
  p.agent_id = id;
  p.seq = seq;
  for (int i = 0; i < 6; ++i) p.xdot(i) = 0.01 * (id + 1) * (i + 1) + seq;
  p.mu = 0.1 * (id + 1);
  return p;
}

struct Recorder final : MessageSink {
  std::vector<std::string> channels;
  std::vector<std::vector<uint8_t>> data;
  void onMessage(const char* ch, const uint8_t* d, int n) noexcept override {
    channels.emplace_back(ch);
    data.emplace_back(d, d + n);
  }
};

// One cycle of N exchanges over links: everybody sends its proposal and scale, then receives.
void exchangeRound(std::vector<Exchange*>& ex, std::vector<Link*>& links, int seq, double t) {
  for (std::size_t i = 0; i < ex.size(); ++i) {
    ASSERT_EQ(ex[i]->packProposal(prop(ex[i]->config().self_id, seq)), Status::Ok);
    ASSERT_EQ(ex[i]->packScale(seq, 1.0 - 0.1 * static_cast<double>(i)), Status::Ok);
    links[i]->send(ex[i]->twistChannel().c_str(), ex[i]->proposalBytes(), ex[i]->proposalSize(), t);
    links[i]->send(ex[i]->scaleChannel().c_str(), ex[i]->scaleBytes(), ex[i]->scaleSize(), t);
  }
  for (std::size_t i = 0; i < ex.size(); ++i) {
    ExchangeSink sink(*ex[i]);
    links[i]->receive(t, sink);
  }
}

}  // namespace

TEST(CoopLink, MemqThreeAgentsOneProcess) {
  LcmBus bus("memq://");
  Exchange e1(cfg(1, {2, 3})), e2(cfg(2, {1, 3})), e3(cfg(3, {1, 2}));
  LcmLink l1(bus), l2(bus), l3(bus);
  std::vector<Exchange*> ex{&e1, &e2, &e3};
  std::vector<Link*> links{&l1, &l2, &l3};
  for (int seq = 0; seq < 20; ++seq) {
    exchangeRound(ex, links, seq, 0.01 * seq);
    for (Exchange* e : ex) {
      EXPECT_EQ(e->freshProposals(seq), 2);
      EXPECT_EQ(e->freshScales(seq), 2);
    }
  }
  for (Exchange* e : ex) {
    EXPECT_EQ(e->counters().accepted, 20u * 4u);
    EXPECT_EQ(e->counters().own_echo, 20u * 2u);  // LCM delivers our own messages too
    EXPECT_EQ(e->counters().rejected(), 0u);
  }
  Proposal out[kMaxAgents];
  int self = -1;
  ASSERT_EQ(e2.gather(19, prop(2, 19), out, &self), 3);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(out[0].xdot(i), prop(1, 19).xdot(i));
  EXPECT_EQ(e2.commonScale(19, 1.0), 0.8);
  EXPECT_EQ(l1.counters().sent, 40u);
  EXPECT_EQ(l1.counters().bytes_sent, 20u * (70u + 22u));
}

TEST(CoopLink, MemqCarriesOnlyBytesAndForeignTrafficIsRejected) {
  LcmBus bus("memq://");
  Exchange e1(cfg(1, {2})), e2(cfg(2, {1}));
  LcmLink l1(bus), l2(bus);
  // A third party on the same bus: an unknown agent, another object, garbage, a truncated message.
  Exchange intruder(cfg(7, {2}));
  ASSERT_EQ(intruder.packProposal(prop(7, 0)), Status::Ok);
  l1.send(e2.twistChannel().c_str(), intruder.proposalBytes(), intruder.proposalSize(), 0.0);
  ExchangeConfig other = cfg(1, {2});
  other.object = "CRATE";
  Exchange otherObj(other);
  ASSERT_EQ(otherObj.packProposal(prop(1, 0)), Status::Ok);
  l1.send(otherObj.twistChannel().c_str(), otherObj.proposalBytes(), otherObj.proposalSize(), 0.0);
  const uint8_t junk[5] = {1, 2, 3, 4, 5};
  l1.send(e2.twistChannel().c_str(), junk, 5, 0.0);
  ASSERT_EQ(e1.packProposal(prop(1, 0)), Status::Ok);
  l1.send(e2.twistChannel().c_str(), e1.proposalBytes(), e1.proposalSize() - 3, 0.0);
  l1.send(e2.twistChannel().c_str(), e1.proposalBytes(), e1.proposalSize(), 0.0);
  l1.send(e2.twistChannel().c_str(), e1.proposalBytes(), e1.proposalSize(), 0.0);  // duplicate
  ExchangeSink sink(e2);
  EXPECT_EQ(l2.receive(0.0, sink), 6);
  const auto& c = e2.counters();
  EXPECT_EQ(c.foreign_agent, 1u);
  EXPECT_EQ(c.unknown_channel, 1u);
  EXPECT_EQ(c.truncated, 2u);
  EXPECT_EQ(c.duplicate, 1u);
  EXPECT_EQ(c.accepted, 1u);
}

TEST(CoopLink, FileLogRoundTrip) {
  const std::string path = uvms::testing::tempPath("coop_link_file.lcm");
  std::remove(path.c_str());
  {
    LcmBus bus("file://" + path + "?mode=w");
    LcmLink l(bus);
    Exchange e1(cfg(1, {2}));
    for (int seq = 0; seq < 25; ++seq) {
      ASSERT_EQ(e1.packProposal(prop(1, seq)), Status::Ok);
      ASSERT_EQ(l.send(e1.twistChannel().c_str(), e1.proposalBytes(), e1.proposalSize(), 0.0), Status::Ok);
    }
  }
  LcmBus bus("file://" + path + "?mode=r&speed=0");
  LcmLink l(bus);
  Exchange e2(cfg(2, {1}));
  ExchangeSink sink(e2);
  int got = 0;
  for (int k = 0; k < 1000 && got < 25; ++k) got += l.receive(0.0, sink);
  EXPECT_EQ(got, 25);
  EXPECT_EQ(e2.counters().accepted, 25u);
  EXPECT_EQ(e2.counters().rejected(), 0u);
  Proposal out[kMaxAgents];
  int self = -1;
  ASSERT_EQ(e2.gather(24, prop(2, 24), out, &self), 2);
  EXPECT_EQ(out[0].xdot(3), prop(1, 24).xdot(3));
}

// udpm only inside a private network namespace: a forked child enters new user + network namespaces
// (like `unshare -rn`), brings up lo with a multicast route, runs two LCM instances on
// udpm://239.255.76.67:7667?ttl=0 and reports through its exit code. Never touches the default
// namespace.
TEST(CoopLink, UdpmInsidePrivateNetworkNamespace) {
  const uid_t uid = getuid();
  const gid_t gid = getgid();
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    if (unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0) _exit(10);
    {
      std::ofstream("/proc/self/setgroups") << "deny";
      std::ofstream("/proc/self/uid_map") << "0 " << uid << " 1";
      std::ofstream("/proc/self/gid_map") << "0 " << gid << " 1";
    }
    if (std::system("ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo") !=
        0)
      _exit(11);
    try {
      LcmBus busA("udpm://239.255.76.67:7667?ttl=0"), busB("udpm://239.255.76.67:7667?ttl=0");
      LcmLink la(busA), lb(busB);
      Exchange ea(cfg(1, {2})), eb(cfg(2, {1}));
      ExchangeSink sa(ea), sb(eb);
      for (int seq = 0; seq < 10; ++seq) {
        ea.packProposal(prop(1, seq));
        eb.packProposal(prop(2, seq));
        la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.0);
        lb.send(eb.twistChannel().c_str(), eb.proposalBytes(), eb.proposalSize(), 0.0);
        for (int k = 0; k < 10000 && (ea.freshProposals(seq) < 1 || eb.freshProposals(seq) < 1); ++k) {
          la.receive(0.0, sa);
          lb.receive(0.0, sb);
          usleep(1000);
        }
        if (ea.freshProposals(seq) != 1 || eb.freshProposals(seq) != 1) _exit(20 + seq);
      }
      if (ea.counters().rejected() != 0 || eb.counters().rejected() != 0) _exit(40);
      Proposal out[kMaxAgents];
      int self = -1;
      if (ea.gather(9, prop(1, 9), out, &self) != 2 || out[1].xdot(5) != prop(2, 9).xdot(5)) _exit(41);
    } catch (const std::exception&) {
      _exit(12);
    }
    _exit(0);
  }
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << "10: unshare failed, 11: lo/multicast setup failed, 12: LCM udpm "
                                       "creation failed, 20+k: message k not delivered, 40/41: bad content";
}

TEST(CoopLink, ModelLatencyAndBitrate) {
  LinkParams p;
  p.latency_s = 0.5;
  p.bitrate_bps = 1000.0;  // a 70-byte message takes 0.56 s of air time
  ModelMedium medium(p, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  Exchange ea(cfg(1, {2})), eb(cfg(2, {1}));
  ExchangeSink sb(eb);
  ASSERT_EQ(ea.packProposal(prop(1, 0)), Status::Ok);
  ASSERT_EQ(la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.0), Status::Ok);
  // The modem is busy for 0.56 s: a message sent meanwhile is dropped and counted.
  ASSERT_EQ(ea.packProposal(prop(1, 1)), Status::Ok);
  EXPECT_EQ(la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.3), Status::Rejected);
  EXPECT_EQ(la.counters().dropped_busy, 1u);
  EXPECT_EQ(lb.receive(1.05, sb), 0);  // arrives at 0.56 + 0.5 = 1.06 s
  EXPECT_EQ(lb.receive(1.07, sb), 1);
  EXPECT_EQ(eb.counters().accepted, 1u);
  ExchangeSink sa(ea);
  EXPECT_EQ(la.receive(10.0, sa), 0);  // a sender does not hear itself
  // After the air time the modem accepts the next message.
  ASSERT_EQ(ea.packProposal(prop(1, 2)), Status::Ok);
  EXPECT_EQ(la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.6), Status::Ok);
  EXPECT_EQ(lb.receive(1.65, sb), 0);
  EXPECT_EQ(lb.receive(1.67, sb), 1);
  // Two senders: delivered in arrival order, not in send order.
  LinkParams q;
  q.latency_s = 0.1;
  q.bitrate_bps = 800.0;
  ModelMedium m2(q, 3);
  ModelLink a(m2, 0), b(m2, 1), c(m2, 2);
  Exchange xa(cfg(1, {2, 3}, PolicyKind::Projected)), xb(cfg(2, {1, 3})), xc(cfg(3, {1, 2}));
  ASSERT_EQ(xa.packProposal(prop(1, 0)), Status::Ok);  // 238 bytes: 2.38 s
  ASSERT_EQ(xb.packProposal(prop(2, 0)), Status::Ok);  // 70 bytes: 0.7 s
  a.send("COOP_BAR_TWIST_EXT", xa.proposalBytes(), xa.proposalSize(), 0.0);
  b.send("COOP_BAR_TWIST_MU", xb.proposalBytes(), xb.proposalSize(), 0.5);
  Recorder rec;
  EXPECT_EQ(c.receive(5.0, rec), 2);
  ASSERT_EQ(rec.channels.size(), 2u);
  EXPECT_EQ(rec.channels[0], "COOP_BAR_TWIST_MU");
  EXPECT_EQ(rec.channels[1], "COOP_BAR_TWIST_EXT");
}

TEST(CoopLink, ModelLossIsDeterministic) {
  auto run = [](uint64_t seed, std::vector<int>* arrived) {
    LinkParams p;
    p.loss = 0.3;
    p.seed = seed;
    ModelMedium medium(p, 2);
    ModelLink la(medium, 0), lb(medium, 1);
    Exchange ea(cfg(1, {2})), eb(cfg(2, {1}));
    ExchangeSink sb(eb);
    for (int seq = 0; seq < 2000; ++seq) {
      ea.packProposal(prop(1, seq));
      la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.01 * seq);
      lb.receive(0.01 * seq, sb);
      arrived->push_back(eb.freshProposals(seq));
    }
    return la.counters().lost;
  };
  std::vector<int> a1, a2, a3;
  const uint64_t lost1 = run(11, &a1), lost2 = run(11, &a2), lost3 = run(12, &a3);
  EXPECT_EQ(a1, a2);
  EXPECT_EQ(lost1, lost2);
  EXPECT_NE(a1, a3);
  // Binomial(2000, 0.3): mean 600, sd 20.5; +-5 sd.
  EXPECT_GT(lost1, 500u);
  EXPECT_LT(lost1, 700u);
  EXPECT_GT(lost3, 500u);
  EXPECT_LT(lost3, 700u);
  int fresh = 0;
  for (int v : a1) fresh += v;
  EXPECT_EQ(static_cast<uint64_t>(fresh), 2000u - lost1);
  LinkParams late;
  late.latency_s = -1.0;
  EXPECT_THROW(ModelMedium(late, 2), std::invalid_argument);
  LinkParams allLost;
  allLost.loss = 1.0;
  EXPECT_THROW(ModelMedium(allLost, 2), std::invalid_argument);
  EXPECT_THROW(ModelMedium(LinkParams{}, 2, 0.01, 0), std::invalid_argument);
  ModelMedium m(LinkParams{}, 2);
  ModelLink first(m, 0);
  EXPECT_THROW(ModelLink(m, 0), std::invalid_argument);  // taken
  EXPECT_THROW(ModelLink(m, 2), std::invalid_argument);  // out of range
}

TEST(CoopLink, ModelLinkIsAllocationFree) {
  LinkParams p;
  p.latency_s = 0.02;
  p.loss = 0.1;
  ModelMedium medium(p, 2);
  ModelLink la(medium, 0), lb(medium, 1);
  Exchange ea(cfg(1, {2})), eb(cfg(2, {1}));
  ExchangeSink sa(ea), sb(eb);
  uvms::testing::AllocationCounter counter;
  for (int seq = 0; seq < 200; ++seq) {
    ea.packProposal(prop(1, seq));
    eb.packProposal(prop(2, seq));
    la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.01 * seq);
    lb.send(eb.twistChannel().c_str(), eb.proposalBytes(), eb.proposalSize(), 0.01 * seq);
    la.receive(0.01 * seq, sa);
    lb.receive(0.01 * seq, sb);
  }
  EXPECT_EQ(counter.count(), 0u);
  EXPECT_GT(ea.counters().accepted, 150u);
}

TEST(CoopLink, MemqAllocatesInsideLiblcm) {
  // Documents why LCM link I/O is outside the allocation-free part of the cycle: liblcm's memq
  // provider copies every published message into a heap node. (If a future liblcm stops allocating,
  // this test fails and the agent's allocation test can include the link.)
  LcmBus bus("memq://");
  LcmLink la(bus), lb(bus);
  Exchange ea(cfg(1, {2})), eb(cfg(2, {1}));
  ExchangeSink sb(eb);
  ea.packProposal(prop(1, 0));
  la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.0);
  lb.receive(0.0, sb);
  std::size_t n = 0;
  {
    uvms::testing::AllocationCounter counter;
    ea.packProposal(prop(1, 1));
    la.send(ea.twistChannel().c_str(), ea.proposalBytes(), ea.proposalSize(), 0.0);
    lb.receive(0.0, sb);
    n = counter.count();
  }
  EXPECT_GT(n, 0u);
  EXPECT_EQ(eb.counters().accepted, 2u);
}
