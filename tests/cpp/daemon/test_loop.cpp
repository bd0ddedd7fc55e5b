#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <ctime>
#include <thread>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/daemon/clock.hpp"
#include "uvms/daemon/loop.hpp"
#include "uvms/daemon/spsc_queue.hpp"

using namespace uvms::daemon;

TEST(SpscQueue, FifoFullAndEmpty) {
  SpscQueue<int, 4> q;
  int v = 0;
  EXPECT_FALSE(q.pop(v));
  for (int i = 0; i < 4; ++i) EXPECT_TRUE(q.push(i));
  EXPECT_FALSE(q.push(99)) << "a full queue refuses, never overwrites";
  for (int i = 0; i < 4; ++i) {
    ASSERT_TRUE(q.pop(v));
    EXPECT_EQ(v, i);
  }
  EXPECT_FALSE(q.pop(v));
  for (int i = 10; i < 13; ++i) q.push(i);
  ASSERT_TRUE(q.popLatest(v));
  EXPECT_EQ(v, 12);
  EXPECT_FALSE(q.pop(v));
}

TEST(SpscQueue, TwoThreadsKeepOrderAndLoseNothing) {
  struct Item {
    std::uint64_t seq;
    double payload[5];
  };
  static SpscQueue<Item, 64> q;
  constexpr std::uint64_t N = 200000;
  std::thread producer([] {
    for (std::uint64_t i = 0; i < N;) {
      Item it{i, {double(i), 0, 0, 0, double(i) * 2}};
      if (q.push(it)) ++i;
    }
  });
  std::uint64_t expect = 0;
  bool ordered = true;
  while (expect < N) {
    Item it;
    if (q.pop(it)) {
      ordered = ordered && it.seq == expect && it.payload[4] == double(expect) * 2;
      ++expect;
    }
  }
  producer.join();
  EXPECT_TRUE(ordered);
  EXPECT_EQ(expect, N);
}

TEST(SpscQueue, PushPopDoNotAllocate) {
  static SpscQueue<std::array<double, 64>, 16> q;
  std::array<double, 64> v{};
  uvms::testing::AllocationCounter c;
  for (int i = 0; i < 100; ++i) {
    q.push(v);
    q.pop(v);
  }
  EXPECT_EQ(c.count(), 0u);
}

TEST(LatencyHistogram, Quantiles) {
  static LatencyHistogram h;
  h.reset();
  EXPECT_EQ(h.quantile(0.5), 0.0);
  for (int i = 1; i <= 100; ++i) h.add(i * 1e-6);  // 1..100 us
  EXPECT_NEAR(h.quantile(0.5), 50e-6, 1.01e-6);
  EXPECT_NEAR(h.quantile(0.99), 99e-6, 1.01e-6);
  EXPECT_DOUBLE_EQ(h.max(), 100e-6);
  h.add(1.0);  // overflow bin
  EXPECT_DOUBLE_EQ(h.quantile(1.0), 1.0);
  h.add(-5e-6);  // early wake-up counts as zero
  EXPECT_EQ(h.count(), 102u);
}

TEST(FixedRateLoop, DeadlinesOnAbsoluteGrid) {
  ManualClock clock;
  clock.set(2.0);
  FixedRateLoop loop(clock, 0.01);
  std::vector<double> ts;
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(loop.step([&](double t, std::int64_t) {
      ts.push_back(t);
      clock.advance(0.003);  // the cycle takes 3 ms of a 10 ms period
    }));
  }
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(ts[std::size_t(i)], 2.0 + 0.01 * i, 1e-12);
  EXPECT_EQ(loop.stats().cycles, 5);
  EXPECT_EQ(loop.stats().deadline_misses, 0);
  EXPECT_NEAR(loop.stats().cycle_time_max, 0.003, 1e-12);
  EXPECT_NEAR(loop.stats().cycleTimeMean(), 0.003, 1e-12);
}

TEST(FixedRateLoop, OverrunIsCountedAndNextCycleStaysOnSchedule) {
  ManualClock clock;
  FixedRateLoop loop(clock, 0.01);
  std::vector<double> ts;
  for (int i = 0; i < 6; ++i) {
    loop.step([&](double t, std::int64_t k) {
      ts.push_back(t);
      clock.advance(k == 2 ? 0.025 : 0.001);  // cycle 2 (t = 0.02) overruns into the 0.04 slot
    });
  }
  EXPECT_EQ(loop.stats().deadline_misses, 1);
  EXPECT_EQ(loop.stats().skipped, 2) << "slots 0.03 and 0.04 are skipped";
  const double expect[] = {0.0, 0.01, 0.02, 0.05, 0.06, 0.07};
  for (int i = 0; i < 6; ++i) EXPECT_NEAR(ts[std::size_t(i)], expect[i], 1e-12) << i;
  // The grid is the original one: no drift after the overrun.
  EXPECT_NEAR(loop.nextDeadline(), 0.08, 1e-12);
}

TEST(FixedRateLoop, MonotonicClockSustainsOneKilohertz) {
  // Wall-clock behaviour is reported, not asserted tightly (a VM): 200 cycles at 1 kHz must take about
  // 0.2 s and stay on the grid (deadlines exactly k * period).
  MonotonicClock clock;
  FixedRateLoop loop(clock, 0.001);
  double first = -1, last = 0;
  const auto w0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 200; ++i)
    loop.step([&](double t, std::int64_t) {
      if (first < 0) first = t;
      last = t;
    });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - w0).count();
  EXPECT_GE(wall, 0.199 - 0.001 * double(loop.stats().skipped));
  EXPECT_LT(wall, 60.0);  // only a hang fails: a loaded machine may take much longer than 0.2 s
  EXPECT_NEAR(std::fmod(last - first + 1e-9, 0.001), 0.0, 1e-6);
  EXPECT_EQ(loop.stats().cycles, 200);
  EXPECT_GT(loop.stats().wakeup.count(), 0u);
  std::printf("1 kHz x 200: wake-up p50 %.1f us p99 %.1f us, misses %lld\n",
              loop.stats().wakeup.quantile(0.5) * 1e6, loop.stats().wakeup.quantile(0.99) * 1e6,
              (long long)loop.stats().deadline_misses);
}

TEST(LockstepClock, SleepsUntilTheSimulatorAdvances) {
  LockstepClock clock;
  std::atomic<int> woke{0};
  std::thread t([&] {
    EXPECT_TRUE(clock.sleepUntil(0.02));
    woke = 1;
    EXPECT_FALSE(clock.sleepUntil(1.0)) << "stop() wakes and returns false";
    woke = 2;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(woke.load(), 0);
  clock.advanceTo(0.01);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(woke.load(), 0) << "0.01 < 0.02: still asleep";
  EXPECT_FALSE(clock.advanceTo(0.005)) << "time never goes back";
  clock.advanceTo(0.02);
  // Generous deadline on the condition (a loaded machine may take long to schedule the thread).
  for (int i = 0; i < 30000 && woke.load() != 1; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  EXPECT_EQ(woke.load(), 1);
  clock.stop();
  t.join();
  EXPECT_EQ(woke.load(), 2);
  EXPECT_DOUBLE_EQ(clock.now(), 0.02);
  EXPECT_TRUE(clock.external());
}

TEST(Realtime, ReportsWhatItGot) {
  RealtimeRequest req;
  req.lock_memory = false;  // keep the test process unlocked
  req.priority = 10;
  const RealtimeResult r = applyRealtime(req);
  if (!r.sched_fifo) {
    EXPECT_NE(std::string(r.warning).find("SCHED_FIFO"), std::string::npos) << r.warning;
  } else {
    EXPECT_EQ(r.warning[0], '\0');
    sched_param sp{};
    sp.sched_priority = 0;
    pthread_setschedparam(pthread_self(), SCHED_OTHER, &sp);  // back to normal for the other tests
  }
}

TEST(FixedRateLoop, OnTheGridTheFirstDeadlineIsAMultipleOfThePeriod) {
  ManualClock clock;
  clock.set(12.3456);
  FixedRateLoop loop(clock, 0.01, true);
  double first = -1.0;
  ASSERT_TRUE(loop.step([&](double t, std::int64_t) { first = t; }));
  EXPECT_NEAR(first, 12.35, 1e-12);
  ASSERT_TRUE(loop.step([&](double t, std::int64_t) { first = t; }));
  EXPECT_NEAR(first, 12.36, 1e-12);
  ManualClock exact;
  exact.set(0.02);
  FixedRateLoop on(exact, 0.01, true);
  ASSERT_TRUE(on.step([&](double t, std::int64_t) { first = t; }));
  EXPECT_NEAR(first, 0.02, 1e-12);  // already on the grid: no period lost
}

TEST(UtcClock, CountsFromTodaysUtcMidnight) {
  UtcClock c;
  const double t = c.now();
  EXPECT_GE(t, 0.0);
  EXPECT_LT(t, 86400.0 + 1.0);
  EXPECT_EQ(c.originNs() % (86400LL * 1000000000LL), 0);
  const std::time_t wall = std::time(nullptr);
  EXPECT_NEAR(double(c.originNs()) * 1e-9 + t, double(wall), 2.0);  // the same clock as time()
  EXPECT_TRUE(c.sleepUntil(c.now() - 1.0));                         // a past deadline returns at once
}
