#include "uvms/vehicle/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

namespace uvms::vehicle {
namespace {

struct Reader {
  std::string src;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::invalid_argument(src + ": " + key + ": " + what);
  }
  YAML::Node need(const YAML::Node& n, const std::string& key, const char* k) const {
    if (!n[k]) fail(key.empty() ? k : key + "." + k, "missing");
    return n[k];
  }
  double num(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(key, "expected a number");
    try {
      const double v = n.as<double>();
      if (!std::isfinite(v)) fail(key, "must be finite");
      return v;
    } catch (const YAML::Exception&) {
      fail(key, "expected a number, got '" + n.Scalar() + "'");
    }
  }
  std::vector<double> list(const YAML::Node& n, const std::string& key, std::size_t want = 0) const {
    if (!n.IsSequence()) fail(key, "expected a list of numbers");
    if (want != 0 && n.size() != want)
      fail(key, "expected " + std::to_string(want) + " numbers, got " + std::to_string(n.size()));
    std::vector<double> v;
    for (std::size_t i = 0; i < n.size(); ++i) v.push_back(num(n[i], key + "[" + std::to_string(i) + "]"));
    return v;
  }
  Vector3 vec3(const YAML::Node& n, const std::string& key) const {
    const auto v = list(n, key, 3);
    return Vector3(v[0], v[1], v[2]);
  }
  Vector6 vec6(const YAML::Node& n, const std::string& key) const {
    const auto v = list(n, key, 6);
    Vector6 r;
    for (int i = 0; i < 6; ++i) r[i] = v[static_cast<std::size_t>(i)];
    return r;
  }
  void keys(const YAML::Node& n, const std::string& key, const std::set<std::string>& allowed) const {
    if (!n.IsMap()) fail(key, "expected a map");
    for (const auto& kv : n) {
      const std::string k = kv.first.as<std::string>();
      if (!allowed.count(k)) fail(key + "." + k, "unknown key");
    }
  }
};

VehicleActuationConfig load(const YAML::Node& root, const std::string& src) {
  Reader r{src};
  if (!root.IsMap()) r.fail("(root)", "expected a map");
  VehicleActuationConfig out;

  const YAML::Node ts = r.need(root, "", "thrusters");
  if (!ts.IsSequence() || ts.size() == 0) r.fail("thrusters", "expected a non-empty list");
  for (std::size_t i = 0; i < ts.size(); ++i) {
    const std::string key = "thrusters[" + std::to_string(i) + "]";
    const YAML::Node t = ts[i];
    r.keys(t, key,
           {"name", "position", "direction", "max_thrust_forward", "max_thrust_reverse", "time_constant",
            "curve"});
    ThrusterSpec s;
    s.name = r.need(t, key, "name").as<std::string>();
    s.position = r.vec3(r.need(t, key, "position"), key + ".position");
    s.direction = r.vec3(r.need(t, key, "direction"), key + ".direction");
    if (!(s.direction.norm() > 1e-9)) r.fail(key + ".direction", "must be non-zero");
    s.max_forward_thrust = r.num(r.need(t, key, "max_thrust_forward"), key + ".max_thrust_forward");
    s.max_reverse_thrust = r.num(r.need(t, key, "max_thrust_reverse"), key + ".max_thrust_reverse");
    if (t["time_constant"]) s.time_constant = r.num(t["time_constant"], key + ".time_constant");
    const YAML::Node c = r.need(t, key, "curve");
    r.keys(c, key + ".curve", {"speed", "thrust"});
    s.curve_speed = r.list(r.need(c, key + ".curve", "speed"), key + ".curve.speed");
    s.curve_thrust = r.list(r.need(c, key + ".curve", "thrust"), key + ".curve.thrust");
    out.layout.thrusters.push_back(std::move(s));
  }
  try {
    out.layout.finalise("thrusters");
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(src + ": " + e.what());
  }

  const YAML::Node d = r.need(root, "", "dynamics");
  const double mass = r.num(r.need(d, "dynamics", "mass"), "dynamics.mass");
  if (!(mass > 0.0)) r.fail("dynamics.mass", "must be > 0");
  const YAML::Node in = r.need(d, "dynamics", "inertia");
  if (!in.IsSequence() || in.size() != 3) r.fail("dynamics.inertia", "expected a 3x3 matrix (3 rows)");
  Vector3 inertia_diag;
  for (int i = 0; i < 3; ++i) {
    const auto row =
        r.list(in[static_cast<std::size_t>(i)], "dynamics.inertia[" + std::to_string(i) + "]", 3);
    inertia_diag[i] = row[static_cast<std::size_t>(i)];
    if (!(inertia_diag[i] > 0.0))
      r.fail("dynamics.inertia[" + std::to_string(i) + "]", "diagonal must be > 0");
  }
  Vector6 added = Vector6::Zero();
  if (d["added_mass"]) added = r.vec6(d["added_mass"], "dynamics.added_mass");
  VelocityControllerConfig& vc = out.controller;
  vc.linear_damping = r.vec6(r.need(d, "dynamics", "linear_damping"), "dynamics.linear_damping");
  vc.quadratic_damping = r.vec6(r.need(d, "dynamics", "quadratic_damping"), "dynamics.quadratic_damping");
  for (int i = 0; i < 6; ++i) {
    if (added[i] < 0.0) r.fail("dynamics.added_mass[" + std::to_string(i) + "]", "must be >= 0");
    if (vc.linear_damping[i] < 0.0)
      r.fail("dynamics.linear_damping[" + std::to_string(i) + "]", "must be >= 0");
    if (vc.quadratic_damping[i] < 0.0)
      r.fail("dynamics.quadratic_damping[" + std::to_string(i) + "]", "must be >= 0");
  }
  Vector6 M;
  M << mass + added[0], mass + added[1], mass + added[2], inertia_diag[0] + added[3],
      inertia_diag[1] + added[4], inertia_diag[2] + added[5];

  double w = kDefaultVelocityBandwidth;
  const YAML::Node v = root["velocity_controller"];
  if (v) r.keys(v, "velocity_controller", {"kp", "ki", "integral_limit", "bandwidth", "max_dt"});
  if (v && v["bandwidth"]) {
    w = r.num(v["bandwidth"], "velocity_controller.bandwidth");
    if (!(w > 0.0)) r.fail("velocity_controller.bandwidth", "must be > 0 rad/s");
  }
  for (int i = 0; i < 6; ++i) {
    vc.kp[i] = std::fmax(0.0, 2.0 * M[i] * w - vc.linear_damping[i]);
    vc.ki[i] = M[i] * w * w;
  }
  // Largest wrench per axis: every thruster at its larger limit, in the helpful direction.
  for (int a = 0; a < 6; ++a) {
    double sum = 0.0;
    for (const ThrusterSpec& t : out.layout.thrusters) {
      const Vector3 lin = t.direction, ang = t.position.cross(t.direction);
      const double coef = a < 3 ? lin[a] : ang[a - 3];
      sum += std::fabs(coef) * std::fmax(t.max_forward_thrust, t.max_reverse_thrust);
    }
    vc.integral_limit[a] = sum > 0.0 ? 0.5 * sum : 1.0;
  }
  if (v) {
    if (v["kp"]) vc.kp = r.vec6(v["kp"], "velocity_controller.kp");
    if (v["ki"]) vc.ki = r.vec6(v["ki"], "velocity_controller.ki");
    if (v["integral_limit"])
      vc.integral_limit = r.vec6(v["integral_limit"], "velocity_controller.integral_limit");
    if (v["max_dt"]) vc.max_dt = r.num(v["max_dt"], "velocity_controller.max_dt");
  }
  try {
    vc.validate("velocity_controller");
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(src + ": " + e.what());
  }
  return out;
}

}  // namespace

VehicleActuationConfig loadVehicleActuationString(const std::string& yaml, const std::string& source) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(source + ": YAML syntax error: " + e.what());
  }
  return load(root, source);
}

VehicleActuationConfig loadVehicleActuation(const std::string& yaml_file) {
  std::ifstream in(yaml_file);
  if (!in) throw std::runtime_error(yaml_file + ": cannot open the vehicle file");
  std::stringstream ss;
  ss << in.rdbuf();
  return loadVehicleActuationString(ss.str(), yaml_file);
}

}  // namespace uvms::vehicle
