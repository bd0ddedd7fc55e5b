// Exchange messages: sizes, codec round trip, and rejection of every kind of bad message.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <random>
#include <uvms_msgs/coop_position_t.hpp>
#include <uvms_msgs/coop_scale_t.hpp>
#include <uvms_msgs/coop_twist_ext_t.hpp>
#include <uvms_msgs/coop_twist_mu_t.hpp>
#include <uvms_msgs/coop_twist_t.hpp>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/coop/compact.hpp"
#include "uvms/coop/messages.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

ExchangeConfig cfg(int self, std::vector<int> partners, PolicyKind p, const char* obj = "BAR") {
  ExchangeConfig c;
  c.object = obj;
  c.self_id = self;
  c.partners = std::move(partners);
  c.policy = p;
  return c;
}

Proposal proposal(int id, int seq, double base) {
  Proposal p;
  p.agent_id = id;
  p.seq = seq;
  for (int i = 0; i < 6; ++i) p.xdot(i) = base + 0.1 * i;
  p.mu = 0.5 + base;
  Matrix6 A = Matrix6::Random();
  Eigen::SelfAdjointEigenSolver<Matrix6> es(A + A.transpose());
  Vector6 ev;
  ev << 1.0, 1.0, 0.9, 0.5, 0.1, 0.0;
  p.H = es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
  return p;
}

std::vector<uint8_t> bytesOf(const Exchange& ex) {
  return std::vector<uint8_t>(ex.proposalBytes(), ex.proposalBytes() + ex.proposalSize());
}

const PolicyKind kAll[] = {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected};

}  // namespace

TEST(CoopMessages, EncodedSizesAreTheClaimedPayload) {
  // LCM encoding = 8-byte type fingerprint + fields. Paper: id (int16) + seq (int32) + 6 doubles.
  EXPECT_EQ(encodedSize(PolicyKind::Mean), 8 + 2 + 4 + 6 * 8);
  EXPECT_EQ(encodedSize(PolicyKind::Mean), 62);
  EXPECT_EQ(encodedSize(PolicyKind::Weighted), 8 + 2 + 4 + 7 * 8);
  EXPECT_EQ(encodedSize(PolicyKind::Weighted), 70);
  EXPECT_EQ(encodedSize(PolicyKind::Projected), 8 + 2 + 4 + 28 * 8);
  EXPECT_EQ(encodedSize(PolicyKind::Projected), 238);
  EXPECT_EQ(scaleEncodedSize(), 8 + 2 + 4 + 8);
  EXPECT_EQ(scaleEncodedSize(), 22);
  // The generated types really hold that many numbers.
  uvms_msgs::coop_twist_t t;
  uvms_msgs::coop_twist_ext_t e;
  EXPECT_EQ(sizeof(t.xdot) / sizeof(double), 6u);
  EXPECT_EQ(sizeof(e.h_upper) / sizeof(double), 21u);
  for (PolicyKind p : kAll) {
    Exchange ex(cfg(1, {2}, p));
    ASSERT_EQ(ex.packProposal(proposal(1, 0, 0.1)), Status::Ok);
    EXPECT_EQ(ex.proposalSize(), encodedSize(p));
    ASSERT_EQ(ex.packScale(0, 0.5), Status::Ok);
    EXPECT_EQ(ex.scaleSize(), 22);
  }
}

TEST(CoopMessages, RoundTripIsBitExact) {
  for (PolicyKind p : kAll) {
    Exchange a(cfg(1, {2}, p)), b(cfg(2, {1}, p));
    const Proposal pa = proposal(1, 7, 0.3);
    ASSERT_EQ(a.packProposal(pa), Status::Ok);
    EXPECT_EQ(b.receive(a.twistChannel().c_str(), a.proposalBytes(), a.proposalSize()), Verdict::Accepted);
    Proposal out[kMaxAgents];
    int self = -1;
    const int n = b.gather(7, proposal(2, 7, 0.9), out, &self);
    ASSERT_EQ(n, 2);
    EXPECT_EQ(self, 1);
    EXPECT_EQ(out[0].agent_id, 1);
    EXPECT_EQ(out[0].seq, 7);
    for (int i = 0; i < 6; ++i) EXPECT_EQ(out[0].xdot(i), pa.xdot(i));  // bit-identical
    if (p != PolicyKind::Mean) {
      EXPECT_EQ(out[0].mu, pa.mu);
    }
    if (p == PolicyKind::Projected) {
      for (int i = 0; i < 6; ++i)
        for (int j = i; j < 6; ++j) EXPECT_EQ(out[0].H(i, j), pa.H(i, j));
      EXPECT_EQ((out[0].H - out[0].H.transpose()).norm(), 0.0);
    } else {
      EXPECT_EQ((out[0].H - Matrix6::Identity()).norm(), 0.0);
    }
    EXPECT_EQ(b.counters().accepted, 1u);
    EXPECT_EQ(b.counters().rejected(), 0u);
    EXPECT_EQ(b.counters().held, 0u);
  }
}

TEST(CoopMessages, TruncatedAndTrailingBytesRejected) {
  for (PolicyKind p : kAll) {
    Exchange a(cfg(1, {2}, p)), b(cfg(2, {1}, p));
    ASSERT_EQ(a.packProposal(proposal(1, 0, 0.1)), Status::Ok);
    const auto bytes = bytesOf(a);
    for (std::size_t len = 0; len < bytes.size(); ++len)
      EXPECT_EQ(b.receive(a.twistChannel().c_str(), bytes.data(), static_cast<int>(len)), Verdict::Truncated)
          << len;
    auto longer = bytes;
    longer.push_back(0);
    EXPECT_EQ(b.receive(a.twistChannel().c_str(), longer.data(), static_cast<int>(longer.size())),
              Verdict::Malformed);
    EXPECT_EQ(b.counters().truncated, bytes.size());
    EXPECT_EQ(b.counters().malformed, 1u);
    EXPECT_EQ(b.counters().accepted, 0u);
    Proposal out[kMaxAgents];
    int self = -1;
    EXPECT_EQ(b.gather(0, proposal(2, 0, 0.0), out, &self), 1);  // nothing reached the solver
    EXPECT_EQ(b.counters().missing, 1u);
  }
}

TEST(CoopMessages, WrongTypeOnChannelIsMalformed) {
  // A mean-policy agent's message (coop_twist_t) sent on a weighted channel: fingerprint mismatch.
  Exchange mean(cfg(1, {2}, PolicyKind::Mean)), weighted(cfg(2, {1}, PolicyKind::Weighted));
  ASSERT_EQ(mean.packProposal(proposal(1, 0, 0.1)), Status::Ok);
  EXPECT_EQ(weighted.receive(weighted.twistChannel().c_str(), mean.proposalBytes(), mean.proposalSize()),
            Verdict::Malformed);
  // A scale message on the twist channel and vice versa.
  ASSERT_EQ(mean.packScale(0, 0.7), Status::Ok);
  EXPECT_EQ(weighted.receive(weighted.twistChannel().c_str(), mean.scaleBytes(), mean.scaleSize()),
            Verdict::Malformed);
  Exchange w1(cfg(1, {2}, PolicyKind::Weighted));
  ASSERT_EQ(w1.packProposal(proposal(1, 0, 0.1)), Status::Ok);
  EXPECT_EQ(weighted.receive(weighted.scaleChannel().c_str(), w1.proposalBytes(), w1.proposalSize()),
            Verdict::Malformed);
  EXPECT_EQ(weighted.counters().malformed, 3u);
  EXPECT_EQ(weighted.counters().accepted, 0u);
}

TEST(CoopMessages, RandomGarbageNeverAcceptedNeverCrashes) {
  std::mt19937 rng(42);
  std::uniform_int_distribution<int> len(0, 300), byte(0, 255);
  for (PolicyKind p : kAll) {
    Exchange b(cfg(2, {1, 3}, p));
    std::vector<uint8_t> buf(300);
    for (int k = 0; k < 20000; ++k) {
      const int n = len(rng);
      for (int i = 0; i < n; ++i) buf[static_cast<std::size_t>(i)] = static_cast<uint8_t>(byte(rng));
      const char* ch = (k % 2) ? b.twistChannel().c_str() : b.scaleChannel().c_str();
      EXPECT_NE(b.receive(ch, buf.data(), n), Verdict::Accepted);
    }
    EXPECT_EQ(b.counters().accepted, 0u);
    EXPECT_EQ(b.counters().rejected(), 40000u / 2u);
  }
}

TEST(CoopMessages, RandomGarbageWithValidHeaderIsValidatedField) {
  // Valid fingerprint and length but random payload bytes: only messages whose fields all pass
  // validation (finite numbers, known sender, mu > 0, admissible H, increasing seq) get through.
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> byte(0, 255);
  for (PolicyKind p : kAll) {
    Exchange a(cfg(1, {2}, p)), b(cfg(2, {1}, p));
    ASSERT_EQ(a.packProposal(proposal(1, 0, 0.1)), Status::Ok);
    auto bytes = bytesOf(a);
    for (int k = 0; k < 5000; ++k) {
      auto m = bytes;
      for (std::size_t i = 8; i < m.size(); ++i) m[i] = static_cast<uint8_t>(byte(rng));
      const Verdict v = b.receive(a.twistChannel().c_str(), m.data(), static_cast<int>(m.size()));
      EXPECT_TRUE(v == Verdict::ForeignAgent || v == Verdict::NonFinite || v == Verdict::InvalidValue ||
                  v == Verdict::OwnEcho || v == Verdict::Duplicate || v == Verdict::OutOfOrder ||
                  v == Verdict::Accepted)
          << verdictName(v);
    }
    // Whatever was accepted is finite and valid.
    Proposal out[kMaxAgents];
    int self = -1;
    const int n = b.gather(0, proposal(2, 0, 0.0), out, &self);
    for (int i = 0; i < n; ++i) {
      EXPECT_TRUE(out[i].xdot.allFinite());
      EXPECT_TRUE(std::isfinite(out[i].mu) && out[i].mu > 0.0);
      EXPECT_TRUE(out[i].H.allFinite());
    }
  }
}

TEST(CoopMessages, DuplicateOutOfOrderForeignEchoAndWrongObject) {
  const PolicyKind p = PolicyKind::Weighted;
  Exchange a(cfg(1, {2, 3}, p)), b(cfg(2, {1, 3}, p)), stranger(cfg(9, {2}, p));
  Exchange otherObject(cfg(1, {2, 3}, p, "CRATE"));
  const char* ch = b.twistChannel().c_str();
  auto send = [&](Exchange& from, int seq) {
    EXPECT_EQ(from.packProposal(proposal(from.config().self_id, seq, 0.1 * seq)), Status::Ok);
    return b.receive(ch, from.proposalBytes(), from.proposalSize());
  };
  EXPECT_EQ(send(a, 5), Verdict::Accepted);
  EXPECT_EQ(send(a, 5), Verdict::Duplicate);
  EXPECT_EQ(send(a, 4), Verdict::OutOfOrder);
  EXPECT_EQ(send(a, 6), Verdict::Accepted);
  EXPECT_EQ(send(stranger, 7), Verdict::ForeignAgent);  // id 9 is not a configured partner
  EXPECT_EQ(send(b, 7), Verdict::OwnEcho);
  // Another object's message on its own channel reaches this endpoint (same bus): rejected.
  ASSERT_EQ(otherObject.packProposal(proposal(1, 8, 0.0)), Status::Ok);
  EXPECT_EQ(
      b.receive(otherObject.twistChannel().c_str(), otherObject.proposalBytes(), otherObject.proposalSize()),
      Verdict::UnknownChannel);
  const auto& c = b.counters();
  EXPECT_EQ(c.accepted, 2u);
  EXPECT_EQ(c.duplicate, 1u);
  EXPECT_EQ(c.out_of_order, 1u);
  EXPECT_EQ(c.foreign_agent, 1u);
  EXPECT_EQ(c.own_echo, 1u);
  EXPECT_EQ(c.unknown_channel, 1u);
  EXPECT_EQ(c.rejected(), 4u);
  // The stored payload is the seq-6 one.
  Proposal out[kMaxAgents];
  int self = -1;
  ASSERT_EQ(b.gather(6, proposal(2, 6, 0.0), out, &self), 2);  // agent 3 missing
  EXPECT_EQ(out[0].agent_id, 1);
  EXPECT_EQ(out[0].seq, 6);
  EXPECT_DOUBLE_EQ(out[0].xdot(0), 0.6);
  EXPECT_EQ(b.counters().missing, 1u);
}

TEST(CoopMessages, NonFiniteAndInvalidValuesRejected) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Exchange b(cfg(2, {1}, PolicyKind::Projected));
  const char* ch = b.twistChannel().c_str();
  int seq = 0;
  // Hand-encode messages that our encoder would refuse.
  auto sendExt = [&](double x0, double mu, double h00, double h01) {
    uvms_msgs::coop_twist_ext_t m{};
    m.agent_id = 1;
    m.seq = seq++;
    for (double& x : m.xdot) x = 0.1;
    m.xdot[0] = x0;
    m.mu = mu;
    Matrix6 H = Matrix6::Identity();
    packUpper(H, m.h_upper);
    m.h_upper[0] = h00;
    m.h_upper[1] = h01;
    std::vector<uint8_t> buf(static_cast<std::size_t>(m.getEncodedSize()));
    m.encode(buf.data(), 0, static_cast<int>(buf.size()));
    return b.receive(ch, buf.data(), static_cast<int>(buf.size()));
  };
  EXPECT_EQ(sendExt(nan, 1.0, 1.0, 0.0), Verdict::NonFinite);
  EXPECT_EQ(sendExt(inf, 1.0, 1.0, 0.0), Verdict::NonFinite);
  EXPECT_EQ(sendExt(0.1, nan, 1.0, 0.0), Verdict::NonFinite);
  EXPECT_EQ(sendExt(0.1, 1.0, nan, 0.0), Verdict::NonFinite);
  EXPECT_EQ(sendExt(0.1, 0.0, 1.0, 0.0), Verdict::InvalidValue);  // mu must be > 0
  EXPECT_EQ(sendExt(0.1, -1.0, 1.0, 0.0), Verdict::InvalidValue);
  EXPECT_EQ(sendExt(0.1, 1.0, 2.0, 0.0), Verdict::InvalidValue);   // eigenvalue 2 > 1
  EXPECT_EQ(sendExt(0.1, 1.0, 1.0, 0.9), Verdict::InvalidValue);   // eigenvalue 1.9
  EXPECT_EQ(sendExt(0.1, 1.0, -0.5, 0.0), Verdict::InvalidValue);  // negative eigenvalue
  EXPECT_EQ(sendExt(0.1, 1.0, 1.0, 0.0), Verdict::Accepted);
  EXPECT_EQ(b.counters().non_finite, 4u);
  EXPECT_EQ(b.counters().invalid_value, 5u);
  // Negative sequence numbers.
  uvms_msgs::coop_scale_t s{};
  s.agent_id = 1;
  s.seq = -3;
  s.scale = 0.5;
  std::vector<uint8_t> buf(22);
  s.encode(buf.data(), 0, 22);
  EXPECT_EQ(b.receive(b.scaleChannel().c_str(), buf.data(), 22), Verdict::InvalidValue);
  for (double bad : {-1e-300, -0.1, 1.5}) {  // 0 is valid: the sender holds the object (agent.hpp)
    s.seq = 1;
    s.scale = bad;
    s.encode(buf.data(), 0, 22);
    EXPECT_EQ(b.receive(b.scaleChannel().c_str(), buf.data(), 22), Verdict::InvalidValue);
  }
  s.scale = nan;
  s.encode(buf.data(), 0, 22);
  EXPECT_EQ(b.receive(b.scaleChannel().c_str(), buf.data(), 22), Verdict::NonFinite);
  s.scale = 0.25;
  s.encode(buf.data(), 0, 22);
  EXPECT_EQ(b.receive(b.scaleChannel().c_str(), buf.data(), 22), Verdict::Accepted);
  EXPECT_EQ(b.commonScale(1, 0.9), 0.25);
  EXPECT_EQ(b.commonScale(1, 0.1), 0.1);
  // The encoder itself refuses to send invalid numbers.
  Proposal bad = proposal(2, 0, 0.0);
  bad.xdot(3) = nan;
  EXPECT_EQ(b.packProposal(bad), Status::NonFiniteInput);
  EXPECT_EQ(b.proposalSize(), 0);
  EXPECT_EQ(b.packScale(0, nan), Status::NonFiniteInput);
  EXPECT_EQ(b.packScale(0, -0.1), Status::InvalidArgument);
  EXPECT_EQ(b.packScale(0, 1.5), Status::InvalidArgument);
  EXPECT_EQ(b.packScale(0, 0.0), Status::Ok);
  EXPECT_EQ(b.packScale(-1, 0.5), Status::InvalidArgument);
}

TEST(CoopMessages, GatherOrdersByIdAndHoldsLastPacket) {
  const PolicyKind p = PolicyKind::Mean;
  Exchange a1(cfg(1, {5, 3}, p)), a3(cfg(3, {1, 5}, p)), a5(cfg(5, {1, 3}, p));
  auto deliver = [](Exchange& from, Exchange& to, int seq) {
    EXPECT_EQ(from.packProposal(proposal(from.config().self_id, seq, from.config().self_id + seq)),
              Status::Ok);
    return to.receive(to.twistChannel().c_str(), from.proposalBytes(), from.proposalSize());
  };
  EXPECT_EQ(deliver(a1, a3, 0), Verdict::Accepted);
  EXPECT_EQ(deliver(a5, a3, 0), Verdict::Accepted);
  Proposal out[kMaxAgents];
  int self = -1;
  ASSERT_EQ(a3.gather(0, proposal(3, 0, 3.0), out, &self), 3);
  EXPECT_EQ(out[0].agent_id, 1);
  EXPECT_EQ(out[1].agent_id, 3);
  EXPECT_EQ(out[2].agent_id, 5);
  EXPECT_EQ(self, 1);
  EXPECT_EQ(a3.counters().held, 0u);
  EXPECT_EQ(a3.freshProposals(0), 2);
  // Cycle 1: agent 5's packet is lost -> its cycle-0 payload is held and counted.
  EXPECT_EQ(deliver(a1, a3, 1), Verdict::Accepted);
  EXPECT_EQ(a3.freshProposals(1), 1);
  ASSERT_EQ(a3.gather(1, proposal(3, 1, 4.0), out, &self), 3);
  EXPECT_EQ(out[2].seq, 0);
  EXPECT_DOUBLE_EQ(out[2].xdot(0), 5.0);
  EXPECT_EQ(a3.counters().held, 1u);
}

TEST(CoopMessages, HistoryGivesEveryAgentThePayloadOfTheRequestedSlot) {
  // Lockstep with one cycle of agreement delay: the partner's proposal of slot k arrives before this
  // agent combines slot k - 1; gather(k - 1) must still pick the partner's payload of slot k - 1.
  const PolicyKind p = PolicyKind::Weighted;
  Exchange a(cfg(1, {2}, p)), b(cfg(2, {1}, p));
  Proposal out[kMaxAgents];
  int self = -1;
  for (int seq = 0; seq < 3; ++seq) {
    ASSERT_EQ(b.packProposal(proposal(2, seq, 10.0 * seq)), Status::Ok);
    ASSERT_EQ(a.receive(a.twistChannel().c_str(), b.proposalBytes(), b.proposalSize()), Verdict::Accepted);
    ASSERT_EQ(b.packScale(seq, 0.1 * (seq + 1)), Status::Ok);
    ASSERT_EQ(a.receive(a.scaleChannel().c_str(), b.scaleBytes(), b.scaleSize()), Verdict::Accepted);
  }
  for (int seq = 0; seq < 3; ++seq) {
    ASSERT_EQ(a.gather(seq, proposal(1, seq, 0.0), out, &self), 2);
    EXPECT_EQ(out[1].seq, seq);
    EXPECT_DOUBLE_EQ(out[1].xdot(0), 10.0 * seq);
    EXPECT_DOUBLE_EQ(a.commonScale(seq, 1.0), 0.1 * (seq + 1));
    EXPECT_EQ(a.freshProposals(seq), 1);
  }
  EXPECT_EQ(a.counters().held, 0u);
  EXPECT_EQ(a.counters().scale_held, 0u);
  EXPECT_EQ(a.newestProposalSeq(0), 2);
  // Slot 4 missing (lost): its newest older one, slot 2, is held and counted; so is the scale.
  ASSERT_EQ(a.gather(4, proposal(1, 4, 0.0), out, &self), 2);
  EXPECT_EQ(out[1].seq, 2);
  EXPECT_DOUBLE_EQ(a.commonScale(4, 1.0), 0.3);
  EXPECT_EQ(a.counters().held, 1u);
  EXPECT_EQ(a.counters().scale_held, 1u);
  EXPECT_EQ(a.freshProposals(4), 0);
  // Older than anything kept (the ring holds kExchangeHistory): the oldest kept one, held.
  for (int seq = 3; seq < 3 + kExchangeHistory; ++seq) {
    ASSERT_EQ(b.packProposal(proposal(2, seq, 10.0 * seq)), Status::Ok);
    ASSERT_EQ(a.receive(a.twistChannel().c_str(), b.proposalBytes(), b.proposalSize()), Verdict::Accepted);
  }
  ASSERT_EQ(a.gather(0, proposal(1, 0, 0.0), out, &self), 2);
  EXPECT_EQ(out[1].seq, 3);
  EXPECT_EQ(a.counters().held, 2u);
  // Validation still works on the ring: a replay of an old slot is out of order.
  ASSERT_EQ(b.packProposal(proposal(2, 5, 0.0)), Status::Ok);
  EXPECT_EQ(a.receive(a.twistChannel().c_str(), b.proposalBytes(), b.proposalSize()), Verdict::OutOfOrder);
}

TEST(CoopMessages, PositionMessagesRoundTripAndRejection) {
  EXPECT_EQ(positionEncodedSize(), 8 + 2 + 4 + 8 + 3 * 8);
  EXPECT_EQ(positionEncodedSize(), 46);
  Exchange a(cfg(1, {2, 3}, PolicyKind::Mean)), b(cfg(2, {1, 3}, PolicyKind::Mean));
  EXPECT_EQ(a.positionChannel(), "COOP_BAR_POS");
  const Vector3 p0(1.5, -2.25, 3.0);
  ASSERT_EQ(b.packPosition(7, 0.07, p0), Status::Ok);
  ASSERT_EQ(b.positionSize(), 46);
  uvms_msgs::coop_position_t m;
  ASSERT_EQ(m.decode(b.positionBytes(), 0, 46), 46);
  EXPECT_EQ(m.agent_id, 2);
  EXPECT_EQ(m.seq, 7);
  EXPECT_EQ(m.t, 0.07);
  EXPECT_EQ(m.position[1], -2.25);
  PartnerPosition pp;
  EXPECT_FALSE(a.partnerPosition(0, 100, pp));  // nothing yet
  ASSERT_EQ(a.receive(a.positionChannel().c_str(), b.positionBytes(), 46), Verdict::Accepted);
  EXPECT_EQ(a.counters().positions_accepted, 1u);
  EXPECT_FALSE(a.partnerPosition(0, 7, pp));  // measured in slot 7: usable from slot 8 on
  ASSERT_TRUE(a.partnerPosition(0, 8, pp));
  EXPECT_EQ(pp.agent_id, 2);
  EXPECT_EQ(pp.seq, 7);
  EXPECT_EQ(pp.position, p0);
  EXPECT_FALSE(a.partnerPosition(1, 8, pp));  // partner 3: never heard from
  // Duplicate, out of order, foreign, truncated, wrong type, non-finite, out of range.
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), b.positionBytes(), 46), Verdict::Duplicate);
  ASSERT_EQ(b.packPosition(6, 0.06, p0), Status::Ok);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), b.positionBytes(), 46), Verdict::OutOfOrder);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), b.positionBytes(), 40), Verdict::Truncated);
  ASSERT_EQ(b.packScale(8, 0.5), Status::Ok);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), b.scaleBytes(), b.scaleSize()), Verdict::Malformed);
  std::vector<uint8_t> buf(46);
  m.agent_id = 9;
  m.seq = 20;
  m.encode(buf.data(), 0, 46);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), buf.data(), 46), Verdict::ForeignAgent);
  m.agent_id = 2;
  m.position[0] = std::numeric_limits<double>::quiet_NaN();
  m.encode(buf.data(), 0, 46);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), buf.data(), 46), Verdict::NonFinite);
  m.position[0] = 2.0 * kMaxPositionNorm;
  m.encode(buf.data(), 0, 46);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), buf.data(), 46), Verdict::InvalidValue);
  m.position[0] = 0.0;
  m.t = std::numeric_limits<double>::infinity();
  m.encode(buf.data(), 0, 46);
  EXPECT_EQ(a.receive(a.positionChannel().c_str(), buf.data(), 46), Verdict::NonFinite);
  EXPECT_EQ(a.receive("COOP_CRATE_POS", b.positionBytes(), 46), Verdict::UnknownChannel);
  // Nothing invalid reached the store.
  ASSERT_TRUE(a.partnerPosition(0, 100, pp));
  EXPECT_EQ(pp.position, p0);
  EXPECT_EQ(a.counters().positions_accepted, 1u);
  // The encoder refuses invalid positions.
  EXPECT_EQ(b.packPosition(9, 0.09, Vector3(std::nan(""), 0, 0)), Status::NonFiniteInput);
  EXPECT_EQ(b.packPosition(9, 0.09, Vector3(2.0 * kMaxPositionNorm, 0, 0)), Status::InvalidArgument);
  EXPECT_EQ(b.packPosition(-1, 0.09, p0), Status::InvalidArgument);
}

TEST(CoopMessages, ConfigurationErrorsThrow) {
  EXPECT_THROW(Exchange(cfg(1, {}, PolicyKind::Mean)), std::invalid_argument);
  EXPECT_THROW(Exchange(cfg(1, {1}, PolicyKind::Mean)), std::invalid_argument);
  EXPECT_THROW(Exchange(cfg(1, {2, 2}, PolicyKind::Mean)), std::invalid_argument);
  EXPECT_THROW(Exchange(cfg(1, {2}, PolicyKind::Mean, "bad name")), std::invalid_argument);
  EXPECT_THROW(Exchange(cfg(1, {2}, PolicyKind::Mean, "")), std::invalid_argument);
  EXPECT_THROW(Exchange(cfg(-1, {2}, PolicyKind::Mean)), std::invalid_argument);
  EXPECT_THROW(Exchange(cfg(1, {2, 3, 4, 5, 6, 7, 8, 9}, PolicyKind::Mean)), std::invalid_argument);
  EXPECT_THROW(parsePolicy("median"), std::invalid_argument);
  EXPECT_EQ(parsePolicy("projected"), PolicyKind::Projected);
}

TEST(CoopMessages, ExchangePathIsAllocationFree) {
  for (PolicyKind p : kAll) {
    Exchange a(cfg(1, {2, 3}, p)), b(cfg(2, {1, 3}, p));
    const Proposal pa = proposal(1, 0, 0.1), pb = proposal(2, 0, 0.2);
    Proposal out[kMaxAgents];
    int self = -1;
    std::vector<uint8_t> junk(40, 0xAB);
    uvms::testing::AllocationCounter counter;
    for (int seq = 0; seq < 50; ++seq) {
      Proposal q = pa;
      q.seq = seq;
      a.packProposal(q);
      a.packScale(seq, 0.8);
      b.receive(b.twistChannel().c_str(), a.proposalBytes(), a.proposalSize());
      b.receive(b.twistChannel().c_str(), a.proposalBytes(), a.proposalSize());  // duplicate
      b.receive(b.twistChannel().c_str(), junk.data(), static_cast<int>(junk.size()));
      b.receive(b.scaleChannel().c_str(), a.scaleBytes(), a.scaleSize());
      Proposal own = pb;
      own.seq = seq;
      b.gather(seq, own, out, &self);
      b.commonScale(seq, 1.0);
    }
    EXPECT_EQ(counter.count(), 0u);
    EXPECT_EQ(b.counters().accepted, 100u);
  }
}

// Two compact exchanges over a lossy link: agent 1 sends to agent 2, which expects a transmission every
// `interval` slots (0: unknown), predicts missed ones by its own trend or not, and combines with its own
// proposal 0.
struct CompactPair {
  static ExchangeConfig config(int self, int partner, int32_t interval, bool ownTrend) {
    ExchangeConfig c = cfg(self, {partner}, PolicyKind::Mean);
    c.compact = true;
    c.keys = {{1, crypto::KeyBytes(32, 1)}, {2, crypto::KeyBytes(32, 2)}};
    c.max_age_slots = 2000;
    c.transmit_interval_slots = interval;
    c.own_trend = ownTrend;
    return c;
  }
  explicit CompactPair(int32_t interval, bool ownTrend = false)
      : a(config(1, 2, 200, false)), b(config(2, 1, interval, ownTrend)) {}
  // A packet of agent 1 of `slot`, heard by agent 2: its proposal vx along x, or (withProposal false)
  // a position instead.
  void send(int32_t slot, bool withProposal, double vx) {
    CompactPacket pk;
    pk.slot = slot;
    pk.has_proposal = withProposal;
    pk.xdot = Vector6::Zero();
    pk.xdot(0) = vx;
    pk.scale = 1.0;
    pk.has_position = !withProposal;
    ASSERT_EQ(a.packPacket(pk), Status::Ok);
    b.setExpectedSlot(slot);
    ASSERT_EQ(b.receive(a.packetChannel().c_str(), a.packetBytes(), a.packetSize()), Verdict::Accepted);
  }
  // The x velocity of agent 1's proposal as agent 2 combines it for slot seq.
  double combinedX(int32_t seq, const OwnProposalTrend* trend = nullptr) {
    Proposal out[kMaxAgents];
    int self = -1;
    b.setExpectedSlot(seq);
    EXPECT_EQ(b.gather(seq, proposal(2, seq, 0.0), out, &self, trend), 2);
    return out[0].xdot(0);
  }
  Exchange a, b;
};

// Delayed exchange over a lossy link: a partner's transmission that the combination needs and that was
// not heard is extrapolated along the slope of the partner's newest two proposals (at most
// extrapolate_intervals intervals), a heard packet without a proposal (the sender held its previous one)
// and a transmission not yet due are not, and without transmit_interval_slots nothing is.
TEST(CoopMessages, MissedTransmissionIsExtrapolatedHeardOnesAreNot) {
  for (int32_t interval : {200, 0}) {
    CompactPair p(interval);
    const Exchange& b = p.b;
    const double step = 1.0 / 4095.0;  // the compact linear field's resolution (+-1 m/s, 12 bits)
    p.send(0, true, 0.4);
    p.send(200, true, 0.2);
    EXPECT_NEAR(p.combinedX(399), 0.2, step);  // the next transmission (slot 400) is not due yet
    const double extrapolated = interval > 0 ? 0.0 : 0.2;
    EXPECT_NEAR(p.combinedX(450), extrapolated, step);  // slot 400 missed: one interval along the slope
    EXPECT_NEAR(p.combinedX(1000), interval > 0 ? -0.2 : 0.2, 3 * step);  // at most two intervals
    EXPECT_EQ(b.counters().extrapolated, interval > 0 ? 2u : 0u);
    p.send(600, false, 0.0);  // a packet without a proposal: the sender held 0.2, and so does b
    EXPECT_NEAR(p.combinedX(700), 0.2, step);
    p.send(800, true, 0.5);  // heard again: exactly what was sent
    EXPECT_NEAR(p.combinedX(900), 0.5, step);
    EXPECT_EQ(b.counters().extrapolated, interval > 0 ? 2u : 0u);
    // A rising proposal is carried on at most at its newest size (never faster than the partner was).
    p.send(1000, true, 0.7);
    EXPECT_NEAR(p.combinedX(1250), 0.7, step);  // 0.9 along the slope
    EXPECT_EQ(b.counters().extrapolated, interval > 0 ? 3u : 0u);
  }
}

// With the receiver's own trend (ExchangeConfig::own_trend, OwnProposalTrend), a missed transmission is
// the partner's newest proposal moved by the receiver's own change since, and so is a packet without a
// proposal (its sender combined its current one); where the trend does not know the slots, the partner's
// slope is used. Without own_trend (the same packets to a second receiver) the slope and the hold.
TEST(CoopMessages, MissedTransmissionFollowsTheReceiversOwnTrend) {
  struct Trend final : OwnProposalTrend {
    int32_t oldest = 0;  // slots before it are not known
    bool change(int32_t from, int32_t to, Vector6& d) const noexcept override {
      if (from < oldest || to < oldest) return false;
      d = Vector6::Zero();
      d(0) = -1e-3 * static_cast<double>(to - from);  // the own proposal falls by 0.1 per 100 slots
      return true;
    }
  } trend;
  CompactPair p(200, true), q(200, false);
  auto send = [&](int32_t slot, bool withProposal, double vx) {
    p.send(slot, withProposal, vx);
    q.send(slot, withProposal, vx);
  };
  const double step = 1.0 / 4095.0;
  send(0, true, 0.8);
  send(200, true, 0.5);
  EXPECT_NEAR(p.combinedX(399, &trend), 0.5, step);        // slot 400 not due: exactly what was heard
  EXPECT_NEAR(p.combinedX(450, &trend), 0.5 - 0.2, step);  // 400 missed: 0.5 + own change 200 -> 400
  EXPECT_NEAR(p.combinedX(650, &trend), 0.5 - 0.4, step);  // 600 missed as well
  EXPECT_NEAR(q.combinedX(450, &trend), 0.2, 3 * step);    // without own_trend: along the slope (-0.3)
  send(600, false, 0.0);                                   // heard, but without a proposal
  EXPECT_NEAR(p.combinedX(700, &trend), 0.5 - 0.4, step);  // predicted as if missed
  EXPECT_NEAR(q.combinedX(700, &trend), 0.5, step);        // without own_trend the sender held
  trend.oldest = 300;                                      // the own change since 200 is not known
  EXPECT_NEAR(p.combinedX(450, &trend), 0.2, 3 * step);    // the slope
  // Not the held one at 700 without own_trend.
  EXPECT_EQ(p.b.counters().extrapolated + q.b.counters().extrapolated, 5u);
}
