#include "uvms/daemon/link_budget.hpp"

#include "uvms/daemon/auth.hpp"

namespace uvms::daemon {

int lcmExchangeBytes(coop::PolicyKind p, int tag_bytes) noexcept {
  if (tag_bytes < kMinTagBytes || tag_bytes > kMaxTagBytes) return -1;
  return coop::encodedSize(p) + coop::scaleEncodedSize() + 2 * int(trailerBytes(tag_bytes));
}

int compactExchangeBytes(const coop::CompactLayout& l, coop::PolicyKind p) noexcept {
  return coop::compactSize(l, p, true, false, false);
}

double airTimeSeconds(int bytes, double bit_per_s) noexcept {
  return 8.0 * bytes / bit_per_s;
}

std::vector<LinkBudgetRow> linkBudget(const coop::CompactLayout& l, int lcm_tag_bytes) {
  std::vector<LinkBudgetRow> rows;
  for (const char* enc : {"lcm", "compact"})
    for (coop::PolicyKind p :
         {coop::PolicyKind::Mean, coop::PolicyKind::Weighted, coop::PolicyKind::Projected}) {
      LinkBudgetRow r;
      r.encoding = enc;
      r.policy = p;
      const bool lcm = r.encoding == "lcm";
      r.tag_bytes = lcm ? lcm_tag_bytes : l.tag_bytes;
      r.bytes = lcm ? lcmExchangeBytes(p, lcm_tag_bytes) : compactExchangeBytes(l, p);
      for (std::size_t i = 0; i < kModemBitRates.size(); ++i)
        r.air_s[i] = airTimeSeconds(r.bytes, kModemBitRates[i]);
      rows.push_back(r);
    }
  return rows;
}

}  // namespace uvms::daemon
