// Homogeneous-transform helpers shared by the configuration reader (core) and the kinematics (model).
// Roll-pitch-yaw in the URDF convention R = Rz(yaw) Ry(pitch) Rx(roll).
#pragma once
#include "uvms/core/types.hpp"

namespace uvms {

Matrix3 rpyToRotation(double roll, double pitch, double yaw) noexcept;
Vector3 rotationToRpy(const Matrix3& R) noexcept;  // inverse of rpyToRotation, pitch in [-pi/2, pi/2]
Isometry makeTransform(const Vector3& xyz, const Vector3& rpy) noexcept;

}  // namespace uvms
