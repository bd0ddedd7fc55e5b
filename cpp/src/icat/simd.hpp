// Two-lane vectors for the solver's short loops. Not a public header.
//
// GCC/Clang vector extensions: SSE2 on x86-64, NEON on AArch64, with no intrinsics header. Used where
// the compiler's own vectoriser does badly at these sizes (it unrolls, peels and spills) or where the
// pairing of entries must be controlled (subtractScaled below).
#pragma once

namespace uvms::icat::detail {

typedef double V2 __attribute__((vector_size(16)));

inline V2 load2(const double* p) noexcept {
  V2 v;
  __builtin_memcpy(&v, p, sizeof v);
  return v;
}

inline void store2(double* p, V2 v) noexcept {
  __builtin_memcpy(p, &v, sizeof v);
}

// y[i] -= a x[i] for i in [begin, end), in pairs that start at even indices whatever begin is. Why:
// these updates run back to back on the same y with begin moving by one (triangular solves, reflector
// sweeps). A pair load shifted by one entry against the previous update's pair stores overlaps two of
// them, and the processor cannot forward two stores into one load: it waits for both to reach the
// cache, a stall on the algorithm's dependency chain. Same-pair loads are forwarded.
inline void subtractScaled(double* y, const double* x, double a, int begin, int end) noexcept {
  int i = begin;
  if (i % 2 != 0 && i < end) {
    y[i] -= x[i] * a;
    ++i;
  }
  const V2 a2 = {a, a};
  for (; i + 1 < end; i += 2) store2(y + i, load2(y + i) - load2(x + i) * a2);
  if (i < end) y[i] -= x[i] * a;
}

}  // namespace uvms::icat::detail
