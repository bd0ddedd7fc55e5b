#include "uvms/crypto/hmac.hpp"

// SHA256_Init/Update/Final are deprecated in OpenSSL 3.0 in favour of EVP_Digest*, whose context copy
// allocates (hmac.hpp); they remain part of libcrypto 3 (openssl_user_macros(7): this macro only drops
// the deprecation attribute).
#define OPENSSL_SUPPRESS_DEPRECATED
#include <openssl/crypto.h>
#include <openssl/sha.h>
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace uvms::crypto {
namespace {

constexpr std::size_t kBlock = 64;  // SHA-256 block size

int hexDigit(char c) noexcept {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

}  // namespace

struct HmacKey::States {
  SHA256_CTX inner, outer;  // after hashing (key ^ ipad) and (key ^ opad)
};

HmacKey::HmacKey(const std::uint8_t* key, std::size_t size) : s_(std::make_unique<States>()) {
  std::uint8_t k[kBlock] = {};
  if (size > kBlock)
    SHA256(key, size, k);
  else if (size > 0)
    std::memcpy(k, key, size);
  std::uint8_t pad[kBlock];
  for (std::size_t i = 0; i < kBlock; ++i) pad[i] = k[i] ^ 0x36;
  const bool ok = SHA256_Init(&s_->inner) == 1 && SHA256_Update(&s_->inner, pad, kBlock) == 1;
  for (std::size_t i = 0; i < kBlock; ++i) pad[i] = k[i] ^ 0x5c;
  const bool ok2 = SHA256_Init(&s_->outer) == 1 && SHA256_Update(&s_->outer, pad, kBlock) == 1;
  OPENSSL_cleanse(k, sizeof(k));
  OPENSSL_cleanse(pad, sizeof(pad));
  if (!ok || !ok2) throw std::runtime_error("OpenSSL: cannot set up HMAC-SHA256");
}

HmacKey::~HmacKey() {
  if (s_) OPENSSL_cleanse(s_.get(), sizeof(States));
}
HmacKey::HmacKey(HmacKey&&) noexcept = default;
HmacKey& HmacKey::operator=(HmacKey&&) noexcept = default;

void HmacKey::mac(const Bytes* parts, int n, std::uint8_t* out) const noexcept {
  // The software SHA-256 of libcrypto cannot fail on valid arguments: no status to carry.
  SHA256_CTX c = s_->inner;
  for (int i = 0; i < n; ++i)
    if (parts[i].size > 0) SHA256_Update(&c, parts[i].data, parts[i].size);
  std::uint8_t inner[kSha256Bytes];
  SHA256_Final(inner, &c);
  c = s_->outer;
  SHA256_Update(&c, inner, sizeof(inner));
  SHA256_Final(out, &c);
  OPENSSL_cleanse(&c, sizeof(c));
}

void hmacSha256(const std::uint8_t* key, std::size_t key_size, const void* data, std::size_t size,
                std::uint8_t* out) {
  const Bytes part{data, size};
  HmacKey(key, key_size).mac(&part, 1, out);
}

bool equalConstantTime(const std::uint8_t* a, const std::uint8_t* b, std::size_t n) noexcept {
  return CRYPTO_memcmp(a, b, n) == 0;
}

std::map<std::uint32_t, KeyBytes> loadKeyFile(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0)
    throw std::invalid_argument(path + ": cannot open key file: " + std::strerror(errno));
  if (st.st_mode & 077) {
    char mode[8];
    std::snprintf(mode, sizeof(mode), "%04o", unsigned(st.st_mode & 07777));
    throw std::invalid_argument(path + ": key file is accessible by group or others (mode " + mode +
                                "); make it private to the daemon's user: chmod 600 " + path);
  }
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot read key file");
  std::map<std::uint32_t, KeyBytes> keys;
  std::string line;
  for (int no = 1; std::getline(in, line); ++no) {
    const std::string where = path + ": line " + std::to_string(no) + ": ";
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream f(line);
    std::string id_text, hex, extra;
    if (!(f >> id_text)) continue;  // blank or comment
    if (!(f >> hex) || (f >> extra))
      throw std::invalid_argument(where + "expected '<sender id> <key in hex>'");
    char* end = nullptr;
    errno = 0;
    const unsigned long long id = std::strtoull(id_text.c_str(), &end, 10);
    if (!end || *end || errno || id > 0xffffffffULL || id_text[0] == '-')
      throw std::invalid_argument(where + "sender id '" + id_text + "' is not a number in [0, 2^32)");
    if (hex.size() % 2) throw std::invalid_argument(where + "key: odd number of hex digits");
    KeyBytes key(hex.size() / 2);
    for (std::size_t i = 0; i < key.size(); ++i) {
      const int hi = hexDigit(hex[2 * i]), lo = hexDigit(hex[2 * i + 1]);
      if (hi < 0 || lo < 0) throw std::invalid_argument(where + "key: not a hex string");
      key[i] = std::uint8_t(hi * 16 + lo);
    }
    if (int(key.size()) < kMinKeyBytes)
      throw std::invalid_argument(where + "key of sender " + id_text + " is " + std::to_string(key.size()) +
                                  " bytes, at least " + std::to_string(kMinKeyBytes) + " are required");
    if (!keys.emplace(std::uint32_t(id), std::move(key)).second)
      throw std::invalid_argument(where + "sender id " + id_text + " given twice");
  }
  if (keys.empty()) throw std::invalid_argument(path + ": key file holds no keys");
  return keys;
}

}  // namespace uvms::crypto
