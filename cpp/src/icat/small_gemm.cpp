// The small-matrix product kernel of small_gemm.hpp, one instantiation per result row count.
#include "small_gemm.hpp"

#include <array>
#include <utility>

#include "detail_types.hpp"

namespace uvms::icat::detail {

namespace {

template <int M>
inline void storeColumn(const double* c, double* C, Accumulate op) noexcept {
  switch (op) {
    case Accumulate::Set:
      for (int i = 0; i < M; ++i) C[i] = c[i];
      break;
    case Accumulate::Add:
      for (int i = 0; i < M; ++i) C[i] += c[i];
      break;
    case Accumulate::Subtract:
      for (int i = 0; i < M; ++i) C[i] -= c[i];
      break;
  }
}

// Explicit two-lane vectors (GCC/Clang vector extensions: SSE2 on x86-64, NEON on AArch64): with the
// row count M fixed, the accumulators of NC result columns stay in registers while the inner index
// runs; the compiler's own vectoriser does not manage this at these sizes (it unrolls and spills).
typedef double V2 __attribute__((vector_size(16)));

inline V2 load2(const double* p) noexcept {
  V2 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}

inline void store2(double* p, V2 v) noexcept {
  __builtin_memcpy(p, &v, sizeof v);
}

template <int M, int NC>
inline void columns(int k, const double* A, Eigen::Index lda, const double* B, Eigen::Index bi,
                    Eigen::Index bo, double* C, Eigen::Index ldc, Accumulate op) noexcept {
  constexpr int P = M / 2;             // row pairs
  constexpr bool kOdd = (M % 2) != 0;  // last row on its own
  V2 acc[NC][P > 0 ? P : 1];
  double last[NC];
  for (int c = 0; c < NC; ++c) {
    for (int q = 0; q < P; ++q) acc[c][q] = V2{0.0, 0.0};
    last[c] = 0.0;
  }
  for (int p = 0; p < k; ++p) {
    const double* a = A + p * lda;
    double x[NC];
    V2 xv[NC];
    for (int c = 0; c < NC; ++c) {
      x[c] = B[p * bi + c * bo];
      xv[c] = V2{x[c], x[c]};
    }
    for (int q = 0; q < P; ++q) {
      const V2 av = load2(a + 2 * q);
      for (int c = 0; c < NC; ++c) acc[c][q] += av * xv[c];
    }
    if (kOdd)
      for (int c = 0; c < NC; ++c) last[c] += a[M - 1] * x[c];
  }
  for (int c = 0; c < NC; ++c) {
    double col[M];
    for (int q = 0; q < P; ++q) store2(col + 2 * q, acc[c][q]);
    if (kOdd) col[M - 1] = last[c];
    storeColumn<M>(col, C + c * ldc, op);
  }
}

// Two result columns per pass while their accumulators fit the 16 vector registers, else one.
template <int M>
void kernel(int n, int k, const double* A, Eigen::Index lda, const double* B, Eigen::Index bi,
            Eigen::Index bo, double* C, Eigen::Index ldc, Accumulate op) noexcept {
  constexpr int NC = M <= 11 ? 2 : 1;
  int j = 0;
  for (; j + NC <= n; j += NC) columns<M, NC>(k, A, lda, B + j * bo, bi, bo, C + j * ldc, ldc, op);
  for (; j < n; ++j) columns<M, 1>(k, A, lda, B + j * bo, bi, bo, C + j * ldc, ldc, op);
}

using Kernel = void (*)(int, int, const double*, Eigen::Index, const double*, Eigen::Index, Eigen::Index,
                        double*, Eigen::Index, Accumulate) noexcept;

template <std::size_t... I>
constexpr std::array<Kernel, sizeof...(I)> makeTable(std::index_sequence<I...>) {
  return {{&kernel<static_cast<int>(I) + 1>...}};
}

constexpr auto kKernels = makeTable(std::make_index_sequence<kMaxDim>{});

}  // namespace

void smallGemm(int m, int n, int k, const double* A, const double* B, Eigen::Index bInner,
               Eigen::Index bOuter, double* C, Eigen::Index ldc, Accumulate op) noexcept {
  if (m <= 0 || n <= 0) return;
  if (k <= 0) {
    // Empty inner dimension: the product is zero.
    if (op == Accumulate::Set)
      for (int j = 0; j < n; ++j)
        for (int i = 0; i < m; ++i) C[i + j * ldc] = 0.0;
    return;
  }
  kKernels[static_cast<std::size_t>(m - 1)](n, k, A, m, B, bInner, bOuter, C, ldc, op);
}

void smallGram(int m, int k, const double* A, double* C, Eigen::Index ldc) noexcept {
  if (m <= 0) return;
  if (k <= 0) {
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < m; ++i) C[i + j * ldc] = 0.0;
    return;
  }
  // Columns j, j+1 of the lower triangle: rows j.. of A times rows j, j+1 of A, i.e. the kernel for
  // m - j result rows on A shifted by j rows (leading dimension still m).
  for (int j = 0; j < m; j += 2) {
    const int n = j + 1 < m ? 2 : 1;
    kKernels[static_cast<std::size_t>(m - j - 1)](n, k, A + j, m, A + j, m, 1, C + j + j * ldc, ldc,
                                                  Accumulate::Set);
  }
  for (int j = 1; j < m; ++j)
    for (int i = 0; i < j; ++i) C[i + j * ldc] = C[j + i * ldc];
}

}  // namespace uvms::icat::detail
