#include "uvms/canopen/sdo_client.hpp"

namespace uvms::canopen {
namespace {

can::Frame request(std::uint8_t node, std::uint8_t cmd, std::uint16_t index, std::uint8_t sub,
                   std::uint32_t value) noexcept {
  can::Frame f;
  f.id = kSdoRxBase + node;
  f.dlc = 8;
  f.data[0] = cmd;
  f.data[1] = static_cast<std::uint8_t>(index & 0xFF);
  f.data[2] = static_cast<std::uint8_t>(index >> 8);
  f.data[3] = sub;
  for (int k = 0; k < 4; ++k) f.data[4 + k] = static_cast<std::uint8_t>(value >> (8 * k));
  return f;
}

std::uint32_t le32(const std::uint8_t* p) noexcept {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}

}  // namespace

Status SdoClient::startDownload(can::Bus& bus, const SdoWrite& w, double t) noexcept {
  if (state_ == State::Busy) return Status::Rejected;
  if (w.size != 1 && w.size != 2 && w.size != 4) return Status::InvalidArgument;
  // ccs = 1, expedited, size indicated, n = 4 - size unused bytes.
  const std::uint8_t cmd = static_cast<std::uint8_t>(0x23 | ((4 - w.size) << 2));
  std::uint32_t v = w.value;
  if (w.size < 4) v &= (1u << (8 * w.size)) - 1u;
  if (bus.send(request(node_id_, cmd, w.index, w.subindex, v)) != Status::Ok) return Status::Rejected;
  upload_ = false;
  index_ = w.index;
  subindex_ = w.subindex;
  deadline_ = t + timeout_;
  abort_code_ = 0;
  state_ = State::Busy;
  return Status::Ok;
}

Status SdoClient::startUpload(can::Bus& bus, std::uint16_t index, std::uint8_t subindex, double t) noexcept {
  if (state_ == State::Busy) return Status::Rejected;
  if (bus.send(request(node_id_, 0x40, index, subindex, 0)) != Status::Ok) return Status::Rejected;
  upload_ = true;
  index_ = index;
  subindex_ = subindex;
  deadline_ = t + timeout_;
  abort_code_ = 0;
  upload_value_ = 0;
  upload_size_ = 0;
  state_ = State::Busy;
  return Status::Ok;
}

bool SdoClient::onFrame(const can::Frame& f) noexcept {
  if (f.id != kSdoTxBase + node_id_ || (f.flags & can::Frame::kRemote) != 0) return false;
  if (state_ != State::Busy || f.dlc < 8) return true;  // ours, but unexpected or short: ignored
  const std::uint16_t index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
  if (index != index_ || f.data[3] != subindex_) return true;  // stale answer to an older request
  const std::uint8_t cmd = f.data[0];
  if (cmd == 0x80) {
    abort_code_ = le32(f.data + 4);
    state_ = State::Aborted;
  } else if (!upload_ && cmd == 0x60) {
    state_ = State::Done;
  } else if (upload_ && (cmd & 0xE0) == 0x40 && (cmd & 0x02) != 0) {
    const std::uint8_t size = (cmd & 0x01) ? static_cast<std::uint8_t>(4 - ((cmd >> 2) & 0x03)) : 4;
    std::uint32_t v = le32(f.data + 4);
    if (size < 4) v &= (1u << (8 * size)) - 1u;
    upload_value_ = v;
    upload_size_ = size;
    state_ = State::Done;
  } else {
    // Segmented upload or an unknown specifier: not supported by this client.
    abort_code_ = kSdoAbortBadCommand;
    state_ = State::Aborted;
  }
  return true;
}

void SdoClient::poll(can::Bus& bus, double t) noexcept {
  if (state_ != State::Busy || t < deadline_) return;
  abort_code_ = kSdoAbortTimeout;
  state_ = State::TimedOut;
  bus.send(request(node_id_, 0x80, index_, subindex_, kSdoAbortTimeout));
}

}  // namespace uvms::canopen
