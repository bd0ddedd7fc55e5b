// Bytes and air time per slot of the two exchange encodings (uvms/daemon/link_budget.hpp).
#include <gtest/gtest.h>

#include "uvms/daemon/auth.hpp"
#include "uvms/daemon/link_budget.hpp"

using namespace uvms;
using namespace uvms::daemon;

TEST(LinkBudget, LcmIsProposalPlusScaleEachWithTheTrailer) {
  // 62 / 70 / 238 + 22, each message + sender id (4) + sequence (8) + tag + tag length (1).
  EXPECT_EQ(lcmExchangeBytes(coop::PolicyKind::Mean, 16), 62 + 22 + 2 * 29);
  EXPECT_EQ(lcmExchangeBytes(coop::PolicyKind::Weighted, 16), 70 + 22 + 2 * 29);
  EXPECT_EQ(lcmExchangeBytes(coop::PolicyKind::Projected, 8), 238 + 22 + 2 * 21);
  EXPECT_EQ(lcmExchangeBytes(coop::PolicyKind::Mean, 4), -1);  // below kMinTagBytes of the LCM trailer
}

TEST(LinkBudget, TableRowsAndAirTimes) {
  const coop::CompactLayout l;
  const auto rows = linkBudget(l, kDefaultTagBytes);
  ASSERT_EQ(rows.size(), 6u);
  EXPECT_EQ(rows[0].encoding, "lcm");
  EXPECT_EQ(rows[0].bytes, 142);
  EXPECT_DOUBLE_EQ(rows[0].air_s[0], 142 * 8 / 64.0);
  EXPECT_EQ(rows[3].encoding, "compact");
  EXPECT_EQ(rows[3].policy, coop::PolicyKind::Mean);
  EXPECT_EQ(rows[3].tag_bytes, 4);
  EXPECT_EQ(rows[3].bytes, coop::compactSize(l, coop::PolicyKind::Mean, true, false, false));
  EXPECT_EQ(rows[5].bytes, 56);
  EXPECT_DOUBLE_EQ(rows[5].air_s[2], 56 * 8 / 5400.0);
  for (int i = 0; i < 3; ++i) EXPECT_LT(rows[std::size_t(3 + i)].bytes * 2, rows[std::size_t(i)].bytes);
}
