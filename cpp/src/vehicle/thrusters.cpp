#include "uvms/vehicle/thrusters.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "uvms/core/vehicle_spec.hpp"

namespace uvms::vehicle {

void ThrusterLayout::validate(const std::string& context) const {
  if (thrusters.empty()) throw std::invalid_argument(context + ": at least one thruster is needed");
  std::set<std::string> names;
  std::set<int> nodes;
  for (std::size_t i = 0; i < thrusters.size(); ++i) {
    const ThrusterSpec& t = thrusters[i];
    const std::string k = context + "[" + std::to_string(i) + "]";
    auto bad = [&](const std::string& key, const std::string& what) {
      throw std::invalid_argument(k + "." + key + ": " + what);
    };
    if (t.name.empty()) bad("name", "must not be empty");
    if (!names.insert(t.name).second) bad("name", "duplicate thruster name '" + t.name + "'");
    if (t.node_id != 0) {
      if (t.node_id < 1 || t.node_id > 127) bad("node_id", std::to_string(t.node_id) + " not in 1..127");
      if (!nodes.insert(t.node_id).second) bad("node_id", "duplicate " + std::to_string(t.node_id));
    }
    if (!t.position.allFinite()) bad("position", "must be finite");
    if (!t.direction.allFinite() || std::fabs(t.direction.norm() - 1.0) > 1e-9)
      bad("direction", "must be a finite unit vector");
    if (!(t.max_forward_thrust > 0.0) || !std::isfinite(t.max_forward_thrust))
      bad("max_thrust_forward", "must be > 0");
    if (!(t.max_reverse_thrust > 0.0) || !std::isfinite(t.max_reverse_thrust))
      bad("max_thrust_reverse", "must be > 0");
    if (!(t.time_constant >= 0.0) || !std::isfinite(t.time_constant)) bad("time_constant", "must be >= 0");
    const std::size_t n = t.curve_speed.size();
    if (t.curve_thrust.size() != n)
      bad("curve.thrust",
          "has " + std::to_string(t.curve_thrust.size()) + " points, curve.speed has " + std::to_string(n));
    const char* key = nullptr;
    if (const char* problem = thrustCurveProblem(t.curve_speed.data(), t.curve_thrust.data(), n,
                                                 t.max_forward_thrust, t.max_reverse_thrust, &key))
      bad(key, problem);
  }
}

void ThrusterLayout::finalise(const std::string& context) {
  for (ThrusterSpec& t : thrusters) {
    const double n = t.direction.norm();
    if (n > 1e-9 && std::isfinite(n)) t.direction /= n;
    if (!t.curve_speed.empty())
      t.max_speed = std::max(std::fabs(t.curve_speed.front()), std::fabs(t.curve_speed.back()));
  }
  validate(context);
}

double speedToThrust(const ThrusterSpec& s, double speed) noexcept {
  const auto& x = s.curve_speed;
  const auto& y = s.curve_thrust;
  if (!std::isfinite(speed) || x.size() < 2) return 0.0;
  if (speed <= x.front()) return y.front();
  if (speed >= x.back()) return y.back();
  const std::size_t j = static_cast<std::size_t>(std::upper_bound(x.begin(), x.end(), speed) - x.begin());
  const double a = (speed - x[j - 1]) / (x[j] - x[j - 1]);
  return y[j - 1] + a * (y[j] - y[j - 1]);
}

double thrustToSpeed(const ThrusterSpec& s, double thrust) noexcept {
  const auto& x = s.curve_speed;
  const auto& y = s.curve_thrust;
  if (!std::isfinite(thrust) || x.size() < 2 || thrust == 0.0) return 0.0;
  if (thrust >= y.back()) return x.back();
  if (thrust <= y.front()) return x.front();
  if (thrust > 0.0) {
    // First segment (from speed 0 upwards) whose end reaches the thrust: smallest positive speed.
    for (std::size_t j = 1; j < x.size(); ++j) {
      if (x[j] <= 0.0 || y[j] < thrust) continue;
      if (y[j] == y[j - 1]) return std::max(0.0, x[j - 1]);
      return x[j - 1] + (thrust - y[j - 1]) / (y[j] - y[j - 1]) * (x[j] - x[j - 1]);
    }
    return x.back();
  }
  for (std::size_t j = x.size() - 1; j > 0; --j) {  // from speed 0 downwards
    if (x[j - 1] >= 0.0 || y[j - 1] > thrust) continue;
    if (y[j] == y[j - 1]) return std::min(0.0, x[j]);
    return x[j - 1] + (thrust - y[j - 1]) / (y[j] - y[j - 1]) * (x[j] - x[j - 1]);
  }
  return x.front();
}

AllocationModel::AllocationModel(ThrusterLayout layout) : layout_(std::move(layout)) {
  layout_.finalise();
  const Eigen::Index n = static_cast<Eigen::Index>(layout_.thrusters.size());
  T_.resize(6, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const ThrusterSpec& t = layout_.thrusters[static_cast<std::size_t>(i)];
    T_.block<3, 1>(0, i) = t.direction;
    T_.block<3, 1>(3, i) = t.position.cross(t.direction);
  }
  Eigen::JacobiSVD<Matrix> svd(T_, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vector& sv = svd.singularValues();
  const double tol = 1e-9 * (sv.size() > 0 ? sv[0] : 0.0);
  Vector inv = Vector::Zero(sv.size());
  rank_ = 0;
  for (Eigen::Index k = 0; k < sv.size(); ++k)
    if (sv[k] > tol) {
      inv[k] = 1.0 / sv[k];
      ++rank_;
    }
  Tpinv_ = svd.matrixV() * inv.asDiagonal() * svd.matrixU().transpose();
}

AllocationData::AllocationData(const AllocationModel& m)
    : thrust(Vector::Zero(m.size())), speed(Vector::Zero(m.size())) {}

Status allocate(const AllocationModel& m, const Vector6& tau, AllocationData& d) noexcept {
  const Eigen::Index n = m.size();
  if (d.thrust.size() != n || d.speed.size() != n) return Status::SizeMismatch;
  if (!tau.allFinite()) {
    d.thrust.setZero();
    d.speed.setZero();
    d.achieved.setZero();
    d.scale = 1.0;
    d.saturated = false;
    return Status::NonFiniteInput;
  }
  d.thrust.noalias() = m.pseudoInverse() * tau;
  // Largest common scale keeping every thruster within its (direction dependent) limit.
  double s = 1.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    const ThrusterSpec& t = m.layout().thrusters[static_cast<std::size_t>(i)];
    const double f = d.thrust[i];
    const double lim = f >= 0.0 ? t.max_forward_thrust : t.max_reverse_thrust;
    if (std::fabs(f) > lim) s = std::min(s, lim / std::fabs(f));
  }
  d.scale = s;
  d.saturated = s < 1.0;
  if (d.saturated) d.thrust *= s;
  for (Eigen::Index i = 0; i < n; ++i) {
    const ThrusterSpec& t = m.layout().thrusters[static_cast<std::size_t>(i)];
    d.speed[i] = thrustToSpeed(t, d.thrust[i]);
  }
  d.achieved.noalias() = m.configuration() * d.thrust;
  return Status::Ok;
}

}  // namespace uvms::vehicle
