#include "uvms/coop/compact.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

namespace uvms::coop {

namespace {

constexpr int kHeaderBits = 4 + 2 + 3 + 8 + 8 + 16 + 1 + kCompactFadeAgeBits;

int policyCode(PolicyKind p) noexcept {
  return p == PolicyKind::Mean ? 0 : p == PolicyKind::Weighted ? 1 : 2;
}

double levels(int bits) noexcept {
  return std::ldexp(1.0, bits) - 1.0;  // 2^bits - 1, exact in a double for bits <= 32
}

// MSB-first bit writer over a zeroed buffer (the caller has checked the capacity).
class BitWriter {
 public:
  explicit BitWriter(std::uint8_t* buf) noexcept : buf_(buf) {}
  void put(std::uint32_t v, int bits) noexcept {
    for (int i = bits - 1; i >= 0; --i, ++pos_)
      if ((v >> i) & 1u) buf_[pos_ >> 3] = std::uint8_t(buf_[pos_ >> 3] | (0x80u >> (pos_ & 7)));
  }

 private:
  std::uint8_t* buf_;
  int pos_ = 0;
};

class BitReader {
 public:
  BitReader(const std::uint8_t* buf, int bits) noexcept : buf_(buf), end_(bits) {}
  // The caller has checked that the bits are there (sizes are known from the header).
  std::uint32_t get(int bits) noexcept {
    std::uint32_t v = 0;
    for (int i = 0; i < bits && pos_ < end_; ++i, ++pos_)
      v = (v << 1) | ((buf_[pos_ >> 3] >> (7 - (pos_ & 7))) & 1u);
    return v;
  }
  int pos() const noexcept { return pos_; }

 private:
  const std::uint8_t* buf_;
  int end_;
  int pos_ = 0;
};

bool hasMu(PolicyKind p) noexcept {
  return p != PolicyKind::Mean;
}

int proposalBits(const CompactLayout& l, PolicyKind p) noexcept {
  int b = 3 * l.linear.bits + 3 * l.angular.bits + l.scale.bits + 3;  // + flags linear, angular, scale
  if (hasMu(p)) b += l.mu.bits + 1;
  if (p == PolicyKind::Projected) b += 21 * l.h.bits + 1;
  return b;
}

int payloadBits(const CompactLayout& l, PolicyKind p, bool proposal, bool position, bool estimate) noexcept {
  return kHeaderBits + (proposal ? proposalBits(l, p) : 0) + (position ? 3 * l.position.bits + 1 : 0) +
         (estimate ? 3 * l.estimate_position.bits + 3 * l.estimate_rotation.bits + 2 : 0);
}

bool finite(const CompactPacket& in, PolicyKind p) noexcept {
  if (in.has_proposal &&
      !(in.xdot.allFinite() && std::isfinite(in.scale) && (!hasMu(p) || std::isfinite(in.mu)) &&
        (p != PolicyKind::Projected || in.H.allFinite())))
    return false;
  if (in.has_position && !in.position.allFinite()) return false;
  return !in.has_estimate || (in.estimate_position.allFinite() && in.estimate_rotation.allFinite());
}

// Writes n values of one field group, returns whether one of them saturated.
template <class Get>
bool putGroup(BitWriter& w, const FixedField& f, int n, Get value) noexcept {
  bool any = false;
  for (int i = 0; i < n; ++i) {
    bool sat = false;
    w.put(quantize(f, value(i), &sat), f.bits);
    any = any || sat;
  }
  return any;
}

}  // namespace

double fieldStep(const FixedField& f) noexcept {
  return (f.max - f.min) / levels(f.bits);
}

double maxError(const FixedField& f) noexcept {
  return 0.5 * fieldStep(f);
}

std::uint32_t quantize(const FixedField& f, double v, bool* saturated) noexcept {
  const bool below = v<f.min, above = v> f.max;
  if (saturated) *saturated = below || above;
  const double n = levels(f.bits);
  if (below) return 0;
  if (above) return std::uint32_t(n);
  const double k = std::nearbyint((v - f.min) / (f.max - f.min) * n);
  return std::uint32_t(k < 0.0 ? 0.0 : k > n ? n : k);
}

double dequantize(const FixedField& f, std::uint32_t k) noexcept {
  const double n = levels(f.bits);
  if (double(k) >= n) return f.max;  // the upper end exactly, not min + n * step
  return f.min + (f.max - f.min) * (double(k) / n);
}

void validateLayout(const CompactLayout& l, const std::string& where) {
  const auto check = [&](const FixedField& f, const char* name) {
    const std::string key = where.empty() ? name : where + "." + name;
    if (!(std::isfinite(f.min) && std::isfinite(f.max) && f.min < f.max))
      throw ConfigError(key + ": min and max must be finite with min < max (got [" + std::to_string(f.min) +
                        ", " + std::to_string(f.max) + "])");
    if (f.bits < 1 || f.bits > 32)
      throw ConfigError(key + ".bits: must be in [1, 32] (got " + std::to_string(f.bits) + ")");
  };
  check(l.linear, "linear");
  check(l.angular, "angular");
  check(l.mu, "mu");
  check(l.scale, "scale");
  check(l.h, "h");
  check(l.position, "position");
  check(l.estimate_position, "estimate_position");
  check(l.estimate_rotation, "estimate_rotation");
  if (l.tag_bytes < kCompactMinTagBytes || l.tag_bytes > kCompactMaxTagBytes)
    throw ConfigError((where.empty() ? std::string() : where + ".") + "tag_bytes: must be in [" +
                      std::to_string(kCompactMinTagBytes) + ", " + std::to_string(kCompactMaxTagBytes) +
                      "] (got " + std::to_string(l.tag_bytes) + ")");
}

CompactLayout loadCompactLayout(ConfigMap& m) {
  CompactLayout l;
  const auto field = [&](const char* name, FixedField& f) {
    if (!m.has(name)) return;
    ConfigMap c = m.child(name);
    c.checkKeys({"min", "max", "bits"});
    f.min = c.getDouble("min", f.min);
    f.max = c.getDouble("max", f.max);
    f.bits = c.getInt("bits", f.bits);
    if (!(f.min < f.max)) c.fail("max", "must be > min (" + std::to_string(f.min) + ")");
    if (f.bits < 1 || f.bits > 32) c.fail("bits", "must be in [1, 32] (got " + std::to_string(f.bits) + ")");
    c.finish();
  };
  field("linear", l.linear);
  field("angular", l.angular);
  field("mu", l.mu);
  field("scale", l.scale);
  field("h", l.h);
  field("position", l.position);
  field("estimate_position", l.estimate_position);
  field("estimate_rotation", l.estimate_rotation);
  l.tag_bytes = m.getInt("tag_bytes", l.tag_bytes);
  if (l.tag_bytes < kCompactMinTagBytes || l.tag_bytes > kCompactMaxTagBytes)
    m.fail("tag_bytes", "must be in [" + std::to_string(kCompactMinTagBytes) + ", " +
                            std::to_string(kCompactMaxTagBytes) + "] (got " + std::to_string(l.tag_bytes) +
                            ")");
  validateLayout(l, m.file() + ": " + m.path());  // the whole layout (the checks above name the key)
  return l;
}

const char* compactStatusName(CompactStatus s) noexcept {
  switch (s) {
    case CompactStatus::Ok:
      return "ok";
    case CompactStatus::Truncated:
      return "truncated";
    case CompactStatus::Malformed:
      return "malformed";
    case CompactStatus::WrongVersion:
      return "wrong version";
    case CompactStatus::WrongPolicy:
      return "wrong policy";
    case CompactStatus::BadSlot:
      return "bad slot";
    case CompactStatus::OwnEcho:
      return "own echo";
    case CompactStatus::UnknownSender:
      return "unknown sender";
    case CompactStatus::BadTag:
      return "bad tag";
    case CompactStatus::Replayed:
      return "replayed";
    case CompactStatus::Stale:
      return "stale";
    case CompactStatus::TooEarly:
      return "too early";
  }
  return "?";
}

int compactSize(const CompactLayout& l, PolicyKind p, bool proposal, bool position, bool estimate) noexcept {
  if (l.tag_bytes < kCompactMinTagBytes || l.tag_bytes > kCompactMaxTagBytes) return -1;
  return (payloadBits(l, p, proposal, position, estimate) + 7) / 8 + l.tag_bytes;
}

int encodeCompact(const CompactLayout& l, PolicyKind p, const CompactPacket& in, std::uint8_t* buf, int cap,
                  std::uint32_t* saturated) noexcept {
  const int size = compactSize(l, p, in.has_proposal, in.has_position, in.has_estimate);
  if (!buf || size < 0 || size > cap || in.agent_id < 0 || in.agent_id > 255 || in.slot < 0 || !finite(in, p))
    return -1;
  std::memset(buf, 0, std::size_t(size));
  BitWriter w(buf);
  w.put(kCompactVersion, 4);
  w.put(std::uint32_t(policyCode(p)), 2);
  w.put(in.has_proposal, 1);
  w.put(in.has_position, 1);
  w.put(in.has_estimate, 1);
  w.put(std::uint32_t(in.agent_id), 8);
  w.put(in.seq, 8);
  w.put(std::uint32_t(in.slot) & 0xffffu, 16);
  w.put(in.fade_goal, 1);
  w.put(std::uint32_t(std::clamp(in.fade_age, 0, kCompactMaxFadeAge)), kCompactFadeAgeBits);
  std::uint32_t flags = 0;
  // The flag bits in wire order (one per present group), written after the blocks.
  std::uint32_t wire[8];
  int nWire = 0;
  const auto note = [&](bool sat, std::uint32_t flag) {
    if (sat) flags |= flag;
    wire[nWire++] = sat;
  };
  if (in.has_proposal) {
    note(putGroup(w, l.linear, 3, [&](int i) { return in.xdot[i]; }), kSatLinear);
    note(putGroup(w, l.angular, 3, [&](int i) { return in.xdot[3 + i]; }), kSatAngular);
    if (hasMu(p)) note(putGroup(w, l.mu, 1, [&](int) { return in.mu; }), kSatMu);
    note(putGroup(w, l.scale, 1, [&](int) { return in.scale; }), kSatScale);
    if (p == PolicyKind::Projected) {
      double upper[21];
      packUpper(in.H, upper);
      note(putGroup(w, l.h, 21, [&](int i) { return upper[i]; }), kSatH);
    }
  }
  if (in.has_position) note(putGroup(w, l.position, 3, [&](int i) { return in.position[i]; }), kSatPosition);
  if (in.has_estimate) {
    note(putGroup(w, l.estimate_position, 3, [&](int i) { return in.estimate_position[i]; }),
         kSatEstimatePosition);
    note(putGroup(w, l.estimate_rotation, 3, [&](int i) { return in.estimate_rotation[i]; }),
         kSatEstimateRotation);
  }
  for (int i = 0; i < nWire; ++i) w.put(wire[i], 1);
  if (saturated) *saturated = flags;
  return size;
}

std::int32_t unwrapSlot(std::uint16_t wire, std::int32_t expected) noexcept {
  const std::uint16_t here = std::uint16_t(std::uint32_t(expected) & 0xffffu);
  const int d = int(std::int16_t(std::uint16_t(wire - here)));  // in [-2^15, 2^15)
  return std::int32_t(std::int64_t(expected) + d);
}

int compactSender(const std::uint8_t* buf, int size) noexcept {
  if (!buf || size < (kHeaderBits + 7) / 8) return -1;
  BitReader r(buf, size * 8);
  if (r.get(4) != std::uint32_t(kCompactVersion)) return -1;
  r.get(5);
  return int(r.get(8));
}

int compactWireSlot(const std::uint8_t* buf, int size) noexcept {
  if (compactSender(buf, size) < 0) return -1;
  BitReader r(buf, size * 8);
  r.get(4 + 2 + 3 + 8 + 8);
  return int(r.get(16));
}

CompactStatus decodeCompact(const CompactLayout& l, PolicyKind p, const std::uint8_t* buf, int size,
                            std::int32_t expectedSlot, CompactPacket& out) noexcept {
  if (!buf || size < (kHeaderBits + 7) / 8 + l.tag_bytes) return CompactStatus::Truncated;
  BitReader r(buf, size * 8);
  if (r.get(4) != std::uint32_t(kCompactVersion)) return CompactStatus::WrongVersion;
  const std::uint32_t code = r.get(2);
  if (code > 2) return CompactStatus::Malformed;
  if (code != std::uint32_t(policyCode(p))) return CompactStatus::WrongPolicy;
  CompactPacket d;
  d.has_proposal = r.get(1);
  d.has_position = r.get(1);
  d.has_estimate = r.get(1);
  const int want = compactSize(l, p, d.has_proposal, d.has_position, d.has_estimate);
  if (want < 0) return CompactStatus::Malformed;
  if (size < want) return CompactStatus::Truncated;
  if (size > want) return CompactStatus::Malformed;
  d.agent_id = int(r.get(8));
  d.seq = std::uint8_t(r.get(8));
  d.slot = unwrapSlot(std::uint16_t(r.get(16)), expectedSlot < 0 ? 0 : expectedSlot);
  d.fade_goal = r.get(1);
  d.fade_age = int(r.get(kCompactFadeAgeBits));
  std::uint32_t groups[8];
  int nGroups = 0;
  if (d.has_proposal) {
    for (int i = 0; i < 3; ++i) d.xdot[i] = dequantize(l.linear, r.get(l.linear.bits));
    for (int i = 0; i < 3; ++i) d.xdot[3 + i] = dequantize(l.angular, r.get(l.angular.bits));
    groups[nGroups++] = kSatLinear;
    groups[nGroups++] = kSatAngular;
    if (hasMu(p)) {
      d.mu = dequantize(l.mu, r.get(l.mu.bits));
      groups[nGroups++] = kSatMu;
    }
    d.scale = dequantize(l.scale, r.get(l.scale.bits));
    groups[nGroups++] = kSatScale;
    if (p == PolicyKind::Projected) {
      double upper[21];
      for (double& u : upper) u = dequantize(l.h, r.get(l.h.bits));
      unpackUpper(upper, d.H);
      groups[nGroups++] = kSatH;
    }
  }
  if (d.has_position) {
    for (int i = 0; i < 3; ++i) d.position[i] = dequantize(l.position, r.get(l.position.bits));
    groups[nGroups++] = kSatPosition;
  }
  if (d.has_estimate) {
    for (int i = 0; i < 3; ++i)
      d.estimate_position[i] = dequantize(l.estimate_position, r.get(l.estimate_position.bits));
    for (int i = 0; i < 3; ++i)
      d.estimate_rotation[i] = dequantize(l.estimate_rotation, r.get(l.estimate_rotation.bits));
    groups[nGroups++] = kSatEstimatePosition;
    groups[nGroups++] = kSatEstimateRotation;
  }
  for (int i = 0; i < nGroups; ++i)
    if (r.get(1)) d.saturated_flags |= groups[i];
  const int payloadEnd = (size - l.tag_bytes) * 8;
  while (r.pos() < payloadEnd)
    if (r.get(1)) return CompactStatus::Malformed;  // padding must be zero
  if (d.slot < 0) return CompactStatus::BadSlot;
  out = d;
  return CompactStatus::Ok;
}

}  // namespace uvms::coop
