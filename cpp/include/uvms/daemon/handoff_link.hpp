// The cooperative agent's link inside uvmsd: a coop::Link over the lock-free hand-off queues between
// the control thread and the LCM I/O thread. send() copies the bytes into the outgoing queue (the I/O
// thread publishes them on LCM), receive() hands the bytes the I/O thread queued to the sink (the
// agent's Exchange, which validates them). Neither allocates, locks or blocks, so the exchange runs
// inside the fixed-rate cycle while LCM (which allocates per message) stays on the I/O thread.
#pragma once
#include "uvms/coop/link.hpp"
#include "uvms/daemon/handoff.hpp"

namespace uvms::daemon {

class HandoffLink final : public coop::Link {
 public:
  explicit HandoffLink(Handoff& handoff) : io_(handoff) {}
  Status send(const char* channel, const uint8_t* data, int size, double t) noexcept override;
  int receive(double t, coop::MessageSink& sink) noexcept override;

 private:
  Handoff& io_;
  ExchangeRecord scratch_;
};

}  // namespace uvms::daemon
