// The Constrained law's re-tune (algorithm.md 8.3 R-b) on a synthetic, physically shaped 13-DOF UVMS
// (random 6x7 arm Jacobian J, S = R6(R) Phi(r), levels JL (2 joint rows) > HA (2 vehicle rate rows)
// > tool (6) > VMM (6) > damping, as tests/cpp/icat/test_two_run.cpp): the consistency rule.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>

#include "support/alloc_counter.hpp"
#include "uvms/coop/retune.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/icat/two_run.hpp"

using namespace uvms;
using namespace uvms::icat;
using uvms::coop::constrainedRetune;
using uvms::coop::constrainedRetuneSpec;

namespace {

Matrix3 skew(const Vector3& v) {
  Matrix3 S;
  S << 0, -v(2), v(1), v(2), 0, -v(0), -v(1), v(0), 0;
  return S;
}

struct Uvms13 {
  Matrix J;  // 6 x 7
  Matrix6 S;
  Matrix Jt;  // 6 x 13
};

Uvms13 randomUvms(std::mt19937& rng) {
  std::normal_distribution<double> n01;
  Uvms13 u;
  u.J.resize(6, 7);
  for (Eigen::Index i = 0; i < u.J.size(); ++i) u.J.data()[i] = n01(rng);
  const Eigen::Quaterniond q(n01(rng), n01(rng), n01(rng), n01(rng));
  const Vector3 r(n01(rng), n01(rng), n01(rng));
  Matrix6 R6 = Matrix6::Zero(), Phi = Matrix6::Identity();
  R6.topLeftCorner<3, 3>() = q.normalized().toRotationMatrix();
  R6.bottomRightCorner<3, 3>() = R6.topLeftCorner<3, 3>();
  Phi.topRightCorner<3, 3>() = -skew(r);
  u.S = R6 * Phi;
  u.Jt.resize(6, 13);
  u.Jt << u.J, u.S;
  return u;
}

HierarchySpec spec() {
  HierarchySpec s;
  s.dof = 13;
  s.levels = {{"jl", 2, {}}, {"ha", 2, {}}, {"tool", 6, {}}, {"vmm", 6, {}}};
  return s;
}

// Safety rows (levels 0, 1) partially active, references that the tool motion works against.
void fill(HierarchyData& d, const Uvms13& u, std::mt19937& rng) {
  std::normal_distribution<double> n01;
  std::uniform_real_distribution<double> act(0.5, 0.95);
  d.level[0].J.setZero();
  d.level[0].J(0, 1) = 1.0;
  d.level[0].J(1, 4) = 1.0;
  d.level[1].J.setZero();
  d.level[1].J(0, 10) = 1.0;
  d.level[1].J(1, 11) = 1.0;
  d.level[2].J = u.Jt;
  d.level[3].J.setZero();
  d.level[3].J.rightCols(6).setIdentity();
  for (int k = 0; k < 4; ++k)
    for (Eigen::Index i = 0; i < d.level[static_cast<std::size_t>(k)].xref.size(); ++i) {
      d.level[static_cast<std::size_t>(k)].xref(i) = k == 3 ? 0.0 : 0.3 * n01(rng);
      d.level[static_cast<std::size_t>(k)].a(i) = k < 2 ? act(rng) : 1.0;
    }
}

// Largest -sign(xref) J_row ydot / |xref| over the safety rows (levels 0 and 1).
double violation(const HierarchyData& d, const Vector& ydot) {
  double w = 0.0;
  for (int k = 0; k < 2; ++k) {
    const LevelInput& l = d.level[static_cast<std::size_t>(k)];
    for (Eigen::Index i = 0; i < l.xref.size(); ++i)
      w = std::max(w, -(l.xref(i) > 0 ? 1.0 : -1.0) * l.J.row(i).dot(ydot) / std::abs(l.xref(i)));
  }
  return w;
}

}  // namespace

TEST(ConstrainedRetune, MeetsTheConstraint) {
  // For xdot_c = the agent's own one-run proposal J_t ydot_1 and for a perturbed one, the re-tune meets
  // J_t ydot = xdot_c (the cooperation level is full row rank: no regularisation acts). Diagnostics:
  // how far the safety rows move from the one-run solve's, and the relative velocity against the
  // safety references of the one-run solve, the re-tune and the first-run composition (hybrid).
  std::mt19937 rng(7);
  const HierarchyModel h(spec());
  const HierarchyModel hr(constrainedRetuneSpec(h, 2));
  ASSERT_EQ(hr.numLevels(), 5);
  ASSERT_EQ(hr.rows(0), 6);
  HierarchyData lv(h), rt(hr);
  const TwoRunModel tm(h, "tool");
  TwoRunData td(tm, h);
  double worstConstraint = 0.0, worstRowDiff = 0.0, worstOne = 0.0, worstC = 0.0, worstHybrid = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Uvms13 u = randomUvms(rng);
    fill(lv, u, rng);
    ASSERT_EQ(solve(h, lv), Status::Ok);
    const Vector y1 = lv.ydot;
    const Vector6 xc = u.Jt * y1;
    ASSERT_EQ(constrainedRetune(hr, rt, lv, u.Jt, xc), Status::Ok);
    const Vector yc = rt.ydot;
    ASSERT_EQ(changeOfVariables(u.J, u.S, td.M, td.Nq), Status::Ok);
    ASSERT_EQ(firstRun(tm, h, lv, td), Status::Ok);
    const Vector yh = td.M * xc + td.Nq * (td.rho + td.P * xc);
    worstConstraint = std::max(worstConstraint, (u.Jt * yc - xc).norm());
    Vector6 xp = xc;
    xp(trial % 6) += 0.1;
    ASSERT_EQ(constrainedRetune(hr, rt, lv, u.Jt, xp), Status::Ok);
    worstConstraint = std::max(worstConstraint, (u.Jt * rt.ydot - xp).norm());
    for (int k = 0; k < 2; ++k)
      worstRowDiff = std::max(worstRowDiff, (lv.level[static_cast<std::size_t>(k)].J * (yc - y1)).norm());
    worstOne = std::max(worstOne, violation(lv, y1));
    worstC = std::max(worstC, violation(lv, yc));
    worstHybrid = std::max(worstHybrid, violation(lv, yh));
  }
  std::printf(
      "constraint %.3g, safety rows constrained - one-run %.3g; relative violation: one-run %.3g, "
      "constrained %.3g, hybrid %.3g\n",
      worstConstraint, worstRowDiff, worstOne, worstC, worstHybrid);
  EXPECT_LE(worstConstraint, 1e-9);
}

TEST(ConstrainedRetune, AllocationFreeAndSafeOnBadInput) {
  std::mt19937 rng(3);
  const HierarchyModel h(spec());
  const HierarchyModel hr(constrainedRetuneSpec(h, 2));
  HierarchyData lv(h), rt(hr);
  const Uvms13 u = randomUvms(rng);
  fill(lv, u, rng);
  ASSERT_EQ(solve(h, lv), Status::Ok);
  const Vector6 xc = u.Jt * lv.ydot;
  {
    uvms::testing::AllocationCounter counter;
    for (int i = 0; i < 20; ++i) ASSERT_EQ(constrainedRetune(hr, rt, lv, u.Jt, xc), Status::Ok);
    EXPECT_EQ(counter.count(), 0u);
  }
  Vector6 bad = xc;
  bad(2) = std::nan("");
  EXPECT_EQ(constrainedRetune(hr, rt, lv, u.Jt, bad), Status::NonFiniteInput);
  EXPECT_EQ(rt.ydot.norm(), 0.0);
  HierarchyData wrong(h);
  EXPECT_EQ(constrainedRetune(hr, wrong, lv, u.Jt, xc), Status::SizeMismatch);
  EXPECT_THROW(constrainedRetuneSpec(h, 7), std::invalid_argument);
}
