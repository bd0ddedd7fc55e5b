// Unblocked left-looking Cholesky and the two triangular solves (cholesky.hpp).
#include "cholesky.hpp"

#include <array>
#include <cmath>
#include <utility>

#include "simd.hpp"

namespace uvms::icat::detail {

namespace {

// The same algorithm with the size a compile-time constant (both matrices have leading dimension D):
// fully unrolled, every loop bound known, so the short columns cost no loop overhead. Used up to
// kFixedMax, where the unrolled code stays small.
constexpr int kFixedMax = 8;

template <int D>
bool choleskyFixed(const double* S, double shift, double* L, double* invd) noexcept {
#pragma GCC unroll 16
  for (int k = 0; k < D; ++k) {
    double* col = L + k * D;
    const double* sk = S + k * D;
#pragma GCC unroll 16
    for (int i = k; i < D; ++i) col[i] = sk[i];
    col[k] -= shift;
#pragma GCC unroll 16
    for (int j = 0; j < k; ++j) {
      const double* cj = L + j * D;
      const double lkj = cj[k];
#pragma GCC unroll 16
      for (int i = k; i < D; ++i) col[i] -= cj[i] * lkj;
    }
    if (!(col[k] > 0.0)) return false;
    const double piv = std::sqrt(col[k]);
    col[k] = piv;
    const double inv = 1.0 / piv;
    invd[k] = inv;
#pragma GCC unroll 16
    for (int i = k + 1; i < D; ++i) col[i] *= inv;
  }
  return true;
}

using FixedKernel = bool (*)(const double*, double, double*, double*) noexcept;

template <std::size_t... I>
constexpr std::array<FixedKernel, sizeof...(I)> makeFixed(std::index_sequence<I...>) {
  return {{&choleskyFixed<static_cast<int>(I) + 1>...}};
}

constexpr auto kFixed = makeFixed(std::make_index_sequence<kFixedMax>{});

}  // namespace

bool Cholesky::compute(const SMat& S, double shift) noexcept {
  const Eigen::Index d = S.rows();
  L.resize(d, d);
  invDiag.resize(d);
  if (d >= 1 && d <= kFixedMax)
    return kFixed[static_cast<std::size_t>(d - 1)](S.data(), shift, L.data(), invDiag.data());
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
    invDiag(k) = inv;
    for (Eigen::Index i = k + 1; i < d; ++i) col[i] *= inv;
  }
  return true;
}

namespace {

void solveColumn(const SMat& L, const SVec& invDiag, double* b) noexcept {
  const Eigen::Index d = L.rows();
  // L y = b, column by column (axpy on the contiguous columns of L, pairs aligned: subtractScaled).
  const int n = static_cast<int>(d);
  for (int j = 0; j < n; ++j) {
    const double* cj = &L(0, j);
    const double yj = b[j] * invDiag(j);
    b[j] = yj;
    subtractScaled(b, cj, yj, j + 1, n);
  }
  // L^T x = y, row j of L^T being column j of L (a dot product).
  for (Eigen::Index j = d - 1; j >= 0; --j) {
    const double* cj = &L(0, j);
    double acc = b[j];
    for (Eigen::Index i = j + 1; i < d; ++i) acc -= cj[i] * b[i];
    b[j] = acc * invDiag(j);
  }
}

}  // namespace

void Cholesky::solveInPlace(SMat& b) const noexcept {
  for (Eigen::Index c = 0; c < b.cols(); ++c) solveColumn(L, invDiag, &b(0, c));
}

void Cholesky::solveInPlace(SVec& b) const noexcept {
  solveColumn(L, invDiag, b.data());
}

}  // namespace uvms::icat::detail
