// The core configuration reader on its own: load-time checks (duplicate keys at every level, depth and
// alias-expansion bounds, syntax), typed reads with their bounds, and "FILE: KEY: problem" messages.
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "uvms/core/config_map.hpp"
#include "uvms/core/transform.hpp"

using namespace uvms;

namespace {

std::string loadError(const std::string& text) {
  try {
    loadYamlString(text, "f.yaml");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<accepted>";
}

// The error of reading `key` of the document `text` with `read`.
template <class F>
std::string readError(const std::string& text, F read) {
  try {
    ConfigMap m(loadYamlString(text, "f.yaml"), "f.yaml", "");
    read(m);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "<accepted>";
}

}  // namespace

TEST(ConfigMapLoad, DuplicateKeysAtEveryLevelNameKeyAndLines) {
  EXPECT_EQ(loadError("a: 1\nb: 2\n"), "<accepted>");
  EXPECT_EQ(loadError("a: 1\nb: 2\na: 3\n"), "f.yaml: a: duplicate key (lines 1 and 3)");
  EXPECT_EQ(loadError("s:\n  x: 1\n  x: 1\n"), "f.yaml: s.x: duplicate key (lines 2 and 3)");
  EXPECT_EQ(loadError("l:\n  - {p: 1, q: 2, p: 3}\n"), "f.yaml: l[0].p: duplicate key (lines 2 and 2)");
  EXPECT_EQ(loadError("l: [[{}, {z: 1, z: 2}]]\n"), "f.yaml: l[0][1].z: duplicate key (lines 1 and 1)");
  // The same key in different maps is fine.
  EXPECT_EQ(loadError("a: {x: 1}\nb: {x: 1}\n"), "<accepted>");
}

TEST(ConfigMapLoad, SyntaxDepthAndSizeBounds) {
  EXPECT_EQ(loadError("a: [1, 2\n").rfind("f.yaml: YAML syntax error", 0), 0u);
  EXPECT_EQ(loadError(std::string(60, '[') + std::string(60, ']')), "<accepted>");
  EXPECT_NE(loadError(std::string(70, '[') + std::string(70, ']')).find("nested deeper than 64 levels"),
            std::string::npos);
  EXPECT_EQ(loadError(std::string(200000, '[') + std::string(200000, ']')).rfind("f.yaml: ", 0), 0u);
  std::string bomb = "a0: &a0 [x, x, x, x, x, x, x, x, x, x]\n";
  for (int i = 1; i < 10; ++i) {
    const std::string p = "*a" + std::to_string(i - 1);
    bomb += "a" + std::to_string(i) + ": &a" + std::to_string(i) + " [" + p;
    for (int k = 0; k < 9; ++k) bomb += ", " + p;
    bomb += "]\n";
  }
  EXPECT_NE(loadError(bomb).find("document too large"), std::string::npos) << loadError(bomb);
  EXPECT_EQ(std::string(loadError("")), "<accepted>");  // an empty document loads; ConfigMap rejects it
  EXPECT_EQ(readError("", [](ConfigMap&) {}), "f.yaml: <document>: expected a map, got null");
  try {
    loadYamlFile("/nonexistent/x.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_STREQ(e.what(), "/nonexistent/x.yaml: cannot open file");
  }
}

TEST(ConfigMapRead, NumbersAreFiniteAndNotAbsurd) {
  auto num = [](const std::string& v) {
    return readError("k: " + v + "\n", [](ConfigMap& m) { m.getDouble("k", 0.0); });
  };
  EXPECT_EQ(num("1.5"), "<accepted>");
  EXPECT_EQ(num("1e9"), "<accepted>");
  EXPECT_EQ(num(".nan"), "f.yaml: k: must be finite (got nan)");
  EXPECT_EQ(num(".inf"), "f.yaml: k: must be finite (got inf)");
  EXPECT_EQ(num("-.inf"), "f.yaml: k: must be finite (got -inf)");
  EXPECT_EQ(num("1e300"), "f.yaml: k: absurd value 1e+300 (every number must be within +-1e+09)");
  EXPECT_EQ(num("-2e9"), "f.yaml: k: absurd value -2e+09 (every number must be within +-1e+09)");
  EXPECT_EQ(num("1e400"), "f.yaml: k: expected a number, got a scalar '1e400'");
  EXPECT_EQ(num("fast"), "f.yaml: k: expected a number, got a scalar 'fast'");
  EXPECT_EQ(num("[1]"), "f.yaml: k: expected a number, got a list");
  EXPECT_EQ(readError("v: [1, .nan]\n", [](ConfigMap& m) { m.getVector("v", 2, Vector()); }),
            "f.yaml: v[1]: must be finite (got nan)");
  EXPECT_EQ(readError("v: [1, 1e20]\n", [](ConfigMap& m) { m.getVector("v", -1, Vector()); }),
            "f.yaml: v[1]: absurd value 1e+20 (every number must be within +-1e+09)");
}

TEST(ConfigMapRead, PosesPositionsAnglesAndMatrices) {
  Isometry T = Isometry::Identity();
  EXPECT_EQ(readError("g: {position: [1, 2, 3], rpy_deg: [30, 0, 0]}\n",
                      [&](ConfigMap& m) { T = m.getPose("g", Isometry::Identity()); }),
            "<accepted>");
  EXPECT_TRUE(T.isApprox(makeTransform(Vector3(1, 2, 3), Vector3(M_PI / 6, 0, 0)), 1e-15));
  auto pose = [](const std::string& g) {
    return readError("g: " + g + "\n", [](ConfigMap& m) { m.getPose("g", Isometry::Identity()); });
  };
  EXPECT_EQ(pose("{position: [1e300, 0, 0]}"),
            "f.yaml: g.position[0]: absurd value 1e+300 (every number must be within +-1e+09)");
  EXPECT_EQ(pose("{position: [0, 2e5, 0]}"),
            "f.yaml: g.position[1]: must be in [-100000, 100000] (got 200000)");
  EXPECT_EQ(pose("{rpy_deg: [0, 0, 400]}"), "f.yaml: g.rpy_deg[2]: must be in [-360, 360] (got 400)");
  EXPECT_EQ(pose("{rpy: [7, 0, 0]}"), "f.yaml: g.rpy[0]: must be in [-6.28319, 6.28319] (got 7)");
  EXPECT_EQ(pose("{rpy: [0, 0, 0], rpy_deg: [0, 0, 0]}"),
            "f.yaml: g.rpy: give either rpy or rpy_deg, not both");
  EXPECT_EQ(pose("{xyz: [0, 0, 0]}"), "f.yaml: g.xyz: unknown key");
  Matrix M;
  EXPECT_EQ(readError("i: [[1, 2], [3, 4]]\n", [&](ConfigMap& m) { M = m.requireMatrix("i", 2, 2); }),
            "<accepted>");
  EXPECT_EQ(M(1, 0), 3.0);
  EXPECT_EQ(readError("i: [1, 2]\n", [](ConfigMap& m) { m.requireMatrix("i", 2, 2); }),
            "f.yaml: i[0]: expected a list of numbers, got a scalar '1'");
  EXPECT_EQ(readError("i: [[1, 2]]\n", [](ConfigMap& m) { m.requireMatrix("i", 2, 2); }),
            "f.yaml: i: expected a 2x2 matrix (a list of 2 rows), got 1 rows");
  EXPECT_EQ(readError("i: [[1, 2], [3]]\n", [](ConfigMap& m) { m.requireMatrix("i", 2, 2); }),
            "f.yaml: i[1]: expected 2 numbers, got 1");
}

TEST(ConfigMapRead, KeysAreCheckedAndNamedWithTheirPath) {
  EXPECT_EQ(readError("a: {b: {c: 1, d: 2}}\n",
                      [](ConfigMap& m) {
                        ConfigMap a = m.child("a");
                        ConfigMap b = a.child("b");
                        b.getInt("c", 0);
                        b.finish();
                      }),
            "f.yaml: a.b.d: unknown key");
  EXPECT_EQ(readError("x: 1\nyy: 2\n",
                      [](ConfigMap& m) {
                        m.checkKeys({"x", "y"});
                      }),
            "f.yaml: yy: unknown key (allowed: x, y)");
  EXPECT_EQ(readError("x: 1\n", [](ConfigMap& m) { m.requireString("name"); }),
            "f.yaml: name: missing required key (a string)");
  EXPECT_EQ(readError("l: [{a: 1}, 3]\n", [](ConfigMap& m) { m.childList("l"); }),
            "f.yaml: l[1]: expected a map, got a scalar '3'");
  EXPECT_EQ(readError("n: 2.5\n", [](ConfigMap& m) { m.getInt("n", 0); }),
            "f.yaml: n: expected an integer, got a scalar '2.5'");
  EXPECT_EQ(readError("b: maybe\n", [](ConfigMap& m) { m.getBool("b", false); }),
            "f.yaml: b: expected true or false, got a scalar 'maybe'");
  EXPECT_EQ(readError("n: 120\n", [](ConfigMap& m) { m.checkRange("n", m.getInt("n", 0), 1, 99); }),
            "f.yaml: n: must be in [1, 99] (got 120)");
  EXPECT_EQ(configDirOf("/a/b/c.yaml"), "/a/b");
  EXPECT_EQ(configDirOf("c.yaml"), ".");
  EXPECT_EQ(configDirOf("/c.yaml"), "/");
}
