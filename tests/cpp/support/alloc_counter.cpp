#include "support/alloc_counter.hpp"

#include "uvms/alloc_monitor/alloc_monitor.hpp"

namespace uvms::testing {
std::size_t allocationCount() noexcept {
  return static_cast<std::size_t>(alloc_monitor::threadCount());
}
AllocationCounter::AllocationCounter() noexcept {
  alloc_monitor::resetThread();
  alloc_monitor::arm(true);
}
AllocationCounter::~AllocationCounter() noexcept {
  alloc_monitor::arm(false);
}
}  // namespace uvms::testing
