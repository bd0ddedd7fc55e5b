#include "uvms/coop/link_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace uvms::coop {

namespace {

// Tolerance against the rounding of accumulated cycle times (t = k dt summed or multiplied).
constexpr double kTimeTol = 1e-6;
// Relative tolerance of slot arithmetic: k cycle / period lands on integers up to rounding.
constexpr double kSlotTol = 1e-9;

int32_t clampSlot(double v) noexcept {
  if (!(v > -2147483648.0)) return std::numeric_limits<int32_t>::min();
  if (!(v < 2147483647.0)) return std::numeric_limits<int32_t>::max();
  return static_cast<int32_t>(v);
}

// Floor division for a positive divisor.
int64_t floorDiv(int64_t a, int64_t b) noexcept {
  const int64_t q = a / b;
  return (a % b != 0 && a < 0) ? q - 1 : q;
}

std::string num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

uint64_t mix64(uint64_t z) noexcept {
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

struct Profile {
  const char* name;
  LinkParams p;
};

LinkParams make(const char* name, double rate, double bitrate, double latency, double loss, double burst,
                bool tdma) {
  LinkParams p;
  p.profile = name;
  p.rate_hz = rate;
  p.bitrate_bps = bitrate;
  p.latency_s = latency;
  p.loss = loss;
  p.burst = burst;
  p.tdma = tdma;
  return p;
}

const std::vector<Profile>& profiles() {
  // The numbers of the platform notes ("Numbers for the inter-vehicle link"); config/README.md.
  static const std::vector<Profile> v{
      {"ideal", make("ideal", 0.0, 0.0, 0.0, 0.0, 1.0, false)},
      {"tether", make("tether", 100.0, 1e6, 0.01, 0.01, 1.0, false)},
      {"optical", make("optical", 20.0, 1e5, 0.05, 0.05, 1.0, false)},
      {"acoustic", make("acoustic", 1.0, 460.0, 0.5, 0.2, 2.0, true)},
      {"acoustic-slow", make("acoustic-slow", 0.25, 64.0, 0.5, 0.1, 1.0, true)},
  };
  return v;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------
const std::vector<std::string>& linkProfileNames() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> n;
    for (const Profile& p : profiles()) n.emplace_back(p.name);
    return n;
  }();
  return names;
}

static std::string joinedNames() {
  std::string s;
  for (const std::string& n : linkProfileNames()) s += (s.empty() ? "" : ", ") + n;
  return s;
}

LinkParams linkProfile(const std::string& name) {
  for (const Profile& p : profiles())
    if (name == p.name) return p.p;
  throw std::invalid_argument("unknown link profile '" + name + "' (one of: " + joinedNames() + ")");
}

void validate(const LinkParams& p, const std::string& where) {
  auto fail = [&](const char* key, const std::string& problem) {
    throw std::invalid_argument(where + ": " + key + ": " + problem);
  };
  auto nonNegative = [&](const char* key, double v) {
    if (!(v >= 0.0) || !std::isfinite(v)) fail(key, "must be finite and >= 0 (got " + num(v) + ")");
  };
  const auto& names = linkProfileNames();
  if (std::find(names.begin(), names.end(), p.profile) == names.end())
    fail("profile", "unknown profile '" + p.profile + "' (one of: " + joinedNames() + ")");
  nonNegative("rate_hz", p.rate_hz);
  nonNegative("bitrate_bps", p.bitrate_bps);
  nonNegative("latency_s", p.latency_s);
  nonNegative("jitter_s", p.jitter_s);
  if (!(p.loss >= 0.0 && p.loss < 1.0)) fail("loss", "must be in [0, 1) (got " + num(p.loss) + ")");
  if (!(p.burst >= 1.0) || !std::isfinite(p.burst))
    fail("burst", "must be finite and >= 1 (got " + num(p.burst) + ")");
  const double independent = 1.0 / (1.0 - p.loss);
  if (p.burst != 1.0 && p.burst < independent - 1e-12)
    fail("burst", "must be 1 (independent losses) or >= 1 / (1 - loss) = " + num(independent) +
                      ", the mean burst of independent losses (got " + num(p.burst) + ")");
  if (p.tdma && !(p.rate_hz > 0.0)) fail("tdma", "needs rate_hz > 0 (TDMA slots per second)");
}

double airTime(const LinkParams& p, int bytes) noexcept {
  return p.bitrate_bps > 0.0 ? 8.0 * static_cast<double>(bytes) / p.bitrate_bps : 0.0;
}

// ---------------------------------------------------------------------------------------------------
ExchangeSchedule scheduleFor(const LinkParams& p, int index, int count, double cycle_s) {
  validate(p, "link '" + p.profile + "'");
  if (count < 1 || count > kMaxAgents)
    throw std::invalid_argument("link schedule: count must be in 1.." + std::to_string(kMaxAgents) +
                                " (got " + std::to_string(count) + ")");
  if (index < 0 || index >= count)
    throw std::invalid_argument("link schedule: index must be in 0.." + std::to_string(count - 1) + " (got " +
                                std::to_string(index) + ")");
  if (!(cycle_s > 0.0) || !std::isfinite(cycle_s))
    throw std::invalid_argument("link schedule: cycle_s must be finite and > 0 (got " + num(cycle_s) + ")");
  ExchangeSchedule s;
  s.cycle_s = cycle_s;
  s.tdma = p.tdma;
  s.index = index;
  s.count = count;
  if (p.tdma) {
    s.period_s = 1.0 / p.rate_hz;
    if (s.period_s < cycle_s * (1.0 - kSlotTol))
      throw std::invalid_argument("link '" + p.profile +
                                  "': rate_hz: a TDMA slot (1 / rate_hz = " + num(s.period_s) +
                                  " s) must not be shorter than the control cycle (" + num(cycle_s) + " s)");
  } else if (p.rate_hz > 0.0) {
    const double cycles = std::ceil(1.0 / (p.rate_hz * cycle_s) - kSlotTol);
    s.period_cycles = static_cast<int32_t>(std::min(std::max(cycles, 1.0), 1e9));
    s.period_s = s.period_cycles * cycle_s;
    s.phase = static_cast<int32_t>((static_cast<int64_t>(index) * s.period_cycles) / count);
  }
  return s;
}

namespace {
// TDMA: the channel slot that contains the start of control slot k.
int64_t channelSlot(const ExchangeSchedule& s, int32_t k) noexcept {
  return static_cast<int64_t>(std::floor(static_cast<double>(k) * s.cycle_s / s.period_s + kSlotTol));
}
}  // namespace

bool ExchangeSchedule::due(int32_t k) const noexcept {
  if (k < 0) return false;
  if (tdma) {
    const int64_t c = channelSlot(*this, k);
    return c % count == index && (k == 0 || channelSlot(*this, k - 1) != c);
  }
  if (period_s <= 0.0) return true;
  return k >= phase && (k - phase) % period_cycles == 0;
}

int32_t ExchangeSchedule::nextDue(int32_t k) const noexcept {
  if (k < 0) k = 0;
  if (due(k)) return k;
  if (tdma) {
    // The first own channel slot after the one of k, then its first control slot.
    const int64_t c = channelSlot(*this, k);
    int64_t own = c - (c % count) + index;
    if (own <= c) own += count;
    double first = std::ceil(static_cast<double>(own) * period_s / cycle_s - kSlotTol);
    if (first >= 2147483647.0) return std::numeric_limits<int32_t>::max();
    int32_t j = static_cast<int32_t>(first);
    // Agree exactly with channelSlot's rounding.
    while (channelSlot(*this, j) < own) ++j;
    while (j > 0 && channelSlot(*this, j - 1) >= own) --j;
    return j;
  }
  if (k < phase) return phase;
  const int64_t next = phase + (floorDiv(k - phase, period_cycles) + 1) * period_cycles;
  return next > std::numeric_limits<int32_t>::max() ? std::numeric_limits<int32_t>::max()
                                                    : static_cast<int32_t>(next);
}

int32_t ExchangeSchedule::slotAt(double t) const noexcept {
  return clampSlot(std::floor((t + kTimeTol) / cycle_s));
}

int32_t ExchangeSchedule::window(int32_t k) const noexcept {
  if (tdma) return clampSlot(static_cast<double>(channelSlot(*this, k)));
  if (period_s <= 0.0) return k;
  return clampSlot(static_cast<double>(floorDiv(static_cast<int64_t>(k) - phase, period_cycles)));
}

double ExchangeSchedule::windowEnd(int32_t k) const noexcept {
  if (tdma) return static_cast<double>(channelSlot(*this, k) + 1) * period_s;
  if (period_s <= 0.0) return slotStart(k) + cycle_s;
  return (static_cast<double>(phase) + static_cast<double>(window(k) + 1) * period_cycles) * cycle_s;
}

// ---------------------------------------------------------------------------------------------------
const char* toString(TxVerdict v) noexcept {
  switch (v) {
    case TxVerdict::Sent:
      return "sent";
    case TxVerdict::Invalid:
      return "invalid";
    case TxVerdict::NotOwnSlot:
      return "not_own_slot";
    case TxVerdict::NotDue:
      return "not_due";
    case TxVerdict::AlreadySent:
      return "already_sent";
    case TxVerdict::Busy:
      return "busy";
    case TxVerdict::SlotOverrun:
      return "slot_overrun";
  }
  return "unknown";
}

double LinkModel::Rng::uniform() noexcept {
  return static_cast<double>(mix64(state += 0x9E3779B97F4A7C15ull) >> 11) * (1.0 / 9007199254740992.0);
}

LinkModel::LinkModel(const LinkParams& p, int numAgents, double cycle_s)
    : p_(p), n_(numAgents), cycle_(cycle_s) {
  if (numAgents < 1 || numAgents > kMaxAgents)
    throw std::invalid_argument("link model: num_agents must be in 1.." + std::to_string(kMaxAgents) +
                                " (got " + std::to_string(numAgents) + ")");
  for (int i = 0; i < numAgents; ++i) sched_.push_back(scheduleFor(p, i, numAgents, cycle_s));
  if (p.burst > 1.0) {
    // Gilbert chain with stationary loss P(bad) = g / (g + b) = loss and mean burst 1 / b = burst.
    badToGood_ = 1.0 / p.burst;
    goodToBad_ = p.loss * badToGood_ / (1.0 - p.loss);
  }
  pairs_.resize(static_cast<std::size_t>(n_ * n_));
  for (int s = 0; s < n_; ++s)
    for (int r = 0; r < n_; ++r) {
      // One independent stream per direction: a pair's losses and jitter do not depend on the
      // traffic of the others (a rejected or added transmission elsewhere changes nothing here).
      Pair& pr = pair(s, r);
      pr.rng.state = mix64(p.seed ^ (0xD1B54A32D192ED03ull * static_cast<uint64_t>(s * kMaxAgents + r + 1)));
      if (p.burst > 1.0) pr.bad = pr.rng.uniform() < p.loss;  // start in the stationary distribution
      pr.lastArrival = -std::numeric_limits<double>::infinity();
    }
  busyUntil_.assign(static_cast<std::size_t>(n_), -std::numeric_limits<double>::infinity());
  lastWindow_.assign(static_cast<std::size_t>(n_), std::numeric_limits<int64_t>::min());
}

TxVerdict LinkModel::check(int sender, int bytes, double t, int32_t slot) const noexcept {
  const auto i = static_cast<std::size_t>(sender);
  const ExchangeSchedule& s = sched_[i];
  if (s.tdma && channelSlot(s, slot) % s.count != s.index) return TxVerdict::NotOwnSlot;
  if (!s.due(slot)) return TxVerdict::NotDue;
  // Every-cycle links carry several messages per cycle (the paper's proposal, scale and position),
  // limited by the modem's air time only.
  if (s.period_s > 0.0 && s.window(slot) == lastWindow_[i]) return TxVerdict::AlreadySent;
  if (busyUntil_[i] > t + kTimeTol) return TxVerdict::Busy;
  if (s.tdma && t + airTime(p_, bytes) + p_.latency_s + p_.jitter_s > s.windowEnd(slot) + kTimeTol)
    return TxVerdict::SlotOverrun;
  return TxVerdict::Sent;
}

void LinkModel::count(TxVerdict v) noexcept {
  ++c_.rejected;
  switch (v) {
    case TxVerdict::Invalid:
      ++c_.rejected_invalid;
      break;
    case TxVerdict::NotOwnSlot:
      ++c_.rejected_not_own_slot;
      break;
    case TxVerdict::NotDue:
      ++c_.rejected_not_due;
      break;
    case TxVerdict::AlreadySent:
      ++c_.rejected_already_sent;
      break;
    case TxVerdict::Busy:
      ++c_.rejected_busy;
      break;
    case TxVerdict::SlotOverrun:
      ++c_.rejected_slot_overrun;
      break;
    case TxVerdict::Sent:
      --c_.rejected;
      break;
  }
}

bool LinkModel::drawLoss(Pair& pr) noexcept {
  const double u = pr.rng.uniform();
  if (p_.burst > 1.0) {
    pr.bad = pr.bad ? !(u < badToGood_) : (u < goodToBad_);
    return pr.bad;
  }
  return u < p_.loss;
}

Status LinkModel::transmit(int sender, int bytes, double t, Delivery& out) noexcept {
  out.count = 0;
  out.start = out.end = t;
  const bool valid = sender >= 0 && sender < n_ && bytes >= 0 && std::isfinite(t);
  const int32_t slot = valid ? sched_[static_cast<std::size_t>(sender)].slotAt(t) : 0;
  out.verdict = valid ? check(sender, bytes, t, slot) : TxVerdict::Invalid;
  last_ = out.verdict;
  if (out.verdict != TxVerdict::Sent) {
    count(out.verdict);
    return out.verdict == TxVerdict::Invalid ? Status::InvalidArgument : Status::Rejected;
  }
  const auto i = static_cast<std::size_t>(sender);
  const double air = airTime(p_, bytes);
  out.end = t + air;
  busyUntil_[i] = out.end;
  lastWindow_[i] = sched_[i].window(slot);
  ++c_.sent;
  c_.bytes += static_cast<uint64_t>(bytes);
  c_.air_time_s += air;
  for (int r = 0; r < n_; ++r) {
    if (r == sender) continue;
    Pair& pr = pair(sender, r);
    const bool lost = drawLoss(pr);
    const double jitter = p_.jitter_s * pr.rng.uniform();  // drawn for lost copies too: streams stay aligned
    const int k = out.count++;
    out.receiver[static_cast<std::size_t>(k)] = r;
    out.lost[static_cast<std::size_t>(k)] = lost;
    ++c_.copies;
    if (lost) {
      ++c_.lost;
      ++(pr.lastLost ? c_.lost_in_burst : c_.loss_bursts);
      out.arrival[static_cast<std::size_t>(k)] = std::numeric_limits<double>::quiet_NaN();
    } else {
      ++c_.delivered;
      pr.lastArrival = std::max(out.end + p_.latency_s + jitter, pr.lastArrival);  // FIFO per sender
      out.arrival[static_cast<std::size_t>(k)] = pr.lastArrival;
    }
    pr.lastLost = lost;
  }
  return Status::Ok;
}

}  // namespace uvms::coop
