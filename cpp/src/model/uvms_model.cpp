// UvmsModel: loading and validation of the vehicle YAML (configuration time, may throw).
#include "uvms/model/uvms_model.hpp"

#include <yaml-cpp/yaml.h>

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "uvms/model/lie.hpp"
#include "uvms/model/urdf_chain.hpp"

namespace uvms {

namespace {

[[noreturn]] void fail(const std::string& src, const std::string& key, const std::string& what) {
  throw std::invalid_argument(src + ": " + (key.empty() ? std::string() : key + ": ") + what);
}

std::string join(const std::string& a, const std::string& b) {
  return a.empty() ? b : a + "." + b;
}

std::string typeName(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null:
      return "null";
    case YAML::NodeType::Scalar:
      return "a scalar";
    case YAML::NodeType::Sequence:
      return "a list";
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "undefined";
  }
}

// Thin validating reader over a YAML node, carrying the source and the key path for messages.
struct Reader {
  const std::string& src;

  void requireMap(const YAML::Node& n, const std::string& key) const {
    if (!n.IsMap()) fail(src, key, "expected a map, got " + typeName(n));
  }
  void checkKeys(const YAML::Node& n, const std::string& key, const std::set<std::string>& allowed) const {
    requireMap(n, key);
    for (const auto& kv : n) {
      const std::string k = kv.first.as<std::string>();
      if (!allowed.count(k)) {
        std::string list;
        for (const auto& a : allowed) list += (list.empty() ? "" : ", ") + a;
        fail(src, join(key, k), "unknown key (allowed: " + list + ")");
      }
    }
  }
  YAML::Node need(const YAML::Node& n, const std::string& key, const std::string& k) const {
    const YAML::Node c = n[k];
    if (!c) fail(src, join(key, k), "missing required key");
    return c;
  }
  double number(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(src, key, "expected a number, got " + typeName(n));
    double v = 0.0;
    try {
      v = n.as<double>();
    } catch (const YAML::Exception&) {
      fail(src, key, "expected a number, got '" + n.Scalar() + "'");
    }
    if (!std::isfinite(v)) fail(src, key, "must be finite");
    return v;
  }
  double number(const YAML::Node& n, const std::string& key, const std::string& k) const {
    return number(need(n, key, k), join(key, k));
  }
  double positive(const YAML::Node& n, const std::string& key, const std::string& k) const {
    const double v = number(n, key, k);
    if (!(v > 0.0)) fail(src, join(key, k), "must be > 0, got " + std::to_string(v));
    return v;
  }
  std::string string(const YAML::Node& n, const std::string& key, const std::string& k) const {
    const YAML::Node c = need(n, key, k);
    if (!c.IsScalar()) fail(src, join(key, k), "expected a string, got " + typeName(c));
    const std::string s = c.as<std::string>();
    if (s.empty()) fail(src, join(key, k), "must not be empty");
    return s;
  }
  Vector vector(const YAML::Node& n, const std::string& key, int size = -1) const {
    if (!n.IsSequence()) fail(src, key, "expected a list of numbers, got " + typeName(n));
    if (size >= 0 && static_cast<int>(n.size()) != size) {
      fail(src, key, "expected " + std::to_string(size) + " numbers, got " + std::to_string(n.size()));
    }
    Vector v(static_cast<Eigen::Index>(n.size()));
    for (std::size_t i = 0; i < n.size(); ++i)
      v[static_cast<Eigen::Index>(i)] = number(n[i], key + "[" + std::to_string(i) + "]");
    return v;
  }
  Vector vector(const YAML::Node& n, const std::string& key, const std::string& k, int size) const {
    return vector(need(n, key, k), join(key, k), size);
  }
  Vector3 vec3(const YAML::Node& n, const std::string& key, const std::string& k) const {
    return vector(n, key, k, 3);
  }
  Vector6 vec6(const YAML::Node& n, const std::string& key, const std::string& k) const {
    return vector(n, key, k, 6);
  }
  Vector6 nonNegative6(const YAML::Node& n, const std::string& key, const std::string& k) const {
    const Vector6 v = vec6(n, key, k);
    for (int i = 0; i < 6; ++i)
      if (v[i] < 0.0) fail(src, join(key, k) + "[" + std::to_string(i) + "]", "must be >= 0");
    return v;
  }
  // {xyz: [3], rpy: [3]} (rpy in radians, URDF convention); both optional (zero).
  Isometry pose(const YAML::Node& n, const std::string& key) const {
    checkKeys(n, key, {"xyz", "rpy"});
    const Vector3 xyz = n["xyz"] ? Vector3(vector(n["xyz"], join(key, "xyz"), 3)) : Vector3(Vector3::Zero());
    const Vector3 rpy = n["rpy"] ? Vector3(vector(n["rpy"], join(key, "rpy"), 3)) : Vector3(Vector3::Zero());
    return makeTransform(xyz, rpy);
  }
};

std::string dirOf(const std::string& path) {
  const auto p = path.find_last_of('/');
  return p == std::string::npos ? std::string(".") : path.substr(0, p);
}

}  // namespace

struct ModelLoader {
  static UvmsModel load(const YAML::Node& root, const std::string& src, const std::string& base_dir) {
    Reader r{src};
    r.checkKeys(root, "", {"name", "arms", "cameras", "start", "dynamics", "thrusters"});
    UvmsModel m;
    m.source_ = src;
    m.name_ = root["name"] ? r.string(root, "", "name") : std::string("uvms");

    const YAML::Node arms = r.need(root, "", "arms");
    if (!arms.IsSequence()) fail(src, "arms", "expected a list, got " + typeName(arms));
    if (arms.size() < 1 || arms.size() > 2)
      fail(src, "arms", "expected 1 or 2 arms, got " + std::to_string(arms.size()));
    for (std::size_t i = 0; i < arms.size(); ++i) {
      const std::string key = "arms[" + std::to_string(i) + "]";
      const YAML::Node a = arms[i];
      r.checkKeys(a, key, {"name", "urdf", "base_link", "tip_link", "mount", "tool", "q0"});
      ArmModel arm;
      arm.name = r.string(a, key, "name");
      std::string urdf = r.string(a, key, "urdf");
      if (urdf[0] != '/') urdf = base_dir + "/" + urdf;
      arm.urdf_file = urdf;
      arm.base_link = r.string(a, key, "base_link");
      arm.tip_link = r.string(a, key, "tip_link");
      ArmChain chain;
      try {
        chain = loadUrdfChain(urdf, arm.base_link, arm.tip_link);
      } catch (const std::invalid_argument& e) {
        fail(src, key + ".urdf", e.what());
      }
      arm.chain = chain.chain;
      arm.joint_names = chain.joint_names;
      arm.q_min = chain.q_min;
      arm.q_max = chain.q_max;
      arm.qdot_max = chain.qdot_max;
      arm.vTb = a["mount"] ? r.pose(a["mount"], key + ".mount") : Isometry(Isometry::Identity());
      arm.eTt = a["tool"] ? r.pose(a["tool"], key + ".tool") : Isometry(Isometry::Identity());
      const int n = chain.joints();
      arm.q0 = a["q0"] ? r.vector(a["q0"], key + ".q0", n) : Vector(Vector::Zero(n));
      for (int j = 0; j < n; ++j) {
        if (!(arm.q0[j] > arm.q_min[j] && arm.q0[j] < arm.q_max[j])) {
          std::ostringstream msg;
          msg << "q0 of joint '" << arm.joint_names[static_cast<std::size_t>(j)] << "' = " << arm.q0[j]
              << " is outside the URDF limits (" << arm.q_min[j] << ", " << arm.q_max[j] << ")";
          fail(src, key + ".q0[" + std::to_string(j) + "]", msg.str());
        }
      }
      m.arms_.push_back(std::move(arm));
    }

    if (root["cameras"]) {
      const YAML::Node cams = root["cameras"];
      if (!cams.IsSequence()) fail(src, "cameras", "expected a list, got " + typeName(cams));
      for (std::size_t i = 0; i < cams.size(); ++i) {
        const std::string key = "cameras[" + std::to_string(i) + "]";
        const YAML::Node c = cams[i];
        r.checkKeys(c, key, {"name", "pose", "half_fov"});
        CameraModel cam;
        cam.name = r.string(c, key, "name");
        cam.vTc = c["pose"] ? r.pose(c["pose"], key + ".pose") : Isometry(Isometry::Identity());
        cam.half_fov = r.positive(c, key, "half_fov");
        if (!(cam.half_fov < 1.5707963267948966)) fail(src, key + ".half_fov", "must be < pi/2 rad");
        m.cameras_.push_back(cam);
      }
    }

    if (root["start"]) {
      const YAML::Node s = root["start"];
      r.checkKeys(s, "start", {"position", "rpy"});
      const Vector3 p = s["position"] ? r.vec3(s, "start", "position") : Vector3(Vector3::Zero());
      const Vector3 rpy = s["rpy"] ? r.vec3(s, "start", "rpy") : Vector3(Vector3::Zero());
      m.start_pose_ = makeTransform(p, rpy);
    }

    if (root["dynamics"]) {
      const YAML::Node d = root["dynamics"];
      const std::string key = "dynamics";
      r.checkKeys(d, key,
                  {"mass", "inertia", "added_mass", "linear_damping", "quadratic_damping", "weight",
                   "buoyancy", "centre_of_gravity", "centre_of_buoyancy", "water_density"});
      VehicleDynamics& dy = m.dynamics_;
      dy.mass = r.positive(d, key, "mass");
      const YAML::Node in = r.need(d, key, "inertia");
      if (!in.IsSequence() || in.size() != 3) fail(src, key + ".inertia", "expected a 3x3 list of lists");
      for (int i = 0; i < 3; ++i)
        dy.inertia.row(i) =
            r.vector(in[static_cast<std::size_t>(i)], key + ".inertia[" + std::to_string(i) + "]", 3)
                .transpose();
      if (!dy.inertia.isApprox(dy.inertia.transpose(), 1e-12))
        fail(src, key + ".inertia", "must be symmetric");
      Eigen::SelfAdjointEigenSolver<Matrix3> es(dy.inertia);
      if (!(es.eigenvalues().minCoeff() > 0.0)) fail(src, key + ".inertia", "must be positive definite");
      dy.added_mass = r.nonNegative6(d, key, "added_mass");
      dy.linear_damping = r.nonNegative6(d, key, "linear_damping");
      dy.quadratic_damping = r.nonNegative6(d, key, "quadratic_damping");
      dy.weight = r.positive(d, key, "weight");
      dy.buoyancy = r.positive(d, key, "buoyancy");
      dy.centre_of_gravity = r.vec3(d, key, "centre_of_gravity");
      dy.centre_of_buoyancy = r.vec3(d, key, "centre_of_buoyancy");
      if (d["water_density"]) dy.water_density = r.positive(d, key, "water_density");
      m.has_dynamics_ = true;
    }

    if (root["thrusters"]) {
      const YAML::Node ts = root["thrusters"];
      if (!ts.IsSequence()) fail(src, "thrusters", "expected a list, got " + typeName(ts));
      std::set<std::string> names;
      Matrix B(6, static_cast<Eigen::Index>(ts.size()));
      for (std::size_t i = 0; i < ts.size(); ++i) {
        const std::string key = "thrusters[" + std::to_string(i) + "]";
        const YAML::Node t = ts[i];
        r.checkKeys(t, key,
                    {"name", "position", "direction", "max_thrust_forward", "max_thrust_reverse", "curve",
                     "time_constant"});
        ThrusterModel th;
        th.name = r.string(t, key, "name");
        if (!names.insert(th.name).second)
          fail(src, key + ".name", "duplicate thruster name '" + th.name + "'");
        th.position = r.vec3(t, key, "position");
        const Vector3 dir = r.vec3(t, key, "direction");
        if (!(dir.norm() > 1e-9)) fail(src, key + ".direction", "must be non-zero");
        th.direction = dir.normalized();
        th.max_thrust_forward = r.positive(t, key, "max_thrust_forward");
        th.max_thrust_reverse = r.positive(t, key, "max_thrust_reverse");
        th.time_constant = t["time_constant"] ? r.number(t, key, "time_constant") : 0.0;
        if (th.time_constant < 0.0) fail(src, key + ".time_constant", "must be >= 0");
        const YAML::Node c = r.need(t, key, "curve");
        r.checkKeys(c, key + ".curve", {"speed", "thrust"});
        th.curve_speed = r.vector(r.need(c, key + ".curve", "speed"), key + ".curve.speed");
        th.curve_thrust = r.vector(r.need(c, key + ".curve", "thrust"), key + ".curve.thrust",
                                   static_cast<int>(th.curve_speed.size()));
        const Eigen::Index np = th.curve_speed.size();
        if (np < 2) fail(src, key + ".curve.speed", "needs at least 2 points");
        bool has_zero = false;
        for (Eigen::Index k = 0; k < np; ++k) {
          if (k > 0 && !(th.curve_speed[k] > th.curve_speed[k - 1]))
            fail(src, key + ".curve.speed", "must be strictly increasing");
          if (k > 0 && !(th.curve_thrust[k] >= th.curve_thrust[k - 1]))
            fail(src, key + ".curve.thrust", "must be non-decreasing");
          if (th.curve_speed[k] == 0.0) {
            has_zero = true;
            if (th.curve_thrust[k] != 0.0) fail(src, key + ".curve.thrust", "thrust at speed 0 must be 0");
          }
        }
        if (!has_zero) fail(src, key + ".curve.speed", "must contain the point speed 0 (thrust 0)");
        if (th.curve_thrust[np - 1] < th.max_thrust_forward * (1.0 - 1e-9))
          fail(src, key + ".curve.thrust", "does not reach max_thrust_forward");
        if (-th.curve_thrust[0] < th.max_thrust_reverse * (1.0 - 1e-9))
          fail(src, key + ".curve.thrust", "does not reach -max_thrust_reverse");
        B.block<3, 1>(0, static_cast<Eigen::Index>(i)) = th.direction;
        B.block<3, 1>(3, static_cast<Eigen::Index>(i)) = th.position.cross(th.direction);
        m.thrusters_.push_back(std::move(th));
      }
      Eigen::JacobiSVD<Matrix> svd(B);
      svd.setThreshold(1e-6);
      if (ts.size() < 6 || svd.rank() < 6) {
        fail(src, "thrusters",
             "the thruster allocation matrix has rank " +
                 std::to_string(ts.size() < 6 ? svd.rank() : svd.rank()) +
                 " < 6: the vehicle must be fully actuated (algorithm.md section 4)");
      }
    }
    m.finalise(src);
    return m;
  }
};

UvmsModel UvmsModel::fromYamlString(const std::string& yaml, const std::string& source,
                                    const std::string& base_dir) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    fail(source, "", std::string("YAML syntax error: ") + e.what());
  }
  try {
    return ModelLoader::load(root, source, base_dir);
  } catch (const YAML::Exception& e) {
    fail(source, "", std::string("YAML error: ") + e.what());
  }
}

UvmsModel UvmsModel::fromYamlFile(const std::string& path) {
  std::ifstream f(path);
  if (!f) fail(path, "", "cannot open vehicle description");
  std::stringstream ss;
  ss << f.rdbuf();
  return fromYamlString(ss.str(), path, dirOf(path));
}

UvmsModel::UvmsModel(std::string name, std::vector<ArmModel> arms, std::vector<CameraModel> cameras)
    : name_(std::move(name)),
      source_("<programmatic>"),
      arms_(std::move(arms)),
      cameras_(std::move(cameras)) {
  if (arms_.empty() || arms_.size() > 2) fail(source_, "arms", "expected 1 or 2 arms");
  for (std::size_t i = 0; i < arms_.size(); ++i) {
    ArmModel& a = arms_[i];
    const int n = static_cast<int>(a.chain.getNrOfJoints());
    const std::string key = "arms[" + std::to_string(i) + "]";
    if (n == 0 || static_cast<int>(a.chain.getNrOfSegments()) != n)
      fail(source_, key, "chain must have one revolute joint per segment");
    if (a.q_min.size() != n || a.q_max.size() != n || a.qdot_max.size() != n)
      fail(source_, key, "limit vectors must have one entry per joint");
    if (a.q0.size() == 0) a.q0 = Vector::Zero(n);
    if (a.q0.size() != n) fail(source_, key + ".q0", "must have one entry per joint");
    for (int j = 0; j < n; ++j) {
      if (!(a.q_min[j] < a.q_max[j])) fail(source_, key, "inverted joint limits");
      if (!(a.qdot_max[j] > 0.0)) fail(source_, key, "velocity limits must be > 0");
    }
    if (a.joint_names.size() != static_cast<std::size_t>(n)) {
      a.joint_names.clear();
      for (int j = 0; j < n; ++j)
        a.joint_names.push_back(a.chain.getSegment(static_cast<unsigned>(j)).getJoint().getName());
    }
  }
  for (const auto& c : cameras_)
    if (!(c.half_fov > 0.0 && c.half_fov < 1.5707963267948966))
      fail(source_, "cameras", "half_fov out of (0, pi/2)");
  finalise(source_);
}

void UvmsModel::finalise(const std::string& ctx) {
  std::set<std::string> names;
  nq_ = 0;
  for (std::size_t i = 0; i < arms_.size(); ++i) {
    ArmModel& a = arms_[i];
    if (!names.insert(a.name).second)
      fail(ctx, "arms[" + std::to_string(i) + "].name", "duplicate arm name '" + a.name + "'");
    a.joints = static_cast<int>(a.chain.getNrOfJoints());
    a.column = nq_;
    nq_ += a.joints;
    a.seg_origin.resize(3, a.joints);
    a.seg_axis.resize(3, a.joints);
    a.seg_tip.clear();
    for (int j = 0; j < a.joints; ++j) {
      const KDL::Segment& s = a.chain.getSegment(static_cast<unsigned>(j));
      if (s.getJoint().getType() != KDL::Joint::RotAxis)
        fail(ctx, "arms[" + std::to_string(i) + "]",
             "segment '" + s.getName() + "' is not a revolute RotAxis joint");
      const KDL::Vector o = s.getJoint().JointOrigin(), ax = s.getJoint().JointAxis();
      a.seg_origin.col(j) = Vector3(o.x(), o.y(), o.z());
      a.seg_axis.col(j) = Vector3(ax.x(), ax.y(), ax.z()).normalized();
      const KDL::Frame f = s.pose(0.0);
      Isometry T = Isometry::Identity();
      for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) T.linear()(r, c) = f.M(r, c);
        T.translation()[r] = f.p[r];
      }
      a.seg_tip.push_back(T);
    }
  }
  std::set<std::string> cams;
  for (std::size_t i = 0; i < cameras_.size(); ++i)
    if (!cams.insert(cameras_[i].name).second)
      fail(ctx, "cameras[" + std::to_string(i) + "].name",
           "duplicate camera name '" + cameras_[i].name + "'");
  q0_.resize(nq_);
  for (const auto& a : arms_) q0_.segment(a.column, a.joints) = a.q0;

  if (arms_.size() == 2) {
    // The two arms hold one rigid object: the object frame through arm a and through arm b must
    // coincide at the nominal posture.
    UvmsData d(*this);
    d.state.q = q0_;
    d.state.wTv = start_pose_;
    updateKinematics(*this, d);
    const Vector6 e = closedChainError(d);
    if (e.head<3>().norm() > 1e-6 || e.tail<3>().norm() > 1e-6) {
      std::ostringstream msg;
      msg << "the object frame through arm '" << arms_[0].name << "' and through arm '" << arms_[1].name
          << "' differ by " << e.head<3>().norm() << " m / " << e.tail<3>().norm()
          << " rad at q0 (tool offsets and q0 must describe one rigidly held object)";
      fail(ctx, "arms", msg.str());
    }
  }
}

int UvmsModel::armIndex(const std::string& name) const {
  for (std::size_t i = 0; i < arms_.size(); ++i)
    if (arms_[i].name == name) return static_cast<int>(i);
  return -1;
}

int UvmsModel::cameraIndex(const std::string& name) const {
  for (std::size_t i = 0; i < cameras_.size(); ++i)
    if (cameras_[i].name == name) return static_cast<int>(i);
  return -1;
}

Vector UvmsModel::qMin() const {
  Vector v(nq_);
  for (const auto& a : arms_) v.segment(a.column, a.joints) = a.q_min;
  return v;
}
Vector UvmsModel::qMax() const {
  Vector v(nq_);
  for (const auto& a : arms_) v.segment(a.column, a.joints) = a.q_max;
  return v;
}
Vector UvmsModel::qdotMax() const {
  Vector v(nq_);
  for (const auto& a : arms_) v.segment(a.column, a.joints) = a.qdot_max;
  return v;
}

UvmsState::UvmsState(const UvmsModel& model) : q(model.q0()), wTv(model.startPose()) {}

UvmsData::UvmsData(const UvmsModel& model) : state(model) {
  const int dof = model.dof();
  wRv = state.wTv.linear();
  Jv = Matrix::Zero(6, dof);
  arm.resize(static_cast<std::size_t>(model.numArms()));
  for (int i = 0; i < model.numArms(); ++i) {
    ArmData& a = arm[static_cast<std::size_t>(i)];
    const int n = model.arm(i).joints;
    a.bTe = a.wTb = a.wTe = a.wTt = Isometry::Identity();
    a.bJe = Matrix::Zero(6, n);
    a.J = Matrix::Zero(6, n);
    a.S = Matrix6::Zero();
    a.Jt = Matrix::Zero(6, dof);
    a.joint_origin = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, n);
    a.joint_axis = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, n);
  }
  camera.resize(model.cameras().size());
  for (auto& c : camera) {
    c.wTc = Isometry::Identity();
    c.J = Matrix::Zero(6, dof);
  }
}

Isometry vehiclePoseForToolPose(const UvmsModel& model, const Vector& q, const Isometry& wTt, int arm) {
  if (arm < 0 || arm >= model.numArms())
    throw std::invalid_argument("vehiclePoseForToolPose: arm index out of range");
  if (q.size() != model.nq())
    throw std::invalid_argument("vehiclePoseForToolPose: q must have " + std::to_string(model.nq()) +
                                " entries");
  if (!q.allFinite() || !wTt.matrix().allFinite())
    throw std::invalid_argument("vehiclePoseForToolPose: non-finite input");
  UvmsData d(model);
  d.state.q = q;
  d.state.wTv = Isometry::Identity();
  if (updateKinematics(model, d) != Status::Ok)
    throw std::invalid_argument("vehiclePoseForToolPose: bad state");
  const Isometry vTt = d.arm[static_cast<std::size_t>(arm)].wTt;  // wTv = I: this is vTt
  Isometry wTv = wTt * vTt.inverse();
  wTv.linear() = orthonormalize(wTv.linear());
  return wTv;
}

}  // namespace uvms
