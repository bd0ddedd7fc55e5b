// Message authentication of the LCM channels that steer, stop or inform a vehicle's control (README
// "Security model"): truncated HMAC-SHA256 (OpenSSL libcrypto) with pre-shared keys, one key per
// sender id, and replay protection by a monotonic sequence number per sender. The HMAC and the key file
// are those of uvms/crypto/hmac.hpp (shared with the compact exchange of uvms/coop/compact_auth.hpp).
//
// Wire format: the LCM-encoded message unchanged (lcm-spy, logs and the generated decoders, which stop
// at the end of the message, still read it), followed by a fixed trailer
//   sender id (uint32, big endian) | sequence (uint64, big endian) | tag (tag_bytes) | tag_bytes (uint8)
// tag = the first tag_bytes of HMAC-SHA256(key of the sender,
//         uint16 length of the channel name | channel name | fingerprint (first 8 bytes of the message) |
//         sender id | sequence | message).
// The sequence is (boot << 32) | n: `boot` is a counter the sender persists (nextBootCounter) and
// increments at every start, n counts its messages from 1 within that boot; so a sender that restarts
// goes on above every number it ever used, and a receiver's replay window survives the restart. The
// receiver's window itself can be kept in a file (persistWindow), so that it survives the receiver's
// restart as well.
// Sender ids (kNavigationIdBase, kSupervisorId, kClockId): a vehicle signs with its agent id (0..32767),
// the navigation source of agent a with kNavigationIdBase + a, the mission supervisor with kSupervisorId
// and the lockstep clock of a simulation with kClockId.
//
// Everything here runs on the daemon's LCM I/O thread (never on the control thread).
#pragma once
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "uvms/crypto/hmac.hpp"

namespace uvms::daemon {

constexpr std::uint32_t kNavigationIdBase = 0x10000;  // + agent id
constexpr std::uint32_t kSupervisorId = 0x20000;
constexpr std::uint32_t kClockId = 0x30000;
using crypto::kMinKeyBytes;
constexpr int kMinTagBytes = 8, kMaxTagBytes = 32, kDefaultTagBytes = 16;
constexpr int kFingerprintBytes = 8;
constexpr std::size_t trailerBytes(int tag_bytes) noexcept {
  return 4 + 8 + std::size_t(tag_bytes) + 1;
}

// The key file (crypto::loadKeyFile) and the plain HMAC-SHA256 (crypto::hmacSha256, RFC 4231
// known-answer test), under their historical names.
using crypto::hmacSha256;
using crypto::KeyBytes;
using crypto::loadKeyFile;

// The sender's boot counter in `state_file`: reads it (0 if the file does not exist), writes it + 1
// (temporary file, fsync, rename) and returns the new value. Throws std::runtime_error naming the file.
std::uint32_t nextBootCounter(const std::string& state_file);
// <state_dir>/uvms-boot-<sender id>
std::string bootCounterFile(const std::string& state_dir, std::uint32_t sender);
// <state_dir>/uvms-window-<receiver id>: the replay window of a receiver (MessageAuth::persistWindow)
std::string replayWindowFile(const std::string& state_dir, std::uint32_t receiver);

// The tag of one message (first tag_bytes of the HMAC); `out` holds at least tag_bytes. Exposed for the
// known-answer and cross-language tests; the MessageAuth members below use cached key contexts.
void computeTag(const KeyBytes& key, const std::string& channel, std::uint32_t sender, std::uint64_t seq,
                const void* payload, std::size_t size, int tag_bytes, std::uint8_t* out);

enum class AuthResult : std::int8_t {
  Ok,
  BadTag,       // no or truncated trailer, wrong tag length, unknown sender, or a tag that does not match
  Replayed,     // authentic, but its sequence number is not newer than the last accepted one
  Unauthorised  // authentic and new, but this sender may not send on this channel
};
const char* toString(AuthResult r) noexcept;

struct Verified {
  std::size_t payload_size = 0;  // the LCM message, trailer stripped
  std::uint32_t sender = 0;
  std::uint64_t seq = 0;
};

class MessageAuth {
 public:
  // keys: every sender this process verifies, and its own (own_id, which must be among them);
  // boot: this process's boot counter (nextBootCounter); tag_bytes in [kMinTagBytes, kMaxTagBytes].
  // Throws std::invalid_argument on a missing own key or a tag length out of range.
  MessageAuth(const std::map<std::uint32_t, KeyBytes>& keys, std::uint32_t own_id, std::uint32_t boot,
              int tag_bytes = kDefaultTagBytes);
  ~MessageAuth();
  MessageAuth(const MessageAuth&) = delete;
  MessageAuth& operator=(const MessageAuth&) = delete;

  // out = message | trailer, signed with our key and the next sequence number.
  void sign(const std::string& channel, const void* payload, std::size_t size,
            std::vector<std::uint8_t>& out);
  // Checks the trailer and the tag (constant-time comparison); on Ok fills v. Does not look at the replay
  // window: call accept() once the sender is known to be allowed on the channel.
  AuthResult verify(const std::string& channel, const void* data, std::size_t size, Verified& v);
  // Replay window per (sender, channel): true, and v.seq becomes the last accepted, if v.seq is newer.
  // Per channel as well as per sender because one sender's channels are independent streams (a vehicle
  // publishes its state and each exchange message from its own code path); the channel is inside the
  // tag, so a message cannot be moved to another channel.
  bool accept(const std::string& channel, const Verified& v);
  // The sender id a trailer claims (false: no trailer of our tag length). Not authentic: for dropping
  // the echoes of our own messages before spending an HMAC on them.
  bool claimedSender(const void* data, std::size_t size, std::uint32_t& sender) const noexcept;

  std::uint32_t ownId() const noexcept { return own_id_; }
  // The replay window kept in `path` too, so that it survives a restart of this receiver: loaded here
  // (a missing file is an empty window; a malformed one throws std::invalid_argument naming it), then
  // written by saveWindow(). Without it a restarted daemon would take once more a recorded message
  // newer than anything it has heard since.
  void persistWindow(const std::string& path);
  // Writes the window if it changed since the last write (temporary file, rename; fsync if `sync`).
  // Throws std::runtime_error naming the file.
  void saveWindow(bool sync);
  std::uint64_t lastSequence() const noexcept { return seq_; }
  int tagBytes() const noexcept { return tag_bytes_; }

 private:
  struct Key;
  Key* find(std::uint32_t id) noexcept;
  void tag(Key& k, const std::string& channel, std::uint32_t sender, std::uint64_t seq, const void* payload,
           std::size_t size, std::uint8_t* out);

  std::vector<std::pair<std::uint32_t, std::unique_ptr<Key>>> keys_;  // sorted by id
  std::uint32_t own_id_;
  std::uint32_t boot_;
  std::uint64_t seq_;  // last used
  int tag_bytes_;
  std::map<std::pair<std::uint32_t, std::string>, std::uint64_t> last_;  // replay window
  std::string window_file_;                                              // empty: kept in memory only
  bool window_dirty_ = false;
};

}  // namespace uvms::daemon
