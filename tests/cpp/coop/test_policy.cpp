// Coordination policies: algorithm.md section 10 checks 19 and 20, and their N-agent generalisations.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cstring>
#include <random>
#include <vector>

#include "support/alloc_counter.hpp"
#include "uvms/coop/policy.hpp"

using namespace uvms;
using namespace uvms::coop;

namespace {

Proposal prop(int id, const Vector6& x, double mu = 1.0, const Matrix6& H = Matrix6::Identity()) {
  Proposal p;
  p.agent_id = id;
  p.seq = 0;
  p.xdot = x;
  p.mu = mu;
  p.H = H;
  return p;
}

PolicyParams params(PolicyKind k) {
  PolicyParams p;
  p.kind = k;
  return p;
}

// Orthogonal projector on a random r-dimensional subspace containing the columns of `common`.
Matrix6 projectorContaining(const Matrix& common, int r, std::mt19937& rng) {
  std::normal_distribution<double> g;
  Matrix B(6, r);
  B.leftCols(common.cols()) = common;
  for (int j = static_cast<int>(common.cols()); j < r; ++j)
    for (int i = 0; i < 6; ++i) B(i, j) = g(rng);
  Eigen::HouseholderQR<Matrix> qr(B);
  Matrix Q = qr.householderQ() * Matrix::Identity(6, r);
  return Q * Q.transpose();
}

// Orthogonal projector on the intersection of the ranges of exact projectors: null space of the
// stacked (I - H_i).
Matrix6 intersectionProjector(const std::vector<Matrix6>& Hs) {
  Matrix A(6 * static_cast<int>(Hs.size()), 6);
  for (std::size_t i = 0; i < Hs.size(); ++i)
    A.middleRows(6 * static_cast<int>(i), 6) = Matrix6::Identity() - Hs[i];
  Eigen::JacobiSVD<Matrix> svd(A, Eigen::ComputeFullV);
  Matrix6 P = Matrix6::Zero();
  for (int j = 0; j < 6; ++j)
    if (svd.singularValues()(j) < 1e-8) P += svd.matrixV().col(j) * svd.matrixV().col(j).transpose();
  // singular values are sorted: the zero ones are at the end (j < rows always holds here)
  return P;
}

// "Exact projectors" in check 20 means projectors whose constraint C has no singular value inside the
// regularisation band (0, eta): nearly-parallel subspaces are legitimately damped. Smallest nonzero
// singular value of the chain C = [H_1 -H_2 0..; ..].
double minNonzeroSigma(const std::vector<Matrix6>& Hs) {
  const int n = static_cast<int>(Hs.size());
  Matrix C = Matrix::Zero(6 * (n - 1), 6 * n);
  for (int k = 0; k + 1 < n; ++k) {
    C.block(6 * k, 6 * k, 6, 6) = Hs[static_cast<std::size_t>(k)];
    C.block(6 * k, 6 * (k + 1), 6, 6) = -Hs[static_cast<std::size_t>(k + 1)];
  }
  Eigen::JacobiSVD<Matrix> svd(C);
  double m = 1e300;
  for (int i = 0; i < svd.singularValues().size(); ++i)
    if (svd.singularValues()(i) > 1e-7) m = std::min(m, svd.singularValues()(i));
  return m;
}

bool bitEqual(const Vector6& a, const Vector6& b) {
  return std::memcmp(a.data(), b.data(), sizeof(double) * 6) == 0;
}

}  // namespace

TEST(CoopPolicy, Check19MeanSymmetricAndIdempotent) {
  std::mt19937 rng(1);
  for (int trial = 0; trial < 100; ++trial) {
    const Vector6 xa = Vector6::Random(), xb = Vector6::Random();
    for (PolicyKind k : {PolicyKind::Mean, PolicyKind::Weighted}) {
      Coordinator c(params(k), 2);
      const double ma = 0.001 + std::abs(xa(0)), mb = 0.001 + std::abs(xb(1));
      Proposal ab[2] = {prop(1, xa, ma), prop(2, xb, mb)};
      Proposal ba[2] = {prop(1, xb, mb), prop(2, xa, ma)};  // a and b swapped
      Vector6 c1, c2, c1b;
      ASSERT_EQ(c.combine(ab, 2, 0, c1), Status::Ok);
      ASSERT_EQ(c.combine(ab, 2, 1, c1b), Status::Ok);
      ASSERT_EQ(c.combine(ba, 2, 0, c2), Status::Ok);
      EXPECT_TRUE(bitEqual(c1, c1b));  // both agents: bit-identical common velocity
      EXPECT_LE((c1 - c2).norm(), 1e-15 * (1 + c1.norm()));
      if (k == PolicyKind::Mean) {
        EXPECT_TRUE(bitEqual(c1, c2));  // (a+b)/2 == (b+a)/2 exactly
      }
      Proposal same[2] = {prop(1, xa, ma), prop(2, xa, mb)};
      ASSERT_EQ(c.combine(same, 2, 0, c1), Status::Ok);
      EXPECT_LE((c1 - xa).norm(), 1e-15);
      if (k == PolicyKind::Mean) {
        EXPECT_TRUE(bitEqual(c1, xa));
      }
    }
  }
}

TEST(CoopPolicy, Check19UnconstrainedAgentFormula) {
  // Agent a unconstrained: xdot_a* = xref, mu_a = mu0. Then xhat - xb = mu0/(mu0+mu_b) (xa - xb).
  const double mu0 = 1e-3;
  Coordinator c(params(PolicyKind::Weighted), 2);
  for (int trial = 0; trial < 100; ++trial) {
    const Vector6 xref = Vector6::Random(), xb = Vector6::Random();
    const double ma = computeMu(xref, xref, mu0), mb = computeMu(xref, xb, mu0);
    EXPECT_EQ(ma, mu0);
    Proposal p[2] = {prop(1, xref, ma), prop(2, xb, mb)};
    Vector6 xc;
    ASSERT_EQ(c.combine(p, 2, 0, xc), Status::Ok);
    EXPECT_LE(((xc - xb) - mu0 / (mu0 + mb) * (xref - xb)).norm(), 1e-12);
  }
  // mu with the length-weighted norm
  Vector6 d = Vector6::Zero();
  d(4) = 1.0;
  EXPECT_DOUBLE_EQ(computeMu(d, Vector6::Zero(), 0.0, 2.0), 2.0);
}

TEST(CoopPolicy, NAgentWeightedMeanAndOrderIndependence) {
  for (int N = 2; N <= kMaxAgents; ++N) {
    Coordinator c(params(PolicyKind::Weighted), N);
    std::vector<Proposal> p;
    Vector6 num = Vector6::Zero();
    double den = 0;
    for (int i = 0; i < N; ++i) {
      const Vector6 x = Vector6::Random();
      const double mu = 1e-3 + 0.1 * (i + 1);
      p.push_back(prop(10 + i, x, mu));
      num += mu * x;
      den += mu;
    }
    Vector6 first;
    for (int self = 0; self < N; ++self) {
      Vector6 xc;
      ASSERT_EQ(c.combine(p.data(), N, self, xc), Status::Ok);
      EXPECT_LE((xc - num / den).norm(), 1e-14);
      if (self == 0) first = xc;
      EXPECT_TRUE(bitEqual(xc, first));  // every agent: the same bits
    }
    // Equal proposals -> that proposal; mean policy -> arithmetic mean.
    for (auto& q : p) q.xdot = p[0].xdot;
    Vector6 xc;
    ASSERT_EQ(c.combine(p.data(), N, 0, xc), Status::Ok);
    EXPECT_LE((xc - p[0].xdot).norm(), 1e-15);
  }
}

TEST(CoopPolicy, Check20ProjectionTwoAgents) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g;
  Coordinator c(params(PolicyKind::Projected), 2);
  for (int trial = 0; trial < 200; ++trial) {
    // Random exact projectors of ranks ra, rb sharing a common subspace of dimension k.
    const int k = trial % 4;  // 0..3 shared directions
    const int ra = std::min(6, k + 1 + trial % 3), rb = std::min(6, k + 1 + (trial / 3) % 3);
    Matrix common(6, k);
    for (int i = 0; i < 6; ++i)
      for (int j = 0; j < k; ++j) common(i, j) = g(rng);
    Matrix6 Ha, Hb;
    do {
      Ha = projectorContaining(common, ra, rng);
      Hb = projectorContaining(common, rb, rng);
    } while (minNonzeroSigma({Ha, Hb}) < 0.05);
    const Vector6 xa = Vector6::Random(), xb = Vector6::Random();
    Proposal p[2] = {prop(1, xa, 0.3, Ha), prop(2, xb, 0.7, Hb)};
    Vector6 ta, tb;
    ASSERT_EQ(c.combine(p, 2, 0, ta), Status::Ok);
    const Vector6 xhat = c.weightedMean();
    ASSERT_EQ(c.combine(p, 2, 1, tb), Status::Ok);
    EXPECT_LE((ta - tb).norm(), 1e-9) << "trial " << trial;
    const Matrix6 Pint = intersectionProjector({Ha, Hb});
    EXPECT_LE((ta - Pint * xhat).norm(), 1e-9) << "trial " << trial << " k=" << k;
  }
  // H_a = H_b = I: the projection is the weighted mean itself.
  const Vector6 xa = Vector6::Random(), xb = Vector6::Random();
  Proposal p[2] = {prop(1, xa, 0.3), prop(2, xb, 0.7)};
  Vector6 t;
  ASSERT_EQ(c.combine(p, 2, 0, t), Status::Ok);
  EXPECT_LE((t - (0.3 * xa + 0.7 * xb)).norm(), 1e-12);
  // Empty intersection: the object stops.
  Matrix6 Ha = Matrix6::Zero(), Hb = Matrix6::Zero();
  Ha.topLeftCorner<3, 3>().setIdentity();
  Hb.bottomRightCorner<3, 3>().setIdentity();
  Proposal q[2] = {prop(1, xa, 0.3, Ha), prop(2, xb, 0.7, Hb)};
  ASSERT_EQ(c.combine(q, 2, 0, t), Status::Ok);
  EXPECT_LE(t.norm(), 1e-12);
}

TEST(CoopPolicy, Check20ProjectionNAgents) {
  std::mt19937 rng(5);
  std::normal_distribution<double> g;
  for (int N = 3; N <= 5; ++N) {
    Coordinator c(params(PolicyKind::Projected), N);
    for (int trial = 0; trial < 50; ++trial) {
      const int k = trial % 4;
      Matrix common(6, k);
      for (int i = 0; i < 6; ++i)
        for (int j = 0; j < k; ++j) common(i, j) = g(rng);
      std::vector<Matrix6> Hs;
      do {
        Hs.clear();
        for (int i = 0; i < N; ++i)
          Hs.push_back(projectorContaining(common, std::min(6, k + 1 + (trial + i) % 3), rng));
      } while (minNonzeroSigma(Hs) < 0.05);
      std::vector<Proposal> p;
      for (int i = 0; i < N; ++i)
        p.push_back(prop(i, Vector6::Random(), 0.1 + i, Hs[static_cast<std::size_t>(i)]));
      const Matrix6 Pint = intersectionProjector(Hs);
      Vector6 first;
      for (int self = 0; self < N; ++self) {
        Vector6 t;
        ASSERT_EQ(c.combine(p.data(), N, self, t), Status::Ok);
        if (self == 0) first = t;
        EXPECT_LE((t - first).norm(), 1e-9);
        EXPECT_LE((t - Pint * c.weightedMean()).norm(), 1e-9) << "N=" << N << " trial " << trial;
      }
    }
    // Fewer proposals than configured (a partner not heard yet): the padding changes nothing.
    std::vector<Proposal> p;
    std::vector<Matrix6> Hs;
    Matrix common = Matrix::Random(6, 2);
    for (int i = 0; i < N - 1; ++i) {
      Hs.push_back(projectorContaining(common, 4, rng));
      p.push_back(prop(i, Vector6::Random(), 1.0, Hs.back()));
    }
    Vector6 t;
    ASSERT_EQ(c.combine(p.data(), N - 1, 0, t), Status::Ok);
    EXPECT_LE((t - intersectionProjector(Hs) * c.weightedMean()).norm(), 1e-9);
  }
}

TEST(CoopPolicy, AdmissibleSubspaceFromSecondRunProjector) {
  Matrix6 H;
  ASSERT_EQ(admissibleSubspace(Matrix6::Identity(), {}, H), Status::Ok);
  EXPECT_LE((H - Matrix6::Identity()).norm(), 1e-14);
  std::mt19937 rng(9);
  Matrix common(6, 0);
  for (int r = 0; r <= 6; ++r) {
    const Matrix6 P = projectorContaining(common, r, rng);
    ASSERT_EQ(admissibleSubspace(P, {}, H), Status::Ok);
    EXPECT_LE((H - P).norm(), 1e-12);  // exact projector -> itself
  }
  // A general Q: symmetric, eigenvalues in [0, 1], range of Q.
  for (int trial = 0; trial < 50; ++trial) {
    const Matrix6 Q = Matrix6::Random();
    ASSERT_EQ(admissibleSubspace(Q, {}, H), Status::Ok);
    EXPECT_LE((H - H.transpose()).norm(), 1e-14);
    Eigen::SelfAdjointEigenSolver<Matrix6> es(H);
    EXPECT_GE(es.eigenvalues().minCoeff(), -1e-12);
    EXPECT_LE(es.eigenvalues().maxCoeff(), 1.0 + 1e-12);
  }
  // Continuity when a singular value of Q crosses the regularisation band.
  Matrix6 prev;
  double maxJump = 0.0;
  for (int k = 0; k <= 1000; ++k) {
    Matrix6 Q = Matrix6::Identity();
    Q(5, 5) = 0.2 * k / 1000.0;
    ASSERT_EQ(admissibleSubspace(Q, {}, H), Status::Ok);
    if (k > 0) maxJump = std::max(maxJump, (H - prev).norm());
    prev = H;
  }
  EXPECT_LT(maxJump, 0.05);
  Matrix6 bad = Matrix6::Identity();
  bad(1, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(admissibleSubspace(bad, {}, H), Status::NonFiniteInput);
  EXPECT_EQ(H.norm(), 0.0);
}

TEST(CoopPolicy, OutputScale) {
  Vector qd(3), v(6), qm(3), vm(6);
  qd << 0.5, -2.0, 0.1;
  v << 0.1, 0, 0, 0, 0, 0.4;
  qm << 1.0, 1.0, 1.0;
  vm << 1, 1, 1, 0.2, 0.2, 0.2;
  double s = 0;
  ASSERT_EQ(outputScale(qd, v, qm, vm, s), Status::Ok);
  EXPECT_DOUBLE_EQ(s, 0.5);
  qd(1) = 0.2;
  ASSERT_EQ(outputScale(qd, v, qm, vm, s), Status::Ok);
  EXPECT_DOUBLE_EQ(s, 0.5);  // omega_z 0.4 > 0.2
  v(5) = 0.1;
  ASSERT_EQ(outputScale(qd, v, qm, vm, s), Status::Ok);
  EXPECT_DOUBLE_EQ(s, 1.0);
  v(0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(outputScale(qd, v, qm, vm, s), Status::NonFiniteInput);
}

TEST(CoopPolicy, InvalidInputsGiveZeroAndStatus) {
  Coordinator c(params(PolicyKind::Projected), 3);
  Proposal p[2] = {prop(1, Vector6::Ones()), prop(2, Vector6::Ones())};
  Vector6 xc;
  p[1].xdot(2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(c.combine(p, 2, 0, xc), Status::NonFiniteInput);
  EXPECT_EQ(xc.norm(), 0.0);
  p[1].xdot(2) = 0.0;
  EXPECT_EQ(c.combine(p, 2, 2, xc), Status::InvalidArgument);
  EXPECT_EQ(c.combine(p, 4, 0, xc), Status::InvalidArgument);
  EXPECT_THROW(Coordinator(params(PolicyKind::Mean), 1), std::invalid_argument);
  PolicyParams bad = params(PolicyKind::Weighted);
  bad.mu0 = 0.0;
  EXPECT_THROW(Coordinator(bad, 2), std::invalid_argument);
}

TEST(CoopPolicy, CombineIsAllocationFree) {
  for (PolicyKind k : {PolicyKind::Mean, PolicyKind::Weighted, PolicyKind::Projected}) {
    Coordinator c(params(k), 3);
    Proposal p[3] = {prop(1, Vector6::Random(), 0.2), prop(2, Vector6::Random(), 0.3),
                     prop(3, Vector6::Random())};
    Matrix6 H;
    Vector6 xc;
    uvms::testing::AllocationCounter counter;
    for (int i = 0; i < 20; ++i) {
      admissibleSubspace(Matrix6::Identity() * 0.5, {}, H);
      p[0].H = H;
      c.combine(p, 3, i % 3, xc);
      c.combine(p, 2, 0, xc);
    }
    EXPECT_EQ(counter.count(), 0u);
  }
}
