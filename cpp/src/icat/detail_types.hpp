// Workspace types of the fast iCAT solver. Not a public header.
//
// All workspace uses Eigen matrices with a compile-time *maximum* size (kMaxDim), so that neither they
// nor Eigen's decompositions and temporaries on them ever touch the heap, whatever the run-time sizes.
#pragma once
#include <Eigen/Core>

namespace uvms::icat::detail {

constexpr int kMaxDim = 32;  // maximum dof and maximum rows of one level
using SMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxDim, kMaxDim>;
using SVec = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxDim, 1>;

}  // namespace uvms::icat::detail
