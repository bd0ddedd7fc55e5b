// control::Controller: loading, per-task exposure, phase switch, exact priority with the real hierarchy,
// non-finite inputs, allocation-free cycle, and configuration errors naming file, key and problem.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <functional>

#include "support/alloc_counter.hpp"
#include "support/temp_path.hpp"
#include "uvms/control/controller.hpp"
#include "uvms/icat/actions.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::testing {
namespace {

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

TEST(Controller, LoadsShippedMissions) {
  control::Controller s(cfg("mission_single.yaml"));
  EXPECT_EQ(s.dof(), 13);
  EXPECT_EQ(s.numTasks(), 8);
  EXPECT_EQ(s.numLevels(), 8);
  EXPECT_EQ(s.numActions(), 2);
  EXPECT_EQ(s.actionName(0), "TRANSPORT");
  EXPECT_EQ(s.actionIndex("POSITIONING"), 1);
  EXPECT_EQ(s.levelName(6), "OBJ");
  EXPECT_TRUE(s.phaseSwitch().enabled);
  EXPECT_DOUBLE_EQ(s.phaseSwitch().position_error_below, 1.5);
  EXPECT_DOUBLE_EQ(s.transitionTime(), 1.0);
  EXPECT_EQ(s.currentAction(), -1);
  EXPECT_EQ(s.task(s.objectTaskIndex()).type(), "object_pose");
  EXPECT_NEAR((s.defaultGoal().translation() - Vector3(8, 5, 1)).norm(), 0.0, 1e-12);
  control::Controller d(cfg("mission_dual.yaml"));
  EXPECT_EQ(d.dof(), 20);
  EXPECT_EQ(d.hierarchyModel().rows(d.hierarchyModel().levelIndex("JL")), 14);  // block-diagonal JL(a, b)
  EXPECT_EQ(d.hierarchyModel().rows(d.hierarchyModel().levelIndex("MAN")), 2);
  control::Controller a(cfg("agent_coop.yaml"));
  EXPECT_EQ(a.numLevels(), 6);
  EXPECT_EQ(a.levelName(3), "VVD");
}

TEST(Controller, TaskTablesMatchTheHierarchyInputs) {
  control::Controller c(cfg("mission_dual.yaml"));
  UvmsState s = c.startState();
  s.wTv.linear() = rpyToRotation(0.3, 0.1, 0.0);
  ASSERT_TRUE(ok(c.update(0.0, s)));  // the first cycle starts the ramp-in of the initial action
  ASSERT_TRUE(ok(c.update(0.5, s)));
  const auto& hd = c.hierarchyData();
  for (int i = 0; i < c.numTasks(); ++i) {
    const auto& L = hd.level[static_cast<std::size_t>(c.taskLevel(i))];
    const int off = c.taskRowOffset(i), rows = c.task(i).rows();
    EXPECT_EQ((L.J.middleRows(off, rows) - c.taskOutput(i).J).norm(), 0.0) << c.task(i).name();
    EXPECT_EQ((L.a.segment(off, rows) - c.taskOutput(i).activation).norm(), 0.0);
    EXPECT_EQ((L.xref.segment(off, rows) - c.taskOutput(i).reference).norm(), 0.0);
  }
  EXPECT_EQ(c.taskRowOffset(c.taskIndex("joint_limits_b")), 7);
  // At t = 0.5 the start-up ramp is half way (a_T = IncBell(0.5; 0, 1) = 0.5), except the always-active RG.
  EXPECT_NEAR(c.levelTransition()(c.hierarchyModel().levelIndex("OBJ")), 0.5, 1e-12);
  EXPECT_EQ(c.levelTransition()(c.hierarchyModel().levelIndex("RG")), 1.0);
  EXPECT_TRUE(c.inTransition());
  EXPECT_EQ(c.taskIndex("nope"), -1);
}

TEST(Controller, PhaseSwitchRuleAndTransition) {
  control::Controller c(cfg("mission_single.yaml"));
  UvmsState s = c.startState();
  ASSERT_TRUE(ok(c.update(0.0, s)));  // goal (8,5,1): ||e_p|| = 9.5 m
  EXPECT_EQ(c.currentAction(), 0);
  ASSERT_TRUE(ok(c.update(2.0, s)));
  EXPECT_FALSE(c.inTransition());
  const int CCT = c.hierarchyModel().levelIndex("CCT"), VMM = c.hierarchyModel().levelIndex("VMM");
  const int OBJ = c.hierarchyModel().levelIndex("OBJ");
  EXPECT_EQ(c.levelTransition()(CCT), 1.0);
  EXPECT_EQ(c.levelTransition()(VMM), 0.0);
  // Move the goal to 1.4 m from the object: the rule fires at t = 3.
  Isometry g = c.data().arm[0].wTt;
  g.translation() += Vector3(1.4, 0.0, 0.0);
  c.setGoal(g);
  ASSERT_TRUE(ok(c.update(3.0, s)));
  EXPECT_EQ(c.currentAction(), 1);
  EXPECT_DOUBLE_EQ(c.lastSwitchTime(), 3.0);
  ASSERT_TRUE(ok(c.update(3.5, s)));
  EXPECT_NEAR(c.levelTransition()(CCT), 0.5, 1e-12);
  EXPECT_NEAR(c.levelTransition()(VMM), 0.5, 1e-12);
  EXPECT_EQ(c.levelTransition()(OBJ), 1.0);
  EXPECT_TRUE(c.inTransition());
  ASSERT_TRUE(ok(c.update(4.5, s)));
  EXPECT_EQ(c.levelTransition()(CCT), 0.0);
  EXPECT_EQ(c.levelTransition()(VMM), 1.0);
  EXPECT_FALSE(c.inTransition());
  // The rule is one-way: moving the goal far again keeps POSITIONING.
  c.setGoal(c.defaultGoal());
  ASSERT_TRUE(ok(c.update(5.0, s)));
  EXPECT_EQ(c.currentAction(), 1);
}

TEST(Controller, ExactPriorityWithTheRealHierarchy) {
  // Tilt 0.3 rad > theta_M: horizontal attitude (level 3) is fully active and the levels above it are
  // idle, so J_HA ydot = xref_HA exactly, whatever the lower (object) task asks (check 6 of section 10).
  control::Controller c(cfg("mission_single.yaml"));
  UvmsState s = c.startState();
  s.wTv.linear() = rpyToRotation(0.3, 0.0, 0.0);
  const int ha = c.taskIndex("horizontal_attitude");
  ASSERT_TRUE(ok(c.update(0.0, s)));  // start-up ramp from t = 0 to 1
  double first = 0.0;
  for (int trial = 0; trial < 3; ++trial) {
    Isometry g =
        makeTransform(Vector3(8.0 * trial - 6.0, 30.0 * trial, 1.0 + trial), Vector3(0.5 * trial, 0, 0));
    c.setGoal(g);
    ASSERT_TRUE(ok(c.update(2.0, s)));
    const auto& o = c.taskOutput(ha);
    ASSERT_EQ(o.activation(0), 1.0);
    EXPECT_EQ(c.taskOutput(c.taskIndex("joint_limits")).activation.norm(), 0.0);
    EXPECT_EQ(c.taskOutput(c.taskIndex("manipulability")).activation(0), 0.0);
    const double achieved = (o.J * c.ydot())(0);
    EXPECT_NEAR(achieved, o.reference(0), 1e-9);
    if (trial == 0) first = achieved;
    EXPECT_NEAR(achieved, first, 1e-8 * (1.0 + c.taskOutput(c.objectTaskIndex()).reference.norm()));
  }
}

TEST(Controller, NonFiniteInputsGiveErrorAndZeroVelocity) {
  control::Controller c(cfg("mission_single.yaml"));
  UvmsState s = c.startState();
  ASSERT_TRUE(ok(c.update(0.0, s)));
  ASSERT_TRUE(ok(c.update(0.5, s)));
  ASSERT_GT(c.ydot().norm(), 0.0);
  UvmsState bad = s;
  bad.q(3) = std::nan("");
  EXPECT_EQ(c.update(0.6, bad), Status::NonFiniteInput);
  EXPECT_EQ(c.ydot().norm(), 0.0);
  EXPECT_EQ(c.lastStatus(), Status::NonFiniteInput);
  bad = s;
  bad.wTv.translation().x() = INFINITY;
  ASSERT_TRUE(ok(c.update(0.7, s)));
  EXPECT_EQ(c.update(0.8, bad), Status::NonFiniteInput);
  EXPECT_EQ(c.ydot().norm(), 0.0);
  EXPECT_EQ(c.update(std::nan(""), s), Status::NonFiniteInput);
  EXPECT_EQ(c.ydot().norm(), 0.0);
  Vector out = Vector::Ones(13);
  Isometry g = c.defaultGoal();
  g.translation().y() = std::nan("");
  c.setGoal(g);
  EXPECT_EQ(c.update(0.9, s, out), Status::NonFiniteInput);
  EXPECT_EQ(out.norm(), 0.0);
  c.setGoal(c.defaultGoal());
  UvmsState shortq = s;
  shortq.q.resize(5);
  EXPECT_EQ(c.update(1.0, shortq), Status::SizeMismatch);
  EXPECT_TRUE(ok(c.update(1.1, s, out)));  // recovers
  EXPECT_TRUE(out.allFinite());
  EXPECT_GT(out.norm(), 0.0);
  Vector wrong(4);
  EXPECT_EQ(c.update(1.2, s, wrong), Status::SizeMismatch);
  const Vector3 p[1] = {Vector3(NAN, 0, 0)};
  EXPECT_EQ(c.setPartnerPositions(p, 1), Status::NonFiniteInput);
  EXPECT_EQ(c.setPartnerPositions(p, 99), Status::InvalidArgument);
}

// The whole cycle (kinematics, every task, level stacking, phase switch and transition, solve) and the
// integration step allocate nothing, over a run that includes the TRANSPORT -> POSITIONING switch.
void expectNoAllocation(const std::string& mission, int cycles, bool partners) {
  control::Controller c(cfg(mission));
  UvmsState s = c.startState();
  if (partners) {
    const Vector3 p[2] = {s.wTv.translation() + Vector3(0, 4, 0), s.wTv.translation() + Vector3(0, -4, 0)};
    ASSERT_TRUE(ok(c.setPartnerPositions(p, 2)));
  }
  Vector ydot = Vector::Zero(c.dof());
  const double dt = 0.01;
  ASSERT_TRUE(ok(c.update(0.0, s, ydot)));  // first cycle outside, as a real loop may warm up
  int failures = 0;
  {
    AllocationCounter counter;
    for (int k = 1; k < cycles; ++k) {
      failures += !ok(c.update(k * dt, s, ydot));
      integrate(c.model(), s, ydot, dt);
    }
    EXPECT_EQ(counter.count(), 0u) << mission;
  }
  EXPECT_EQ(failures, 0);
}

TEST(Controller, UpdateDoesNotAllocate) {
  expectNoAllocation("mission_single.yaml", 3200, false);  // the switch happens at ~27.6 s
  expectNoAllocation("mission_dual.yaml", 500, false);
  expectNoAllocation("agent_coop.yaml", 500, true);
}

TEST(Controller, SwitchedToPositioningInsideTheAllocationRun) {
  control::Controller c(cfg("mission_single.yaml"));
  UvmsState s = c.startState();
  Vector ydot = Vector::Zero(c.dof());
  for (int k = 0; k < 3200; ++k) {
    ASSERT_TRUE(ok(c.update(k * 0.01, s, ydot)));
    integrate(c.model(), s, ydot, 0.01);
  }
  EXPECT_EQ(c.currentAction(), 1);
}

// ---- configuration errors ----
class ConfigErrors : public ::testing::Test {
 protected:
  // Writes the shipped single mission with `edit` applied, loads it, and checks the message.
  void expectError(const std::function<void(YAML::Node&)>& edit, const std::string& key,
                   const std::string& problem, const std::string& base = "mission_single.yaml") {
    YAML::Node root = YAML::LoadFile(cfg(base));
    root["vehicle"] = cfg(root["vehicle"].as<std::string>());
    edit(root);
    const std::string file = uvms::testing::tempPath("uvms_bad_mission.yaml");
    {
      std::ofstream f(file);
      f << YAML::Dump(root);
    }
    try {
      control::Controller c(file);
      ADD_FAILURE() << "no error for key " << key;
    } catch (const std::invalid_argument& e) {
      const std::string msg = e.what();
      EXPECT_EQ(msg.rfind(file, 0), 0u) << msg;
      EXPECT_NE(msg.find(key), std::string::npos) << msg;
      EXPECT_NE(msg.find(problem), std::string::npos) << msg;
    }
  }
};

TEST_F(ConfigErrors, UnknownRootKey) {
  expectError([](YAML::Node& r) { r["phase_swich"] = 1; }, "phase_swich", "unknown key");
}
TEST_F(ConfigErrors, UnknownTaskType) {
  expectError([](YAML::Node& r) { r["tasks"][2]["type"] = "horizontal_atitude"; }, "tasks[2].type",
              "unknown task type 'horizontal_atitude'");
}
TEST_F(ConfigErrors, UnknownTaskKey) {
  expectError([](YAML::Node& r) { r["tasks"][0]["gian"] = 1.0; }, "tasks[0].gian", "unknown key");
}
TEST_F(ConfigErrors, WrongTypeAndSize) {
  expectError([](YAML::Node& r) { r["tasks"][0]["band"] = "narrow"; }, "tasks[0].band", "expected a number");
  expectError([](YAML::Node& r) { r["goal"]["position"] = YAML::Load("[1, 2]"); }, "goal.position",
              "expected 3 numbers");
  expectError([](YAML::Node& r) { r["levels"] = 3; }, "levels", "expected a list");
  expectError([](YAML::Node& r) { r["tasks"][0]["mask"] = YAML::Load("[1, 0]"); }, "tasks[0].mask",
              "expected 7 numbers");
}
TEST_F(ConfigErrors, InvertedThresholds) {
  expectError(
      [](YAML::Node& r) {
        r["tasks"][2]["max"] = 0.05;
        r["tasks"][2]["band"] = 0.1;
      },
      "tasks[2].max", "band <= max");
  expectError([](YAML::Node& r) { r["tasks"][5]["distance_max"] = 0.1; }, "tasks[5].distance_max",
              "must be >= distance_band");
}
TEST_F(ConfigErrors, UnknownLevelInAction) {
  expectError([](YAML::Node& r) { r["actions"]["list"][1]["levels"].push_back("VVD"); },
              "actions.list[1].levels", "unknown level 'VVD'");
}
TEST_F(ConfigErrors, LevelsAndTasksConsistency) {
  expectError([](YAML::Node& r) { r["levels"][0]["tasks"].push_back("ghost"); }, "levels[0].tasks",
              "unknown task 'ghost'");
  expectError([](YAML::Node& r) { r["levels"][1]["tasks"].push_back("joint_limits"); }, "levels[1].tasks",
              "already in level 'JL'");
  expectError([](YAML::Node& r) { r["levels"][7]["tasks"] = YAML::Load("[]"); }, "levels[7].tasks",
              "at least one task");
  expectError([](YAML::Node& r) { r["levels"].remove(7); }, "levels",
              "task 'vehicle_motion_minimality' is not in any level");
  expectError([](YAML::Node& r) { r["tasks"][1]["name"] = "joint_limits"; }, "tasks[1].name",
              "duplicate task name");
}
TEST_F(ConfigErrors, ActionsAndPhaseSwitch) {
  expectError([](YAML::Node& r) { r["actions"]["initial"] = "DOCKING"; }, "actions.initial",
              "unknown action 'DOCKING'");
  expectError([](YAML::Node& r) { r["actions"]["transition_time"] = -1.0; }, "actions.transition_time",
              "must be finite and > 0");
  expectError([](YAML::Node& r) { r["phase_switch"]["to"] = "DOCKING"; }, "phase_switch.to",
              "unknown action 'DOCKING'");
  expectError([](YAML::Node& r) { r["phase_switch"]["task"] = "joint_limits"; }, "phase_switch.task",
              "not an object_pose task");
  expectError([](YAML::Node& r) { r["phase_switch"]["position_error_below"] = 0.0; },
              "phase_switch.position_error_below", "must be > 0");
}
TEST_F(ConfigErrors, VehicleAndStart) {
  expectError([](YAML::Node& r) { r["vehicle"] = "/nonexistent/vehicle.yaml"; }, "vehicle",
              "cannot load the vehicle description");
  expectError([](YAML::Node& r) { r["start"]["q"] = YAML::Load("[0, 9, 0, 0, 0, 0, 0]"); }, "start",
              "outside its limits");
}
TEST_F(ConfigErrors, AbsurdGoalsAndGains) {
  expectError([](YAML::Node& r) { r["goal"]["position"][0] = 1e300; }, "goal.position[0]", "absurd value");
  expectError([](YAML::Node& r) { r["goal"]["position"][1] = 5e5; }, "goal.position[1]",
              "must be in [-100000, 100000]");
  expectError([](YAML::Node& r) { r["goal"]["rpy_deg"][0] = 1e4; }, "goal.rpy_deg[0]",
              "must be in [-360, 360]");
  expectError([](YAML::Node& r) { r["goal"]["position"][2] = ".inf"; }, "goal.position[2]", "must be finite");
  expectError([](YAML::Node& r) { r["tasks"][0]["gain"] = 1e200; }, "tasks[0].gain", "absurd value");
  expectError([](YAML::Node& r) { r["tasks"][0]["gain"] = ".inf"; }, "tasks[0].gain", "must be finite");
  expectError([](YAML::Node& r) { r["solver"]["weight"] = "-.inf"; }, "solver.weight", "must be finite");
}

}  // namespace
}  // namespace uvms::testing
