// The message authentication component (uvms/daemon/auth.hpp): HMAC-SHA256 against the RFC 4231
// vectors, the trailer (any byte changed or cut off: rejected), the replay window and its survival of a
// sender restart (boot counter), and the key file checks.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <uvms_msgs/supervisor_command_t.hpp>
#include <vector>

#include "support/hex.hpp"
#include "support/temp_path.hpp"
#include "uvms/daemon/auth.hpp"

using namespace uvms::daemon;

namespace {

using uvms::testing::hex;

std::string hmacHex(const std::vector<std::uint8_t>& key, const std::string& data) {
  std::uint8_t mac[32];
  hmacSha256(key.data(), key.size(), data.data(), data.size(), mac);
  return hex(mac, 32);
}

KeyBytes key(std::uint8_t fill) {
  return KeyBytes(32, fill);
}

std::map<std::uint32_t, KeyBytes> ring() {
  return {{0, key(1)}, {1, key(2)}, {kSupervisorId, key(3)}};
}

std::vector<std::uint8_t> command() {
  uvms_msgs::supervisor_command_t m{};
  m.seq = 7;
  m.command = uvms_msgs::supervisor_command_t::SHUTDOWN;
  m.agent_id = 0;
  m.goal.orientation[0] = 1.0;
  std::vector<std::uint8_t> b(std::size_t(m.getEncodedSize()));
  m.encode(b.data(), 0, int(b.size()));
  return b;
}

std::string writeKeyFile(const std::string& name, const std::string& text, mode_t mode) {
  const std::string path = uvms::testing::tempPath(name);
  std::remove(path.c_str());
  std::ofstream(path) << text;
  chmod(path.c_str(), mode);
  return path;
}

const std::string kHexKey = std::string(64, 'a');

}  // namespace

// RFC 4231 test cases 1, 2 and 6 (the key longer than the SHA-256 block), full 32-byte output.
TEST(Auth, HmacSha256MatchesRfc4231) {
  EXPECT_EQ(hmacHex(KeyBytes(20, 0x0b), "Hi There"),
            "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7");
  EXPECT_EQ(hmacHex(KeyBytes{'J', 'e', 'f', 'e'}, "what do ya want for nothing?"),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843");
  EXPECT_EQ(hmacHex(KeyBytes(131, 0xaa), "Test Using Larger Than Block-Size Key - Hash Key First"),
            "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54");
}

// The tag is the HMAC of the documented input (auth.hpp), built here independently byte by byte.
TEST(Auth, TagIsTheHmacOfTheDocumentedInput) {
  const std::vector<std::uint8_t> msg = command();
  const std::string channel = "UVMS_SUPERVISOR";
  const std::uint64_t seq = (std::uint64_t(3) << 32) | 5;
  std::string in;
  in += char(0);
  in += char(channel.size());
  in += channel;
  in.append(reinterpret_cast<const char*>(msg.data()), 8);
  for (int i = 3; i >= 0; --i) in += char((kSupervisorId >> (8 * i)) & 0xff);
  for (int i = 7; i >= 0; --i) in += char((seq >> (8 * i)) & 0xff);
  in.append(reinterpret_cast<const char*>(msg.data()), msg.size());
  std::uint8_t tag[16];
  computeTag(key(3), channel, kSupervisorId, seq, msg.data(), msg.size(), 16, tag);
  EXPECT_EQ(hex(tag, 16), hmacHex(key(3), in).substr(0, 32));
}

TEST(Auth, SignedMessageVerifiesAndKeepsTheLcmMessageInFront) {
  MessageAuth sup(ring(), kSupervisorId, 1), daemon(ring(), 0, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> out;
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);
  ASSERT_EQ(out.size(), msg.size() + trailerBytes(16));
  EXPECT_TRUE(std::equal(msg.begin(), msg.end(), out.begin()));
  EXPECT_EQ(out.back(), 16);
  Verified v;
  ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::Ok);
  EXPECT_EQ(v.sender, kSupervisorId);
  EXPECT_EQ(v.payload_size, msg.size());
  EXPECT_EQ(v.seq, (std::uint64_t(1) << 32) | 1);
  // The generated decoder reads the message and stops before the trailer.
  uvms_msgs::supervisor_command_t m;
  EXPECT_EQ(m.decode(out.data(), 0, int(out.size())), int(msg.size()));
  EXPECT_EQ(int(m.command), int(uvms_msgs::supervisor_command_t::SHUTDOWN));
}

TEST(Auth, AnyChangedByteIsRejected) {
  MessageAuth sup(ring(), kSupervisorId, 1), daemon(ring(), 0, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> out;
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);
  for (std::size_t i = 0; i < out.size(); ++i)
    for (std::uint8_t flip : {std::uint8_t(1), std::uint8_t(0x80)}) {
      std::vector<std::uint8_t> bad = out;
      bad[i] ^= flip;
      Verified v;
      EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR", bad.data(), bad.size(), v), AuthResult::BadTag)
          << "byte " << i;
    }
  Verified v;
  EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR_X", out.data(), out.size(), v),
            AuthResult::BadTag);  // other channel
  EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::Ok);
}

TEST(Auth, TruncatedOrMissingTrailerIsRejected) {
  MessageAuth sup(ring(), kSupervisorId, 1), daemon(ring(), 0, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> out;
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);
  for (std::size_t n = 0; n < out.size(); ++n) {
    Verified v;
    EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), n, v), AuthResult::BadTag) << n << " bytes";
  }
  Verified v;
  EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR", nullptr, 0, v), AuthResult::BadTag);
}

TEST(Auth, ShorterTagAndUnknownSenderAreRejected) {
  MessageAuth short_tags(ring(), kSupervisorId, 1, 8), daemon(ring(), 0, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> out;
  short_tags.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);  // authentic, but an 8-byte tag
  Verified v;
  EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::BadTag);
  std::map<std::uint32_t, KeyBytes> other = ring();
  other[99] = key(9);
  MessageAuth stranger(other, 99, 1);
  stranger.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);
  EXPECT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::BadTag);
}

TEST(Auth, ReplayWindowPerSenderAndChannel) {
  MessageAuth sup(ring(), kSupervisorId, 1), daemon(ring(), 0, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> first, second;
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), first);
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), second);
  Verified a, b;
  ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", second.data(), second.size(), b), AuthResult::Ok);
  EXPECT_TRUE(daemon.accept("UVMS_SUPERVISOR", b));
  EXPECT_FALSE(daemon.accept("UVMS_SUPERVISOR", b));  // the same again
  ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", first.data(), first.size(), a), AuthResult::Ok);
  EXPECT_FALSE(daemon.accept("UVMS_SUPERVISOR", a));  // older
  EXPECT_TRUE(daemon.accept("UVMS_OTHER", a));        // another channel has its own window
}

TEST(Auth, RestartedSenderWithTheNextBootCounterIsAccepted) {
  const std::string state = uvms::testing::tempPath("boot");
  std::remove(state.c_str());
  EXPECT_EQ(nextBootCounter(state), 1u);
  MessageAuth daemon(ring(), 0, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> out;
  Verified v;
  {
    MessageAuth sup(ring(), kSupervisorId, 1);
    for (int i = 0; i < 1000; ++i) sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);
    ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::Ok);
    ASSERT_TRUE(daemon.accept("UVMS_SUPERVISOR", v));
  }
  const std::uint32_t boot = nextBootCounter(state);  // the restart
  EXPECT_EQ(boot, 2u);
  MessageAuth restarted(ring(), kSupervisorId, boot);
  restarted.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);  // its first message after the restart
  ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::Ok);
  EXPECT_TRUE(daemon.accept("UVMS_SUPERVISOR", v));
  // A restart that forgot its counter (boot 1 again) is refused: it would repeat numbers.
  MessageAuth forgetful(ring(), kSupervisorId, 1);
  forgetful.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), out);
  ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", out.data(), out.size(), v), AuthResult::Ok);
  EXPECT_FALSE(daemon.accept("UVMS_SUPERVISOR", v));
}

TEST(Auth, KeyFileIsRead) {
  const std::string path = writeKeyFile(
      "keys", "# comment\n0 " + kHexKey + "\n\n131072 " + std::string(64, 'B') + "  # sup\n", 0600);
  const auto keys = loadKeyFile(path);
  ASSERT_EQ(keys.size(), 2u);
  EXPECT_EQ(keys.at(0), KeyBytes(32, 0xaa));
  EXPECT_EQ(keys.at(kSupervisorId), KeyBytes(32, 0xbb));
}

TEST(Auth, KeyFileReadableByOthersIsRefusedNamingItsMode) {
  for (mode_t mode : {0644, 0640, 0604, 0660}) {
    const std::string path = writeKeyFile("keys_open", "0 " + kHexKey + "\n", mode);
    try {
      loadKeyFile(path);
      FAIL() << "accepted mode " << mode;
    } catch (const std::invalid_argument& e) {
      char m[8];
      std::snprintf(m, sizeof(m), "%04o", unsigned(mode));
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(m), std::string::npos) << e.what();
    }
  }
}

TEST(Auth, BadKeyFilesAreRefusedNamingTheLine) {
  const std::pair<std::string, std::string> cases[] = {
      {"0 " + std::string(62, 'a') + "\n", "at least 32"},  // 31 bytes
      {"0 " + kHexKey + "\n0 " + kHexKey + "\n", "given twice"},
      {"0 " + std::string(63, 'a') + "g\n", "not a hex string"},
      {"x " + kHexKey + "\n", "not a number"},
      {"-1 " + kHexKey + "\n", "not a number"},
      {"0\n", "expected"},
      {"# nothing\n", "no keys"},
  };
  for (const auto& [text, what] : cases) {
    const std::string path = writeKeyFile("keys_bad", text, 0600);
    try {
      loadKeyFile(path);
      FAIL() << "accepted: " << text;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(loadKeyFile("/nonexistent/uvms/keys"), std::invalid_argument);
}

TEST(Auth, OwnKeyAndTagLengthAreChecked) {
  EXPECT_THROW(MessageAuth(ring(), 5, 1), std::invalid_argument);
  EXPECT_THROW(MessageAuth(ring(), 0, 1, 7), std::invalid_argument);
  EXPECT_THROW(MessageAuth(ring(), 0, 1, 33), std::invalid_argument);
}

TEST(Auth, ReplayWindowSurvivesARestartOfTheReceiver) {
  const std::string path = uvms::testing::tempPath("window");
  std::remove(path.c_str());
  MessageAuth sup(ring(), kSupervisorId, 1);
  const std::vector<std::uint8_t> msg = command();
  std::vector<std::uint8_t> early, late;
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), early);
  sup.sign("UVMS_SUPERVISOR", msg.data(), msg.size(), late);
  Verified v;
  {
    MessageAuth daemon(ring(), 0, 1);
    daemon.persistWindow(path);  // no file yet: an empty window
    ASSERT_EQ(daemon.verify("UVMS_SUPERVISOR", early.data(), early.size(), v), AuthResult::Ok);
    ASSERT_TRUE(daemon.accept("UVMS_SUPERVISOR", v));
    daemon.saveWindow(true);
  }
  MessageAuth restarted(ring(), 0, 2);
  restarted.persistWindow(path);
  ASSERT_EQ(restarted.verify("UVMS_SUPERVISOR", early.data(), early.size(), v), AuthResult::Ok);
  EXPECT_FALSE(restarted.accept("UVMS_SUPERVISOR", v)) << "the recorded message taken again after a restart";
  ASSERT_EQ(restarted.verify("UVMS_SUPERVISOR", late.data(), late.size(), v), AuthResult::Ok);
  EXPECT_TRUE(restarted.accept("UVMS_SUPERVISOR", v));
  std::ofstream(path) << "131072 five UVMS_SUPERVISOR\n";
  MessageAuth broken(ring(), 0, 3);
  EXPECT_THROW(broken.persistWindow(path), std::invalid_argument);
}
