#include "uvms/canopen/cia402.hpp"

namespace uvms::canopen::cia402 {

std::uint16_t DriveStateMachine::update(std::uint16_t statusword, bool enable) noexcept {
  state_ = decodeStatusword(statusword);
  if (state_ == State::Fault || state_ == State::FaultReactionActive) {
    if (state_ == State::Fault && reset_requested_) {
      // Bit 7 low for one cycle, then high: the rising edge resets the fault.
      if (reset_phase_ == 0) {
        reset_phase_ = 1;
        return kCwDisableVoltage;
      }
      if (reset_phase_ == 1) {
        reset_phase_ = 2;
        ++fault_resets_;
        return kCwFaultReset;
      }
      // The drive has not left Fault yet after the edge: keep bit 7 high (no new edge), one attempt only.
      reset_requested_ = false;
      reset_phase_ = 0;
      return kCwFaultReset;
    }
    reset_phase_ = 0;
    return kCwDisableVoltage;
  }
  reset_requested_ = false;  // nothing to reset (or the reset worked)
  reset_phase_ = 0;
  if (!enable) return kCwDisableVoltage;
  switch (state_) {
    case State::SwitchOnDisabled:
      return kCwShutdown;
    case State::ReadyToSwitchOn:
      return kCwSwitchOn;
    case State::SwitchedOn:
      return kCwEnableOperation;
    case State::OperationEnabled:
      return kCwEnableOperation;
    case State::QuickStopActive:
      return kCwDisableVoltage;  // back through SwitchOnDisabled
    case State::NotReadyToSwitchOn:
    case State::Unknown:
    default:
      return kCwDisableVoltage;
  }
}

}  // namespace uvms::canopen::cia402
