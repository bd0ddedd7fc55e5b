// Cholesky factorisation and solves of the solver's small symmetric matrices. Not a public header.
//
// Why not Eigen::LLT: at d <= 32 its blocked driver, generic triangular solves and matrix-vector
// products cost more than the arithmetic (about 7 % of a mission cycle); this is the same unblocked
// algorithm (same positivity test) as plain loops the compiler vectorises.
#pragma once
#include "detail_types.hpp"

namespace uvms::icat::detail {

struct Cholesky {
  SMat L;        // lower factor, S - shift I = L L^T (only the lower triangle is meaningful)
  SVec invDiag;  // 1 / L(i, i): the solves multiply by it (a division on their dependency chain costs
                 // three times a multiplication)

  // Factors S - shift I from S's lower triangle. False (L unusable) when a pivot is not positive,
  // i.e. S - shift I is not numerically positive definite; that test is what Eigen::LLT reports.
  bool compute(const SMat& S, double shift = 0.0) noexcept;
  // b <- (L L^T)^-1 b, b with one or more columns.
  void solveInPlace(SMat& b) const noexcept;
  void solveInPlace(SVec& b) const noexcept;
};

}  // namespace uvms::icat::detail
