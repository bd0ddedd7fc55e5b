#include "uvms/coop/link.hpp"

#include <lcm/lcm.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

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
ModelMedium::ModelMedium(const LinkParams& p, int numAgents, double cycle_s, int queueCapacity)
    : model_(p, numAgents, cycle_s), queueCapacity_(queueCapacity) {
  if (queueCapacity < 1) throw std::invalid_argument("model link: queue capacity must be >= 1");
  endpoints_.assign(static_cast<std::size_t>(numAgents), nullptr);
}

ModelLink::ModelLink(ModelMedium& medium, int index)
    : medium_(medium), index_(index), inbox_(medium.queueCapacity_) {
  if (index < 0 || index >= medium.model_.numAgents())
    throw std::invalid_argument("model link: index must be in 0.." +
                                std::to_string(medium.model_.numAgents() - 1) + " (got " +
                                std::to_string(index) + ")");
  ModelLink*& slot = medium_.endpoints_[static_cast<std::size_t>(index)];
  if (slot != nullptr)
    throw std::invalid_argument("model link: index " + std::to_string(index) + " is taken");
  slot = this;
}

ModelLink::~ModelLink() {
  medium_.endpoints_[static_cast<std::size_t>(index_)] = nullptr;
}

Status ModelLink::send(const char* channel, const uint8_t* data, int size, double t) noexcept {
  if (size < 0 || size > kMaxMessageBytes) {
    ++counters_.dropped_oversize;
    return Status::InvalidArgument;
  }
  Delivery& d = medium_.delivery_;
  const Status s = medium_.model_.transmit(index_, size, t, d);
  last_ = d.verdict;
  if (!ok(s)) {
    if (d.verdict == TxVerdict::Busy)
      ++counters_.dropped_busy;
    else if (d.verdict == TxVerdict::Invalid)
      ++counters_.send_failed;
    else
      ++counters_.dropped_schedule;
    return s;
  }
  ++counters_.sent;
  counters_.bytes_sent += static_cast<uint64_t>(size);
  for (int k = 0; k < d.count; ++k) {
    const auto j = static_cast<std::size_t>(k);
    if (d.lost[j]) {
      ++counters_.lost;
      continue;
    }
    ModelLink* r = medium_.endpoints_[static_cast<std::size_t>(d.receiver[j])];
    if (r != nullptr && !r->inbox_.push(channel, data, size, d.arrival[j])) ++r->counters_.dropped_overflow;
  }
  return Status::Ok;
}

int ModelLink::receive(double t, MessageSink& sink) noexcept {
  int n = 0;
  while (inbox_.pop(t, sink)) ++n;
  counters_.received += static_cast<uint64_t>(n);
  return n;
}

}  // namespace uvms::coop
