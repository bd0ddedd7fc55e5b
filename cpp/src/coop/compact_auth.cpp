#include "uvms/coop/compact_auth.hpp"

#include <algorithm>
#include <stdexcept>

namespace uvms::coop {

namespace {

constexpr std::int32_t kMaxWindow = 1 << 14;  // well inside the +-2^15 of the slot unwrapping

void checkWindow(std::int32_t v, const char* name) {
  if (v < 0 || v > kMaxWindow)
    throw std::invalid_argument(std::string("compact replay window: ") + name + " must be in [0, " +
                                std::to_string(kMaxWindow) + "] (got " + std::to_string(v) + ")");
}

}  // namespace

CompactReplay loadCompactReplay(ConfigMap& m) {
  CompactReplay r;
  r.max_lead_slots = m.getInt("max_lead_slots", r.max_lead_slots);
  r.max_age_slots = m.getInt("max_age_slots", r.max_age_slots);
  m.checkRange("max_lead_slots", r.max_lead_slots, 0, kMaxWindow);
  m.checkRange("max_age_slots", r.max_age_slots, 0, kMaxWindow);
  return r;
}

CompactAuth::CompactAuth(const std::map<std::uint32_t, crypto::KeyBytes>& keys, int own_id, int tag_bytes,
                         const CompactReplay& replay)
    : own_id_(own_id), tag_bytes_(tag_bytes), replay_(replay) {
  if (tag_bytes < kCompactMinTagBytes || tag_bytes > kCompactMaxTagBytes)
    throw std::invalid_argument("compact tag_bytes: must be in [" + std::to_string(kCompactMinTagBytes) +
                                ", " + std::to_string(kCompactMaxTagBytes) + "] (got " +
                                std::to_string(tag_bytes) + ")");
  checkWindow(replay.max_lead_slots, "max_lead_slots");
  checkWindow(replay.max_age_slots, "max_age_slots");
  if (own_id < 0 || own_id > 255)
    throw std::invalid_argument("compact exchange: own agent id " + std::to_string(own_id) +
                                " is outside 0 .. 255 (the packet's 8-bit sender id)");
  for (const auto& [id, key] : keys)  // std::map: sorted by id
    if (id <= 255) keys_.emplace_back(int(id), crypto::HmacKey(key));
  ownIndex_ = keyIndex(own_id);
  if (ownIndex_ < 0)
    throw std::invalid_argument("key file has no key for our own sender id " + std::to_string(own_id));
}

int CompactAuth::keyIndex(int sender) const noexcept {
  auto it =
      std::lower_bound(keys_.begin(), keys_.end(), sender, [](const auto& e, int v) { return e.first < v; });
  return it != keys_.end() && it->first == sender ? int(it - keys_.begin()) : -1;
}

int CompactAuth::addChannel(const std::string& name) {
  if (name.empty() || name.size() > 255)
    throw std::invalid_argument("compact exchange: channel name '" + name + "' must have 1 .. 255 bytes");
  if (std::find(channels_.begin(), channels_.end(), name) != channels_.end())
    throw std::invalid_argument("compact exchange: channel " + name + " added twice");
  channels_.push_back(name);
  last_.resize(last_.size() + keys_.size(), -1);
  return int(channels_.size()) - 1;
}

bool CompactAuth::computeTag(int channel, int sender, std::int32_t slot, const std::uint8_t* packet, int size,
                             std::uint8_t* out) const noexcept {
  const int k = keyIndex(sender);
  if (k < 0 || channel < 0 || channel >= numChannels() || !packet || size < tag_bytes_) return false;
  const std::string& name = channels_[std::size_t(channel)];
  const std::uint8_t len[2] = {std::uint8_t(name.size() >> 8), std::uint8_t(name.size() & 0xff)};
  const std::uint32_t s = std::uint32_t(slot);
  const std::uint8_t full[4] = {std::uint8_t(s >> 24), std::uint8_t(s >> 16), std::uint8_t(s >> 8),
                                std::uint8_t(s)};
  const crypto::Bytes parts[] = {
      {len, 2}, {name.data(), name.size()}, {full, 4}, {packet, std::size_t(size - tag_bytes_)}};
  std::uint8_t mac[crypto::kSha256Bytes];
  keys_[std::size_t(k)].second.mac(parts, 4, mac);
  std::copy(mac, mac + tag_bytes_, out);
  return true;
}

bool CompactAuth::sign(int channel, std::int32_t slot, std::uint8_t* packet, int size) const noexcept {
  std::uint8_t tag[kCompactMaxTagBytes];
  if (size < tag_bytes_ || compactWireSlot(packet, size - tag_bytes_) != int(std::uint32_t(slot) & 0xffffu) ||
      !computeTag(channel, own_id_, slot, packet, size, tag))
    return false;
  std::copy(tag, tag + tag_bytes_, packet + (size - tag_bytes_));
  return true;
}

CompactStatus CompactAuth::accept(int channel, int sender, std::int32_t slot,
                                  std::int32_t expectedSlot) noexcept {
  const int k = keyIndex(sender);
  if (k < 0 || channel < 0 || channel >= numChannels()) return CompactStatus::UnknownSender;
  if (expectedSlot >= 0) {
    if (std::int64_t(slot) < std::int64_t(expectedSlot) - replay_.max_age_slots) return CompactStatus::Stale;
    if (std::int64_t(slot) > std::int64_t(expectedSlot) + replay_.max_lead_slots)
      return CompactStatus::TooEarly;
  }
  std::int64_t& last = last_[std::size_t(channel) * keys_.size() + std::size_t(k)];
  if (slot <= last) return CompactStatus::Replayed;
  last = slot;
  return CompactStatus::Ok;
}

CompactStatus CompactAuth::receive(int channel, const CompactLayout& layout, PolicyKind policy,
                                   const std::uint8_t* data, int size, std::int32_t expectedSlot,
                                   CompactPacket& out) noexcept {
  CompactPacket p;
  const CompactStatus s = decodeCompact(layout, policy, data, size, expectedSlot, p);
  if (s != CompactStatus::Ok) return s;
  if (p.agent_id == own_id_) return CompactStatus::OwnEcho;
  if (keyIndex(p.agent_id) < 0) return CompactStatus::UnknownSender;
  std::uint8_t expect[kCompactMaxTagBytes];
  if (layout.tag_bytes != tag_bytes_ || !computeTag(channel, p.agent_id, p.slot, data, size, expect) ||
      !crypto::equalConstantTime(expect, data + (size - tag_bytes_), std::size_t(tag_bytes_)))
    return CompactStatus::BadTag;
  const CompactStatus a = accept(channel, p.agent_id, p.slot, expectedSlot);
  if (a != CompactStatus::Ok) return a;
  out = p;
  return CompactStatus::Ok;
}

}  // namespace uvms::coop
