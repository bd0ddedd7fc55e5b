// Cooperative exchange messages (algorithm.md 8.2-8.5): codec and validation.
//
// The exchanged payload is exactly what the paper claims: per agent and cycle the optimal object twist
// xdot_i* (six numbers) plus the sender id and the cycle sequence number (msgs/coop_twist_t.lcm), with
// the weight mu_i as a seventh number (coop_twist_mu_t), or with mu_i and the 21 numbers of the upper
// triangle of H_i (coop_twist_ext_t) for the extended policy; the common output scale factor is one
// more message of one number (coop_scale_t). The partner vehicle positions for the vehicle-distance
// task travel at a low rate as coop_position_t. The object is identified by the channel name
// (COOP_<object>_TWIST[_MU|_EXT], COOP_<object>_SCALE, COOP_<object>_POS). The agents' estimates of
// the object pose travel at a low rate as coop_estimate_t (COOP_<object>_EST), for the shared estimate.
//
// An Exchange is one agent's endpoint: it packs the agent's own messages into preallocated buffers and
// validates every incoming byte string. Malformed, truncated, duplicated, out-of-order, foreign
// (agent not in the configured partner set, or another object's channel), non-finite or out-of-range
// messages are rejected and counted; only accepted payloads are stored, so nothing else can reach the
// solver. Every message carries the slot number of the cycle that made it (seq). The Exchange keeps,
// per partner, a short ring of the last kExchangeHistory accepted proposals and scales with their
// slots, so that the combination of slot k can use every partner's payload of exactly slot k even when
// the partner's payload of slot k + 1 has already arrived (agreement delay, agent.hpp); a partner whose
// payload of that slot is missing contributes its newest older one (zero-order hold), which is counted.
// Everything after construction is allocation-free and noexcept.
#pragma once
#include <array>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "uvms/coop/fade_plan.hpp"
#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/crypto/hmac.hpp"

namespace uvms::coop {

struct CompactLayout;
struct CompactReplay;
struct CompactPacket;
class CompactAuth;

// Maximum number of agents carrying one object (self included).
inline constexpr int kMaxAgents = 8;
// Largest encoded exchange message in bytes (coop_twist_ext_t is 238).
inline constexpr int kMaxMessageBytes = 256;
// Accepted proposals and scales kept per partner (>= the agent's kMaxAgreementDelay + 2, so the slot
// k - d is still there when the partner is one cycle ahead).
inline constexpr int kExchangeHistory = 8;
// A partner position farther than this from the world origin is rejected as invalid [m].
inline constexpr double kMaxPositionNorm = 1.0e6;
// A rotation vector longer than this is not a rotation vector of log(R) (|.| <= pi) [rad].
inline constexpr double kMaxRotationNorm = 3.14159265358979323846 + 1e-9;

enum class PolicyKind {
  Mean,      // paper: arithmetic mean of the xdot_i* (6 numbers)
  Weighted,  // mu-weighted mean, mu_i sent as a 7th number
  Projected  // extended: mu-weighted mean projected on the intersection of range(H_i) (28 numbers)
};

// "mean" | "weighted" | "projected"; throws std::invalid_argument naming the value otherwise.
PolicyKind parsePolicy(const std::string& name);
const char* policyName(PolicyKind p) noexcept;

// Decoded payload of one agent's exchange message.
struct Proposal {
  int agent_id = -1;
  int32_t seq = -1;
  Vector6 xdot = Vector6::Zero();
  double mu = 1.0;                  // 1 for the mean policy (not sent)
  Matrix6 H = Matrix6::Identity();  // identity unless the extended policy sends it
};

// A partner's vehicle position (coop_position_t, decoded).
struct PartnerPosition {
  int agent_id = -1;
  int32_t seq = -1;  // the sender's slot of the measurement
  double t = 0.0;    // the sender's time of the measurement [s]
  Vector3 position = Vector3::Zero();
};

// A partner's estimate of the object pose (coop_estimate_t, decoded): the shared object estimate
// (agent.hpp AgentConfig::estimate_period).
struct PartnerEstimate {
  int agent_id = -1;
  int32_t seq = -1;  // the sender's slot of the estimate
  double t = 0.0;    // the sender's time of the estimate [s]
  Vector3 position = Vector3::Zero();
  Vector3 rotation = Vector3::Zero();  // rotation vector of wRo, |.| <= pi
};

// Encoded size in bytes of the message used by a policy (62 / 70 / 238), of coop_scale_t (22), of
// coop_position_t (46) and of coop_estimate_t (70).
int encodedSize(PolicyKind p) noexcept;
int scaleEncodedSize() noexcept;
int positionEncodedSize() noexcept;
int estimateEncodedSize() noexcept;

// Encode into buf (capacity cap). Return the number of bytes, or -1 if cap is too small, the agent id
// or any number is out of range or not finite (nothing invalid is ever sent).
int encodeProposal(PolicyKind p, const Proposal& in, uint8_t* buf, int cap) noexcept;
// scale in [0, 1] (0: the sender holds the object, agent.hpp CoopMode).
int encodeScale(int agentId, int32_t seq, double scale, uint8_t* buf, int cap) noexcept;
// |position| <= kMaxPositionNorm, t finite.
int encodePosition(const PartnerPosition& in, uint8_t* buf, int cap) noexcept;
// |position| <= kMaxPositionNorm, |rotation| <= pi (+1e-9), t finite.
int encodeEstimate(const PartnerEstimate& in, uint8_t* buf, int cap) noexcept;

// Upper triangle (row-major, 21 numbers) <-> symmetric 6 x 6.
void packUpper(const Matrix6& H, double* out21) noexcept;
void unpackUpper(const double* in21, Matrix6& H) noexcept;

// Outcome of validating one received message.
enum class Verdict {
  Accepted,
  OwnEcho,         // our own message looped back by the transport: ignored, not an error
  UnknownChannel,  // not a cooperation channel of this exchange (another object): rejected
  Truncated,       // shorter than the encoded size of the type of its channel
  Malformed,       // wrong fingerprint (wrong type), trailing bytes, undecodable
  ForeignAgent,    // sender not in the configured partner set
  Duplicate,       // sequence number equal to the last accepted one from that sender
  OutOfOrder,      // sequence number lower than the last accepted one from that sender
  NonFinite,       // NaN/Inf in a payload number
  InvalidValue,    // mu <= 0, H not a valid admissible-subspace matrix, scale outside [0, 1], seq < 0,
                   // |position| > kMaxPositionNorm, |rotation vector| > pi
  OutOfBounds,     // plausible in form, but beyond the configured bounds (ExchangeConfig): |xdot| or mu
                   // too large, or a slot number too far ahead of the receiver's slot
  BadTag,          // compact packet: no key for the sender, or a tag that does not verify
  Replayed         // compact packet: slot not newer than the sender's last one, or outside the window
};
const char* verdictName(Verdict v) noexcept;

struct ExchangeCounters {
  uint64_t accepted = 0, own_echo = 0;
  uint64_t unknown_channel = 0, truncated = 0, malformed = 0, foreign_agent = 0, duplicate = 0,
           out_of_order = 0, non_finite = 0, invalid_value = 0, out_of_bounds = 0, bad_tag = 0, replayed = 0;
  uint64_t held = 0;     // gather(): partner payload of the requested slot missing, another one held
  uint64_t missing = 0;  // gather(): partner never heard from, left out of the combination
  uint64_t scale_held = 0, scale_missing = 0;
  uint64_t extrapolated = 0;        // gather(): a partner's transmission missed, its proposal extrapolated
  uint64_t positions_accepted = 0;  // coop_position_t messages accepted (also counted in accepted)
  uint64_t estimates_accepted = 0;  // coop_estimate_t messages accepted (also counted in accepted)
  uint64_t rejected() const noexcept {
    return unknown_channel + truncated + malformed + foreign_agent + duplicate + out_of_order + non_finite +
           invalid_value + out_of_bounds + bad_tag + replayed;
  }
};

struct ExchangeConfig {
  std::string object = "OBJ";  // object name: channel prefix COOP_<object>_ (letters, digits, '_')
  int self_id = 0;             // 0 .. 32767
  std::vector<int> partners;   // agent ids of the others carrying the same object
  PolicyKind policy = PolicyKind::Weighted;
  // Bounds of a plausible payload, checked before anything is stored (Verdict::OutOfBounds). The agent
  // derives them from its configuration (agent.cpp); these defaults only bound absurd numbers.
  double max_linear_speed = 1e6;   // |linear part of xdot| [m/s]
  double max_angular_speed = 1e6;  // |angular part of xdot| [rad/s]
  double mu_min = 0.0;             // mu in [mu_min, mu_max] (and always > 0)
  double mu_max = 1e9;
  // A sequence number more than this many slots ahead of the receiver's slot (setExpectedSlot) is
  // rejected: with the shared clock a partner is never that far ahead, and accepting it would make every
  // later real message "out of order".
  int32_t max_lead_slots = 1 << 20;
  // Compact packets (compact.hpp) instead of the LCM messages: one signed packet per transmission on
  // COOP_<object>_PKT carrying the proposal, the scale and, when due, the position and the estimate (the
  // delayed exchange over a slow link, agent.hpp). Needs every agent's key (own included; agent ids
  // 0 .. 255); packets are authenticated (CompactAuth, truncated tag) and replay-checked on receipt.
  bool compact = false;
  std::shared_ptr<const CompactLayout> layout;  // null: the defaults of compact.hpp
  int32_t max_age_slots = 256;                  // replay window behind the receiver's slot
  std::map<std::uint32_t, crypto::KeyBytes> keys;
  double period = 0.01;  // s per slot (the time of a position or estimate that came in a packet)
  // Delayed exchange: every partner transmits once every transmit_interval_slots slots (0: unknown, no
  // extrapolation). When a partner's transmission that the combination needs has not been heard (lost),
  // gather() does not hold the partner's newest proposal but extrapolates it linearly, along the slope of
  // its newest two, to the slot of that missed transmission (at most extrapolate_intervals intervals
  // past the newest): the sender combined its new proposal, and a held one would stretch the object by
  // the whole change of that proposal times the interval. Without a loss nothing is extrapolated, so
  // every agent still combines the same numbers. An extrapolated proposal is never larger (norm) than
  // the larger of the two it comes from.
  int32_t transmit_interval_slots = 0;
  int extrapolate_intervals = 2;
  // With transmit_interval_slots: a missed transmission is predicted along the receiver's own trend
  // (gather's OwnProposalTrend; where it does not know the slots, along the slope above), and a packet
  // without a proposal counts as missed: its sender combines its current proposal (agent.hpp own_trend).
  // Without: a packet without a proposal means its sender held its previous one, and so does gather().
  // The same in every agent of a team.
  bool own_trend = false;
  // Compact: the timing of the fades every packet announces (fade_plan.hpp).
  FadeTiming fade_timing;
};

// What gather() knows of the receiver's own proposals: the change of its own xdot* from slot `from` to
// slot `to` (false: not known, e.g. older than the receiver keeps). The partners steer the same object
// to the same goal, so over a lost transmission a partner's proposal changes as the receiver's own does
// (ExchangeConfig::transmit_interval_slots).
class OwnProposalTrend {
 public:
  virtual bool change(int32_t from, int32_t to, Vector6& d) const noexcept = 0;

 protected:
  ~OwnProposalTrend() = default;
};

class Exchange {
 public:
  // Throws std::invalid_argument on an empty/invalid object name, ids out of range, self in the
  // partner set, duplicates, no partner, or more than kMaxAgents agents.
  explicit Exchange(const ExchangeConfig& cfg);
  ~Exchange();
  Exchange(const Exchange&) = delete;
  Exchange& operator=(const Exchange&) = delete;

  const ExchangeConfig& config() const noexcept { return cfg_; }
  int numAgents() const noexcept { return static_cast<int>(cfg_.partners.size()) + 1; }
  const std::string& twistChannel() const noexcept { return twistChannel_; }
  const std::string& scaleChannel() const noexcept { return scaleChannel_; }
  const std::string& positionChannel() const noexcept { return positionChannel_; }
  const std::string& estimateChannel() const noexcept { return estimateChannel_; }
  const std::string& packetChannel() const noexcept { return packetChannel_; }
  // Regular expression matching every cooperation channel (for transport subscriptions): "COOP_.*".
  static const char* channelPattern() noexcept { return "COOP_.*"; }

  // Encode own messages into the internal buffers (proposal.agent_id is forced to self_id).
  Status packProposal(const Proposal& own) noexcept;
  Status packScale(int32_t seq, double scale) noexcept;
  Status packPosition(int32_t seq, double t, const Vector3& position) noexcept;
  Status packEstimate(int32_t seq, double t, const Isometry& wTo) noexcept;
  // Compact: encode and sign one packet (agent_id and seq are set here). InvalidArgument when not
  // compact or the packet cannot be encoded; NonFiniteInput for NaN/Inf.
  Status packPacket(CompactPacket& pkt) noexcept;
  const uint8_t* packetBytes() const noexcept { return txPacket_.data(); }
  // The last packed packet as the partners decode it (after packPacket returned Ok).
  const CompactPacket& sentPacket() const noexcept { return *txDecoded_; }
  int packetSize() const noexcept { return txPacketSize_; }
  // Bytes of a packet with the given blocks (compact), of the LCM messages otherwise.
  int packetBytesFor(bool proposal, bool position, bool estimate) const noexcept;
  const uint8_t* proposalBytes() const noexcept { return txProposal_.data(); }
  int proposalSize() const noexcept { return txProposalSize_; }
  const uint8_t* scaleBytes() const noexcept { return txScale_.data(); }
  int scaleSize() const noexcept { return txScaleSize_; }
  const uint8_t* positionBytes() const noexcept { return txPosition_.data(); }
  int positionSize() const noexcept { return txPositionSize_; }
  const uint8_t* estimateBytes() const noexcept { return txEstimate_.data(); }
  int estimateSize() const noexcept { return txEstimateSize_; }

  // The receiver's current slot (the agent sets it every cycle, also while idle); -1: unknown, no lead
  // check.
  void setExpectedSlot(int32_t slot) noexcept { expected_ = slot; }
  int32_t expectedSlot() const noexcept { return expected_; }

  // Validate one received message; only Accepted ones change the stored partner payloads.
  Verdict receive(const char* channel, const uint8_t* data, int size) noexcept;

  // Every agent's proposal of slot seq in ascending agent-id order (own included, at *selfIndex):
  // each partner's accepted payload of exactly that slot, else its newest older one (else, when every
  // kept payload is newer, its oldest kept one), both counted as held; partners never heard from are
  // omitted (counted). Returns the number of entries written to out (capacity kMaxAgents).
  // trend: the receiver's own proposals, which own_trend predicts a missed transmission by (null, or
  // where it does not know the slots: along the partner's slope).
  int gather(int32_t seq, const Proposal& own, Proposal* out, int* selfIndex,
             const OwnProposalTrend* trend = nullptr) noexcept;
  // Common output scale factor of slot seq: min of own and every partner's factor of that slot,
  // chosen as in gather() (held ones counted; a partner never heard from does not lower it).
  double commonScale(int32_t seq, double ownScale) noexcept;
  // Compact: the cooperation factor of slot k, min of own and of every partner's announced fade
  // (fade_plan.hpp; a partner never heard from holds: 0).
  double commonFade(int32_t k, double own) const noexcept;

  // Number of partners whose proposal / scale of slot seq has been accepted (and is still kept).
  int freshProposals(int32_t seq) const noexcept;
  int freshScales(int32_t seq) const noexcept;

  // Partners by index 0 .. numPartners()-1 (ascending id): id, slot of the newest accepted proposal
  // (-1: never heard from), and the newest accepted position measured before slot `before` (false:
  // none). A position of slot n is used from slot n + 1 on, whenever it arrives, so every deployment
  // (one process, several, lockstep or not) feeds the same positions to the same cycles.
  int numPartners() const noexcept { return numPartners_; }
  int partnerId(int k) const noexcept { return slots_[static_cast<std::size_t>(k)].id; }
  int32_t newestProposalSeq(int k) const noexcept;
  bool partnerPosition(int k, int32_t before, PartnerPosition& out) const noexcept;
  // The same and, when kept, the accepted position just before it (for a velocity estimate); returns
  // how many of the two were found (0, 1 or 2).
  int partnerPositions(int k, int32_t before, PartnerPosition& newest,
                       PartnerPosition& previous) const noexcept;
  // Partner k's newest accepted object estimate (false: none yet).
  bool partnerEstimate(int k, PartnerEstimate& out) const noexcept;

  const ExchangeCounters& counters() const noexcept { return counters_; }
  void resetCounters() noexcept { counters_ = ExchangeCounters{}; }

 private:
  int partnerIndex(int id) const noexcept;
  Verdict count(Verdict v) noexcept;

  // One partner: rings of the accepted payloads (insertion order = ascending seq) and its position.
  struct Slot {
    int id = -1;
    int64_t numProposals = 0, numScales = 0;  // accepted so far (ring index = count % kExchangeHistory)
    std::array<Proposal, kExchangeHistory> proposals{};
    std::array<int32_t, kExchangeHistory> proposalSeq{};
    std::array<int32_t, kExchangeHistory> scaleSeq{};
    std::array<double, kExchangeHistory> scale{};
    int64_t numPositions = 0;
    std::array<PartnerPosition, kExchangeHistory> positions{};
    std::array<int32_t, kExchangeHistory> positionSeq{};
    int64_t numEstimates = 0;
    int32_t newestPacketSeq = -1;  // newest accepted packet of any content (compact packets)
    FadeHistory fade;              // its announced fade decisions (compact packets)
    PartnerEstimate estimate{};    // the newest (the shared estimate uses only that)
    const Proposal& newest() const noexcept {
      return proposals[static_cast<std::size_t>((numProposals - 1) % kExchangeHistory)];
    }
    int32_t newestScaleSeq() const noexcept {
      return scaleSeq[static_cast<std::size_t>((numScales - 1) % kExchangeHistory)];
    }
  };
  // Validate one decoded payload of partner slot s and store it (nothing is stored unless Accepted).
  bool tooFarAhead(int32_t seq) const noexcept;
  Verdict storeProposal(Slot& s, int id, int32_t seq, Proposal p) noexcept;
  Verdict storeScale(Slot& s, int32_t seq, double scale) noexcept;
  Verdict storePosition(Slot& s, int id, int32_t seq, PartnerPosition pos) noexcept;
  Verdict storeEstimate(Slot& s, int id, int32_t seq, PartnerEstimate est) noexcept;
  Verdict receivePacket(const uint8_t* data, int size) noexcept;
  // gather()'s extrapolation of partner slot s's proposal p (ring position r) to a missed transmission.
  void extrapolateMissed(const Slot& s, int r, int32_t seq, Proposal& p,
                         const OwnProposalTrend* trend) noexcept;
  // Ring position of the entry of slot seq (exact), else of the newest older one, else of the oldest
  // kept one; *exact says which. -1: nothing kept.
  static int pick(const std::array<int32_t, kExchangeHistory>& seqs, int64_t count, int32_t seq,
                  bool* exact) noexcept;
  ExchangeConfig cfg_;
  std::string twistChannel_, scaleChannel_, positionChannel_, estimateChannel_, packetChannel_;
  std::unique_ptr<CompactLayout> layout_;
  std::unique_ptr<CompactAuth> auth_;
  std::unique_ptr<CompactPacket> rxPacket_, txDecoded_;
  int authChannel_ = -1;
  uint8_t txCount_ = 0;
  std::vector<uint8_t> txPacket_;
  int txPacketSize_ = 0;
  std::array<Slot, kMaxAgents> slots_{};
  int numPartners_ = 0;
  std::array<uint8_t, kMaxMessageBytes> txProposal_{}, txScale_{}, txPosition_{}, txEstimate_{};
  int txProposalSize_ = 0, txScaleSize_ = 0, txPositionSize_ = 0, txEstimateSize_ = 0;
  ExchangeCounters counters_;
  int32_t expected_ = -1;
};

}  // namespace uvms::coop
