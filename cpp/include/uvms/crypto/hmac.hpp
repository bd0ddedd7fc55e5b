// HMAC-SHA256 (RFC 2104, FIPS 180-4) and the pre-shared key file of the message authentication (README
// "Security model"), shared by the daemon's LCM trailer (uvms/daemon/auth.hpp) and the compact
// cooperative exchange (uvms/coop/compact_auth.hpp), so that both sign with the same keys and the same
// code.
//
// HmacKey keeps the SHA-256 states after the key's inner and outer pad blocks (the "precomputed
// HMAC"), so a tag costs two hash finalisations and no key schedule. It is allocation-free and noexcept
// after construction: the hot path of a simulated team computes one per message and cycle. (OpenSSL
// 3.0's EVP_MAC restart copies its digest contexts with EVP_MD_CTX_copy_ex, which duplicates the
// provider context on the heap; the SHA256_CTX of libcrypto's SHA-256 is a plain value.)
#pragma once
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace uvms::crypto {

inline constexpr int kSha256Bytes = 32;
inline constexpr int kMinKeyBytes = 32;  // HMAC-SHA256: a key shorter than the hash weakens it

using KeyBytes = std::vector<std::uint8_t>;

// One contiguous piece of the MAC input (the input is the concatenation of the pieces, in order).
struct Bytes {
  const void* data = nullptr;
  std::size_t size = 0;
};

class HmacKey {
 public:
  // Any key length (a key longer than the 64-byte block is hashed first, RFC 2104).
  HmacKey(const std::uint8_t* key, std::size_t size);
  explicit HmacKey(const KeyBytes& key) : HmacKey(key.data(), key.size()) {}
  ~HmacKey();
  HmacKey(HmacKey&&) noexcept;
  HmacKey& operator=(HmacKey&&) noexcept;
  HmacKey(const HmacKey&) = delete;
  HmacKey& operator=(const HmacKey&) = delete;

  // HMAC-SHA256 of the concatenation of parts[0 .. n-1] into out (kSha256Bytes).
  void mac(const Bytes* parts, int n, std::uint8_t* out) const noexcept;

 private:
  struct States;
  std::unique_ptr<States> s_;
};

// Plain HMAC-SHA256 (32 bytes into out), for the RFC 4231 known-answer test.
void hmacSha256(const std::uint8_t* key, std::size_t key_size, const void* data, std::size_t size,
                std::uint8_t* out);

// Constant-time comparison of n bytes (CRYPTO_memcmp): the time of a tag check does not tell an
// attacker how many leading bytes of a forged tag were right.
bool equalConstantTime(const std::uint8_t* a, const std::uint8_t* b, std::size_t n) noexcept;

// The key file: one line per sender, "<sender id> <key in hex>", '#' starts a comment. Throws
// std::invalid_argument "FILE: problem" if the file cannot be read, is accessible by group or others
// (its mode is named), or a line is malformed, repeats an id or holds a key shorter than kMinKeyBytes.
std::map<std::uint32_t, KeyBytes> loadKeyFile(const std::string& path);

}  // namespace uvms::crypto
