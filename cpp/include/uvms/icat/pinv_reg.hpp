// Regularised pseudo-inverse pinv_reg(X; lambda, eta) (algorithm.md section 2.2).
#pragma once
#include "uvms/core/types.hpp"

namespace uvms::icat {

// Damping b(s) = DecBell(s; 0, eta; 0, lambda): lambda at s = 0, zero for s >= eta.
double regDamping(double s, double lambda, double eta) noexcept;

// Regularised inverse of one singular value: f(s) = s / (s^2 + b(s)), with f(0) = 0.
double regInverse(double s, double lambda, double eta) noexcept;

// Reference implementation through a full SVD of X (any shape p x q; returns q x p). Allocates: use it
// at configuration time and in tests, not in the control cycle. Throws std::invalid_argument when
// lambda < 0 or eta < 0 (lambda > 0 with eta == 0 means no regularisation).
Matrix pinvReg(const Matrix& X, double lambda, double eta);

}  // namespace uvms::icat
