// Branch-free finiteness test for the control cycle's large arrays: the task outputs and the level
// Jacobians, checked every cycle (task.cpp, hierarchy.cpp). The small fixed-size vectors and the Refs
// elsewhere keep Eigen's allFinite(): at six entries the difference is nothing, and a Ref to a matrix
// block is not contiguous.
#pragma once
#include <Eigen/Core>

namespace uvms {

// True iff every x[i] is finite. Non-finite values are found by propagation (x * 0 is +-0 for finite x,
// NaN for Inf and NaN): one vectorisable pass with no per-entry branch, where Eigen's allFinite() tests
// and branches entry by entry.
// Four independent sums: one chain would serialise on the add latency (the compiler may not reorder a
// floating-point sum), and NaN reaches the result whatever the order.
inline bool allFinite(const double* x, Eigen::Index n) noexcept {
  double z0 = 0.0, z1 = 0.0, z2 = 0.0, z3 = 0.0;
  Eigen::Index i = 0;
  for (; i + 4 <= n; i += 4) {
    z0 += x[i] * 0.0;
    z1 += x[i + 1] * 0.0;
    z2 += x[i + 2] * 0.0;
    z3 += x[i + 3] * 0.0;
  }
  for (; i < n; ++i) z0 += x[i] * 0.0;
  return (z0 + z1) + (z2 + z3) == 0.0;
}

// The same for a dense matrix or vector with contiguous storage (Matrix, Vector, fixed-size types).
template <typename D>
bool allFinite(const Eigen::PlainObjectBase<D>& x) noexcept {
  return allFinite(x.data(), x.size());
}

}  // namespace uvms
