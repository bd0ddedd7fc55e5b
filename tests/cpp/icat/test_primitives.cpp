// algorithm.md section 10 checks 1-2: bells and pinv_reg, plus the exact shortcuts (1)-(3).
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <random>
#include <vector>

#include "../../../cpp/src/icat/detail.hpp"
#include "problems.hpp"
#include "uvms/icat/bells.hpp"
#include "uvms/icat/pinv_reg.hpp"

using namespace uvms;
using namespace uvms::icat;

namespace {
constexpr double kPi = 3.14159265358979323846;

Matrix withSingularValues(int p, int q, const Vector& s, std::mt19937& rng) {
  std::normal_distribution<double> n01;
  Matrix A(p, p), B(q, q);
  for (Eigen::Index i = 0; i < A.size(); ++i) A.data()[i] = n01(rng);
  for (Eigen::Index i = 0; i < B.size(); ++i) B.data()[i] = n01(rng);
  const Matrix U = Eigen::HouseholderQR<Matrix>(A).householderQ();
  const Matrix V = Eigen::HouseholderQR<Matrix>(B).householderQ();
  Matrix S = Matrix::Zero(p, q);
  for (Eigen::Index i = 0; i < s.size(); ++i) S(i, i) = s(i);
  return U * S * V.transpose();
}
}  // namespace

TEST(Bells, EndpointsMidpointSlopesAndSum) {
  const double xa = -0.3, xb = 1.7, y0 = 0.2, y1 = 2.5;
  EXPECT_DOUBLE_EQ(incBell(xa, xa, xb, y0, y1), y0);
  EXPECT_DOUBLE_EQ(incBell(xb, xa, xb, y0, y1), y1);
  EXPECT_NEAR(incBell(0.5 * (xa + xb), xa, xb, y0, y1), 0.5 * (y0 + y1), 1e-15);
  EXPECT_DOUBLE_EQ(decBell(xa, xa, xb, y0, y1), y1);
  EXPECT_DOUBLE_EQ(decBell(xb, xa, xb, y0, y1), y0);
  EXPECT_NEAR(decBell(0.5 * (xa + xb), xa, xb, y0, y1), 0.5 * (y0 + y1), 1e-15);
  const double h = 1e-7;
  EXPECT_LE(std::abs(incBell(xa + h, xa, xb, y0, y1) - incBell(xa, xa, xb, y0, y1)) / h, 1e-6);
  EXPECT_LE(std::abs(incBell(xb, xa, xb, y0, y1) - incBell(xb - h, xa, xb, y0, y1)) / h, 1e-6);
  EXPECT_LE(std::abs(decBell(xa + h, xa, xb, y0, y1) - decBell(xa, xa, xb, y0, y1)) / h, 1e-6);
  EXPECT_LE(std::abs(decBell(xb, xa, xb, y0, y1) - decBell(xb - h, xa, xb, y0, y1)) / h, 1e-6);
  double prev = -1e9;
  for (int i = 0; i <= 1000; ++i) {
    const double x = xa - 1.0 + (xb - xa + 2.0) * i / 1000.0;
    EXPECT_NEAR(incBell(x, xa, xb, y0, y1) + decBell(x, xa, xb, y0, y1), y0 + y1, 1e-14);
    const double v = incBell(x, xa, xb, y0, y1);
    EXPECT_GE(v, prev);  // monotone
    prev = v;
  }
  EXPECT_DOUBLE_EQ(incBell(0.5, 0.0, 1.0), 0.5);  // defaults y0 = 0, y1 = 1
}

TEST(Bells, DegenerateBandIsAStepNotANaN) {
  EXPECT_EQ(incBell(0.99, 1.0, 1.0), 0.0);
  EXPECT_EQ(incBell(1.0, 1.0, 1.0), 1.0);
  EXPECT_EQ(decBell(0.99, 1.0, 1.0), 1.0);
  EXPECT_EQ(decBell(1.0, 1.0, 1.0), 0.0);
  EXPECT_EQ(incBell(0.5, 1.0, 0.0), 0.0);  // inverted band
}

TEST(PinvReg, EqualsMoorePenroseWhenAllSingularValuesExceedEta) {
  std::mt19937 rng(1);
  for (auto [p, q] : {std::pair{6, 13}, {13, 6}, {7, 7}, {1, 5}, {5, 1}}) {
    Vector s(std::min(p, q));
    for (Eigen::Index i = 0; i < s.size(); ++i) s(i) = 0.05 + 2.0 * i;
    const Matrix X = withSingularValues(p, q, s, rng);
    const Matrix P = pinvReg(X, 1e-4, 1e-2);
    ASSERT_EQ(P.rows(), q);
    ASSERT_EQ(P.cols(), p);
    const Matrix mp = X.completeOrthogonalDecomposition().pseudoInverse();
    EXPECT_LE((P - mp).norm() / mp.norm(), 1e-12) << p << "x" << q;
  }
}

TEST(PinvReg, RegularisedSingularValuesFollowTheFormula) {
  std::mt19937 rng(2);
  const double lam = 1e-4, eta = 1e-2;
  Vector s(4);
  s << 3.0, 0.009, 0.004, 0.0005;
  const Matrix X = withSingularValues(5, 4, s, rng);
  const Matrix P = pinvReg(X, lam, eta);
  Eigen::JacobiSVD<Matrix> svd(P);
  Vector got = svd.singularValues();
  std::vector<double> want;
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    const double si = s(i);
    want.push_back(si / (si * si + (si < eta ? lam * (0.5 * std::cos(kPi * si / eta) + 0.5) : 0.0)));
  }
  std::sort(want.begin(), want.end(), std::greater<>());
  for (std::size_t i = 0; i < want.size(); ++i)
    EXPECT_NEAR(got(static_cast<Eigen::Index>(i)) / want[i], 1.0, 1e-12) << i << " " << got.transpose();
  // The scalar map itself to 1e-15.
  for (double si : {0.0, 1e-6, 0.003, 0.0099, 0.01, 0.5}) {
    const double b = si < eta ? lam * (0.5 * std::cos(kPi * si / eta) + 0.5) : 0.0;
    const double f = si == 0.0 ? 0.0 : si / (si * si + b);
    EXPECT_NEAR(regInverse(si, lam, eta), f, 1e-15 * std::max(1.0, f));
  }
  EXPECT_TRUE(pinvReg(Matrix::Zero(3, 4), lam, eta).isZero(0.0));
  EXPECT_THROW(pinvReg(Matrix::Identity(2, 2), -1.0, eta), std::invalid_argument);
}

TEST(PinvReg, SweepOfOneSingularValueThroughTheBandHasNoJump) {
  std::mt19937 rng(3);
  const double lam = 1e-4, eta = 1e-2;
  // Fixed singular vectors; sigma_2 sweeps [0, 2 eta].
  Vector s(3);
  s << 1.0, 0.5, 0.0;
  const Matrix X0 = withSingularValues(3, 3, s, rng);
  Eigen::JacobiSVD<Matrix> svd(X0, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Matrix U = svd.matrixU(), V = svd.matrixV();
  double maxStep = 0.0, sumStep = 0.0;
  Matrix prev;
  const int n = 2000;
  for (int i = 0; i <= n; ++i) {
    s(2) = 2.0 * eta * i / n;
    const Matrix P = pinvReg(U * s.asDiagonal() * V.transpose(), lam, eta);
    if (i > 0) {
      const double d = (P - prev).norm();
      maxStep = std::max(maxStep, d);
      sumStep += d;
    }
    prev = P;
  }
  EXPECT_LE(maxStep, 5.0 * sumStep / n);
}

TEST(Shortcuts, PsdSolverCholeskyAndEigenPathsEqualSvd) {
  std::mt19937 rng(4);
  const double lam = 1e-4, eta = 1e-2;
  detail::PsdSolver psd;
  int nChol = 0, nEig = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const int d = 1 + trial % 13;
    Vector s(d);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    for (int i = 0; i < d; ++i) {
      // half the trials have eigenvalues inside the band or exactly zero (eigen path)
      s(i) = trial % 2 ? 0.011 + 3.0 * u(rng) : (u(rng) < 0.3 ? 0.0 : 0.02 * u(rng));
    }
    const Matrix H = withSingularValues(d, d, Vector::Ones(d), rng);  // orthogonal
    const Matrix S = H * s.asDiagonal() * H.transpose();
    const Matrix rhs = Matrix::Random(d, 3);
    detail::SMat Ss = S, out;
    const int chol0 = psd.choleskyCount;
    psd.apply(Ss, lam, eta, rhs, out);
    const bool usedChol = psd.choleskyCount > chol0;
    EXPECT_EQ(usedChol, s.minCoeff() > eta * (1.0 + 1e-9)) << trial;
    (usedChol ? nChol : nEig) += 1;
    const Matrix ref = pinvReg(S, lam, eta) * rhs;
    EXPECT_LE(uvms::icat::testing::relErr(Matrix(out), ref), 1e-12) << "trial " << trial << " d " << d;
  }
  EXPECT_GT(nChol, 50);  // both paths really exercised
  EXPECT_GT(nEig, 50);
}

// The product kernels (small_gemm) against a plain triple loop that sums each entry in the inner
// index's order: bit for bit, on both kernel sets (two-lane, and AVX where the processor has it), for
// every row count, both strides of B (B and B^T) and the three accumulation modes.
TEST(SmallGemm, BothKernelSetsEqualThePlainLoopBitForBit) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n01;
  const bool wide = detail::wideKernelsAvailable();
  for (const bool useWide : {false, true}) {
    if (useWide && !wide) continue;
    EXPECT_EQ(detail::useWideKernels(useWide), useWide);
    for (int m = 1; m <= detail::kMaxDim; ++m) {
      for (const int n : {1, 2, 3, 7}) {
        for (const int k : {1, 5, 13}) {
          for (const bool transB : {false, true}) {
            std::vector<double> A(static_cast<std::size_t>(m * k)), B(static_cast<std::size_t>(k * n));
            for (double& x : A) x = n01(rng);
            for (double& x : B) x = n01(rng);
            // entry (p, j) of op(B): B stored k x n (column-major) or n x k (its transpose)
            const Eigen::Index bi = transB ? n : 1, bo = transB ? 1 : k;
            for (const auto op :
                 {detail::Accumulate::Set, detail::Accumulate::Add, detail::Accumulate::Subtract}) {
              const int ldc = m + 3;  // a leading dimension larger than m
              std::vector<double> C(static_cast<std::size_t>(ldc * n)), R;
              for (double& x : C) x = n01(rng);
              R = C;
              detail::smallGemm(m, n, k, A.data(), B.data(), bi, bo, C.data(), ldc, op);
              for (int j = 0; j < n; ++j)
                for (int i = 0; i < m; ++i) {
                  double acc = 0.0;
                  for (int p = 0; p < k; ++p) acc += A[i + p * m] * B[p * bi + j * bo];
                  double& r = R[i + j * ldc];
                  r = op == detail::Accumulate::Set ? acc : op == detail::Accumulate::Add ? r + acc : r - acc;
                }
              ASSERT_EQ(C, R) << "m " << m << " n " << n << " k " << k << " wide " << useWide;
            }
          }
        }
      }
    }
  }
  detail::useWideKernels(true);  // back to the default
  EXPECT_EQ(detail::wideKernelsInUse(), wide);
}

TEST(Shortcuts, GramIdentity) {
  std::mt19937 rng(5);
  std::normal_distribution<double> n01;
  for (int trial = 0; trial < 50; ++trial) {
    const int m = 1 + trial % 7, N = 13;
    Matrix F(m, N);
    for (Eigen::Index i = 0; i < F.size(); ++i) F.data()[i] = 0.1 * n01(rng);
    if (trial % 3 == 0 && m > 1) F.row(m - 1) = F.row(0);  // rank deficient
    const Matrix left = pinvReg(F.transpose() * F, 1e-4, 1e-2) * F.transpose();
    const Matrix right = F.transpose() * pinvReg(F * F.transpose(), 1e-4, 1e-2);
    EXPECT_LE(uvms::icat::testing::relErr(left, right), 1e-12);
  }
}
