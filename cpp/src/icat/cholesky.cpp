// Unblocked left-looking Cholesky and the two triangular solves (cholesky.hpp).
#include "cholesky.hpp"

#include <cmath>

namespace uvms::icat::detail {

bool Cholesky::compute(const SMat& S, double shift) noexcept {
  const Eigen::Index d = S.rows();
  L.resize(d, d);
  for (Eigen::Index k = 0; k < d; ++k) {
    // Column k from the columns before it: L(k:, k) = S(k:, k) - sum_j L(k:, j) L(k, j), two earlier
    // columns per pass (half the loads and stores of the column), the first pass reading S.
    double* col = &L(0, k);
    const double* sk = &S(0, k);
    Eigen::Index j = 0;
    if (k >= 2) {
      const double* cj0 = &L(0, 0);
      const double* cj1 = &L(0, 1);
      const double l0 = cj0[k], l1 = cj1[k];
      for (Eigen::Index i = k; i < d; ++i) col[i] = sk[i] - (cj0[i] * l0 + cj1[i] * l1);
      j = 2;
    } else {
      for (Eigen::Index i = k; i < d; ++i) col[i] = sk[i];
    }
    col[k] -= shift;
    for (; j + 1 < k; j += 2) {
      const double* cj0 = &L(0, j);
      const double* cj1 = &L(0, j + 1);
      const double l0 = cj0[k], l1 = cj1[k];
      for (Eigen::Index i = k; i < d; ++i) col[i] -= cj0[i] * l0 + cj1[i] * l1;
    }
    if (j < k) {
      const double* cj = &L(0, j);
      const double lkj = cj[k];
      for (Eigen::Index i = k; i < d; ++i) col[i] -= cj[i] * lkj;
    }
    if (!(col[k] > 0.0)) return false;
    const double piv = std::sqrt(col[k]);
    col[k] = piv;
    const double inv = 1.0 / piv;
    for (Eigen::Index i = k + 1; i < d; ++i) col[i] *= inv;
  }
  return true;
}

namespace {

void solveColumn(const SMat& L, double* b) noexcept {
  const Eigen::Index d = L.rows();
  // L y = b, column by column (axpy on the contiguous columns of L).
  for (Eigen::Index j = 0; j < d; ++j) {
    const double* cj = &L(0, j);
    const double yj = b[j] / cj[j];
    b[j] = yj;
    for (Eigen::Index i = j + 1; i < d; ++i) b[i] -= cj[i] * yj;
  }
  // L^T x = y, row j of L^T being column j of L (a dot product).
  for (Eigen::Index j = d - 1; j >= 0; --j) {
    const double* cj = &L(0, j);
    double acc = b[j];
    for (Eigen::Index i = j + 1; i < d; ++i) acc -= cj[i] * b[i];
    b[j] = acc / cj[j];
  }
}

}  // namespace

void Cholesky::solveInPlace(SMat& b) const noexcept {
  for (Eigen::Index c = 0; c < b.cols(); ++c) solveColumn(L, &b(0, c));
}

void Cholesky::solveInPlace(SVec& b) const noexcept {
  solveColumn(L, b.data());
}

}  // namespace uvms::icat::detail
