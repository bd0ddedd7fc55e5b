#include "uvms/icat/pinv_reg.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <stdexcept>

#include "uvms/icat/bells.hpp"

namespace uvms::icat {

double regDamping(double s, double lambda, double eta) noexcept {
  if (!(eta > 0.0)) return 0.0;
  return decBell(s, 0.0, eta, 0.0, lambda);
}

double regInverse(double s, double lambda, double eta) noexcept {
  // Odd extension (a symmetric matrix's tiny negative rounding eigenvalues map like -|s|, as in the SVD).
  const double as = std::abs(s);
  if (as == 0.0) return 0.0;
  const double den = s * s + regDamping(as, lambda, eta);
  return s / den;
}

Matrix pinvReg(const Matrix& X, double lambda, double eta) {
  if (!(lambda >= 0.0) || !(eta >= 0.0) || !std::isfinite(lambda) || !std::isfinite(eta))
    throw std::invalid_argument("pinvReg: lambda and eta must be finite and >= 0");
  if (X.size() == 0) return Matrix::Zero(X.cols(), X.rows());
  Eigen::JacobiSVD<Matrix> svd(X, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vector& s = svd.singularValues();
  Vector sp(s.size());
  for (Eigen::Index i = 0; i < s.size(); ++i) sp(i) = regInverse(s(i), lambda, eta);
  const Eigen::Index k = s.size();
  return svd.matrixV().leftCols(k) * sp.asDiagonal() * svd.matrixU().leftCols(k).transpose();
}

}  // namespace uvms::icat
