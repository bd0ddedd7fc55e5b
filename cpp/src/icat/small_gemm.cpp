// The small-matrix product kernel of small_gemm.hpp, one instantiation per result row count.
#include "small_gemm.hpp"

#include <array>
#include <utility>

#include "detail_types.hpp"
#include "simd.hpp"

namespace uvms::icat::detail {

namespace {

// C op= v for one group of W = sizeof(V) / 8 result rows, by vector loads and stores of the same group.
// Why vector stores: the result is often the next product's left operand at once (Q X2, then
// (Q X2) v), read in groups of the same W rows; a vector load the processor can forward from a store
// must match it, several narrower stores it cannot forward (it waits until they reach the cache).
template <typename V>
__attribute__((always_inline)) inline void storeGroup(V v, double* C, Accumulate op) noexcept {
  if (op != Accumulate::Set) {
    V c;
    __builtin_memcpy(&c, C, sizeof c);
    v = op == Accumulate::Add ? c + v : c - v;
  }
  __builtin_memcpy(C, &v, sizeof v);
}

inline void storeOne(double v, double* C, Accumulate op) noexcept {
  *C = op == Accumulate::Set ? v : op == Accumulate::Add ? *C + v : *C - v;
}

// Explicit two-lane vectors (simd.hpp): with the row count M fixed, the accumulators of NC result
// columns stay in registers while the inner index runs; the compiler's own vectoriser does not manage
// this at these sizes (it unrolls and spills).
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
    double* Cc = C + c * ldc;
    for (int q = 0; q < P; ++q) storeGroup(acc[c][q], Cc + 2 * q, op);
    if (kOdd) storeOne(last[c], Cc + M - 1, op);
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

// The same kernel on four-lane AVX vectors, chosen at run time where the processor has AVX (the build
// targets baseline x86-64, and Eigen's types stay SSE2-aligned: only raw pointers cross into these
// functions). Identical arithmetic: every lane sums its entry in the order of the inner index, and
// target("avx") has no FMA to contract a multiply-add, so both kernels give bit-identical results
// (the test compares them bit for bit).
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define UVMS_SMALL_GEMM_AVX 1
typedef double V4 __attribute__((vector_size(32)));

template <int M, int NC>
__attribute__((target("avx"))) inline void columnsAvx(int k, const double* A, Eigen::Index lda,
                                                      const double* B, Eigen::Index bi, Eigen::Index bo,
                                                      double* C, Eigen::Index ldc, Accumulate op) noexcept {
  constexpr int P = M / 4;              // row quadruples
  constexpr bool kPair = (M % 4) >= 2;  // then a row pair
  constexpr bool kOdd = (M % 2) != 0;   // last row on its own
  V4 acc[NC][P > 0 ? P : 1];
  V2 pair[NC];
  double last[NC];
  for (int c = 0; c < NC; ++c) {
    for (int q = 0; q < P; ++q) acc[c][q] = V4{0.0, 0.0, 0.0, 0.0};
    pair[c] = V2{0.0, 0.0};
    last[c] = 0.0;
  }
  for (int p = 0; p < k; ++p) {
    const double* a = A + p * lda;
    double x[NC];
    for (int c = 0; c < NC; ++c) x[c] = B[p * bi + c * bo];
    for (int q = 0; q < P; ++q) {
      V4 av;
      __builtin_memcpy(&av, a + 4 * q, sizeof av);
      for (int c = 0; c < NC; ++c) acc[c][q] += av * V4{x[c], x[c], x[c], x[c]};
    }
    if (kPair) {
      const V2 av = load2(a + 4 * P);
      for (int c = 0; c < NC; ++c) pair[c] += av * V2{x[c], x[c]};
    }
    if (kOdd)
      for (int c = 0; c < NC; ++c) last[c] += a[M - 1] * x[c];
  }
  for (int c = 0; c < NC; ++c) {
    double* Cc = C + c * ldc;
    for (int q = 0; q < P; ++q) storeGroup(acc[c][q], Cc + 4 * q, op);
    if (kPair) storeGroup(pair[c], Cc + 4 * P, op);
    if (kOdd) storeOne(last[c], Cc + M - 1, op);
  }
}

// Two result columns per pass while their accumulators fit the 16 AVX registers, else one.
template <int M>
__attribute__((target("avx"))) void kernelAvx(int n, int k, const double* A, Eigen::Index lda,
                                              const double* B, Eigen::Index bi, Eigen::Index bo, double* C,
                                              Eigen::Index ldc, Accumulate op) noexcept {
  constexpr int NC = M <= 24 ? 2 : 1;
  int j = 0;
  for (; j + NC <= n; j += NC) columnsAvx<M, NC>(k, A, lda, B + j * bo, bi, bo, C + j * ldc, ldc, op);
  for (; j < n; ++j) columnsAvx<M, 1>(k, A, lda, B + j * bo, bi, bo, C + j * ldc, ldc, op);
}
#endif

using Kernel = void (*)(int, int, const double*, Eigen::Index, const double*, Eigen::Index, Eigen::Index,
                        double*, Eigen::Index, Accumulate) noexcept;

template <std::size_t... I>
constexpr std::array<Kernel, sizeof...(I)> makeTable(std::index_sequence<I...>) {
  return {{&kernel<static_cast<int>(I) + 1>...}};
}

constexpr auto kKernels = makeTable(std::make_index_sequence<kMaxDim>{});

#ifdef UVMS_SMALL_GEMM_AVX
template <std::size_t... I>
constexpr std::array<Kernel, sizeof...(I)> makeAvxTable(std::index_sequence<I...>) {
  return {{&kernelAvx<static_cast<int>(I) + 1>...}};
}

constexpr auto kAvxKernels = makeAvxTable(std::make_index_sequence<kMaxDim>{});

bool cpuHasAvx() noexcept {
  __builtin_cpu_init();                  // this runs in a static initialiser, possibly before libgcc's own
  return __builtin_cpu_supports("avx");  // libgcc also checks that the OS saves the AVX state
}

const bool kAvxAvailable = cpuHasAvx();
constexpr const Kernel* kWideKernels = kAvxKernels.data();
#else
constexpr bool kAvxAvailable = false;
constexpr const Kernel* kWideKernels = kKernels.data();
#endif

// The kernel set in use: a plain pointer read in the cycle (no lock, no test of the CPU). Constant-
// initialised to the two-lane set, so a product run by another translation unit's static initialiser
// is still correct; switched to the wide set once at load time where the processor has AVX.
const Kernel* gKernels = kKernels.data();
[[maybe_unused]] const bool kWideSelected = (gKernels = kAvxAvailable ? kWideKernels : kKernels.data(), true);

}  // namespace

bool wideKernelsAvailable() noexcept {
  return kAvxAvailable;
}

bool wideKernelsInUse() noexcept {
  return gKernels != kKernels.data();
}

bool useWideKernels(bool on) noexcept {
  gKernels = on && kAvxAvailable ? kWideKernels : kKernels.data();
  return on && kAvxAvailable;
}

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
  gKernels[m - 1](n, k, A, m, B, bInner, bOuter, C, ldc, op);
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
    gKernels[m - j - 1](n, k, A + j, m, A + j, m, 1, C + j + j * ldc, ldc, Accumulate::Set);
  }
  for (int j = 1; j < m; ++j)
    for (int i = 0; i < j; ++i) C[i + j * ldc] = C[j + i * ldc];
}

}  // namespace uvms::icat::detail
