#include "uvms/daemon/auth.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace uvms::daemon {
namespace {

void putBe(std::uint8_t* p, std::uint64_t v, int n) noexcept {
  for (int i = n - 1; i >= 0; --i, v >>= 8) p[i] = std::uint8_t(v & 0xff);
}
std::uint64_t getBe(const std::uint8_t* p, int n) noexcept {
  std::uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | p[i];
  return v;
}

// The fields of the MAC input that precede the message itself (algorithm in auth.hpp).
std::size_t macHeader(const std::string& channel, std::uint32_t sender, std::uint64_t seq,
                      const std::uint8_t* payload, std::uint8_t* h, std::size_t cap) noexcept {
  const std::size_t n = 2 + channel.size() + kFingerprintBytes + 4 + 8;
  if (n > cap) return 0;
  putBe(h, channel.size(), 2);
  std::memcpy(h + 2, channel.data(), channel.size());
  std::uint8_t* p = h + 2 + channel.size();
  std::memcpy(p, payload, kFingerprintBytes);
  putBe(p + kFingerprintBytes, sender, 4);
  putBe(p + kFingerprintBytes + 4, seq, 8);
  return n;
}

constexpr std::size_t kMaxChannel = 256;  // LCM's channel name limit is 63; generous

}  // namespace

std::string bootCounterFile(const std::string& state_dir, std::uint32_t sender) {
  return state_dir + "/uvms-boot-" + std::to_string(sender);
}

std::string replayWindowFile(const std::string& state_dir, std::uint32_t receiver) {
  return state_dir + "/uvms-window-" + std::to_string(receiver);
}

std::uint32_t nextBootCounter(const std::string& state_file) {
  unsigned long long boot = 0;
  {
    std::ifstream in(state_file);
    if (in && !(in >> boot))
      throw std::runtime_error(state_file +
                               ": boot counter file is not a number (delete it only if every "
                               "receiver restarts too: their replay windows are lost)");
  }
  if (boot >= 0xffffffffULL) throw std::runtime_error(state_file + ": boot counter exhausted");
  ++boot;
  const std::string tmp = state_file + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  const std::string text = std::to_string(boot) + "\n";
  const bool ok =
      fd >= 0 && ::write(fd, text.data(), text.size()) == ssize_t(text.size()) && ::fsync(fd) == 0;
  if (fd >= 0) ::close(fd);
  if (!ok || std::rename(tmp.c_str(), state_file.c_str()) != 0)
    throw std::runtime_error(state_file + ": cannot persist the boot counter: " + std::strerror(errno) +
                             " (security.state_dir)");
  return std::uint32_t(boot);
}

void computeTag(const KeyBytes& key, const std::string& channel, std::uint32_t sender, std::uint64_t seq,
                const void* payload, std::size_t size, int tag_bytes, std::uint8_t* out) {
  if (size < std::size_t(kFingerprintBytes) || channel.size() > kMaxChannel)
    throw std::invalid_argument("computeTag: message shorter than its fingerprint or channel too long");
  std::vector<std::uint8_t> in(2 + kMaxChannel + kFingerprintBytes + 12);
  in.resize(macHeader(channel, sender, seq, static_cast<const std::uint8_t*>(payload), in.data(), in.size()));
  const auto* p = static_cast<const std::uint8_t*>(payload);
  in.insert(in.end(), p, p + size);
  std::uint8_t mac[32];
  hmacSha256(key.data(), key.size(), in.data(), in.size(), mac);
  std::memcpy(out, mac, std::size_t(tag_bytes));
}

const char* toString(AuthResult r) noexcept {
  switch (r) {
    case AuthResult::Ok:
      return "authentic";
    case AuthResult::BadTag:
      return "not authentic (tag missing, truncated or wrong, or sender unknown)";
    case AuthResult::Replayed:
      return "replayed (sequence number not newer than the last accepted)";
    case AuthResult::Unauthorised:
      return "sender not authorised on this channel";
  }
  return "?";
}

struct MessageAuth::Key {
  crypto::HmacKey hmac;
};

MessageAuth::MessageAuth(const std::map<std::uint32_t, KeyBytes>& keys, std::uint32_t own_id,
                         std::uint32_t boot, int tag_bytes)
    : own_id_(own_id), boot_(boot), seq_(std::uint64_t(boot) << 32), tag_bytes_(tag_bytes) {
  if (tag_bytes < kMinTagBytes || tag_bytes > kMaxTagBytes)
    throw std::invalid_argument("security.tag_bytes: must be in [" + std::to_string(kMinTagBytes) + ", " +
                                std::to_string(kMaxTagBytes) + "] (got " + std::to_string(tag_bytes) + ")");
  if (!keys.count(own_id))
    throw std::invalid_argument("key file has no key for our own sender id " + std::to_string(own_id));
  for (const auto& [id, key] : keys) {  // std::map: sorted by id
    keys_.emplace_back(id, std::make_unique<Key>(Key{crypto::HmacKey(key)}));
  }
}

MessageAuth::~MessageAuth() = default;

MessageAuth::Key* MessageAuth::find(std::uint32_t id) noexcept {
  auto it = std::lower_bound(keys_.begin(), keys_.end(), id,
                             [](const auto& e, std::uint32_t v) { return e.first < v; });
  return it != keys_.end() && it->first == id ? it->second.get() : nullptr;
}

void MessageAuth::tag(Key& k, const std::string& channel, std::uint32_t sender, std::uint64_t seq,
                      const void* payload, std::size_t size, std::uint8_t* out) {
  std::uint8_t h[2 + kMaxChannel + kFingerprintBytes + 12];
  const std::size_t n =
      macHeader(channel, sender, seq, static_cast<const std::uint8_t*>(payload), h, sizeof(h));
  if (n == 0) throw std::invalid_argument("authentication: channel name too long: " + channel);
  // The key's padded states are kept (crypto::HmacKey): no key schedule per message.
  const crypto::Bytes parts[] = {{h, n}, {payload, size}};
  std::uint8_t mac[crypto::kSha256Bytes];
  k.hmac.mac(parts, 2, mac);
  std::memcpy(out, mac, std::size_t(tag_bytes_));
}

void MessageAuth::sign(const std::string& channel, const void* payload, std::size_t size,
                       std::vector<std::uint8_t>& out) {
  if (size < std::size_t(kFingerprintBytes) || channel.size() > kMaxChannel)
    throw std::invalid_argument("sign: message shorter than its fingerprint or channel too long on " +
                                channel);
  // After 2^32 - 1 messages in one boot the next boot number is used (in memory: the persisted counter
  // is only read at the next start, which then may repeat numbers its receivers reject until it passes
  // them; never a number they would accept twice).
  if ((seq_ & 0xffffffffULL) == 0xffffffffULL) seq_ = std::uint64_t(++boot_) << 32;
  const std::uint64_t seq = ++seq_;
  const auto* p = static_cast<const std::uint8_t*>(payload);
  out.assign(p, p + size);
  out.resize(size + trailerBytes(tag_bytes_));
  std::uint8_t* t = out.data() + size;
  putBe(t, own_id_, 4);
  putBe(t + 4, seq, 8);
  tag(*find(own_id_), channel, own_id_, seq, payload, size, t + 12);
  t[12 + tag_bytes_] = std::uint8_t(tag_bytes_);
}

AuthResult MessageAuth::verify(const std::string& channel, const void* data, std::size_t size, Verified& v) {
  const std::size_t trailer = trailerBytes(tag_bytes_);
  const auto* p = static_cast<const std::uint8_t*>(data);
  // The tag length is ours, never the sender's: a trailer announcing a shorter tag is rejected.
  if (!p || size < trailer + kFingerprintBytes || p[size - 1] != tag_bytes_ || channel.size() > kMaxChannel)
    return AuthResult::BadTag;
  const std::uint8_t* t = p + size - trailer;
  const std::uint32_t sender = std::uint32_t(getBe(t, 4));
  const std::uint64_t seq = getBe(t + 4, 8);
  Key* k = find(sender);
  if (!k) return AuthResult::BadTag;
  std::uint8_t expect[kMaxTagBytes];
  tag(*k, channel, sender, seq, p, size - trailer, expect);
  if (!crypto::equalConstantTime(expect, t + 12, std::size_t(tag_bytes_))) return AuthResult::BadTag;
  v.payload_size = size - trailer;
  v.sender = sender;
  v.seq = seq;
  return AuthResult::Ok;
}

bool MessageAuth::claimedSender(const void* data, std::size_t size, std::uint32_t& sender) const noexcept {
  const std::size_t trailer = trailerBytes(tag_bytes_);
  const auto* p = static_cast<const std::uint8_t*>(data);
  if (!p || size < trailer || p[size - 1] != tag_bytes_) return false;
  sender = std::uint32_t(getBe(p + size - trailer, 4));
  return true;
}

bool MessageAuth::accept(const std::string& channel, const Verified& v) {
  auto [it, fresh] = last_.try_emplace({v.sender, channel}, v.seq);
  if (!fresh) {
    if (v.seq <= it->second) return false;
    it->second = v.seq;
  }
  window_dirty_ = true;
  return true;
}

// One line per (sender, channel): "<sender> <last accepted sequence> <channel>".
void MessageAuth::persistWindow(const std::string& path) {
  window_file_ = path;
  std::ifstream in(path);
  if (!in) return;  // first start
  std::string line;
  for (int no = 1; std::getline(in, line); ++no) {
    if (line.empty()) continue;
    std::istringstream f(line);
    unsigned long long sender = 0, seq = 0;
    std::string channel;
    if (!(f >> sender >> seq >> channel) || sender > 0xffffffffULL)
      throw std::invalid_argument(path + ": line " + std::to_string(no) +
                                  ": not '<sender> <sequence> <channel>' (replay window; delete the file "
                                  "only if every sender restarts too)");
    std::uint64_t& last = last_[{std::uint32_t(sender), channel}];
    last = std::max<std::uint64_t>(last, seq);
  }
}

void MessageAuth::saveWindow(bool sync) {
  if (window_file_.empty() || !window_dirty_) return;
  std::string text;
  for (const auto& [key, seq] : last_)
    text += std::to_string(key.first) + " " + std::to_string(seq) + " " + key.second + "\n";
  const std::string tmp = window_file_ + ".tmp";
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  bool ok = fd >= 0 && ::write(fd, text.data(), text.size()) == ssize_t(text.size());
  if (ok && sync) ok = ::fsync(fd) == 0;
  if (fd >= 0) ::close(fd);
  if (!ok || std::rename(tmp.c_str(), window_file_.c_str()) != 0)
    throw std::runtime_error(window_file_ + ": cannot write the replay window: " + std::strerror(errno) +
                             " (security.state_dir)");
  window_dirty_ = false;
}

}  // namespace uvms::daemon
