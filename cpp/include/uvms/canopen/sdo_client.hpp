// Expedited SDO client (CiA 301 7.2.4): one transfer in flight at a time towards one server, as a
// non-blocking state machine: start a transfer, feed it the server's responses (onFrame), poll it with the
// current time for timeouts. No allocation, no exceptions.
#pragma once
#include <cstdint>

#include "uvms/can/bus.hpp"
#include "uvms/canopen/protocol.hpp"

namespace uvms::canopen {

class SdoClient {
 public:
  enum class State : std::uint8_t { Idle, Busy, Done, Aborted, TimedOut };

  SdoClient() = default;
  SdoClient(std::uint8_t node_id, double timeout) noexcept : node_id_(node_id), timeout_(timeout) {}

  // Start an expedited download (write). Returns InvalidArgument for size not in {1,2,4}, Rejected if a
  // transfer is in flight or the request could not be queued on the bus.
  Status startDownload(can::Bus& bus, const SdoWrite& w, double t) noexcept;
  // Start an expedited upload (read of <= 4 bytes).
  Status startUpload(can::Bus& bus, std::uint16_t index, std::uint8_t subindex, double t) noexcept;

  // Feed a received frame; returns true when it was this server's response (COB-ID 0x580 + id).
  bool onFrame(const can::Frame& f) noexcept;
  // Check the timeout (sends an abort to the server when it fires).
  void poll(can::Bus& bus, double t) noexcept;

  State state() const noexcept { return state_; }
  bool busy() const noexcept { return state_ == State::Busy; }
  std::uint32_t abortCode() const noexcept { return abort_code_; }      // server's or ours (timeout)
  std::uint32_t uploadValue() const noexcept { return upload_value_; }  // valid after an upload is Done
  std::uint8_t uploadSize() const noexcept { return upload_size_; }
  // Back to Idle (after Done / Aborted / TimedOut was consumed).
  void clear() noexcept {
    if (state_ != State::Busy) state_ = State::Idle;
  }

 private:
  std::uint8_t node_id_ = 0;
  double timeout_ = 0.05;
  State state_ = State::Idle;
  bool upload_ = false;
  std::uint16_t index_ = 0;
  std::uint8_t subindex_ = 0;
  double deadline_ = 0.0;
  std::uint32_t abort_code_ = 0;
  std::uint32_t upload_value_ = 0;
  std::uint8_t upload_size_ = 0;
};

}  // namespace uvms::canopen
