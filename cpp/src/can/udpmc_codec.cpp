// python-can udp_multicast wire format with libmsgpuck (the only translation unit defining MP_SOURCE).
#define MP_SOURCE 1
#include "uvms/can/udpmc_codec.hpp"

#include <msgpuck.h>

#include <cstring>

namespace uvms::can::udpmc {
namespace {

char* key(char* p, const char* k) noexcept {
  return mp_encode_str(p, k, static_cast<std::uint32_t>(std::strlen(k)));
}

bool keyIs(const char* k, std::uint32_t len, const char* want) noexcept {
  return std::strlen(want) == len && std::memcmp(k, want, len) == 0;
}

// Numbers may arrive as any msgpack number type (python packs int/float/bool by value).
bool readNumber(const char** p, double& out) noexcept {
  switch (mp_typeof(**p)) {
    case MP_UINT:
      out = static_cast<double>(mp_decode_uint(p));
      return true;
    case MP_INT:
      out = static_cast<double>(mp_decode_int(p));
      return true;
    case MP_FLOAT:
      out = static_cast<double>(mp_decode_float(p));
      return true;
    case MP_DOUBLE:
      out = mp_decode_double(p);
      return true;
    default:
      return false;
  }
}

bool readUint(const char** p, std::uint64_t& out) noexcept {
  if (mp_typeof(**p) == MP_UINT) {
    out = mp_decode_uint(p);
    return true;
  }
  if (mp_typeof(**p) == MP_INT) {
    const std::int64_t v = mp_decode_int(p);
    if (v < 0) return false;
    out = static_cast<std::uint64_t>(v);
    return true;
  }
  return false;
}

bool readBool(const char** p, bool& out) noexcept {
  const mp_type t = mp_typeof(**p);
  if (t == MP_BOOL) {
    out = mp_decode_bool(p);
    return true;
  }
  if (t == MP_NIL) {
    mp_decode_nil(p);
    out = false;
    return true;
  }
  std::uint64_t v = 0;
  if (!readUint(p, v)) return false;
  out = v != 0;
  return true;
}

}  // namespace

std::size_t encode(const Frame& frame, double timestamp, char* buffer, std::size_t capacity) noexcept {
  if (frame.dlc > 8 || capacity < kMaxDatagram) return 0;
  const bool remote = (frame.flags & Frame::kRemote) != 0;
  const std::uint32_t n = remote ? 0u : frame.dlc;  // python-can: remote frames carry no data
  char* p = buffer;
  p = mp_encode_map(p, 11);
  p = key(p, "timestamp");
  p = mp_encode_double(p, timestamp);
  p = key(p, "arbitration_id");
  p = mp_encode_uint(p, frame.id);
  p = key(p, "is_extended_id");
  p = mp_encode_bool(p, (frame.flags & Frame::kExtended) != 0);
  p = key(p, "is_remote_frame");
  p = mp_encode_bool(p, remote);
  p = key(p, "is_error_frame");
  p = mp_encode_bool(p, (frame.flags & Frame::kError) != 0);
  p = key(p, "channel");
  p = mp_encode_nil(p);
  p = key(p, "dlc");
  p = mp_encode_uint(p, frame.dlc);
  p = key(p, "data");
  p = mp_encode_bin(p, reinterpret_cast<const char*>(frame.data), n);
  p = key(p, "is_fd");
  p = mp_encode_bool(p, false);
  p = key(p, "bitrate_switch");
  p = mp_encode_bool(p, false);
  p = key(p, "error_state_indicator");
  p = mp_encode_bool(p, false);
  return static_cast<std::size_t>(p - buffer);
}

DecodeResult decode(const char* data, std::size_t size, Frame& frame) noexcept {
  if (data == nullptr || size == 0) return DecodeResult::Malformed;
  const char* end = data + size;
  const char* check = data;
  if (mp_check(&check, end) != 0 || check != end) return DecodeResult::Malformed;  // one complete object
  const char* p = data;
  if (mp_typeof(*p) != MP_MAP) return DecodeResult::Malformed;
  const std::uint32_t entries = mp_decode_map(&p);

  Frame f;
  bool have_id = false, have_data = false, have_dlc = false;
  bool extended = false, remote = false, error = false, fd = false;
  std::uint64_t dlc = 0;
  std::uint32_t data_len = 0;
  for (std::uint32_t i = 0; i < entries; ++i) {
    if (mp_typeof(*p) != MP_STR) return DecodeResult::Malformed;
    std::uint32_t klen = 0;
    const char* k = mp_decode_str(&p, &klen);
    bool ok = true;
    if (keyIs(k, klen, "timestamp")) {
      ok = readNumber(&p, f.timestamp);
    } else if (keyIs(k, klen, "arbitration_id")) {
      std::uint64_t id = 0;
      ok = readUint(&p, id) && id <= 0x1FFFFFFFu;
      f.id = static_cast<std::uint32_t>(id);
      have_id = ok;
    } else if (keyIs(k, klen, "is_extended_id")) {
      ok = readBool(&p, extended);
    } else if (keyIs(k, klen, "is_remote_frame")) {
      ok = readBool(&p, remote);
    } else if (keyIs(k, klen, "is_error_frame")) {
      ok = readBool(&p, error);
    } else if (keyIs(k, klen, "is_fd")) {
      ok = readBool(&p, fd);
    } else if (keyIs(k, klen, "dlc")) {
      ok = readUint(&p, dlc);
      have_dlc = ok;
    } else if (keyIs(k, klen, "data")) {
      const mp_type t = mp_typeof(*p);
      if (t == MP_BIN || t == MP_STR) {
        const char* bytes = mp_decode_strbin(&p, &data_len);
        if (data_len > 64) return DecodeResult::Malformed;
        std::memcpy(f.data, bytes, data_len > 8 ? 8 : data_len);
        have_data = true;
      } else if (t == MP_ARRAY) {  // data packed as a list of ints
        data_len = mp_decode_array(&p);
        if (data_len > 64) return DecodeResult::Malformed;
        for (std::uint32_t j = 0; j < data_len; ++j) {
          std::uint64_t b = 0;
          if (!readUint(&p, b) || b > 255) return DecodeResult::Malformed;
          if (j < 8) f.data[j] = static_cast<std::uint8_t>(b);
        }
        have_data = true;
      } else if (t == MP_NIL) {
        mp_decode_nil(&p);
        data_len = 0;
        have_data = true;
      } else {
        ok = false;
      }
    } else {
      mp_next(&p);  // channel, bitrate_switch, error_state_indicator, future keys
    }
    if (!ok) return DecodeResult::Malformed;
  }
  if (!have_id || !have_data) return DecodeResult::Malformed;
  if (!have_dlc) dlc = data_len;
  if (fd || dlc > 8 || data_len > 8) return DecodeResult::FdFrame;
  if (!remote && dlc != data_len) return DecodeResult::Malformed;
  if (!extended && f.id > 0x7FFu) return DecodeResult::Malformed;
  f.dlc = static_cast<std::uint8_t>(dlc);
  f.flags =
      (extended ? Frame::kExtended : 0u) | (remote ? Frame::kRemote : 0u) | (error ? Frame::kError : 0u);
  frame = f;
  return error ? DecodeResult::ErrorFrame : DecodeResult::Frame;
}

}  // namespace uvms::can::udpmc
