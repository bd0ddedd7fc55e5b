// UvmsModel: loading and validation of the vehicle YAML (configuration time, may throw).
#include "uvms/model/uvms_model.hpp"

#include <Eigen/SVD>
#include <cmath>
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

// The thruster allocation matrix [d_i; r_i x d_i] must have rank 6: the kinematic layer commands any
// vehicle body velocity (algorithm.md section 4).
void checkFullActuation(const VehicleSpec& spec) {
  if (spec.thrusters.empty()) return;
  Matrix B(6, static_cast<Eigen::Index>(spec.thrusters.size()));
  for (std::size_t i = 0; i < spec.thrusters.size(); ++i) {
    const ThrusterModel& th = spec.thrusters[i];
    B.block<3, 1>(0, static_cast<Eigen::Index>(i)) = th.direction;
    B.block<3, 1>(3, static_cast<Eigen::Index>(i)) = th.position.cross(th.direction);
  }
  Eigen::JacobiSVD<Matrix> svd(B);
  svd.setThreshold(1e-6);
  if (svd.rank() < 6)
    spec.fail("thrusters", "the thruster allocation matrix has rank " + std::to_string(svd.rank()) +
                               " < 6: the vehicle must be fully actuated (algorithm.md section 4)");
}

}  // namespace

UvmsModel UvmsModel::fromSpec(const VehicleSpec& spec) {
  const std::string& src = spec.source;
  if (!spec.has_arms) spec.fail("arms", "missing required key (a list of 1 or 2 arms)");
  UvmsModel m;
  m.source_ = src;
  m.name_ = spec.name;
  for (std::size_t i = 0; i < spec.arms.size(); ++i) {
    const ArmSpec& as = spec.arms[i];
    const std::string key = "arms[" + std::to_string(i) + "]";
    ArmModel arm;
    arm.name = as.name;
    arm.urdf_file = as.urdf_file;
    arm.base_link = as.base_link;
    arm.tip_link = as.tip_link;
    ArmChain chain;
    try {
      chain = loadUrdfChain(as.urdf_file, as.base_link, as.tip_link);
    } catch (const std::invalid_argument& e) {
      fail(src, key + ".urdf", e.what());
    }
    arm.chain = chain.chain;
    arm.joint_names = chain.joint_names;
    arm.q_min = chain.q_min;
    arm.q_max = chain.q_max;
    arm.qdot_max = chain.qdot_max;
    arm.vTb = as.vTb;
    arm.eTt = as.eTt;
    const int n = chain.joints();
    if (as.q0.size() != 0 && as.q0.size() != n)
      fail(src, key + ".q0",
           "expected " + std::to_string(n) + " numbers, got " + std::to_string(as.q0.size()) +
               " (one per joint of the URDF chain)");
    arm.q0 = as.q0.size() != 0 ? as.q0 : Vector(Vector::Zero(n));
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
  m.cameras_ = spec.cameras;
  m.start_pose_ = spec.start_pose;
  checkFullActuation(spec);
  m.spec_ = spec;
  m.finalise(src);
  return m;
}

UvmsModel UvmsModel::fromYamlString(const std::string& yaml, const std::string& source,
                                    const std::string& base_dir) {
  return fromSpec(loadVehicleSpecString(yaml, source, base_dir));
}

UvmsModel UvmsModel::fromYamlFile(const std::string& path) {
  return fromSpec(loadVehicleSpec(path));
}

const VehicleDynamics& UvmsModel::dynamics() const {
  static const VehicleDynamics kNone{};
  return spec_.dynamics ? *spec_.dynamics : kNone;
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
