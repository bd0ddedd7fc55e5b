// CiA 402 (drives and motion control) device state machine, seen from the master: decoding of the
// statusword and the controlword that moves a drive one step towards the wanted state.
#pragma once
#include <cstdint>

namespace uvms::canopen::cia402 {

// Object dictionary entries of the profile used by the drivers.
constexpr std::uint16_t kControlword = 0x6040;          // UNSIGNED16
constexpr std::uint16_t kStatusword = 0x6041;           // UNSIGNED16
constexpr std::uint16_t kModesOfOperation = 0x6060;     // INTEGER8
constexpr std::uint16_t kModesDisplay = 0x6061;         // INTEGER8
constexpr std::uint16_t kPositionActual = 0x6064;       // INTEGER32, position units (counts)
constexpr std::uint16_t kVelocityActual = 0x606C;       // INTEGER32, velocity units
constexpr std::uint16_t kTargetVelocity = 0x60FF;       // INTEGER32, velocity units
constexpr std::uint16_t kInterpolationPeriod = 0x60C2;  // :01 UNSIGNED8 value, :02 INTEGER8 index (10^x s)
constexpr std::uint16_t kErrorCode = 0x603F;            // UNSIGNED16

constexpr std::int8_t kModeCyclicSyncPosition = 8;
constexpr std::int8_t kModeCyclicSyncVelocity = 9;

enum class State : std::uint8_t {
  NotReadyToSwitchOn,
  SwitchOnDisabled,
  ReadyToSwitchOn,
  SwitchedOn,
  OperationEnabled,
  QuickStopActive,
  FaultReactionActive,
  Fault,
  Unknown,  // no statusword received yet
};

constexpr const char* toString(State s) noexcept {
  switch (s) {
    case State::NotReadyToSwitchOn:
      return "not ready to switch on";
    case State::SwitchOnDisabled:
      return "switch on disabled";
    case State::ReadyToSwitchOn:
      return "ready to switch on";
    case State::SwitchedOn:
      return "switched on";
    case State::OperationEnabled:
      return "operation enabled";
    case State::QuickStopActive:
      return "quick stop active";
    case State::FaultReactionActive:
      return "fault reaction active";
    case State::Fault:
      return "fault";
    case State::Unknown:
      return "unknown";
  }
  return "invalid";
}

// Statusword bit patterns (CiA 402 table "state coding").
constexpr State decodeStatusword(std::uint16_t sw) noexcept {
  if ((sw & 0x4F) == 0x00) return State::NotReadyToSwitchOn;
  if ((sw & 0x4F) == 0x40) return State::SwitchOnDisabled;
  if ((sw & 0x6F) == 0x21) return State::ReadyToSwitchOn;
  if ((sw & 0x6F) == 0x23) return State::SwitchedOn;
  if ((sw & 0x6F) == 0x27) return State::OperationEnabled;
  if ((sw & 0x6F) == 0x07) return State::QuickStopActive;
  if ((sw & 0x4F) == 0x0F) return State::FaultReactionActive;
  if ((sw & 0x4F) == 0x08) return State::Fault;
  return State::Unknown;
}

// Controlword commands.
constexpr std::uint16_t kCwShutdown = 0x0006;
constexpr std::uint16_t kCwSwitchOn = 0x0007;
constexpr std::uint16_t kCwEnableOperation = 0x000F;
constexpr std::uint16_t kCwDisableVoltage = 0x0000;
constexpr std::uint16_t kCwQuickStop = 0x0002;
constexpr std::uint16_t kCwDisableOperation = 0x0007;
constexpr std::uint16_t kCwFaultReset = 0x0080;  // acts on the rising edge of bit 7

// Master-side state machine of one drive: each cycle, given the last statusword, gives the controlword
// that moves the drive towards OperationEnabled (enable == true) or SwitchOnDisabled (enable == false).
// A fault is left only on request (requestFaultReset): the controlword goes 0x0000 for one cycle, then
// 0x0080 (rising edge), then back to the enable sequence. No allocation, no exceptions.
class DriveStateMachine {
 public:
  void requestFaultReset() noexcept { reset_requested_ = true; }
  // Returns the controlword for this cycle.
  std::uint16_t update(std::uint16_t statusword, bool enable) noexcept;
  State state() const noexcept { return state_; }
  std::uint32_t faultResets() const noexcept { return fault_resets_; }  // reset edges sent so far

 private:
  State state_ = State::Unknown;
  bool reset_requested_ = false;
  std::uint8_t reset_phase_ = 0;  // 0 idle, 1 sent 0x0000, 2 sent 0x0080
  std::uint32_t fault_resets_ = 0;
};

}  // namespace uvms::canopen::cia402
