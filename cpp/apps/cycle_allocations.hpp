// uvmsd's allocation monitor: the executable interposes malloc and friends (as the test allocation
// counter does) and counts the calls made by a thread while it is armed. The control thread arms it
// around every DaemonCore::cycle, so daemon_status_t.cycle_allocations proves, in the running daemon
// with its real CAN hardware, that the control cycle does not allocate.
#pragma once
#include <cstdint>

namespace uvmsd {
void armCycleAllocations(bool on) noexcept;  // this thread only
std::uint64_t cycleAllocations() noexcept;   // total counted so far (all armed sections)
}  // namespace uvmsd
