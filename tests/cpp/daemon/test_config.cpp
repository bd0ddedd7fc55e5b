#include <gtest/gtest.h>
#include <sys/stat.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <functional>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <typeinfo>
#include <utility>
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

// Replace the first match of `pattern` in a configuration text and expect a load error (of the text as
// file `source`) that names the key and the problem.
void expectErrorIn(const std::string& base, const std::string& source, const std::string& pattern,
                   const std::string& replacement, const std::string& key, const std::string& problem) {
  const std::string text =
      std::regex_replace(base, std::regex(pattern), replacement, std::regex_constants::format_first_only);
  ASSERT_NE(text, base) << "pattern not found: " << pattern;
  try {
    loadDaemonConfigString(text, source, kConfig);
    FAIL() << "accepted: " << pattern << " -> " << replacement;
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(source + ": "), std::string::npos) << m;
    EXPECT_NE(m.find(key), std::string::npos) << m;
    EXPECT_NE(m.find(problem), std::string::npos) << m;
  }
}
// The same on the shipped single-vehicle configuration.
void expectError(const std::string& pattern, const std::string& replacement, const std::string& key,
                 const std::string& problem) {
  expectErrorIn(shipped(), "test.yaml", pattern, replacement, key, problem);
}
}  // namespace

TEST(DaemonConfig, ShippedConfigurationsLoad) {
  const DaemonConfig c = loadDaemonConfig(kConfig + "/uvmsd_single.yaml");
  EXPECT_EQ(c.rate_hz, 100.0);
  EXPECT_FALSE(c.lockstep);
  ASSERT_EQ(c.can.arms.size(), 1u);
  EXPECT_TRUE(c.can.arms[0].arm.empty()) << "can.arm: every joint of the model on one bus";
  EXPECT_EQ(c.can.arms[0].joints.size(), 7u);
  EXPECT_EQ(c.can.arms[0].joints[3].node_id, 4);
  EXPECT_EQ(c.can.thruster_node_ids.size(), 8u);
  EXPECT_EQ(c.can.arms[0].drives.bus, "socketcan:can0");
  EXPECT_NE(c.mission_file.find("mission_single.yaml"), std::string::npos);
  EXPECT_DOUBLE_EQ(c.core.period, 0.01);
  EXPECT_DOUBLE_EQ(c.core.navigation_timeout, 0.5);
  const DaemonConfig h = loadDaemonConfig(kConfig + "/uvmsd_hil.yaml");
  EXPECT_TRUE(h.lockstep);
  EXPECT_EQ(h.can.arms[0].drives.bus, "socketcan:vcan0");
}

std::string readFile(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// --check-config of a configuration text (mission path made absolute): "" when accepted, else the error.
std::string checkText(const std::string& text) {
  const std::string path = uvms::testing::tempPath("uvmsd_variant.yaml");
  {
    std::ofstream f(path);
    f << std::regex_replace(text, std::regex("mission: mission_"), "mission: " + kConfig + "/mission_");
  }
  try {
    checkConfiguration(path);
    return "";
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
}

// The same for the shipped dual-arm configuration, the first match of each pattern replaced.
std::string checkDualVariant(const std::vector<std::pair<std::string, std::string>>& edits) {
  std::string text = readFile(kConfig + "/uvmsd_dual.yaml");
  for (const auto& [pattern, replacement] : edits) {
    const std::string before = text;
    text =
        std::regex_replace(text, std::regex(pattern), replacement, std::regex_constants::format_first_only);
    EXPECT_NE(text, before) << "pattern not found: " << pattern;
  }
  return checkText(text);
}
std::string checkDualVariant(const std::string& pattern, const std::string& replacement) {
  return checkDualVariant({{pattern, replacement}});
}

void expectIn(const std::string& msg, const std::string& part) {
  EXPECT_NE(msg.find(part), std::string::npos) << "expected '" << part << "' in: " << msg;
}

TEST(DaemonConfig, DualArmConfigurationsHaveOneBusPerArm) {
  for (const char* f : {"uvmsd_dual.yaml", "uvmsd_dual_hil.yaml"}) {
    const DaemonConfig c = loadDaemonConfig(kConfig + "/" + f);
    ASSERT_EQ(c.can.arms.size(), 2u) << f;
    EXPECT_EQ(c.can.arms[0].arm, "a");
    EXPECT_EQ(c.can.arms[1].arm, "b");
    EXPECT_EQ(c.can.arms[1].key, "can.arms[1]");
    EXPECT_NE(c.can.arms[0].drives.bus, c.can.arms[1].drives.bus) << f;
    EXPECT_EQ(c.can.numJoints(), 14);
    const std::string s = checkConfiguration(kConfig + "/" + f);
    expectIn(s, "OK");
    expectIn(s, "14 joints on arm a: 7 on " + c.can.arms[0].drives.bus + ", arm b: 7 on " +
                    c.can.arms[1].drives.bus);
    expectIn(s, "8 thrusters");
  }
  EXPECT_TRUE(loadDaemonConfig(kConfig + "/uvmsd_dual_hil.yaml").lockstep);
}

TEST(DaemonConfig, PerArmBusesAreValidated) {
  // Separate buses may reuse node ids; one bus may not.
  EXPECT_EQ(checkDualVariant("node_id: 21,", "node_id: 1,"), "");
  expectIn(
      checkDualVariant({{"node_id: 21,", "node_id: 1,"}, {"bus: socketcan:can1", "bus: socketcan:can0"}}),
      "can.arms[1].joints[0].node_id: duplicate node id 1 on bus socketcan:can0");
  expectIn(checkDualVariant("- arm: b", "- arm: c"),
           "can.arms[1].arm: no arm 'c' in the vehicle file (arms: a, b)");
  expectIn(checkDualVariant("- arm: b", "- arm: a"), "can.arms[1].arm: arm 'a' listed twice");
  expectIn(checkDualVariant("        - \\{name: b_arm_joint7[^\\n]*\\n", ""),
           "can.arms[1].joints: 6 joints configured, arm 'b' of the mission model has 7");
  expectIn(checkDualVariant("    - arm: a", "    - arm: a\n      foo: 1"), "can.arms[0].foo: unknown key");
  expectIn(checkDualVariant("      bus: socketcan:can1\n", ""), "can.arms[1].bus: missing (required)");
  expectIn(checkDualVariant("  arms:", "  arm: {bus: socketcan:can0}\n  arms:"),
           "can.arms: give either can.arm");
  expectIn(checkDualVariant("  arms:", "  armz:"), "can.armz: unknown key");
  // Cut the text from `from` to the thruster section and put `with` there.
  auto cut = [](const std::string& from, const std::string& with) {
    std::string text = readFile(kConfig + "/uvmsd_dual.yaml");
    const auto b = text.find(from);
    return text.replace(b, text.find("  thrusters:") - b, with);
  };
  expectIn(checkText(cut("  arms:", "  arms: 3\n")), "can.arms: must be a non-empty list");
  // An arm left out: its joints would have no drives.
  expectIn(checkText(cut("    - arm: b", "")), "can.arms: arm 'b' of the vehicle file has no entry");
}

TEST(DaemonConfig, OneBusForBothArmsIsTheSingleArmForm) {
  // can.arm lists every joint of the model in its order: 7 drives do not cover the dual-arm mission,
  // 14 do (one bus with 14 nodes).
  std::string text = std::regex_replace(shipped(), std::regex("mission_single"), "mission_dual");
  expectIn(checkText(text), "can.arm.joints: 7 joints configured, the mission model has 14");
  std::string more;
  for (int k = 1; k <= 7; ++k)
    more += "      - {name: b_arm_joint" + std::to_string(k) + ", node_id: " + std::to_string(20 + k) +
            ", counts_per_rad: 10000, velocity_counts_per_rad_s: 10000}\n";
  text.insert(text.find("  thrusters:"), more);
  EXPECT_EQ(checkText(text), "");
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
  expectError("mode: monotonic", "mode: sundial", "clock.mode", "must be 'monotonic', 'utc' or 'lockstep'");
  expectError("mode: monotonic", "mode: lockstep\n  max_tick_step_s: 0", "clock.max_tick_step_s",
              "must be > 0");
  expectError("mode: monotonic", "mode: lockstep\n  max_tick_step_s: 3600", "clock.max_tick_step_s",
              "at most 60 s");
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

// ---- cooperation: section ----

namespace {
std::string shippedCoop() {
  return readFile(kConfig + "/uvmsd_coop.yaml");
}
void expectCoopError(const std::string& pattern, const std::string& replacement, const std::string& key,
                     const std::string& problem) {
  expectErrorIn(shippedCoop(), "coop.yaml", pattern, replacement, key, problem);
}
}  // namespace

TEST(DaemonConfig, CooperationSectionLoadsIntoTheAgentConfiguration) {
  const DaemonConfig c = loadDaemonConfig(kConfig + "/uvmsd_coop.yaml");
  ASSERT_TRUE(c.cooperation.enabled);
  EXPECT_EQ(c.cooperation.object, "BAR");
  EXPECT_EQ(c.cooperation.partners, std::vector<int>({2}));
  EXPECT_EQ(c.cooperation.agreement_delay, 1);
  EXPECT_TRUE(c.cooperation.has_goal);
  EXPECT_NEAR(c.cooperation.goal.translation().x(), 8.0, 1e-12);
  const uvms::coop::AgentConfig a = agentConfig(c);
  EXPECT_EQ(a.id, 1);
  EXPECT_EQ(a.partners, std::vector<int>({2}));
  EXPECT_DOUBLE_EQ(a.period, 0.01);
  EXPECT_EQ(a.agreement_delay, 1);
  EXPECT_DOUBLE_EQ(a.exchange_timeout, 0.5);
  EXPECT_EQ(a.policy.kind, uvms::coop::PolicyKind::Weighted);
  EXPECT_NE(a.mission_file.find("agent_coop.yaml"), std::string::npos);
  // The single-vehicle configurations have no cooperation.
  EXPECT_FALSE(loadDaemonConfig(kConfig + "/uvmsd_single.yaml").cooperation.enabled);
}

TEST(DaemonConfig, CheckConfigurationBuildsTheCooperativeAgent) {
  const std::string s = checkConfiguration(kConfig + "/uvmsd_coop.yaml");
  EXPECT_NE(s.find("OK"), std::string::npos) << s;
  EXPECT_NE(s.find("cooperating on BAR with 1 partner"), std::string::npos) << s;
}

TEST(DaemonConfig, CooperationErrorsNameTheKey) {
  expectCoopError("  law: constrained ", "  law: hybrid ", "cooperation.law", "hybrid");
  expectCoopError("  policy: weighted ", "  policy: median ", "cooperation.policy", "median");
  expectCoopError("  partners: \\[2\\]", "  partners: []", "cooperation.partners", "non-empty");
  expectCoopError("  partners: \\[2\\]", "  partners: [1]", "cooperation.partners[0]", "own agent_id");
  expectCoopError("  partners: \\[2\\]", "  partners: [2, 2]", "cooperation.partners[1]", "duplicate");
  expectCoopError("  partners: \\[2\\]", "  partners: [2, 3, 4, 5, 6, 7, 8, 9]", "cooperation.partners",
                  "at most 7");
  expectCoopError("  exchange_timeout_s: 0.5 ", "  exchange_timeout_s: 0.01 ",
                  "cooperation.exchange_timeout_s", "agreement_delay + 1");
  expectCoopError("  agreement_delay: 1 ", "  agreement_delay: 9 ", "cooperation.agreement_delay",
                  "must be in");
  expectCoopError("  mu0: 1.0e-3 ", "  mu0: -1 ", "cooperation.mu0", "> 0");
  expectCoopError("  object: BAR ", "  object: B-R ", "cooperation.object", "letters, digits");
  expectCoopError("  fade_time_s: 1.0 ", "  fade_time_s: .nan ", "cooperation.fade_time_s", "finite");
  expectCoopError("rpy_deg: \\[30.0, 0.0, 0.0\\]\\}", "rpy_deg: [30.0, 0.0]}", "cooperation.goal.rpy_deg",
                  "3 numbers");
  expectCoopError("position: \\[8.0, 5.0, 1.0\\]", "position: [20000.0, 5.0, 1.0]", "cooperation.goal",
                  "max_position_m");
  expectCoopError("  grasp_yaw_deg: 0.0 ", "  grasp_yaw_deg: 0.0 \n  gasp_yaw_deg: 0.0 ", "gasp_yaw_deg",
                  "unknown key");
  expectCoopError("(\ncooperation:)", "\npartners: [{agent_id: 2, channel: UVMS_STATE_2}]$1", "partners",
                  "not used with cooperation");
}

TEST(DaemonConfig, MorePartnersThanVehicleDistanceSlotsIsAnError) {
  // config/agent_coop.yaml's vehicle-distance task has two partner slots.
  std::string text = std::regex_replace(shippedCoop(), std::regex("  partners: \\[2\\]"),
                                        "  partners: [2, 3, 4]", std::regex_constants::format_first_only);
  const std::string path = uvms::testing::tempPath("uvmsd_coop_4.yaml");
  {
    std::ofstream f(path);
    f << std::regex_replace(text, std::regex("mission: agent_coop.yaml"),
                            "mission: " + kConfig + "/agent_coop.yaml");
  }
  try {
    checkConfiguration(path);
    FAIL() << "4 vehicles accepted with 2 vehicle-distance slots";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("partners"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, SecurityAndOperatingAreaLoad) {
  const DaemonConfig c = loadDaemonConfig(kConfig + "/uvmsd_single.yaml");
  EXPECT_EQ(c.security.key_file, kConfig + "/keys");
  EXPECT_TRUE(c.security.state_dir.empty()) << "default: the key file's directory, resolved at start";
  EXPECT_EQ(c.security.tag_bytes, 16);
  EXPECT_EQ(c.security.supervisor_id, kSupervisorId);
  EXPECT_EQ(c.security.clock_id, kClockId);
  EXPECT_EQ(c.security.navigation_id, kNavigationIdBase + 0);
  ASSERT_TRUE(c.operating_area.enabled);
  const double inside[3] = {8.0, 5.0, 1.0}, beyond[3] = {8.0, 5.0, 1e15}, nan[3] = {0.0, NAN, 0.0};
  EXPECT_TRUE(c.operating_area.contains(inside));
  EXPECT_FALSE(c.operating_area.contains(beyond));
  EXPECT_FALSE(c.operating_area.contains(nan));
  for (const char* f : {"uvmsd_hil.yaml", "uvmsd_dual.yaml", "uvmsd_dual_hil.yaml", "uvmsd_coop.yaml",
                        "uvmsd_coop_hil.yaml"}) {
    const DaemonConfig s = loadDaemonConfig(kConfig + "/" + f);
    EXPECT_FALSE(s.security.key_file.empty()) << f << ": every shipped configuration authenticates";
    EXPECT_TRUE(s.operating_area.enabled) << f;
  }
  EXPECT_EQ(loadDaemonConfig(kConfig + "/uvmsd_coop.yaml").security.navigation_id, kNavigationIdBase + 1);
}

TEST(DaemonConfig, SecurityErrorsNameTheKey) {
  expectError("tag_bytes: 16", "tag_bytes: 4", "security.tag_bytes", "must be in [8, 32]");
  expectError("key_file: keys", "key_file: \"\"", "security.key_file", "must not be empty");
  expectError("key_file: keys", "key_file: keys\n  key: 12", "security.key", "unknown key");
  expectError("  # supervisor_id: 131072", "  supervisor_id: 0", "security.supervisor_id", "equals agent_id");
  expectError("  # clock_id: 196608", "  clock_id: 131072", "security.", "equals");
  expectError("min: \\[-100.0, -100.0, -10.0\\]", "min: [-100.0, 200.0, -10.0]", "operating_area.max",
              "must exceed");
  expectError("max: \\[100.0, 100.0, 100.0\\]", "max: [100.0, 100.0, 20000]", "operating_area.max",
              "max_position_m");
  expectError("max: \\[100.0, 100.0, 100.0\\]", "max: [100.0, 100.0, 1e9]", "operating_area.max[2]",
              "must be in");
  expectError("  min: \\[-100.0, -100.0, -10.0\\][^\n]*\n", "", "operating_area.min", "missing");
  expectCoopError("goal: \\{position: \\[8.0, 5.0, 1.0\\]", "goal: {position: [8.0, 500.0, 1.0]",
                  "cooperation.goal", "outside operating_area");
}

// A configuration that could only run with --insecure does not pass --check-config (nor the unit's
// ExecStartPre): authentication is part of a valid vehicle configuration.
TEST(DaemonConfig, CheckConfigurationRequiresTheSecuritySection) {
  const std::string text =
      std::regex_replace(shipped(), std::regex("\nsecurity:[^\n]*\n(  [^\n]*\n|\\s+#[^\n]*\n)*"), "\n",
                         std::regex_constants::format_first_only);
  ASSERT_EQ(text.find("key_file"), std::string::npos);
  const std::string err = checkText(text);
  EXPECT_NE(err.find("security.key_file: missing"), std::string::npos) << err;
  EXPECT_NE(err.find("--insecure"), std::string::npos) << err;
  EXPECT_EQ(checkText(shipped()), "");
}

// cooperation.link: the delayed exchange of compact signed packets, timed for the profile by the same
// function as the simulator's (coop/link_setup.hpp), with one transport cycle between the daemons.
TEST(DaemonConfig, CooperationLinkGivesTheDelayedCompactExchange) {
  const std::string text = std::regex_replace(
      shippedCoop(), std::regex("  agreement_delay: 1 "),
      "  link: {profile: acoustic, latency_s: 0.5, url: \"udpm://239.255.77.10:7668?ttl=0\"}\n  #",
      std::regex_constants::format_first_only);
  DaemonConfig c = loadDaemonConfigString(text, "coop.yaml", kConfig);
  ASSERT_TRUE(c.cooperation.has_link);
  EXPECT_EQ(c.cooperation.link.profile, "acoustic");
  EXPECT_TRUE(c.cooperation.link.tdma);
  EXPECT_EQ(c.cooperation.link_url, "udpm://239.255.77.10:7668?ttl=0");
  const std::string keys = uvms::testing::tempPath("coop_link_keys");
  std::remove(keys.c_str());
  std::ofstream(keys) << "1 " << std::string(64, 'a') << "\n2 " << std::string(64, 'b') << "\n";
  chmod(keys.c_str(), 0600);
  c.security.key_file = keys;
  const std::map<std::uint32_t, uvms::crypto::KeyBytes> team = uvms::crypto::loadKeyFile(keys);
  const uvms::coop::AgentConfig a = agentConfig(c, &team);
  EXPECT_TRUE(a.delayed_exchange);
  EXPECT_TRUE(a.compact);
  EXPECT_EQ(a.agreement_delay, 100 + 1);  // LinkSetup.AcousticTdma... at 100 Hz, + 1 transport cycle
  EXPECT_EQ(a.max_packet_bytes, 28);
  EXPECT_TRUE(a.schedule.tdma);
  EXPECT_EQ(a.schedule.index, 0);  // agent 1 before agent 2
  EXPECT_EQ(a.schedule.count, 2);
  EXPECT_EQ(a.keys.size(), 2u);
  EXPECT_GT(a.exchange_timeout, 4.0);
  EXPECT_EQ(agentConfig(c).keys.size(), 2u);  // --check-config: placeholders, the key file not read
  // The partner's key missing: named.
  const std::map<std::uint32_t, uvms::crypto::KeyBytes> own = {{1, team.at(1)}};
  try {
    agentConfig(c, &own);
    FAIL() << "accepted a key file without the partner's key";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("no key for agent 2"), std::string::npos) << e.what();
  }
}

TEST(DaemonConfig, CooperationLinkErrorsNameTheKey) {
  expectCoopError("  agreement_delay: 1 ", "  agreement_delay: 1\n  link: {profile: acoustic}",
                  "cooperation.agreement_delay", "not used with link");
  expectCoopError("  agreement_delay: 1 ", "  link: {profile: sonar}\n  #", "cooperation.link.profile",
                  "sonar");
  expectCoopError("  agreement_delay: 1 ", "  link: {profile: tether, loss: 1.5}\n  #", "link", "loss");
  expectCoopError("  agreement_delay: 1 ", "  link: {profile: acoustic, bitrate_bps: 64}\n  #",
                  "cooperation.link.profile", "does not fit");
  expectCoopError("  agreement_delay: 1 ", "  link: {profile: tether, url: nowhere}\n  #",
                  "cooperation.link.url", "LCM provider URL");
  expectCoopError("  agreement_delay: 1 ", "  link: {profile: tether, rate: 5}\n  #", "cooperation.link.rate",
                  "unknown key");
}
