// Vehicle YAML validation: every error names the file, the key and the problem.
#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>

#include "support/temp_path.hpp"
#include "uvms/model/uvms_model.hpp"

namespace {
using namespace uvms;
const std::string kConfigDir = std::string(UVMS_SOURCE_DIR) + "/config";

YAML::Node shipped(const std::string& name) {
  return YAML::LoadFile(kConfigDir + "/" + name);
}

std::string errorOf(const YAML::Node& n) {
  try {
    UvmsModel::fromYamlString(YAML::Dump(n), "test.yaml", kConfigDir);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<no exception>";
}

void expectError(const std::function<void(YAML::Node&)>& mutate, const std::string& key,
                 const std::string& problem, const std::string& file = "vehicle_single.yaml") {
  YAML::Node n = shipped(file);
  mutate(n);
  const std::string m = errorOf(n);
  EXPECT_EQ(m.rfind("test.yaml: ", 0), 0u) << m;
  EXPECT_NE(m.find(key), std::string::npos) << "key '" << key << "' not in: " << m;
  EXPECT_NE(m.find(problem), std::string::npos) << "problem '" << problem << "' not in: " << m;
}

TEST(Config, ShippedFilesLoad) {
  EXPECT_NO_THROW(UvmsModel::fromYamlFile(kConfigDir + "/vehicle_single.yaml"));
  EXPECT_NO_THROW(UvmsModel::fromYamlFile(kConfigDir + "/vehicle_dual.yaml"));
  const std::string m = errorOf(shipped("vehicle_single.yaml"));
  EXPECT_EQ(m, "<no exception>");
}

TEST(Config, UnknownKeys) {
  expectError([](YAML::Node& n) { n["armz"] = 1; }, "armz", "unknown key");
  expectError([](YAML::Node& n) { n["arms"][0]["gripper"] = 1; }, "arms[0].gripper", "unknown key");
  expectError([](YAML::Node& n) { n["arms"][0]["mount"]["xyzz"] = 1; }, "arms[0].mount.xyzz", "unknown key");
  expectError([](YAML::Node& n) { n["cameras"][1]["fov"] = 1; }, "cameras[1].fov", "unknown key");
  expectError([](YAML::Node& n) { n["dynamics"]["mas"] = 1; }, "dynamics.mas", "unknown key");
  expectError([](YAML::Node& n) { n["thrusters"][2]["pos"] = 1; }, "thrusters[2].pos", "unknown key");
  expectError([](YAML::Node& n) { n["start"]["yaw"] = 1; }, "start.yaw", "unknown key");
}

TEST(Config, WrongTypesAndSizes) {
  expectError([](YAML::Node& n) { n["arms"][0]["q0"] = "abc"; }, "arms[0].q0", "expected a list");
  expectError([](YAML::Node& n) { n["arms"][0]["q0"].remove(0); }, "arms[0].q0", "expected 7 numbers, got 6");
  expectError([](YAML::Node& n) { n["arms"][0]["q0"][3] = "x"; }, "arms[0].q0[3]", "expected a number");
  expectError([](YAML::Node& n) { n["arms"][0]["mount"]["xyz"].remove(2); }, "arms[0].mount.xyz",
              "expected 3 numbers, got 2");
  expectError([](YAML::Node& n) { n["arms"] = "one"; }, "arms", "expected a list");
  expectError([](YAML::Node& n) { n["arms"][0]["name"] = YAML::Node(YAML::NodeType::Sequence); },
              "arms[0].name", "expected a string");
  expectError([](YAML::Node& n) { n["cameras"][0]["half_fov"] = "wide"; }, "cameras[0].half_fov",
              "expected a number");
  expectError([](YAML::Node& n) { n["cameras"][0]["half_fov"] = -0.1; }, "cameras[0].half_fov",
              "must be > 0");
  expectError([](YAML::Node& n) { n["cameras"][0]["half_fov"] = 2.0; }, "cameras[0].half_fov", "< pi/2");
  expectError([](YAML::Node& n) { n["start"]["position"][0] = ".nan"; }, "start.position[0]",
              "must be finite");
  expectError([](YAML::Node& n) { n["arms"][0].remove("urdf"); }, "arms[0].urdf", "missing required key");
  expectError([](YAML::Node& n) { n["dynamics"]["inertia"] = YAML::Load("[1, 2, 3]"); },
              "dynamics.inertia[0]", "expected a list of numbers, got a scalar");
}

TEST(Config, ArmCountAndNames) {
  expectError(
      [](YAML::Node& n) {
        n["arms"].push_back(n["arms"][0]);
        n["arms"].push_back(n["arms"][0]);
      },
      "arms", "expected 1 or 2 arms, got 3");
  expectError([](YAML::Node& n) { n["arms"] = YAML::Node(YAML::NodeType::Sequence); }, "arms",
              "expected 1 or 2 arms, got 0");
  expectError([](YAML::Node& n) { n["arms"][1]["name"] = "a"; }, "arms[1].name", "duplicate arm name 'a'",
              "vehicle_dual.yaml");
  expectError([](YAML::Node& n) { n["cameras"][1]["name"] = "transport"; }, "cameras[1].name",
              "duplicate camera name");
}

TEST(Config, LimitsAndPostures) {
  expectError([](YAML::Node& n) { n["arms"][0]["q0"][1] = 2.5; }, "arms[0].q0[1]",
              "q0 of joint 'arm_joint2' = 2.5 is outside the URDF limits");
  expectError([](YAML::Node& n) { n["dynamics"]["mass"] = 0; }, "dynamics.mass", "must be > 0");
  expectError([](YAML::Node& n) { n["dynamics"]["added_mass"][4] = -1; }, "dynamics.added_mass[4]",
              "must be >= 0");
  expectError([](YAML::Node& n) { n["dynamics"]["inertia"][0][1] = 3.0; }, "dynamics.inertia", "symmetric");
  expectError(
      [](YAML::Node& n) { n["dynamics"]["inertia"] = YAML::Load("[[1, 0, 0], [0, -1, 0], [0, 0, 1]]"); },
      "dynamics.inertia", "positive definite");
}

TEST(Config, UrdfProblemsNameBothFiles) {
  expectError([](YAML::Node& n) { n["arms"][0]["tip_link"] = "gripper_tip"; }, "arms[0].urdf",
              "link 'gripper_tip' (tip link) does not exist");
  YAML::Node n = shipped("vehicle_single.yaml");
  n["arms"][0]["tip_link"] = "gripper_tip";
  EXPECT_NE(errorOf(n).find(kConfigDir + "/arm7.urdf"), std::string::npos) << errorOf(n);
  expectError([](YAML::Node& n) { n["arms"][0]["urdf"] = "missing_arm.urdf"; }, "arms[0].urdf",
              "cannot open");
  expectError(
      [](YAML::Node& n) {
        n["arms"][0]["base_link"] = "arm_link3";
        n["arms"][0]["tip_link"] = "arm_link1";
      },
      "arms[0].urdf", "broken chain");
  // a URDF with a prismatic joint
  const std::string path = uvms::testing::tempPath("prismatic_arm.urdf");
  {
    std::ifstream in(kConfigDir + "/arm7.urdf");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string s = ss.str();
    const auto p = s.find("<joint name=\"arm_joint4\" type=\"revolute\">");
    ASSERT_NE(p, std::string::npos);
    s.replace(s.find("revolute", p), 8, "prismatic");
    std::ofstream out(path);
    out << s;
  }
  expectError([&](YAML::Node& n) { n["arms"][0]["urdf"] = path; }, "arms[0].urdf",
              "joint 'arm_joint4' (parent link 'arm_link3', child link 'arm_link4') has unsupported type "
              "'prismatic'");
}

TEST(Config, ThrusterLayout) {
  expectError(
      [](YAML::Node& n) {
        YAML::Node t(YAML::NodeType::Sequence);
        for (std::size_t i = 0; i < 4; ++i) t.push_back(n["thrusters"][i]);  // horizontal ones only
        n["thrusters"] = t;
      },
      "thrusters", "rank");
  expectError([](YAML::Node& n) { n["thrusters"][1]["name"] = n["thrusters"][0]["name"].as<std::string>(); },
              "thrusters[1].name", "duplicate thruster name");
  expectError([](YAML::Node& n) { n["thrusters"][0]["direction"] = YAML::Load("[0, 0, 0]"); },
              "thrusters[0].direction", "non-zero");
  expectError([](YAML::Node& n) { n["thrusters"][0]["curve"]["speed"][3] = -1000; },
              "thrusters[0].curve.speed", "strictly increasing");
  expectError([](YAML::Node& n) { n["thrusters"][0]["curve"]["thrust"].remove(0); },
              "thrusters[0].curve.thrust", "expected 9 numbers, got 8");
  expectError([](YAML::Node& n) { n["thrusters"][0]["max_thrust_forward"] = 500; },
              "thrusters[0].curve.thrust", "does not reach max_thrust_forward");
  expectError([](YAML::Node& n) { n["thrusters"][0]["time_constant"] = -1; }, "thrusters[0].time_constant",
              "must be >= 0");
}

TEST(Config, HostileValuesAreErrorsNamingTheKey) {
  // An empty thruster list used to reach a 6 x 0 SVD (a crash); absurd numbers used to pass.
  expectError([](YAML::Node& n) { n["thrusters"] = YAML::Node(YAML::NodeType::Sequence); }, "thrusters",
              "must not be empty");
  expectError([](YAML::Node& n) { n["start"]["position"][0] = 1e308; }, "start.position[0]", "absurd value");
  expectError([](YAML::Node& n) { n["start"]["position"][2] = 2e5; }, "start.position[2]",
              "must be in [-100000, 100000] (got 200000)");
  expectError([](YAML::Node& n) { n["start"]["rpy"][2] = 100.0; }, "start.rpy[2]", "must be in [-6.28");
  expectError([](YAML::Node& n) { n["start"]["position"][1] = ".inf"; }, "start.position[1]",
              "must be finite (got inf)");
  expectError([](YAML::Node& n) { n["dynamics"]["mass"] = "-.inf"; }, "dynamics.mass", "must be finite");
  expectError([](YAML::Node& n) { n["arms"][0]["mount"]["xyz"][0] = 1e4; }, "arms[0].mount.xyz[0]",
              "must be in [-100, 100]");
  expectError([](YAML::Node& n) { n["thrusters"][3]["position"][1] = -1e9; }, "thrusters[3].position[1]",
              "must be in [-100, 100]");
  expectError([](YAML::Node& n) { n["arms"][0]["q0"][2] = 1e12; }, "arms[0].q0[2]", "absurd value");
  expectError([](YAML::Node& n) { n["cameras"][0]["half_fov"] = ".nan"; }, "cameras[0].half_fov",
              "must be finite");
}

TEST(Config, DuplicateKeysAreErrors) {
  const std::string text = YAML::Dump(shipped("vehicle_single.yaml"));
  auto error = [](const std::string& yaml) {
    try {
      UvmsModel::fromYamlString(yaml, "dup.yaml", kConfigDir);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("<no exception>");
  };
  EXPECT_EQ(error(text + "\nname: again\n").rfind("dup.yaml: name: duplicate key (lines ", 0), 0u)
      << error(text + "\nname: again\n");
  const std::string nested = "arms:\n  - name: a\n    name: b\n    urdf: arm7.urdf\n";
  EXPECT_EQ(error(nested), "dup.yaml: arms[0].name: duplicate key (lines 2 and 3)");
  EXPECT_NE(
      error("start: {position: [0, 0, 0], position: [1, 1, 1]}\n").find("start.position: duplicate key"),
      std::string::npos);
  // Deep nesting and alias expansion are bounded (errors, no crash and no long wait).
  EXPECT_NE(error(std::string(100, '[') + std::string(100, ']')).find("dup.yaml: "), std::string::npos);
  EXPECT_NE(error(std::string(100000, '[') + std::string(100000, ']')).find("dup.yaml: "), std::string::npos);
  std::string bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 9; ++i) {
    const std::string p = "*a" + std::to_string(i - 1);
    bomb += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [" + p + ", " + p + ", " + p + ", " + p +
            ", " + p + ", " + p + ", " + p + ", " + p + ", " + p + ", " + p + "]\n";
  }
  EXPECT_NE(error(bomb).find("document too large"), std::string::npos) << error(bomb);
}

TEST(Config, OneSchemaForTheWholeFile) {
  // The velocity_controller section documented by the vehicle layer is part of the vehicle file.
  YAML::Node n = shipped("vehicle_single.yaml");
  n["velocity_controller"] = YAML::Load("{bandwidth: 1.5, max_dt: 0.2}");
  EXPECT_EQ(errorOf(n), "<no exception>");
  expectError([](YAML::Node& v) { v["velocity_controller"] = YAML::Load("{bandwith: 1.5}"); },
              "velocity_controller.bandwith", "unknown key");
  const UvmsModel m = UvmsModel::fromYamlString(YAML::Dump(n), "vc.yaml", kConfigDir);
  ASSERT_TRUE(m.spec().velocity_controller.has_value());
  EXPECT_DOUBLE_EQ(*m.spec().velocity_controller->bandwidth, 1.5);
  EXPECT_EQ(m.spec().thrusters.size(), 8u);
  // The model needs arms; the schema alone does not.
  YAML::Node k = shipped("vehicle_single.yaml");
  k.remove("arms");
  EXPECT_EQ(loadVehicleSpecString(YAML::Dump(k), "k.yaml", kConfigDir).arms.size(), 0u);
  expectError([](YAML::Node& v) { v.remove("arms"); }, "arms", "missing required key");
}

TEST(Config, DualArmMustDescribeOneRigidObject) {
  expectError([](YAML::Node& n) { n["arms"][1]["tool"]["xyz"][0] = 0.01; }, "arms",
              "the object frame through arm 'a' and through arm 'b' differ by", "vehicle_dual.yaml");
}

TEST(Config, SyntaxAndMissingFile) {
  try {
    UvmsModel::fromYamlString("arms: [1, 2\nname: x", "broken.yaml", kConfigDir);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("broken.yaml: YAML syntax error"), std::string::npos) << e.what();
  }
  try {
    UvmsModel::fromYamlFile("/nonexistent/vehicle.yaml");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/vehicle.yaml: cannot open"), std::string::npos)
        << e.what();
  }
}

TEST(Config, DynamicsDataIsKept) {
  const UvmsModel m = UvmsModel::fromYamlFile(kConfigDir + "/vehicle_single.yaml");
  const YAML::Node n = shipped("vehicle_single.yaml");
  EXPECT_DOUBLE_EQ(m.dynamics().mass, n["dynamics"]["mass"].as<double>());
  EXPECT_DOUBLE_EQ(m.dynamics().added_mass[2], n["dynamics"]["added_mass"][2].as<double>());
  EXPECT_DOUBLE_EQ(m.dynamics().inertia(0, 2), n["dynamics"]["inertia"][0][2].as<double>());
  EXPECT_DOUBLE_EQ(m.thrusters()[4].position.z(), n["thrusters"][4]["position"][2].as<double>());
  EXPECT_NEAR(m.thrusters()[0].direction.norm(), 1.0, 1e-15);
  EXPECT_EQ(m.thrusters()[0].curve_speed.size(), 9);
  // optional sections may be absent
  YAML::Node k = shipped("vehicle_single.yaml");
  k.remove("dynamics");
  k.remove("thrusters");
  k.remove("cameras");
  const UvmsModel km = UvmsModel::fromYamlString(YAML::Dump(k), "k.yaml", kConfigDir);
  EXPECT_FALSE(km.hasDynamics());
  EXPECT_TRUE(km.thrusters().empty());
  EXPECT_TRUE(km.cameras().empty());
}

}  // namespace
