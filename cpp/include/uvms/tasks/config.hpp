// Strict YAML reading for task, level, action and mission configuration. Every accessor records the
// key it read; finish() rejects every key that was not read (typos never pass silently). All errors
// throw ConfigError (a std::invalid_argument) whose message names the file, the key path and the problem:
//   "<file>: tasks[2].band: must be > 0 (got -0.1)".
#pragma once
#include <yaml-cpp/yaml.h>

#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include "uvms/core/types.hpp"

namespace uvms::tasks {

class ConfigError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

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
  // Pose given as {position: [x,y,z], rpy_deg: [r,p,y]} (or rpy: radians); Z-Y-X convention.
  Isometry getPose(const std::string& key, const Isometry& def);

  // Range checks (each names key and value on failure).
  void checkPositive(const std::string& key, double v) const;
  void checkNonNegative(const std::string& key, double v) const;

  ConfigMap child(const std::string& key);                   // required sub-map
  std::vector<ConfigMap> childList(const std::string& key);  // required sequence of maps
  YAML::Node raw(const std::string& key);                    // marks key as read

  // Throws on the first key of the map that was never read.
  void finish() const;

 private:
  YAML::Node get(const std::string& key);
  YAML::Node node_;
  std::string file_, path_;
  std::set<std::string> used_;
};

// Loads a YAML file; throws ConfigError naming the file on I/O or syntax errors.
YAML::Node loadYamlFile(const std::string& file);

}  // namespace uvms::tasks
