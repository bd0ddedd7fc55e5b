// Heap-allocation monitor: proves that a control cycle allocates nothing, in the tests, the benchmarks
// and the running daemon alike. Its object file defines malloc, calloc, realloc, memalign,
// aligned_alloc and posix_memalign on top of glibc's __libc_* entry points, which interposes them for
// the whole process (operator new, Eigen's aligned_malloc, KDL, yaml-cpp: nothing slips through).
// Hence: link the uvms_alloc_monitor object library into executables only, never into a library or the
// Python module. Counting is per thread and only while that thread has armed it.
#pragma once
#include <cstdint>

namespace uvms::alloc_monitor {

void arm(bool on) noexcept;            // start/stop counting this thread's allocations
void resetThread() noexcept;           // this thread's count back to zero
std::uint64_t threadCount() noexcept;  // this thread's allocations while armed, since its last reset

}  // namespace uvms::alloc_monitor
