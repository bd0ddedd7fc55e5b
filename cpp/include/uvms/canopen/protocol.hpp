// CiA 301 protocol constants and small pure helpers (COB-IDs, NMT, SDO command specifiers, EMCY).
#pragma once
#include <cstdint>

namespace uvms::canopen {

// Function codes of the predefined connection set (COB-ID = function code + node id).
constexpr std::uint32_t kNmtCobId = 0x000;
constexpr std::uint32_t kSyncCobId = 0x080;
constexpr std::uint32_t kEmcyBase = 0x080;
constexpr std::uint32_t kTpdo1Base = 0x180;
constexpr std::uint32_t kRpdo1Base = 0x200;
constexpr std::uint32_t kTpdo2Base = 0x280;
constexpr std::uint32_t kRpdo2Base = 0x300;
constexpr std::uint32_t kSdoTxBase = 0x580;  // server -> client (responses)
constexpr std::uint32_t kSdoRxBase = 0x600;  // client -> server (requests)
constexpr std::uint32_t kHeartbeatBase = 0x700;

enum class NmtCommand : std::uint8_t {
  Start = 0x01,
  Stop = 0x02,
  EnterPreOperational = 0x80,
  ResetNode = 0x81,
  ResetCommunication = 0x82,
};

// NMT state as reported in heartbeat / boot-up messages.
enum class NmtState : std::uint8_t {
  BootUp = 0x00,
  Stopped = 0x04,
  Operational = 0x05,
  PreOperational = 0x7F,
  Unknown = 0xFF,  // nothing heard yet
};

constexpr const char* toString(NmtState s) noexcept {
  switch (s) {
    case NmtState::BootUp:
      return "boot-up";
    case NmtState::Stopped:
      return "stopped";
    case NmtState::Operational:
      return "operational";
    case NmtState::PreOperational:
      return "pre-operational";
    case NmtState::Unknown:
      return "unknown";
  }
  return "invalid";
}

// Decode a heartbeat byte (bit 7 is the toggle bit of node guarding and is ignored).
constexpr NmtState decodeNmtState(std::uint8_t b) noexcept {
  switch (b & 0x7F) {
    case 0x00:
      return NmtState::BootUp;
    case 0x04:
      return NmtState::Stopped;
    case 0x05:
      return NmtState::Operational;
    case 0x7F:
      return NmtState::PreOperational;
    default:
      return NmtState::Unknown;
  }
}

// One expedited SDO download (write of 1, 2 or 4 bytes) of the start-up configuration.
struct SdoWrite {
  std::uint16_t index = 0;
  std::uint8_t subindex = 0;
  std::uint8_t size = 0;    // bytes: 1, 2 or 4
  std::uint32_t value = 0;  // little-endian on the wire; signed values as two's complement
};

// PDO mapping entry value for 0x16xx / 0x1Axx: (index << 16) | (subindex << 8) | bit length.
constexpr std::uint32_t pdoMapping(std::uint16_t index, std::uint8_t subindex, std::uint8_t bits) noexcept {
  return (static_cast<std::uint32_t>(index) << 16) | (static_cast<std::uint32_t>(subindex) << 8) | bits;
}

constexpr std::uint32_t kCobIdInvalid = 0x80000000u;  // bit 31 of a PDO COB-ID: PDO disabled

// SDO abort codes used by the client itself.
constexpr std::uint32_t kSdoAbortTimeout = 0x05040000u;     // SDO protocol timed out
constexpr std::uint32_t kSdoAbortBadCommand = 0x05040001u;  // unknown/invalid command specifier

}  // namespace uvms::canopen
