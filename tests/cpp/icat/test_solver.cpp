// algorithm.md section 10 checks 4-7 for the iCAT solver, the equality of the fast solver with the
// plain SVD formulas (<= 1e-12 relative), allocation-free solve, NaN/Inf handling, saturation.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "../../../cpp/src/icat/small_gemm.hpp"
#include "problems.hpp"
#include "support/alloc_counter.hpp"
#include "uvms/icat/bells.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/icat/pinv_reg.hpp"

using namespace uvms;
using namespace uvms::icat;
using uvms::icat::testing::makeSpec;
using uvms::icat::testing::randomInputs;
using uvms::icat::testing::relErr;

namespace {
Matrix randn(int r, int c, std::mt19937& rng, double scale = 1.0) {
  std::normal_distribution<double> n01;
  Matrix M(r, c);
  for (Eigen::Index i = 0; i < M.size(); ++i) M.data()[i] = scale * n01(rng);
  return M;
}
}  // namespace

TEST(Level, SingleFullyActiveLevelIsTracked) {  // check 4
  std::mt19937 rng(10);
  const Matrix J = randn(6, 13, rng);
  const Vector x = randn(6, 1, rng);
  const LevelResult r =
      levelReference(J, Vector::Ones(6), Matrix::Identity(13, 13), Vector::Zero(13), x, {}, 10);
  EXPECT_LE((J * r.rho - x).norm(), 1e-9);
  // P1: X2 = G^# and Q1 = I - G^# G.
  const Matrix Gp = J.completeOrthogonalDecomposition().pseudoInverse();
  EXPECT_LE((r.Q - (Matrix::Identity(13, 13) - Gp * J)).norm(), 1e-9);
  // Same through the fast hierarchy.
  HierarchySpec spec = makeSpec(13, {6});
  spec.dampingLevel = false;
  HierarchyModel model(spec);
  HierarchyData data(model);
  data.level[0] = {J, Vector::Ones(6), x};
  ASSERT_EQ(solve(model, data), Status::Ok);
  EXPECT_LE((J * data.ydot - x).norm(), 1e-9);
}

TEST(Level, PartialActivationGainIsASquared) {  // check 4 / P2
  std::mt19937 rng(11);
  const Matrix J = randn(4, 13, rng);
  const Vector x = randn(4, 1, rng);
  Vector a(4);
  a << 0.5, 0.1, 1.0, 0.8;
  HierarchySpec spec = makeSpec(13, {4});
  spec.dampingLevel = false;
  HierarchyModel model(spec);
  HierarchyData data(model);
  data.level[0] = {J, a, x};
  ASSERT_EQ(solve(model, data), Status::Ok);
  const Vector want = (a.array().square() * x.array()).matrix();
  EXPECT_LE((J * data.ydot - want).norm(), 1e-6);
  EXPECT_NEAR((J * data.ydot)(0) / x(0), 0.25, 1e-6);
  EXPECT_NEAR((J * data.ydot)(1) / x(1), 0.01, 1e-6);
}

TEST(Level, FastLevelOperatorsEqualPlainFormula) {
  std::mt19937 rng(12);
  LevelWorkspace ws(13, 8);
  std::uniform_real_distribution<double> u01;
  for (int trial = 0; trial < 200; ++trial) {
    const int m = 1 + trial % 8;
    const Matrix J = randn(m, 13, rng);
    Vector a(m);
    for (int i = 0; i < m; ++i) a(i) = u01(rng) < 0.3 ? 1.0 : (u01(rng) < 0.2 ? 0.0 : u01(rng));
    // Q from a previous random partially active level (or I).
    Matrix Q = Matrix::Identity(13, 13);
    if (trial % 4) {
      const Matrix J0 = randn(1 + trial % 5, 13, rng);
      Q = levelReference(J0, Vector::Constant(J0.rows(), 0.7), Q, Vector::Zero(13), Vector::Zero(J0.rows()),
                         {}, 10)
              .Q;
    }
    const Vector rho = randn(13, 1, rng), x = randn(m, 1, rng);
    const LevelResult ref = levelReference(J, a, Q, rho, x, {}, 10.0);
    Matrix Qf = Q;
    ASSERT_EQ(levelOperators(J, a, Qf, {}, 10.0, ws), Status::Ok);
    const Matrix K = ws.K.leftCols(m), W = ws.W.topLeftCorner(m, m);
    EXPECT_LE(relErr(K, ref.K), 1e-12) << trial;
    EXPECT_LE(relErr(W, ref.W), 1e-12) << trial;
    EXPECT_LE(relErr(Qf, ref.Q), 1e-12) << trial;
    const Vector rhoFast = rho + K * (x - J * rho);
    EXPECT_LE(relErr(rhoFast, ref.rho), 1e-12) << trial;
  }
}

class FastVsReference : public ::testing::TestWithParam<std::tuple<int, std::vector<int>>> {
 protected:
  // Random inputs for trial number `trial`; every third trial with Jacobians scaled down so that the
  // regularisation band (sigma < eta) is hit.
  static void trialInputs(const HierarchyModel& model, HierarchyData& data, std::mt19937& rng, int trial) {
    randomInputs(model, data, rng);
    const double scale = trial % 3 == 0 ? 0.05 : 1.0;
    for (auto& l : data.level) l.J *= scale;
  }
};

// Also: the two compilations of the hot loops (small_gemm's kernel sets, the QR's AVX clone; one set
// only on a processor without AVX) give the same solution bit for bit.
TEST_P(FastVsReference, HierarchyEqualsPlainSvdFormulasOnBothKernelSets) {
  const auto [N, rows] = GetParam();
  HierarchyModel model(makeSpec(N, rows));
  HierarchyData data(model);
  std::mt19937 rng(100 + N);
  const bool wide = detail::wideKernelsAvailable();
  for (int trial = 0; trial < 100; ++trial) {
    trialInputs(model, data, rng, trial);
    ASSERT_EQ(solve(model, data), Status::Ok);
    const Vector ref = solveReference(model, data);
    EXPECT_LE(relErr(data.ydot, ref), 1e-12) << "trial " << trial;
    if (!wide) continue;
    const Vector first = data.ydot;
    detail::useWideKernels(false);
    ASSERT_EQ(solve(model, data), Status::Ok);
    detail::useWideKernels(true);
    for (int i = 0; i < N; ++i) ASSERT_EQ(data.ydot(i), first(i)) << "trial " << trial << " entry " << i;
  }
}

INSTANTIATE_TEST_SUITE_P(Shapes, FastVsReference,
                         ::testing::Values(std::make_tuple(13, std::vector<int>{7, 1, 1, 1, 2, 2, 6, 6}),
                                           std::make_tuple(20, std::vector<int>{6, 14, 2, 1, 6}),
                                           std::make_tuple(7, std::vector<int>{2, 1, 3}),
                                           std::make_tuple(13, std::vector<int>{1, 1, 1}),
                                           std::make_tuple(6, std::vector<int>{8, 6})));

TEST(Solver, MatlabFormEqualsTpikFormWithWeightOne) {  // check 5 (P5)
  std::mt19937 rng(13);
  std::uniform_int_distribution<int> nLevels(1, 8), nRows(1, 6);
  for (int h = 0; h < 120; ++h) {
    std::vector<int> rows(static_cast<std::size_t>(nLevels(rng)));
    for (int& r : rows) r = nRows(rng);
    HierarchySpec spec = makeSpec(13, rows, 1.0);
    spec.dampingLevel = false;
    HierarchyModel model(spec);
    HierarchyData data(model);
    randomInputs(model, data, rng);
    Matrix Qm, Qt;
    const Vector rm = solveReference(model, data, ReferenceForm::Matlab, &Qm);
    const Vector rt = solveReference(model, data, ReferenceForm::Tpik, &Qt);
    EXPECT_LE(relErr(rm, rt), 1e-12);
    EXPECT_LE(relErr(Qm, Qt), 1e-12);
    ASSERT_EQ(solve(model, data), Status::Ok);
    EXPECT_LE(relErr(data.ydot, rm), 1e-12);
  }
}

TEST(Solver, WeightAndDampingLevelChangeTheResult) {
  // The two forms differ when w != 1 or the damping level acts (algorithm.md 2.5): not a dead option.
  std::mt19937 rng(14);
  HierarchySpec s10 = makeSpec(13, {3, 2}, 10.0), s1 = makeSpec(13, {3, 2}, 1.0);
  HierarchyModel m10(s10), m1(s1);
  HierarchyData d10(m10), d1(m1);
  randomInputs(m10, d10, rng);
  d10.level[0].a << 0.5, 0.5, 0.5;
  d1.level = d10.level;
  ASSERT_EQ(solve(m10, d10), Status::Ok);
  ASSERT_EQ(solve(m1, d1), Status::Ok);
  EXPECT_GT((d10.ydot - d1.ydot).norm(), 1e-6);
}

TEST(Solver, StrictPriority) {  // check 6
  std::mt19937 rng(15);
  HierarchyModel model(makeSpec(13, {6, 4, 5}));
  HierarchyData data(model);
  for (int trial = 0; trial < 20; ++trial) {
    randomInputs(model, data, rng);
    data.level[0].a.setOnes();
    ASSERT_EQ(solve(model, data), Status::Ok);
    const Vector j1 = data.level[0].J * data.ydot;
    EXPECT_LE((j1 - data.level[0].xref).norm(), 1e-9);
    for (int k = 1; k < 3; ++k) {
      HierarchyData d2 = data;
      d2.level[static_cast<std::size_t>(k)].xref *= 100.0;
      ASSERT_EQ(solve(model, d2), Status::Ok);
      EXPECT_LE((data.level[0].J * d2.ydot - j1).norm(),
                1e-8 * (1.0 + d2.level[static_cast<std::size_t>(k)].xref.norm()));
      HierarchyData d3 = data;
      d3.level[static_cast<std::size_t>(k)].J = randn(model.rows(k), 13, rng, 3.0);
      ASSERT_EQ(solve(model, d3), Status::Ok);
      EXPECT_LE((data.level[0].J * d3.ydot - j1).norm(),
                1e-8 * (1.0 + d3.level[static_cast<std::size_t>(k)].xref.norm()));
    }
  }
}

namespace {
// A 2-row level whose second row is an inequality task swept through its activation band;
// returns max step / mean step and the max step relative to max |rho|.
struct SweepResult {
  double ratio;
  double relMax;
};
template <typename SolveFn>
SweepResult sweep(SolveFn&& solveFn) {
  std::mt19937 rng(16);
  const Matrix J = randn(2, 4, rng);
  const Vector x = (Vector(2) << 1.0, 1.0).finished();
  const int n = 1000;
  std::vector<Vector> rho;
  for (int k = 0; k <= n; ++k) {
    // Task variable s sweeps [-0.1, 1.1]; activation DecBell on [0, 1] (band of width 1).
    const double s = -0.1 + 1.2 * k / n;
    Vector a(2);
    a << 1.0, decBell(s, 0.0, 1.0);
    rho.push_back(solveFn(J, a, x));
  }
  double maxStep = 0.0, sum = 0.0, maxRho = 0.0;
  for (int k = 0; k < n; ++k) {
    const double d = (rho[static_cast<std::size_t>(k + 1)] - rho[static_cast<std::size_t>(k)]).norm();
    maxStep = std::max(maxStep, d);
    sum += d;
    maxRho = std::max(maxRho, rho[static_cast<std::size_t>(k)].norm());
  }
  return {maxStep / (sum / n), maxStep / maxRho};
}
}  // namespace

TEST(Solver, ContinuityAcrossActivationThresholds) {  // check 7
  HierarchyModel model(makeSpec(4, {2}));
  HierarchyData data(model);
  const SweepResult r = sweep([&](const Matrix& J, const Vector& a, const Vector& x) {
    data.level[0] = {J, a, x};
    EXPECT_EQ(solve(model, data), Status::Ok);
    return Vector(data.ydot);
  });
  EXPECT_LE(r.ratio, 5.0);
  EXPECT_LE(r.relMax, 1e-2);
}

TEST(Solver, PlainWeightedPseudoInverseBaselineFailsTheContinuityTest) {  // check 7, sensitivity
  const SweepResult r = sweep([&](const Matrix& J, const Vector& a, const Vector& x) {
    const Matrix A = a.asDiagonal();
    const Matrix AJ = A * J;
    return Vector(AJ.completeOrthogonalDecomposition().pseudoInverse() * A * x);
  });
  EXPECT_FALSE(r.ratio <= 5.0 && r.relMax <= 1e-2) << "ratio " << r.ratio << " relMax " << r.relMax;
}

TEST(Solver, ContinuityStepValuesP4) {
  // P4: for a 2-row level with a2 -> 0, J2 rho goes 1 -> a2^2 -> ... -> the free value; no jump at 0.
  std::mt19937 rng(17);
  HierarchySpec spec = makeSpec(4, {2});
  spec.dampingLevel = false;
  HierarchyModel model(spec);
  HierarchyData data(model);
  const Matrix J = randn(2, 4, rng);
  const Vector x = (Vector(2) << 1.0, 1.0).finished();
  double prev = 1.0;
  for (double a2 : {1.0, 0.5, 0.1, 0.01, 1e-4, 1e-6, 0.0}) {
    data.level[0] = {J, (Vector(2) << 1.0, a2).finished(), x};
    ASSERT_EQ(solve(model, data), Status::Ok);
    const double v = (J * data.ydot)(1);
    if (a2 >= 0.1) {
      EXPECT_NEAR(v, a2 * a2, 1e-6);
    }
    EXPECT_LE(std::abs(v - prev), 1.0);
    prev = v;
  }
  const double freeValue = prev;
  data.level[0].a(1) = 1e-8;
  ASSERT_EQ(solve(model, data), Status::Ok);
  EXPECT_NEAR((J * data.ydot)(1), freeValue, 1e-6);
}

TEST(Solver, AllZeroLevelIsAnExactNoOp) {
  std::mt19937 rng(18);
  HierarchyModel model(makeSpec(13, {3, 4, 2}));
  HierarchyData data(model);
  randomInputs(model, data, rng);
  data.level[1].a.setZero();
  ASSERT_EQ(solve(model, data), Status::Ok);
  const Vector withLevel = data.ydot;
  HierarchyModel m2(makeSpec(13, {3, 2}));
  HierarchyData d2(m2);
  d2.level[0] = data.level[0];
  d2.level[1] = data.level[2];
  ASSERT_EQ(solve(m2, d2), Status::Ok);
  EXPECT_EQ((withLevel - d2.ydot).cwiseAbs().maxCoeff(), 0.0);
  // Transition zero is the same as activations zero.
  data.level[1].a.setOnes();
  data.transition(1) = 0.0;
  ASSERT_EQ(solve(model, data), Status::Ok);
  EXPECT_EQ((data.ydot - withLevel).cwiseAbs().maxCoeff(), 0.0);
}

TEST(Solver, TransitionScalesTheActivation) {
  std::mt19937 rng(19);
  HierarchyModel model(makeSpec(13, {3, 4}));
  HierarchyData data(model);
  randomInputs(model, data, rng);
  data.transition << 0.3, 0.7;
  ASSERT_EQ(solve(model, data), Status::Ok);
  const Vector ref = solveReference(model, data);
  HierarchyData d2 = data;
  d2.transition.setOnes();
  d2.level[0].a *= 0.3;
  d2.level[1].a *= 0.7;
  ASSERT_EQ(solve(model, d2), Status::Ok);
  EXPECT_LE(relErr(data.ydot, ref), 1e-12);
  EXPECT_LE(relErr(data.ydot, d2.ydot), 1e-14);
}

TEST(Solver, SolveAllocatesNothing) {  // no allocation in the cycle
  std::mt19937 rng(20);
  for (auto [N, rows] : {std::pair{13, std::vector<int>{7, 1, 1, 1, 2, 2, 6, 6}},
                         std::pair{20, std::vector<int>{6, 14, 2, 1, 6}}}) {
    HierarchySpec spec = makeSpec(N, rows);
    spec.saturation.enabled = true;
    spec.saturation.upper = Vector::Constant(N, 0.5);
    spec.saturation.lower = Vector::Constant(N, -0.5);
    for (bool sat : {false, true}) {
      spec.saturation.enabled = sat;
      HierarchyModel model(spec);
      HierarchyData data(model);
      for (int trial = 0; trial < 20; ++trial) {
        randomInputs(model, data, rng);
        if (trial % 2)
          for (auto& l : data.level) l.J *= 0.05;  // eigen fallback paths too
        Status s;
        std::size_t count;
        {
          uvms::testing::AllocationCounter c;
          s = solve(model, data);
          count = c.count();
        }
        EXPECT_EQ(s, Status::Ok);
        EXPECT_EQ(count, 0u);
      }
      // Error paths allocate nothing either.
      data.level[0].J(0, 0) = std::numeric_limits<double>::quiet_NaN();
      uvms::testing::AllocationCounter c;
      EXPECT_EQ(solve(model, data), Status::NonFiniteInput);
      EXPECT_EQ(c.count(), 0u);
    }
  }
  // levelOperators too.
  LevelWorkspace ws(13, 6);
  Matrix Q = Matrix::Identity(13, 13);
  const Matrix J = randn(6, 13, rng);
  const Vector a = Vector::Constant(6, 0.6);
  uvms::testing::AllocationCounter c;
  EXPECT_EQ(levelOperators(J, a, Q, {}, 10.0, ws), Status::Ok);
  EXPECT_EQ(levelOperators(J, a, Q, {}, 10.0, ws), Status::Ok);
  EXPECT_EQ(c.count(), 0u);
}

TEST(Solver, NonFiniteInputGivesErrorAndZeroOutput) {
  std::mt19937 rng(21);
  HierarchyModel model(makeSpec(13, {3, 4}));
  HierarchyData data(model);
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  for (int where = 0; where < 5; ++where) {
    for (double bad : {nan, inf, -inf}) {
      randomInputs(model, data, rng);
      data.transition.setOnes();
      ASSERT_EQ(solve(model, data), Status::Ok);
      ASSERT_GT(data.ydot.norm(), 0.0);
      switch (where) {
        case 0:
          data.level[1].J(2, 5) = bad;
          break;
        case 1:
          data.level[0].a(1) = bad;
          break;
        case 2:
          data.level[1].xref(3) = bad;
          break;
        case 3:
          data.transition(0) = bad;
          break;
        case 4:
          data.level[0].J(0, 0) = bad;
          break;
      }
      EXPECT_EQ(solve(model, data), Status::NonFiniteInput);
      EXPECT_TRUE(data.ydot.isZero(0.0));
      EXPECT_TRUE(data.ydot.allFinite());
    }
  }
  // Other errors also zero the output.
  data.transition.setOnes();
  randomInputs(model, data, rng);
  data.level[0].a(0) = 1.5;
  EXPECT_EQ(solve(model, data), Status::InvalidArgument);
  EXPECT_TRUE(data.ydot.isZero(0.0));
  randomInputs(model, data, rng);
  data.level[0].J.resize(2, 13);
  EXPECT_EQ(solve(model, data), Status::SizeMismatch);
  EXPECT_TRUE(data.ydot.isZero(0.0));
  // levelOperators leaves Q untouched on bad input.
  LevelWorkspace ws(13, 4);
  Matrix Q = Matrix::Identity(13, 13);
  Matrix J = randn(4, 13, rng);
  J(1, 1) = nan;
  EXPECT_EQ(levelOperators(J, Vector::Ones(4), Q, {}, 10.0, ws), Status::NonFiniteInput);
  EXPECT_TRUE(Q.isIdentity(0.0));
}

TEST(Solver, ConfigurationErrorsThrowWithAName) {
  HierarchySpec s = makeSpec(13, {3, 0});
  try {
    HierarchyModel m(s);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("'L1'"), std::string::npos) << e.what();
  }
  s = makeSpec(13, {3, 2});
  s.levels[1].name = "L0";
  EXPECT_THROW(HierarchyModel{s}, std::invalid_argument);
  s = makeSpec(13, {3});
  s.levels[0].reg.eta = -1;
  EXPECT_THROW(HierarchyModel{s}, std::invalid_argument);
  s = makeSpec(0, {3});
  EXPECT_THROW(HierarchyModel{s}, std::invalid_argument);
  s = makeSpec(13, {3});
  s.saturation.enabled = true;
  s.saturation.upper = Vector::Ones(12);
  s.saturation.lower = -Vector::Ones(13);
  EXPECT_THROW(HierarchyModel{s}, std::invalid_argument);
  HierarchyModel ok(makeSpec(13, {3, 2}));
  EXPECT_EQ(ok.levelIndex("L1"), 1);
  EXPECT_EQ(ok.levelIndex("nope"), -1);
}

TEST(Saturation, OffByDefaultAndBoundsHoldWhenOn) {
  std::mt19937 rng(22);
  HierarchySpec spec = makeSpec(13, {7, 1, 2, 6});
  EXPECT_FALSE(spec.saturation.enabled);
  spec.saturation.enabled = true;
  spec.saturation.upper = Vector::Constant(13, 0.2);
  spec.saturation.lower = Vector::Constant(13, -0.3);
  HierarchyModel model(spec);
  HierarchyData data(model);
  int hit = 0;
  for (int trial = 0; trial < 50; ++trial) {
    randomInputs(model, data, rng);
    ASSERT_EQ(solve(model, data), Status::Ok);
    EXPECT_LE(data.ydot.maxCoeff(), 0.2 + 1e-12);
    EXPECT_GE(data.ydot.minCoeff(), -0.3 - 1e-12);
    const Vector ref = solveReference(model, data, ReferenceForm::Tpik);
    EXPECT_LE(relErr(data.ydot, ref), 1e-12);
    const Vector unsat = solveReference(model, data, ReferenceForm::Matlab);
    if ((unsat - ref).norm() > 1e-6) ++hit;
  }
  EXPECT_GT(hit, 10);  // the bounds really acted
}
