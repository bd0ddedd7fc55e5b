// What the agents (in the simulator or in uvmsd) and the link bridge (uvms-linkd) derive from one
// link profile, computed in one place so that every party of a cooperation agrees on it:
//   readLinkParams   a `link:` section of a configuration (profile + overriding keys);
//   applyOverrides   command-line overrides (--latency, --loss, --bitrate, --seed), with the profile's
//                    burstiness kept valid and TDMA slots grown to carry a packet past a longer latency;
//   exchangeTiming   the delayed exchange (agent.hpp) the link needs: agreement delay d, largest packet,
//                    stale gain, transmission interval, exchange timeout and fade lead.
#pragma once

#include <cstdint>
#include <string>

#include "uvms/coop/link_model.hpp"
#include "uvms/coop/messages.hpp"

namespace uvms {
class ConfigMap;
}

namespace uvms::coop {

// A link section: `profile` gives the defaults, rate_hz, bitrate_bps, latency_s, jitter_s, loss, burst,
// tdma and seed override one each. Throws ConfigError "FILE: PATH.KEY: problem". Keys other than these
// are left to the caller's checkKeys.
LinkParams readLinkParams(ConfigMap& section);
extern const char* const kLinkParamKeys[9];

// Negative / -1: not overridden.
struct LinkOverrides {
  double latency_s = -1.0;
  double loss = -1.0;
  double bitrate_bps = -1.0;
  int64_t seed = -1;
  bool any() const noexcept { return latency_s >= 0.0 || loss >= 0.0 || bitrate_bps >= 0.0 || seed >= 0; }
};

// The profile with the overrides applied; throws std::invalid_argument (WHERE: ...) when invalid.
LinkParams applyOverrides(LinkParams p, const LinkOverrides& o, PolicyKind policy, const std::string& where);

// Does the link need the delayed exchange (a rate limit, TDMA, latency, jitter or a bit rate)?
bool needsDelayedExchange(const LinkParams& p) noexcept;

struct ExchangeTiming {
  bool delayed = false;           // needsDelayedExchange
  int agreement_delay = 0;        // d: the slot combined at slot k is k - d (0: synchronous, the paper)
  int max_packet_bytes = 0;       // largest compact packet one transmission carries (0: no limit)
  double stale_gain = 1.0;        // common velocity scale for the age of what is combined (agent.hpp)
  double interval_s = 0.0;        // how often one agent transmits
  double exchange_timeout = 0.0;  // a partner silent longer: fade into the object hold
  double fade_lead = 0.0;         // s from a fade decision to its ramp (agent.hpp, fade_plan.hpp)
};
// Transmissions in a row that may be lost while a fade decision still reaches the partners before its
// ramp starts (the acoustic profile loses in bursts of two on average).
inline constexpr int kFadeLeadLosses = 2;

// The run length that gives a slow link the same share of a mission as the paper's link has in
// duration_s: the delayed exchange scales the common velocity by stale_gain, so the transport takes
// 1 / stale_gain times as long. Never shorter than duration_s; lengthened to whole seconds and to at most
// kMaxPacedDuration (a bound on the simulator's records). Throws std::invalid_argument for a stale_gain
// outside (0, 1] or a duration that is not finite and > 0.
inline constexpr double kMaxPacedDuration = 3600.0;
double linkPacedDuration(double duration_s, double stale_gain);

// transport_cycles: control cycles a message needs on top of the link model's delay before the
// receiver's cycle can use it (0 in the simulator, where a message sent in cycle k can be received in
// cycle k; 1 between daemons, whose messages of cycle k cross the network and the bridge after it).
// exchange_timeout_s is the floor of the timeout, exchange_timeout_intervals the number of
// transmission intervals (plus d) a partner may be silent. Throws std::invalid_argument (WHERE: ...)
// when the link cannot carry a proposal packet or needs more than kMaxAgreementDelay cycles.
ExchangeTiming exchangeTiming(const LinkParams& p, int num_agents, double cycle_s, PolicyKind policy,
                              bool with_estimate, double delay_tolerance_s, double exchange_timeout_s,
                              double exchange_timeout_intervals, int transport_cycles,
                              const std::string& where);

}  // namespace uvms::coop
