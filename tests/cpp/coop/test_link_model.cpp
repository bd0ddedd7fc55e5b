// The link model (link_model.hpp): profiles, validation, air time, latency and jitter, FIFO, losses
// (independent and in bursts), determinism under a seed, the exchange schedule and the medium access
// discipline (TDMA slots, rate limit, half duplex), allocation-free transmit.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/coop/link_model.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

std::string validationError(const LinkParams& p) {
  try {
    validate(p, "W");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

// Runs `messages` transmissions of every agent, each in its own due cycles (one per window), and
// returns every copy's outcome in order: arrival time or -1 when lost.
std::vector<double> traffic(const LinkParams& p, int agents, int messages,
                            LinkModelCounters* counters = nullptr) {
  LinkModel m(p, agents);
  std::vector<double> out;
  Delivery d;
  std::vector<int> sent(static_cast<std::size_t>(agents), 0);
  for (int32_t k = 0; *std::min_element(sent.begin(), sent.end()) < messages; ++k)
    for (int i = 0; i < agents; ++i) {
      if (!m.schedule(i).due(k) || sent[static_cast<std::size_t>(i)] >= messages) continue;
      EXPECT_EQ(m.transmit(i, 8, m.schedule(i).slotStart(k), d), Status::Ok) << toString(d.verdict);
      ++sent[static_cast<std::size_t>(i)];
      for (int r = 0; r < d.count; ++r)
        out.push_back(d.lost[static_cast<std::size_t>(r)] ? -1.0 : d.arrival[static_cast<std::size_t>(r)]);
    }
  if (counters != nullptr) *counters = m.counters();
  return out;
}

}  // namespace

TEST(LinkModel, ProfilesKeepTheirNumbers) {
  const std::vector<std::string> names{"ideal", "tether", "optical", "acoustic", "acoustic-slow"};
  EXPECT_EQ(linkProfileNames(), names);
  for (const std::string& n : names) {
    EXPECT_EQ(linkProfile(n).profile, n);
    EXPECT_EQ(validationError(linkProfile(n)), "") << n;
    EXPECT_EQ(linkProfile(n).jitter_s, 0.0);
    EXPECT_EQ(linkProfile(n).seed, 1u);
  }
  const LinkParams ideal = linkProfile("ideal");
  EXPECT_EQ(ideal.rate_hz, 0.0);
  EXPECT_EQ(ideal.bitrate_bps, 0.0);
  EXPECT_EQ(ideal.latency_s, 0.0);
  EXPECT_EQ(ideal.loss, 0.0);
  EXPECT_FALSE(ideal.tdma);
  const LinkParams tether = linkProfile("tether");
  EXPECT_EQ(tether.rate_hz, 100.0);
  EXPECT_EQ(tether.latency_s, 0.01);
  EXPECT_EQ(tether.loss, 0.01);
  EXPECT_EQ(tether.bitrate_bps, 1e6);
  EXPECT_FALSE(tether.tdma);
  const LinkParams optical = linkProfile("optical");
  EXPECT_EQ(optical.rate_hz, 20.0);
  EXPECT_EQ(optical.latency_s, 0.05);
  EXPECT_EQ(optical.loss, 0.05);
  EXPECT_EQ(optical.bitrate_bps, 1e5);
  EXPECT_FALSE(optical.tdma);
  const LinkParams ac = linkProfile("acoustic");
  EXPECT_EQ(ac.rate_hz, 1.0);
  EXPECT_TRUE(ac.tdma);
  EXPECT_EQ(ac.latency_s, 0.5);
  EXPECT_EQ(ac.loss, 0.2);
  EXPECT_EQ(ac.burst, 2.0);
  EXPECT_EQ(ac.bitrate_bps, 460.0);
  const LinkParams slow = linkProfile("acoustic-slow");
  EXPECT_EQ(slow.bitrate_bps, 64.0);
  EXPECT_EQ(slow.latency_s, 0.5);
  EXPECT_EQ(slow.loss, 0.1);
  EXPECT_EQ(slow.burst, 1.0);
  EXPECT_TRUE(slow.tdma);
  EXPECT_EQ(slow.rate_hz, 0.25);
  EXPECT_DOUBLE_EQ(airTime(slow, 26), 3.25);  // fits its 4 s slot with the 0.5 s latency
  try {
    linkProfile("carrier-pigeon");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()),
              "unknown link profile 'carrier-pigeon' (one of: ideal, tether, optical, "
              "acoustic, acoustic-slow)");
  }
}

TEST(LinkModel, ValidationNamesKeyAndProblem) {
  auto with = [](auto change) {
    LinkParams p;
    change(p);
    return validationError(p);
  };
  EXPECT_EQ(with([](LinkParams&) {}), "");
  EXPECT_EQ(with([](LinkParams& p) { p.loss = 1.0; }), "W: loss: must be in [0, 1) (got 1)");
  EXPECT_EQ(with([](LinkParams& p) { p.loss = -0.1; }), "W: loss: must be in [0, 1) (got -0.1)");
  EXPECT_EQ(with([](LinkParams& p) { p.latency_s = -1.0; }),
            "W: latency_s: must be finite and >= 0 (got -1)");
  EXPECT_EQ(with([](LinkParams& p) { p.jitter_s = NAN; }), "W: jitter_s: must be finite and >= 0 (got nan)");
  EXPECT_EQ(with([](LinkParams& p) { p.bitrate_bps = INFINITY; }),
            "W: bitrate_bps: must be finite and >= 0 (got inf)");
  EXPECT_EQ(with([](LinkParams& p) { p.rate_hz = -2.0; }), "W: rate_hz: must be finite and >= 0 (got -2)");
  EXPECT_EQ(with([](LinkParams& p) { p.burst = 0.5; }), "W: burst: must be finite and >= 1 (got 0.5)");
  EXPECT_EQ(with([](LinkParams& p) {
              p.loss = 0.2;
              p.burst = 1.1;
            }),
            "W: burst: must be 1 (independent losses) or >= 1 / (1 - loss) = 1.25, the mean burst of "
            "independent losses (got 1.1)");
  EXPECT_EQ(with([](LinkParams& p) { p.tdma = true; }), "W: tdma: needs rate_hz > 0 (TDMA slots per second)");
  EXPECT_EQ(with([](LinkParams& p) { p.profile = "fast"; }),
            "W: profile: unknown profile 'fast' (one of: ideal, tether, optical, acoustic, acoustic-slow)");
  // The model and the schedule refuse what validate refuses, and their own arguments.
  LinkParams bad;
  bad.loss = 1.0;
  EXPECT_THROW(LinkModel(bad, 2), std::invalid_argument);
  EXPECT_THROW(LinkModel(LinkParams{}, 0), std::invalid_argument);
  EXPECT_THROW(LinkModel(LinkParams{}, kMaxAgents + 1), std::invalid_argument);
  EXPECT_THROW(LinkModel(LinkParams{}, 2, 0.0), std::invalid_argument);
  EXPECT_THROW(scheduleFor(LinkParams{}, 2, 2, 0.01), std::invalid_argument);
  LinkParams fastTdma = linkProfile("acoustic");
  fastTdma.rate_hz = 200.0;  // 5 ms slots, shorter than the 10 ms cycle
  EXPECT_THROW(scheduleFor(fastTdma, 0, 2, 0.01), std::invalid_argument);
  EXPECT_NO_THROW(scheduleFor(fastTdma, 0, 2, 0.005));
}

TEST(LinkModel, AirTimeLatencyAndJitterBounds) {
  LinkParams p;
  p.bitrate_bps = 1000.0;
  p.latency_s = 0.3;
  p.jitter_s = 0.2;
  LinkModel m(p, 3);
  Delivery d;
  double minExtra = 1e9, maxExtra = -1e9;
  for (int n = 0; n < 400; ++n) {
    const int bytes = 1 + n % 60;
    const double t = 0.5 * n;  // > the longest air time (0.48 s): never busy
    ASSERT_EQ(m.transmit(n % 3, bytes, t, d), Status::Ok) << toString(d.verdict);
    EXPECT_EQ(d.verdict, TxVerdict::Sent);
    EXPECT_EQ(d.start, t);
    EXPECT_NEAR(d.end - d.start, 8.0 * bytes / 1000.0, 1e-12);
    EXPECT_DOUBLE_EQ(airTime(p, bytes), 8.0 * bytes / 1000.0);
    ASSERT_EQ(d.count, 2);
    for (int r = 0; r < 2; ++r) {
      EXPECT_NE(d.receiver[static_cast<std::size_t>(r)], n % 3);
      EXPECT_FALSE(d.lost[static_cast<std::size_t>(r)]);
      const double extra = d.arrival[static_cast<std::size_t>(r)] - d.end - p.latency_s;
      minExtra = std::min(minExtra, extra);
      maxExtra = std::max(maxExtra, extra);
    }
  }
  EXPECT_GE(minExtra, 0.0);
  EXPECT_LE(maxExtra, p.jitter_s);
  EXPECT_LT(minExtra, 0.01);  // the jitter spans its interval (800 draws)
  EXPECT_GT(maxExtra, 0.19);
  EXPECT_EQ(m.counters().sent, 400u);
  EXPECT_EQ(m.counters().copies, 800u);
  EXPECT_EQ(m.counters().delivered, 800u);
  double air = 0.0;
  uint64_t bytes = 0;
  for (int n = 0; n < 400; ++n) {
    bytes += static_cast<uint64_t>(1 + n % 60);
    air += 8.0 * (1 + n % 60) / 1000.0;
  }
  EXPECT_EQ(m.counters().bytes, bytes);
  EXPECT_NEAR(m.counters().air_time_s, air, 1e-9);
  // Bit rate 0: no air time.
  LinkModel inf(LinkParams{}, 2);
  ASSERT_EQ(inf.transmit(0, 200, 1.0, d), Status::Ok);
  EXPECT_EQ(d.end, 1.0);
  EXPECT_EQ(d.arrival[0], 1.0);
}

TEST(LinkModel, JitterNeverReordersOneSender) {
  // Messages every cycle with 0.2 s of jitter: drawn alone, arrivals would reorder; FIFO holds each
  // one back to its predecessor's arrival at that receiver instead.
  LinkParams p;
  p.latency_s = 0.1;
  p.jitter_s = 0.2;
  LinkModel m(p, 3);
  Delivery d;
  std::vector<std::vector<double>> last(3, std::vector<double>(3, -1.0));
  int heldBack = 0;
  for (int n = 0; n < 3000; ++n) {
    const int s = n % 3;
    const double t = 0.01 * (n / 3);
    ASSERT_EQ(m.transmit(s, 20, t, d), Status::Ok);
    for (int k = 0; k < d.count; ++k) {
      const int r = d.receiver[static_cast<std::size_t>(k)];
      const double a = d.arrival[static_cast<std::size_t>(k)];
      EXPECT_GE(a, last[s][r]);
      EXPECT_GE(a, t + p.latency_s);
      EXPECT_LE(a, t + p.latency_s + p.jitter_s + 1e-12);
      heldBack += a == last[s][r];
      last[s][r] = a;
    }
  }
  EXPECT_GT(heldBack, 100);  // the order was at stake
}

TEST(LinkModel, IndependentLossRateWithinBinomialBound) {
  LinkParams p;
  p.loss = 0.2;
  p.seed = 7;
  LinkModelCounters c;
  const std::vector<double> a = traffic(p, 3, 5000, &c);
  ASSERT_EQ(c.copies, 30000u);
  const double n = 30000.0, mean = n * p.loss, sd = std::sqrt(n * p.loss * (1.0 - p.loss));
  std::printf("[independent loss] %llu of %llu copies lost (binomial mean %.0f, sd %.1f)\n",
              static_cast<unsigned long long>(c.lost), static_cast<unsigned long long>(c.copies), mean, sd);
  EXPECT_NEAR(static_cast<double>(c.lost), mean, 5.0 * sd);
  EXPECT_EQ(c.lost + c.delivered, c.copies);
  EXPECT_EQ(c.loss_bursts + c.lost_in_burst, c.lost);
  EXPECT_EQ(static_cast<uint64_t>(std::count(a.begin(), a.end(), -1.0)), c.lost);
  // Mean burst of independent losses: 1 / (1 - loss) = 1.25.
  EXPECT_NEAR(static_cast<double>(c.lost) / static_cast<double>(c.loss_bursts), 1.25, 0.05);
  // The same seed gives exactly the same losses and arrivals.
  LinkModelCounters c2;
  EXPECT_EQ(traffic(p, 3, 5000, &c2), a);
  EXPECT_EQ(c2.lost, c.lost);
  LinkParams none;
  EXPECT_EQ(traffic(none, 3, 100, &c2).size(), 600u);
  EXPECT_EQ(c2.lost, 0u);
}

TEST(LinkModel, BurstsHaveTheirMeanLengthAndTheMeanLoss) {
  LinkParams p;
  p.loss = 0.2;
  p.burst = 4.0;
  p.seed = 5;
  LinkModelCounters b, i;
  traffic(p, 2, 40000, &b);  // 80000 copies, ~16000 lost in ~4000 bursts
  LinkParams q = p;
  q.burst = 1.0;
  traffic(q, 2, 40000, &i);
  const double meanB = static_cast<double>(b.lost) / static_cast<double>(b.loss_bursts);
  const double meanI = static_cast<double>(i.lost) / static_cast<double>(i.loss_bursts);
  std::printf("[bursts] burst 4: loss %.4f, mean burst %.3f; independent: loss %.4f, mean burst %.3f\n",
              static_cast<double>(b.lost) / static_cast<double>(b.copies), meanB,
              static_cast<double>(i.lost) / static_cast<double>(i.copies), meanI);
  // Burst lengths are geometric with mean 4 (sd 3.5): over ~4000 bursts the mean is within 0.06 (1 se).
  EXPECT_NEAR(meanB, 4.0, 0.4);
  EXPECT_NEAR(meanI, 1.25, 0.05);
  EXPECT_GT(meanB, 2.0 * meanI);
  // The chain's mean loss is the configured one. Its losses are correlated: the variance of the count
  // is (1 + l) / (1 - l) times the binomial one, l = 1 - g - b = 0.6875 the chain's second eigenvalue.
  const double n = static_cast<double>(b.copies), l = 1.0 - (0.2 * 0.25 / 0.8) - 0.25;
  const double sd = std::sqrt(n * 0.2 * 0.8 * (1.0 + l) / (1.0 - l));
  EXPECT_NEAR(static_cast<double>(b.lost), n * 0.2, 5.0 * sd);
  // The acoustic profile's bursts of 2.
  LinkParams ac = linkProfile("acoustic");
  ac.tdma = false;
  ac.rate_hz = 0.0;
  ac.bitrate_bps = 0.0;
  LinkModelCounters a;
  traffic(ac, 2, 20000, &a);
  EXPECT_NEAR(static_cast<double>(a.lost) / static_cast<double>(a.loss_bursts), 2.0, 0.2);
  EXPECT_NEAR(static_cast<double>(a.lost) / static_cast<double>(a.copies), 0.2, 0.02);
}

TEST(LinkModel, SeedDecidesEverything) {
  LinkParams p;
  p.loss = 0.3;
  p.burst = 3.0;
  p.latency_s = 0.2;
  p.jitter_s = 0.1;
  p.seed = 11;
  const std::vector<double> a = traffic(p, 4, 300), b = traffic(p, 4, 300);
  EXPECT_EQ(a, b);
  p.seed = 12;
  const std::vector<double> c = traffic(p, 4, 300);
  ASSERT_EQ(c.size(), a.size());
  EXPECT_NE(c, a);
  int sameLoss = 0;
  for (std::size_t k = 0; k < a.size(); ++k) sameLoss += (a[k] < 0.0) == (c[k] < 0.0);
  EXPECT_LT(sameLoss, static_cast<int>(a.size()) * 95 / 100);  // not the same pattern shifted by jitter only
}

TEST(LinkModel, TdmaSlotsNeverOverlapAndDueAgreesWithTheModel) {
  // The acoustic profile with 3 agents: 1 s slots, round robin. Every agent tries to transmit a
  // 26-byte message (0.452 s of air, + 0.5 s latency: fits a slot) in every control cycle.
  const LinkParams p = linkProfile("acoustic");
  const int N = 3;
  LinkModel m(p, N);
  Delivery d;
  struct Busy {
    double from, to;
    int owner;
  };
  std::vector<Busy> channel;
  for (int32_t k = 0; k < 3000; ++k)
    for (int i = 0; i < N; ++i) {
      const ExchangeSchedule& s = m.schedule(i);
      const double t = s.slotStart(k);
      const Status st = m.transmit(i, 26, t, d);
      EXPECT_EQ(ok(st), s.due(k)) << "agent " << i << " slot " << k << ": " << toString(d.verdict);
      const int channelSlot = static_cast<int>(std::floor(t * p.rate_hz + 1e-9));
      if (!ok(st)) {
        EXPECT_EQ(d.count, 0);
        EXPECT_EQ(d.verdict, channelSlot % N == i ? TxVerdict::NotDue : TxVerdict::NotOwnSlot);
        continue;
      }
      EXPECT_EQ(channelSlot % N, i);
      EXPECT_EQ(k % 100, 0);  // the first cycle of its slot
      channel.push_back({d.start, d.end + p.latency_s + p.jitter_s, i});
      EXPECT_LE(channel.back().to, s.windowEnd(k));
      EXPECT_DOUBLE_EQ(s.windowEnd(k), channelSlot + 1.0);
    }
  ASSERT_EQ(channel.size(), 30u);
  for (std::size_t j = 1; j < channel.size(); ++j) {
    EXPECT_LE(channel[j - 1].to, channel[j].from);  // the water is clear before the next speaker
    EXPECT_EQ(channel[j].owner, static_cast<int>(j) % N);
  }
  const LinkModelCounters& c = m.counters();
  EXPECT_EQ(c.sent, 30u);
  EXPECT_EQ(c.rejected_not_own_slot, 2u * 3000u);  // the two other agents in every cycle
  EXPECT_EQ(c.rejected_not_own_slot + c.rejected_not_due, 3u * 3000u - 30u);
  EXPECT_EQ(c.rejected, c.rejected_not_own_slot + c.rejected_not_due);
  // A second message in the own slot's first cycle, and one that overruns the slot.
  LinkModel m2(p, N);
  ASSERT_EQ(m2.transmit(1, 10, 1.0, d), Status::Ok);
  EXPECT_EQ(m2.transmit(1, 10, 1.0, d), Status::Rejected);
  EXPECT_EQ(d.verdict, TxVerdict::AlreadySent);
  EXPECT_EQ(m2.transmit(2, 62, 2.0, d), Status::Rejected);  // 1.08 s of air + 0.5 s > 1 s slot
  EXPECT_EQ(d.verdict, TxVerdict::SlotOverrun);
  EXPECT_EQ(m2.counters().rejected_already_sent, 1u);
  EXPECT_EQ(m2.counters().rejected_slot_overrun, 1u);
  ASSERT_EQ(m2.transmit(2, 20, 2.0, d), Status::Ok);       // the slot stays usable
  EXPECT_EQ(m2.transmit(0, 1, 3.5, d), Status::Rejected);  // agent 0's slot 3, not its first cycle
  EXPECT_EQ(d.verdict, TxVerdict::NotDue);
}

TEST(LinkModel, ScheduleDueNextDueAndPhases) {
  const double cycle = 0.01;
  // Rate limited: optical at 20 Hz transmits every 5 cycles, the agents staggered over the period.
  const LinkParams opt = linkProfile("optical");
  EXPECT_EQ(scheduleFor(opt, 0, 2, cycle).phase, 0);
  EXPECT_EQ(scheduleFor(opt, 1, 2, cycle).phase, 2);
  EXPECT_EQ(scheduleFor(opt, 1, 3, cycle).phase, 1);
  EXPECT_EQ(scheduleFor(opt, 2, 3, cycle).phase, 3);
  EXPECT_EQ(scheduleFor(opt, 2, 3, cycle).period_cycles, 5);
  EXPECT_DOUBLE_EQ(scheduleFor(opt, 2, 3, cycle).period_s, 0.05);
  LinkParams odd = opt;
  odd.rate_hz = 30.0;  // 3.33 cycles: at most 30 Hz means every 4th cycle
  EXPECT_EQ(scheduleFor(odd, 0, 1, cycle).period_cycles, 4);
  EXPECT_EQ(scheduleFor(linkProfile("tether"), 1, 2, cycle).period_cycles, 1);
  EXPECT_EQ(scheduleFor(linkProfile("ideal"), 1, 2, cycle).period_s, 0.0);
  // The profiles, and TDMA / rate-limited links whose period is not a whole number of cycles.
  std::vector<LinkParams> links;
  for (const std::string& name : linkProfileNames()) links.push_back(linkProfile(name));
  for (double rate : {0.3, 3.0, 7.0}) {
    LinkParams q = linkProfile("acoustic");
    q.rate_hz = rate;
    q.bitrate_bps = 0.0;
    links.push_back(q);
    q.tdma = false;
    links.push_back(q);
  }
  for (const LinkParams& p : links)
    for (int count : {1, 2, 3, 8})
      for (int i = 0; i < count; ++i) {
        const std::string name = p.profile + (p.tdma ? " tdma " : " ") + std::to_string(p.rate_hz);
        const ExchangeSchedule s = scheduleFor(p, i, count, cycle);
        // nextDue is the first due slot at or after k (brute force over a window of 2 rounds).
        int32_t expect = -1;
        for (int32_t k = 2 * 400 * count + 5; k >= 0; --k) {
          if (s.due(k)) expect = k;
          if (k <= 2 * 400 * count - 5 && k % 7 == 0 && expect >= 0) {
            EXPECT_EQ(s.nextDue(k), expect) << name;
          }
        }
        EXPECT_FALSE(s.due(-1));
        if (s.tdma) {  // exactly one due slot per own channel slot, its first control slot
          int dueCount = 0;
          for (int32_t k = 0; k < 4000; ++k) {
            const int64_t c = static_cast<int64_t>(std::floor(k * cycle * p.rate_hz + 1e-9));
            const bool first =
                k == 0 || static_cast<int64_t>(std::floor((k - 1) * cycle * p.rate_hz + 1e-9)) != c;
            EXPECT_EQ(s.due(k), first && c % count == i) << name << " " << k;
            dueCount += s.due(k);
          }
          EXPECT_GT(dueCount, 0) << name;
        }
        EXPECT_EQ(s.slotAt(s.slotStart(123456) - 1e-9), 123456);  // rounding of the slot clock
        EXPECT_EQ(s.slotAt(s.slotStart(123456) + 0.5 * cycle), 123456);
      }
  // The model accepts exactly the due cycles of the rate-limited and the every-cycle schedules.
  for (LinkParams p : {linkProfile("ideal"), linkProfile("tether"), linkProfile("optical"), links.back()}) {
    const std::string name = p.profile + " " + std::to_string(p.rate_hz);
    LinkModel m(p, 3);
    Delivery d;
    for (int32_t k = 0; k < 500; ++k)
      for (int i = 0; i < 3; ++i)
        EXPECT_EQ(ok(m.transmit(i, 4, m.schedule(i).slotStart(k), d)), m.schedule(i).due(k))
            << name << " " << k;
    EXPECT_EQ(m.counters().rejected, m.counters().rejected_not_due);
  }
}

TEST(LinkModel, HalfDuplexModemIsBusyDuringItsAirTime) {
  LinkParams p;
  p.bitrate_bps = 1000.0;  // 100 bytes: 0.8 s of air
  LinkModel m(p, 2);
  Delivery d;
  ASSERT_EQ(m.transmit(0, 100, 0.0, d), Status::Ok);
  EXPECT_EQ(m.transmit(0, 10, 0.5, d), Status::Rejected);
  EXPECT_EQ(d.verdict, TxVerdict::Busy);
  EXPECT_EQ(m.transmit(1, 10, 0.5, d), Status::Ok);  // the other modem is free
  EXPECT_EQ(m.transmit(0, 10, 0.8, d), Status::Ok);  // free again after its air time
  EXPECT_EQ(m.counters().rejected_busy, 1u);
  EXPECT_EQ(m.counters().rejected, 1u);
  // Bad arguments: counted, nothing delivered.
  EXPECT_EQ(m.transmit(2, 10, 1.0, d), Status::InvalidArgument);
  EXPECT_EQ(m.transmit(0, -1, 1.0, d), Status::InvalidArgument);
  EXPECT_EQ(m.transmit(0, 10, NAN, d), Status::InvalidArgument);
  EXPECT_EQ(d.verdict, TxVerdict::Invalid);
  EXPECT_EQ(d.count, 0);
  EXPECT_EQ(m.counters().rejected_invalid, 3u);
  EXPECT_EQ(m.counters().sent, 3u);
  EXPECT_STREQ(toString(TxVerdict::SlotOverrun), "slot_overrun");
}

TEST(LinkModel, TransmitIsAllocationFree) {
  for (const std::string& name : linkProfileNames()) {
    LinkParams p = linkProfile(name);
    p.jitter_s = 0.01;
    LinkModel m(p, kMaxAgents);
    Delivery d;
    uvms::testing::AllocationCounter counter;
    for (int32_t k = 0; k < 2000; ++k)
      for (int i = 0; i < kMaxAgents; ++i) {
        const ExchangeSchedule& s = m.schedule(i);
        m.transmit(i, 20, s.slotStart(k), d);
        (void)s.nextDue(k);
        (void)s.windowEnd(k);
      }
    m.transmit(-1, 20, 0.0, d);
    EXPECT_EQ(counter.count(), 0u) << name;
    EXPECT_GT(m.counters().sent, 0u) << name;
  }
}
