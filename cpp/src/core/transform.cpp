// Roll-pitch-yaw transforms (see transform.hpp).
#include "uvms/core/transform.hpp"

#include <cmath>

namespace uvms {

Matrix3 rpyToRotation(double roll, double pitch, double yaw) noexcept {
  return (Eigen::AngleAxisd(yaw, Vector3::UnitZ()) * Eigen::AngleAxisd(pitch, Vector3::UnitY()) *
          Eigen::AngleAxisd(roll, Vector3::UnitX()))
      .toRotationMatrix();
}

Vector3 rotationToRpy(const Matrix3& R) noexcept {
  const double pitch = std::atan2(-R(2, 0), std::sqrt(R(0, 0) * R(0, 0) + R(1, 0) * R(1, 0)));
  double roll, yaw;
  if (std::abs(std::cos(pitch)) > 1e-9) {
    roll = std::atan2(R(2, 1), R(2, 2));
    yaw = std::atan2(R(1, 0), R(0, 0));
  } else {  // gimbal lock: put everything in yaw
    roll = 0.0;
    yaw = std::atan2(-R(0, 1), R(1, 1));
  }
  return Vector3(roll, pitch, yaw);
}

Isometry makeTransform(const Vector3& xyz, const Vector3& rpy) noexcept {
  Isometry T = Isometry::Identity();
  T.linear() = rpyToRotation(rpy.x(), rpy.y(), rpy.z());
  T.translation() = xyz;
  return T;
}

}  // namespace uvms
