// Strict YAML reader (see config_map.hpp).
#include "uvms/core/config_map.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "uvms/core/transform.hpp"

namespace uvms {

namespace {
std::string describe(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "a scalar '" + n.Scalar() + "'";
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

// Walks the whole document once after parsing: yaml-cpp keeps both entries of a duplicated key and
// operator[] silently returns the first, so duplicates are found here. The walk is bounded in depth
// and in visited nodes (an alias-expansion bomb is a hostile configuration, not a long wait).
struct DocumentCheck {
  const std::string& file;
  long visited = 0;

  [[noreturn]] void fail(const std::string& path, const std::string& problem) const {
    throw ConfigError(file + ": " + (path.empty() ? std::string("<document>") : path) + ": " + problem);
  }
  void walk(const YAML::Node& n, const std::string& path, int depth) {
    if (++visited > kConfigMaxNodes)
      fail(path, "document too large (more than " + std::to_string(kConfigMaxNodes) +
                     " nodes after alias expansion)");
    if (depth > kConfigMaxDepth)
      fail(path, "nested deeper than " + std::to_string(kConfigMaxDepth) + " levels");
    if (n.IsSequence()) {
      for (std::size_t i = 0; i < n.size(); ++i) walk(n[i], path + "[" + std::to_string(i) + "]", depth + 1);
    } else if (n.IsMap()) {
      std::map<std::string, int> seen;  // key -> line (1-based)
      for (auto it = n.begin(); it != n.end(); ++it) {
        const std::string k = it->first.IsScalar() ? it->first.Scalar() : std::string("<complex key>");
        const std::string kp = path.empty() ? k : path + "." + k;
        const int line = it->first.Mark().line + 1;
        const auto ins = seen.emplace(k, line);
        if (!ins.second)
          fail(kp, "duplicate key (lines " + std::to_string(ins.first->second) + " and " +
                       std::to_string(line) + ")");
        walk(it->second, kp, depth + 1);
      }
    }
  }
};

YAML::Node checked(YAML::Node root, const std::string& source) {
  DocumentCheck c{source};
  c.walk(root, "", 0);
  return root;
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
  if (!std::isfinite(v)) c.fail(key, "must be finite (got " + num(v) + ")");
  if (std::fabs(v) > kConfigMaxMagnitude)
    c.fail(key,
           "absurd value " + num(v) + " (every number must be within +-" + num(kConfigMaxMagnitude) + ")");
  return v;
}

double ConfigMap::getDouble(const std::string& key, double def) {
  YAML::Node n = get(key);
  if (!n) return def;
  return scalarDouble(*this, key, n);
}

double ConfigMap::requireDouble(const std::string& key) {
  if (!has(key)) fail(key, "missing required key (a number)");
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
  if (!has(key)) fail(key, "missing required key (an integer)");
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
  if (!has(key)) fail(key, "missing required key (a string)");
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
  if (!has(key)) fail(key, "missing required key (a list of strings)");
  return getStringList(key, {});
}

Vector ConfigMap::getVector(const std::string& key, int size, const Vector& def) {
  YAML::Node n = get(key);
  if (!n) return def;
  if (!n.IsSequence()) fail(key, "expected a list of numbers, got " + describe(n));
  if (size >= 0 && static_cast<int>(n.size()) != size)
    fail(key, "expected " + std::to_string(size) + " numbers, got " + std::to_string(n.size()));
  Vector v(static_cast<Eigen::Index>(n.size()));
  for (std::size_t i = 0; i < n.size(); ++i)
    v(static_cast<Eigen::Index>(i)) = scalarDouble(*this, key + "[" + std::to_string(i) + "]", n[i]);
  return v;
}

Vector ConfigMap::requireVector(const std::string& key, int size) {
  if (!has(key)) fail(key, "missing required key (a list of " + std::to_string(size) + " numbers)");
  return getVector(key, size, Vector());
}

Matrix ConfigMap::requireMatrix(const std::string& key, int rows, int cols) {
  if (!has(key)) fail(key, "missing required key (a list of " + std::to_string(rows) + " rows)");
  YAML::Node n = get(key);
  const std::string shape = std::to_string(rows) + "x" + std::to_string(cols);
  if (!n.IsSequence() || static_cast<int>(n.size()) != rows)
    fail(key, "expected a " + shape + " matrix (a list of " + std::to_string(rows) + " rows), got " +
                  (n.IsSequence() ? std::to_string(n.size()) + " rows" : describe(n)));
  Matrix m(rows, cols);
  for (int i = 0; i < rows; ++i) {
    const std::string k = key + "[" + std::to_string(i) + "]";
    const YAML::Node row = n[static_cast<std::size_t>(i)];
    if (!row.IsSequence()) fail(k, "expected a list of numbers, got " + describe(row));
    if (static_cast<int>(row.size()) != cols)
      fail(k, "expected " + std::to_string(cols) + " numbers, got " + std::to_string(row.size()));
    for (int j = 0; j < cols; ++j)
      m(i, j) = scalarDouble(*this, k + "[" + std::to_string(j) + "]", row[static_cast<std::size_t>(j)]);
  }
  return m;
}

Vector3 ConfigMap::getPosition(const std::string& key, const Vector3& def) {
  if (!has(key)) return def;
  const Vector3 p = getVector(key, 3, Vector());
  for (int i = 0; i < 3; ++i)
    checkRange(key + "[" + std::to_string(i) + "]", p[i], -kConfigMaxPosition, kConfigMaxPosition);
  return p;
}

Vector3 ConfigMap::getRpy(const std::string& key, const Vector3& def) {
  if (!has(key)) return def;
  const Vector3 a = getVector(key, 3, Vector());
  for (int i = 0; i < 3; ++i)
    checkRange(key + "[" + std::to_string(i) + "]", a[i], -kConfigMaxAngle, kConfigMaxAngle);
  return a;
}

Isometry ConfigMap::getPose(const std::string& key, const Isometry& def) {
  if (!has(key)) return def;
  ConfigMap p = child(key);
  const Vector3 xyz = p.getPosition("position", Vector3::Zero());
  Vector3 rpy = Vector3::Zero();
  if (p.has("rpy_deg") && p.has("rpy")) p.fail("rpy", "give either rpy or rpy_deg, not both");
  if (p.has("rpy_deg")) {
    const Vector3 deg = p.getVector("rpy_deg", 3, Vector());
    for (int i = 0; i < 3; ++i) p.checkRange("rpy_deg[" + std::to_string(i) + "]", deg[i], -360.0, 360.0);
    rpy = deg * (M_PI / 180.0);
  }
  if (p.has("rpy")) rpy = p.getRpy("rpy", Vector3::Zero());
  p.finish();
  return makeTransform(xyz, rpy);
}

void ConfigMap::checkPositive(const std::string& key, double v) const {
  if (!(v > 0.0)) fail(key, "must be > 0 (got " + num(v) + ")");
}

void ConfigMap::checkNonNegative(const std::string& key, double v) const {
  if (!(v >= 0.0)) fail(key, "must be >= 0 (got " + num(v) + ")");
}

void ConfigMap::checkRange(const std::string& key, double v, double lo, double hi) const {
  if (!(v >= lo && v <= hi)) fail(key, "must be in [" + num(lo) + ", " + num(hi) + "] (got " + num(v) + ")");
}

ConfigMap ConfigMap::child(const std::string& key) {
  YAML::Node n = get(key);
  if (!n) fail(key, "missing required key (a map)");
  if (!n.IsMap()) fail(key, "expected a map, got " + describe(n));
  return ConfigMap(n, file_, keyPath(key));
}

std::vector<ConfigMap> ConfigMap::childList(const std::string& key) {
  YAML::Node n = get(key);
  if (!n) fail(key, "missing required key (a list)");
  if (!n.IsSequence()) fail(key, "expected a list, got " + describe(n));
  std::vector<ConfigMap> out;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const std::string k = keyPath(key) + "[" + std::to_string(i) + "]";
    if (!n[i].IsMap()) throw ConfigError(file_ + ": " + k + ": expected a map, got " + describe(n[i]));
    out.emplace_back(n[i], file_, k);
  }
  return out;
}

void ConfigMap::checkKeys(const std::vector<std::string>& allowed) const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string k = it->first.Scalar();
    if (std::find(allowed.begin(), allowed.end(), k) != allowed.end()) continue;
    std::string list;
    for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
    fail(k, "unknown key (allowed: " + list + ")");
  }
}

void ConfigMap::finish() const {
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string k = it->first.Scalar();
    if (used_.count(k) == 0) fail(k, "unknown key");
  }
}

YAML::Node loadYamlString(const std::string& text, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": YAML syntax error: " + e.what());
  }
  return checked(root, source);
}

YAML::Node loadYamlFile(const std::string& file) {
  std::ifstream in(file);
  if (!in) throw ConfigError(file + ": cannot open file");
  std::stringstream ss;
  ss << in.rdbuf();
  return loadYamlString(ss.str(), file);
}

std::string configDirOf(const std::string& file) {
  const auto p = file.find_last_of('/');
  return p == std::string::npos ? std::string(".") : p == 0 ? std::string("/") : file.substr(0, p);
}

}  // namespace uvms
