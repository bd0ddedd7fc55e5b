#include "uvms/daemon/loop.hpp"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

namespace uvms::daemon {

void LatencyHistogram::add(double seconds) noexcept {
  if (!(seconds >= 0.0)) seconds = 0.0;  // early wake-ups (and NaN) count as zero latency
  const double b = seconds / kBinWidth;
  const int bin = b >= double(kBins) ? kBins : int(b);
  ++bins_[std::size_t(bin)];
  ++count_;
  if (seconds > max_) max_ = seconds;
}

void LatencyHistogram::reset() noexcept {
  bins_.fill(0);
  count_ = 0;
  max_ = 0.0;
}

double LatencyHistogram::quantile(double p) const noexcept {
  if (count_ == 0) return 0.0;
  if (p < 0.0) p = 0.0;
  if (p > 1.0) p = 1.0;
  const double rank = std::ceil(p * double(count_));
  const std::uint64_t target = rank < 1.0 ? 1 : std::uint64_t(rank);
  std::uint64_t acc = 0;
  for (int i = 0; i < kBins; ++i) {
    acc += bins_[std::size_t(i)];
    if (acc >= target) {
      const double upper = double(i + 1) * kBinWidth;
      return upper < max_ ? upper : max_;
    }
  }
  return max_;
}

void FixedRateLoop::account(double wake, double end) noexcept {
  const double dt = end - wake;
  stats_.cycles += 1;
  stats_.cycle_time_last = dt;
  stats_.cycle_time_sum += dt;
  if (dt > stats_.cycle_time_max) stats_.cycle_time_max = dt;
  k_ += 1;
  const double next = t0_ + double(k_) * period_;
  if (end > next) {
    // Overrun: count it and realign on the grid (the first deadline strictly in the future).
    stats_.deadline_misses += 1;
    const std::int64_t first_future = std::int64_t(std::floor((end - t0_) / period_)) + 1;
    if (first_future > k_) {
      stats_.skipped += first_future - k_;
      k_ = first_future;
    }
  }
}

RealtimeResult applyRealtime(const RealtimeRequest& request) noexcept {
  RealtimeResult r;
  std::size_t used = 0;
  auto warn = [&](const char* what, int err) {
    if (used < sizeof(r.warning) - 1) {
      const int n = std::snprintf(r.warning + used, sizeof(r.warning) - used, "%s%s: %s", used ? "; " : "",
                                  what, std::strerror(err));
      if (n > 0) used += std::size_t(n);
      if (used >= sizeof(r.warning)) used = sizeof(r.warning) - 1;
    }
  };
  if (request.lock_memory) {
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) {
      r.memory_locked = true;
    } else {
      warn("mlockall failed (pages may fault in the control cycle)", errno);
    }
  }
  if (request.sched_fifo) {
    sched_param sp{};
    sp.sched_priority = request.priority;
    const int err = pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);
    if (err == 0) {
      r.sched_fifo = true;
    } else {
      warn("SCHED_FIFO refused (running with normal scheduling, deadlines may be missed)", err);
    }
  }
  if (request.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(request.cpu, &set);
    const int err = pthread_setaffinity_np(pthread_self(), sizeof(set), &set);
    if (err == 0) {
      r.pinned = true;
    } else {
      warn("CPU pinning failed", err);
    }
  }
  return r;
}

}  // namespace uvms::daemon
