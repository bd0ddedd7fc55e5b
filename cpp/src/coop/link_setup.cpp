#include "uvms/coop/link_setup.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "uvms/coop/agent.hpp"
#include "uvms/coop/compact.hpp"
#include "uvms/core/config_map.hpp"

namespace uvms::coop {

const char* const kLinkParamKeys[9] = {"profile", "rate_hz", "bitrate_bps", "latency_s", "jitter_s",
                                       "loss",    "burst",   "tdma",        "seed"};

LinkParams readLinkParams(ConfigMap& l) {
  LinkParams p;
  try {
    p = linkProfile(l.getString("profile", "ideal"));
  } catch (const std::invalid_argument& e) {
    l.fail("profile", e.what());
  }
  p.rate_hz = l.getDouble("rate_hz", p.rate_hz);
  p.bitrate_bps = l.getDouble("bitrate_bps", p.bitrate_bps);
  p.latency_s = l.getDouble("latency_s", p.latency_s);
  p.jitter_s = l.getDouble("jitter_s", p.jitter_s);
  p.loss = l.getDouble("loss", p.loss);
  p.burst = l.getDouble("burst", p.burst);
  p.tdma = l.getBool("tdma", p.tdma);
  const int seed = l.getInt("seed", static_cast<int>(p.seed));
  if (seed < 0) l.fail("seed", "must be >= 0 (got " + std::to_string(seed) + ")");
  p.seed = static_cast<uint64_t>(seed);
  validate(p, l.file() + ": " + l.path());  // "FILE: link: KEY: problem"
  return p;
}

LinkParams applyOverrides(LinkParams p, const LinkOverrides& o, PolicyKind policy, const std::string& where) {
  if (o.latency_s >= 0.0) p.latency_s = o.latency_s;
  if (o.loss >= 0.0) p.loss = o.loss;
  if (o.bitrate_bps >= 0.0) p.bitrate_bps = o.bitrate_bps;
  if (o.seed >= 0) p.seed = static_cast<uint64_t>(o.seed);
  // A loss above a profile's burst floor 1 / (1 - loss) needs a longer burst: keep the profile's
  // burstiness only where it is still valid.
  if (p.burst > 1.0 && p.loss < 1.0 && p.burst < 1.0 / (1.0 - p.loss)) p.burst = 1.0 / (1.0 - p.loss);
  // A TDMA schedule is laid out around the propagation delay: when the overrides lengthen the latency (a
  // study's sweep, --latency), the slots grow so that a proposal packet is heard before the next speaker.
  if (o.any() && p.tdma && p.rate_hz > 0.0) {
    // the larger of a proposal packet and a low-rate one carrying the object estimate alone
    const CompactLayout layout;
    const int bytes = std::max(compactSize(layout, policy, true, false, false),
                               compactSize(layout, policy, false, false, true));
    const double need = airTime(p, bytes) + p.latency_s + p.jitter_s;
    if (1.0 / p.rate_hz < need) p.rate_hz = 1.0 / (1.01 * need);
  }
  validate(p, where + "link");
  return p;
}

bool needsDelayedExchange(const LinkParams& p) noexcept {
  return p.rate_hz > 0.0 || p.tdma || p.latency_s > 0.0 || p.jitter_s > 0.0 || p.bitrate_bps > 0.0;
}

double linkPacedDuration(double duration_s, double stale_gain) {
  if (!(std::isfinite(stale_gain) && stale_gain > 0.0 && stale_gain <= 1.0))
    throw std::invalid_argument("stale_gain must be in (0, 1] (got " + std::to_string(stale_gain) + ")");
  if (!(std::isfinite(duration_s) && duration_s > 0.0))
    throw std::invalid_argument("duration must be finite and > 0 (got " + std::to_string(duration_s) + ")");
  if (stale_gain == 1.0) return duration_s;
  const double paced = std::min(kMaxPacedDuration, std::ceil(duration_s / stale_gain - 1e-9));
  return std::max(duration_s, paced);
}

ExchangeTiming exchangeTiming(const LinkParams& p, int num_agents, double cycle_s, PolicyKind policy,
                              bool with_estimate, double delay_tolerance_s, double exchange_timeout_s,
                              double exchange_timeout_intervals, int transport_cycles,
                              const std::string& where) {
  ExchangeTiming x;
  x.interval_s = cycle_s;
  x.delayed = needsDelayedExchange(p);
  if (transport_cycles < 0) throw std::invalid_argument(where + "link: transport_cycles must be >= 0");
  if (x.delayed) {
    // One compact packet per transmission (compact.hpp), at most what the link carries in one window: a
    // TDMA slot minus latency and jitter (the packet must be heard before the next speaker), or the rate
    // period, at the bit rate.
    const CompactLayout layout;
    const int full = compactSize(layout, policy, true, true, with_estimate);
    const int proposal = compactSize(layout, policy, true, false, false);
    const ExchangeSchedule sch = scheduleFor(p, 0, num_agents, cycle_s);
    if (p.bitrate_bps > 0.0) {
      const double window = p.tdma ? 1.0 / p.rate_hz - p.latency_s - p.jitter_s
                                   : static_cast<double>(sch.period_cycles) * cycle_s;
      x.max_packet_bytes = static_cast<int>(std::floor(window * p.bitrate_bps / 8.0 + 1e-9));
      if (x.max_packet_bytes < proposal)
        throw std::invalid_argument(where + "link: a proposal packet of " + std::to_string(proposal) +
                                    " bytes does not fit into what the link carries per transmission (" +
                                    std::to_string(x.max_packet_bytes) + " bytes)");
    }
    // d covers the link's delay (air time of the largest packet included), the cycle in which the
    // message is sent and the transport between processes.
    const int bytes = x.max_packet_bytes > 0 ? std::min(x.max_packet_bytes, full) : full;
    const double delay = p.latency_s + p.jitter_s + airTime(p, bytes);
    x.agreement_delay = static_cast<int>(std::ceil(delay / cycle_s - 1e-9)) + 1 + transport_cycles;
    if (x.agreement_delay > kMaxAgreementDelay)
      throw std::invalid_argument(where + "link: a delay of " + std::to_string(x.agreement_delay) +
                                  " cycles exceeds " + std::to_string(kMaxAgreementDelay));
    x.interval_s = sch.interval();
    const double oldest = static_cast<double>(x.agreement_delay) * cycle_s + x.interval_s;
    x.stale_gain = std::min(1.0, delay_tolerance_s / oldest);
    // A fade decision is in the next transmission and in the kFadeLeadLosses after it: heard by a partner
    // before its ramp starts unless that many transmissions in a row are lost (fade_plan.hpp).
    x.fade_lead = static_cast<double>(kFadeLeadLosses + 1) * x.interval_s +
                  static_cast<double>(x.agreement_delay) * cycle_s;
  } else if (transport_cycles > 0) {
    x.agreement_delay = transport_cycles;  // every cycle, no delay: the next cycle's (as LCM between daemons)
  }
  x.exchange_timeout = std::max(exchange_timeout_s, exchange_timeout_intervals * x.interval_s +
                                                        static_cast<double>(x.agreement_delay) * cycle_s);
  return x;
}

}  // namespace uvms::coop
