// Compact encoding of the cooperative exchange for slow links (acoustic modems: 64 .. 5400 bit/s; the
// bytes and air time of both encodings: daemon/link_budget.hpp), beside the LCM messages of
// messages.hpp that stay for fast links. One packet carries what one agent sends in one slot: its
// proposal (algorithm.md 8.2-8.5: xdot_i*, mu_i for the weighted and projected policies, the common output
// scale factor s_i, the 21 numbers of H_i for the projected one), and at a low rate its vehicle position
// and its estimate of the object pose. Every number is fixed point: a FixedField maps [min, max] onto the
// integers 0 .. 2^bits - 1 (round to nearest), so a decoded value is within maxError(field) = step / 2
// of the sent one; a value outside [min, max] is clamped to the nearer end and its field group is
// flagged in the packet (never wrapped), NaN or Inf is never sent.
//
// Wire format (bits, most significant first, no byte alignment until the end):
//   version (4, kCompactVersion) | policy (2: 0 mean, 1 weighted, 2 projected) |
//   has_proposal (1) | has_position (1) | has_estimate (1) | agent id (8) | seq (8) | slot mod 2^16 (16) |
//   fade goal (1) | fade age (kCompactFadeAgeBits)
//   proposal:  linear xdot (3 x linear) | angular xdot (3 x angular) | [mu (weighted, projected)] |
//              scale | [upper triangle of H, row-major (21 x h) (projected)]
//   position:  3 x position
//   estimate:  3 x estimate_position | 3 x estimate_rotation (rotation vector, axis * angle)
//   saturation flags: one bit per field group present, in the order above
//   zero bits up to the next byte | tag (tag_bytes, compact_auth.hpp; encodeCompact leaves it zero)
// The fade plan (fade_plan.hpp) rides in every packet, whatever blocks it carries: the goal of the
// sender's newest cooperation-factor decision and the slots since it, clamped to kCompactMaxFadeAge (a
// decision that old has finished its ramp: fade_plan.hpp's lead and ramp are validated to be shorter).
// seq is the sender's message counter mod 256 (loss accounting: a gap of n means n - 1 packets lost).
// The slot is sent mod 2^16 and unwrapped by the receiver to the full slot nearest its own expected slot
// (unwrapSlot); a partner's slot is never 2^15 slots away from the receiver's (the replay window of
// compact_auth.hpp is far narrower), so the unwrapping is exact.
//
// Accuracy the receiver must allow for: every decoded number of a field differs from the sent one by at
// most maxError(field); for H the error matrix E has |E|_2 <= |E|_F <= 6 maxError(h), which bounds the
// shift of each eigenvalue (Weyl), so a check of H's eigenvalues in [0, 1] needs that tolerance. With
// mu.min equal to the policy's mu0 (policy.hpp) a decoded mu is never below mu0.
//
// Everything here is noexcept and allocation-free except loading a layout from YAML.
#pragma once
#include <cstdint>
#include <string>

#include "uvms/coop/messages.hpp"
#include "uvms/core/config_map.hpp"
#include "uvms/core/types.hpp"

namespace uvms::coop {

inline constexpr int kCompactVersion = 2;
inline constexpr int kCompactFadeAgeBits = 14;
inline constexpr int kCompactMaxFadeAge = (1 << kCompactFadeAgeBits) - 1;
inline constexpr int kCompactMinTagBytes = 4, kCompactMaxTagBytes = 16, kCompactDefaultTagBytes = 4;
// Largest packet of any valid layout: header, every block at 32 bits a number, flags, the longest tag.
inline constexpr int kCompactMaxBytes =
    (41 + 1 + kCompactFadeAgeBits + 32 * (6 + 1 + 1 + 21 + 3 + 6) + 8 + 7) / 8 + kCompactMaxTagBytes;

// value <-> integer k in [0, 2^bits - 1], value = min + k * step, step = (max - min) / (2^bits - 1).
// Both ends are exact; for a range symmetric about 0 zero is not (it decodes to +-step/2).
struct FixedField {
  double min = -1.0, max = 1.0;
  int bits = 12;  // 1 .. 32
};
double fieldStep(const FixedField& f) noexcept;
double maxError(const FixedField& f) noexcept;  // step / 2: the largest |decoded - sent| for v in range
// k of a finite v (clamped to [0, 2^bits - 1]; *saturated = v outside [min, max]).
std::uint32_t quantize(const FixedField& f, double v, bool* saturated) noexcept;
double dequantize(const FixedField& f, std::uint32_t k) noexcept;

// One field per component kind. The defaults fit a real vehicle's bounds (the resolutions are the steps):
struct CompactLayout {
  FixedField linear{-1.0, 1.0, 12};   // m/s, +-1: 0.49 mm/s
  FixedField angular{-1.0, 1.0, 12};  // rad/s, +-1: 0.49 mrad/s
  FixedField mu{1e-3, 8.0, 16};       // mu0 (policy.hpp default) .. 8: 1.2e-4
  FixedField scale{0.0, 1.0, 12};     // output scale factor, [0, 1]: 2.4e-4 (0 and 1 exact)
  FixedField h{-1.0, 1.0, 12};        // entries of H (eigenvalues in [0, 1], so |entries| <= 1): 4.9e-4
  // m, vehicle position: 0.12 mm (16 bits, 3 cm, would let a proposal packet carry it within a 28-byte
  // acoustic slot, but every message would step the vehicle-distance task's reference by up to 3 cm;
  // with the partners' straight-line extrapolation of the last two, steps a cycle apart, that measured
  // 22 mm of object stretch instead of 0.9 mm at 20 % loss)
  FixedField position{-1000.0, 1000.0, 24};
  FixedField estimate_position{-1000.0, 1000.0, 24};  // m, object position estimate: 0.12 mm
  FixedField estimate_rotation{-3.141592653589793, 3.141592653589793,
                               17};         // rad, rotation vector: 0.048 mrad
  int tag_bytes = kCompactDefaultTagBytes;  // kCompactMinTagBytes .. kCompactMaxTagBytes
};

// Throws ConfigError "<where>.<field>: problem" on min >= max, a non-finite bound, bits outside 1 .. 32,
// or tag_bytes outside [kCompactMinTagBytes, kCompactMaxTagBytes].
void validateLayout(const CompactLayout& l, const std::string& where);
// From a YAML map: optional keys linear, angular, mu, scale, h, position, estimate_position,
// estimate_rotation (each {min, max, bits}, every key optional, the default above otherwise) and
// tag_bytes; errors name the file and the key (config_map.hpp). Reads only its own keys (the caller
// calls m.finish()).
CompactLayout loadCompactLayout(ConfigMap& m);

// Saturation flags, one per field group (CompactPacket::saturated_flags).
enum CompactFlag : std::uint32_t {
  kSatLinear = 1u << 0,
  kSatAngular = 1u << 1,
  kSatMu = 1u << 2,
  kSatScale = 1u << 3,
  kSatH = 1u << 4,
  kSatPosition = 1u << 5,
  kSatEstimatePosition = 1u << 6,
  kSatEstimateRotation = 1u << 7,
};

struct CompactPacket {
  int agent_id = 0;        // 0 .. 255 (the sender id of the authentication: compact_auth.hpp)
  std::uint8_t seq = 0;    // the sender's message counter mod 256
  std::int32_t slot = 0;   // >= 0; sent mod 2^16
  bool fade_goal = false;  // the sender's newest fade decision (fade_plan.hpp): true = cooperate
  int fade_age = 0;        // slots since that decision, >= 0 (clamped to kCompactMaxFadeAge on the wire)
  bool has_proposal = false;
  Vector6 xdot = Vector6::Zero();  // [linear (m/s); angular (rad/s)]
  double mu = 1.0;                 // weighted and projected policies only
  double scale = 1.0;
  Matrix6 H = Matrix6::Identity();  // projected policy only (its upper triangle is sent)
  bool has_position = false;
  Vector3 position = Vector3::Zero();
  bool has_estimate = false;
  Vector3 estimate_position = Vector3::Zero();
  Vector3 estimate_rotation = Vector3::Zero();
  std::uint32_t saturated_flags = 0;  // CompactFlag: set by the encoder (ignored on input), decoded
};

// Outcome of decoding (decodeCompact: Ok .. BadSlot) or of receiving (CompactAuth::receive: all).
enum class CompactStatus {
  Ok,
  Truncated,      // shorter than the size its header announces, or than a header
  Malformed,      // longer than its header announces, nonzero padding bits, unknown policy code
  WrongVersion,   // version nibble not kCompactVersion
  WrongPolicy,    // encoded for another coordination policy than the receiver's
  BadSlot,        // the unwrapped slot is negative
  OwnEcho,        // our own packet looped back by the transport: ignored, not an error
  UnknownSender,  // no key for the sender id
  BadTag,         // the tag does not match (wrong key, altered byte, other channel)
  Replayed,       // slot not newer than the last accepted one of that sender on that channel
  Stale,          // slot older than the receiver's expected slot minus max_age_slots
  TooEarly        // slot newer than the receiver's expected slot plus max_lead_slots
};
const char* compactStatusName(CompactStatus s) noexcept;

// Bytes of a packet (tag included) with the given blocks; -1 for an invalid tag length.
int compactSize(const CompactLayout& l, PolicyKind p, bool proposal, bool position, bool estimate) noexcept;

// Encode into buf (capacity cap): returns the bytes written, tag space included (zeroed), or -1 if cap
// is too small, agent_id is outside 0 .. 255, slot < 0 or a number to send is NaN or Inf (nothing
// invalid is sent). *saturated (optional) receives the flags written.
int encodeCompact(const CompactLayout& l, PolicyKind p, const CompactPacket& in, std::uint8_t* buf, int cap,
                  std::uint32_t* saturated = nullptr) noexcept;

// Decode a whole packet (tag included, not checked here: CompactAuth::receive does). expectedSlot is the
// receiver's current slot (< 0: unknown, unwrapped against 0). On Ok every field of out is set (absent
// blocks: the defaults of CompactPacket).
CompactStatus decodeCompact(const CompactLayout& l, PolicyKind p, const std::uint8_t* buf, int size,
                            std::int32_t expectedSlot, CompactPacket& out) noexcept;

// The full slot congruent to wire mod 2^16 nearest to expected: expected + d with d in [-2^15, 2^15).
std::int32_t unwrapSlot(std::uint16_t wire, std::int32_t expected) noexcept;

// The agent id a packet's header claims (-1: too short or wrong version). Not authentic.
int compactSender(const std::uint8_t* buf, int size) noexcept;
// The slot mod 2^16 a packet's header holds (-1: too short or wrong version).
int compactWireSlot(const std::uint8_t* buf, int size) noexcept;

}  // namespace uvms::coop
