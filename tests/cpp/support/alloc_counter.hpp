// Counts heap allocations made by the current thread while a guard is armed. Used to prove that a
// control cycle performs no allocation, on top of uvms/alloc_monitor (which interposes malloc and friends,
// hence operator new, Eigen's aligned_malloc and everything in KDL/yaml-cpp: nothing slips through).
#pragma once
#include <cstddef>

namespace uvms::testing {

// Number of allocations (malloc, calloc, realloc, memalign, aligned_alloc, posix_memalign) made by
// this thread since it was last armed.
std::size_t allocationCount() noexcept;

class AllocationCounter {
 public:
  AllocationCounter() noexcept;   // arms counting for this thread, starting from zero
  ~AllocationCounter() noexcept;  // disarms
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  std::size_t count() const noexcept { return allocationCount(); }
};

}  // namespace uvms::testing
