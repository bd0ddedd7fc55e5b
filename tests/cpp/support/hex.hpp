// Lower-case hex of a byte string (known-answer tests of tags and hashes).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace uvms::testing {

inline std::string hex(const std::uint8_t* p, std::size_t n) {
  static const char* d = "0123456789abcdef";
  std::string s;
  for (std::size_t i = 0; i < n; ++i) {
    s += d[p[i] >> 4];
    s += d[p[i] & 15];
  }
  return s;
}

}  // namespace uvms::testing
