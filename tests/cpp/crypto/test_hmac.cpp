// The shared HMAC-SHA256 (uvms/crypto/hmac.hpp): RFC 4231 vectors through the precomputed key states,
// agreement with OpenSSL's own one-shot HMAC() for random keys, inputs and splits of the input into
// pieces, allocation-free tags, and the constant-time comparison.
#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <openssl/hmac.h>

#include <random>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "support/hex.hpp"
#include "uvms/crypto/hmac.hpp"

using namespace uvms::crypto;

namespace {

using uvms::testing::hex;

std::string macHex(const KeyBytes& key, const std::string& data) {
  std::uint8_t out[kSha256Bytes];
  const Bytes part{data.data(), data.size()};
  HmacKey(key).mac(&part, 1, out);
  return hex(out, sizeof(out));
}

}  // namespace

// RFC 4231 test cases 1, 2, 4 and 6 (6: a key longer than the SHA-256 block, hashed first).
TEST(Hmac, MatchesRfc4231) {
  EXPECT_EQ(macHex(KeyBytes(20, 0x0b), "Hi There"),
            "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  EXPECT_EQ(macHex(KeyBytes{'J', 'e', 'f', 'e'}, "what do ya want for nothing?"),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  KeyBytes k4(25);
  for (int i = 0; i < 25; ++i) k4[std::size_t(i)] = std::uint8_t(i + 1);
  EXPECT_EQ(macHex(k4, std::string(50, char(0xcd))),
            "82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b");
  EXPECT_EQ(macHex(KeyBytes(131, 0xaa), "Test Using Larger Than Block-Size Key - Hash Key First"),
            "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
}

// Independent reference: OpenSSL's HMAC() (EVP, its own key handling), on random keys of every length
// class, random inputs, and the input cut into three pieces at random points.
TEST(Hmac, AgreesWithOpensslForRandomInputsAndSplits) {
  std::mt19937 rng(5);
  for (int trial = 0; trial < 300; ++trial) {
    KeyBytes key(std::size_t(rng() % 200));
    for (auto& b : key) b = std::uint8_t(rng());
    std::vector<std::uint8_t> data(std::size_t(rng() % 300));
    for (auto& b : data) b = std::uint8_t(rng());
    std::uint8_t want[EVP_MAX_MD_SIZE];
    unsigned int n = 0;
    ASSERT_NE(HMAC(EVP_sha256(), key.data(), int(key.size()), data.data(), data.size(), want, &n), nullptr);
    ASSERT_EQ(n, 32u);
    const std::size_t a = data.empty() ? 0 : rng() % (data.size() + 1), b = a + (data.size() - a) / 2;
    const Bytes parts[] = {{data.data(), a}, {data.data() + a, b - a}, {data.data() + b, data.size() - b}};
    std::uint8_t got[kSha256Bytes], once[kSha256Bytes];
    HmacKey(key).mac(parts, 3, got);
    hmacSha256(key.data(), key.size(), data.data(), data.size(), once);
    EXPECT_EQ(hex(got, 32), hex(want, 32)) << "trial " << trial;
    EXPECT_EQ(hex(once, 32), hex(want, 32)) << "trial " << trial;
  }
}

TEST(Hmac, TagsAreAllocationFreeAndTheKeyIsReusable) {
  HmacKey k(KeyBytes(32, 7));
  const std::string msg = "COOP_BAR_C packet";
  const Bytes part{msg.data(), msg.size()};
  std::uint8_t first[kSha256Bytes], again[kSha256Bytes];
  k.mac(&part, 1, first);
  {
    uvms::testing::AllocationCounter count;
    for (int i = 0; i < 100; ++i) k.mac(&part, 1, again);
    EXPECT_EQ(count.count(), 0u);
  }
  EXPECT_EQ(hex(first, 32), hex(again, 32));
  HmacKey moved(std::move(k));
  moved.mac(&part, 1, again);
  EXPECT_EQ(hex(first, 32), hex(again, 32));
}

TEST(Hmac, ConstantTimeComparison) {
  const std::uint8_t a[4] = {1, 2, 3, 4}, b[4] = {1, 2, 3, 5};
  EXPECT_TRUE(equalConstantTime(a, a, 4));
  EXPECT_FALSE(equalConstantTime(a, b, 4));
  EXPECT_TRUE(equalConstantTime(a, b, 3));
}
