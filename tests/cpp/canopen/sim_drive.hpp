// Test doubles for the CANopen master: an in-memory CAN bus (fixed-size rings, no allocation in
// send/receive) and a scripted CiA 402 drive that answers on it like a real node (NMT, expedited SDO
// server storing the object dictionary, heartbeat, PDOs on SYNC per the mapping written by SDO, EMCY).
#pragma once
#include <array>
#include <cstdint>
#include <cstring>
#include <map>
#include <utility>
#include <vector>

#include "uvms/can/bus.hpp"
#include "uvms/canopen/cia402.hpp"
#include "uvms/canopen/protocol.hpp"

namespace uvms::testing {

// A shared medium with N attached endpoints; every frame sent by one endpoint is queued to all others.
class MemMedium {
 public:
  static constexpr std::size_t kCap = 4096;
  struct Ring {
    std::array<can::Frame, kCap> f;
    std::size_t head = 0, tail = 0;
    std::uint64_t dropped = 0;
    bool push(const can::Frame& x) {
      if (tail - head >= kCap) {
        ++dropped;
        return false;
      }
      f[tail++ % kCap] = x;
      return true;
    }
    bool pop(can::Frame& x) {
      if (head == tail) return false;
      x = f[head++ % kCap];
      return true;
    }
  };
  std::vector<Ring*> rings;
  std::vector<can::Frame> log;  // every frame, in order (written only when logging is on)
  bool logging = false;
};

class MemBus final : public can::Bus {
 public:
  explicit MemBus(MemMedium& m) : Bus("mem:"), m_(m) { m_.rings.push_back(&ring_); }
  Status send(const can::Frame& f) noexcept override {
    if (f.dlc > 8) return Status::InvalidArgument;
    if (fail_sends) {
      ++counters_.tx_dropped;
      return Status::Rejected;
    }
    for (auto* r : m_.rings)
      if (r != &ring_) r->push(f);
    if (m_.logging) m_.log.push_back(f);
    ++counters_.tx_frames;
    return Status::Ok;
  }
  bool receive(can::Frame& f) noexcept override {
    if (!ring_.pop(f)) return false;
    ++counters_.rx_frames;
    return true;
  }
  int fd() const noexcept override { return -1; }
  bool fail_sends = false;
  std::uint64_t overflowed() const { return ring_.dropped; }

 private:
  MemMedium& m_;
  MemMedium::Ring ring_;
};

// A CiA 402 CSV drive with first-order-free (ideal) velocity tracking: position += v * dt at each SYNC.
class SimDrive {
 public:
  SimDrive(MemMedium& m, std::uint8_t id) : bus_(m), id_(id) {
    od_[{0x1000, 0}] = 0x00020192;  // CiA 402 drive
    od_[{0x1017, 0}] = 0;
  }
  std::uint8_t id() const { return id_; }

  // Fault hooks and knobs.
  bool heartbeat = true;          // false: stop producing heartbeats
  bool respond_sdo = true;        // false: ignore SDO requests (client times out)
  std::uint16_t abort_index = 0;  // abort writes to this index with abort_code
  std::uint32_t abort_code = 0x06020000;
  double sync_period = 0.01;  // s, for position integration
  std::int32_t position = 1000;
  std::int32_t velocity = 0;
  std::vector<std::uint16_t> controlwords;  // every controlword applied, in order
  int sdo_requests = 0;

  void boot() {
    nmt_ = canopen::NmtState::PreOperational;
    send(canopen::kHeartbeatBase + id_, {0x00});
  }
  void raiseFault(std::uint16_t emcy_code) {
    state_ = canopen::cia402::State::Fault;
    emcy(emcy_code, 0x01);
  }
  void emcy(std::uint16_t code, std::uint8_t reg) {
    send(canopen::kEmcyBase + id_,
         {static_cast<std::uint8_t>(code & 0xFF), static_cast<std::uint8_t>(code >> 8), reg, 0, 0, 0, 0, 0});
  }
  void sendRaw(const can::Frame& f) { bus_.send(f); }
  canopen::NmtState nmt() const { return nmt_; }
  canopen::cia402::State state() const { return state_; }
  std::uint32_t od(std::uint16_t index, std::uint8_t sub) const {
    auto it = od_.find({index, sub});
    return it == od_.end() ? 0xDEADBEEF : it->second;
  }
  std::int32_t target() const { return target_; }

  // Process everything pending and produce heartbeats up to time t.
  void step(double t) {
    can::Frame f;
    while (bus_.receive(f)) handle(f);
    const std::uint32_t hb = od(0x1017, 0);
    if (heartbeat && hb != 0 && hb != 0xDEADBEEF && t - last_hb_ >= 1e-3 * hb) {
      last_hb_ = t;
      send(canopen::kHeartbeatBase + id_, {static_cast<std::uint8_t>(nmt_)});
    }
  }

 private:
  void send(std::uint32_t id, std::initializer_list<std::uint8_t> bytes) {
    can::Frame f;
    f.id = id;
    f.dlc = static_cast<std::uint8_t>(bytes.size());
    std::size_t i = 0;
    for (auto b : bytes) f.data[i++] = b;
    bus_.send(f);
  }
  void handle(const can::Frame& f) {
    if (f.id == canopen::kNmtCobId && f.dlc == 2 && (f.data[1] == 0 || f.data[1] == id_)) {
      switch (f.data[0]) {
        case 0x01:
          nmt_ = canopen::NmtState::Operational;
          break;
        case 0x02:
          nmt_ = canopen::NmtState::Stopped;
          break;
        case 0x80:
          nmt_ = canopen::NmtState::PreOperational;
          break;
        case 0x81:
        case 0x82:
          od_.erase({0x1017, 0});
          od_[{0x1017, 0}] = 0;
          state_ = canopen::cia402::State::SwitchOnDisabled;
          boot();
          break;
      }
      return;
    }
    if (f.id == canopen::kSdoRxBase + id_) {
      ++sdo_requests;
      if (!respond_sdo) return;
      const std::uint16_t index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
      const std::uint8_t sub = f.data[3];
      const std::uint8_t cmd = f.data[0];
      can::Frame r;
      r.id = canopen::kSdoTxBase + id_;
      r.dlc = 8;
      r.data[1] = f.data[1];
      r.data[2] = f.data[2];
      r.data[3] = sub;
      if ((cmd & 0xE0) == 0x20) {
        if (index == abort_index) {
          r.data[0] = 0x80;
          for (int k = 0; k < 4; ++k) r.data[4 + k] = static_cast<std::uint8_t>(abort_code >> (8 * k));
        } else {
          const int n = (cmd & 0x01) ? 4 - ((cmd >> 2) & 3) : 4;
          std::uint32_t v = 0;
          for (int k = 0; k < n; ++k) v |= static_cast<std::uint32_t>(f.data[4 + k]) << (8 * k);
          od_[{index, sub}] = v;
          r.data[0] = 0x60;
        }
      } else if (cmd == 0x40) {
        const std::uint32_t v = od(index, sub);
        r.data[0] = 0x43;
        for (int k = 0; k < 4; ++k) r.data[4 + k] = static_cast<std::uint8_t>(v >> (8 * k));
      } else {
        return;  // abort from the client
      }
      bus_.send(r);
      return;
    }
    if (nmt_ != canopen::NmtState::Operational) return;
    if (f.id == (od(0x1400, 1) & 0x7FF) && !(od(0x1400, 1) & 0x80000000u) && f.dlc == 6) {
      pending_cw_ = static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8));
      std::uint32_t u = 0;
      for (int k = 0; k < 4; ++k) u |= static_cast<std::uint32_t>(f.data[2 + k]) << (8 * k);
      std::memcpy(&pending_target_, &u, 4);
      have_pending_ = true;
      return;
    }
    if (f.id == canopen::kSyncCobId) onSync();
  }
  void applyControlword(std::uint16_t cw) {
    using canopen::cia402::State;
    controlwords.push_back(cw);
    const bool edge = (cw & 0x80) && !(last_cw_ & 0x80);
    last_cw_ = cw;
    if (state_ == State::Fault) {
      if (edge) state_ = State::SwitchOnDisabled;
      return;
    }
    if ((cw & 0x02) == 0) {  // disable voltage
      state_ = State::SwitchOnDisabled;
      return;
    }
    if ((cw & 0x0F) == 0x06)
      state_ = State::ReadyToSwitchOn;
    else if ((cw & 0x0F) == 0x07 && state_ != State::SwitchOnDisabled)
      state_ = State::SwitchedOn;
    else if ((cw & 0x0F) == 0x0F && (state_ == State::SwitchedOn || state_ == State::OperationEnabled))
      state_ = State::OperationEnabled;
  }
  std::uint16_t statusword() const {
    using canopen::cia402::State;
    switch (state_) {
      case State::SwitchOnDisabled:
        return 0x0240;
      case State::ReadyToSwitchOn:
        return 0x0221;
      case State::SwitchedOn:
        return 0x0223;
      case State::OperationEnabled:
        return 0x0227;
      case State::Fault:
        return 0x0208;
      default:
        return 0x0000;
    }
  }
  void onSync() {
    if (have_pending_) {
      applyControlword(pending_cw_);
      target_ = pending_target_;
      have_pending_ = false;
    }
    velocity = state_ == canopen::cia402::State::OperationEnabled ? target_ : 0;
    position += static_cast<std::int32_t>(velocity * sync_period);
    const std::uint32_t t1 = od(0x1800, 1);
    if (!(t1 & 0x80000000u) && t1 != 0xDEADBEEF) {
      const std::uint16_t sw = statusword();
      std::uint32_t p;
      std::memcpy(&p, &position, 4);
      send(t1 & 0x7FF, {static_cast<std::uint8_t>(sw), static_cast<std::uint8_t>(sw >> 8),
                        static_cast<std::uint8_t>(p), static_cast<std::uint8_t>(p >> 8),
                        static_cast<std::uint8_t>(p >> 16), static_cast<std::uint8_t>(p >> 24)});
    }
    const std::uint32_t t2 = od(0x1801, 1);
    if (!(t2 & 0x80000000u) && t2 != 0xDEADBEEF) {
      std::uint32_t v;
      std::memcpy(&v, &velocity, 4);
      send(t2 & 0x7FF, {static_cast<std::uint8_t>(v), static_cast<std::uint8_t>(v >> 8),
                        static_cast<std::uint8_t>(v >> 16), static_cast<std::uint8_t>(v >> 24)});
    }
  }

  MemBus bus_;
  std::uint8_t id_;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> od_;
  canopen::NmtState nmt_ = canopen::NmtState::PreOperational;
  canopen::cia402::State state_ = canopen::cia402::State::SwitchOnDisabled;
  double last_hb_ = -1e9;
  std::uint16_t pending_cw_ = 0, last_cw_ = 0;
  std::int32_t pending_target_ = 0, target_ = 0;
  bool have_pending_ = false;
};

}  // namespace uvms::testing
