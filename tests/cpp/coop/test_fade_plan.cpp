// Fades announced ahead (fade_plan.hpp): a decision's factor at every slot, the way a partner that heard
// the decision in a packet reconstructs it, and the recognition of repeated, clamped and missed ones.
#include <gtest/gtest.h>

#include "uvms/coop/fade_plan.hpp"
#include "uvms/icat/bells.hpp"

using namespace uvms::coop;

namespace {
const FadeTiming kT{300, 100};  // lead 3 s, ramp 1 s at 100 Hz
}

TEST(FadePlan, StartsInTheHoldAndRampsOnlyAfterTheLead) {
  FadeHistory h;
  EXPECT_EQ(h.at(0, kT), 0.0);
  EXPECT_TRUE(h.settled(0, kT));
  h.decide(1000, true);
  EXPECT_FALSE(h.settled(1000, kT));
  EXPECT_EQ(h.at(999, kT), 0.0);   // before the decision: the previous one (the hold)
  EXPECT_EQ(h.at(1300, kT), 0.0);  // the lead: still where the previous ramp left it
  EXPECT_DOUBLE_EQ(h.at(1350, kT), uvms::icat::incBell(50.0, 0.0, 100.0));
  EXPECT_EQ(h.at(1400, kT), 1.0);
  EXPECT_TRUE(h.settled(1400, kT));
  h.decide(2000, false);
  EXPECT_EQ(h.at(2299, kT), 1.0);
  EXPECT_DOUBLE_EQ(h.at(2325, kT), 1.0 - uvms::icat::incBell(25.0, 0.0, 100.0));
  EXPECT_EQ(h.at(2400, kT), 0.0);
  EXPECT_EQ(h.at(1999, kT), 1.0);  // the previous decision still answers for the slots before
  // Continuous: no step anywhere along the two ramps.
  double worst = 0.0;
  for (int32_t k = 900; k < 2500; ++k) worst = std::max(worst, std::abs(h.at(k + 1, kT) - h.at(k, kT)));
  EXPECT_LT(worst, 0.02);
}

TEST(FadePlan, AHeardDecisionGivesThePartnerTheSenderFactorAtEverySlot) {
  FadeHistory own, heard;
  own.decide(500, true);
  // Packets of slots 520 and 720 (the first one lost) carry the decision with its age.
  heard.hear(720, 720 - 500, false, true);
  heard.hear(920, 920 - 500, false, true);  // the same decision again: nothing changes
  for (int32_t k = 0; k < 1200; ++k) ASSERT_EQ(heard.at(k, kT), own.at(k, kT)) << k;
  own.decide(3000, false);
  heard.hear(3100, 100, false, false);
  for (int32_t k = 0; k < 4000; ++k) ASSERT_EQ(heard.at(k, kT), own.at(k, kT)) << k;
}

TEST(FadePlan, ClampedAgesAndMissedDecisions) {
  FadeHistory h;
  h.hear(10000, 16383, true, false);  // holding since long ago: nothing new
  EXPECT_EQ(h.newest().decided, FadeDecision::kNever);
  h.hear(10200, 16383, true, true);  // cooperating since long ago (its decision was never heard)
  EXPECT_EQ(h.at(10200, kT), 1.0);
  EXPECT_TRUE(h.settled(10200, kT));
  h.hear(10400, 16383, true, true);  // repeated: the same
  EXPECT_EQ(h.newest().decided, FadeDecision::kNever);
  h.hear(20000, 50, false, true);  // the same goal at another slot: a fade out and back was missed
  EXPECT_EQ(h.newest().decided, 19950);
  h.hear(20200, 250, false, true);
  EXPECT_EQ(h.newest().decided, 19950);
}
