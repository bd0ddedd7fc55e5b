// Bytes and air time of one agent's cooperative exchange per slot on each encoding (README "Security
// model"; platform notes: acoustic modems at 64 .. 5400 bit/s): the LCM messages with the
// authentication trailer (the policy's proposal message and the scale message, messages.hpp and
// auth.hpp) against one compact packet (uvms/coop/compact.hpp) carrying the same. Air time is bytes * 8
// / bit rate, the payload alone (a modem adds its own preamble and framing to either).
#pragma once
#include <array>
#include <string>
#include <vector>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/messages.hpp"

namespace uvms::daemon {

inline constexpr std::array<double, 3> kModemBitRates{64.0, 460.0, 5400.0};

// encodedSize(p) + scaleEncodedSize() + 2 trailers of tag_bytes (auth.hpp); -1 for a tag length outside
// [kMinTagBytes, kMaxTagBytes].
int lcmExchangeBytes(coop::PolicyKind p, int tag_bytes) noexcept;
// compactSize of a packet with the proposal only.
int compactExchangeBytes(const coop::CompactLayout& l, coop::PolicyKind p) noexcept;
double airTimeSeconds(int bytes, double bit_per_s) noexcept;

struct LinkBudgetRow {
  std::string encoding;  // "lcm" or "compact"
  coop::PolicyKind policy = coop::PolicyKind::Mean;
  int tag_bytes = 0;
  int bytes = 0;
  std::array<double, kModemBitRates.size()> air_s{};  // at kModemBitRates
};
// Rows lcm (tag lcm_tag_bytes) and compact (the layout's tag) for mean, weighted and projected.
std::vector<LinkBudgetRow> linkBudget(const coop::CompactLayout& l, int lcm_tag_bytes);

}  // namespace uvms::daemon
