#include "uvms/daemon/handoff_link.hpp"

#include <cstring>

namespace uvms::daemon {

Status HandoffLink::send(const char* channel, const uint8_t* data, int size, double t) noexcept {
  (void)t;
  const std::size_t n = channel ? std::strlen(channel) : sizeof(scratch_.channel);
  if (n >= sizeof(scratch_.channel) || size < 0 || size > coop::kMaxMessageBytes || (size > 0 && !data)) {
    ++counters_.dropped_oversize;
    return Status::InvalidArgument;
  }
  std::memcpy(scratch_.channel, channel, n + 1);
  if (size > 0) std::memcpy(scratch_.data, data, std::size_t(size));
  scratch_.size = size;
  if (!io_.exchange_out.push(scratch_)) {
    ++counters_.dropped_overflow;
    ++counters_.send_failed;
    return Status::Stale;
  }
  ++counters_.sent;
  counters_.bytes_sent += std::uint64_t(size);
  return Status::Ok;
}

int HandoffLink::receive(double t, coop::MessageSink& sink) noexcept {
  (void)t;
  int n = 0;
  while (io_.exchange_in.pop(scratch_)) {
    scratch_.channel[sizeof(scratch_.channel) - 1] = '\0';
    sink.onMessage(scratch_.channel, scratch_.data, scratch_.size);
    ++counters_.received;
    ++n;
  }
  return n;
}

}  // namespace uvms::daemon
