// The implicit symmetric tridiagonal QR of PsdSolver's spectral path, with the rotations logged.
#include <cmath>
#include <limits>

#include "detail.hpp"

namespace uvms::icat::detail {

namespace {

// One Francis step with Wilkinson shift on the unreduced block [start, end] (Eigen's
// tridiagonal_qr_step, line by line), recording each rotation instead of applying it to a d x d matrix.
bool qrStep(double* diag, double* sub, int start, int end, RotationLog& log) noexcept {
  const double td = (diag[end - 1] - diag[end]) * 0.5;
  const double e = sub[end - 1];
  double mu = diag[end];
  if (td == 0.0) {
    mu -= std::abs(e);
  } else if (e != 0.0) {
    const double e2 = e * e;
    const double h = std::hypot(td, e);
    if (e2 == 0.0)
      mu -= e / ((td + (td > 0.0 ? h : -h)) / e);
    else
      mu -= e2 / (td + (td > 0.0 ? h : -h));
  }
  double x = diag[start] - mu;
  double z = sub[start];
  for (int k = start; k < end && z != 0.0; ++k) {
    if (log.count == RotationLog::kCapacity) return false;
    Eigen::JacobiRotation<double> rot;
    rot.makeGivens(x, z);
    const double c = rot.c(), s = rot.s();
    const double sdk = s * diag[k] + c * sub[k];
    const double dkp1 = s * sub[k] + c * diag[k + 1];
    diag[k] = c * (c * diag[k] - s * sub[k]) - s * (c * sub[k] - s * diag[k + 1]);
    diag[k + 1] = s * sdk + c * dkp1;
    sub[k] = c * sdk - s * dkp1;
    if (k > start) sub[k - 1] = c * sub[k - 1] - s * z;
    x = sub[k];
    if (k < end - 1) {
      z = -s * sub[k + 1];
      sub[k + 1] = c * sub[k + 1];
    }
    log.k[log.count] = k;
    log.c[log.count] = c;
    log.s[log.count] = s;
    ++log.count;
  }
  return true;
}

}  // namespace

bool tridiagonalEigen(double* diag, double* sub, int n, RotationLog& log) noexcept {
  // Deflation and block search of Eigen's computeFromTridiagonal_impl.
  constexpr int kMaxIterations = 30;  // SelfAdjointEigenSolver::m_maxIterations
  const double considerAsZero = std::numeric_limits<double>::min();
  const double precisionInv = 1.0 / std::numeric_limits<double>::epsilon();
  log.count = 0;
  int end = n - 1;
  int start = 0;
  int iter = 0;
  while (end > 0) {
    for (int i = start; i < end; ++i) {
      if (std::abs(sub[i]) < considerAsZero) {
        sub[i] = 0.0;
      } else {
        const double scaled = precisionInv * sub[i];
        if (scaled * scaled <= std::abs(diag[i]) + std::abs(diag[i + 1])) sub[i] = 0.0;
      }
    }
    while (end > 0 && sub[end - 1] == 0.0) --end;
    if (end <= 0) break;
    if (++iter > kMaxIterations * n) return false;
    start = end - 1;
    while (start > 0 && sub[start - 1] != 0.0) --start;
    if (!qrStep(diag, sub, start, end, log)) return false;
  }
  return true;
}

}  // namespace uvms::icat::detail
