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
#include "simd.hpp"

namespace uvms::icat::detail {

namespace {

// Sum of a[i] b[i] in two interleaved partial sums: the reductions of the reflectors are short and on
// the algorithm's dependency chain, where one running sum waits an add latency per entry.
inline double dot2(const double* a, const double* b, int n) noexcept {
  double s0 = 0.0, s1 = 0.0;
  int i = 0;
  for (; i + 1 < n; i += 2) {
    s0 += a[i] * b[i];
    s1 += a[i + 1] * b[i + 1];
  }
  if (i < n) s0 += a[i] * b[i];
  return s0 + s1;
}

// One Francis step with Wilkinson shift on the unreduced block [start, end] (Eigen's
// tridiagonal_qr_step), recording each rotation instead of applying it to a d x d matrix.
__attribute__((always_inline)) inline bool qrStep(double* __restrict diag, double* __restrict sub, int start,
                                                  int end, RotationLog& log,
                                                  double* __restrict vec) noexcept {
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
  if (log.count + (end - start) > RotationLog::kCapacity) return false;
  // The sweep's running entries are carried in locals (dk = diag[k], ek = sub[k], ep = sub[k-1] as the
  // previous rotation left them): through the arrays, the stores to diag, sub, vec and the log (which
  // the compiler must assume alias) forced a reload of every operand after every store.
  int* __restrict lk = log.k + log.count;
  double* __restrict lc = log.c + log.count;
  double* __restrict ls = log.s + log.count;
  double dk = diag[start], ek = sub[start], ep = 0.0;
  // vec[k] likewise (vk): rotation k's second entry is rotation k+1's first. Through memory, the pair
  // would be loaded as one 16-byte vector overlapping the previous pair's store, which the processor
  // cannot forward (a stall of ~15 cycles per rotation).
  double vk = vec ? vec[start] : 0.0;
  int k = start;
  for (; k < end && z != 0.0; ++k) {
    // Givens rotation with [c -s; s c]^T [x; z] = [r; 0]: Eigen's makeGivens gives c = x / r,
    // s = -z / r in every branch; in that closed form the sweep's dependency chain (through x and z to
    // the next rotation) holds one square root and one division, the two divisions running side by
    // side. Tiny operands (x^2 + z^2 underflowing) take Eigen's scaled form.
    double c, s;
    const double rr = x * x + z * z;
    if (rr > 1e-280) {
      const double r = std::sqrt(rr);
      c = x / r;
      s = -z / r;
    } else {
      Eigen::JacobiRotation<double> rot;
      rot.makeGivens(x, z);
      c = rot.c();
      s = rot.s();
    }
    const double dk1 = diag[k + 1];
    const double sdk = s * dk + c * ek;
    const double dkp1 = s * ek + c * dk1;
    diag[k] = c * (c * dk - s * ek) - s * (c * ek - s * dk1);
    dk = s * sdk + c * dkp1;
    const double sk = c * sdk - s * dkp1;
    if (k > start) sub[k - 1] = c * ep - s * z;
    sub[k] = sk;
    ep = sk;
    x = sk;
    if (k < end - 1) {
      const double e1 = sub[k + 1];
      z = -s * e1;
      ek = c * e1;
      sub[k + 1] = ek;
    }
    if (vec) {
      // Applied as made: independent of the sweep's own dependency chain, so it overlaps with it.
      const double vk1 = vec[k + 1];
      vec[k] = c * vk - s * vk1;
      vk = s * vk + c * vk1;
    }
    *lk++ = k;
    *lc++ = c;
    *ls++ = s;
  }
  if (k > start) {
    diag[k] = dk;
    if (vec) vec[k] = vk;
  }
  log.count += k - start;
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
    const double* tail = A.col(i).data() + r0 + 1;  // (pointer arithmetic: may be one past the end)
    const double tailSq = dot2(tail, tail, n - r0 - 1);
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
    for (int j = 0; j < len; ++j) hp[j] *= tau;
    const double hv = dot2(hp, v, len);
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
    double dot = x(i + 1) + dot2(A.col(i).data() + i + 2, x.data() + i + 2, n - i - 2);
    dot *= tau;
    x(i + 1) -= dot;
    subtractScaled(x.data(), A.col(i).data(), dot, i + 2, n);  // consecutive reflectors: begin moves by one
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
      double dot = V(i + 1, col) + dot2(A.col(i).data() + i + 2, V.col(col).data() + i + 2, n - i - 2);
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

namespace {

__attribute__((always_inline)) inline bool tridiagonalEigenBody(double* diag, double* sub, int n,
                                                                RotationLog& log, double* x) noexcept {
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

bool tridiagonalEigenBase(double* diag, double* sub, int n, RotationLog& log, double* x) noexcept {
  return tridiagonalEigenBody(diag, sub, n, log, x);
}

// The same scalar code in the AVX (VEX) encoding, used where small_gemm's AVX kernels are: its
// three-operand forms save the register copies of SSE2's two-operand ones (about 12 % of this loop's
// instructions). Same operations in the same order and no FMA in target "avx": bit-identical results.
// The build itself targets baseline x86-64 (a vehicle computer may lack AVX, and Eigen's types must
// keep one layout in every translation unit); this function sees only raw pointers.
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
__attribute__((target("avx")))
#endif
bool tridiagonalEigenAvx(double* diag, double* sub, int n, RotationLog& log, double* x) noexcept {
  return tridiagonalEigenBody(diag, sub, n, log, x);
}

}  // namespace

void applyRotations(const RotationLog& log, double* w) noexcept {
  // Last to first; in a reversed sweep rotation (i, i+1) follows (i+1, i+2), so w[i+1] is the entry
  // the previous rotation left in `held` (kept in a register, for the store-forwarding reason of
  // qrStep). held = -1: nothing pending.
  int held = -1;
  double hv = 0.0;
  for (int t = log.count - 1; t >= 0; --t) {
    const int i = log.k[t];
    const double c = log.c[t], s = log.s[t];
    if (i + 1 != held) {
      if (held >= 0) w[held] = hv;
      hv = w[i + 1];
    }
    const double x = w[i], y = hv;
    w[i + 1] = c * y - s * x;
    hv = c * x + s * y;
    held = i;
  }
  if (held >= 0) w[held] = hv;
}

bool tridiagonalEigen(double* diag, double* sub, int n, RotationLog& log, double* x) noexcept {
  return (wideKernelsInUse() ? tridiagonalEigenAvx : tridiagonalEigenBase)(diag, sub, n, log, x);
}

}  // namespace uvms::icat::detail
