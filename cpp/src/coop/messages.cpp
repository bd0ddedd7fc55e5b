#include "uvms/coop/messages.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <uvms_msgs/coop_estimate_t.hpp>
#include <uvms_msgs/coop_position_t.hpp>
#include <uvms_msgs/coop_scale_t.hpp>
#include <uvms_msgs/coop_twist_ext_t.hpp>
#include <uvms_msgs/coop_twist_mu_t.hpp>
#include <uvms_msgs/coop_twist_t.hpp>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/compact_auth.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::coop {

namespace {

// An admissible-subspace matrix: symmetric by construction (upper triangle), eigenvalues in [0, 1].
// tol: 1e-9 for full precision; a fixed-point H is off by up to 6 maxError(h) in every eigenvalue (Weyl,
// compact.hpp).
bool validH(const Matrix6& H, double tol) noexcept {
  Eigen::SelfAdjointEigenSolver<Matrix6> es(H, Eigen::EigenvaluesOnly);
  if (es.info() != Eigen::Success) return false;
  return es.eigenvalues().minCoeff() >= -tol && es.eigenvalues().maxCoeff() <= 1.0 + tol;
}

bool validObjectName(const std::string& s) {
  if (s.empty() || s.size() > 40) return false;
  for (char c : s)
    if (!((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_'))
      return false;
  return true;
}

// Fingerprint check without decoding: first 8 bytes, big endian.
int64_t readFingerprint(const uint8_t* p) noexcept {
  uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return static_cast<int64_t>(v);
}

}  // namespace

PolicyKind parsePolicy(const std::string& name) {
  if (name == "mean") return PolicyKind::Mean;
  if (name == "weighted") return PolicyKind::Weighted;
  if (name == "projected") return PolicyKind::Projected;
  throw std::invalid_argument("coop policy: unknown value '" + name +
                              "' (expected mean, weighted or projected)");
}

const char* policyName(PolicyKind p) noexcept {
  switch (p) {
    case PolicyKind::Mean:
      return "mean";
    case PolicyKind::Weighted:
      return "weighted";
    case PolicyKind::Projected:
      return "projected";
  }
  return "?";
}

const char* verdictName(Verdict v) noexcept {
  switch (v) {
    case Verdict::Accepted:
      return "accepted";
    case Verdict::OwnEcho:
      return "own_echo";
    case Verdict::UnknownChannel:
      return "unknown_channel";
    case Verdict::Truncated:
      return "truncated";
    case Verdict::Malformed:
      return "malformed";
    case Verdict::ForeignAgent:
      return "foreign_agent";
    case Verdict::Duplicate:
      return "duplicate";
    case Verdict::OutOfOrder:
      return "out_of_order";
    case Verdict::NonFinite:
      return "non_finite";
    case Verdict::InvalidValue:
      return "invalid_value";
    case Verdict::OutOfBounds:
      return "out_of_bounds";
    case Verdict::BadTag:
      return "bad_tag";
    case Verdict::Replayed:
      return "replayed";
  }
  return "?";
}

int encodedSize(PolicyKind p) noexcept {
  switch (p) {
    case PolicyKind::Mean:
      return uvms_msgs::coop_twist_t{}.getEncodedSize();
    case PolicyKind::Weighted:
      return uvms_msgs::coop_twist_mu_t{}.getEncodedSize();
    case PolicyKind::Projected:
      return uvms_msgs::coop_twist_ext_t{}.getEncodedSize();
  }
  return -1;
}

int scaleEncodedSize() noexcept {
  return uvms_msgs::coop_scale_t{}.getEncodedSize();
}

int positionEncodedSize() noexcept {
  return uvms_msgs::coop_position_t{}.getEncodedSize();
}

int estimateEncodedSize() noexcept {
  return uvms_msgs::coop_estimate_t{}.getEncodedSize();
}

void packUpper(const Matrix6& H, double* out21) noexcept {
  int k = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) out21[k++] = H(i, j);
}

void unpackUpper(const double* in21, Matrix6& H) noexcept {
  int k = 0;
  for (int i = 0; i < 6; ++i)
    for (int j = i; j < 6; ++j) {
      H(i, j) = in21[k];
      H(j, i) = in21[k];
      ++k;
    }
}

int encodeProposal(PolicyKind p, const Proposal& in, uint8_t* buf, int cap) noexcept {
  if (in.agent_id < 0 || in.agent_id > 32767 || in.seq < 0) return -1;
  if (!in.xdot.allFinite()) return -1;
  switch (p) {
    case PolicyKind::Mean: {
      uvms_msgs::coop_twist_t m;
      m.agent_id = static_cast<int16_t>(in.agent_id);
      m.seq = in.seq;
      for (int i = 0; i < 6; ++i) m.xdot[i] = in.xdot(i);
      if (m.getEncodedSize() > cap) return -1;
      return m.encode(buf, 0, cap);
    }
    case PolicyKind::Weighted: {
      if (!(std::isfinite(in.mu) && in.mu > 0.0)) return -1;
      uvms_msgs::coop_twist_mu_t m;
      m.agent_id = static_cast<int16_t>(in.agent_id);
      m.seq = in.seq;
      for (int i = 0; i < 6; ++i) m.xdot[i] = in.xdot(i);
      m.mu = in.mu;
      if (m.getEncodedSize() > cap) return -1;
      return m.encode(buf, 0, cap);
    }
    case PolicyKind::Projected: {
      if (!(std::isfinite(in.mu) && in.mu > 0.0) || !in.H.allFinite()) return -1;
      uvms_msgs::coop_twist_ext_t m;
      m.agent_id = static_cast<int16_t>(in.agent_id);
      m.seq = in.seq;
      for (int i = 0; i < 6; ++i) m.xdot[i] = in.xdot(i);
      m.mu = in.mu;
      packUpper(in.H, m.h_upper);
      if (m.getEncodedSize() > cap) return -1;
      return m.encode(buf, 0, cap);
    }
  }
  return -1;
}

int encodeScale(int agentId, int32_t seq, double scale, uint8_t* buf, int cap) noexcept {
  if (agentId < 0 || agentId > 32767 || seq < 0 || !std::isfinite(scale) || !(scale >= 0.0 && scale <= 1.0))
    return -1;
  uvms_msgs::coop_scale_t m;
  m.agent_id = static_cast<int16_t>(agentId);
  m.seq = seq;
  m.scale = scale;
  if (m.getEncodedSize() > cap) return -1;
  return m.encode(buf, 0, cap);
}

int encodePosition(const PartnerPosition& in, uint8_t* buf, int cap) noexcept {
  if (in.agent_id < 0 || in.agent_id > 32767 || in.seq < 0 || !std::isfinite(in.t) ||
      !in.position.allFinite() || in.position.norm() > kMaxPositionNorm)
    return -1;
  uvms_msgs::coop_position_t m;
  m.agent_id = static_cast<int16_t>(in.agent_id);
  m.seq = in.seq;
  m.t = in.t;
  for (int i = 0; i < 3; ++i) m.position[i] = in.position(i);
  if (m.getEncodedSize() > cap) return -1;
  return m.encode(buf, 0, cap);
}

int encodeEstimate(const PartnerEstimate& in, uint8_t* buf, int cap) noexcept {
  if (in.agent_id < 0 || in.agent_id > 32767 || in.seq < 0 || !std::isfinite(in.t) ||
      !in.position.allFinite() || !in.rotation.allFinite() || in.position.norm() > kMaxPositionNorm ||
      in.rotation.norm() > kMaxRotationNorm)
    return -1;
  uvms_msgs::coop_estimate_t m;
  m.agent_id = static_cast<int16_t>(in.agent_id);
  m.seq = in.seq;
  m.t = in.t;
  for (int i = 0; i < 3; ++i) {
    m.position[i] = in.position(i);
    m.rotation[i] = in.rotation(i);
  }
  if (m.getEncodedSize() > cap) return -1;
  return m.encode(buf, 0, cap);
}

Exchange::Exchange(const ExchangeConfig& cfg) : cfg_(cfg) {
  const std::string where = "coop exchange: ";
  if (!validObjectName(cfg.object))
    throw std::invalid_argument(where + "object name '" + cfg.object +
                                "' must be 1-40 characters of letters, digits and '_'");
  if (cfg.self_id < 0 || cfg.self_id > 32767)
    throw std::invalid_argument(where + "self_id " + std::to_string(cfg.self_id) + " outside 0..32767");
  if (cfg.partners.empty()) throw std::invalid_argument(where + "partners: at least one partner is required");
  if (static_cast<int>(cfg.partners.size()) + 1 > kMaxAgents)
    throw std::invalid_argument(where + "partners: at most " + std::to_string(kMaxAgents) +
                                " agents in total");
  std::vector<int> sorted = cfg.partners;
  std::sort(sorted.begin(), sorted.end());
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    if (sorted[i] < 0 || sorted[i] > 32767)
      throw std::invalid_argument(where + "partner id " + std::to_string(sorted[i]) + " outside 0..32767");
    if (sorted[i] == cfg.self_id)
      throw std::invalid_argument(where + "partners: contains the agent's own id " +
                                  std::to_string(cfg.self_id));
    if (i > 0 && sorted[i] == sorted[i - 1])
      throw std::invalid_argument(where + "partners: duplicate id " + std::to_string(sorted[i]));
  }
  auto bound = [&](double v, const char* key) {
    if (!(std::isfinite(v) && v > 0.0))
      throw std::invalid_argument(where + key + " must be finite and > 0 (got " + std::to_string(v) + ")");
  };
  bound(cfg.max_linear_speed, "max_linear_speed");
  bound(cfg.max_angular_speed, "max_angular_speed");
  bound(cfg.mu_max, "mu_max");
  if (!(std::isfinite(cfg.mu_min) && cfg.mu_min >= 0.0 && cfg.mu_min < cfg.mu_max))
    throw std::invalid_argument(where + "mu_min must be finite, >= 0 and < mu_max");
  if (cfg.max_lead_slots < 0) throw std::invalid_argument(where + "max_lead_slots must be >= 0");
  cfg_.partners = sorted;
  numPartners_ = static_cast<int>(sorted.size());
  for (int k = 0; k < numPartners_; ++k)
    slots_[static_cast<std::size_t>(k)].id = sorted[static_cast<std::size_t>(k)];
  const std::string base = "COOP_" + cfg.object + "_";
  switch (cfg.policy) {
    case PolicyKind::Mean:
      twistChannel_ = base + "TWIST";
      break;
    case PolicyKind::Weighted:
      twistChannel_ = base + "TWIST_MU";
      break;
    case PolicyKind::Projected:
      twistChannel_ = base + "TWIST_EXT";
      break;
  }
  scaleChannel_ = base + "SCALE";
  positionChannel_ = base + "POS";
  estimateChannel_ = base + "EST";
  packetChannel_ = base + "PKT";
  if (cfg.compact) {
    layout_ = std::make_unique<CompactLayout>(cfg.layout ? *cfg.layout : CompactLayout{});
    validateLayout(*layout_, "coop exchange: compact");
    for (int id : sorted)
      if (id > 255)
        throw std::invalid_argument(where + "compact packets carry agent ids 0..255 (got " +
                                    std::to_string(id) + ")");
    if (cfg.self_id > 255)
      throw std::invalid_argument(where + "compact packets carry agent ids 0..255 (got " +
                                  std::to_string(cfg.self_id) + ")");
    CompactReplay replay;
    replay.max_lead_slots = std::min<int32_t>(cfg.max_lead_slots, 16384);
    replay.max_age_slots = std::min<int32_t>(cfg.max_age_slots, 16384);
    auth_ = std::make_unique<CompactAuth>(cfg.keys, cfg.self_id, layout_->tag_bytes, replay);
    authChannel_ = auth_->addChannel(packetChannel_);
    rxPacket_ = std::make_unique<CompactPacket>();
    txDecoded_ = std::make_unique<CompactPacket>();
    txPacket_.assign(static_cast<std::size_t>(kCompactMaxBytes), 0);
  }
}

Exchange::~Exchange() = default;

Status Exchange::packPacket(CompactPacket& pkt) noexcept {
  if (!auth_) return Status::InvalidArgument;
  pkt.agent_id = cfg_.self_id;
  pkt.seq = txCount_;
  const int n =
      encodeCompact(*layout_, cfg_.policy, pkt, txPacket_.data(), static_cast<int>(txPacket_.size()));
  txPacketSize_ = 0;
  if (n < 0) {
    const bool finite = pkt.xdot.allFinite() && std::isfinite(pkt.mu) && std::isfinite(pkt.scale) &&
                        pkt.H.allFinite() && pkt.position.allFinite() && pkt.estimate_position.allFinite() &&
                        pkt.estimate_rotation.allFinite();
    return finite ? Status::InvalidArgument : Status::NonFiniteInput;
  }
  if (!auth_->sign(authChannel_, pkt.slot, txPacket_.data(), n)) return Status::InvalidArgument;
  // What the partners will decode (fixed point): the sender combines exactly these numbers too.
  if (decodeCompact(*layout_, cfg_.policy, txPacket_.data(), n, pkt.slot, *txDecoded_) != CompactStatus::Ok)
    return Status::InvalidArgument;
  ++txCount_;
  txPacketSize_ = n;
  return Status::Ok;
}

int Exchange::packetBytesFor(bool proposal, bool position, bool estimate) const noexcept {
  if (layout_) return compactSize(*layout_, cfg_.policy, proposal, position, estimate);
  return (proposal ? encodedSize(cfg_.policy) + scaleEncodedSize() : 0) +
         (position ? positionEncodedSize() : 0) + (estimate ? estimateEncodedSize() : 0);
}

// One compact packet: decoded, authenticated and replay-checked by CompactAuth (nothing unauthenticated
// gets further), then every block through the same checks as the LCM messages. The packet is accepted
// only if all its blocks are; its slot is the sequence number of each.
Verdict Exchange::receivePacket(const uint8_t* data, int size) noexcept {
  CompactPacket& pk = *rxPacket_;
  switch (auth_->receive(authChannel_, *layout_, cfg_.policy, data, size, expected_, pk)) {
    case CompactStatus::Ok:
      break;
    case CompactStatus::Truncated:
      return Verdict::Truncated;
    case CompactStatus::Malformed:
    case CompactStatus::WrongVersion:
    case CompactStatus::WrongPolicy:
      return Verdict::Malformed;
    case CompactStatus::BadSlot:
      return Verdict::InvalidValue;
    case CompactStatus::OwnEcho:
      return Verdict::OwnEcho;
    case CompactStatus::UnknownSender:
    case CompactStatus::BadTag:
      return Verdict::BadTag;
    case CompactStatus::Replayed:
    case CompactStatus::Stale:
      return Verdict::Replayed;
    case CompactStatus::TooEarly:
      return Verdict::OutOfBounds;
  }
  const int id = pk.agent_id;
  if (id == cfg_.self_id) return Verdict::OwnEcho;
  const int k = partnerIndex(id);
  if (k < 0) return Verdict::ForeignAgent;
  Slot& s = slots_[static_cast<std::size_t>(k)];
  const int32_t seq = pk.slot;
  if (pk.has_proposal) {
    Proposal p;
    p.xdot = pk.xdot;
    p.mu = cfg_.policy == PolicyKind::Mean ? 1.0 : pk.mu;
    if (cfg_.policy == PolicyKind::Projected) p.H = pk.H;
    Verdict v = storeProposal(s, id, seq, p);
    if (v != Verdict::Accepted) return v;
    v = storeScale(s, seq, pk.scale);
    if (v != Verdict::Accepted) return v;
  }
  const double t = static_cast<double>(seq) * cfg_.period;
  if (pk.has_position) {
    PartnerPosition pp;
    pp.t = t;
    pp.position = pk.position;
    const Verdict v = storePosition(s, id, seq, pp);
    if (v != Verdict::Accepted) return v;
  }
  if (pk.has_estimate) {
    PartnerEstimate e;
    e.t = t;
    e.position = pk.estimate_position;
    e.rotation = pk.estimate_rotation;
    const Verdict v = storeEstimate(s, id, seq, e);
    if (v != Verdict::Accepted) return v;
  }
  s.fade.hear(seq, pk.fade_age, pk.fade_age >= kCompactMaxFadeAge, pk.fade_goal);
  s.newestPacketSeq = std::max(s.newestPacketSeq, seq);
  return Verdict::Accepted;
}

double Exchange::commonFade(int32_t k, double own) const noexcept {
  double c = own;
  for (int i = 0; i < numPartners_; ++i)
    c = std::min(c, slots_[static_cast<std::size_t>(i)].fade.at(k, cfg_.fade_timing));
  return c;
}

int Exchange::partnerIndex(int id) const noexcept {
  for (int k = 0; k < numPartners_; ++k)
    if (slots_[static_cast<std::size_t>(k)].id == id) return k;
  return -1;
}

Verdict Exchange::count(Verdict v) noexcept {
  switch (v) {
    case Verdict::Accepted:
      ++counters_.accepted;
      break;
    case Verdict::OwnEcho:
      ++counters_.own_echo;
      break;
    case Verdict::UnknownChannel:
      ++counters_.unknown_channel;
      break;
    case Verdict::Truncated:
      ++counters_.truncated;
      break;
    case Verdict::Malformed:
      ++counters_.malformed;
      break;
    case Verdict::ForeignAgent:
      ++counters_.foreign_agent;
      break;
    case Verdict::Duplicate:
      ++counters_.duplicate;
      break;
    case Verdict::OutOfOrder:
      ++counters_.out_of_order;
      break;
    case Verdict::NonFinite:
      ++counters_.non_finite;
      break;
    case Verdict::InvalidValue:
      ++counters_.invalid_value;
      break;
    case Verdict::OutOfBounds:
      ++counters_.out_of_bounds;
      break;
    case Verdict::BadTag:
      ++counters_.bad_tag;
      break;
    case Verdict::Replayed:
      ++counters_.replayed;
      break;
  }
  return v;
}

Status Exchange::packProposal(const Proposal& own) noexcept {
  Proposal p = own;
  p.agent_id = cfg_.self_id;
  const int n = encodeProposal(cfg_.policy, p, txProposal_.data(), kMaxMessageBytes);
  if (n < 0) {
    txProposalSize_ = 0;
    return own.xdot.allFinite() && std::isfinite(own.mu) ? Status::InvalidArgument : Status::NonFiniteInput;
  }
  txProposalSize_ = n;
  return Status::Ok;
}

Status Exchange::packScale(int32_t seq, double scale) noexcept {
  const int n = encodeScale(cfg_.self_id, seq, scale, txScale_.data(), kMaxMessageBytes);
  if (n < 0) {
    txScaleSize_ = 0;
    return std::isfinite(scale) ? Status::InvalidArgument : Status::NonFiniteInput;
  }
  txScaleSize_ = n;
  return Status::Ok;
}

Status Exchange::packPosition(int32_t seq, double t, const Vector3& position) noexcept {
  PartnerPosition p;
  p.agent_id = cfg_.self_id;
  p.seq = seq;
  p.t = t;
  p.position = position;
  const int n = encodePosition(p, txPosition_.data(), kMaxMessageBytes);
  if (n < 0) {
    txPositionSize_ = 0;
    return std::isfinite(t) && position.allFinite() ? Status::InvalidArgument : Status::NonFiniteInput;
  }
  txPositionSize_ = n;
  return Status::Ok;
}

Status Exchange::packEstimate(int32_t seq, double t, const Isometry& wTo) noexcept {
  PartnerEstimate e;
  e.agent_id = cfg_.self_id;
  e.seq = seq;
  e.t = t;
  e.position = wTo.translation();
  e.rotation = logSO3(wTo.linear());
  const int n = encodeEstimate(e, txEstimate_.data(), kMaxMessageBytes);
  if (n < 0) {
    txEstimateSize_ = 0;
    return wTo.matrix().allFinite() && std::isfinite(t) ? Status::InvalidArgument : Status::NonFiniteInput;
  }
  txEstimateSize_ = n;
  return Status::Ok;
}

Verdict Exchange::receive(const char* channel, const uint8_t* data, int size) noexcept {
  if (channel == nullptr || data == nullptr || size < 0) return count(Verdict::Malformed);
  // Compact: only signed packets; the LCM messages are not taken (they would bypass the tag).
  if (auth_) {
    if (std::strcmp(channel, packetChannel_.c_str()) != 0) return count(Verdict::UnknownChannel);
    return count(receivePacket(data, size));
  }
  const bool isTwist = std::strcmp(channel, twistChannel_.c_str()) == 0;
  const bool isScale = !isTwist && std::strcmp(channel, scaleChannel_.c_str()) == 0;
  const bool isPosition = !isTwist && !isScale && std::strcmp(channel, positionChannel_.c_str()) == 0;
  const bool isEstimate =
      !isTwist && !isScale && !isPosition && std::strcmp(channel, estimateChannel_.c_str()) == 0;
  if (!isTwist && !isScale && !isPosition && !isEstimate) return count(Verdict::UnknownChannel);

  int64_t expectedFp = 0;
  int expectedSize = 0;
  if (isEstimate) {
    expectedFp = uvms_msgs::coop_estimate_t::getHash();
    expectedSize = estimateEncodedSize();
  } else if (isPosition) {
    expectedFp = uvms_msgs::coop_position_t::getHash();
    expectedSize = positionEncodedSize();
  } else if (isScale) {
    expectedFp = uvms_msgs::coop_scale_t::getHash();
    expectedSize = scaleEncodedSize();
  } else {
    switch (cfg_.policy) {
      case PolicyKind::Mean:
        expectedFp = uvms_msgs::coop_twist_t::getHash();
        break;
      case PolicyKind::Weighted:
        expectedFp = uvms_msgs::coop_twist_mu_t::getHash();
        break;
      case PolicyKind::Projected:
        expectedFp = uvms_msgs::coop_twist_ext_t::getHash();
        break;
    }
    expectedSize = encodedSize(cfg_.policy);
  }
  if (size >= 8 && readFingerprint(data) != expectedFp) return count(Verdict::Malformed);
  if (size < expectedSize) return count(Verdict::Truncated);
  if (size > expectedSize) return count(Verdict::Malformed);

  int id = -1;
  int32_t seq = -1;
  Proposal p;
  double scale = 1.0;
  PartnerPosition pos;
  PartnerEstimate est;
  if (isEstimate) {
    uvms_msgs::coop_estimate_t m;
    if (m.decode(data, 0, size) != size) return count(Verdict::Malformed);
    id = m.agent_id;
    seq = m.seq;
    est.t = m.t;
    for (int i = 0; i < 3; ++i) {
      est.position(i) = m.position[i];
      est.rotation(i) = m.rotation[i];
    }
  } else if (isPosition) {
    uvms_msgs::coop_position_t m;
    if (m.decode(data, 0, size) != size) return count(Verdict::Malformed);
    id = m.agent_id;
    seq = m.seq;
    pos.t = m.t;
    for (int i = 0; i < 3; ++i) pos.position(i) = m.position[i];
  } else if (isScale) {
    uvms_msgs::coop_scale_t m;
    if (m.decode(data, 0, size) != size) return count(Verdict::Malformed);
    id = m.agent_id;
    seq = m.seq;
    scale = m.scale;
  } else {
    switch (cfg_.policy) {
      case PolicyKind::Mean: {
        uvms_msgs::coop_twist_t m;
        if (m.decode(data, 0, size) != size) return count(Verdict::Malformed);
        id = m.agent_id;
        seq = m.seq;
        for (int i = 0; i < 6; ++i) p.xdot(i) = m.xdot[i];
        p.mu = 1.0;
        break;
      }
      case PolicyKind::Weighted: {
        uvms_msgs::coop_twist_mu_t m;
        if (m.decode(data, 0, size) != size) return count(Verdict::Malformed);
        id = m.agent_id;
        seq = m.seq;
        for (int i = 0; i < 6; ++i) p.xdot(i) = m.xdot[i];
        p.mu = m.mu;
        break;
      }
      case PolicyKind::Projected: {
        uvms_msgs::coop_twist_ext_t m;
        if (m.decode(data, 0, size) != size) return count(Verdict::Malformed);
        id = m.agent_id;
        seq = m.seq;
        for (int i = 0; i < 6; ++i) p.xdot(i) = m.xdot[i];
        p.mu = m.mu;
        for (int i = 0; i < 21; ++i)
          if (!std::isfinite(m.h_upper[i])) return count(Verdict::NonFinite);
        unpackUpper(m.h_upper, p.H);
        break;
      }
    }
  }
  if (id == cfg_.self_id) return count(Verdict::OwnEcho);
  const int k = partnerIndex(id);
  if (k < 0) return count(Verdict::ForeignAgent);
  Slot& s = slots_[static_cast<std::size_t>(k)];
  if (isEstimate) return count(storeEstimate(s, id, seq, est));
  if (isPosition) return count(storePosition(s, id, seq, pos));
  if (isScale) return count(storeScale(s, seq, scale));
  return count(storeProposal(s, id, seq, p));
}

// The checks after the form of each payload (finite, valid, within the bounds), before anything is
// stored; then the sequence checks and the store.
bool Exchange::tooFarAhead(int32_t seq) const noexcept {
  return expected_ >= 0 && int64_t(seq) > int64_t(expected_) + int64_t(cfg_.max_lead_slots);
}

Verdict Exchange::storeEstimate(Slot& s, int id, int32_t seq, PartnerEstimate est) noexcept {
  if (!std::isfinite(est.t) || !est.position.allFinite() || !est.rotation.allFinite())
    return Verdict::NonFinite;
  if (seq < 0 || est.position.norm() > kMaxPositionNorm || est.rotation.norm() > kMaxRotationNorm)
    return Verdict::InvalidValue;
  if (tooFarAhead(seq)) return Verdict::OutOfBounds;
  if (s.numEstimates > 0 && seq == s.estimate.seq) return Verdict::Duplicate;
  if (s.numEstimates > 0 && seq < s.estimate.seq) return Verdict::OutOfOrder;
  est.agent_id = id;
  est.seq = seq;
  s.estimate = est;
  ++s.numEstimates;
  ++counters_.estimates_accepted;
  return Verdict::Accepted;
}

Verdict Exchange::storePosition(Slot& s, int id, int32_t seq, PartnerPosition pos) noexcept {
  if (!std::isfinite(pos.t) || !pos.position.allFinite()) return Verdict::NonFinite;
  if (seq < 0 || pos.position.norm() > kMaxPositionNorm) return Verdict::InvalidValue;
  if (tooFarAhead(seq)) return Verdict::OutOfBounds;
  const int32_t newest =
      s.numPositions > 0 ? s.positionSeq[static_cast<std::size_t>((s.numPositions - 1) % kExchangeHistory)]
                         : -1;
  if (s.numPositions > 0 && seq == newest) return Verdict::Duplicate;
  if (s.numPositions > 0 && seq < newest) return Verdict::OutOfOrder;
  pos.agent_id = id;
  pos.seq = seq;
  const auto r = static_cast<std::size_t>(s.numPositions % kExchangeHistory);
  s.positions[r] = pos;
  s.positionSeq[r] = seq;
  ++s.numPositions;
  ++counters_.positions_accepted;
  return Verdict::Accepted;
}

Verdict Exchange::storeScale(Slot& s, int32_t seq, double scale) noexcept {
  if (!std::isfinite(scale)) return Verdict::NonFinite;
  if (seq < 0 || !(scale >= 0.0 && scale <= 1.0)) return Verdict::InvalidValue;
  if (tooFarAhead(seq)) return Verdict::OutOfBounds;
  if (s.numScales > 0 && seq == s.newestScaleSeq()) return Verdict::Duplicate;
  if (s.numScales > 0 && seq < s.newestScaleSeq()) return Verdict::OutOfOrder;
  const auto r = static_cast<std::size_t>(s.numScales % kExchangeHistory);
  s.scaleSeq[r] = seq;
  s.scale[r] = scale;
  ++s.numScales;
  return Verdict::Accepted;
}

Verdict Exchange::storeProposal(Slot& s, int id, int32_t seq, Proposal p) noexcept {
  if (!p.xdot.allFinite() || !std::isfinite(p.mu)) return Verdict::NonFinite;
  if (seq < 0 || !(p.mu > 0.0)) return Verdict::InvalidValue;
  const double tolH = layout_ ? 6.0 * maxError(layout_->h) + 1e-9 : 1e-9;
  if (cfg_.policy == PolicyKind::Projected && !validH(p.H, tolH)) return Verdict::InvalidValue;
  if (tooFarAhead(seq) || p.xdot.head<3>().norm() > cfg_.max_linear_speed ||
      p.xdot.tail<3>().norm() > cfg_.max_angular_speed ||
      (cfg_.policy != PolicyKind::Mean && !(p.mu >= cfg_.mu_min && p.mu <= cfg_.mu_max)))
    return Verdict::OutOfBounds;
  if (s.numProposals > 0 && seq == s.newest().seq) return Verdict::Duplicate;
  if (s.numProposals > 0 && seq < s.newest().seq) return Verdict::OutOfOrder;
  p.agent_id = id;
  p.seq = seq;
  const auto r = static_cast<std::size_t>(s.numProposals % kExchangeHistory);
  s.proposals[r] = p;
  s.proposalSeq[r] = seq;
  ++s.numProposals;
  return Verdict::Accepted;
}

int Exchange::pick(const std::array<int32_t, kExchangeHistory>& seqs, int64_t count, int32_t seq,
                   bool* exact) noexcept {
  *exact = false;
  const int64_t kept = std::min<int64_t>(count, kExchangeHistory);
  int oldest = -1;
  // Newest first: the first entry <= seq is the exact one or the newest older one.
  for (int64_t i = count - 1; i >= count - kept; --i) {
    const int r = static_cast<int>(i % kExchangeHistory);
    const int32_t q = seqs[static_cast<std::size_t>(r)];
    if (q == seq) {
      *exact = true;
      return r;
    }
    if (q < seq) return r;
    oldest = r;
  }
  return oldest;
}

int Exchange::gather(int32_t seq, const Proposal& own, Proposal* out, int* selfIndex,
                     const OwnProposalTrend* trend) noexcept {
  int n = 0;
  bool selfPlaced = false;
  for (int k = 0; k <= numPartners_; ++k) {
    const Slot* s = k < numPartners_ ? &slots_[static_cast<std::size_t>(k)] : nullptr;
    if (!selfPlaced && (s == nullptr || s->id > cfg_.self_id)) {
      out[n] = own;
      out[n].agent_id = cfg_.self_id;
      if (selfIndex) *selfIndex = n;
      ++n;
      selfPlaced = true;
    }
    if (s == nullptr) break;
    bool exact = false;
    const int r = pick(s->proposalSeq, s->numProposals, seq, &exact);
    if (r < 0) {
      ++counters_.missing;
      continue;
    }
    if (!exact) ++counters_.held;
    out[n] = s->proposals[static_cast<std::size_t>(r)];
    if (cfg_.transmit_interval_slots > 0) extrapolateMissed(*s, r, seq, out[n], trend);
    ++n;
  }
  return n;
}

void Exchange::extrapolateMissed(const Slot& s, int r, int32_t seq, Proposal& p,
                                 const OwnProposalTrend* trend) noexcept {
  const int32_t interval = cfg_.transmit_interval_slots;
  const int32_t newest = s.proposalSeq[static_cast<std::size_t>(r)];
  // A packet without proposal: with own_trend its sender combined its current proposal, which counts as
  // missed; without, the sender held its previous one (ExchangeConfig::own_trend).
  const int32_t heard = cfg_.own_trend ? newest : std::max(newest, s.newestPacketSeq);
  if (heard > seq || seq - heard < interval) return;  // nothing missed (or a packet from ahead)
  // The sender's last transmission <= seq that was not heard, counted in intervals from the newest heard.
  const int32_t missedSlot = heard + ((seq - heard) / interval) * interval;
  Vector6 d;
  if (cfg_.own_trend && trend != nullptr && trend->change(newest, missedSlot, d)) {
    p.xdot += d;
    ++counters_.extrapolated;
    return;
  }
  const int32_t horizon = std::min(missedSlot - newest, cfg_.extrapolate_intervals * interval);
  // The slope of the newest two proposals, if they are at most two intervals apart (else: hold).
  int64_t i2 = -1;
  for (int64_t i = s.numProposals - 1; i >= std::max<int64_t>(0, s.numProposals - kExchangeHistory); --i)
    if (s.proposalSeq[static_cast<std::size_t>(i % kExchangeHistory)] < newest) {
      i2 = i;
      break;
    }
  if (i2 < 0 || horizon <= 0) return;
  const std::size_t r2 = static_cast<std::size_t>(i2 % kExchangeHistory);
  const int32_t gap = newest - s.proposalSeq[r2];
  if (gap <= 0 || gap > 2 * interval) return;
  const Vector6& older = s.proposals[r2].xdot;
  const double largest = std::max(p.xdot.norm(), older.norm());
  p.xdot += (p.xdot - older) * (static_cast<double>(horizon) / static_cast<double>(gap));
  // Never faster than the newer two: a proposal that rose to a saturated one (the start, a phase
  // change) would be carried past it (measured: twice the partner's speed for 8 s after the start,
  // 0.35 m of object stretch instead of 49 mm over the acoustic link's seed 8).
  const double n = p.xdot.norm();
  if (n > largest) p.xdot *= largest / n;
  ++counters_.extrapolated;
}

double Exchange::commonScale(int32_t seq, double ownScale) noexcept {
  double s = ownScale;
  for (int k = 0; k < numPartners_; ++k) {
    const Slot& sl = slots_[static_cast<std::size_t>(k)];
    bool exact = false;
    const int r = pick(sl.scaleSeq, sl.numScales, seq, &exact);
    if (r < 0) {
      ++counters_.scale_missing;
      continue;
    }
    if (!exact) ++counters_.scale_held;
    s = std::min(s, sl.scale[static_cast<std::size_t>(r)]);
  }
  return s;
}

int Exchange::freshProposals(int32_t seq) const noexcept {
  int n = 0;
  for (int k = 0; k < numPartners_; ++k) {
    const Slot& s = slots_[static_cast<std::size_t>(k)];
    bool exact = false;
    if (pick(s.proposalSeq, s.numProposals, seq, &exact) >= 0 && exact) ++n;
  }
  return n;
}

int Exchange::freshScales(int32_t seq) const noexcept {
  int n = 0;
  for (int k = 0; k < numPartners_; ++k) {
    const Slot& s = slots_[static_cast<std::size_t>(k)];
    bool exact = false;
    if (pick(s.scaleSeq, s.numScales, seq, &exact) >= 0 && exact) ++n;
  }
  return n;
}

int Exchange::partnerPositions(int k, int32_t before, PartnerPosition& newest,
                               PartnerPosition& previous) const noexcept {
  if (k < 0 || k >= numPartners_) return 0;
  const Slot& s = slots_[static_cast<std::size_t>(k)];
  const int64_t oldest = s.numPositions - std::min<int64_t>(s.numPositions, kExchangeHistory);
  for (int64_t i = s.numPositions - 1; i >= oldest; --i) {
    const auto r = static_cast<std::size_t>(i % kExchangeHistory);
    if (s.positionSeq[r] >= before) continue;
    newest = s.positions[r];
    if (i - 1 < oldest) return 1;
    previous = s.positions[static_cast<std::size_t>((i - 1) % kExchangeHistory)];
    return 2;
  }
  return 0;
}

bool Exchange::partnerEstimate(int k, PartnerEstimate& out) const noexcept {
  if (k < 0 || k >= numPartners_) return false;
  const Slot& s = slots_[static_cast<std::size_t>(k)];
  if (s.numEstimates == 0) return false;
  out = s.estimate;
  return true;
}

int32_t Exchange::newestProposalSeq(int k) const noexcept {
  if (k < 0 || k >= numPartners_) return -1;
  const Slot& s = slots_[static_cast<std::size_t>(k)];
  return s.numProposals > 0 ? s.newest().seq : -1;
}

bool Exchange::partnerPosition(int k, int32_t before, PartnerPosition& out) const noexcept {
  if (k < 0 || k >= numPartners_) return false;
  const Slot& s = slots_[static_cast<std::size_t>(k)];
  bool exact = false;
  const int r = pick(s.positionSeq, s.numPositions, before - 1, &exact);
  if (r < 0 || s.positionSeq[static_cast<std::size_t>(r)] >= before) return false;
  out = s.positions[static_cast<std::size_t>(r)];
  return true;
}

}  // namespace uvms::coop
