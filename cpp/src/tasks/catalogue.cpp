// The task catalogue (algorithm.md sections 5.1-5.9 and 6). See catalogue.hpp for the definitions.
#include "uvms/tasks/catalogue.hpp"

#include <Eigen/Cholesky>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "uvms/icat/bells.hpp"
#include "uvms/model/lie.hpp"

namespace uvms::tasks {

namespace {

using icat::decBell;
using icat::incBell;

constexpr double kTiny = 1e-9;

[[noreturn]] void bad(const std::string& key, const std::string& problem) {
  throw std::invalid_argument(key + ": " + problem);
}
std::string num(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}
void requirePositive(const std::string& key, double v) {
  if (!(v > 0.0)) bad(key, "must be > 0 (got " + num(v) + ")");
}
void requireNonNegative(const std::string& key, double v) {
  if (!(v >= 0.0) || std::isinf(v)) bad(key, "must be finite and >= 0 (got " + num(v) + ")");
}
void requireSaturation(double v) {
  if (!(v > 0.0)) bad("saturation", "must be > 0 (got " + num(v) + "; use .inf for none)");
}
void requireArm(const UvmsModel& m, int arm, const std::string& key = "arm") {
  if (arm < 0 || arm >= m.numArms())
    bad(key, "arm index " + std::to_string(arm) + " out of range (model has " + std::to_string(m.numArms()) +
                 " arm(s))");
}
int requireCamera(const UvmsModel& m, const std::string& camera) {
  const int c = m.cameraIndex(camera);
  if (c < 0) {
    std::string names;
    for (const auto& cam : m.cameras()) names += (names.empty() ? "" : ", ") + cam.name;
    bad("camera", "unknown camera '" + camera + "' (vehicle has: " + (names.empty() ? "none" : names) + ")");
  }
  return c;
}

double clampAbs(double v, double s) noexcept {
  if (v > s) return s;
  if (v < -s) return -s;
  return v;
}

// Lower-bound inequality row x >= xm (band beta): activation, then target, then reference.
struct Row {
  double a, target, ref;
};
Row lowerBound(double x, double xm, double beta, double gain, double sat) noexcept {
  Row r;
  r.a = decBell(x, xm, xm + beta);
  r.target = xm + beta;
  r.ref = r.a > 0.0 ? clampAbs(gain * (r.target - x), sat) : 0.0;
  return r;
}
Row upperBound(double x, double xM, double beta, double gain, double sat) noexcept {
  Row r;
  r.a = incBell(x, xM - beta, xM);
  r.target = xM - beta;
  r.ref = r.a > 0.0 ? clampAbs(gain * (r.target - x), sat) : 0.0;
  return r;
}

// Object (tool-frame) Jacobian and pose averaged over the given arms: J = mean of the arms' full tool
// Jacobians ([Ja/2 Jb/2 S_o] for two arms whose tool frames are the object frame).
void objectJacobian(const UvmsData& d, const std::vector<int>& arms, MatrixRef J) noexcept {
  J.setZero();
  const double w = 1.0 / static_cast<double>(arms.size());
  for (int a : arms) J += w * d.arm[static_cast<std::size_t>(a)].Jt;
}
Vector3 objectPosition(const UvmsData& d, const std::vector<int>& arms) noexcept {
  Vector3 p = Vector3::Zero();
  for (int a : arms) p += d.arm[static_cast<std::size_t>(a)].wTt.translation();
  return p / static_cast<double>(arms.size());
}

// ------------------------------------------------------------------------------------------------
class JointLimitsTask final : public Task {
 public:
  JointLimitsTask(const std::string& name, const UvmsModel& m, const JointLimitsParams& p)
      : Task(name, "joint_limits", (requireArm(m, p.arm), m.arm(p.arm).joints), m.dof(),
             TaskKind::Inequality),
        p_(p),
        col_(m.arm(p.arm).column) {
    requireNonNegative("margin", p.margin);
    requirePositive("band", p.band);
    requireNonNegative("gain", p.gain);
    requireSaturation(p.saturation);
    const ArmModel& arm = m.arm(p.arm);
    lo_ = arm.q_min.array() + p.margin;
    hi_ = arm.q_max.array() - p.margin;
    for (int i = 0; i < rows(); ++i)
      if (!(hi_(i) - lo_(i) > 2.0 * p.band))
        bad("band", "joint " + arm.joint_names[static_cast<std::size_t>(i)] + ": the soft range [" +
                        num(lo_(i)) + ", " + num(hi_(i)) + "] (limits minus margin " + num(p.margin) +
                        ") must be wider than 2*band = " + num(2.0 * p.band));
  }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext&, TaskOutput& out) noexcept override {
    out.J.setZero();
    for (int i = 0; i < rows(); ++i) {
      const double q = d.state.q(col_ + i);
      out.J(i, col_ + i) = 1.0;
      out.value(i) = q;
      const double alo = decBell(q, lo_(i), lo_(i) + p_.band);
      const double aup = incBell(q, hi_(i) - p_.band, hi_(i));
      out.activation(i) = alo + aup;
      double target = q;  // inside the band-free region: no target, error 0
      if (alo > 0.0)
        target = lo_(i) + p_.band;
      else if (aup > 0.0)
        target = hi_(i) - p_.band;
      out.error(i) = target - q;
      out.reference(i) = out.activation(i) > 0.0 ? clampAbs(p_.gain * (target - q), p_.saturation) : 0.0;
    }
    return Status::Ok;
  }

 private:
  JointLimitsParams p_;
  int col_;
  Vector lo_, hi_;
};

// ------------------------------------------------------------------------------------------------
// Manipulability and its exact gradient. With Je = [v_j; z_j] (columns), for revolute joints
//   k <= j: dv_j/dq_k = z_k x v_j, dz_j/dq_k = z_k x z_j;   k > j: dv_j/dq_k = z_j x v_k, dz_j/dq_k = 0,
// and dmu/dq_k = mu tr(Je^# dJe/dq_k) = mu <Y, dJe/dq_k>_F with Y = (Je Je^T)^-1 Je.
template <int M>
bool manipulabilityGradient(const Matrix& bJe, double& mu, Vector& grad, Matrix& Y) noexcept {
  const int n = static_cast<int>(bJe.cols());
  const auto Jm = bJe.template topRows<M>();
  using MatM = Eigen::Matrix<double, M, M>;
  const MatM JJt = Jm * Jm.transpose();
  Eigen::LLT<MatM> llt(JJt);
  if (llt.info() != Eigen::Success) {
    const double det = JJt.determinant();  // singular: whatever rounding leaves of det(Je Je^T)
    mu = det > 0.0 ? std::sqrt(det) : 0.0;
    grad.setZero();
    return false;
  }
  // det(Je Je^T) = prod L_ii^2 for Je Je^T = L L^T, so mu = prod L_ii (no second factorisation).
  mu = llt.matrixLLT().diagonal().prod();
  if (!(mu > 1e-300)) {
    grad.setZero();
    return false;
  }
  // Y = (Je Je^T)^-1 Je one fixed-size column at a time (a matrix right-hand side, even M x M, takes
  // Eigen's generic blocked triangular solve, several times the cost).
  for (int j = 0; j < n; ++j) {
    Eigen::Matrix<double, M, 1> y = Jm.col(j);
    llt.solveInPlace(y);
    Y.template block<M, 1>(0, j) = y;
  }
  for (int k = 0; k < n; ++k) {
    const Vector3 zk = bJe.block<3, 1>(3, k);
    const Vector3 vk = bJe.block<3, 1>(0, k);
    double s = 0.0;
    for (int j = 0; j < n; ++j) {
      const Vector3 vj = bJe.block<3, 1>(0, j);
      const Vector3 zj = bJe.block<3, 1>(3, j);
      Vector3 dv, dz;
      if (k <= j) {
        dv = zk.cross(vj);
        dz = zk.cross(zj);
      } else {
        dv = zj.cross(vk);
        dz.setZero();
      }
      s += Y.template block<3, 1>(0, j).dot(dv);
      if constexpr (M == 6) s += Y.template block<3, 1>(3, j).dot(dz);
    }
    grad(k) = mu * s;
  }
  return true;
}

class ManipulabilityTask final : public Task {
 public:
  ManipulabilityTask(const std::string& name, const UvmsModel& m, const ManipulabilityParams& p)
      : Task(name, "manipulability", 1, m.dof(), TaskKind::Inequality), p_(p) {
    requireArm(m, p.arm);
    const ArmModel& arm = m.arm(p.arm);
    col_ = arm.column;
    n_ = arm.joints;
    requireNonNegative("gain", p.gain);
    requireSaturation(p.saturation);
    Y_.setZero(6, n_);
    grad_.setZero(n_);
    if (p.min > 0.0) {
      mu_min_ = p.min;
    } else {
      if (!(p.min_ratio > 0.0))
        bad("min_ratio", "must be > 0 when min is not given (got " + num(p.min_ratio) + ")");
      if (p.nominal.size() != 0 && p.nominal.size() != n_)
        bad("nominal",
            "expected " + std::to_string(n_) + " joint positions, got " + std::to_string(p.nominal.size()));
      UvmsState st(m);
      if (p.nominal.size() == n_) st.q.segment(col_, n_) = p.nominal;
      UvmsData d(m);
      if (!ok(updateKinematics(m, st, d))) bad("nominal", "kinematics failed at the nominal posture");
      const double mu0 = measure(d.arm[static_cast<std::size_t>(p.arm)].bJe);
      if (!(mu0 > 0.0)) bad("nominal", "the nominal posture is singular (manipulability 0)");
      mu_min_ = p.min_ratio * mu0;
    }
    band_ = p.band > 0.0 ? p.band : p.band_ratio * mu_min_;
    if (!(band_ > 0.0)) bad("band_ratio", "the band must be > 0 (got " + num(band_) + ")");
  }

  double threshold() const noexcept { return mu_min_; }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext&, TaskOutput& out) noexcept override {
    const Matrix& bJe = d.arm[static_cast<std::size_t>(p_.arm)].bJe;
    double mu = 0.0;
    if (p_.variant == ManipulabilityParams::Variant::Full)
      manipulabilityGradient<6>(bJe, mu, grad_, Y_);
    else
      manipulabilityGradient<3>(bJe, mu, grad_, Y_);
    out.J.setZero();
    out.J.block(0, col_, 1, n_) = grad_.transpose();
    out.value(0) = mu;
    const Row r = lowerBound(mu, mu_min_, band_, p_.gain, p_.saturation);
    out.activation(0) = r.a;
    out.error(0) = r.target - mu;
    out.reference(0) = r.ref;
    return Status::Ok;
  }

 private:
  double measure(const Matrix& bJe) const {
    if (p_.variant == ManipulabilityParams::Variant::Full) {
      const double det = (bJe * bJe.transpose()).determinant();
      return det > 0 ? std::sqrt(det) : 0.0;
    }
    const double det = (bJe.topRows<3>() * bJe.topRows<3>().transpose()).determinant();
    return det > 0 ? std::sqrt(det) : 0.0;
  }
  ManipulabilityParams p_;
  int col_ = 0, n_ = 0;
  double mu_min_ = 0.0, band_ = 0.0;
  Matrix Y_;
  Vector grad_;
};

// ------------------------------------------------------------------------------------------------
class HorizontalAttitudeTask final : public Task {
 public:
  HorizontalAttitudeTask(const std::string& name, const UvmsModel& m, const HorizontalAttitudeParams& p)
      : Task(name, "horizontal_attitude", 1, m.dof(), TaskKind::Inequality), p_(p), vcol_(m.vehicleColumn()) {
    requirePositive("band", p.band);
    if (!(p.max - p.band >= 0.0) || !(p.max < M_PI))
      bad("max", "must satisfy band <= max < pi (got max " + num(p.max) + ", band " + num(p.band) + ")");
    requireNonNegative("gain", p.gain);
    requireSaturation(p.saturation);
  }
  double rowBound(int) const noexcept override { return p_.max; }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext&, TaskOutput& out) noexcept override {
    const Matrix3& wRv = d.wRv;
    const Vector3 zv = wRv.col(2);
    const Vector3 zw = Vector3::UnitZ();
    const Vector3 c = zw.cross(zv);
    const double s = c.norm();
    const double theta = std::atan2(s, zw.dot(zv));
    out.J.setZero();
    if (s > kTiny) out.J.block<1, 3>(0, vcol_ + 3) = (wRv.transpose() * (c / s)).transpose();
    out.value(0) = theta;
    const Row r = upperBound(theta, p_.max, p_.band, p_.gain, p_.saturation);
    out.activation(0) = r.a;
    out.error(0) = r.target - theta;
    out.reference(0) = r.ref;
    return Status::Ok;
  }

 private:
  HorizontalAttitudeParams p_;
  int vcol_;
};

// ------------------------------------------------------------------------------------------------
// Line-of-sight angle theta between the camera optical axis a and the direction b to a target:
//   J_theta = -n^T J_omega_c + u^T (J_p_c - J_p_target), n = a x b / |a x b|, u = (b x n) / d.
class CameraCentringTask final : public Task {
 public:
  CameraCentringTask(const std::string& name, const std::string& type, const UvmsModel& m,
                     const CameraCentringParams& p, std::vector<CameraCentringParams::Target> targets)
      : Task(name, type, static_cast<int>(targets.size()), m.dof(), TaskKind::Inequality),
        p_(p),
        targets_(std::move(targets)) {
    cam_ = requireCamera(m, p.camera);
    cone_ = p.cone > 0.0 ? p.cone : p.cone_ratio * m.cameras()[static_cast<std::size_t>(cam_)].half_fov;
    requirePositive("band", p.band);
    if (!(cone_ - p.band >= 0.0) || !(cone_ < M_PI))
      bad("cone", "must satisfy band <= cone < pi (got cone " + num(cone_) + ", band " + num(p.band) + ")");
    requireNonNegative("gain", p.gain);
    requireSaturation(p.saturation);
    for (int a = 0; a < m.numArms(); ++a) arms_.push_back(a);
    Jobj_.setZero(6, m.dof());
  }

  double cone() const noexcept { return cone_; }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext& ctx,
                 TaskOutput& out) noexcept override {
    const CameraData& cam = d.camera[static_cast<std::size_t>(cam_)];
    const Vector3 pc = cam.wTc.translation();
    const Vector3 a = cam.wTc.linear().col(2);
    bool object_done = false;
    out.J.setZero();
    for (int i = 0; i < rows(); ++i) {
      const bool is_object = targets_[static_cast<std::size_t>(i)] == CameraCentringParams::Target::Object;
      Vector3 pt;
      if (is_object) {
        if (!object_done) {
          objectJacobian(d, arms_, Jobj_);
          object_done = true;
        }
        pt = objectPosition(d, arms_);
      } else {
        pt = ctx.wTg.translation();
      }
      const Vector3 r = pt - pc;
      const double dist = r.norm();
      double theta = 0.0;
      if (dist > kTiny) {
        const Vector3 b = r / dist;
        const Vector3 axb = a.cross(b);
        const double s = axb.norm();
        theta = std::atan2(s, a.dot(b));
        if (s > kTiny) {
          const Vector3 n = axb / s;
          const Vector3 u = b.cross(n) / dist;
          out.J.row(i).noalias() = -n.transpose() * cam.J.bottomRows<3>();
          out.J.row(i).noalias() += u.transpose() * cam.J.topRows<3>();
          if (is_object) out.J.row(i).noalias() -= u.transpose() * Jobj_.topRows<3>();
        }
      }
      out.value(i) = theta;
      const Row row = upperBound(theta, cone_, p_.band, p_.gain, p_.saturation);
      out.activation(i) = row.a;
      out.error(i) = row.target - theta;
      out.reference(i) = row.ref;
    }
    return Status::Ok;
  }

 private:
  CameraCentringParams p_;
  std::vector<CameraCentringParams::Target> targets_;
  std::vector<int> arms_;
  int cam_ = 0;
  double cone_ = 0.0;
  Matrix Jobj_;
};

// ------------------------------------------------------------------------------------------------
class CameraHeightDistanceTask final : public Task {
 public:
  CameraHeightDistanceTask(const std::string& name, const UvmsModel& m, const CameraHeightDistanceParams& p)
      : Task(name, "camera_height_distance", 2, m.dof(), TaskKind::Inequality), p_(p) {
    cam_ = requireCamera(m, p.camera);
    requirePositive("height_band", p.height_band);
    requirePositive("distance_band", p.distance_band);
    if (!std::isfinite(p.height_min)) bad("height_min", "must be finite");
    if (!(p.distance_max - p.distance_band >= 0.0))
      bad("distance_max", "must be >= distance_band (got distance_max " + num(p.distance_max) +
                              ", distance_band " + num(p.distance_band) + ")");
    requireNonNegative("gain", p.gain);
    requireSaturation(p.saturation);
  }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext& ctx,
                 TaskOutput& out) noexcept override {
    const CameraData& cam = d.camera[static_cast<std::size_t>(cam_)];
    const Vector3 r = cam.wTc.translation() - ctx.wTg.translation();
    out.J.setZero();
    // Height above the goal (NED: up = -z).
    const double h = -r.z();
    out.J.row(0) = -cam.J.row(2);
    out.value(0) = h;
    const Row rh = lowerBound(h, p_.height_min, p_.height_band, p_.gain, p_.saturation);
    out.activation(0) = rh.a;
    out.error(0) = rh.target - h;
    out.reference(0) = rh.ref;
    // Horizontal distance.
    const Eigen::Vector2d rhz = r.head<2>();
    const double dh = rhz.norm();
    if (dh > kTiny) out.J.row(1).noalias() = (rhz / dh).transpose() * cam.J.topRows<2>();
    out.value(1) = dh;
    const Row rd = upperBound(dh, p_.distance_max, p_.distance_band, p_.gain, p_.saturation);
    out.activation(1) = rd.a;
    out.error(1) = rd.target - dh;
    out.reference(1) = rd.ref;
    return Status::Ok;
  }

 private:
  CameraHeightDistanceParams p_;
  int cam_ = 0;
};

// ------------------------------------------------------------------------------------------------
class ObjectPoseTask final : public Task {
 public:
  ObjectPoseTask(const std::string& name, const UvmsModel& m, const ObjectPoseParams& p)
      : Task(name, "object_pose", 6, m.dof(), TaskKind::Equality), p_(p) {
    if (p_.arms.empty())
      for (int a = 0; a < m.numArms(); ++a) p_.arms.push_back(a);
    for (std::size_t i = 0; i < p_.arms.size(); ++i) {
      requireArm(m, p_.arms[i], "arms");
      for (std::size_t j = 0; j < i; ++j)
        if (p_.arms[i] == p_.arms[j]) bad("arms", "arm " + std::to_string(p_.arms[i]) + " listed twice");
    }
    requireNonNegative("gain_position", p.gain_position);
    requireNonNegative("gain_orientation", p.gain_orientation);
    requirePositive("max_linear", p.max_linear);
    requirePositive("max_angular", p.max_angular);
  }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext& ctx,
                 TaskOutput& out) noexcept override {
    objectJacobian(d, p_.arms, out.J);
    const Vector3 po = objectPosition(d, p_.arms);
    const Matrix3& Rg = ctx.wTg.linear();
    Vector3 eo = Vector3::Zero();
    for (int a : p_.arms) eo += versorLemma(d.arm[static_cast<std::size_t>(a)].wTt.linear(), Rg);
    eo /= static_cast<double>(p_.arms.size());
    const Vector3 ep = ctx.wTg.translation() - po;
    out.value.head<3>() = po;
    out.value.tail<3>() = logSO3(d.arm[static_cast<std::size_t>(p_.arms.front())].wTt.linear());
    out.error.head<3>() = ep;
    out.error.tail<3>() = eo;
    out.activation.setOnes();
    out.reference.head<3>() = saturated(Vector3(p_.gain_position * ep), p_.max_linear);
    out.reference.tail<3>() = saturated(Vector3(p_.gain_orientation * eo), p_.max_angular);
    return Status::Ok;
  }

 private:
  ObjectPoseParams p_;
};

// ------------------------------------------------------------------------------------------------
class VehicleMotionMinimalityTask final : public Task {
 public:
  VehicleMotionMinimalityTask(const std::string& name, const UvmsModel& m,
                              const VehicleMotionMinimalityParams& p)
      : Task(name, "vehicle_motion_minimality", p.linear_only ? 3 : 6, m.dof(), TaskKind::Equality),
        vcol_(m.vehicleColumn()) {}

 protected:
  Status compute(const UvmsModel&, const UvmsData&, const TaskContext&, TaskOutput& out) noexcept override {
    out.J.setZero();
    for (int i = 0; i < rows(); ++i) out.J(i, vcol_ + i) = 1.0;
    out.activation.setOnes();
    out.reference.setZero();
    out.value.setZero();
    out.error.setZero();
    return Status::Ok;
  }

 private:
  int vcol_;
};

// ------------------------------------------------------------------------------------------------
class VehicleDistanceTask final : public Task {
 public:
  VehicleDistanceTask(const std::string& name, const UvmsModel& m, const VehicleDistanceParams& p)
      : Task(name, "vehicle_distance", p.partners, m.dof(), TaskKind::Inequality),
        p_(p),
        vcol_(m.vehicleColumn()) {
    if (p.partners < 1 || p.partners > kMaxPartners)
      bad("partners",
          "must be in [1, " + std::to_string(kMaxPartners) + "] (got " + std::to_string(p.partners) + ")");
    if (!(p.min > 0.0) && !(p.min_ratio > 0.0 && p.min_ratio <= 1.0))
      bad("min_ratio", "must be in (0, 1] when min is not given (got " + num(p.min_ratio) + ")");
    if (p.min < 0.0) bad("min", "must be >= 0 (got " + num(p.min) + ")");
    requirePositive("band", p.band);
    requireNonNegative("gain", p.gain);
    requireSaturation(p.saturation);
    dmin_.setConstant(p.partners, p.min > 0.0 ? p.min : 0.0);
  }

  void reset() noexcept override { dmin_.setConstant(p_.min > 0.0 ? p_.min : 0.0); }
  int partnerSlots() const noexcept override { return p_.partners; }
  double rowBound(int row) const noexcept override {
    return row >= 0 && row < rows() && dmin_(row) > 0.0 ? dmin_(row)
                                                        : std::numeric_limits<double>::quiet_NaN();
  }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext& ctx,
                 TaskOutput& out) noexcept override {
    out.J.setZero();
    const Vector3 pv = d.state.wTv.translation();
    for (int i = 0; i < rows(); ++i) {
      out.value(i) = 0.0;
      out.activation(i) = 0.0;
      out.reference(i) = 0.0;
      out.error(i) = 0.0;
      if (i >= ctx.num_partners || ctx.partner_missing[static_cast<std::size_t>(i)]) continue;
      const Vector3 r = pv - ctx.partner_position[static_cast<std::size_t>(i)];
      const double dist = r.norm();
      if (!std::isfinite(dist)) return Status::NonFiniteInput;
      if (dmin_(i) <= 0.0) dmin_(i) = p_.min_ratio * dist;  // latch d_m = ratio * d(0)
      if (dist > kTiny) out.J.block<1, 3>(i, vcol_).noalias() = (r / dist).transpose() * d.wRv;
      out.value(i) = dist;
      const Row row = lowerBound(dist, dmin_(i), p_.band, p_.gain, p_.saturation);
      out.activation(i) = row.a;
      out.error(i) = row.target - dist;
      out.reference(i) = row.ref;
    }
    return Status::Ok;
  }

 private:
  VehicleDistanceParams p_;
  int vcol_;
  Vector dmin_;
};

// ------------------------------------------------------------------------------------------------
class RigidGraspTask final : public Task {
 public:
  RigidGraspTask(const std::string& name, const UvmsModel& m, const RigidGraspParams& p)
      : Task(name, "rigid_grasp", 6, m.dof(), TaskKind::Equality), p_(p) {
    if (m.numArms() < 2)
      bad("type",
          "rigid_grasp needs a model with two arms (this one has " + std::to_string(m.numArms()) + ")");
    requireArm(m, p.arm_a, "arm_a");
    requireArm(m, p.arm_b, "arm_b");
    if (p.arm_a == p.arm_b) bad("arm_b", "must differ from arm_a");
    requireNonNegative("drift_gain", p.drift_gain);
    ca_ = m.arm(p.arm_a).column;
    cb_ = m.arm(p.arm_b).column;
    na_ = m.arm(p.arm_a).joints;
    nb_ = m.arm(p.arm_b).joints;
  }

 protected:
  Status compute(const UvmsModel&, const UvmsData& d, const TaskContext&, TaskOutput& out) noexcept override {
    const ArmData& A = d.arm[static_cast<std::size_t>(p_.arm_a)];
    const ArmData& B = d.arm[static_cast<std::size_t>(p_.arm_b)];
    out.J.setZero();
    out.J.block(0, ca_, 6, na_) = A.J;
    out.J.block(0, cb_, 6, nb_) = -B.J;
    out.value.head<3>() = A.wTt.translation() - B.wTt.translation();
    out.value.tail<3>() = versorLemma(B.wTt.linear(), A.wTt.linear());
    out.error = -out.value;
    out.activation.setOnes();
    out.reference = -p_.drift_gain * out.value;
    return Status::Ok;
  }

 private:
  RigidGraspParams p_;
  int ca_ = 0, cb_ = 0, na_ = 0, nb_ = 0;
};

}  // namespace

std::unique_ptr<Task> makeJointLimits(const std::string& name, const UvmsModel& m,
                                      const JointLimitsParams& p) {
  return std::make_unique<JointLimitsTask>(name, m, p);
}
std::unique_ptr<Task> makeManipulability(const std::string& name, const UvmsModel& m,
                                         const ManipulabilityParams& p) {
  return std::make_unique<ManipulabilityTask>(name, m, p);
}
std::unique_ptr<Task> makeHorizontalAttitude(const std::string& name, const UvmsModel& m,
                                             const HorizontalAttitudeParams& p) {
  return std::make_unique<HorizontalAttitudeTask>(name, m, p);
}
std::unique_ptr<Task> makeCameraCentring(const std::string& name, const std::string& type, const UvmsModel& m,
                                         const CameraCentringParams& p) {
  std::vector<CameraCentringParams::Target> targets = p.targets;
  if (targets.empty()) {
    if (type == "camera_centring_positioning")
      targets = {CameraCentringParams::Target::Goal, CameraCentringParams::Target::Object};
    else
      targets = {CameraCentringParams::Target::Goal};
  }
  return std::make_unique<CameraCentringTask>(name, type, m, p, std::move(targets));
}
std::unique_ptr<Task> makeCameraHeightDistance(const std::string& name, const UvmsModel& m,
                                               const CameraHeightDistanceParams& p) {
  return std::make_unique<CameraHeightDistanceTask>(name, m, p);
}
std::unique_ptr<Task> makeObjectPose(const std::string& name, const UvmsModel& m, const ObjectPoseParams& p) {
  return std::make_unique<ObjectPoseTask>(name, m, p);
}
std::unique_ptr<Task> makeVehicleMotionMinimality(const std::string& name, const UvmsModel& m,
                                                  const VehicleMotionMinimalityParams& p) {
  return std::make_unique<VehicleMotionMinimalityTask>(name, m, p);
}
std::unique_ptr<Task> makeVehicleDistance(const std::string& name, const UvmsModel& m,
                                          const VehicleDistanceParams& p) {
  return std::make_unique<VehicleDistanceTask>(name, m, p);
}
std::unique_ptr<Task> makeRigidGrasp(const std::string& name, const UvmsModel& m, const RigidGraspParams& p) {
  return std::make_unique<RigidGraspTask>(name, m, p);
}

}  // namespace uvms::tasks
