// The one strict YAML configuration reader of the project (every configuration file goes through it;
// config/README.md lists the files and their schemas).
//
// Loading (loadYamlFile / loadYamlString) rejects YAML syntax errors, duplicate keys in any map (YAML
// would silently keep one of them), documents nested deeper than kConfigMaxDepth and alias expansions
// beyond kConfigMaxNodes nodes. A ConfigMap then reads one map: every accessor records the key it read
// and finish() rejects every key that was not read (typos never pass silently). Every number read must
// be finite and at most kConfigMaxMagnitude in magnitude (a larger value is a typing error in SI units,
// never a parameter); positions and angles have their own bounds below.
//
// All errors throw ConfigError (a std::invalid_argument) whose message names the file, the key path and
// the problem: "<file>: tasks[2].band: must be > 0 (got -0.1)".
#pragma once
#include <yaml-cpp/yaml.h>

#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "uvms/core/types.hpp"

namespace uvms {

class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

inline constexpr double kConfigMaxMagnitude = 1e9;            // any number read
inline constexpr double kConfigMaxPosition = 1e5;             // m: positions (100 km is beyond any mission)
inline constexpr double kConfigMaxAngle = 6.283185307179586;  // rad: |roll|, |pitch|, |yaw| <= 2 pi
inline constexpr int kConfigMaxDepth = 64;                    // nesting of maps and lists
inline constexpr long kConfigMaxNodes = 1000000;              // nodes visited, aliases expanded

class ConfigMap {
 public:
  // node must be a YAML map; path is the key path of node inside file ("" for the document root).
  ConfigMap(YAML::Node node, std::string file, std::string path);

  bool has(const std::string& key) const;
  const std::string& file() const noexcept { return file_; }
  const std::string& path() const noexcept { return path_; }
  std::string keyPath(const std::string& key) const;  // "tasks[2].band"

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const;
  [[noreturn]] void failHere(const std::string& problem) const;  // about the map itself

  double getDouble(const std::string& key, double def);
  double requireDouble(const std::string& key);
  int getInt(const std::string& key, int def);
  int requireInt(const std::string& key);
  bool getBool(const std::string& key, bool def);
  std::string getString(const std::string& key, const std::string& def);
  std::string requireString(const std::string& key);
  std::vector<std::string> getStringList(const std::string& key, const std::vector<std::string>& def);
  std::vector<std::string> requireStringList(const std::string& key);
  // Numeric list; size < 0 accepts any size.
  Vector getVector(const std::string& key, int size, const Vector& def);
  Vector requireVector(const std::string& key, int size);
  // Required rows x cols matrix written as a list of rows (lists of numbers).
  Matrix requireMatrix(const std::string& key, int rows, int cols);
  // Three coordinates [m], each within +-kConfigMaxPosition.
  Vector3 getPosition(const std::string& key, const Vector3& def);
  // Roll, pitch, yaw [rad], each within +-kConfigMaxAngle.
  Vector3 getRpy(const std::string& key, const Vector3& def);
  // Pose given as {position: [x,y,z], rpy_deg: [r,p,y]} (or rpy: radians); Z-Y-X convention.
  Isometry getPose(const std::string& key, const Isometry& def);

  // Range checks (each names key and value on failure).
  void checkPositive(const std::string& key, double v) const;
  void checkNonNegative(const std::string& key, double v) const;
  void checkRange(const std::string& key, double v, double lo, double hi) const;  // lo <= v <= hi

  ConfigMap child(const std::string& key);                   // required sub-map
  std::vector<ConfigMap> childList(const std::string& key);  // required sequence of maps
  YAML::Node raw(const std::string& key);                    // marks key as read

  // Up-front check that every key of the map is one of `allowed` (a misspelt section is then reported as
  // unknown before its absence is): "unknown key (allowed: a, b, c)".
  void checkKeys(const std::vector<std::string>& allowed) const;
  // Throws on the first key of the map that was never read.
  void finish() const;

 private:
  YAML::Node get(const std::string& key);
  YAML::Node node_;
  std::string file_, path_;
  std::set<std::string> used_;
};

// Loads a YAML file / text (`source` names it in messages) and checks it as described above; throws
// ConfigError naming the file on I/O or syntax errors, duplicate keys and oversized documents.
YAML::Node loadYamlFile(const std::string& file);
YAML::Node loadYamlString(const std::string& text, const std::string& source);

// The directory of a file path ("." if none): relative paths inside a configuration resolve against it.
std::string configDirOf(const std::string& file);

}  // namespace uvms
