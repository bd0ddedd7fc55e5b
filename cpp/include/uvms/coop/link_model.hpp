// INTERIM (branch coord only; replaced by the link model of branch link at merge).
#pragma once
#include <cmath>
#include <cstdint>

namespace uvms::coop {
struct ExchangeSchedule {
  double cycle_s = 0.01;
  double period_s = 0.0;
  bool tdma = false;
  int index = 0, count = 1;
  bool due(int32_t slot) const noexcept {
    if (period_s <= 0.0) return true;
    const auto every = static_cast<int64_t>(std::llround(period_s / cycle_s));
    if (every <= 1) return true;
    const int64_t phase = tdma ? (every / count) * index : 0;
    return (slot - phase) % every == 0;
  }
};
}  // namespace uvms::coop
