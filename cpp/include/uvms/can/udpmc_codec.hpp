// Wire format of python-can's `udp_multicast` interface (can/interfaces/udp_multicast/utils.py): one
// msgpack map per datagram, packed with use_bin_type=True, keys in this order:
//   timestamp (float64), arbitration_id (uint), is_extended_id, is_remote_frame, is_error_frame (bool),
//   channel (nil), dlc (uint), data (bin), is_fd, bitrate_switch, error_state_indicator (bool).
// Encoding and decoding use libmsgpuck, in caller-provided buffers: no allocation, no exceptions.
#pragma once
#include <cstddef>

#include "uvms/can/bus.hpp"

namespace uvms::can::udpmc {

// Largest datagram encode() produces (a classic frame with 8 bytes is about 170 bytes).
constexpr std::size_t kMaxDatagram = 256;

// Encode `frame` with `timestamp` (s). Returns the number of bytes written, 0 if `capacity` is too small
// or the frame is invalid (dlc > 8).
std::size_t encode(const Frame& frame, double timestamp, char* buffer, std::size_t capacity) noexcept;

enum class DecodeResult { Frame, ErrorFrame, FdFrame, Malformed };

// Decode one datagram. Keys may come in any order; unknown keys are skipped (forward compatible);
// missing arbitration_id/data is Malformed. CAN FD frames (is_fd true or dlc > 8) are reported as FdFrame
// and not returned. On ErrorFrame, `frame` holds what was decoded.
DecodeResult decode(const char* data, std::size_t size, Frame& frame) noexcept;

}  // namespace uvms::can::udpmc
