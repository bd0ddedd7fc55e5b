// Internal building blocks of the fast iCAT solver. Not a public header. Workspace types (fixed
// maximum sizes, never on the heap) in detail_types.hpp.
#pragma once
#include <Eigen/Eigenvalues>
#include <Eigen/QR>  // the factored form's fallback: HouseholderQR
#include <algorithm>
#include <cmath>

#include "cholesky.hpp"
#include "detail_types.hpp"
#include "small_gemm.hpp"
#include "uvms/icat/hierarchy.hpp"
#include "uvms/icat/pinv_reg.hpp"

namespace uvms::icat::detail {
// Y of the factored form has up to (rows + r) < dof rows; the N x N form never exceeds dof.

// Givens rotations of the implicit symmetric tridiagonal QR, in the order they were made. Their product
// (applied on the right of I) is the eigenvector matrix of the tridiagonal matrix, so it never has to be
// formed: applying them to the (few) right-hand-side columns costs 6 flops per rotation and column
// instead of 6 d per rotation for the d x d eigenvector matrix.
struct RotationLog {
  static constexpr int kCapacity = 4096;  // ~d^2 rotations are typical (d <= 32); overflow -> fallback
  int count = 0;
  int k[kCapacity];
  double c[kCapacity];
  double s[kCapacity];
};

// Eigenvalues of the symmetric tridiagonal matrix (diag, sub) of size n by Eigen's implicit QR with
// Wilkinson shift (the same iteration as SelfAdjointEigenSolver), logging the rotations. On return
// diag holds the eigenvalues, unsorted, eigenvalue i belonging to eigenvector column i. If x is given
// (n entries), x <- G^T x on the way (G the product of the rotations). Returns false on no convergence
// (Eigen's 30 n iteration limit) or when the log would overflow; x is then partly rotated.
bool tridiagonalEigen(double* diag, double* sub, int n, RotationLog& log, double* x = nullptr) noexcept;

// x <- G x for G the product of the logged rotations (the eigenvector matrix of the tridiagonal).
void applyRotations(const RotationLog& log, double* x) noexcept;

// Householder tridiagonalisation of the symmetric A (n x n, lower triangle read) in place, the same
// reflectors as Eigen's tridiagonalization_inplace but as plain loops (at n <= 32 Eigen's generic SYMV
// and rank-2 update are overhead-dominated): diag, sub get the tridiagonal, the essential part of
// reflector i is stored below the subdiagonal of column i, hcoeffs(i) its tau.
void tridiagonalize(SMat& A, SVec& diag, SVec& sub, SVec& hcoeffs) noexcept;
// x <- H^T x (transpose) or x <- H x for H = H_0 ... H_{n-2} of tridiagonalize().
void applyReflectors(const SMat& A, const SVec& hcoeffs, SVec& x, bool transpose) noexcept;
// V = H G: the eigenvector matrix of the tridiagonalised A, from its reflectors (tridiagonalize()) and
// the logged QR rotations (tridiagonalEigen()), each rotation applied on the right in order, as Eigen's
// QR step applies it to its eigenvector matrix.
void formEigenvectors(const SMat& A, const SVec& hcoeffs, const RotationLog& log, SMat& V) noexcept;

// out = pinv_reg(S; lambda, eta) * rhs for a symmetric positive semi-definite S (d x d).
// Shortcut (3): if LLT of S - eta I succeeds, every eigenvalue exceeds eta, b(.) = 0 there and
// pinv_reg(S) = S^-1 exactly (two triangular solves). Otherwise the spectral form V f(L) V^T rhs with
// f(s) = s / (s^2 + b(s)) on the eigenvalues (shortcut (1)), where V = H G (H: Householder
// tridiagonalisation, G: the QR rotations) is applied to a one-column rhs factor by factor and never
// formed.
struct PsdSolver {
  Cholesky chol;
  Eigen::SelfAdjointEigenSolver<SMat> eig;  // fallback: no QR convergence or the rotation log overflowed
  SVec hcoeffs;
  SVec work;
  RotationLog rot;
  SMat shifted;
  SMat V;  // eigenvectors, several right-hand-side columns
  SMat tmp;
  SVec f;
  SVec diag;
  SVec sub;
  int choleskyCount = 0;
  int eigenCount = 0;

  // aboveEta: the caller has proved every eigenvalue of S exceeds eta, so the test factorisation of
  // S - eta I is skipped (the result is the same S^-1 rhs).
  template <typename Rhs, typename Out>
  void apply(const SMat& S, double lambda, double eta, const Rhs& rhs, Out& out,
             bool aboveEta = false) noexcept;
};

// Workspace and algorithm of one level, on the compacted active rows.
struct LevelCore {
  // compacted inputs
  SMat Jc;   // m' x N active rows of J
  SVec ac;   // m' activations (> 0)
  SVec xc;   // m' references
  SVec sa;   // sqrt(a)
  SVec a32;  // a^(3/2)
  SMat Gc;   // m' x N  G = Jc Q
  SMat F;    // m' x N  sqrt(A) G
  SMat S;    // Gram / normal matrix
  SMat rhs;
  SMat Z;
  SMat X1;   // N x m'
  SMat X2;   // N x m'
  SMat Wc;   // m' x m'
  SMat QX2;  // N x m'
  SMat Kc;   // N x m'
  SMat E;    // N x N (I - Q)^T (I - Q)
  SMat Y;    // (m'+r) x N
  SMat RVt;  // r x N
  SVec tmpm;
  SVec tmpN;
  SVec v1, v2, v3;
  SMat Ft;   // F^T (or U^T, E^T) for the products with a transposed left operand
  SMat FtF;  // F^T F of the dense control-regularised form, kept for the damping level's X2
  int idx[kMaxDim];
  int m = 0;                  // active rows
  bool jIsIdentity = false;   // J = I with A = I (the final damping level): G = Q, F = G exactly
  bool jIsSelection = false;  // every gathered row of J a unit row: G = rows sel of Q, J rho = rho(sel)
  int sel[kMaxDim];
  PsdSolver psd;
  Eigen::HouseholderQR<SMat> qr;
  Cholesky cholR;
  SMat UtU;
};

// Dense I - Q factored as U V^T (shortcut (4)); valid while r < N.
struct Factors {
  SMat U;
  SMat V;
  int r = 0;
  bool valid = true;
};

// Gathers the active rows (a_i * scale > 0) of (J, a, xref) into core.
void gatherActive(ConstMatrixRef J, ConstVectorRef a, double scale, const double* xref,
                  LevelCore& c) noexcept;

// Computes X2, X1, Wc, QX2, Kc for the gathered level given dense Q, with optional factors
// (nullptr: build the N x N control-regularised matrix from Q, unless qIsIdentity).
void computeLevel(const SMat& Q, bool qIsIdentity, const Factors* factors, const Regularisation& reg,
                  double w, LevelCore& c) noexcept;

// Vector form used by solve(): delta = Q X2 W r = K r without forming X1, W or K (X1 and W are only
// ever applied to the vector r). If needQUpdate, X2 and QX2 (for Q <- Q - QX2 G and the factors) are
// formed as matrices; otherwise (final damping level) X2 is applied to a vector only.
void computeLevelDelta(const SMat& Q, bool qIsIdentity, const Factors* factors, const Regularisation& reg,
                       double w, LevelCore& c, const SVec& r, bool needQUpdate, SVec& delta) noexcept;

template <typename Rhs, typename Out>
void PsdSolver::apply(const SMat& Sm, double lambda, double eta, const Rhs& rhs, Out& out,
                      bool aboveEta) noexcept {
  const Eigen::Index d = Sm.rows();
  if (d == 1) {
    // 1 x 1: the eigenvalue is the entry itself (exactly the formula, no factorisation).
    const double s0 = Sm(0, 0);
    if (s0 > eta && s0 > 0.0)
      ++choleskyCount;
    else
      ++eigenCount;
    out = regInverse(s0, lambda, eta) * rhs;
    return;
  }
  if (aboveEta || chol.compute(Sm, eta)) {
    ++choleskyCount;
    if (chol.compute(Sm)) {
      out = rhs;
      chol.solveInPlace(out);
      return;
    }
  }
  ++eigenCount;
  // Spectral form V f(L) V^T rhs. Scale to [-1, 1] like SelfAdjointEigenSolver (no over- or underflow in
  // the QR), lower triangle only.
  double scale = 0.0;
  for (Eigen::Index j = 0; j < d; ++j)
    for (Eigen::Index i = j; i < d; ++i) scale = std::max(scale, std::abs(Sm(i, j)));
  if (scale == 0.0) scale = 1.0;
  shifted = Sm / scale;
  tridiagonalize(shifted, diag, sub, hcoeffs);
  // One column, where the saving is largest: V is never formed (O(d^2) per rotation sweep instead of
  // O(d^3)): work = G^T H^T rhs (G^T applied by the QR as it goes), scaled by f(eigenvalue), then
  // out = H G work.
  const bool vector = rhs.cols() == 1;
  if (vector) {
    work = rhs;
    applyReflectors(shifted, hcoeffs, work, true);
  }
  if (tridiagonalEigen(diag.data(), sub.data(), static_cast<int>(d), rot, vector ? work.data() : nullptr)) {
    if (vector) {
      for (Eigen::Index i = 0; i < d; ++i) work(i, 0) *= regInverse(diag(i) * scale, lambda, eta);
      applyRotations(rot, work.data());
      applyReflectors(shifted, hcoeffs, work, false);
      out = work;
      return;
    }
    // Several columns (X2 for Q's update): V formed explicitly, as SelfAdjointEigenSolver does, which
    // kept the rounding closer to the SVD reference than applying the factors column by column (hardest
    // test trial 6.5e-13 vs 1.1e-12 relative), without Eigen's generic small-size overhead.
    formEigenvectors(shifted, hcoeffs, rot, V);
    f.resize(d);
    for (Eigen::Index i = 0; i < d; ++i) f(i) = regInverse(diag(i) * scale, lambda, eta);
    gemmTN(V, rhs, tmp, shifted);  // shifted (the reflectors) is no longer needed
    for (Eigen::Index i = 0; i < d; ++i) tmp.row(i) *= f(i);
    gemm(V, tmp, out);
    return;
  }
  eig.compute(Sm, Eigen::ComputeEigenvectors);  // the QR did not converge or the log overflowed
  f.resize(d);
  for (Eigen::Index i = 0; i < d; ++i) f(i) = regInverse(eig.eigenvalues()(i), lambda, eta);
  tmp.resize(d, rhs.cols());
  tmp.noalias() = eig.eigenvectors().transpose() * rhs;
  for (Eigen::Index i = 0; i < d; ++i) tmp.row(i) *= f(i);
  out.noalias() = eig.eigenvectors() * tmp;
}

}  // namespace uvms::icat::detail
