// Strict YAML reader (see config.hpp).
#include "uvms/tasks/config.hpp"

#include <cmath>
#include <fstream>
#include <sstream>

#include "uvms/model/lie.hpp"

namespace uvms::tasks {

namespace {
std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "'" + n.Scalar() + "'";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "nothing";
  }
}
std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
}  // namespace

ConfigMap::ConfigMap(YAML::Node node, std::string file, std::string path)
    : node_(std::move(node)), file_(std::move(file)), path_(std::move(path)) {
  if (!node_.IsMap()) failHere("expected a map, got " + describe(node_));
}

bool ConfigMap::has(const std::string& key) const {
  const YAML::Node& n = node_;
  return static_cast<bool>(n[key]);
}

std::string ConfigMap::keyPath(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

void ConfigMap::fail(const std::string& key, const std::string& problem) const {
  throw ConfigError(file_ + ": " + keyPath(key) + ": " + problem);
}

void ConfigMap::failHere(const std::string& problem) const {
  throw ConfigError(file_ + ": " + (path_.empty() ? std::string("<document>") : path_) + ": " + problem);
}

YAML::Node ConfigMap::get(const std::string& key) {
  used_.insert(key);
  const YAML::Node& n = node_;
  return n[key];
}

YAML::Node ConfigMap::raw(const std::string& key) {
  return get(key);
}

static double scalarDouble(const ConfigMap& c, const std::string& key, const YAML::Node& n) {
  if (!n.IsScalar()) c.fail(key, "expected a number, got " + describe(n));
  double v = 0.0;
  try {
    v = n.as<double>();
  } catch (const YAML::Exception&) {
    c.fail(key, "expected a number, got " + describe(n));
  }
  if (std::isnan(v)) c.fail(key, "must not be NaN");
  return v;
}

double ConfigMap::getDouble(const std::string& key, double def) {
  YAML::Node n = get(key);
  if (!n) return def;
  return scalarDouble(*this, key, n);
}

double ConfigMap::requireDouble(const std::string& key) {
  if (!has(key)) fail(key, "missing (required number)");
  return getDouble(key, 0.0);
}

int ConfigMap::getInt(const std::string& key, int def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsScalar()) fail(key, "expected an integer, got " + describe(n));
  try {
    return n.as<int>();
  } catch (const YAML::Exception&) {
    fail(key, "expected an integer, got " + describe(n));
  }
}

int ConfigMap::requireInt(const std::string& key) {
  if (!has(key)) fail(key, "missing (required integer)");
  return getInt(key, 0);
}

bool ConfigMap::getBool(const std::string& key, bool def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsScalar()) fail(key, "expected true or false, got " + describe(n));
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(key, "expected true or false, got " + describe(n));
  }
}

std::string ConfigMap::getString(const std::string& key, const std::string& def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsScalar()) fail(key, "expected a string, got " + describe(n));
  return n.Scalar();
}

std::string ConfigMap::requireString(const std::string& key) {
  if (!has(key)) fail(key, "missing (required string)");
  return getString(key, "");
}

std::vector<std::string> ConfigMap::getStringList(const std::string& key,
                                                  const std::vector<std::string>& def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsSequence()) fail(key, "expected a list of strings, got " + describe(n));
  std::vector<std::string> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsScalar())
      fail(key, "entry " + std::to_string(i) + ": expected a string, got " + describe(n[i]));
    out.push_back(n[i].Scalar());
  }
  return out;
}

std::vector<std::string> ConfigMap::requireStringList(const std::string& key) {
  if (!has(key)) fail(key, "missing (required list of strings)");
  return getStringList(key, {});
}

Vector ConfigMap::getVector(const std::string& key, int size, const Vector& def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsSequence()) fail(key, "expected a list of numbers, got " + describe(n));
  if (size >= 0 && static_cast<int>(n.size()) != size)
    fail(key, "expected " + std::to_string(size) + " numbers, got " + std::to_string(n.size()));
  Vector v(static_cast<Eigen::Index>(n.size()));
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string k = key + "[" + std::to_string(i) + "]";
    v(static_cast<Eigen::Index>(i)) = scalarDouble(*this, k, n[i]);
    if (!std::isfinite(v(static_cast<Eigen::Index>(i)))) fail(k, "must be finite");
  }
  return v;
}

Vector ConfigMap::requireVector(const std::string& key, int size) {
  if (!has(key)) fail(key, "missing (required list of " + std::to_string(size) + " numbers)");
  return getVector(key, size, Vector());
}

Isometry ConfigMap::getPose(const std::string& key, const Isometry& def) {
  if (!has(key)) return def;
  ConfigMap p = child(key);
  Vector3 xyz = p.getVector("position", 3, Vector3::Zero());
  Vector3 rpy = Vector3::Zero();
  if (p.has("rpy_deg") && p.has("rpy")) p.fail("rpy", "give either rpy or rpy_deg, not both");
  if (p.has("rpy_deg")) rpy = p.getVector("rpy_deg", 3, Vector3::Zero()) * (M_PI / 180.0);
  if (p.has("rpy")) rpy = p.getVector("rpy", 3, Vector3::Zero());
  p.finish();
  return makeTransform(xyz, rpy);
}

void ConfigMap::checkPositive(const std::string& key, double v) const {
  if (!(v > 0.0)) fail(key, "must be > 0 (got " + num(v) + ")");
}

void ConfigMap::checkNonNegative(const std::string& key, double v) const {
  if (!(v >= 0.0)) fail(key, "must be >= 0 (got " + num(v) + ")");
}

ConfigMap ConfigMap::child(const std::string& key) {
  YAML::Node n = get(key);
  if (!n) fail(key, "missing (required map)");
  if (!n.IsMap()) fail(key, "expected a map, got " + describe(n));
  return ConfigMap(n, file_, keyPath(key));
}

std::vector<ConfigMap> ConfigMap::childList(const std::string& key) {
  YAML::Node n = get(key);
  if (!n) fail(key, "missing (required list)");
  if (!n.IsSequence()) fail(key, "expected a list, got " + describe(n));
  std::vector<ConfigMap> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string k = keyPath(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) throw ConfigError(file_ + ": " + k + ": expected a map, got " + describe(n[i]));
    out.emplace_back(n[i], file_, k);
  }
  return out;
}

void ConfigMap::finish() const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string k = it->first.Scalar();
    if (used_.count(k) == 0) fail(k, "unknown key");
  }
}

YAML::Node loadYamlFile(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file + ": cannot open file");
  try {
    return YAML::Load(in);
  } catch (const YAML::Exception& e) {
    throw ConfigError(file + ": YAML syntax error: " + e.what());
  }
}

}  // namespace uvms::tasks
