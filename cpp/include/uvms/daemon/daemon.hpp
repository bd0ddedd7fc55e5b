// uvmsd assembled from its configuration: the kinematic layer (the mission controller, or the cooperative
// agent when the configuration has a `cooperation:` section), the vehicle actuation (velocity
// controller, thruster allocation), the CANopen hardware, the clock (monotonic or lockstep), the LCM I/O
// thread and the real-time control thread running DaemonCore::cycle on a FixedRateLoop.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "uvms/control/controller.hpp"
#include "uvms/control/kinematic_layer.hpp"
#include "uvms/coop/agent.hpp"
#include "uvms/daemon/clock.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/daemon/core.hpp"
#include "uvms/daemon/handoff_link.hpp"
#include "uvms/daemon/hardware.hpp"
#include "uvms/daemon/lcm_io.hpp"
#include "uvms/daemon/loop.hpp"
#include "uvms/vehicle/config.hpp"

namespace uvms::daemon {

struct DaemonOptions {
  std::string bus_override;       // replaces every CAN bus URL (HIL: socketcan:vcan0 or udpmc:...)
  std::string lcm_override;       // replaces lcm.url
  int lockstep = -1;              // -1: from the configuration, 0: monotonic, 1: lockstep
  double duration = 0.0;          // s of daemon time to run (0: until SHUTDOWN or a signal)
  bool verbose = true;            // one line per mode change / fault on stderr
  std::string key_file_override;  // replaces security.key_file (HIL: a key file made for the run)
  bool insecure = false;          // no authentication (bench experiments only; loud on stderr and in status)
  // Allocation monitor of the executable (uvmsd interposes malloc): armed around every control cycle of
  // the control thread; that thread's count goes into daemon_status_t.cycle_allocations. Null: not
  // monitored.
  void (*arm_allocation_monitor)(bool) = nullptr;
  std::uint64_t (*allocation_count)() = nullptr;
};

// Everything --check-config validates, without opening a bus or LCM: loads the configuration, the
// mission (controller), the vehicle actuation and the CANopen drive lists. Throws with "FILE: KEY:
// problem". Returns a one-line summary.
std::string checkConfiguration(const std::string& path);

class Daemon {
 public:
  Daemon(const DaemonConfig& config, const DaemonOptions& options);
  ~Daemon();

  // Runs until stopped, SHUTDOWN or the duration. Returns the process exit code (0 ok).
  int run();
  // Async-signal-safe stop request.
  void requestStop() noexcept;

  const DaemonCore& core() const noexcept { return *core_; }
  const LoopStats& loopStats() const noexcept { return loop_stats_; }
  const RealtimeResult& realtime() const noexcept { return rt_; }

 private:
  void controlThread();

  DaemonConfig cfg_;
  DaemonOptions opt_;
  Handoff handoff_;
  // The kinematic layer: the mission controller of a single vehicle, or the cooperative agent (which
  // owns its controller) with its exchange over the hand-off queues.
  std::unique_ptr<control::Controller> controller_;
  std::unique_ptr<coop::CoopAgent> agent_;
  std::unique_ptr<HandoffLink> exchange_link_;
  std::unique_ptr<control::KinematicLayer> layer_;
  vehicle::VehicleActuationConfig actuation_;
  std::unique_ptr<vehicle::AllocationModel> allocation_;
  std::unique_ptr<Hardware> hardware_;
  std::unique_ptr<Clock> clock_;
  LockstepClock* lockstep_ = nullptr;
  std::unique_ptr<DaemonCore> core_;
  std::unique_ptr<MessageAuth> auth_;  // null: --insecure
  std::unique_ptr<LcmIo> io_;
  std::atomic<bool> stop_{false};
  RealtimeResult rt_;
  LoopStats loop_stats_;
  int exit_code_ = 0;
};

}  // namespace uvms::daemon
