// Elementary operators of algorithm.md section 1.4.
#include "uvms/model/lie.hpp"

#include <Eigen/SVD>
#include <cmath>

namespace uvms {

namespace {
constexpr double kPi = 3.14159265358979323846;
constexpr double kVersorEps = 1e-12;
}  // namespace

Matrix3 skew(const Vector3& r) noexcept {
  Matrix3 s;
  s << 0.0, -r.z(), r.y(), r.z(), 0.0, -r.x(), -r.y(), r.x(), 0.0;
  return s;
}

Matrix6 R6(const Matrix3& R) noexcept {
  Matrix6 m = Matrix6::Zero();
  m.topLeftCorner<3, 3>() = R;
  m.bottomRightCorner<3, 3>() = R;
  return m;
}

Matrix6 Phi(const Vector3& r) noexcept {
  Matrix6 m = Matrix6::Identity();
  m.topRightCorner<3, 3>() = -skew(r);
  return m;
}

Vector3 versorLemma(const Matrix3& R1, const Matrix3& R2) noexcept {
  Vector3 sigma = Vector3::Zero();
  double dots = 0.0;
  for (int j = 0; j < 3; ++j) {
    sigma += R1.col(j).cross(R2.col(j));
    dots += R1.col(j).dot(R2.col(j));
  }
  sigma *= 0.5;
  const double c = 0.5 * (dots - 1.0);
  const double ns = sigma.norm();
  if (ns > kVersorEps) {
    const double theta = std::atan2(ns, c);
    if (c >= 0.0) return sigma * (theta / ns);
    // theta > pi/2: sigma = sin(theta) k loses relative precision as theta -> pi. Take the axis from
    // the symmetric part of R = R2 R1^T instead, (R + R^T)/2 - cos(theta) I = (1 - cos(theta)) k k^T,
    // and its sign from sigma.
    const Matrix3 R = R2 * R1.transpose();
    const Matrix3 B = 0.5 * (R + R.transpose()) - c * Matrix3::Identity();
    int i = 0;
    if (B(1, 1) > B(i, i)) i = 1;
    if (B(2, 2) > B(i, i)) i = 2;
    Vector3 k = B.col(i).normalized();
    if (k.dot(sigma) < 0.0) k = -k;
    return k * theta;
  }
  if (c > 0.0) return Vector3::Zero();
  // theta = pi: R1 + R2 = R1 + Rot(pi k) R1 has columns 2 (k.r1j) k: take the largest one.
  const Matrix3 M = R1 + R2;
  int best = 0;
  for (int j = 1; j < 3; ++j)
    if (M.col(j).squaredNorm() > M.col(best).squaredNorm()) best = j;
  const double n = M.col(best).norm();
  if (!(n > 0.0)) return Vector3::Zero();
  return M.col(best) * (kPi / n);
}

Vector3 reducedVersorLemma(const Vector3& a, const Vector3& b) noexcept {
  const Vector3 c = a.cross(b);
  const double nc = c.norm();
  const double d = a.dot(b);
  if (nc > kVersorEps) return c * (std::atan2(nc, d) / nc);
  if (d >= 0.0) return Vector3::Zero();
  // Antiparallel: deterministic axis perpendicular to a (cross with the least-aligned coordinate axis).
  int k = 0;
  if (std::abs(a.y()) < std::abs(a[k])) k = 1;
  if (std::abs(a.z()) < std::abs(a[k])) k = 2;
  const Vector3 axis = a.cross(Vector3::Unit(k));
  const double na = axis.norm();
  if (!(na > 0.0)) return Vector3::Zero();
  return axis * (kPi / na);
}

Matrix3 expSO3(const Vector3& w) noexcept {
  const double th2 = w.squaredNorm();
  const double th = std::sqrt(th2);
  double a, b;  // R = I + a [w]x + b [w]x^2
  if (th < 1e-5) {
    a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0;
    b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0;
  } else {
    a = std::sin(th) / th;
    b = (1.0 - std::cos(th)) / th2;
  }
  const Matrix3 W = skew(w);
  return Matrix3::Identity() + a * W + b * (W * W);
}

Vector3 logSO3(const Matrix3& R) noexcept {
  return versorLemma(Matrix3::Identity(), R);
}

Matrix3 orthonormalize(const Matrix3& R) noexcept {
  Eigen::JacobiSVD<Matrix3> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Matrix3 U = svd.matrixU();
  const Matrix3& V = svd.matrixV();
  if ((U * V.transpose()).determinant() < 0.0) U.col(2) = -U.col(2);
  return U * V.transpose();
}

Matrix3 reorthonormalize(const Matrix3& R) noexcept {
  Matrix3 M = -(R.transpose() * R);
  M.diagonal().array() += 3.0;  // 3 I - R^T R = 2 I - (R^T R - I)
  // Far from orthonormal (a pose set from outside, not a product of rotations) the single step is not
  // enough, or diverges: the SVD then.
  if (!((M - 2.0 * Matrix3::Identity()).cwiseAbs().maxCoeff() <= 1e-6)) return orthonormalize(R);
  return 0.5 * (R * M);
}

void saturate(VectorRef x, double s) noexcept {
  if (!x.allFinite() || !(s > 0.0)) {
    x.setZero();
    return;
  }
  if (x.size() == 0) return;
  const double m = x.cwiseAbs().maxCoeff();
  if (m > s) x *= s / m;
}

Vector3 saturated(const Vector3& x, double s) noexcept {
  Vector3 y = x;
  saturate(y, s);
  return y;
}

Vector6 saturated(const Vector6& x, double s) noexcept {
  Vector6 y = x;
  saturate(y, s);
  return y;
}

Vector6 cartesianError(const Isometry& a, const Isometry& b) noexcept {
  Vector6 e;
  e.head<3>() = b.translation() - a.translation();
  e.tail<3>() = versorLemma(a.linear(), b.linear());
  return e;
}

}  // namespace uvms
