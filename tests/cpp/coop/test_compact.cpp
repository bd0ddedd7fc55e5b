// The compact exchange encoding for slow links (uvms/coop/compact.hpp) and its authentication
// (uvms/coop/compact_auth.hpp): round trip of every field within maxError, saturation (clamped and
// flagged, never wrapped), NaN refused, the 16-bit slot unwrapped across 2^16 boundaries, damaged packets
// rejected, the tag (wrong key, altered byte, other channel), the replay window, a known-answer tag, the
// sizes, the YAML layout, and no allocation on the hot path.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/coop/compact.hpp"
#include "uvms/coop/compact_auth.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

const PolicyKind kAll[] = {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected};
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

double uniform(std::mt19937& rng, const FixedField& f) {
  return std::uniform_real_distribution<double>(f.min, f.max)(rng);
}

// A packet with every block and every number drawn uniformly inside its field's range.
CompactPacket randomPacket(std::mt19937& rng, const CompactLayout& l) {
  CompactPacket p;
  p.agent_id = int(rng() % 256);
  p.seq = std::uint8_t(rng());
  p.slot = int32_t(rng() % 1000000);
  p.has_proposal = p.has_position = p.has_estimate = true;
  for (int i = 0; i < 3; ++i) {
    p.xdot[i] = uniform(rng, l.linear);
    p.xdot[3 + i] = uniform(rng, l.angular);
    p.position[i] = uniform(rng, l.position);
    p.estimate_position[i] = uniform(rng, l.estimate_position);
    p.estimate_rotation[i] = uniform(rng, l.estimate_rotation);
  }
  p.mu = uniform(rng, l.mu);
  p.scale = uniform(rng, l.scale);
  for (int r = 0; r < 6; ++r)
    for (int c = r; c < 6; ++c) p.H(r, c) = p.H(c, r) = uniform(rng, l.h);
  return p;
}

std::vector<std::uint8_t> encode(const CompactLayout& l, PolicyKind pk, const CompactPacket& p,
                                 std::uint32_t* sat = nullptr) {
  std::vector<std::uint8_t> b(kCompactMaxBytes);
  const int n = encodeCompact(l, pk, p, b.data(), int(b.size()), sat);
  EXPECT_GT(n, 0);
  b.resize(std::size_t(n > 0 ? n : 0));
  return b;
}

std::map<std::uint32_t, crypto::KeyBytes> keys() {
  return {{0, crypto::KeyBytes(32, 1)}, {1, crypto::KeyBytes(32, 2)}, {2, crypto::KeyBytes(32, 3)}};
}

// Error bound with a margin for the rounding of the double arithmetic itself.
double bound(const FixedField& f) {
  return maxError(f) * (1.0 + 1e-9) + 1e-12 * std::max(std::abs(f.min), std::abs(f.max));
}

}  // namespace

TEST(CompactField, EndsAreExactAndErrorIsHalfAStep) {
  const FixedField f{-1.0, 1.0, 12};
  EXPECT_DOUBLE_EQ(fieldStep(f), 2.0 / 4095.0);
  EXPECT_DOUBLE_EQ(maxError(f), 1.0 / 4095.0);
  bool sat = true;
  EXPECT_EQ(quantize(f, -1.0, &sat), 0u);
  EXPECT_FALSE(sat);
  EXPECT_EQ(quantize(f, 1.0, &sat), 4095u);
  EXPECT_FALSE(sat);
  EXPECT_EQ(dequantize(f, 0), -1.0);
  EXPECT_EQ(dequantize(f, 4095), 1.0);
  const FixedField wide{0.0, 1.0, 32};
  EXPECT_EQ(quantize(wide, 1.0, &sat), 0xffffffffu);
  EXPECT_EQ(dequantize(wide, 0xffffffffu), 1.0);
  std::mt19937 rng(3);
  for (int i = 0; i < 10000; ++i) {
    const double v = uniform(rng, f);
    EXPECT_LE(std::abs(dequantize(f, quantize(f, v, &sat)) - v), bound(f));
    EXPECT_FALSE(sat);
  }
}

TEST(CompactField, OutOfRangeSaturatesNeverWraps) {
  const FixedField f{-1.0, 1.0, 12};
  bool sat = false;
  for (double v : {1.0 + 1e-12, 1.5, 1e300, kInf}) {
    EXPECT_EQ(quantize(f, v, &sat), 4095u) << v;
    EXPECT_TRUE(sat);
  }
  for (double v : {-1.0 - 1e-12, -7.0, -1e300, -kInf}) {
    EXPECT_EQ(quantize(f, v, &sat), 0u) << v;
    EXPECT_TRUE(sat);
  }
}

TEST(Compact, DefaultLayoutMeetsTheVehicleResolutions) {
  const CompactLayout l;
  EXPECT_LE(fieldStep(l.linear), 0.5e-3);      // m/s
  EXPECT_LE(fieldStep(l.angular), 0.5e-3);     // rad/s
  EXPECT_LE(fieldStep(l.position), 0.125e-3);  // m
  EXPECT_LE(fieldStep(l.estimate_position), 0.125e-3);
  EXPECT_LE(fieldStep(l.estimate_rotation), 0.05e-3);  // rad
  EXPECT_EQ(l.estimate_rotation.max, M_PI);
  EXPECT_NO_THROW(validateLayout(l, "compact"));
}

TEST(Compact, EveryFieldRoundTripsWithinMaxError) {
  const CompactLayout l;
  std::mt19937 rng(11);
  for (PolicyKind pk : kAll)
    for (int trial = 0; trial < 300; ++trial) {
      const CompactPacket in = randomPacket(rng, l);
      std::uint32_t sat = 99;
      const auto b = encode(l, pk, in, &sat);
      EXPECT_EQ(sat, 0u);
      CompactPacket out;
      ASSERT_EQ(decodeCompact(l, pk, b.data(), int(b.size()), in.slot + int(rng() % 100) - 50, out),
                CompactStatus::Ok);
      EXPECT_EQ(out.agent_id, in.agent_id);
      EXPECT_EQ(out.seq, in.seq);
      EXPECT_EQ(out.slot, in.slot);
      EXPECT_TRUE(out.has_proposal && out.has_position && out.has_estimate);
      EXPECT_EQ(out.saturated_flags, 0u);
      for (int i = 0; i < 3; ++i) {
        EXPECT_LE(std::abs(out.xdot[i] - in.xdot[i]), bound(l.linear));
        EXPECT_LE(std::abs(out.xdot[3 + i] - in.xdot[3 + i]), bound(l.angular));
        EXPECT_LE(std::abs(out.position[i] - in.position[i]), bound(l.position));
        EXPECT_LE(std::abs(out.estimate_position[i] - in.estimate_position[i]), bound(l.estimate_position));
        EXPECT_LE(std::abs(out.estimate_rotation[i] - in.estimate_rotation[i]), bound(l.estimate_rotation));
      }
      EXPECT_LE(std::abs(out.scale - in.scale), bound(l.scale));
      if (pk == PolicyKind::Mean) {
        EXPECT_EQ(out.mu, 1.0);  // not sent
      } else {
        EXPECT_LE(std::abs(out.mu - in.mu), bound(l.mu));
      }
      if (pk == PolicyKind::Projected) {
        EXPECT_LE((out.H - in.H).cwiseAbs().maxCoeff(), bound(l.h));
        EXPECT_EQ(out.H, out.H.transpose());
      } else {
        EXPECT_EQ(out.H, Matrix6::Identity());  // not sent
      }
    }
}

// The documented eigenvalue tolerance of a decoded admissible-subspace matrix (eigenvalues in [0, 1]):
// each eigenvalue moves by at most |E|_2 <= 6 maxError(h).
TEST(Compact, DecodedHEigenvaluesStayWithinTheDocumentedTolerance) {
  const CompactLayout l;
  const double tol = 6.0 * maxError(l.h);
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int trial = 0; trial < 200; ++trial) {
    Matrix6 A = Matrix6::NullaryExpr([&](Eigen::Index, Eigen::Index) { return u(rng) - 0.5; });
    Eigen::SelfAdjointEigenSolver<Matrix6> es(A + A.transpose());
    Vector6 ev;
    for (int i = 0; i < 6; ++i) ev[i] = i < 2 ? double(i) : u(rng);  // include the ends 0 and 1
    CompactPacket in;
    in.has_proposal = true;
    in.H = es.eigenvectors() * ev.asDiagonal() * es.eigenvectors().transpose();
    const auto b = encode(l, PolicyKind::Projected, in);
    CompactPacket out;
    ASSERT_EQ(decodeCompact(l, PolicyKind::Projected, b.data(), int(b.size()), 0, out), CompactStatus::Ok);
    const Vector6 got = Eigen::SelfAdjointEigenSolver<Matrix6>(out.H, Eigen::EigenvaluesOnly).eigenvalues();
    EXPECT_GE(got.minCoeff(), -tol);
    EXPECT_LE(got.maxCoeff(), 1.0 + tol);
  }
}

TEST(Compact, AbsentBlocksAreNotSentAndDecodeToDefaults) {
  const CompactLayout l;
  CompactPacket in;
  in.agent_id = 3;
  in.slot = 77;
  in.has_position = true;
  in.position << 1.0, -2.0, 3.0;
  in.xdot.setConstant(kNaN);  // absent: never looked at
  const auto b = encode(l, PolicyKind::Projected, in);
  EXPECT_EQ(int(b.size()), compactSize(l, PolicyKind::Projected, false, true, false));
  CompactPacket out;
  out.has_proposal = true;
  ASSERT_EQ(decodeCompact(l, PolicyKind::Projected, b.data(), int(b.size()), 77, out), CompactStatus::Ok);
  EXPECT_FALSE(out.has_proposal);
  EXPECT_FALSE(out.has_estimate);
  EXPECT_EQ(out.xdot, Vector6::Zero());
  EXPECT_LE((out.position - in.position).cwiseAbs().maxCoeff(), bound(l.position));
}

TEST(Compact, SaturationClampsAndFlagsEachGroup) {
  const CompactLayout l;
  struct Case {
    const char* what;
    void (*set)(CompactPacket&);
    std::uint32_t flag;
  };
  const Case cases[] = {
      {"linear", [](CompactPacket& p) { p.xdot[1] = 3.0; }, kSatLinear},
      {"angular", [](CompactPacket& p) { p.xdot[5] = -4.0; }, kSatAngular},
      {"mu", [](CompactPacket& p) { p.mu = 100.0; }, kSatMu},
      {"scale", [](CompactPacket& p) { p.scale = 1.5; }, kSatScale},
      {"h", [](CompactPacket& p) { p.H(0, 4) = p.H(4, 0) = -2.0; }, kSatH},
      {"position", [](CompactPacket& p) { p.position[2] = 5000.0; }, kSatPosition},
      {"estimate_position", [](CompactPacket& p) { p.estimate_position[0] = -1e5; }, kSatEstimatePosition},
      {"estimate_rotation", [](CompactPacket& p) { p.estimate_rotation[1] = 4.0; }, kSatEstimateRotation},
  };
  for (const Case& c : cases) {
    CompactPacket in;
    in.has_proposal = in.has_position = in.has_estimate = true;
    in.slot = 5;
    c.set(in);
    std::uint32_t sat = 0;
    const auto b = encode(l, PolicyKind::Projected, in, &sat);
    EXPECT_EQ(sat, c.flag) << c.what;
    CompactPacket out;
    ASSERT_EQ(decodeCompact(l, PolicyKind::Projected, b.data(), int(b.size()), 5, out), CompactStatus::Ok);
    EXPECT_EQ(out.saturated_flags, c.flag) << c.what;
    // Clamped to the nearer end of the range, never wrapped to the other one.
    if (c.flag == kSatLinear) {
      EXPECT_EQ(out.xdot[1], l.linear.max);
    }
    if (c.flag == kSatAngular) {
      EXPECT_EQ(out.xdot[5], l.angular.min);
    }
    if (c.flag == kSatMu) {
      EXPECT_EQ(out.mu, l.mu.max);
    }
    if (c.flag == kSatScale) {
      EXPECT_EQ(out.scale, 1.0);
    }
    if (c.flag == kSatH) {
      EXPECT_EQ(out.H(0, 4), l.h.min);
      EXPECT_EQ(out.H(4, 0), l.h.min);
    }
    if (c.flag == kSatPosition) {
      EXPECT_EQ(out.position[2], l.position.max);
    }
    if (c.flag == kSatEstimatePosition) {
      EXPECT_EQ(out.estimate_position[0], l.estimate_position.min);
    }
    if (c.flag == kSatEstimateRotation) {
      EXPECT_EQ(out.estimate_rotation[1], l.estimate_rotation.max);
    }
  }
}

TEST(Compact, NonFiniteOrInvalidInputIsRefused) {
  const CompactLayout l;
  CompactPacket ok;
  ok.has_proposal = ok.has_position = ok.has_estimate = true;
  std::vector<std::uint8_t> b(kCompactMaxBytes, 0xaa);
  ASSERT_GT(encodeCompact(l, PolicyKind::Projected, ok, b.data(), int(b.size())), 0);
  for (double bad : {kNaN, kInf, -kInf}) {
    for (int i = 0; i < 6; ++i) {
      CompactPacket p = ok;
      p.xdot[i] = bad;
      EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
    }
    CompactPacket p = ok;
    p.mu = bad;
    EXPECT_EQ(encodeCompact(l, PolicyKind::Weighted, p, b.data(), int(b.size())), -1);
    EXPECT_GT(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), 0);  // mu not sent
    p = ok;
    p.scale = bad;
    EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
    p = ok;
    p.H(2, 3) = bad;
    EXPECT_EQ(encodeCompact(l, PolicyKind::Projected, p, b.data(), int(b.size())), -1);
    EXPECT_GT(encodeCompact(l, PolicyKind::Weighted, p, b.data(), int(b.size())), 0);  // H not sent
    p = ok;
    p.position[1] = bad;
    EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
    p = ok;
    p.estimate_position[2] = bad;
    EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
    p = ok;
    p.estimate_rotation[0] = bad;
    EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
  }
  CompactPacket p = ok;
  p.agent_id = 256;
  EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
  p.agent_id = -1;
  EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
  p = ok;
  p.slot = -1;
  EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, p, b.data(), int(b.size())), -1);
  const int need = compactSize(l, PolicyKind::Mean, true, true, true);
  EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, ok, b.data(), need - 1), -1);
  EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, ok, nullptr, need), -1);
  EXPECT_EQ(encodeCompact(l, PolicyKind::Mean, ok, b.data(), need), need);
}

TEST(Compact, SlotUnwrapsToTheNearestAcrossTwoToTheSixteen) {
  for (int32_t expected : {0, 5, 32767, 32768, 65535, 65536, 65537, 131071, 131072, 1 << 30, 2147450000}) {
    for (int32_t d : {-32768, -32767, -1000, -2, -1, 0, 1, 2, 1000, 32766, 32767}) {
      const int64_t slot = int64_t(expected) + d;
      if (slot < 0 || slot > std::numeric_limits<int32_t>::max()) continue;
      EXPECT_EQ(unwrapSlot(std::uint16_t(slot & 0xffff), expected), slot) << expected << " " << d;
    }
  }
  // Through the wire: slots around multiples of 2^16, the receiver one slot behind or ahead.
  const CompactLayout l;
  for (int32_t base : {65536, 131072, 196608 * 5}) {
    for (int32_t s = base - 3; s <= base + 3; ++s)
      for (int32_t off : {-1, 0, 1}) {
        CompactPacket in;
        in.has_proposal = true;
        in.slot = s;
        const auto b = encode(l, PolicyKind::Mean, in);
        CompactPacket out;
        ASSERT_EQ(decodeCompact(l, PolicyKind::Mean, b.data(), int(b.size()), s + off, out),
                  CompactStatus::Ok);
        EXPECT_EQ(out.slot, s);
      }
  }
  // A slot that unwraps below 0 is refused.
  CompactPacket in;
  in.slot = 65534;
  const auto b = encode(l, PolicyKind::Mean, in);
  CompactPacket out;
  EXPECT_EQ(decodeCompact(l, PolicyKind::Mean, b.data(), int(b.size()), 3, out), CompactStatus::BadSlot);
}

TEST(Compact, SizesMatchCompactSizeAndTheDocumentedLayout) {
  const CompactLayout l;
  // Header 41 bits + the fade decision 1 + 14; mean proposal 3 x 12 + 3 x 12 + 12 + 3 flag bits; + mu 16
  // + 1; + H 21 x 12 + 1.
  EXPECT_EQ(compactSize(l, PolicyKind::Mean, true, false, false), (56 + 87 + 7) / 8 + 4);
  EXPECT_EQ(compactSize(l, PolicyKind::Mean, true, false, false), 22);
  EXPECT_EQ(compactSize(l, PolicyKind::Weighted, true, false, false), 24);
  EXPECT_EQ(compactSize(l, PolicyKind::Projected, true, false, false), 56);
  EXPECT_EQ(compactSize(l, PolicyKind::Mean, false, true, false), (56 + 73 + 7) / 8 + 4);
  EXPECT_EQ(compactSize(l, PolicyKind::Mean, false, false, true), (56 + 72 + 51 + 2 + 7) / 8 + 4);
  CompactLayout l16 = l;
  l16.tag_bytes = 16;
  EXPECT_EQ(compactSize(l16, PolicyKind::Mean, true, false, false), 34);
  l16.tag_bytes = 3;
  EXPECT_EQ(compactSize(l16, PolicyKind::Mean, true, false, false), -1);
  for (PolicyKind pk : kAll)
    for (int mask = 0; mask < 8; ++mask) {
      CompactPacket p;
      p.has_proposal = mask & 1;
      p.has_position = mask & 2;
      p.has_estimate = mask & 4;
      const auto b = encode(l, pk, p);
      EXPECT_EQ(int(b.size()), compactSize(l, pk, p.has_proposal, p.has_position, p.has_estimate));
      EXPECT_LE(int(b.size()), kCompactMaxBytes);
    }
  CompactLayout widest = l;
  for (FixedField* f : {&widest.linear, &widest.angular, &widest.mu, &widest.scale, &widest.h,
                        &widest.position, &widest.estimate_position, &widest.estimate_rotation})
    f->bits = 32;
  widest.tag_bytes = kCompactMaxTagBytes;
  EXPECT_EQ(compactSize(widest, PolicyKind::Projected, true, true, true), kCompactMaxBytes);
}

TEST(Compact, DamagedPacketsAreRejected) {
  const CompactLayout l;
  CompactPacket in;
  in.has_proposal = in.has_estimate = true;
  in.slot = 1000;
  const auto good = encode(l, PolicyKind::Weighted, in);
  CompactPacket out;
  for (std::size_t n = 0; n < good.size(); ++n)
    EXPECT_EQ(decodeCompact(l, PolicyKind::Weighted, good.data(), int(n), 1000, out),
              CompactStatus::Truncated)
        << n;
  auto longer = good;
  longer.push_back(0);
  EXPECT_EQ(decodeCompact(l, PolicyKind::Weighted, longer.data(), int(longer.size()), 1000, out),
            CompactStatus::Malformed);
  EXPECT_EQ(decodeCompact(l, PolicyKind::Mean, good.data(), int(good.size()), 1000, out),
            CompactStatus::WrongPolicy);
  auto v = good;
  v[0] = std::uint8_t((v[0] & 0x0f) | 0x10);  // version 1 (before the fade decision)
  EXPECT_EQ(decodeCompact(l, PolicyKind::Weighted, v.data(), int(v.size()), 1000, out),
            CompactStatus::WrongVersion);
  v = good;
  v[0] = std::uint8_t(v[0] | 0x0c);  // policy code 3
  EXPECT_EQ(decodeCompact(l, PolicyKind::Weighted, v.data(), int(v.size()), 1000, out),
            CompactStatus::Malformed);
  // The presence bits changed: the size no longer matches.
  v = good;
  v[0] = std::uint8_t(v[0] ^ 0x02);  // has_proposal
  EXPECT_NE(decodeCompact(l, PolicyKind::Weighted, v.data(), int(v.size()), 1000, out), CompactStatus::Ok);
  // Nonzero padding: the bits between the flags and the tag.
  const int bits = (compactSize(l, PolicyKind::Weighted, true, false, true) - l.tag_bytes) * 8;
  const int used = 41 + 3 * 12 + 3 * 12 + 16 + 12 + 4 + 72 + 51 + 2;
  ASSERT_LT(used, bits);
  v = good;
  v[std::size_t((bits - 1) / 8)] |= std::uint8_t(1u << (7 - ((bits - 1) % 8)));
  EXPECT_EQ(decodeCompact(l, PolicyKind::Weighted, v.data(), int(v.size()), 1000, out),
            CompactStatus::Malformed);
  EXPECT_EQ(decodeCompact(l, PolicyKind::Weighted, nullptr, 40, 1000, out), CompactStatus::Truncated);
  // A garbled packet never crashes and never leaves a non-finite number.
  std::mt19937 rng(9);
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<std::uint8_t> g(std::size_t(rng() % 80));
    for (auto& c : g) c = std::uint8_t(rng());
    if (!g.empty()) g[0] = std::uint8_t(0x10 | (g[0] & 0x0f));
    CompactPacket o;
    if (decodeCompact(l, kAll[trial % 3], g.data(), int(g.size()), 5000, o) == CompactStatus::Ok) {
      EXPECT_TRUE(o.xdot.allFinite() && o.H.allFinite() && o.position.allFinite());
      EXPECT_GE(o.slot, 0);
    }
  }
}

TEST(Compact, LayoutLoadsFromYamlAndErrorsNameTheKey) {
  const auto load = [](const std::string& text) {
    ConfigMap m(loadYamlString(text, "agent.yaml"), "agent.yaml", "compact");
    CompactLayout l = loadCompactLayout(m);
    m.finish();
    return l;
  };
  const CompactLayout l = load("linear: {min: -0.5, max: 0.5, bits: 10}\ntag_bytes: 6\nh: {bits: 8}\n");
  EXPECT_EQ(l.linear.min, -0.5);
  EXPECT_EQ(l.linear.bits, 10);
  EXPECT_EQ(l.tag_bytes, 6);
  EXPECT_EQ(l.h.bits, 8);
  EXPECT_EQ(l.h.min, -1.0);
  EXPECT_EQ(l.angular.bits, CompactLayout{}.angular.bits);
  const auto fails = [&](const std::string& text, const std::string& needle) {
    try {
      load(text);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("agent.yaml"), std::string::npos) << e.what();
    }
  };
  fails("linear: {bits: 33}\n", "compact.linear.bits");
  fails("mu: {min: 2, max: 1}\n", "compact.mu.max");
  fails("tag_bytes: 3\n", "compact.tag_bytes");
  fails("tag_bytes: 17\n", "compact.tag_bytes");
  fails("position: {min: -1, max: 1, bitz: 3}\n", "bitz");
  fails("scale: {max: .nan}\n", "compact.scale.max");
  EXPECT_THROW(validateLayout(CompactLayout{{1.0, 1.0, 12}}, "x"), ConfigError);
}

// Tag = first tag_bytes of HMAC-SHA256(key, uint16 len | channel | int32 slot | packet without tag); the
// expected value was computed with Python's hmac (tests/python/test_compact.py checks real packets the
// same way, independently).
TEST(CompactAuth, KnownAnswerTag) {
  std::map<std::uint32_t, crypto::KeyBytes> k;
  k[7] = crypto::KeyBytes(32);
  for (int i = 0; i < 32; ++i) k[7][std::size_t(i)] = std::uint8_t(i);
  const std::uint8_t want[16] = {0xa6, 0x96, 0x8f, 0xbd, 0x14, 0x57, 0xa2, 0xcb,
                                 0xde, 0x7e, 0x56, 0x45, 0x67, 0x29, 0x3b, 0xd7};
  std::uint8_t pkt[32] = {};
  for (int i = 0; i < 16; ++i) pkt[i] = std::uint8_t(100 + i);
  for (int n : {4, 16}) {
    CompactAuth a(k, 7, n);
    const int ch = a.addChannel("COOP_BAR_C");
    std::uint8_t tag[16] = {};
    ASSERT_TRUE(a.computeTag(ch, 7, 70000, pkt, 16 + n, tag));  // the first 16 bytes are the packet
    EXPECT_TRUE(std::equal(tag, tag + n, want)) << n;
  }
}

struct Team {
  CompactLayout layout;
  CompactAuth tx{keys(), 1, 4}, rx{keys(), 0, 4};
  int txCh = tx.addChannel("COOP_BAR_C"), rxCh = rx.addChannel("COOP_BAR_C");
  int rxOther = rx.addChannel("COOP_PIPE_C");
  std::vector<std::uint8_t> packet(int32_t slot, PolicyKind pk = PolicyKind::Weighted) {
    CompactPacket p;
    p.agent_id = 1;
    p.slot = slot;
    p.has_proposal = true;
    p.xdot << 0.1, -0.2, 0.3, 0.01, 0.02, -0.03;
    p.mu = 0.5;
    p.scale = 0.8;
    auto b = encode(layout, pk, p);
    EXPECT_TRUE(tx.sign(txCh, slot, b.data(), int(b.size())));
    return b;
  }
  CompactStatus receive(const std::vector<std::uint8_t>& b, int32_t expected, int ch = 0) {
    CompactPacket out;
    return rx.receive(ch, layout, PolicyKind::Weighted, b.data(), int(b.size()), expected, out);
  }
};

TEST(CompactAuth, SignedPacketIsAcceptedOnce) {
  Team t;
  const auto b = t.packet(100);
  CompactPacket out;
  ASSERT_EQ(t.rx.receive(t.rxCh, t.layout, PolicyKind::Weighted, b.data(), int(b.size()), 100, out),
            CompactStatus::Ok);
  EXPECT_EQ(out.agent_id, 1);
  EXPECT_EQ(out.slot, 100);
  EXPECT_NEAR(out.mu, 0.5, maxError(t.layout.mu) * 1.000001);
  EXPECT_EQ(t.receive(b, 100), CompactStatus::Replayed);
  EXPECT_EQ(t.receive(t.packet(99), 100), CompactStatus::Replayed);  // older than the last accepted
  EXPECT_EQ(t.receive(t.packet(101), 100), CompactStatus::Ok);
  // Our own packet looped back.
  CompactPacket own;
  own.agent_id = 0;
  own.slot = 102;
  auto e = encode(t.layout, PolicyKind::Weighted, own);
  EXPECT_EQ(t.receive(e, 102), CompactStatus::OwnEcho);
}

TEST(CompactAuth, EveryAlteredBitWrongKeyOrOtherChannelIsRejected) {
  Team t;
  const auto b = t.packet(500);
  for (std::size_t i = 0; i < b.size(); ++i)
    for (int bit = 0; bit < 8; ++bit) {
      auto bad = b;
      bad[i] ^= std::uint8_t(1u << bit);
      const CompactStatus s = t.receive(bad, 500);
      EXPECT_NE(s, CompactStatus::Ok) << "byte " << i << " bit " << bit;
    }
  EXPECT_EQ(t.receive(b, 500, t.rxOther), CompactStatus::BadTag);  // another object's channel
  // The receiver holds another key for sender 1.
  auto other = keys();
  other[1] = crypto::KeyBytes(32, 0x55);
  CompactAuth wrong(other, 0, 4);
  wrong.addChannel("COOP_BAR_C");
  CompactPacket out;
  EXPECT_EQ(wrong.receive(0, t.layout, PolicyKind::Weighted, b.data(), int(b.size()), 500, out),
            CompactStatus::BadTag);
  // A sender without a key.
  CompactAuth lonely({{0, crypto::KeyBytes(32, 1)}}, 0, 4);
  lonely.addChannel("COOP_BAR_C");
  EXPECT_EQ(lonely.receive(0, t.layout, PolicyKind::Weighted, b.data(), int(b.size()), 500, out),
            CompactStatus::UnknownSender);
  // A receiver configured with a longer tag.
  CompactLayout l8 = t.layout;
  l8.tag_bytes = 8;
  EXPECT_NE(t.rx.receive(0, l8, PolicyKind::Weighted, b.data(), int(b.size()), 500, out), CompactStatus::Ok);
  // Rejections did not advance the window: the genuine packet is still accepted.
  EXPECT_EQ(t.receive(b, 500), CompactStatus::Ok);
}

TEST(CompactAuth, ReplayWindowAroundTheExpectedSlot) {
  Team t;  // max_lead_slots 2, max_age_slots 64
  EXPECT_EQ(t.receive(t.packet(1000 - 65), 1000), CompactStatus::Stale);
  EXPECT_EQ(t.receive(t.packet(1003), 1000), CompactStatus::TooEarly);
  EXPECT_EQ(t.receive(t.packet(1000 - 64), 1000), CompactStatus::Ok);
  EXPECT_EQ(t.receive(t.packet(1002), 1000), CompactStatus::Ok);
  EXPECT_EQ(t.receive(t.packet(1001), 1000), CompactStatus::Replayed);
  // A packet recorded and replayed 2^16 slots later: its 16 slot bits unwrap to a fresh slot, but the
  // full slot is inside the MAC, so it does not verify.
  const auto recorded = t.packet(1003 - 64);
  EXPECT_EQ(t.receive(recorded, 1003 + 65536), CompactStatus::BadTag);
  EXPECT_EQ(t.receive(recorded, 1003), CompactStatus::Replayed);  // genuine, but older than slot 1002
  // Windows are per (sender, channel): the other channel has its own.
  CompactAuth tx2(keys(), 1, 4);
  tx2.addChannel("COOP_PIPE_C");
  CompactPacket p;
  p.agent_id = 1;
  p.slot = 1001;
  auto b = encode(t.layout, PolicyKind::Weighted, p);
  ASSERT_TRUE(tx2.sign(0, 1001, b.data(), int(b.size())));
  EXPECT_EQ(t.receive(b, 1000, t.rxOther), CompactStatus::Ok);
  // The window alone; a configured one.
  CompactAuth r(keys(), 0, 4, CompactReplay{0, 0});
  r.addChannel("C");
  EXPECT_EQ(r.accept(0, 1, 10, 10), CompactStatus::Ok);
  EXPECT_EQ(r.accept(0, 1, 11, 10), CompactStatus::TooEarly);
  EXPECT_EQ(r.accept(0, 2, 9, 10), CompactStatus::Stale);
  EXPECT_EQ(r.accept(0, 9, 10, 10), CompactStatus::UnknownSender);
  EXPECT_EQ(r.accept(0, 1, 12, -1), CompactStatus::Ok);  // expected slot unknown: only newer-than
  EXPECT_EQ(r.accept(0, 1, 12, -1), CompactStatus::Replayed);
}

TEST(CompactAuth, ConfigurationErrors) {
  EXPECT_THROW(CompactAuth(keys(), 9, 4), std::invalid_argument);    // no own key
  EXPECT_THROW(CompactAuth(keys(), 0, 3), std::invalid_argument);    // tag too short
  EXPECT_THROW(CompactAuth(keys(), 0, 17), std::invalid_argument);   // too long
  EXPECT_THROW(CompactAuth(keys(), 300, 4), std::invalid_argument);  // not an 8-bit id
  EXPECT_THROW(CompactAuth(keys(), 0, 4, CompactReplay{-1, 4}), std::invalid_argument);
  EXPECT_THROW(CompactAuth(keys(), 0, 4, CompactReplay{2, 40000}), std::invalid_argument);
  CompactAuth a(keys(), 0, 4);
  a.addChannel("COOP_BAR_C");
  EXPECT_THROW(a.addChannel("COOP_BAR_C"), std::invalid_argument);
  EXPECT_THROW(a.addChannel(""), std::invalid_argument);
  std::uint8_t p[3] = {};
  EXPECT_FALSE(a.sign(0, 0, p, 3));  // shorter than a header and the tag
  CompactPacket pk;
  pk.agent_id = 0;
  pk.slot = 70000;
  std::uint8_t b[kCompactMaxBytes];
  const int n = encodeCompact(CompactLayout{}, PolicyKind::Mean, pk, b, kCompactMaxBytes);
  ASSERT_GT(n, 0);
  EXPECT_FALSE(a.sign(5, 70000, b, n));  // unknown channel
  EXPECT_FALSE(a.sign(0, 70001, b, n));  // not the packet's slot
  EXPECT_TRUE(a.sign(0, 70000, b, n));
  ConfigMap m(loadYamlString("max_lead_slots: 3\nmax_age_slots: 100000\n", "agent.yaml"), "agent.yaml",
              "compact");
  try {
    loadCompactReplay(m);
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("compact.max_age_slots"), std::string::npos) << e.what();
  }
}

TEST(CompactAuth, HotPathIsAllocationFree) {
  Team t;
  std::mt19937 rng(2);
  std::vector<CompactPacket> in;
  for (int i = 0; i < 50; ++i) {
    in.push_back(randomPacket(rng, t.layout));
    in.back().agent_id = 1;
    in.back().slot = 10 + i;
  }
  std::uint8_t buf[kCompactMaxBytes];
  CompactPacket out;
  int accepted = 0;
  {
    uvms::testing::AllocationCounter count;
    for (const CompactPacket& p : in) {
      const int n = encodeCompact(t.layout, PolicyKind::Projected, p, buf, int(sizeof(buf)));
      ASSERT_GT(n, 0);
      ASSERT_TRUE(t.tx.sign(t.txCh, p.slot, buf, n));
      accepted +=
          t.rx.receive(t.rxCh, t.layout, PolicyKind::Projected, buf, n, p.slot, out) == CompactStatus::Ok;
      accepted -=
          t.rx.receive(t.rxCh, t.layout, PolicyKind::Projected, buf, n, p.slot, out) == CompactStatus::Ok;
    }
    EXPECT_EQ(count.count(), 0u);
  }
  EXPECT_EQ(accepted, 50);  // each once: the second receive is a replay
}

TEST(Compact, FadeDecisionRidesInEveryPacketAndItsAgeIsClamped) {
  const CompactLayout l;
  for (int mask = 0; mask < 8; ++mask) {
    CompactPacket in;
    in.slot = 40000;
    in.has_proposal = mask & 1;
    in.has_position = mask & 2;
    in.has_estimate = mask & 4;
    in.fade_goal = mask % 2 == 0;
    in.fade_age = 1234 + mask;
    const auto b = encode(l, PolicyKind::Weighted, in);
    CompactPacket out;
    ASSERT_EQ(decodeCompact(l, PolicyKind::Weighted, b.data(), int(b.size()), 40000, out), CompactStatus::Ok);
    EXPECT_EQ(out.fade_goal, in.fade_goal);
    EXPECT_EQ(out.fade_age, in.fade_age);
  }
  CompactPacket in;
  in.fade_goal = true;
  in.fade_age = kCompactMaxFadeAge + 500;  // older than the wire carries: clamped, never wrapped
  const auto b = encode(l, PolicyKind::Mean, in);
  CompactPacket out;
  ASSERT_EQ(decodeCompact(l, PolicyKind::Mean, b.data(), int(b.size()), 0, out), CompactStatus::Ok);
  EXPECT_EQ(out.fade_age, kCompactMaxFadeAge);
}
