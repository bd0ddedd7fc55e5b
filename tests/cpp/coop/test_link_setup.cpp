// The link set-up that the simulator, uvmsd and uvms-linkd share (uvms/coop/link_setup.hpp): the
// exchange timing of every profile, worked by hand from the profile's numbers, and the overrides.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <string>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/link_setup.hpp"

using namespace uvms::coop;

namespace {
ExchangeTiming timing(const std::string& profile, int transport, double dt = 0.01) {
  return exchangeTiming(linkProfile(profile), 2, dt, PolicyKind::Weighted, true, 1.0, 0.5, 4.0, transport,
                        "test: ");
}
}  // namespace

TEST(LinkSetup, IdealIsTheSynchronousExchangeOfThePaper) {
  const ExchangeTiming x = timing("ideal", 0);
  EXPECT_FALSE(x.delayed);
  EXPECT_EQ(x.agreement_delay, 0);
  EXPECT_EQ(x.stale_gain, 1.0);
  EXPECT_DOUBLE_EQ(x.exchange_timeout, 0.5);  // max(0.5, 4 x 0.01)
  // Between processes a message of cycle k is first usable in cycle k + 1.
  EXPECT_EQ(timing("ideal", 1).agreement_delay, 1);
}

TEST(LinkSetup, TetherEveryCycleAfterItsDelay) {
  // 47-byte full packet at 1 Mbit/s: 0.376 ms of air; 10 ms latency: ceil(1.0376) + 1 = 3 cycles.
  const ExchangeTiming x = timing("tether", 0);
  EXPECT_TRUE(x.delayed);
  EXPECT_EQ(x.max_packet_bytes, 1250);  // one 10 ms period at 1 Mbit/s
  EXPECT_EQ(x.agreement_delay, 3);
  EXPECT_DOUBLE_EQ(x.interval_s, 0.01);
  EXPECT_DOUBLE_EQ(x.stale_gain, 1.0);  // 1 s tolerance > 0.04 s
  EXPECT_EQ(timing("tether", 1).agreement_delay, 4);
}

TEST(LinkSetup, AcousticTdmaSlotCarriesWhatFitsBeforeTheNextSpeaker) {
  // 1 s slot, 0.5 s latency: 0.5 s x 460 bit/s = 28 bytes; 28 bytes = 0.487 s of air, + 0.5 s latency:
  // 99 cycles + the sending one = 100. Each agent speaks every 2 s; the oldest combined information is
  // 1 + 2 = 3 s old: gain 1 s / 3 s.
  const ExchangeTiming x = timing("acoustic", 0);
  EXPECT_TRUE(x.delayed);
  EXPECT_EQ(x.max_packet_bytes, 28);
  EXPECT_GE(x.max_packet_bytes, compactSize(CompactLayout(), PolicyKind::Weighted, true, false, false));
  EXPECT_EQ(x.agreement_delay, 100);
  EXPECT_DOUBLE_EQ(x.interval_s, 2.0);
  EXPECT_NEAR(x.stale_gain, 1.0 / 3.0, 1e-12);
  EXPECT_DOUBLE_EQ(x.exchange_timeout, 4.0 * 2.0 + 1.0);
  const ExchangeTiming d = timing("acoustic", 1, 0.02);  // the HIL daemons: 50 Hz, one transport cycle
  EXPECT_EQ(d.agreement_delay, 50 + 1 + 1);
}

TEST(LinkSetup, APacketThatDoesNotFitIsAClearError) {
  LinkParams p = linkProfile("acoustic");
  p.bitrate_bps = 64.0;  // 0.5 s x 8 bytes/s = 4 bytes per slot
  try {
    exchangeTiming(p, 2, 0.01, PolicyKind::Weighted, true, 1.0, 0.5, 4.0, 0, "scenario: ");
    FAIL() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("scenario: link: a proposal packet of 24 bytes does not fit"),
              std::string::npos)
        << e.what();
  }
}

TEST(LinkSetup, OverridesKeepBurstsValidAndGrowTdmaSlots) {
  LinkOverrides o;
  o.loss = 0.6;
  const LinkParams lossy = applyOverrides(linkProfile("acoustic"), o, PolicyKind::Weighted, "");
  EXPECT_DOUBLE_EQ(lossy.loss, 0.6);
  EXPECT_DOUBLE_EQ(lossy.burst, 1.0 / 0.4);  // the profile's 2 is below the floor 1 / (1 - loss)
  EXPECT_DOUBLE_EQ(lossy.rate_hz, 1.0);      // the slot still carries a packet
  LinkOverrides late;
  late.latency_s = 1.0;
  const LinkParams slow = applyOverrides(linkProfile("acoustic"), late, PolicyKind::Weighted, "");
  const int proposal = compactSize(CompactLayout(), PolicyKind::Weighted, true, false, false);
  EXPECT_LT(slow.rate_hz, 1.0);
  EXPECT_GE(1.0 / slow.rate_hz, airTime(slow, proposal) + slow.latency_s);
  EXPECT_NO_THROW(exchangeTiming(slow, 2, 0.01, PolicyKind::Weighted, true, 1.0, 0.5, 4.0, 0, ""));
  LinkOverrides none;
  const LinkParams same = applyOverrides(linkProfile("acoustic"), none, PolicyKind::Weighted, "");
  EXPECT_DOUBLE_EQ(same.rate_hz, 1.0);
  EXPECT_DOUBLE_EQ(same.latency_s, 0.5);
  LinkOverrides bad;
  bad.loss = 1.0;
  EXPECT_THROW(applyOverrides(linkProfile("tether"), bad, PolicyKind::Weighted, "x: "),
               std::invalid_argument);
}
