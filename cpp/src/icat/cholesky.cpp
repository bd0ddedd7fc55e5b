// Unblocked left-looking Cholesky and the two triangular solves (cholesky.hpp).
#include "cholesky.hpp"

#include <cmath>

namespace uvms::icat::detail {

bool Cholesky::compute(const SMat& S, double shift) noexcept {
  const Eigen::Index d = S.rows();
  L.resize(d, d);
  for (Eigen::Index k = 0; k < d; ++k) {
    // Column k from the columns before it: L(k:, k) = S(k:, k) - sum_j L(k:, j) L(k, j).
    double* col = &L(0, k);
    for (Eigen::Index i = k; i < d; ++i) col[i] = S(i, k);
    col[k] -= shift;
    for (Eigen::Index j = 0; j < k; ++j) {
      const double* cj = &L(0, j);
      const double lkj = cj[k];
      for (Eigen::Index i = k; i < d; ++i) col[i] -= cj[i] * lkj;
    }
    if (!(col[k] > 0.0)) return false;
    const double piv = std::sqrt(col[k]);
    col[k] = piv;
    for (Eigen::Index i = k + 1; i < d; ++i) col[i] /= piv;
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
