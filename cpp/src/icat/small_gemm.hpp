// Matrix products of the solver's small operands (every dimension <= kMaxDim), without Eigen's general
// GEMM machinery. Not a public header.
//
// Why: at these sizes (m x 13 x 13 and the like) Eigen's GEMM spends a third of its time packing
// operands into panels and in per-call blocking logic; the kernel below needs neither. The row count
// of the result is a compile-time constant of the kernel (dispatched over 1..kMaxDim), so a result
// column lives in registers while the inner dimension runs. Each entry is summed in the order of the
// inner index from 0, as Eigen's kernel sums it (no reassociation): see the bit-comparison test.
#pragma once
#include <Eigen/Core>

namespace uvms::icat::detail {

enum class Accumulate { Set, Add, Subtract };  // C = A B, C += A B, C -= A B

// The kernel: C (m x n, leading dimension ldc) op= A B, where A is m x k stored column-major with
// leading dimension m, and entry (p, j) of B is B[p * bInner + j * bOuter] (so B or B^T alike).
void smallGemm(int m, int n, int k, const double* A, const double* B, Eigen::Index bInner,
               Eigen::Index bOuter, double* C, Eigen::Index ldc, Accumulate op) noexcept;

// The kernels exist twice: on two-lane vectors (SSE2 / NEON, always) and on four-lane AVX vectors
// (x86-64 processors with AVX, detected at load time and then used by default); the same switch selects
// the AVX compilation of the tridiagonal QR (psd_solver.cpp). Both give bit-identical results.
// useWideKernels(false) selects the two-lane ones (tests, comparisons); it returns whether the wide
// ones are now in use. Not for the control cycle: set it at configuration.
bool wideKernelsAvailable() noexcept;
bool useWideKernels(bool on) noexcept;
bool wideKernelsInUse() noexcept;

// C = A A^T (m x m) for A m x k, column-major with leading dimension m: the lower triangle by the
// kernel (half the products of a general C = A B^T), then mirrored, so C is exactly symmetric.
void smallGram(int m, int k, const double* A, double* C, Eigen::Index ldc) noexcept;

// C op= A op(B), op(B) = B or B^T. A: column-major with contiguous columns of length rows (a whole
// matrix, or leftCols()). B^T needs no copy: the kernel reads B through its two strides, swapped.
template <bool TransposeB, typename DA, typename DB, typename DC>
void product(const DA& A, const DB& B, DC& C, Accumulate op) noexcept {
  static_assert(!DA::IsRowMajor && !DB::IsRowMajor && !DC::IsRowMajor, "column-major operands");
  eigen_assert(A.outerStride() == A.rows() || A.cols() <= 1);
  eigen_assert(A.cols() == (TransposeB ? B.cols() : B.rows()));
  const Eigen::Index n = TransposeB ? B.rows() : B.cols();
  if (op == Accumulate::Set) C.resize(A.rows(), n);
  smallGemm(static_cast<int>(A.rows()), static_cast<int>(n), static_cast<int>(A.cols()), A.data(), B.data(),
            TransposeB ? B.outerStride() : B.innerStride(), TransposeB ? B.innerStride() : B.outerStride(),
            C.data(), C.outerStride(), op);
}

// C op= A B.
template <typename DA, typename DB, typename DC>
void gemm(const DA& A, const DB& B, DC& C, Accumulate op = Accumulate::Set) noexcept {
  product<false>(A, B, C, op);
}

// C op= A B^T.
template <typename DA, typename DB, typename DC>
void gemmNT(const DA& A, const DB& B, DC& C, Accumulate op = Accumulate::Set) noexcept {
  product<true>(A, B, C, op);
}

// C op= A^T B, through a transposed copy of A in `work` (the kernel wants contiguous columns of the
// left operand; the copy costs rows x cols, the product rows x cols x B.cols()).
template <typename DA, typename DB, typename DC, typename Work>
void gemmTN(const DA& A, const DB& B, DC& C, Work& work, Accumulate op = Accumulate::Set) noexcept {
  work = A.transpose();
  gemm(work, B, C, op);
}

// C = A A^T.
template <typename DA, typename DC>
void gramNT(const DA& A, DC& C) noexcept {
  static_assert(!DA::IsRowMajor && !DC::IsRowMajor, "column-major operands");
  eigen_assert(A.outerStride() == A.rows() || A.cols() <= 1);
  C.resize(A.rows(), A.rows());
  smallGram(static_cast<int>(A.rows()), static_cast<int>(A.cols()), A.data(), C.data(), C.outerStride());
}

// C = A^T A, through a transposed copy of A in `work`.
template <typename DA, typename DC, typename Work>
void gramTN(const DA& A, DC& C, Work& work) noexcept {
  work = A.transpose();
  gramNT(work, C);
}

// y = A^T x for a vector x: dot products of A's contiguous columns with x, summed in index order.
template <typename DA, typename DX, typename DY>
void gemvT(const DA& A, const DX& x, DY& y) noexcept {
  static_assert(!DA::IsRowMajor, "column-major operand");
  eigen_assert(A.rows() == x.size());
  const Eigen::Index rows = A.rows();
  y.resize(A.cols());
  const double* xp = x.data();
  for (Eigen::Index j = 0; j < A.cols(); ++j) {
    const double* a = A.data() + j * A.outerStride();
    double acc = 0.0;
    for (Eigen::Index i = 0; i < rows; ++i) acc += a[i] * xp[i];
    y(j) = acc;
  }
}

}  // namespace uvms::icat::detail
