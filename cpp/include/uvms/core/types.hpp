// Common linear-algebra types. Dynamic sizes are fixed at configuration time and never change in the
// control cycle; fixed-size types are used where the size is physics (3-D, 6-D twists).
#pragma once
#include <Eigen/Core>
#include <Eigen/Geometry>

namespace uvms {

using Vector = Eigen::VectorXd;
using Matrix = Eigen::MatrixXd;
using Vector3 = Eigen::Vector3d;
using Vector6 = Eigen::Matrix<double, 6, 1>;
using Matrix3 = Eigen::Matrix3d;
using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Isometry = Eigen::Isometry3d;

using VectorRef = Eigen::Ref<Vector>;
using ConstVectorRef = Eigen::Ref<const Vector>;
using MatrixRef = Eigen::Ref<Matrix>;
using ConstMatrixRef = Eigen::Ref<const Matrix>;

}  // namespace uvms
