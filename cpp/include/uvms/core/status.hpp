// Status codes for everything that runs in the control cycle. The hot path never throws: it returns
// one of these and leaves its outputs in a defined safe state (zero velocities).
#pragma once

namespace uvms {

enum class Status : int {
  Ok = 0,
  NonFiniteInput,   // NaN or Inf in an input; outputs were zeroed
  SizeMismatch,     // an input does not have the size fixed at configuration
  NotConfigured,    // the object was used before being configured
  InvalidArgument,  // an argument is out of its admissible range
  UnknownName,      // a name (action, task, level) was not found
  Stale,            // an input is older than its timeout
  DeviceFault,      // a drive or device reported a fault / heartbeat lost
  Timeout,          // an operation did not complete in time
  Rejected,         // a message was malformed, duplicated, out of order or foreign
};

constexpr const char* toString(Status s) noexcept {
  switch (s) {
    case Status::Ok:
      return "ok";
    case Status::NonFiniteInput:
      return "non-finite input";
    case Status::SizeMismatch:
      return "size mismatch";
    case Status::NotConfigured:
      return "not configured";
    case Status::InvalidArgument:
      return "invalid argument";
    case Status::UnknownName:
      return "unknown name";
    case Status::Stale:
      return "stale input";
    case Status::DeviceFault:
      return "device fault";
    case Status::Timeout:
      return "timeout";
    case Status::Rejected:
      return "rejected";
  }
  return "unknown status";
}

inline bool ok(Status s) noexcept {
  return s == Status::Ok;
}

}  // namespace uvms
