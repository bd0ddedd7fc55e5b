// The one model of a slow, late and lossy link between cooperating agents (tether, optical or
// acoustic modem), used inside the simulator (ModelMedium / ModelLink, link.hpp) and, through the
// Python binding, by a bridge process between real agents. Deterministic under a seed, allocation
// free and noexcept after construction.
//
// One transmission of `bytes` by agent s at time t (platform notes, "Numbers for the inter-vehicle
// link", for the figures of real modems):
//   air time      8 bytes / bitrate_bps (0 when bitrate_bps is 0): the modem is busy until t + air;
//   arrival       t + air + latency_s + U[0, jitter_s] at every other agent, never before the previous
//                 message of the same sender at that receiver (FIFO per sender and receiver);
//   loss          per message and receiver: independent with probability `loss` (burst 1), or a
//                 Gilbert chain per (sender, receiver) (loss-free good state, losing bad state) whose
//                 stationary loss is `loss` and whose mean loss burst is `burst` messages.
// The medium access discipline is the agent's ExchangeSchedule (scheduleFor): a transmission in a
// control cycle that is not due, a second one in the same window (TDMA slot / rate period), one while
// the modem is still sending (half duplex) or one whose air time + latency + jitter does not end
// inside its TDMA slot (it would collide with the next speaker) is rejected: counted, not delivered.
#pragma once
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "uvms/coop/messages.hpp"
#include "uvms/core/status.hpp"

namespace uvms::coop {

struct LinkParams {
  std::string profile = "ideal";  // the named profile that gave the defaults (linkProfile)
  // 0: a message every control cycle. Not TDMA: at most rate_hz transmissions per second per agent.
  // TDMA: slots per second on the shared channel (a slot lasts 1 / rate_hz s).
  double rate_hz = 0.0;
  double bitrate_bps = 0.0;                // 0: infinite (no air time); else air time = 8 bytes / bitrate
  double latency_s = 0.0, jitter_s = 0.0;  // arrival = end of air time + latency + U[0, jitter]
  double loss = 0.0;                       // mean loss probability per message and receiver, [0, 1)
  // Mean length of a loss burst [messages]. 1: independent losses; otherwise >= 1 / (1 - loss), the
  // mean burst of independent losses (a shorter one would make losses anti-correlated).
  double burst = 1.0;
  bool tdma = false;  // one agent transmits per slot, round robin by agent index
  uint64_t seed = 1;
};

// Named profiles (the defaults of the link; config/README.md, "Inter-vehicle link"):
//   ideal          every cycle, no air time, no latency, no loss (the paper)
//   tether         100 Hz, 10 ms, 1 % loss, 1 Mbit/s
//   optical        20 Hz, 50 ms, 5 % loss, 100 kbit/s
//   acoustic       TDMA 1 Hz slots, 0.5 s, 20 % loss in bursts of 2, 460 bit/s (Newcastle nanomodem)
//   acoustic-slow  TDMA 0.25 Hz slots, 0.5 s, 10 % loss, 64 bit/s (a 26-byte message is 3.25 s of air)
// Throws std::invalid_argument listing the names for an unknown one.
LinkParams linkProfile(const std::string& name);
const std::vector<std::string>& linkProfileNames();

// Throws std::invalid_argument "WHERE: key: problem" for the first invalid parameter.
void validate(const LinkParams& p, const std::string& where);

// Air time of a message [s] at the profile's bit rate.
double airTime(const LinkParams& p, int bytes) noexcept;

// When an agent starts a transmission, on the common slot clock (control slot k starts at
// t = k * cycle_s). The agent needs only this, not the link model (a daemon has only the schedule).
//   every cycle   (rate_hz 0, no TDMA) every slot is due;
//   rate limited  (rate_hz > 0, no TDMA) every `period_cycles` = ceil(1 / (rate_hz cycle_s)) slots, agent
//                 i from slot phase = floor(i period_cycles / count) on: the agents share one medium
//                 even without TDMA, and staggering them spreads its load over the period instead of
//                 putting every agent's message into the same cycle;
//   TDMA          channel slot s = floor(t rate_hz) belongs to agent s % count; the agent transmits once,
//                 in the first control slot of each of its channel slots.
struct ExchangeSchedule {
  double cycle_s = 0.01;
  double period_s = 0.0;  // rate limited: period_cycles * cycle_s; TDMA: the channel slot; 0: every cycle
  bool tdma = false;
  int index = 0, count = 1;   // this agent's position among `count` agents
  int32_t period_cycles = 1;  // rate limited: slots between two transmissions
  int32_t phase = 0;          // rate limited: this agent's first due slot

  // Does this agent start a transmission in control slot k? False for k < 0.
  bool due(int32_t slot) const noexcept;
  // The first due slot >= slot (slot itself when it is due).
  int32_t nextDue(int32_t slot) const noexcept;
  // The control slot that contains time t (1 us tolerance against accumulated rounding of t).
  int32_t slotAt(double t) const noexcept;
  double slotStart(int32_t slot) const noexcept { return static_cast<double>(slot) * cycle_s; }
  // The transmission window of a control slot: every cycle: the slot itself; rate limited: the
  // period (counted from the phase); TDMA: the channel slot. One transmission per window.
  int32_t window(int32_t slot) const noexcept;
  // Time between two transmissions of one agent [s]: the TDMA round (count channel slots), or the
  // rate period (one cycle when every cycle is due).
  double interval() const noexcept { return tdma ? count * period_s : period_cycles * cycle_s; }
  // End [s] of the window of `slot`: a TDMA message must have arrived by then.
  double windowEnd(int32_t slot) const noexcept;
};

// Throws std::invalid_argument for invalid parameters (validate), count outside 1..kMaxAgents, index
// outside 0..count-1, a cycle_s <= 0 or, with TDMA, a channel slot shorter than a control cycle.
ExchangeSchedule scheduleFor(const LinkParams& p, int index, int count, double cycle_s);

// Outcome of one transmission.
enum class TxVerdict : int {
  Sent = 0,
  Invalid,      // sender out of range, bytes < 0 or t not finite
  NotOwnSlot,   // TDMA: the channel slot belongs to another agent
  NotDue,       // not a due control slot of the sender (not the first cycle of its TDMA slot, off rate)
  AlreadySent,  // a second transmission in the same window (rate limit / TDMA slot)
  Busy,         // half duplex: the sender's modem is still sending its previous message
  SlotOverrun,  // TDMA: air time + latency + jitter does not end inside the sender's slot
};
const char* toString(TxVerdict v) noexcept;

// Per receiver: lost, or the arrival time.
struct Delivery {
  TxVerdict verdict = TxVerdict::Invalid;
  double start = 0.0, end = 0.0;  // air time of an accepted transmission
  int count = 0;                  // receivers listed below (every agent but the sender), 0 if rejected
  std::array<int, kMaxAgents> receiver{};
  std::array<bool, kMaxAgents> lost{};
  std::array<double, kMaxAgents> arrival{};  // meaningful where !lost
};

struct LinkModelCounters {
  uint64_t sent = 0;                 // accepted transmissions
  uint64_t bytes = 0;                // of accepted transmissions
  double air_time_s = 0.0;           // sum over accepted transmissions
  uint64_t copies = 0;               // sent x receivers
  uint64_t delivered = 0, lost = 0;  // copies
  // Loss bursts (runs of consecutive losses on one sender-receiver pair): `loss_bursts` losses began a
  // burst, `lost_in_burst` continued one; mean burst length = lost / loss_bursts.
  uint64_t loss_bursts = 0, lost_in_burst = 0;
  uint64_t rejected = 0;  // sum of the reasons below
  uint64_t rejected_invalid = 0, rejected_not_own_slot = 0, rejected_not_due = 0, rejected_already_sent = 0,
           rejected_busy = 0, rejected_slot_overrun = 0;
};

class LinkModel {
 public:
  // Throws std::invalid_argument (as scheduleFor) for invalid parameters.
  LinkModel(const LinkParams& p, int numAgents, double cycle_s = 0.01);

  // One transmission of `bytes` by `sender` (0-based agent index) starting at t [s]. Sent: out lists
  // every receiver; otherwise Rejected (InvalidArgument for TxVerdict::Invalid), out.count = 0.
  Status transmit(int sender, int bytes, double t, Delivery& out) noexcept;

  const LinkParams& params() const noexcept { return p_; }
  int numAgents() const noexcept { return n_; }
  double cycle() const noexcept { return cycle_; }
  const ExchangeSchedule& schedule(int agent) const noexcept {
    return sched_[static_cast<std::size_t>(agent)];
  }
  const LinkModelCounters& counters() const noexcept { return c_; }
  TxVerdict lastVerdict() const noexcept { return last_; }  // of the last transmit

 private:
  struct Rng {  // splitmix64: deterministic and platform independent
    uint64_t state = 0;
    double uniform() noexcept;
  };
  struct Pair {  // one sender -> receiver direction
    Rng rng;
    bool bad = false;       // Gilbert chain state
    bool lastLost = false;  // for the burst counters
    double lastArrival = 0.0;
  };
  TxVerdict check(int sender, int bytes, double t, int32_t slot) const noexcept;
  bool drawLoss(Pair& pr) noexcept;
  Pair& pair(int s, int r) noexcept { return pairs_[static_cast<std::size_t>(s * n_ + r)]; }
  void count(TxVerdict v) noexcept;

  LinkParams p_;
  int n_ = 0;
  double cycle_ = 0.01;
  double goodToBad_ = 0.0, badToGood_ = 1.0;  // Gilbert chain (burst > 1)
  std::vector<ExchangeSchedule> sched_;
  std::vector<Pair> pairs_;
  std::vector<double> busyUntil_;    // per sender
  std::vector<int64_t> lastWindow_;  // per sender: window of its last accepted transmission
  LinkModelCounters c_;
  TxVerdict last_ = TxVerdict::Sent;
};

}  // namespace uvms::coop
