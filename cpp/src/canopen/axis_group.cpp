#include "uvms/canopen/axis_group.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace uvms::canopen {

void AxisConversion::validate(const std::string& context) const {
  auto bad = [&](const std::string& key, const std::string& what) {
    throw std::invalid_argument(context + "." + key + ": " + what);
  };
  if (!std::isfinite(counts_per_rad) || counts_per_rad == 0.0)
    bad("counts_per_rad", "must be finite and non-zero");
  if (!std::isfinite(offset_counts)) bad("offset_counts", "must be finite");
  if (!std::isfinite(velocity_counts_per_rad_s) || velocity_counts_per_rad_s == 0.0)
    bad("velocity_counts_per_rad_s", "must be finite and non-zero");
  if (!(max_velocity > 0.0)) bad("max_velocity", "must be > 0 rad/s");
  if (std::isfinite(max_velocity) && std::fabs(max_velocity * velocity_counts_per_rad_s) > 2147483647.0)
    bad("max_velocity", "exceeds the INTEGER32 range of the target velocity");
  if (std::isnan(min_position) || std::isnan(max_position) || !(min_position < max_position))
    bad("min_position", "must be < max_position");
}

AxisGroup::AxisGroup(Master& master, std::vector<std::size_t> drives, std::vector<AxisConversion> axes)
    : master_(master), drives_(std::move(drives)), axes_(std::move(axes)) {
  if (drives_.size() != axes_.size())
    throw std::invalid_argument("axis group: " + std::to_string(drives_.size()) + " drives for " +
                                std::to_string(axes_.size()) + " axes");
  if (axes_.empty()) throw std::invalid_argument("axis group: no axes");
  for (std::size_t k = 0; k < axes_.size(); ++k) {
    const std::string ctx = axes_[k].name.empty() ? "axes[" + std::to_string(k) + "]" : axes_[k].name;
    axes_[k].validate(ctx);
    if (drives_[k] >= master_.driveCount())
      throw std::invalid_argument(ctx + ": drive index " + std::to_string(drives_[k]) +
                                  " not in the master (" + std::to_string(master_.driveCount()) + " drives)");
  }
  last_q_ = Vector::Zero(static_cast<Eigen::Index>(axes_.size()));
  valid_.assign(axes_.size(), 0);
}

Status AxisGroup::readPositions(VectorRef q) noexcept {
  if (q.size() != static_cast<Eigen::Index>(axes_.size())) return Status::SizeMismatch;
  bool all = true;
  for (std::size_t k = 0; k < axes_.size(); ++k) {
    const DriveStatus& s = master_.status(drives_[k]);
    const AxisConversion& a = axes_[k];
    const double v = (static_cast<double>(s.position) - a.offset_counts) / a.counts_per_rad;
    // INT32_MIN is the drives' "invalid position" marker (an INTEGER32 cannot carry a NaN).
    const bool ok = s.feedback_valid && s.position != std::numeric_limits<std::int32_t>::min() &&
                    std::isfinite(v) && v >= a.min_position - positionMargin &&
                    v <= a.max_position + positionMargin;
    valid_[k] = ok ? 1 : 0;
    if (ok) last_q_[static_cast<Eigen::Index>(k)] = v;
    all = all && ok;
    q[static_cast<Eigen::Index>(k)] = last_q_[static_cast<Eigen::Index>(k)];
  }
  return all ? Status::Ok : Status::InvalidArgument;
}

Status AxisGroup::readVelocities(VectorRef qdot) const noexcept {
  if (qdot.size() != static_cast<Eigen::Index>(axes_.size())) return Status::SizeMismatch;
  for (std::size_t k = 0; k < axes_.size(); ++k)
    qdot[static_cast<Eigen::Index>(k)] =
        static_cast<double>(master_.status(drives_[k]).velocity) / axes_[k].velocity_counts_per_rad_s;
  return Status::Ok;
}

Status AxisGroup::writeVelocities(ConstVectorRef qdot, bool enable) noexcept {
  if (qdot.size() != static_cast<Eigen::Index>(axes_.size())) {
    writeZero(enable);
    return Status::SizeMismatch;
  }
  if (!qdot.allFinite()) {
    writeZero(enable);
    return Status::NonFiniteInput;
  }
  for (std::size_t k = 0; k < axes_.size(); ++k) {
    const AxisConversion& a = axes_[k];
    double v = qdot[static_cast<Eigen::Index>(k)];
    if (std::fabs(v) > a.max_velocity) {
      v = std::copysign(a.max_velocity, v);
      ++clamped_;
    }
    double c = std::round(v * a.velocity_counts_per_rad_s);
    c = std::fmax(-2147483647.0, std::fmin(2147483647.0, c));
    master_.setCommand(drives_[k], enable, static_cast<std::int32_t>(c));
  }
  return Status::Ok;
}

void AxisGroup::writeZero(bool enable) noexcept {
  for (std::size_t d : drives_) master_.setCommand(d, enable, 0);
}

bool AxisGroup::allOperational() const noexcept {
  for (std::size_t d : drives_)
    if (!master_.status(d).operational()) return false;
  return true;
}

bool AxisGroup::anyFaulted() const noexcept {
  return firstFaulted() < drives_.size();
}

std::size_t AxisGroup::firstFaulted() const noexcept {
  for (std::size_t k = 0; k < drives_.size(); ++k)
    if (master_.status(drives_[k]).faulted()) return k;
  return drives_.size();
}

}  // namespace uvms::canopen
