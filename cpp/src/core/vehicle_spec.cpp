// The vehicle-file schema (see vehicle_spec.hpp).
#include "uvms/core/vehicle_spec.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <set>

#include "uvms/core/transform.hpp"

namespace uvms {

namespace {

constexpr double kHalfPi = 1.5707963267948966;

// A point on <v>: three numbers within +-kMaxVehicleOffset.
Vector3 offset(ConfigMap& c, const std::string& key, bool required) {
  if (!c.has(key)) {
    if (required) c.fail(key, "missing required key (a list of 3 numbers)");
    return Vector3::Zero();
  }
  const Vector3 p = c.getVector(key, 3, Vector());
  for (int i = 0; i < 3; ++i)
    c.checkRange(key + "[" + std::to_string(i) + "]", p[i], -kMaxVehicleOffset, kMaxVehicleOffset);
  return p;
}

// {xyz: [3], rpy: [3]} on <v> (URDF convention); both optional (zero).
Isometry frame(ConfigMap& parent, const std::string& key) {
  if (!parent.has(key)) return Isometry::Identity();
  ConfigMap c = parent.child(key);
  const Vector3 xyz = offset(c, "xyz", false);
  const Vector3 rpy = c.getRpy("rpy", Vector3::Zero());
  c.finish();
  return makeTransform(xyz, rpy);
}

std::string nonEmpty(ConfigMap& c, const std::string& key) {
  const std::string s = c.requireString(key);
  if (s.empty()) c.fail(key, "must not be empty");
  return s;
}

std::string resolve(const std::string& base_dir, const std::string& path) {
  return path[0] == '/' ? path : base_dir + "/" + path;
}

ArmSpec readArm(ConfigMap& a, const std::string& base_dir) {
  ArmSpec arm;
  arm.name = nonEmpty(a, "name");
  arm.urdf_file = resolve(base_dir, nonEmpty(a, "urdf"));
  arm.base_link = nonEmpty(a, "base_link");
  arm.tip_link = nonEmpty(a, "tip_link");
  arm.vTb = frame(a, "mount");
  arm.eTt = frame(a, "tool");
  arm.q0 = a.getVector("q0", -1, Vector());
  for (Eigen::Index j = 0; j < arm.q0.size(); ++j)
    a.checkRange("q0[" + std::to_string(j) + "]", arm.q0[j], -kConfigMaxAngle, kConfigMaxAngle);
  a.finish();
  return arm;
}

CameraModel readCamera(ConfigMap& c) {
  CameraModel cam;
  cam.name = nonEmpty(c, "name");
  cam.vTc = frame(c, "pose");
  cam.half_fov = c.requireDouble("half_fov");
  c.checkPositive("half_fov", cam.half_fov);
  if (!(cam.half_fov < kHalfPi)) c.fail("half_fov", "must be < pi/2 rad");
  c.finish();
  return cam;
}

Vector6 nonNegative6(ConfigMap& c, const std::string& key) {
  const Vector6 v = c.requireVector(key, 6);
  for (int i = 0; i < 6; ++i) c.checkNonNegative(key + "[" + std::to_string(i) + "]", v[i]);
  return v;
}

VehicleDynamics readDynamics(ConfigMap& d) {
  VehicleDynamics dy;
  dy.mass = d.requireDouble("mass");
  d.checkPositive("mass", dy.mass);
  dy.inertia = d.requireMatrix("inertia", 3, 3);
  if (!dy.inertia.isApprox(dy.inertia.transpose(), 1e-12)) d.fail("inertia", "must be symmetric");
  const Eigen::SelfAdjointEigenSolver<Matrix3> es(dy.inertia);
  if (!(es.eigenvalues().minCoeff() > 0.0)) d.fail("inertia", "must be positive definite");
  dy.added_mass = nonNegative6(d, "added_mass");
  dy.linear_damping = nonNegative6(d, "linear_damping");
  dy.quadratic_damping = nonNegative6(d, "quadratic_damping");
  dy.weight = d.requireDouble("weight");
  d.checkPositive("weight", dy.weight);
  dy.buoyancy = d.requireDouble("buoyancy");
  d.checkPositive("buoyancy", dy.buoyancy);
  dy.centre_of_gravity = offset(d, "centre_of_gravity", true);
  dy.centre_of_buoyancy = offset(d, "centre_of_buoyancy", true);
  dy.water_density = d.getDouble("water_density", dy.water_density);
  d.checkPositive("water_density", dy.water_density);
  d.finish();
  return dy;
}

ThrusterModel readThruster(ConfigMap& t) {
  ThrusterModel th;
  th.name = nonEmpty(t, "name");
  th.position = offset(t, "position", true);
  const Vector3 dir = t.requireVector("direction", 3);
  if (!(dir.norm() > 1e-9)) t.fail("direction", "must be non-zero");
  th.direction = dir.normalized();
  th.max_thrust_forward = t.requireDouble("max_thrust_forward");
  t.checkPositive("max_thrust_forward", th.max_thrust_forward);
  th.max_thrust_reverse = t.requireDouble("max_thrust_reverse");
  t.checkPositive("max_thrust_reverse", th.max_thrust_reverse);
  th.time_constant = t.getDouble("time_constant", 0.0);
  t.checkNonNegative("time_constant", th.time_constant);
  ConfigMap c = t.child("curve");
  th.curve_speed = c.requireVector("speed", -1);
  th.curve_thrust = c.requireVector("thrust", static_cast<int>(th.curve_speed.size()));
  c.finish();
  const char* key = nullptr;
  if (const char* problem = thrustCurveProblem(th.curve_speed.data(), th.curve_thrust.data(),
                                               static_cast<std::size_t>(th.curve_speed.size()),
                                               th.max_thrust_forward, th.max_thrust_reverse, &key))
    t.fail(key, problem);
  t.finish();
  return th;
}

VelocityControllerSpec readVelocityController(ConfigMap& v) {
  VelocityControllerSpec s;
  if (v.has("kp")) s.kp = Vector6(v.getVector("kp", 6, Vector()));
  if (v.has("ki")) s.ki = Vector6(v.getVector("ki", 6, Vector()));
  if (v.has("integral_limit")) s.integral_limit = Vector6(v.getVector("integral_limit", 6, Vector()));
  if (v.has("bandwidth")) {
    s.bandwidth = v.getDouble("bandwidth", 0.0);
    if (!(*s.bandwidth > 0.0)) v.fail("bandwidth", "must be > 0 rad/s");
  }
  if (v.has("max_dt")) s.max_dt = v.getDouble("max_dt", 0.0);
  v.finish();
  return s;
}

VehicleSpec readVehicleSpec(ConfigMap root, const std::string& base_dir) {
  VehicleSpec s;
  s.source = root.file();
  s.name = root.getString("name", s.name);
  if (s.name.empty()) root.fail("name", "must not be empty");
  if (root.has("arms")) {
    s.has_arms = true;
    std::vector<ConfigMap> arms = root.childList("arms");
    if (arms.empty() || arms.size() > 2)
      root.fail("arms", "expected 1 or 2 arms, got " + std::to_string(arms.size()));
    for (ConfigMap& a : arms) s.arms.push_back(readArm(a, base_dir));
  }
  if (root.has("cameras"))
    for (ConfigMap& c : root.childList("cameras")) s.cameras.push_back(readCamera(c));
  if (root.has("start")) {
    ConfigMap st = root.child("start");
    const Vector3 p = st.getPosition("position", Vector3::Zero());
    const Vector3 rpy = st.getRpy("rpy", Vector3::Zero());
    st.finish();
    s.start_pose = makeTransform(p, rpy);
  }
  if (root.has("dynamics")) {
    ConfigMap d = root.child("dynamics");
    s.dynamics = readDynamics(d);
  }
  if (root.has("thrusters")) {
    std::vector<ConfigMap> ts = root.childList("thrusters");
    if (ts.empty())
      root.fail("thrusters", "must not be empty (omit the section for a vehicle without thrusters)");
    std::set<std::string> names;
    for (std::size_t i = 0; i < ts.size(); ++i) {
      s.thrusters.push_back(readThruster(ts[i]));
      if (!names.insert(s.thrusters.back().name).second)
        ts[i].fail("name", "duplicate thruster name '" + s.thrusters.back().name + "'");
    }
  }
  if (root.has("velocity_controller")) {
    ConfigMap v = root.child("velocity_controller");
    s.velocity_controller = readVelocityController(v);
  }
  root.finish();
  return s;
}

}  // namespace

void VehicleSpec::fail(const std::string& key, const std::string& problem) const {
  throw ConfigError(source + ": " + key + ": " + problem);
}

VehicleSpec loadVehicleSpecString(const std::string& yaml, const std::string& source,
                                  const std::string& base_dir) {
  return readVehicleSpec(ConfigMap(loadYamlString(yaml, source), source, ""), base_dir);
}

VehicleSpec loadVehicleSpec(const std::string& file) {
  return readVehicleSpec(ConfigMap(loadYamlFile(file), file, ""), configDirOf(file));
}

const char* thrustCurveProblem(const double* speed, const double* thrust, std::size_t n, double max_forward,
                               double max_reverse, const char** key) noexcept {
  auto inSpeed = [&](const char* problem) {
    *key = "curve.speed";
    return problem;
  };
  auto inThrust = [&](const char* problem) {
    *key = "curve.thrust";
    return problem;
  };
  if (n < 2) return inSpeed("needs at least 2 points");
  bool has_zero = false;
  for (std::size_t k = 0; k < n; ++k) {
    if (!std::isfinite(speed[k])) return inSpeed("must be finite");
    if (!std::isfinite(thrust[k])) return inThrust("must be finite");
    if (k > 0 && !(speed[k] > speed[k - 1])) return inSpeed("must be strictly increasing");
    if (k > 0 && !(thrust[k] >= thrust[k - 1])) return inThrust("must be non-decreasing");
    if (speed[k] == 0.0) {
      has_zero = true;
      if (thrust[k] != 0.0) return inThrust("thrust at speed 0 must be 0");
    }
  }
  if (!has_zero) return inSpeed("must contain the point speed 0 (thrust 0)");
  if (thrust[n - 1] < max_forward * (1.0 - 1e-9)) return inThrust("does not reach max_thrust_forward");
  if (-thrust[0] < max_reverse * (1.0 - 1e-9)) return inThrust("does not reach -max_thrust_reverse");
  return nullptr;
}

}  // namespace uvms
