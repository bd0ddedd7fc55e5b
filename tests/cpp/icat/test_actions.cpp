// Actions and smooth transitions (algorithm.md 3.5), check 8 on a synthetic time-varying problem.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "support/alloc_counter.hpp"
#include "uvms/icat/actions.hpp"
#include "uvms/icat/bells.hpp"
#include "uvms/icat/hierarchy.hpp"

using namespace uvms;
using namespace uvms::icat;

namespace {

HierarchyModel makeModel() {
  HierarchySpec s;
  s.dof = 6;
  s.levels = {{"safety", 1, {}}, {"transport", 3, {}}, {"positioning", 3, {}}, {"vmm", 2, {}}};
  return HierarchyModel(s);
}

ActionModel makeActions(const HierarchyModel& h) {
  return ActionModel(
      h, {{"TRANSPORT", {"safety", "transport", "vmm"}}, {"POSITIONING", {"safety", "positioning"}}}, 1.0);
}

// Smooth time-varying level inputs (Jacobians and references vary with t).
void fill(HierarchyData& d, double t) {
  for (std::size_t k = 0; k < d.level.size(); ++k) {
    auto& l = d.level[k];
    for (Eigen::Index i = 0; i < l.J.rows(); ++i) {
      for (Eigen::Index j = 0; j < l.J.cols(); ++j)
        l.J(i, j) =
            std::sin(1.0 + 0.7 * static_cast<double>(k) + 1.3 * i + 0.9 * j + 2.0 * t) + (i == j ? 1.0 : 0.0);
      l.xref(i) = std::cos(2.0 * t + static_cast<double>(i + k));
      l.a(i) = 1.0;
    }
  }
  d.level[0].a(0) = 0.5 + 0.4 * std::sin(0.6 * t);  // a partially active inequality task
}

struct SimRun {
  double maxWindow = 0.0;   // max per-step change of ydot inside the switching window(s)
  double maxAway = 0.0;     // ... outside
  double maxStartup = 0.0;  // ... during the start-up ramp-in from the empty action
  double firstStep = 0.0;   // |ydot(dt) - ydot(0)| (start-up)
  Vector y0;
};

// Switch to TRANSPORT at t = 0 (ramp-in from empty), to POSITIONING at ts1, optionally back to
// TRANSPORT at ts2 (during the running transition).
SimRun simulate(double dt, bool transition, double ts1, double ts2 = -1.0) {
  const HierarchyModel h = makeModel();
  const ActionModel am = makeActions(h);
  ActionState as(am);
  HierarchyData d(h);
  EXPECT_EQ(as.setAction(am, am.actionIndex("TRANSPORT"), 0.0, transition), Status::Ok);
  SimRun r;
  Vector prev;
  bool s1 = false, s2 = false;
  const double T = 5.0;
  const int n = static_cast<int>(std::lround(T / dt));
  const double windowEnd = (ts2 > 0 ? ts2 : ts1) + am.transitionTime() + dt;
  for (int k = 0; k <= n; ++k) {
    const double t = k * dt;
    if (!s1 && t >= ts1 - 1e-12) {
      EXPECT_EQ(as.setAction(am, am.actionIndex("POSITIONING"), t, transition), Status::Ok);
      s1 = true;
    }
    if (ts2 > 0 && !s2 && t >= ts2 - 1e-12) {
      EXPECT_EQ(as.setAction(am, am.actionIndex("TRANSPORT"), t, transition), Status::Ok);
      s2 = true;
    }
    fill(d, t);
    EXPECT_EQ(as.evaluate(am, t, d.transition), Status::Ok);
    EXPECT_EQ(solve(h, d), Status::Ok);
    if (k == 0) r.y0 = d.ydot;
    if (k > 0) {
      const double step = (d.ydot - prev).norm();
      if (k == 1) r.firstStep = step;
      double& bucket = t <= am.transitionTime() + dt         ? r.maxStartup
                       : (t > ts1 - 1e-12 && t <= windowEnd) ? r.maxWindow
                                                             : r.maxAway;
      bucket = std::max(bucket, step);
    }
    prev = d.ydot;
  }
  return r;
}

}  // namespace

TEST(Actions, ModelValidation) {
  const HierarchyModel h = makeModel();
  EXPECT_THROW(ActionModel(h, {{"A", {"nope"}}}), std::invalid_argument);
  EXPECT_THROW(ActionModel(h, {{"A", {"safety"}}, {"A", {"vmm"}}}), std::invalid_argument);
  EXPECT_THROW(ActionModel(h, {{"A", {"safety", "safety"}}}), std::invalid_argument);
  EXPECT_THROW(ActionModel(h, {{"A", {"safety"}}}, 0.0), std::invalid_argument);
  const ActionModel am = makeActions(h);
  EXPECT_EQ(am.actionIndex("POSITIONING"), 1);
  EXPECT_EQ(am.actionIndex("X"), -1);
  EXPECT_TRUE(am.contains(0, 3));
  EXPECT_FALSE(am.contains(1, 3));
}

TEST(Actions, TransitionRuleAndRampFromCurrentValue) {
  const HierarchyModel h = makeModel();
  const ActionModel am = makeActions(h);
  ActionState as(am);
  Vector a(4);
  ASSERT_EQ(as.evaluate(am, 0.0, a), Status::Ok);
  EXPECT_TRUE(a.isZero(0.0));  // empty action at start-up
  ASSERT_EQ(as.setAction(am, 0, 0.0), Status::Ok);
  ASSERT_EQ(as.evaluate(am, 0.0, a), Status::Ok);
  EXPECT_TRUE(a.isZero(0.0));  // ramp-in starts from zero
  ASSERT_EQ(as.evaluate(am, 0.5, a), Status::Ok);
  EXPECT_NEAR(a(0), 0.5, 1e-15);
  ASSERT_EQ(as.evaluate(am, 2.0, a), Status::Ok);
  EXPECT_EQ(a, (Vector(4) << 1, 1, 0, 1).finished());
  // Switch at t = 2: common level stays 1, new ramps up, old ramps down.
  ASSERT_EQ(as.setAction(am, 1, 2.0), Status::Ok);
  ASSERT_EQ(as.evaluate(am, 2.25, a), Status::Ok);
  EXPECT_DOUBLE_EQ(a(0), 1.0);
  EXPECT_NEAR(a(1), decBell(0.25, 0, 1), 1e-15);
  EXPECT_NEAR(a(2), incBell(0.25, 0, 1), 1e-15);
  EXPECT_NEAR(a(3), decBell(0.25, 0, 1), 1e-15);
  EXPECT_TRUE(as.inTransition(am, 2.25));
  // Switch back at 2.25 during the running transition: no jump, ramps from the current value.
  const Vector before = a;
  ASSERT_EQ(as.setAction(am, 0, 2.25), Status::Ok);
  ASSERT_EQ(as.evaluate(am, 2.25, a), Status::Ok);
  EXPECT_LE((a - before).cwiseAbs().maxCoeff(), 1e-15);
  ASSERT_EQ(as.evaluate(am, 2.75, a), Status::Ok);
  EXPECT_NEAR(a(1), before(1) + (1.0 - before(1)) * 0.5, 1e-15);
  ASSERT_EQ(as.evaluate(am, 3.25, a), Status::Ok);
  EXPECT_EQ(a, (Vector(4) << 1, 1, 0, 1).finished());
  EXPECT_FALSE(as.inTransition(am, 3.25));
  // transition = false is instantaneous.
  ASSERT_EQ(as.setAction(am, 1, 4.0, false), Status::Ok);
  ASSERT_EQ(as.evaluate(am, 4.0, a), Status::Ok);
  EXPECT_EQ(a, (Vector(4) << 1, 0, 1, 0).finished());
  // Errors.
  EXPECT_EQ(as.setAction(am, 7, 5.0), Status::UnknownName);
  EXPECT_EQ(as.setAction(am, 0, std::numeric_limits<double>::quiet_NaN()), Status::NonFiniteInput);
  EXPECT_EQ(as.current(), 1);
  EXPECT_EQ(as.evaluate(am, std::numeric_limits<double>::infinity(), a), Status::NonFiniteInput);
  EXPECT_TRUE(a.isZero(0.0));
  Vector wrong(3);
  EXPECT_EQ(as.evaluate(am, 1.0, wrong), Status::SizeMismatch);
}

TEST(Actions, EvaluateAndSwitchAllocateNothing) {
  const HierarchyModel h = makeModel();
  const ActionModel am = makeActions(h);
  ActionState as(am);
  HierarchyData d(h);
  fill(d, 0.3);
  uvms::testing::AllocationCounter c;
  EXPECT_EQ(as.setAction(am, 0, 0.0), Status::Ok);
  EXPECT_EQ(as.evaluate(am, 0.3, d.transition), Status::Ok);
  EXPECT_EQ(solve(h, d), Status::Ok);
  EXPECT_EQ(as.setAction(am, 1, 0.4), Status::Ok);
  EXPECT_EQ(as.setAction(am, 0, 0.5, false), Status::Ok);
  EXPECT_EQ(as.evaluate(am, 0.6, d.transition), Status::Ok);
  EXPECT_EQ(c.count(), 0u);
}

TEST(Actions, Check8TransitionContinuityHalvesWithDt) {
  const double ts = 2.0;
  const SimRun a = simulate(0.01, true, ts), b = simulate(0.005, true, ts);
  EXPECT_TRUE(a.y0.isZero(0.0));  // ramp-in from the empty action: no step at t = 0
  EXPECT_LE(a.maxWindow, 2.0 * a.maxAway) << a.maxWindow << " vs " << a.maxAway;
  EXPECT_NEAR(b.maxWindow / a.maxWindow, 0.5, 0.1);
  EXPECT_NEAR(b.maxAway / a.maxAway, 0.5, 0.1);
  EXPECT_NEAR(b.maxStartup / a.maxStartup, 0.5, 0.1);
}

TEST(Actions, Check8SwitchDuringRunningTransitionHalvesWithDt) {
  const SimRun a = simulate(0.01, true, 2.0, 2.4), b = simulate(0.005, true, 2.0, 2.4);
  EXPECT_LE(a.maxWindow, 2.0 * a.maxAway) << a.maxWindow << " vs " << a.maxAway;
  EXPECT_NEAR(b.maxWindow / a.maxWindow, 0.5, 0.1);
}

TEST(Actions, Check8BaselineWithoutTransitionJumps) {
  const SimRun a = simulate(0.01, false, 2.0), b = simulate(0.005, false, 2.0);
  EXPECT_GT(a.maxWindow, 10.0 * a.maxAway);
  EXPECT_GT(b.maxWindow / a.maxWindow, 0.8);  // a jump does not shrink with dt
  EXPECT_GT(a.firstStep, 0.0);
  EXPECT_GT(a.y0.norm(), 0.1);  // steps from 0 at start-up
}
