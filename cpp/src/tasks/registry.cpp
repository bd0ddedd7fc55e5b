// Task registry and the YAML readers of the built-in catalogue.
#include "uvms/tasks/registry.hpp"

#include "uvms/tasks/catalogue.hpp"

namespace uvms::tasks {

namespace {

std::string armNames(const UvmsModel& m) {
  std::string s;
  for (const auto& a : m.arms()) s += (s.empty() ? "" : ", ") + a.name;
  return s;
}

// An arm given by name or by index.
int readArm(ConfigMap& c, const std::string& key, const UvmsModel& m, int def) {
  if (!c.has(key)) return def;
  YAML::Node n = c.raw(key);
  if (!n.IsScalar()) c.fail(key, "expected an arm name or index");
  const int byName = m.armIndex(n.Scalar());
  if (byName >= 0) return byName;
  try {
    return n.as<int>();
  } catch (const YAML::Exception&) {
    c.fail(key, "unknown arm '" + n.Scalar() + "' (vehicle arms: " + armNames(m) + ")");
  }
}

std::vector<int> readArmList(ConfigMap& c, const std::string& key, const UvmsModel& m) {
  std::vector<int> out;
  if (!c.has(key)) return out;
  YAML::Node n = c.raw(key);
  if (!n.IsSequence()) c.fail(key, "expected a list of arm names or indices");
  for (std::size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsScalar()) c.fail(key, "entry " + std::to_string(i) + ": expected an arm name or index");
    const int byName = m.armIndex(n[i].Scalar());
    if (byName >= 0) {
      out.push_back(byName);
      continue;
    }
    try {
      out.push_back(n[i].as<int>());
    } catch (const YAML::Exception&) {
      c.fail(key, "unknown arm '" + n[i].Scalar() + "' (vehicle arms: " + armNames(m) + ")");
    }
  }
  return out;
}

std::unique_ptr<Task> readJointLimits(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  JointLimitsParams p;
  p.arm = readArm(c, "arm", m, p.arm);
  p.margin = c.getDouble("margin", p.margin);
  p.band = c.getDouble("band", p.band);
  p.gain = c.getDouble("gain", p.gain);
  p.saturation = c.getDouble("saturation", p.saturation);
  return makeJointLimits(name, m, p);
}

std::unique_ptr<Task> readManipulability(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  ManipulabilityParams p;
  p.arm = readArm(c, "arm", m, p.arm);
  const std::string variant = c.getString("variant", "full");
  if (variant == "full")
    p.variant = ManipulabilityParams::Variant::Full;
  else if (variant == "position")
    p.variant = ManipulabilityParams::Variant::Position;
  else
    c.fail("variant", "expected 'full' or 'position', got '" + variant + "'");
  if (c.has("min") && c.has("min_ratio")) c.fail("min_ratio", "give either min or min_ratio, not both");
  p.min = c.getDouble("min", p.min);
  if (c.has("min") && !(p.min > 0.0)) c.fail("min", "must be > 0");
  p.min_ratio = c.getDouble("min_ratio", p.min_ratio);
  p.nominal = c.getVector("nominal", -1, Vector());
  if (c.has("band") && c.has("band_ratio")) c.fail("band_ratio", "give either band or band_ratio, not both");
  p.band = c.getDouble("band", p.band);
  if (c.has("band") && !(p.band > 0.0)) c.fail("band", "must be > 0");
  p.band_ratio = c.getDouble("band_ratio", p.band_ratio);
  p.gain = c.getDouble("gain", p.gain);
  p.saturation = c.getDouble("saturation", p.saturation);
  return makeManipulability(name, m, p);
}

std::unique_ptr<Task> readHorizontalAttitude(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  HorizontalAttitudeParams p;
  p.max = c.getDouble("max", p.max);
  p.band = c.getDouble("band", p.band);
  p.gain = c.getDouble("gain", p.gain);
  p.saturation = c.getDouble("saturation", p.saturation);
  return makeHorizontalAttitude(name, m, p);
}

TaskFactory cameraCentringReader(const std::string& type) {
  return [type](const std::string& name, ConfigMap& c, const UvmsModel& m) {
    CameraCentringParams p;
    p.camera = c.requireString("camera");
    for (const std::string& t : c.getStringList("targets", {})) {
      if (t == "goal")
        p.targets.push_back(CameraCentringParams::Target::Goal);
      else if (t == "object")
        p.targets.push_back(CameraCentringParams::Target::Object);
      else
        c.fail("targets", "unknown target '" + t + "' (expected goal or object)");
    }
    if (c.has("targets") && p.targets.empty()) c.fail("targets", "must not be empty");
    if (c.has("cone") && c.has("cone_ratio"))
      c.fail("cone_ratio", "give either cone or cone_ratio, not both");
    p.cone = c.getDouble("cone", p.cone);
    if (c.has("cone") && !(p.cone > 0.0)) c.fail("cone", "must be > 0");
    p.cone_ratio = c.getDouble("cone_ratio", p.cone_ratio);
    if (!(p.cone_ratio > 0.0)) c.fail("cone_ratio", "must be > 0");
    p.band = c.getDouble("band", p.band);
    p.gain = c.getDouble("gain", p.gain);
    p.saturation = c.getDouble("saturation", p.saturation);
    return makeCameraCentring(name, type, m, p);
  };
}

std::unique_ptr<Task> readCameraHeightDistance(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  CameraHeightDistanceParams p;
  p.camera = c.requireString("camera");
  p.height_min = c.getDouble("height_min", p.height_min);
  p.height_band = c.getDouble("height_band", p.height_band);
  p.distance_max = c.getDouble("distance_max", p.distance_max);
  p.distance_band = c.getDouble("distance_band", p.distance_band);
  p.gain = c.getDouble("gain", p.gain);
  p.saturation = c.getDouble("saturation", p.saturation);
  return makeCameraHeightDistance(name, m, p);
}

std::unique_ptr<Task> readObjectPose(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  ObjectPoseParams p;
  p.arms = readArmList(c, "arms", m);
  if (c.has("arms") && p.arms.empty()) c.fail("arms", "must not be empty");
  p.gain_position = c.getDouble("gain_position", p.gain_position);
  p.gain_orientation = c.getDouble("gain_orientation", p.gain_orientation);
  p.max_linear = c.getDouble("max_linear", p.max_linear);
  p.max_angular = c.getDouble("max_angular", p.max_angular);
  return makeObjectPose(name, m, p);
}

std::unique_ptr<Task> readVehicleMotionMinimality(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  VehicleMotionMinimalityParams p;
  p.linear_only = c.getBool("linear_only", p.linear_only);
  return makeVehicleMotionMinimality(name, m, p);
}

std::unique_ptr<Task> readVehicleDistance(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  VehicleDistanceParams p;
  p.partners = c.getInt("partners", p.partners);
  if (c.has("min") && c.has("min_ratio")) c.fail("min_ratio", "give either min or min_ratio, not both");
  p.min = c.getDouble("min", p.min);
  if (c.has("min") && !(p.min > 0.0)) c.fail("min", "must be > 0");
  p.min_ratio = c.getDouble("min_ratio", p.min_ratio);
  p.band = c.getDouble("band", p.band);
  p.gain = c.getDouble("gain", p.gain);
  p.saturation = c.getDouble("saturation", p.saturation);
  return makeVehicleDistance(name, m, p);
}

std::unique_ptr<Task> readRigidGrasp(const std::string& name, ConfigMap& c, const UvmsModel& m) {
  RigidGraspParams p;
  p.arm_a = readArm(c, "arm_a", m, p.arm_a);
  p.arm_b = readArm(c, "arm_b", m, p.arm_b);
  p.drift_gain = c.getDouble("drift_gain", p.drift_gain);
  return makeRigidGrasp(name, m, p);
}

}  // namespace

TaskRegistry TaskRegistry::builtin() {
  TaskRegistry r;
  registerBuiltinTasks(r);
  return r;
}

void TaskRegistry::add(const std::string& type, TaskFactory factory) {
  if (type.empty()) throw std::invalid_argument("task registry: empty task type");
  if (!factory) throw std::invalid_argument("task registry: empty factory for type '" + type + "'");
  if (!factories_.emplace(type, std::move(factory)).second)
    throw std::invalid_argument("task registry: task type '" + type + "' is already registered");
}

bool TaskRegistry::contains(const std::string& type) const {
  return factories_.count(type) != 0;
}

std::vector<std::string> TaskRegistry::types() const {
  std::vector<std::string> out;
  for (const auto& kv : factories_) out.push_back(kv.first);
  return out;
}

std::unique_ptr<Task> TaskRegistry::create(ConfigMap& cfg, const UvmsModel& model) const {
  const std::string name = cfg.requireString("name");
  if (name.empty()) cfg.fail("name", "must not be empty");
  const std::string type = cfg.requireString("type");
  auto it = factories_.find(type);
  if (it == factories_.end()) {
    std::string known;
    for (const auto& kv : factories_) known += (known.empty() ? "" : ", ") + kv.first;
    cfg.fail("type", "unknown task type '" + type + "' (known: " + known + ")");
  }
  std::unique_ptr<Task> task;
  try {
    task = it->second(name, cfg, model);
  } catch (const ConfigError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    // Factory messages are "key: problem".
    throw ConfigError(cfg.file() + ": " + cfg.keyPath(e.what()));
  }
  if (!task) cfg.failHere("factory for type '" + type + "' returned no task");
  if (cfg.has("mask")) {
    const Vector mask = cfg.getVector("mask", task->rows(), Vector());
    if (!ok(task->setMask(mask))) cfg.fail("mask", "entries must be in [0, 1]");
  }
  cfg.finish();
  return task;
}

void registerBuiltinTasks(TaskRegistry& r) {
  r.add("joint_limits", readJointLimits);
  r.add("manipulability", readManipulability);
  r.add("horizontal_attitude", readHorizontalAttitude);
  r.add("camera_centring_transport", cameraCentringReader("camera_centring_transport"));
  r.add("camera_centring_positioning", cameraCentringReader("camera_centring_positioning"));
  r.add("camera_height_distance", readCameraHeightDistance);
  r.add("object_pose", readObjectPose);
  r.add("vehicle_motion_minimality", readVehicleMotionMinimality);
  r.add("vehicle_distance", readVehicleDistance);
  r.add("rigid_grasp", readRigidGrasp);
}

}  // namespace uvms::tasks
