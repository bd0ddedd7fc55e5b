// Two-run scheme (algorithm.md section 7): checks 10-13 of section 10 on a synthetic but physically
// shaped UVMS: random 6x7 arm Jacobian J, S = R6(R) Phi(r) invertible, M and N_q from S and J.
#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <random>

#include "support/alloc_counter.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/icat/two_run.hpp"

using namespace uvms;
using namespace uvms::icat;

namespace {

Matrix3 skew(const Vector3& v) {
  Matrix3 S;
  S << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return S;
}

struct Uvms {
  Matrix J;  // 6 x 7 arm tool Jacobian
  Matrix6 S;
  Matrix Jt;  // 6 x 13 = [J S]
};

Uvms randomUvms(std::mt19937& rng) {
  std::normal_distribution<double> n01;
  Uvms u;
  u.J.resize(6, 7);
  for (Eigen::Index i = 0; i < u.J.size(); ++i) u.J.data()[i] = n01(rng);
  const Eigen::Quaterniond q(n01(rng), n01(rng), n01(rng), n01(rng));
  const Matrix3 R = q.normalized().toRotationMatrix();
  const Vector3 r(n01(rng), n01(rng), n01(rng));
  Matrix6 R6 = Matrix6::Zero(), Phi = Matrix6::Identity();
  R6.topLeftCorner<3, 3>() = R;
  R6.bottomRightCorner<3, 3>() = R;
  Phi.topRightCorner<3, 3>() = -skew(r);
  u.S = R6 * Phi;
  u.Jt.resize(6, 13);
  u.Jt << u.J, u.S;
  return u;
}

// Levels: joint limits (2 joint rows), horizontal attitude (roll, pitch rates), tool (6), VMM (6).
HierarchySpec uvmsSpec(bool withVmm, double eta = 1e-2) {
  HierarchySpec s;
  s.dof = 13;
  s.levels = {{"jl", 2, {}}, {"ha", 2, {}}, {"tool", 6, {}}};
  if (withVmm) s.levels.push_back({"vmm", 6, {}});
  for (auto& l : s.levels) l.reg.eta = eta;
  s.damping.eta = eta;
  return s;
}

void fillLevels(const HierarchyModel& h, HierarchyData& d, const Uvms& u, std::mt19937& rng, bool binary) {
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> u01;
  auto act = [&]() { return binary ? (u01(rng) < 0.7 ? 1.0 : 0.0) : (u01(rng) < 0.3 ? 1.0 : u01(rng)); };
  auto& jl = d.level[0];
  jl.J.setZero();
  jl.J(0, 1) = 1.0;
  jl.J(1, 4) = 1.0;
  auto& ha = d.level[1];
  ha.J.setZero();
  ha.J(0, 10) = 1.0;
  ha.J(1, 11) = 1.0;
  d.level[2].J = u.Jt;
  d.level[2].a.setOnes();
  if (h.numLevels() > 3) {
    d.level[3].J.setZero();
    d.level[3].J.rightCols(6).setIdentity();
    d.level[3].a.setOnes();
  }
  for (int k = 0; k < h.numLevels(); ++k) {
    auto& l = d.level[static_cast<std::size_t>(k)];
    for (Eigen::Index i = 0; i < l.xref.size(); ++i) l.xref(i) = 0.3 * n01(rng);
    if (k < 2)
      for (Eigen::Index i = 0; i < l.a.size(); ++i) l.a(i) = act();
  }
}

}  // namespace

TEST(TwoRun, Check10ChangeOfVariablesIdentities) {
  std::mt19937 rng(30);
  for (int trial = 0; trial < 20; ++trial) {
    const Uvms u = randomUvms(rng);
    const HierarchyModel h(uvmsSpec(true));
    const TwoRunModel model(h, "tool");
    TwoRunData d(model, h);
    ASSERT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
    EXPECT_LE((u.Jt * d.Nq).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LE((u.Jt * d.M - Matrix::Identity(6, 6)).norm(), 1e-12);
    HierarchyData lv(h);
    fillLevels(h, lv, u, rng, false);
    ASSERT_EQ(firstRun(model, h, lv, d), Status::Ok);
    EXPECT_LE((u.Jt * (d.M + d.Nq * d.P) - Matrix::Identity(6, 6)).norm(), 1e-9);
  }
}

TEST(TwoRun, Check11FirstRunIsAffineInXdot) {
  std::mt19937 rng(31);
  std::normal_distribution<double> n01;
  for (bool vmm : {true, false}) {
    const Uvms u = randomUvms(rng);
    const HierarchyModel h(uvmsSpec(vmm));
    const TwoRunModel model(h, "tool");
    TwoRunData d(model, h);
    ASSERT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
    HierarchyData lv(h);
    fillLevels(h, lv, u, rng, false);  // partial activations too: affinity holds for any A
    ASSERT_EQ(firstRun(model, h, lv, d), Status::Ok);
    EXPECT_GT(d.P.norm(), 1e-3);
    for (int i = 0; i < 10; ++i) {
      Vector xd(6);
      for (int j = 0; j < 6; ++j) xd(j) = n01(rng);
      Vector q(7);
      ASSERT_EQ(firstRunNumeric(model, h, lv, d, xd, q), Status::Ok);
      EXPECT_LE((q - (d.rho + d.P * xd)).norm(), 1e-10);
    }
  }
}

TEST(TwoRun, Check12CompositionConsistency) {
  std::mt19937 rng(32);
  for (int trial = 0; trial < 20; ++trial) {
    const Uvms u = randomUvms(rng);
    const HierarchyModel h(uvmsSpec(trial % 2 == 0));
    const TwoRunModel model(h, "tool");
    TwoRunData d(model, h);
    ASSERT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
    HierarchyData lv(h);
    fillLevels(h, lv, u, rng, false);
    ASSERT_EQ(twoRun(model, h, lv, d), Status::Ok);
    const Vector v = d.ydot.tail(6);
    EXPECT_LE((u.J * d.qdot + u.S * v - d.xdot).norm(), 1e-12);
    EXPECT_LE((d.ydot.head(7) - d.qdot).norm(), 1e-15);
    // The tool level reads xdot = xdot_ref in the second run (fully active, nothing above blocks it).
    EXPECT_LE((u.Jt * d.ydot - d.xdot).norm(), 1e-12);
  }
}

// The equality is exact only where no regularisation acts (sigma^2 >= eta in every level of both
// solves); otherwise the difference is the regularisation, not an error. So: eta = 1e-6 (which only
// regularises numerically null directions) on every draw, and the default eta = 1e-2 on the draws
// where regularisation is inactive (both solves unchanged when eta goes to 1e-6).
struct Solved {
  Vector oneRun, twoRun;
  HierarchyData levels;
};

Solved solveBoth(const Uvms& u, bool vmm, double eta, std::mt19937 rng) {
  const HierarchyModel h(uvmsSpec(vmm, eta));
  const TwoRunModel model(h, "tool");
  TwoRunData d(model, h);
  EXPECT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
  HierarchyData lv(h);
  fillLevels(h, lv, u, rng, true);
  EXPECT_EQ(twoRun(model, h, lv, d), Status::Ok);
  EXPECT_EQ(solve(h, lv), Status::Ok);
  return {lv.ydot, d.ydot, lv};
}

class Check13 : public ::testing::TestWithParam<double> {};

TEST_P(Check13, TwoRunEqualsOneRunWithBinaryActivations) {
  const double eta = GetParam();
  std::mt19937 rng(33);
  int accepted = 0;
  for (int trial = 0; accepted < 30 && trial < 1000; ++trial) {
    const Uvms u = randomUvms(rng);
    const std::mt19937 levelRng(static_cast<unsigned>(1000 + trial));
    bool use = true;
    if (eta > 1e-6) {
      for (bool vmm : {true, false}) {
        const Solved a = solveBoth(u, vmm, eta, levelRng), b = solveBoth(u, vmm, 1e-6, levelRng);
        use = use && (a.oneRun - b.oneRun).norm() < 1e-12 && (a.twoRun - b.twoRun).norm() < 1e-12;
      }
    }
    if (!use) continue;
    ++accepted;
    for (bool vmm : {true, false}) {
      const Solved s = solveBoth(u, vmm, eta, levelRng);
      if (vmm) {
        EXPECT_LE((s.twoRun - s.oneRun).norm(), 1e-9) << "trial " << trial;
      } else {
        // Residual redundancy: only the task errors agree.
        for (std::size_t k = 0; k < s.levels.level.size(); ++k) {
          const auto& l = s.levels.level[k];
          const Vector e2 = (l.a.array() * (l.J * s.twoRun - l.xref).array()).matrix();
          const Vector e1 = (l.a.array() * (l.J * s.oneRun - l.xref).array()).matrix();
          EXPECT_LE((e2 - e1).norm(), 1e-9) << "trial " << trial << " level " << k;
        }
        EXPECT_GT((s.twoRun - s.oneRun).norm(), 1e-6);  // ... and ydot really differs
      }
    }
  }
  EXPECT_EQ(accepted, 30);
}

INSTANTIATE_TEST_SUITE_P(Eta, Check13, ::testing::Values(1e-2, 1e-6));

TEST(TwoRun, ToolLevelProjectorQs) {
  std::mt19937 rng(34);
  const Uvms u = randomUvms(rng);
  const HierarchyModel h(uvmsSpec(true));
  const TwoRunModel model(h, "tool");
  TwoRunData d(model, h);
  ASSERT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
  HierarchyData lv(h);
  fillLevels(h, lv, u, rng, false);
  lv.level[0].a << 1.0, 0.6;
  lv.level[1].a << 0.8, 1.0;
  ASSERT_EQ(twoRun(model, h, lv, d), Status::Ok);
  // Recompute the second-run projector before the tool level with the plain formulas.
  const Matrix MP = d.M + d.Nq * d.P;
  Matrix Q = Matrix::Identity(6, 6);
  Vector x = Vector::Zero(6);
  for (int k = 0; k < 2; ++k) {
    const auto& l = lv.level[static_cast<std::size_t>(k)];
    const Vector r = l.xref - l.J * d.Nq * d.rho;
    const LevelResult res = levelReference(l.J * MP, l.a, Q, x, r, {}, h.w());
    Q = res.Q;
    x = res.rho;
  }
  EXPECT_LE((d.Qs - Q).norm(), 1e-12);
  EXPECT_GT((d.Qs - Matrix::Identity(6, 6)).norm(), 1e-6);  // the safety levels really restricted xdot
  // No tool level named: Qs stays I.
  const TwoRunModel noTool(h);
  TwoRunData d2(noTool, h);
  d2.M = d.M;
  d2.Nq = d.Nq;
  ASSERT_EQ(twoRun(noTool, h, lv, d2), Status::Ok);
  EXPECT_TRUE(d2.Qs.isIdentity(0.0));
  EXPECT_LE((d2.ydot - d.ydot).norm(), 1e-15);
}

TEST(TwoRun, AllocationFree) {
  std::mt19937 rng(35);
  const Uvms u = randomUvms(rng);
  const HierarchyModel h(uvmsSpec(true));
  const TwoRunModel model(h, "tool");
  TwoRunData d(model, h);
  HierarchyData lv(h);
  fillLevels(h, lv, u, rng, false);
  Vector xd = Vector::Ones(6), q(7);
  uvms::testing::AllocationCounter c;
  EXPECT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
  EXPECT_EQ(twoRun(model, h, lv, d), Status::Ok);
  EXPECT_EQ(firstRunNumeric(model, h, lv, d, xd, q), Status::Ok);
  EXPECT_EQ(compose(model, d, xd), Status::Ok);
  EXPECT_EQ(c.count(), 0u);
}

TEST(TwoRun, ErrorsGiveZeroOutput) {
  std::mt19937 rng(36);
  const Uvms u = randomUvms(rng);
  const HierarchyModel h(uvmsSpec(true));
  const TwoRunModel model(h, "tool");
  TwoRunData d(model, h);
  HierarchyData lv(h);
  fillLevels(h, lv, u, rng, false);
  ASSERT_EQ(changeOfVariables(u.J, u.S, d.M, d.Nq), Status::Ok);
  ASSERT_EQ(twoRun(model, h, lv, d), Status::Ok);
  lv.level[2].xref(0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(twoRun(model, h, lv, d), Status::NonFiniteInput);
  EXPECT_TRUE(d.ydot.isZero(0.0));
  EXPECT_TRUE(d.qdot.isZero(0.0));
  EXPECT_TRUE(d.xdot.isZero(0.0));
  EXPECT_EQ(changeOfVariables(u.J, Matrix6::Zero(), d.M, d.Nq), Status::InvalidArgument);
  EXPECT_TRUE(d.M.isZero(0.0));
  Matrix Jbad = u.J;
  Jbad(0, 0) = std::numeric_limits<double>::infinity();
  EXPECT_EQ(changeOfVariables(Jbad, u.S, d.M, d.Nq), Status::NonFiniteInput);
  EXPECT_THROW(TwoRunModel(h, "nope"), std::invalid_argument);
}
