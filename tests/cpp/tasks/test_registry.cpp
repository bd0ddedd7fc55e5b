// Task registry: YAML -> task, and every configuration error stops with file, key and problem.
#include <gtest/gtest.h>

#include "helpers.hpp"
#include "uvms/tasks/registry.hpp"

namespace uvms::testing {
namespace {

using namespace uvms::tasks;

class Registry : public ::testing::Test {
 protected:
  void SetUp() override { m = UvmsModel::fromYamlFile(configPath("vehicle_single.yaml")); }
  std::unique_ptr<Task> make(const std::string& yaml) {
    ConfigMap c(YAML::Load(yaml), "mission_x.yaml", "tasks[3]");
    return reg.create(c, m);
  }
  // Expects a ConfigError whose message names the file, the key and the problem.
  void expectError(const std::string& yaml, const std::string& key, const std::string& problem) {
    try {
      make(yaml);
      ADD_FAILURE() << "no error for: " << yaml;
    } catch (const ConfigError& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("mission_x.yaml"), std::string::npos) << msg;
      EXPECT_NE(msg.find("tasks[3]." + key), std::string::npos) << msg;
      EXPECT_NE(msg.find(problem), std::string::npos) << msg;
    }
  }
  UvmsModel m;
  TaskRegistry reg = TaskRegistry::builtin();
};

TEST_F(Registry, BuiltinTypes) {
  for (const char* t : {"joint_limits", "manipulability", "horizontal_attitude", "camera_centring_transport",
                        "camera_centring_positioning", "camera_height_distance", "object_pose",
                        "vehicle_motion_minimality", "vehicle_distance", "rigid_grasp"})
    EXPECT_TRUE(reg.contains(t)) << t;
  EXPECT_EQ(reg.types().size(), 10u);
  EXPECT_THROW(reg.add("joint_limits", [](const std::string&, ConfigMap&,
                                          const UvmsModel&) { return std::unique_ptr<Task>(); }),
               std::invalid_argument);
}

TEST_F(Registry, BuildsConfiguredTasks) {
  auto t = make("{name: jl, type: joint_limits, arm: a, band: 0.2, mask: [1, 1, 0, 1, 1, 1, 1]}");
  EXPECT_EQ(t->name(), "jl");
  EXPECT_EQ(t->type(), "joint_limits");
  EXPECT_EQ(t->rows(), 7);
  EXPECT_EQ(t->mask()(2), 0.0);
  auto c = make("{name: ccp, type: camera_centring_positioning, camera: positioning, targets: [object]}");
  EXPECT_EQ(c->rows(), 1);
  auto d = make("{name: ccp, type: camera_centring_positioning, camera: positioning}");
  EXPECT_EQ(d->rows(), 2);
  auto v = make("{name: v, type: vehicle_distance, partners: 3, min: 2.0}");
  EXPECT_EQ(v->rows(), 3);
  auto o = make("{name: o, type: object_pose, arms: [a]}");
  EXPECT_EQ(o->rows(), 6);
  auto l = make("{name: l, type: vehicle_motion_minimality, linear_only: true}");
  EXPECT_EQ(l->rows(), 3);
}

TEST_F(Registry, UnknownTaskType) {
  try {
    make("{name: x, type: joint_limit}");
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("mission_x.yaml: tasks[3].type: unknown task type 'joint_limit'"), std::string::npos)
        << msg;
  }
}

TEST_F(Registry, UnknownKey) {
  expectError("{name: x, type: joint_limits, bnad: 0.2}", "bnad", "unknown key");
}

TEST_F(Registry, WrongType) {
  expectError("{name: x, type: joint_limits, band: wide}", "band", "expected a number");
  expectError("{name: x, type: horizontal_attitude, max: [0.1]}", "max", "expected a number");
  expectError("{name: x, type: vehicle_distance, partners: 1.5}", "partners", "expected an integer");
  expectError("{name: x, type: vehicle_motion_minimality, linear_only: maybe}", "linear_only",
              "expected true or false");
  expectError("{name: x, type: camera_centring_positioning, camera: positioning, targets: goal}", "targets",
              "expected a list");
}

TEST_F(Registry, WrongSize) {
  expectError("{name: x, type: joint_limits, mask: [1, 1]}", "mask", "expected 7 numbers");
  expectError("{name: x, type: manipulability, nominal: [0, 1, 2]}", "nominal", "expected 7 joint positions");
}

TEST_F(Registry, InvertedThresholds) {
  expectError("{name: x, type: horizontal_attitude, max: 0.05, band: 0.1}", "max", "band <= max");
  expectError("{name: x, type: joint_limits, band: 3.0}", "band", "must be wider than 2*band");
  expectError("{name: x, type: camera_centring_transport, camera: transport, cone: 0.05, band: 0.1}", "cone",
              "band <= cone");
  expectError("{name: x, type: camera_height_distance, camera: positioning, distance_max: 0.1}",
              "distance_max", "must be >= distance_band");
  expectError("{name: x, type: joint_limits, band: -0.1}", "band", "must be > 0");
  expectError("{name: x, type: object_pose, max_linear: 0}", "max_linear", "must be > 0");
}

TEST_F(Registry, UnknownReferences) {
  expectError("{name: x, type: camera_centring_transport, camera: stern}", "camera",
              "unknown camera 'stern'");
  expectError("{name: x, type: joint_limits, arm: left}", "arm", "unknown arm 'left'");
  expectError("{name: x, type: joint_limits, arm: 3}", "arm", "out of range");
  expectError("{name: x, type: rigid_grasp}", "type", "needs a model with two arms");
  expectError("{name: x, type: camera_centring_positioning, camera: positioning, targets: [goal, moon]}",
              "targets", "unknown target 'moon'");
  expectError("{name: x, type: manipulability, variant: angular}", "variant",
              "expected 'full' or 'position'");
}

TEST_F(Registry, MissingRequiredKeys) {
  expectError("{type: joint_limits}", "name", "missing");
  expectError("{name: x}", "type", "missing");
  expectError("{name: x, type: camera_height_distance}", "camera", "missing");
}

TEST(ConfigMapTest, RejectsNonMapsAndBadFiles) {
  EXPECT_THROW(ConfigMap(YAML::Load("[1, 2]"), "f.yaml", ""), ConfigError);
  EXPECT_THROW(loadYamlFile("/nonexistent/mission.yaml"), ConfigError);
  ConfigMap c(YAML::Load("{a: 1, pose: {position: [1, 2, 3], rpy_deg: [0, 0, 90]}}"), "f.yaml", "");
  EXPECT_EQ(c.getInt("a", 0), 1);
  const Isometry T = c.getPose("pose", Isometry::Identity());
  EXPECT_NEAR((T.translation() - Vector3(1, 2, 3)).norm(), 0.0, 1e-15);
  EXPECT_NEAR((T.linear() * Vector3::UnitX() - Vector3::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_NO_THROW(c.finish());
  ConfigMap c2(YAML::Load("{a: 1, b: 2}"), "f.yaml", "root");
  c2.getInt("a", 0);
  try {
    c2.finish();
    ADD_FAILURE();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "f.yaml: root.b: unknown key");
  }
}

}  // namespace
}  // namespace uvms::testing
