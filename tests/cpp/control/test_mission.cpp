// Closed-loop kinematic missions through the Controller (integration with the model's integrate()).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <Eigen/SVD>

#include "uvms/control/controller.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::testing {
namespace {

std::string cfg(const std::string& f) { return std::string(UVMS_SOURCE_DIR) + "/config/" + f; }

struct RunResult {
  double pos_err = 0, ori_err = 0, max_tilt_after_2s = 0, min_joint_margin = 1e9, max_step = 0;
  double switch_time = -1, max_grasp_residual = 0, max_closed_chain = 0;
  bool ok = true;
};

RunResult run(control::Controller& c, const Isometry& goal, double dt, double duration, bool verbose = false) {
  RunResult r;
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
    if (k > 0 && (yd - prev).norm() > r.max_step) {
      r.max_step = (yd - prev).norm();
      if (verbose) {
        std::printf("max step %.4f at t=%.2f\n", r.max_step, t);
        Eigen::IOFormat f(4, 0, " ", " ", "", "", "[", "]");
        std::cout << "  prev " << prev.transpose().format(f) << "\n  now  " << yd.transpose().format(f) << "\n";
        for (int i = 0; i < c.numTasks(); ++i) {
          const auto& o = c.taskOutput(i);
          Eigen::JacobiSVD<Matrix> svd(o.J);
          std::cout << "  " << c.task(i).name() << " ref " << o.reference.transpose().format(f) << " sv " << svd.singularValues().transpose().format(f) << "\n";
        }

        for (int i = 0; i < c.numTasks(); ++i)
          std::printf("   %s a=[%s] aT=%.3f\n", c.task(i).name().c_str(),
                      [&] { static char b[256]; int n = 0; for (int j = 0; j < c.taskOutput(i).activation.size(); ++j) n += std::snprintf(b + n, 256 - n, "%.3f ", c.taskOutput(i).activation(j)); return b; }(),
                      c.levelTransition()(c.taskLevel(i)));
      }
    }
    prev = yd;
    if (r.switch_time < 0 && c.currentAction() == 1) r.switch_time = t;
    const Matrix3 R = s.wTv.linear();
    const double tilt = std::atan2(Vector3::UnitZ().cross(R.col(2)).norm(), R(2, 2));
    if (t > 2.0) r.max_tilt_after_2s = std::max(r.max_tilt_after_2s, tilt);
    for (int i = 0; i < m.nq(); ++i)
      r.min_joint_margin = std::min(r.min_joint_margin, std::min(s.q(i) - qmin(i), qmax(i) - s.q(i)));
    if (m.numArms() == 2) {
      const UvmsData& d = c.data();
      const Vector6 res =
          d.arm[0].J * yd.segment(0, m.arm(0).joints) - d.arm[1].J * yd.segment(m.arm(1).column, m.arm(1).joints);
      r.max_grasp_residual = std::max(r.max_grasp_residual, res.norm());
      r.max_closed_chain = std::max(r.max_closed_chain, closedChainError(d).norm());
    }
    if (verbose && k % 500 == 0) {
      const auto& o = c.taskOutput(c.objectTaskIndex());
      std::printf("t=%6.2f act=%d ep=%.4f eo=%.4f tilt=%.3f |yd|=%.3f\n", t, c.currentAction(),
                  o.error.head<3>().norm(), o.error.tail<3>().norm(), tilt, yd.norm());
    }
    integrate(m, s, yd, dt);
  }
  const UvmsData& d = c.data();
  (void)d;
  const auto& o = c.taskOutput(c.objectTaskIndex());
  r.pos_err = o.error.head<3>().norm();
  r.ori_err = o.error.tail<3>().norm();
  return r;
}

TEST(Mission, SingleVehicleReachesGoal) {
  control::Controller c(cfg("mission_single.yaml"));
  const double dt = std::getenv("DT") ? std::atof(std::getenv("DT")) : 0.01;
  const RunResult r = run(c, c.defaultGoal(), dt, 120.0, true);
  ASSERT_TRUE(r.ok);
  std::printf("pos %.5f ori %.5f tilt %.4f margin %.4f step %.5f switch %.2f\n", r.pos_err, r.ori_err,
              r.max_tilt_after_2s, r.min_joint_margin, r.max_step, r.switch_time);
  EXPECT_LE(r.pos_err, 0.01);
  EXPECT_LE(r.ori_err, 0.01);
  EXPECT_GT(r.min_joint_margin, 0.0);
  EXPECT_LE(r.max_tilt_after_2s, 0.2);
  EXPECT_GT(r.switch_time, 0.0);
}

TEST(Mission, DualArmReachesGoalWithClosedChain) {
  control::Controller c(cfg("mission_dual.yaml"));
  const RunResult r = run(c, c.defaultGoal(), 0.01, 120.0, true);
  ASSERT_TRUE(r.ok);
  std::printf("pos %.5f ori %.5f tilt %.4f margin %.4f step %.5f grasp %.3g chain %.3g\n", r.pos_err, r.ori_err,
              r.max_tilt_after_2s, r.min_joint_margin, r.max_step, r.max_grasp_residual, r.max_closed_chain);
  EXPECT_LE(r.pos_err, 0.01);
  EXPECT_LE(r.ori_err, 0.01);
  EXPECT_GT(r.min_joint_margin, 0.0);
  EXPECT_LE(r.max_grasp_residual, 1e-6);
  EXPECT_LE(r.max_closed_chain, 1e-3);
}

}  // namespace
}  // namespace uvms::testing
