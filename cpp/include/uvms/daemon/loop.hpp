// Fixed-rate control loop on absolute deadlines: deadline k = t0 + k * period on the injected clock.
// An overrun (a cycle ending after the next deadline) is counted as a deadline miss; the schedule grid
// is kept (no drift): the next cycle runs at the first grid deadline still in the future, and the
// periods jumped over are counted as skipped. Statistics (cycle time, wake-up latency percentiles) are
// accumulated without allocation and can be read any time from the loop's thread.
#pragma once
#include <array>
#include <cmath>
#include <cstdint>

#include "uvms/daemon/clock.hpp"

namespace uvms::daemon {

// Fixed-bin latency histogram: 1 us bins up to 20 ms, then one overflow bin. No allocation.
class LatencyHistogram {
 public:
  static constexpr int kBins = 20000;
  static constexpr double kBinWidth = 1e-6;
  void add(double seconds) noexcept;
  void reset() noexcept;
  // Upper edge of the bin holding quantile p in [0, 1]; max() for the overflow bin; 0 when empty.
  double quantile(double p) const noexcept;
  double max() const noexcept { return max_; }
  std::uint64_t count() const noexcept { return count_; }

 private:
  std::array<std::uint32_t, kBins + 1> bins_{};
  std::uint64_t count_ = 0;
  double max_ = 0.0;
};

struct LoopStats {
  std::int64_t cycles = 0;           // cycles run
  std::int64_t deadline_misses = 0;  // cycles that ended after the following deadline
  std::int64_t skipped = 0;          // grid periods jumped over after overruns
  double cycle_time_last = 0.0;      // compute time of the last cycle [s]
  double cycle_time_sum = 0.0;
  double cycle_time_max = 0.0;
  LatencyHistogram wakeup;  // wake-up time - deadline (not recorded on external clocks)
  double cycleTimeMean() const noexcept { return cycles > 0 ? cycle_time_sum / double(cycles) : 0.0; }
};

class FixedRateLoop {
 public:
  // period > 0 [s]; the first deadline is the clock's now() at the first step(), or with onGrid the
  // first multiple of the period from then on (daemons on a shared clock then run their cycles at the
  // same instants, k * period).
  FixedRateLoop(Clock& clock, double period, bool onGrid = false) noexcept
      : clock_(clock), period_(period), on_grid_(onGrid) {}

  // Waits for the next deadline, runs body(t_deadline, k) and accounts. Returns false (without
  // running the body) when the clock was stopped.
  template <class Body>
  bool step(Body&& body) noexcept {
    if (!started_) {
      t0_ = clock_.now();
      if (on_grid_) t0_ = std::ceil(t0_ / period_ - 1e-9) * period_;
      started_ = true;
    }
    const double deadline = t0_ + double(k_) * period_;
    if (!clock_.sleepUntil(deadline)) return false;
    const double wake = clock_.now();
    if (!clock_.external()) stats_.wakeup.add(wake - deadline);
    body(deadline, k_);
    const double end = clock_.now();
    account(wake, end);
    return true;
  }

  const LoopStats& stats() const noexcept { return stats_; }
  void resetStats() noexcept { stats_ = LoopStats{}; }
  double period() const noexcept { return period_; }
  double nextDeadline() const noexcept { return t0_ + double(k_) * period_; }
  std::int64_t index() const noexcept { return k_; }

 private:
  void account(double wake, double end) noexcept;

  Clock& clock_;
  double period_;
  bool on_grid_ = false;
  double t0_ = 0.0;
  bool started_ = false;
  std::int64_t k_ = 0;
  LoopStats stats_;
};

// Real-time set-up of the calling thread / process. Each step is tried; failures are reported in
// `warning` (never thrown): unprivileged runs keep working with normal scheduling.
struct RealtimeRequest {
  bool sched_fifo = true;
  int priority = 80;  // 1..99
  bool lock_memory = true;
  int cpu = -1;  // pin to this CPU (-1: no pinning)
};
struct RealtimeResult {
  bool sched_fifo = false;
  bool memory_locked = false;
  bool pinned = false;
  char warning[256] = {0};  // empty when everything requested was obtained
};
RealtimeResult applyRealtime(const RealtimeRequest& request) noexcept;

}  // namespace uvms::daemon
