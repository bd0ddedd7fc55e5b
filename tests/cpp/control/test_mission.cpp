// Closed-loop kinematic missions through the Controller with the model's integrate() (algorithm.md 4,
// 5.11, 6; checks 8, 14, 15 of section 10).
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cstdio>
#include <fstream>

#include "support/temp_path.hpp"
#include "uvms/control/controller.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::testing {
namespace {

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

struct RunResult {
  double pos_err = 0, ori_err = 0, max_tilt_after_2s = 0, min_joint_margin = 1e9;
  double max_step = 0, max_step_window = 0, max_step_outside = 0;
  double switch_time = -1, max_grasp_residual = 0, max_closed_chain = 0;
  bool ok = true;
};

RunResult run(control::Controller& c, const Isometry& goal, double dt, double duration) {
  RunResult r;
  c.reset();
  c.setGoal(goal);
  UvmsState s = c.startState();
  const UvmsModel& m = c.model();
  const Vector qmin = m.qMin(), qmax = m.qMax();
  Vector prev = Vector::Zero(c.dof());
  const int steps = static_cast<int>(duration / dt + 0.5);
  for (int k = 0; k <= steps; ++k) {
    const double t = k * dt;
    if (!ok(c.update(t, s))) {
      r.ok = false;
      return r;
    }
    const Vector& yd = c.ydot();
    if (r.switch_time < 0 && c.numActions() > 1 && c.currentAction() == 1) r.switch_time = t;
    if (k > 0) {
      const double step = (yd - prev).norm();
      r.max_step = std::max(r.max_step, step);
      const bool window = r.switch_time >= 0 && t <= r.switch_time + c.transitionTime() + dt;
      if (window)
        r.max_step_window = std::max(r.max_step_window, step);
      else if (t > c.transitionTime() + dt)  // away from the start-up ramp and the switch
        r.max_step_outside = std::max(r.max_step_outside, step);
    }
    prev = yd;
    const Matrix3 R = s.wTv.linear();
    const double tilt = std::atan2(Vector3::UnitZ().cross(R.col(2)).norm(), R(2, 2));
    if (t > 2.0) r.max_tilt_after_2s = std::max(r.max_tilt_after_2s, tilt);
    for (int i = 0; i < m.nq(); ++i)
      r.min_joint_margin = std::min(r.min_joint_margin, std::min(s.q(i) - qmin(i), qmax(i) - s.q(i)));
    if (m.numArms() == 2) {
      const UvmsData& d = c.data();
      const Vector6 res = d.arm[0].J * yd.segment(m.arm(0).column, m.arm(0).joints) -
                          d.arm[1].J * yd.segment(m.arm(1).column, m.arm(1).joints);
      r.max_grasp_residual = std::max(r.max_grasp_residual, res.norm());
      const Vector6 cc = closedChainError(d);
      r.max_closed_chain = std::max({r.max_closed_chain, cc.head<3>().norm(), cc.tail<3>().norm()});
    }
    integrate(m, s, yd, dt);
  }
  const auto& o = c.taskOutput(c.objectTaskIndex());
  r.pos_err = o.error.head<3>().norm();
  r.ori_err = o.error.tail<3>().norm();
  return r;
}

void print(const char* what, const RunResult& r) {
  std::printf(
      "%s: pos %.2e m, ori %.2e rad, tilt(>2s) %.4f, joint margin %.4f, max step %.4f (window %.4f, "
      "outside %.4f), switch %.2f s, grasp %.2e, chain %.2e\n",
      what, r.pos_err, r.ori_err, r.max_tilt_after_2s, r.min_joint_margin, r.max_step, r.max_step_window,
      r.max_step_outside, r.switch_time, r.max_grasp_residual, r.max_closed_chain);
}

TEST(Mission, SingleVehicleReachesGoalAndVelocityStepHalvesWithDt) {
  control::Controller c(cfg("mission_single.yaml"));
  const RunResult r = run(c, c.defaultGoal(), 0.01, 120.0);
  print("single dt=0.01", r);
  ASSERT_TRUE(r.ok);
  EXPECT_LE(r.pos_err, 0.01);
  EXPECT_LE(r.ori_err, 0.01);
  EXPECT_GT(r.min_joint_margin, 0.0);
  EXPECT_LE(r.max_tilt_after_2s, 0.2);
  EXPECT_GT(r.switch_time, 0.0) << "TRANSPORT -> POSITIONING must happen";
  const RunResult h = run(c, c.defaultGoal(), 0.005, 120.0);
  print("single dt=0.005", h);
  ASSERT_TRUE(h.ok);
  const double ratio = h.max_step / r.max_step;
  EXPECT_NEAR(ratio, 0.5, 0.1) << "per-step velocity change must halve with dt (switching window included)";
  EXPECT_NEAR(h.max_step_window / r.max_step_window, 0.5, 0.1);
}

TEST(Mission, SingleVehicleOtherGoal) {
  control::Controller c(cfg("mission_single.yaml"));
  const Isometry goal = makeTransform(Vector3(-4.0, 6.0, 3.0), Vector3(0.0, 0.0, 1.0));
  const RunResult r = run(c, goal, 0.01, 150.0);
  print("single goal (-4,6,3) yaw 1", r);
  ASSERT_TRUE(r.ok);
  EXPECT_LE(r.pos_err, 0.01);
  EXPECT_LE(r.ori_err, 0.01);
  EXPECT_GT(r.min_joint_margin, 0.0);
  EXPECT_LE(r.max_tilt_after_2s, 0.2);
}

TEST(Mission, TransitionFalseBaselineJumps) {
  // Check 8 of section 10: an instantaneous switch makes the velocity jump, the smooth one does not.
  control::Controller c(cfg("mission_single.yaml"));
  c.setGoal(c.defaultGoal());
  UvmsState s = c.startState();
  const double dt = 0.01;
  Vector prev;
  double jump = 0.0;
  bool switched = false;
  for (int k = 0; k < 4000 && !switched; ++k) {
    const double t = k * dt;
    ASSERT_TRUE(ok(c.prepare(t, s)));
    if (c.currentAction() == 1) {  // the rule fired: redo it instantaneously
      ASSERT_TRUE(ok(c.setAction(1, t, false)));
      ASSERT_TRUE(ok(c.prepare(t, s)));
      switched = true;
    }
    ASSERT_TRUE(ok(c.solve()));
    if (k > 0) jump = (c.ydot() - prev).norm();
    prev = c.ydot();
    integrate(c.model(), s, c.ydot(), dt);
  }
  ASSERT_TRUE(switched);
  EXPECT_GT(jump, 0.05) << "an instantaneous switch must show a jump";
}

TEST(Mission, DualArmReachesGoalWithClosedChain) {
  control::Controller c(cfg("mission_dual.yaml"));
  const RunResult r = run(c, c.defaultGoal(), 0.01, 120.0);
  print("dual dt=0.01", r);
  ASSERT_TRUE(r.ok);
  EXPECT_LE(r.pos_err, 0.01);
  EXPECT_LE(r.ori_err, 0.01);
  EXPECT_GT(r.min_joint_margin, 0.0);
  EXPECT_LE(r.max_tilt_after_2s, 0.2);
  EXPECT_LE(r.max_grasp_residual, 1e-6);
  EXPECT_LE(r.max_closed_chain, 1e-3);
}

TEST(Mission, DualArmDriftCorrectionReducesClosedChainError) {
  // The optional drift fix of section 6 (-k_c (x_a - x_b) on the rigid-grasp level) removes the integration
  // drift of the closed chain that the paper formulation (k_c = 0) accumulates.
  YAML::Node root = YAML::LoadFile(cfg("mission_dual.yaml"));
  root["vehicle"] = cfg(root["vehicle"].as<std::string>());
  root["tasks"][0]["drift_gain"] = 1.0;
  const std::string file = uvms::testing::tempPath("uvms_dual_drift.yaml");
  {
    std::ofstream f(file);
    f << YAML::Dump(root);
  }
  control::Controller with(file), without(cfg("mission_dual.yaml"));
  const RunResult a = run(with, with.defaultGoal(), 0.01, 60.0);
  const RunResult b = run(without, without.defaultGoal(), 0.01, 60.0);
  print("dual k_c=1", a);
  ASSERT_TRUE(a.ok && b.ok);
  EXPECT_LT(a.max_closed_chain, 0.5 * b.max_closed_chain);
  EXPECT_LE(a.max_closed_chain, 1e-3);
}

}  // namespace
}  // namespace uvms::testing
