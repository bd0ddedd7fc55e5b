#include "uvms/coop/link.hpp"

#include <lcm/lcm.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace uvms::coop {

// ---------------------------------------------------------------------------------------------------
ByteQueue::ByteQueue(int capacity) {
  if (capacity < 1) throw std::invalid_argument("coop link: queue capacity must be >= 1");
  records_.resize(static_cast<std::size_t>(capacity));
}

bool ByteQueue::push(const char* channel, const uint8_t* data, int size, double deliverAt) noexcept {
  if (count_ >= capacity() || size < 0 || size > kMaxMessageBytes || channel == nullptr) return false;
  const std::size_t len = std::strlen(channel);
  if (len >= 64) return false;
  for (Record& r : records_) {
    if (r.used) continue;
    std::memcpy(r.channel.data(), channel, len + 1);
    if (size > 0) std::memcpy(r.data.data(), data, static_cast<std::size_t>(size));
    r.size = size;
    r.deliverAt = deliverAt;
    r.order = next_++;
    r.used = true;
    ++count_;
    return true;
  }
  return false;
}

bool ByteQueue::pop(double t, MessageSink& sink) noexcept {
  Record* best = nullptr;
  for (Record& r : records_) {
    if (!r.used || r.deliverAt > t) continue;
    if (best == nullptr || r.deliverAt < best->deliverAt ||
        (r.deliverAt == best->deliverAt && r.order < best->order))
      best = &r;
  }
  if (best == nullptr) return false;
  best->used = false;
  --count_;
  sink.onMessage(best->channel.data(), best->data.data(), best->size);
  return true;
}

// ---------------------------------------------------------------------------------------------------
LcmBus::LcmBus(const std::string& url, const std::string& subscribePattern) : url_(url) {
  lcm_ = lcm_create(url.c_str());
  if (lcm_ == nullptr)
    throw std::runtime_error("coop link: cannot create LCM instance for URL '" + url + "'");
  sub_ = lcm_subscribe(
      lcm_, subscribePattern.c_str(),
      [](const lcm_recv_buf_t* rbuf, const char* channel, void* user) { LcmBus::onLcm(rbuf, channel, user); },
      this);
  if (sub_ == nullptr) {
    lcm_destroy(lcm_);
    throw std::runtime_error("coop link: cannot subscribe to '" + subscribePattern + "' on '" + url + "'");
  }
}

LcmBus::~LcmBus() {
  if (lcm_ != nullptr) {
    lcm_unsubscribe(lcm_, static_cast<lcm_subscription_t*>(sub_));
    lcm_destroy(lcm_);
  }
}

void LcmBus::onLcm(const void* rbufv, const char* channel, void* user) noexcept {
  auto* self = static_cast<LcmBus*>(user);
  const auto* rbuf = static_cast<const lcm_recv_buf_t*>(rbufv);
  ++self->dispatched_;
  for (LcmLink* l : self->endpoints_)
    l->deliver(channel, static_cast<const uint8_t*>(rbuf->data), static_cast<int>(rbuf->data_size));
}

int LcmBus::pump() noexcept {
  int n = 0;
  // lcm_handle_timeout(0) returns > 0 when it dispatched a message, 0 when nothing was ready.
  while (lcm_handle_timeout(lcm_, 0) > 0) ++n;
  return n;
}

Status LcmBus::publish(const char* channel, const uint8_t* data, int size) noexcept {
  if (size < 0) return Status::InvalidArgument;
  return lcm_publish(lcm_, channel, data, static_cast<unsigned>(size)) == 0 ? Status::Ok
                                                                            : Status::DeviceFault;
}

void LcmBus::attach(LcmLink* l) {
  endpoints_.push_back(l);
}
void LcmBus::detach(LcmLink* l) noexcept {
  endpoints_.erase(std::remove(endpoints_.begin(), endpoints_.end(), l), endpoints_.end());
}

LcmLink::LcmLink(LcmBus& bus, int queueCapacity) : bus_(bus), queue_(queueCapacity) {
  bus_.attach(this);
}
LcmLink::~LcmLink() {
  bus_.detach(this);
}

void LcmLink::deliver(const char* channel, const uint8_t* data, int size) noexcept {
  if (size > kMaxMessageBytes) {
    ++counters_.dropped_oversize;
    return;
  }
  if (!queue_.push(channel, data, size, 0.0)) ++counters_.dropped_overflow;
}

Status LcmLink::send(const char* channel, const uint8_t* data, int size, double /*t*/) noexcept {
  const Status s = bus_.publish(channel, data, size);
  if (ok(s)) {
    ++counters_.sent;
    counters_.bytes_sent += static_cast<uint64_t>(size);
  } else {
    ++counters_.send_failed;
  }
  return s;
}

int LcmLink::receive(double t, MessageSink& sink) noexcept {
  bus_.pump();
  int n = 0;
  while (queue_.pop(t, sink)) ++n;
  counters_.received += static_cast<uint64_t>(n);
  return n;
}

// ---------------------------------------------------------------------------------------------------
AcousticMedium::AcousticMedium(const AcousticParams& p) : p_(p), state_(p.seed) {
  if (!(p.latency_s >= 0.0) || !std::isfinite(p.latency_s))
    throw std::invalid_argument("acoustic link: latency_s must be finite and >= 0");
  if (!(p.bitrate_bps >= 0.0) || !std::isfinite(p.bitrate_bps))
    throw std::invalid_argument("acoustic link: bitrate_bps must be finite and >= 0 (0 = unlimited)");
  if (!(p.loss_probability >= 0.0 && p.loss_probability < 1.0))
    throw std::invalid_argument("acoustic link: loss_probability must be in [0, 1)");
  if (p.queue_capacity < 1) throw std::invalid_argument("acoustic link: queue_capacity must be >= 1");
}

double AcousticMedium::uniform() noexcept {
  // splitmix64: deterministic, platform independent.
  uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  z ^= z >> 31;
  return static_cast<double>(z >> 11) * (1.0 / 9007199254740992.0);
}

AcousticLink::AcousticLink(AcousticMedium& medium) : medium_(medium), inbox_(medium.params().queue_capacity) {
  medium_.endpoints_.push_back(this);
}

AcousticLink::~AcousticLink() {
  auto& e = medium_.endpoints_;
  e.erase(std::remove(e.begin(), e.end(), this), e.end());
}

Status AcousticLink::send(const char* channel, const uint8_t* data, int size, double t) noexcept {
  if (size < 0 || size > kMaxMessageBytes) {
    ++counters_.dropped_oversize;
    return Status::InvalidArgument;
  }
  const AcousticParams& p = medium_.params();
  // Tolerance of a microsecond against rounding of accumulated cycle times.
  if (txFreeAt_ > t + 1e-6) {
    ++counters_.dropped_busy;
    return Status::Rejected;
  }
  const double airtime = p.bitrate_bps > 0.0 ? 8.0 * size / p.bitrate_bps : 0.0;
  txFreeAt_ = t + airtime;
  ++counters_.sent;
  counters_.bytes_sent += static_cast<uint64_t>(size);
  const double arrival = t + airtime + p.latency_s;
  // One loss draw per message (broadcast: all receivers lose it together), independent of receivers'
  // order so that results are deterministic.
  if (p.loss_probability > 0.0 && medium_.uniform() < p.loss_probability) {
    ++counters_.lost;
    return Status::Ok;
  }
  for (AcousticLink* r : medium_.endpoints_) {
    if (r == this) continue;
    if (!r->inbox_.push(channel, data, size, arrival)) ++r->counters_.dropped_overflow;
  }
  return Status::Ok;
}

int AcousticLink::receive(double t, MessageSink& sink) noexcept {
  int n = 0;
  while (inbox_.pop(t, sink)) ++n;
  counters_.received += static_cast<uint64_t>(n);
  return n;
}

}  // namespace uvms::coop
