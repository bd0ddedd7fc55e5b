#include <gtest/gtest.h>
#include <yaml-cpp/yaml.h>

#include <fstream>
#include <functional>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <typeinfo>
#include <vector>

#include "support/temp_path.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/daemon/daemon.hpp"

using namespace uvms::daemon;

namespace {
const std::string kConfig = std::string(UVMS_SOURCE_DIR) + "/config";

std::string shipped() {
  std::ifstream f(kConfig + "/uvmsd_single.yaml");
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Replace the first match of `pattern` in the shipped configuration and expect a load error that names
// the key and the problem.
void expectError(const std::string& pattern, const std::string& replacement, const std::string& key,
                 const std::string& problem) {
  const std::string text = std::regex_replace(shipped(), std::regex(pattern), replacement,
                                              std::regex_constants::format_first_only);
  ASSERT_NE(text, shipped()) << "pattern not found: " << pattern;
  try {
    loadDaemonConfigString(text, "test.yaml", kConfig);
    FAIL() << "accepted: " << pattern << " -> " << replacement;
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("test.yaml: "), std::string::npos) << m;
    EXPECT_NE(m.find(key), std::string::npos) << m;
    EXPECT_NE(m.find(problem), std::string::npos) << m;
  }
}
}  // namespace

TEST(DaemonConfig, ShippedConfigurationsLoad) {
  const DaemonConfig c = loadDaemonConfig(kConfig + "/uvmsd_single.yaml");
  EXPECT_EQ(c.rate_hz, 100.0);
  EXPECT_FALSE(c.lockstep);
  EXPECT_EQ(c.can.joints.size(), 7u);
  EXPECT_EQ(c.can.joints[3].node_id, 4);
  EXPECT_EQ(c.can.thruster_node_ids.size(), 8u);
  EXPECT_EQ(c.can.arm.bus, "socketcan:can0");
  EXPECT_NE(c.mission_file.find("mission_single.yaml"), std::string::npos);
  EXPECT_DOUBLE_EQ(c.core.period, 0.01);
  EXPECT_DOUBLE_EQ(c.core.navigation_timeout, 0.5);
  const DaemonConfig h = loadDaemonConfig(kConfig + "/uvmsd_hil.yaml");
  EXPECT_TRUE(h.lockstep);
  EXPECT_EQ(h.can.arm.bus, "socketcan:vcan0");
}

TEST(DaemonConfig, CheckConfigurationLoadsMissionAndVehicle) {
  const std::string s = checkConfiguration(kConfig + "/uvmsd_single.yaml");
  EXPECT_NE(s.find("OK"), std::string::npos) << s;
  EXPECT_NE(s.find("7 joints"), std::string::npos) << s;
  EXPECT_NE(s.find("8 thrusters"), std::string::npos) << s;
}

TEST(DaemonConfig, ErrorsNameKeyAndProblem) {
  expectError("rate_hz: 100", "rate_hz: -5", "loop.rate_hz", "must be > 0");
  expectError("rate_hz: 100", "rate_hz: fast", "loop.rate_hz", "expected a number");
  expectError("rate_hz: 100", "rate_hz: 100\n  rate: 5", "loop.rate", "unknown key");
  expectError("agent_id: 0", "agent_id: 0\nfoo: 1", "foo", "unknown key");
  expectError("mode: monotonic", "mode: sundial", "clock.mode", "must be 'monotonic' or 'lockstep'");
  expectError("priority: 80", "priority: 120", "loop.realtime.priority", "must be in [1, 99]");
  expectError("sched_fifo: true", "sched_fifo: maybe", "loop.realtime.sched_fifo", "true or false");
  expectError("mission: mission_single.yaml", "mission: nowhere.yaml", "mission", "cannot open");
  expectError("bus: socketcan:can0", "bus: serial:/dev/ttyS0", "can.arm.bus", "unknown bus URL");
  expectError("bus: socketcan:can0", "bus: udpmc:239.74.163.2", "can.arm.bus", "udpmc:GROUP:PORT");
  expectError("node_id: 2,", "node_id: 1,", "can.arm.joints[1].node_id", "duplicate node id 1");
  expectError("node_id: 2,", "node_id: 200,", "can.arm.joints[1].node_id", "must be in [1, 127]");
  expectError("counts_per_rad: 10000,", "counts_per_rad: 0,", "can.arm.joints[0].counts_per_rad", "non-zero");
  expectError("node_ids: \\[11,", "node_ids: [1,", "can.thrusters.node_ids[0]", "duplicate node id 1");
  expectError("heartbeat_timeout_s: 0.1", "heartbeat_timeout_s: 0.01", "can.arm.heartbeat_timeout_s",
              "must exceed heartbeat_period_ms");
  expectError("navigation_s: 0.5", "navigation_s: 0.001", "timeouts.navigation_s",
              "at least one control period");
  expectError("supervisor_s: 2.0", "supervisor_s: -1", "timeouts.supervisor_s", "must be > 0");
  expectError("url: \"udpm://239.255.76.67:7667\\?ttl=0\"", "url: nowhere", "lcm.url", "LCM provider URL");
  expectError("\ncan:\n", "\ncan_bus:\n", "can_bus", "unknown key");
}

TEST(DaemonConfig, Partners) {
  const std::string base = shipped();
  const DaemonConfig c = loadDaemonConfigString(
      base +
          "partners:\n  - {agent_id: 1, channel: UVMS_STATE_1}\n  - {agent_id: 2, channel: UVMS_STATE_2}\n",
      "p.yaml", kConfig);
  ASSERT_EQ(c.partners.size(), 2u);
  EXPECT_EQ(c.partners[1].agent_id, 2);
  EXPECT_EQ(c.partners[1].channel, "UVMS_STATE_2");
  EXPECT_EQ(c.core.num_partners, 2);
  auto bad = [&](const std::string& extra, const std::string& key, const std::string& problem) {
    try {
      loadDaemonConfigString(base + extra, "p.yaml", kConfig);
      FAIL() << extra;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("p.yaml: " + key + ": " + problem), std::string::npos) << e.what();
    }
  };
  bad("partners:\n  - {agent_id: 0, channel: X}\n", "partners[0].agent_id", "duplicate agent id 0");
  bad("partners:\n  - {agent_id: 1}\n", "partners[0].channel", "missing");
  bad("partners:\n  - {agent_id: 1, channel: UVMS_STATE}\n", "partners[0].channel",
      "is our own state channel");
  bad("partners:\n  - {agent_id: 1, channel: A, range: 3}\n", "partners[0].range", "unknown key");
  bad("partners: 3\n", "partners", "expected a list");
}

TEST(DaemonConfig, MissingSectionsAndBadFiles) {
  EXPECT_THROW(loadDaemonConfig("/nonexistent/uvmsd.yaml"), std::invalid_argument);
  try {
    loadDaemonConfigString("mission: mission_single.yaml\n", "m.yaml", kConfig);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("m.yaml: can: missing"), std::string::npos) << e.what();
  }
  try {
    loadDaemonConfigString("[1, 2", "broken.yaml", kConfig);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("broken.yaml"), std::string::npos) << e.what();
  }
  // Joint count must match the mission model: found by --check-config, not at run time.
  std::string text = shipped();
  const auto p = text.find("      - {name: arm_joint7");
  text.erase(p, text.find('\n', p) - p + 1);
  const std::string path = uvms::testing::tempPath("uvmsd_six_joints.yaml");
  {
    std::ofstream f(path);
    f << std::regex_replace(text, std::regex("mission: mission_single.yaml"),
                            "mission: " + kConfig + "/mission_single.yaml");
  }
  try {
    checkConfiguration(path);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("can.arm.joints: 6 joints configured, the mission model has 7"),
              std::string::npos)
        << e.what();
  }
}

namespace {
std::string readFile(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
// The shipped single-vehicle set written to scratch files, the vehicle file edited; returns the uvmsd
// configuration to check.
std::string hostileSet(const std::string& tag, const std::function<std::string(std::string)>& editVehicle,
                       const std::function<std::string(std::string)>& editMission = nullptr) {
  const std::string vehicle = uvms::testing::tempPath(tag + "_vehicle.yaml");
  const std::string mission = uvms::testing::tempPath(tag + "_mission.yaml");
  const std::string daemon = uvms::testing::tempPath(tag + "_uvmsd.yaml");
  std::string v = std::regex_replace(readFile(kConfig + "/vehicle_single.yaml"),
                                     std::regex("urdf: arm7.urdf"), "urdf: " + kConfig + "/arm7.urdf");
  std::ofstream(vehicle) << editVehicle(v);
  std::string m = std::regex_replace(readFile(kConfig + "/mission_single.yaml"),
                                     std::regex("vehicle: vehicle_single.yaml"), "vehicle: " + vehicle);
  std::ofstream(mission) << (editMission ? editMission(m) : m);
  std::ofstream(daemon) << std::regex_replace(shipped(), std::regex("mission: mission_single.yaml"),
                                              "mission: " + mission);
  return daemon;
}
std::string checkError(const std::string& daemon) {
  try {
    checkConfiguration(daemon);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "<accepted>";
}
}  // namespace

TEST(DaemonConfig, CheckConfigurationRejectsHostileFilesNamingFileAndKey) {
  // An empty thruster list used to crash (SVD of a 6 x 0 matrix); a start at 1e308 and a goal at 1e300
  // used to pass.
  const auto same = [](std::string s) { return s; };
  EXPECT_EQ(checkError(hostileSet("same", same)), "<accepted>");
  std::string m = checkError(hostileSet(
      "empty", [](std::string s) { return s.substr(0, s.find("thrusters:")) + "thrusters: []\n"; }));
  EXPECT_NE(m.find("_vehicle.yaml: thrusters: must not be empty"), std::string::npos) << m;
  m = checkError(hostileSet("start", [](std::string s) {
    return std::regex_replace(s, std::regex("position: \\[-1\\.5139790830491024,"), "position: [1e308,");
  }));
  EXPECT_NE(m.find("_vehicle.yaml: start.position[0]: absurd value 1e+308"), std::string::npos) << m;
  m = checkError(hostileSet("goal", same, [](std::string s) {
    return std::regex_replace(s, std::regex("position: \\[8\\.0, 5\\.0, 1\\.0\\]"),
                              "position: [1e300, 5, 1]");
  }));
  EXPECT_NE(m.find("_mission.yaml: goal.position[0]: absurd value 1e+300"), std::string::npos) << m;
  m = checkError(hostileSet("dup", [](std::string s) {
    return std::regex_replace(s, std::regex("\n  mass: 170"), "\n  mass: 170\n  mass: 17");
  }));
  EXPECT_NE(m.find("_vehicle.yaml: dynamics.mass: duplicate key (lines 31 and 32)"), std::string::npos) << m;
}

TEST(DaemonConfig, DuplicateKeysAndAbsurdNumbers) {
  expectError("rate_hz: 100", "rate_hz: 100\n  rate_hz: 200", "loop.rate_hz", "duplicate key");
  expectError("\nclock:\n", "\nagent_id: 3\nclock:\n", "agent_id", "duplicate key");
  expectError("position_gain: 0.5", "position_gain: 1e300", "hold.position_gain", "absurd value");
  expectError("position_gain: 0.5", "position_gain: .inf", "hold.position_gain", "must be finite");
  expectError("max_position_m: 10000", "max_position_m: .nan", "feedback.max_position_m", "must be finite");
  expectError("counts_per_rad: 10000,", "counts_per_rad: 1e15,", "can.arm.joints[0].counts_per_rad",
              "absurd value");
}

// Random mutations of the shipped vehicle, mission and uvmsd files (deterministic seed, bounded): every
// one is either accepted or a std::invalid_argument whose message starts with the file it names; nothing
// crashes and nothing else escapes.
TEST(DaemonConfig, MutatedConfigurationsAreAcceptedOrRejectedCleanly) {
  const std::string tag = "mut";
  const std::string paths[3] = {uvms::testing::tempPath(tag + "_vehicle.yaml"),
                                uvms::testing::tempPath(tag + "_mission.yaml"),
                                uvms::testing::tempPath(tag + "_uvmsd.yaml")};
  const std::string texts[3] = {
      std::regex_replace(readFile(kConfig + "/vehicle_single.yaml"), std::regex("urdf: arm7.urdf"),
                         "urdf: " + kConfig + "/arm7.urdf"),
      std::regex_replace(readFile(kConfig + "/mission_single.yaml"),
                         std::regex("vehicle: vehicle_single.yaml"), "vehicle: " + paths[0]),
      std::regex_replace(shipped(), std::regex("mission: mission_single.yaml"), "mission: " + paths[1])};
  const char* values[] = {"-1",
                          "0",
                          "1",
                          "2",
                          "1e308",
                          "-1e308",
                          "1e-300",
                          "x",
                          "''",
                          "[]",
                          "{}",
                          "~",
                          "[0, 0, 0]",
                          "[1e9, 1e9]",
                          "[[1]]",
                          "true",
                          "7",
                          "4e4",
                          "-32769",
                          ".nan",
                          "-.inf",
                          "{a: 1}",
                          "[[0, 0, 0], [0, 0, 0]]"};
  std::mt19937 rng(2026);
  int accepted = 0, rejected = 0;
  for (int it = 0; it < 150; ++it) {
    const int f = int(rng() % 3);
    YAML::Node doc = YAML::Load(texts[f]);
    for (int m = 0, n_mut = 1 + int(rng() % 2); m < n_mut; ++m) {
      std::vector<YAML::Node> nodes;  // every node below the root, as handles into doc
      std::function<void(YAML::Node)> walk = [&](YAML::Node n) {
        if (n.IsMap())
          for (auto kv : n) {
            nodes.push_back(kv.second);
            walk(kv.second);
          }
        else if (n.IsSequence())
          for (std::size_t i = 0; i < n.size(); ++i) {
            nodes.push_back(n[i]);
            walk(n[i]);
          }
      };
      walk(doc);
      YAML::Node target = nodes[rng() % nodes.size()];
      target = YAML::Load(values[rng() % (sizeof(values) / sizeof(values[0]))]);
    }
    for (int k = 0; k < 3; ++k) std::ofstream(paths[k]) << (k == f ? YAML::Dump(doc) : texts[k]);
    try {
      checkConfiguration(paths[2]);
      ++accepted;
    } catch (const std::invalid_argument& e) {
      ++rejected;
      const std::string m = e.what();
      EXPECT_TRUE(m.rfind(paths[0] + ": ", 0) == 0 || m.rfind(paths[1] + ": ", 0) == 0 ||
                  m.rfind(paths[2] + ": ", 0) == 0)
          << "mutation " << it << ": " << m;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "mutation " << it << " of file " << f << ": " << typeid(e).name() << ": " << e.what();
    }
  }
  EXPECT_GT(rejected, 75) << "most random mutations are errors";
  std::printf("mutations: %d accepted, %d rejected\n", accepted, rejected);
}
