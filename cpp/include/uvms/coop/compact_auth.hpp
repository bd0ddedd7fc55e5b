// Authentication and replay protection of the compact exchange packets (compact.hpp), with the keys
// and sender ids of the LCM channels' authentication (README "Security model"; the same key file,
// crypto::loadKeyFile): a vehicle signs with its agent id (0 .. 255 here, the packet's 8-bit agent id).
//
// tag = the first tag_bytes of HMAC-SHA256(key of the sender,
//         uint16 big-endian length of the channel name | channel name | full slot (int32 big endian) |
//         packet without its tag)
// The channel name is inside the MAC, so a packet cannot be moved to another object's or kind's channel;
// the length prefix makes the split between channel name and packet unambiguous. The full slot is
// inside the MAC although only its low 16 bits are sent (as LoRaWAN's MIC covers the 32-bit frame
// counter of which 16 bits travel): the receiver verifies with the slot it unwrapped, so a packet
// recorded and replayed 2^16 slots later, whose 16 bits would unwrap to a fresh slot, does not verify.
//
// Why 32-bit tags (the default, tag_bytes = 4) suffice on an acoustic link: a forger who does not have
// the key succeeds with probability 2^-32 per forged packet, and every try costs air time: at the
// modem's few packets per second at most (64 .. 5400 bit/s, a packet of 20 .. 60 bytes) 2^31 tries for
// even odds take decades, and every failed one is counted (BadTag). The same trade is made by the
// links of this kind of bandwidth: LoRaWAN's MIC is 32 bits (AES-CMAC truncated to 4 bytes) and IEEE
// 802.15.4 security offers MIC-32 for its 250 kbit/s frames. Fast links keep the LCM trailer with its
// 16-byte default (uvms/daemon/auth.hpp); up to kCompactMaxTagBytes is configurable here.
//
// Replay protection: per (sender, channel) the packet's slot must be strictly newer than the last
// accepted one, and within [expected - max_age_slots, expected + max_lead_slots] of the receiver's
// expected slot, so neither a recorded packet nor one with a slot far in the future (which would make
// every later genuine one look old) is taken. The 16-bit slot on the wire is unwrapped against the
// expected slot (unwrapSlot); the window is far narrower than 2^15, so the unwrapped slot is exact.
//
// Channels are registered at configuration (addChannel); sign and receive are then noexcept and
// allocation-free (precomputed HMAC states, crypto::HmacKey; fixed replay table).
#pragma once
#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "uvms/coop/compact.hpp"
#include "uvms/crypto/hmac.hpp"

namespace uvms::coop {

struct CompactReplay {
  std::int32_t max_lead_slots = 2;  // a packet's slot at most this far ahead of the receiver's
  std::int32_t max_age_slots = 64;  // ... and at most this far behind (slow links deliver late)
};
// From a YAML map: optional keys max_lead_slots, max_age_slots (each in 0 .. 16384); errors name the
// file and the key. Reads only its own keys.
CompactReplay loadCompactReplay(ConfigMap& m);

class CompactAuth {
 public:
  // keys: the key file's senders (ids above 255 cannot send compact packets and are ignored); own_id
  // must have a key. Throws std::invalid_argument on a missing own key, own_id > 255, a tag length
  // outside [kCompactMinTagBytes, kCompactMaxTagBytes] or a window outside 0 .. 16384.
  CompactAuth(const std::map<std::uint32_t, crypto::KeyBytes>& keys, int own_id, int tag_bytes,
              const CompactReplay& replay = {});

  // A channel the packets are sent and received on (COOP_<object>_C, or one per kind); returns its index
  // for sign/receive. Throws std::invalid_argument on an empty name, one longer than 255 bytes or a
  // repeated one. Configuration time only (allocates).
  int addChannel(const std::string& name);
  int numChannels() const noexcept { return int(channels_.size()); }
  const std::string& channelName(int channel) const noexcept { return channels_[std::size_t(channel)]; }

  // Fills the last tag_bytes of packet (an encoded packet, encodeCompact, of slot `slot`) with our tag
  // for channel. False (nothing written) on an unknown channel, a packet shorter than a header and its
  // tag, or one whose header does not hold slot mod 2^16.
  bool sign(int channel, std::int32_t slot, std::uint8_t* packet, int size) const noexcept;
  // The tag of the first size - tag_bytes bytes for sender, channel and slot (tag_bytes into out);
  // false on an unknown sender, unknown channel or a packet shorter than its tag.
  bool computeTag(int channel, int sender, std::int32_t slot, const std::uint8_t* packet, int size,
                  std::uint8_t* out) const noexcept;

  // Decode, authenticate and check the replay window of one received packet, in that order (the decode
  // is bounded and yields the sender; nothing unauthenticated leaves here). On Ok out holds the packet and
  // the window of (sender, channel) advances to its slot; on any other status nothing changes.
  // expectedSlot: the receiver's current slot (< 0: unknown, no window check). A layout whose tag_bytes
  // is not ours gives BadTag.
  CompactStatus receive(int channel, const CompactLayout& layout, PolicyKind policy, const std::uint8_t* data,
                        int size, std::int32_t expectedSlot, CompactPacket& out) noexcept;
  // The replay window alone: Ok (and the window advances), Replayed, Stale or TooEarly.
  CompactStatus accept(int channel, int sender, std::int32_t slot, std::int32_t expectedSlot) noexcept;

  int ownId() const noexcept { return own_id_; }
  int tagBytes() const noexcept { return tag_bytes_; }
  const CompactReplay& replay() const noexcept { return replay_; }

 private:
  int keyIndex(int sender) const noexcept;             // -1: no key
  std::vector<std::pair<int, crypto::HmacKey>> keys_;  // sorted by id
  std::vector<std::string> channels_;
  std::vector<std::int64_t> last_;  // [channel * keys_.size() + key index]: last accepted slot (-1: none)
  int own_id_;
  int ownIndex_ = -1;
  int tag_bytes_;
  CompactReplay replay_;
};

}  // namespace uvms::coop
