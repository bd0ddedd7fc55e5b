// The fast iCAT level (algorithm.md 2.3) with the exact shortcuts documented in detail.hpp.
#include <algorithm>
#include <cmath>

#include "detail.hpp"
#include "small_gemm.hpp"

namespace uvms::icat::detail {

namespace {

// Whether row is a unit row (one entry exactly 1, all others exactly 0), and which column.
template <typename Row>
bool selectionColumn(const Row& row, int& col) noexcept {
  col = -1;
  for (Eigen::Index i = 0; i < row.size(); ++i) {
    const double x = row(i);
    if (x == 0.0) continue;
    if (x != 1.0 || col >= 0) return false;
    col = static_cast<int>(i);
  }
  return col >= 0;
}

}  // namespace

void gatherActive(ConstMatrixRef J, ConstVectorRef a, double scale, const double* xref,
                  LevelCore& c) noexcept {
  const Eigen::Index m = J.rows();
  const Eigen::Index N = J.cols();
  int k = 0;
  for (Eigen::Index i = 0; i < m; ++i)
    if (a(i) * scale > 0.0) c.idx[k++] = static_cast<int>(i);
  c.m = k;
  c.Jc.resize(k, N);
  c.ac.resize(k);
  c.xc.resize(k);
  c.sa.resize(k);
  c.a32.resize(k);
  c.jIsSelection = k > 0;
  for (int j = 0; j < k; ++j) {
    const int i = c.idx[j];
    c.Jc.row(j) = J.row(i);
    const double ai = a(i) * scale;
    c.ac(j) = ai;
    c.xc(j) = xref ? xref[i] : 0.0;
    c.sa(j) = std::sqrt(ai);
    c.a32(j) = ai * c.sa(j);
    if (c.jIsSelection) c.jIsSelection = selectionColumn(J.row(i), c.sel[j]);
  }
}

namespace {

// G = J Q and F = sqrt(A) G of the gathered rows. For J = I, A = I (damping level) G = Q and F = G
// without the products: I Q and 1 * G are exactly Q and G in floating point; likewise unit rows of J
// (joint limits, vehicle motion minimality) select rows of Q.
void formGF(const SMat& Q, bool qIsIdentity, LevelCore& c) noexcept {
  if (c.jIsIdentity) {
    c.Gc = Q;
    c.F = c.Gc;
    return;
  }
  if (qIsIdentity) {
    c.Gc = c.Jc;
  } else if (c.jIsSelection) {
    c.Gc.resize(c.m, Q.cols());
    for (int j = 0; j < c.m; ++j) c.Gc.row(j) = Q.row(c.sel[j]);
  } else {
    gemm(c.Jc, Q, c.Gc);
  }
  c.F = c.sa.asDiagonal() * c.Gc;
}

// X2 = pinv_reg(F^T F) F^T A^(3/2) as a matrix (G^T A^2 = F^T A^(3/2)); by the Gram identity (2)
// X2 = F^T pinv_reg(F F^T) A^(3/2), an m x m problem, when m < N.
void formX2(Eigen::Index N, const Regularisation& reg, LevelCore& c) noexcept {
  const Eigen::Index m = c.m;
  c.X2.resize(N, m);
  if (m < N) {
    gramNT(c.F, c.S);
    c.rhs = c.a32.asDiagonal().toDenseMatrix();
    c.Z.resize(m, m);
    c.psd.apply(c.S, reg.lambda, reg.eta, c.rhs, c.Z);
    gemmTN(c.F, c.Z, c.X2, c.Ft);
  } else {
    gramTN(c.F, c.S, c.Ft);
    c.rhs.resize(N, m);
    c.rhs.noalias() = c.F.transpose() * c.a32.asDiagonal();
    c.psd.apply(c.S, reg.lambda, reg.eta, c.rhs, c.X2);
  }
}

// Factored form (4): E = U V^T, R^T R = U^T U, Y = [F; sqrt(w) R V^T], so B + w E^T E = Y^T Y; forms Y
// and the (m + r) x (m + r) Gram matrix S = Y Y^T. Any R with R^T R = U^T U gives the same Y^T Y:
// Cholesky of the r x r Gram matrix (cheap), with the Householder QR of U as the fallback when U is
// numerically rank deficient.
void formFactoredGram(const Factors& f, double w, Eigen::Index N, LevelCore& c) noexcept {
  const int r = f.r;
  const Eigen::Index p = c.m + r;
  gramTN(f.U.leftCols(r), c.UtU, c.Ft);
  c.RVt.resize(r, N);
  if (c.cholR.compute(c.UtU)) {
    // R = L^T (upper; the strictly lower part set to zero), R V^T by the small-product kernel.
    c.Ft = c.cholR.L.transpose();
    c.Ft.triangularView<Eigen::StrictlyLower>().setZero();
    gemmNT(c.Ft, f.V.leftCols(r), c.RVt);
  } else {
    c.qr.compute(f.U.leftCols(r));
    c.RVt.noalias() =
        c.qr.matrixQR().topLeftCorner(r, r).triangularView<Eigen::Upper>() * f.V.leftCols(r).transpose();
  }
  c.Y.resize(p, N);
  c.Y.topRows(c.m) = c.F;
  c.Y.bottomRows(r) = std::sqrt(w) * c.RVt;
  gramNT(c.Y, c.S);
}

// N x N form: S = B + w (I - Q)^T (I - Q).
void formDenseControlNormal(const SMat& Q, double w, LevelCore& c) noexcept {
  gramTN(c.F, c.FtF, c.Ft);
  if (c.jIsIdentity) {
    // Damping level, F = Q: (I - Q)^T (I - Q) = I - Q - Q^T + Q^T Q with Q^T Q = F^T F just formed (one
    // N^3 product instead of two). No harmful cancellation: S also holds Q^T Q, and
    // |Q x|^2 + |x - Q x|^2 >= |x|^2 / 2, so the rounding is relative to S's own size.
    c.E = c.FtF - Q - Q.transpose();
    c.E.diagonal().array() += 1.0;
  } else {
    c.S = -Q;
    c.S.diagonal().array() += 1.0;
    gramTN(c.S, c.E, c.Ft);  // E^T E
  }
  c.S = c.FtF + w * c.E;
}

bool useFactors(const Factors* f, Eigen::Index m, Eigen::Index N) noexcept {
  return f && f->valid && m + f->r < N;
}

// QX2 = Q X2.
void formQX2(const SMat& Q, bool qIsIdentity, LevelCore& c) noexcept {
  if (qIsIdentity) {
    c.QX2 = c.X2;
  } else {
    gemm(Q, c.X2, c.QX2);
  }
}

}  // namespace

void computeLevel(const SMat& Q, bool qIsIdentity, const Factors* factors, const Regularisation& reg,
                  double w, LevelCore& c) noexcept {
  const Eigen::Index N = Q.rows();
  const Eigen::Index m = c.m;
  formGF(Q, qIsIdentity, c);
  formX2(N, reg, c);

  // X1 = pinv_reg(B + w E^T E) G^T A^2, E = I - Q.
  c.X1.resize(N, m);
  if (qIsIdentity || w == 0.0) {
    c.X1 = c.X2;  // E = 0 (first level) or no control-direction term: the same matrix as X2
  } else if (useFactors(factors, m, N)) {
    formFactoredGram(*factors, w, N, c);
    const Eigen::Index p = m + factors->r;
    c.rhs.setZero(p, m);
    c.rhs.topRows(m).diagonal() = c.a32;
    c.Z.resize(p, m);
    c.psd.apply(c.S, reg.lambda, reg.eta, c.rhs, c.Z);
    c.X1.noalias() = c.Y.transpose() * c.Z;
  } else {
    formDenseControlNormal(Q, w, c);
    c.rhs.resize(N, m);
    c.rhs.noalias() = c.F.transpose() * c.a32.asDiagonal();
    c.psd.apply(c.S, reg.lambda, reg.eta, c.rhs, c.X1);
  }

  // W = G X1, K = Q X2 W.
  c.Wc.resize(m, m);
  c.Wc.noalias() = c.Gc * c.X1;
  formQX2(Q, qIsIdentity, c);
  c.Kc.resize(N, m);
  c.Kc.noalias() = c.QX2 * c.Wc;
}

void computeLevelDelta(const SMat& Q, bool qIsIdentity, const Factors* factors, const Regularisation& reg,
                       double w, LevelCore& c, const SVec& r, bool needQUpdate, SVec& delta) noexcept {
  const Eigen::Index N = Q.rows();
  const Eigen::Index m = c.m;
  const double lam = reg.lambda;
  const double eta = reg.eta;
  formGF(Q, qIsIdentity, c);

  // s = A^(3/2) r, so that G^T A^2 r = F^T s.
  c.tmpm = c.a32.cwiseProduct(r);

  // t1 = X1 r = pinv_reg(B + w E^T E) F^T s.
  c.v1.resize(N);
  const bool x1IsX2 = qIsIdentity || w == 0.0;
  const bool dense = !x1IsX2 && !useFactors(factors, m, N);  // X1 by the N x N form: c.FtF = F^T F
  if (x1IsX2) {
    // computed below together with X2
  } else if (!dense) {
    formFactoredGram(*factors, w, N, c);
    const Eigen::Index p = m + factors->r;
    c.v2.setZero(p);
    c.v2.head(m) = c.tmpm;
    c.v3.resize(p);
    c.psd.apply(c.S, lam, eta, c.v2, c.v3);
    gemvT(c.Y, c.v3, c.v1);
  } else {
    formDenseControlNormal(Q, w, c);
    gemvT(c.F, c.tmpm, c.v2);
    // Damping level (F = Q): x^T S x = |Q x|^2 + w |x - Q x|^2 >= min(1, w) |x|^2 / 2, so S^-1 is the
    // formula whenever that bound exceeds eta.
    const bool aboveEta = c.jIsIdentity && 0.5 * std::min(1.0, w) > eta;
    c.psd.apply(c.S, lam, eta, c.v2, c.v1, aboveEta);
  }

  if (needQUpdate || x1IsX2) {
    // X2 as a matrix (needed for Q <- Q - Q X2 G), then t1 = X2 r if X1 = X2.
    formX2(N, reg, c);
    if (x1IsX2) gemm(c.X2, r, c.v1);
    // wv = W r = G t1; delta = Q X2 wv.
    gemm(c.Gc, c.v1, c.v2);
    formQX2(Q, qIsIdentity, c);
    gemm(c.QX2, c.v2, delta);
    return;
  }
  // No Q update (damping level): delta = Q X2 (G t1) with X2 applied to a vector only:
  // X2 v = pinv_reg(F^T F) F^T A^(3/2) v.
  gemm(c.Gc, c.v1, c.v2);
  c.tmpm = c.a32.cwiseProduct(c.v2);
  c.v3.resize(N);
  if (m < N) {
    gramNT(c.F, c.S);
    c.v2.resize(m);
    c.psd.apply(c.S, lam, eta, c.tmpm, c.v2);
    gemvT(c.F, c.v2, c.v3);
  } else {
    if (dense)
      c.S = c.FtF;  // the F^T F formed for X1 above, the same product
    else
      gramTN(c.F, c.S, c.Ft);
    gemvT(c.F, c.tmpm, c.v2);
    c.psd.apply(c.S, lam, eta, c.v2, c.v3);
  }
  gemm(Q, c.v3, delta);
}

}  // namespace uvms::icat::detail
