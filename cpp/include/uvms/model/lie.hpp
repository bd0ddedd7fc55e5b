// Elementary SO(3) / twist operators of algorithm.md section 1.4. Everything is allocation-free and
// noexcept; twists are [linear; angular].
#pragma once
#include "uvms/core/transform.hpp"
#include "uvms/core/types.hpp"

namespace uvms {

// [r]x such that skew(r) * s == r.cross(s).
Matrix3 skew(const Vector3& r) noexcept;

// blkdiag(R, R): rotates a [linear; angular] twist.
Matrix6 R6(const Matrix3& R) noexcept;

// Twist transfer Phi(r) = [I -[r]x; 0 I]: twist at point O -> twist at P = O + r (same projection
// frame), i.e. nu_P = nu_O + omega x r. Phi(r)^-1 = Phi(-r).
Matrix6 Phi(const Vector3& r) noexcept;

// Orientation error rho(R1, R2) = theta*k (components on the frame R1, R2 are expressed in) such that
// R2 = exp([theta k]x) R1, computed with the versor lemma, including theta = pi. With R1 = wRt and
// R2 = wRg this is the rotation vector that brings <t> onto <g>.
Vector3 versorLemma(const Matrix3& R1, const Matrix3& R2) noexcept;

// Rotation vector that brings unit vector a onto unit vector b: (a x b)/|a x b| * atan2(|a x b|, a.b).
// Parallel -> 0. Antiparallel -> pi times a deterministic unit axis perpendicular to a (a crossed with
// the coordinate axis least aligned with a, normalised).
Vector3 reducedVersorLemma(const Vector3& a, const Vector3& b) noexcept;

// exp([w]x) (Rodrigues, with a Taylor expansion near zero).
Matrix3 expSO3(const Vector3& w) noexcept;

// log(R)^vee: the rotation vector of R (= versorLemma(I, R)).
Vector3 logSO3(const Matrix3& R) noexcept;

// Nearest rotation matrix (polar decomposition via SVD of a 3x3, allocation-free).
Matrix3 orthonormalize(const Matrix3& R) noexcept;

// The same for a matrix already orthonormal to rounding (a product of rotations, as in the
// integration step): one Newton step of the polar iteration, R <- R (3 I - R^T R) / 2, which squares
// the deviation |R^T R - I| (1e-16 -> 1e-32), instead of a 3x3 SVD every cycle. Deviations above 1e-6
// (a matrix set from elsewhere) take orthonormalize().
Matrix3 reorthonormalize(const Matrix3& R) noexcept;

// Direction-preserving saturation Sat(x, s): if m = max_i |x_i| > s, x <- x * s / m. s <= 0 or a
// non-finite x zeroes x. In place, on any contiguous vector (fixed or dynamic size, or a segment).
void saturate(VectorRef x, double s) noexcept;
Vector3 saturated(const Vector3& x, double s) noexcept;
Vector6 saturated(const Vector6& x, double s) noexcept;

// rpyToRotation, rotationToRpy and makeTransform: uvms/core/transform.hpp (configuration readers use them).

// Cartesian error that brings frame a onto frame b: [b.p - a.p; versorLemma(a.R, b.R)] (world comps).
Vector6 cartesianError(const Isometry& a, const Isometry& b) noexcept;

}  // namespace uvms
