// MissionRunner over the shipped single-vehicle mission (issue 3 acceptance, algorithm.md checks 8, 9):
// goal reached within 1 cm / 0.01 rad, joint limits never exceeded, tilt bound kept after 2 s, the
// TRANSPORT -> POSITIONING switch present, continuity (per-step velocity change halves with dt, also in
// the switching window), a transition=false baseline that jumps, deterministic runs, every cycle in the
// log, no allocation per step, and limit-violating starts rejected.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <lcm/lcm-cpp.hpp>
#include <map>
#include <memory>

#include "support/alloc_counter.hpp"
#include "support/temp_path.hpp"
#include "uvms/model/lie.hpp"
#include "uvms/sim/mission.hpp"

namespace {

using uvms::Isometry;
using uvms::Matrix;
using uvms::Vector;
using uvms::Vector3;
using uvms::sim::MissionOptions;
using uvms::sim::MissionRunner;
using uvms::sim::Records;

const std::string kSingle = std::string(UVMS_SOURCE_DIR) + "/config/mission_single.yaml";
constexpr double kPi = 3.14159265358979323846;

Isometry goal(double x, double y, double z, double rollDeg, double pitchDeg = 0, double yawDeg = 0) {
  return uvms::makeTransform(Vector3(x, y, z), Vector3(rollDeg, pitchDeg, yawDeg) * kPi / 180.0);
}

struct SimRun {
  std::unique_ptr<MissionRunner> r;
  const Records& rec() const { return r->records(); }
};

SimRun runMission(double dt, double duration, bool transition = true, const Isometry* g = nullptr,
                  const std::string& log = "") {
  MissionOptions o;
  o.dt = dt;
  o.duration = duration;
  o.transition = transition;
  o.log_path = log;
  if (g) {
    o.has_goal = true;
    o.goal = *g;
  }
  SimRun run{std::make_unique<MissionRunner>(kSingle, o)};
  run.r->run();
  return run;
}

// ||ydot(k) - ydot(k-1)|| per cycle (ydot(-1) = 0).
Vector velocitySteps(const Records& rec) {
  const int n = rec.steps;
  Matrix y(rec.qdot.rows() + 6, n);
  y.topRows(rec.qdot.rows()) = rec.qdot.leftCols(n);
  y.bottomRows(6) = rec.vehicle_velocity.leftCols(n);
  Vector s(n);
  for (int k = 0; k < n; ++k) s(k) = (k == 0 ? y.col(0) : Vector(y.col(k) - y.col(k - 1))).norm();
  return s;
}

int firstSwitch(const Records& rec) {
  for (int k = 1; k < rec.steps; ++k)
    if (rec.action(k) != rec.action(k - 1)) return k;
  return -1;
}

// max of s over cycles with t in [t0, t1)
double maxIn(const Vector& s, const Records& rec, double t0, double t1) {
  double m = 0;
  for (int k = 0; k < rec.steps; ++k)
    if (rec.t(k) >= t0 && rec.t(k) < t1) m = std::max(m, s(k));
  return m;
}

double minJointMargin(const MissionRunner& r) {
  const Vector qmin = r.controller().model().qMin(), qmax = r.controller().model().qMax();
  double m = 1e9;
  const Records& rec = r.records();
  for (int k = 0; k < rec.steps; ++k)
    for (int i = 0; i < qmin.size(); ++i) m = std::min({m, rec.q(i, k) - qmin(i), qmax(i) - rec.q(i, k)});
  return m;
}

double maxTiltAfter(const Records& rec, double t0) {
  double m = 0;
  for (int k = 0; k < rec.steps; ++k)
    if (rec.t(k) >= t0) m = std::max(m, rec.tilt(k));
  return m;
}

class ShippedMission : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    run01_ = new SimRun(runMission(0.01, 120.0));
    run005_ = new SimRun(runMission(0.005, 120.0));
  }
  static void TearDownTestSuite() {
    delete run01_;
    delete run005_;
  }
  static SimRun* run01_;
  static SimRun* run005_;
};
SimRun* ShippedMission::run01_ = nullptr;
SimRun* ShippedMission::run005_ = nullptr;

TEST_F(ShippedMission, ReachesTheGoalWithinOneCentimetreAndOneCentiradian) {
  const Records& rec = run01_->rec();
  ASSERT_EQ(rec.steps, 12000);
  const int n = rec.steps - 1;
  EXPECT_LE(rec.position_error.col(n).norm(), 0.01);
  EXPECT_LE(rec.orientation_error.col(n).norm(), 0.01);
  for (int k = 0; k < rec.steps; ++k) ASSERT_EQ(rec.status(k), 0) << "cycle " << k;
}

TEST_F(ShippedMission, JointLimitsNeverExceeded) {
  EXPECT_GT(minJointMargin(*run01_->r), 0.0);
  EXPECT_GT(minJointMargin(*run005_->r), 0.0);
}

TEST_F(ShippedMission, TiltWithinItsBoundAfterTwoSeconds) {
  const double bound = run01_->r->tiltBound();
  ASSERT_GT(bound, 0.0);
  EXPECT_LE(maxTiltAfter(run01_->rec(), 2.0), bound);
}

TEST_F(ShippedMission, PhaseSwitchHappensAndIsSmooth) {
  const Records& rec = run01_->rec();
  const int ks = firstSwitch(rec);
  ASSERT_GT(ks, 0) << "no TRANSPORT -> POSITIONING switch";
  const auto& c = run01_->r->controller();
  EXPECT_EQ(c.actionName(rec.action(ks - 1)), "TRANSPORT");
  EXPECT_EQ(c.actionName(rec.action(ks)), "POSITIONING");
  // The levels that enter (CCP, PCDH, VMM) ramp: a_T takes intermediate values after the switch.
  int intermediate = 0;
  for (int k = ks; k < rec.steps; ++k)
    for (int l = 0; l < rec.level_activation.rows(); ++l)
      if (rec.level_activation(l, k) > 0.05 && rec.level_activation(l, k) < 0.95) ++intermediate;
  EXPECT_GT(intermediate, 50);
  // check 8: the switching window does not exceed 2x the steps away from it.
  const Vector s = velocitySteps(rec);
  const double ts = rec.t(ks), T = c.transitionTime();
  const double inWin = maxIn(s, rec, ts, ts + T + 0.1);
  const double away = std::max(maxIn(s, rec, 0.0, ts - 0.1), maxIn(s, rec, ts + T + 0.1, 1e9));
  EXPECT_LE(inWin, 2.0 * away) << "window " << inWin << " away " << away;
}

TEST_F(ShippedMission, VelocityStepHalvesWhenDtHalves) {
  const Vector s1 = velocitySteps(run01_->rec()), s2 = velocitySteps(run005_->rec());
  const double ratio = s2.maxCoeff() / s1.maxCoeff();
  EXPECT_NEAR(ratio, 0.5, 0.1) << s1.maxCoeff() << " -> " << s2.maxCoeff();
  // The switching window alone, too.
  const Records &r1 = run01_->rec(), &r2 = run005_->rec();
  const int k1 = firstSwitch(r1), k2 = firstSwitch(r2);
  ASSERT_GT(k1, 0);
  ASSERT_GT(k2, 0);
  const double T = run01_->r->controller().transitionTime();
  const double w1 = maxIn(s1, r1, r1.t(k1), r1.t(k1) + T + 0.1);
  const double w2 = maxIn(s2, r2, r2.t(k2), r2.t(k2) + T + 0.1);
  EXPECT_NEAR(w2 / w1, 0.5, 0.1) << w1 << " -> " << w2;
}

TEST_F(ShippedMission, BaselineWithoutTransitionJumps) {
  SimRun base = runMission(0.01, 60.0, false);
  const Records& rb = base.rec();
  const int kb = firstSwitch(rb);
  ASSERT_GT(kb, 0);
  // Instantaneous switch: the entering levels go 0 -> 1 in one cycle.
  double maxJump = 0;
  for (int l = 0; l < rb.level_activation.rows(); ++l)
    maxJump = std::max(maxJump, std::abs(rb.level_activation(l, kb) - rb.level_activation(l, kb - 1)));
  EXPECT_DOUBLE_EQ(maxJump, 1.0);
  // The velocity step at the switch is much larger than with the smooth transition, and it does not
  // shrink with dt (a jump, not a slope).
  const Vector sb = velocitySteps(rb), s1 = velocitySteps(run01_->rec());
  const double jump = sb(kb), smooth = s1.maxCoeff();
  EXPECT_GT(jump, 3.0 * smooth) << "jump " << jump << " smooth max " << smooth;
  SimRun base2 = runMission(0.005, 60.0, false);
  const int kb2 = firstSwitch(base2.rec());
  ASSERT_GT(kb2, 0);
  const double jump2 = velocitySteps(base2.rec())(kb2);
  EXPECT_GT(jump2 / jump, 0.8) << jump << " -> " << jump2;
}

TEST(Mission, DeterministicAndLogsEveryCycle) {
  const std::string log = uvms::testing::tempPath("mission_log.lcm");
  SimRun a = runMission(0.01, 5.0, true, nullptr, log);
  SimRun b = runMission(0.01, 5.0);
  ASSERT_EQ(a.rec().steps, 500);
  EXPECT_EQ((a.rec().q - b.rec().q).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((a.rec().vehicle_velocity - b.rec().vehicle_velocity).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ(a.r->cyclesLogged(), 500);
  a.r.reset();  // closes the log
  lcm::LogFile in(log, "r");
  ASSERT_TRUE(in.good());
  std::map<std::string, int> count;
  int64_t expected = 0;
  while (const lcm::LogEvent* ev = in.readNextEvent()) {
    ++count[ev->channel];
    if (ev->channel == "UVMS_STATE") {
      uvms_msgs::vehicle_state_t m;
      ASSERT_EQ(m.decode(ev->data, 0, ev->datalen), ev->datalen);
      EXPECT_EQ(m.seq, expected);
      const int k = static_cast<int>(m.seq);
      EXPECT_DOUBLE_EQ(m.t, b.rec().t(k));
      for (int i = 0; i < m.n_q; ++i) EXPECT_DOUBLE_EQ(m.q[i], b.rec().q(i, k));
      ++expected;
    }
  }
  EXPECT_EQ(count["UVMS_STATE"], 500);
  EXPECT_EQ(count["UVMS_TASKS"], 500);
  EXPECT_EQ(count["UVMS_ACTION"], 500);
  EXPECT_EQ(count["UVMS_MISSION"], 1);
  std::remove(log.c_str());
}

TEST(Mission, StepDoesNotAllocate) {
  const std::string log = uvms::testing::tempPath("mission_alloc.lcm");
  MissionOptions o;
  o.duration = 40.0;
  o.log_path = log;
  MissionRunner r(kSingle, o);
  r.run(10);
  uvms::testing::AllocationCounter c;
  r.run();  // includes the phase switch
  EXPECT_EQ(c.count(), 0u);
  EXPECT_TRUE(r.done());
  int switches = 0;
  for (int k = 1; k < r.records().steps; ++k) switches += r.records().action(k) != r.records().action(k - 1);
  EXPECT_GE(switches, 1);
  std::remove(log.c_str());
}

TEST(Mission, RejectsInvalidOptionsAndLimitViolatingStart) {
  MissionOptions o;
  o.dt = 0.0;
  EXPECT_THROW(MissionRunner(kSingle, o), std::invalid_argument);
  o.dt = 0.01;
  o.duration = -1;
  EXPECT_THROW(MissionRunner(kSingle, o), std::invalid_argument);
  o.duration = 10;
  {
    MissionRunner ok(kSingle, o);
    o.start = ok.state();
  }
  o.has_start = true;
  const double qmax = uvms::Vector(MissionRunner(kSingle, MissionOptions{}).controller().model().qMax())(1);
  o.start.q(1) = qmax + 0.01;
  try {
    MissionRunner bad(kSingle, o);
    FAIL() << "start beyond a joint limit accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("joint limit"), std::string::npos) << e.what();
  }
  o.start.q(1) = 0.9;
  o.start.wTv.linear() = uvms::rpyToRotation(0.3, 0.0, 0.0);  // tilt 0.3 rad > 0.2
  try {
    MissionRunner bad(kSingle, o);
    FAIL() << "start beyond the tilt bound accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("horizontal-attitude"), std::string::npos) << e.what();
  }
  o.has_start = false;
  o.has_goal = true;
  o.goal = Isometry::Identity();
  o.goal.translation()(0) = std::nan("");
  EXPECT_THROW(MissionRunner(kSingle, o), std::invalid_argument);
}

TEST(Mission, OtherReachableGoals) {
  for (const Isometry& g : {goal(-4, 3, 2, 0, 0, 45), goal(6, -6, 0.5, -20, 0, -30)}) {
    SimRun r = runMission(0.01, 120.0, true, &g);
    const Records& rec = r.rec();
    const int n = rec.steps - 1;
    EXPECT_LE(rec.position_error.col(n).norm(), 0.01);
    EXPECT_LE(rec.orientation_error.col(n).norm(), 0.01);
    EXPECT_GT(minJointMargin(*r.r), 0.0);
    EXPECT_LE(maxTiltAfter(rec, 2.0), r.r->tiltBound());
    EXPECT_GT(firstSwitch(rec), 0);
  }
}

}  // namespace

namespace {

const std::string kDual = std::string(UVMS_SOURCE_DIR) + "/config/mission_dual.yaml";

SimRun runDual(double dt) {
  MissionOptions o;
  o.dt = dt;
  o.duration = 120.0;
  o.scenario = "dual";
  SimRun run{std::make_unique<MissionRunner>(kDual, o)};
  run.r->run();
  return run;
}

// Issue 4 / algorithm.md checks 14, 15: the dual-arm mission to (8, 5, 1) m, 30 deg about X.
TEST(DualArmMission, AcceptanceAndContinuity) {
  SimRun a = runDual(0.01);
  const Records& rec = a.rec();
  ASSERT_EQ(rec.steps, 12000);
  const int n = rec.steps - 1;
  EXPECT_LE(rec.position_error.col(n).norm(), 0.01);
  EXPECT_LE(rec.orientation_error.col(n).norm(), 0.01);
  EXPECT_LE(rec.constraint_residual.head(rec.steps).maxCoeff(), 1e-6);
  // Closed chain: object pose through arm a vs through arm b.
  double dp = 0, da = 0;
  for (int k = 0; k < rec.steps; ++k) {
    dp = std::max(dp, (rec.tool_per_arm.block<3, 1>(0, k) - rec.tool_per_arm.block<3, 1>(7, k)).norm());
    const Eigen::Quaterniond qa(rec.tool_per_arm(3, k), rec.tool_per_arm(4, k), rec.tool_per_arm(5, k),
                                rec.tool_per_arm(6, k));
    const Eigen::Quaterniond qb(rec.tool_per_arm(10, k), rec.tool_per_arm(11, k), rec.tool_per_arm(12, k),
                                rec.tool_per_arm(13, k));
    da = std::max(da, qa.angularDistance(qb));
  }
  EXPECT_LE(dp, 1e-3);
  EXPECT_LE(da, 1e-3);
  EXPECT_GT(minJointMargin(*a.r), 0.0);  // both arms (q stacks a then b)
  EXPECT_LE(maxTiltAfter(rec, 2.0), a.r->tiltBound());
  for (int k = 0; k < rec.steps; ++k) ASSERT_EQ(rec.status(k), 0) << "cycle " << k;
  SimRun b = runDual(0.005);
  const double ratio = velocitySteps(b.rec()).maxCoeff() / velocitySteps(rec).maxCoeff();
  EXPECT_NEAR(ratio, 0.5, 0.1);
}

}  // namespace
