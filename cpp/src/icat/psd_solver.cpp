// PsdSolver's spectral path: Householder tridiagonalisation and the implicit symmetric tridiagonal QR
// with the rotations logged.
//
// qrStep follows Eigen's internal tridiagonal_qr_step (Eigen/src/Eigenvalues/SelfAdjointEigenSolver.h,
// Copyright (C) 2008-2010 Gael Guennebaud, 2010 Jitse Niesen): the same shifts, sweeps and deflation,
// with the Givens coefficients and the shift's square root in closed form. Eigen is MPL-2.0; this file,
// containing that adapted code, is therefore covered by the Mozilla Public License 2.0
// (https://mozilla.org/MPL/2.0/).
#include <algorithm>
#include <cmath>
#include <limits>

#include "detail.hpp"

namespace uvms::icat::detail {

namespace {

// One Francis step with Wilkinson shift on the unreduced block [start, end] (Eigen's
// tridiagonal_qr_step), recording each rotation instead of applying it to a d x d matrix.
bool qrStep(double* diag, double* sub, int start, int end, RotationLog& log, double* vec) noexcept {
  const double td = (diag[end - 1] - diag[end]) * 0.5;
  const double e = sub[end - 1];
  double mu = diag[end];
  if (td == 0.0) {
    mu -= std::abs(e);
  } else if (e != 0.0) {
    const double e2 = e * e;
    // The shift only steers convergence (every rotation stays exactly orthogonal whatever mu is), so
    // sqrt(td^2 + e^2) serves as well as a correctly rounded hypot at a fraction of the cost; the
    // matrix is scaled to [-1, 1], nothing overflows, and an underflowed sum falls back to hypot.
    const double hh = td * td + e2;
    const double h = hh > 1e-280 ? std::sqrt(hh) : std::hypot(td, e);
    if (e2 == 0.0)
      mu -= e / ((td + (td > 0.0 ? h : -h)) / e);
    else
      mu -= e2 / (td + (td > 0.0 ? h : -h));
  }
  double x = diag[start] - mu;
  double z = sub[start];
  for (int k = start; k < end && z != 0.0; ++k) {
    if (log.count == RotationLog::kCapacity) return false;
    // Givens rotation with [c -s; s c]^T [x; z] = [r; 0]: Eigen's makeGivens gives c = x / r,
    // s = -z / r in every branch; in that closed form the dependency chain through the sweep has one
    // division less. Tiny operands (x^2 + z^2 underflowing) take Eigen's scaled form.
    double c, s;
    const double rr = x * x + z * z;
    if (rr > 1e-280) {
      const double inv = 1.0 / std::sqrt(rr);
      c = x * inv;
      s = -z * inv;
    } else {
      Eigen::JacobiRotation<double> rot;
      rot.makeGivens(x, z);
      c = rot.c();
      s = rot.s();
    }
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
    if (vec) {
      // Applied as made: independent of the sweep's own dependency chain, so it overlaps with it.
      const double vk = vec[k], vk1 = vec[k + 1];
      vec[k] = c * vk - s * vk1;
      vec[k + 1] = s * vk + c * vk1;
    }
    log.k[log.count] = k;
    log.c[log.count] = c;
    log.s[log.count] = s;
    ++log.count;
  }
  return true;
}

}  // namespace

void tridiagonalize(SMat& A, SVec& diag, SVec& sub, SVec& hcoeffs) noexcept {
  const int n = static_cast<int>(A.rows());
  diag.resize(n);
  sub.resize(n - 1);
  hcoeffs.resize(n - 1);
  double h[kMaxDim];
  // Both triangles are kept (the updates below run over whole columns): start from the lower one.
  A.triangularView<Eigen::StrictlyUpper>() = A.transpose();
  for (int i = 0; i < n - 1; ++i) {
    // Reflector of x = A(i+1:n, i) (Eigen's makeHouseholderInPlace): v = [1; x(1:) / (x0 - beta)].
    const int r0 = i + 1;
    double tailSq = 0.0;
    for (int j = r0 + 1; j < n; ++j) tailSq += A(j, i) * A(j, i);
    const double c0 = A(r0, i);
    double tau = 0.0, beta = c0;
    if (tailSq <= std::numeric_limits<double>::min()) {
      for (int j = r0 + 1; j < n; ++j) A(j, i) = 0.0;
    } else {
      beta = std::sqrt(c0 * c0 + tailSq);
      if (c0 >= 0.0) beta = -beta;
      const double inv = 1.0 / (c0 - beta);
      for (int j = r0 + 1; j < n; ++j) A(j, i) *= inv;
      tau = (beta - c0) / beta;
    }
    A(r0, i) = 1.0;
    // h = tau A22 v, h -= (tau / 2)(h.v) v, A22 -= v h^T + h v^T on the whole square block: column by
    // column these are contiguous axpy loops the compiler vectorises (the lower-triangle-only form needs
    // a dot product per column, which it cannot).
    const int len = n - r0;
    const double* __restrict v = &A(r0, i);
    double* __restrict hp = h + r0;
    for (int j = 0; j < len; ++j) hp[j] = 0.0;
    int c = 0;
    for (; c + 1 < len; c += 2) {  // two columns per pass: half the loads and stores of h
      const double* __restrict a0 = &A(r0, r0 + c);
      const double* __restrict a1 = a0 + A.outerStride();
      const double v0 = v[c], v1 = v[c + 1];
      for (int j = 0; j < len; ++j) hp[j] += a0[j] * v0 + a1[j] * v1;
    }
    if (c < len) {
      const double* __restrict a = &A(r0, r0 + c);
      const double vc = v[c];
      for (int j = 0; j < len; ++j) hp[j] += a[j] * vc;
    }
    double hv = 0.0;
    for (int j = 0; j < len; ++j) {
      hp[j] *= tau;
      hv += hp[j] * v[j];
    }
    const double k = -0.5 * tau * hv;
    for (int j = 0; j < len; ++j) hp[j] += k * v[j];
    c = 0;
    for (; c + 1 < len; c += 2) {  // two columns per pass share the loads of v and h
      double* __restrict a0 = &A(r0, r0 + c);
      double* __restrict a1 = a0 + A.outerStride();
      const double h0 = hp[c], v0 = v[c], h1 = hp[c + 1], v1 = v[c + 1];
      for (int j = 0; j < len; ++j) {
        a0[j] -= v[j] * h0 + hp[j] * v0;
        a1[j] -= v[j] * h1 + hp[j] * v1;
      }
    }
    if (c < len) {
      double* __restrict a = &A(r0, r0 + c);
      const double hc = hp[c], vc = v[c];
      for (int j = 0; j < len; ++j) a[j] -= v[j] * hc + hp[j] * vc;
    }
    A(r0, i) = beta;
    hcoeffs(i) = tau;
  }
  for (int i = 0; i < n; ++i) diag(i) = A(i, i);
  for (int i = 0; i < n - 1; ++i) sub(i) = A(i + 1, i);
}

void applyReflectors(const SMat& A, const SVec& hcoeffs, SVec& x, bool transpose) noexcept {
  const int n = static_cast<int>(A.rows());
  // H = H_0 ... H_{n-2}, H_i = I - tau_i v_i v_i^T on rows i+1.., v_i = [1; A(i+2:n, i)]; each H_i is
  // symmetric, so H^T x applies H_0 first and H x applies H_{n-2} first.
  for (int t = 0; t < n - 1; ++t) {
    const int i = transpose ? t : n - 2 - t;
    const double tau = hcoeffs(i);
    if (tau == 0.0) continue;
    double dot = x(i + 1);
    for (int j = i + 2; j < n; ++j) dot += A(j, i) * x(j);
    dot *= tau;
    x(i + 1) -= dot;
    for (int j = i + 2; j < n; ++j) x(j) -= dot * A(j, i);
  }
}

void formEigenvectors(const SMat& A, const SVec& hcoeffs, const RotationLog& log, SMat& V) noexcept {
  const int n = static_cast<int>(A.rows());
  V.setIdentity(n, n);
  // H = H_0 ... H_{n-2} applied to I: H_{n-2} first. H_i touches rows i+1.. only, and columns <= i of
  // the partial product are still unit vectors there, so each H_i updates columns i+1.. only.
  for (int i = n - 2; i >= 0; --i) {
    const double tau = hcoeffs(i);
    if (tau == 0.0) continue;
    for (int col = i + 1; col < n; ++col) {
      double dot = V(i + 1, col);
      for (int j = i + 2; j < n; ++j) dot += A(j, i) * V(j, col);
      dot *= tau;
      V(i + 1, col) -= dot;
      for (int j = i + 2; j < n; ++j) V(j, col) -= dot * A(j, i);
    }
  }
  for (int t = 0; t < log.count; ++t) {
    const int k = log.k[t];
    const double c = log.c[t], s = log.s[t];
    double* x = &V(0, k);
    double* y = &V(0, k + 1);
    for (int i = 0; i < n; ++i) {
      const double xi = x[i], yi = y[i];
      x[i] = c * xi - s * yi;
      y[i] = s * xi + c * yi;
    }
  }
}

bool tridiagonalEigen(double* diag, double* sub, int n, RotationLog& log, double* x) noexcept {
  // Deflation and block search of Eigen's computeFromTridiagonal_impl.
  constexpr int kMaxIterations = 30;  // SelfAdjointEigenSolver::m_maxIterations
  const double considerAsZero = std::numeric_limits<double>::min();
  const double precisionInv = 1.0 / std::numeric_limits<double>::epsilon();
  // Plus an absolute test against the matrix norm: an off-diagonal below eps |T| perturbs the
  // eigenvalues by no more than the rounding already in T (Weyl), the accuracy of the SVD reference too;
  // resolving the numerically-zero eigenvalues of a rank-deficient S to their own relative precision
  // (Eigen's criterion alone) costs QR sweeps that change nothing above that noise.
  double tnorm = 0.0;
  for (int i = 0; i < n; ++i) tnorm = std::max(tnorm, std::abs(diag[i]));
  for (int i = 0; i + 1 < n; ++i) tnorm = std::max(tnorm, std::abs(sub[i]));
  const double absoluteZero = std::numeric_limits<double>::epsilon() * tnorm;
  log.count = 0;
  int end = n - 1;
  int start = 0;
  int iter = 0;
  while (end > 0) {
    for (int i = start; i < end; ++i) {
      if (std::abs(sub[i]) < considerAsZero || std::abs(sub[i]) <= absoluteZero) {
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
    if (!qrStep(diag, sub, start, end, log, x)) return false;
  }
  return true;
}

}  // namespace uvms::icat::detail
