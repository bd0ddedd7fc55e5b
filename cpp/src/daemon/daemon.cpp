#include "uvms/daemon/daemon.hpp"

#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "uvms/daemon/canopen_hardware.hpp"

namespace uvms::daemon {
namespace {

// Thrusters and velocity controller: from the mission's vehicle file as the controller's model read it
// (the file is read once), or from the configuration's own `vehicle:` file.
vehicle::VehicleActuationConfig loadActuation(const DaemonConfig& c, const control::Controller& ctl) {
  return c.vehicle_file.empty() ? vehicle::vehicleActuation(ctl.model().spec())
                                : vehicle::loadVehicleActuation(c.vehicle_file);
}

// The drive lists as the CanopenHardware will build them, validated without opening a bus.
void checkDrives(const DaemonConfig& c, const UvmsModel& model, const vehicle::ThrusterLayout& layout) {
  if (int(c.can.joints.size()) != model.nq())
    throw std::invalid_argument(c.source + ": can.arm.joints: " + std::to_string(c.can.joints.size()) +
                                " joints configured, the mission model has " + std::to_string(model.nq()));
  for (std::size_t k = 0; k < layout.thrusters.size(); ++k) {
    int node = layout.thrusters[k].node_id;
    if (k < c.can.thruster_node_ids.size()) node = c.can.thruster_node_ids[k];
    if (node < 1 || node > 127)
      throw std::invalid_argument(c.source + ": can.thrusters.node_ids[" + std::to_string(k) +
                                  "]: thruster '" + layout.thrusters[k].name +
                                  "' has no valid CANopen node id");
  }
  if (!c.can.thruster_node_ids.empty() && c.can.thruster_node_ids.size() != layout.thrusters.size())
    throw std::invalid_argument(
        c.source + ": can.thrusters.node_ids: " + std::to_string(c.can.thruster_node_ids.size()) +
        " ids for " + std::to_string(layout.thrusters.size()) + " thrusters");
}

}  // namespace

std::string checkConfiguration(const std::string& path) {
  const DaemonConfig c = loadDaemonConfig(path);
  control::Controller ctl(c.mission_file);
  const vehicle::VehicleActuationConfig act = loadActuation(c, ctl);
  const vehicle::AllocationModel alloc(act.layout);
  checkDrives(c, ctl.model(), act.layout);
  std::ostringstream o;
  o << path << ": OK: agent " << c.agent_id << ", " << c.rate_hz << " Hz, "
    << (c.lockstep ? "lockstep" : "monotonic") << " clock, " << ctl.model().nq() << " joints on "
    << c.can.arm.bus << ", " << act.layout.thrusters.size() << " thrusters on " << c.can.thrusters.bus << ", "
    << ctl.numTasks() << " tasks, " << ctl.numActions() << " actions, LCM " << c.lcm.url;
  return o.str();
}

Daemon::Daemon(const DaemonConfig& config, const DaemonOptions& options) : cfg_(config), opt_(options) {
  if (!opt_.lcm_override.empty()) cfg_.lcm.url = opt_.lcm_override;
  if (opt_.lockstep >= 0) cfg_.lockstep = opt_.lockstep == 1;
  controller_ = std::make_unique<control::Controller>(cfg_.mission_file);
  actuation_ = loadActuation(cfg_, *controller_);
  allocation_ = std::make_unique<vehicle::AllocationModel>(actuation_.layout);
  checkDrives(cfg_, controller_->model(), actuation_.layout);
  hardware_ =
      std::make_unique<CanopenHardware>(cfg_, controller_->model(), actuation_.layout, opt_.bus_override);
  if (cfg_.lockstep) {
    auto c = std::make_unique<LockstepClock>();
    lockstep_ = c.get();
    clock_ = std::move(c);
  } else {
    clock_ = std::make_unique<MonotonicClock>();
  }
  core_ = std::make_unique<DaemonCore>(cfg_.core, *controller_, *hardware_, *allocation_,
                                       actuation_.controller, handoff_);
}

Daemon::~Daemon() {
  if (io_) io_->stop();
}

void Daemon::requestStop() noexcept {
  stop_.store(true);
  if (clock_) clock_->stop();
}

int Daemon::run() {
  LoopInfo info;
  info.rate_hz = cfg_.rate_hz;
  info.lockstep = cfg_.lockstep;
  // Real-time set-up happens in the control thread; the I/O thread starts after it so that the status
  // reports what was obtained.
  std::atomic<int> rt_ready{0};
  std::thread ctl([&] {
    rt_ = applyRealtime(cfg_.realtime);
    rt_ready.store(1);
    while (rt_ready.load() != 2 && !stop_.load()) std::this_thread::yield();
    controlThread();
  });
  while (rt_ready.load() != 1) std::this_thread::yield();
  if (rt_.warning[0]) std::fprintf(stderr, "uvmsd: warning: %s\n", rt_.warning);
  info.realtime_sched = rt_.sched_fifo;
  info.memory_locked = rt_.memory_locked;
  try {
    io_ = std::make_unique<LcmIo>(cfg_, handoff_, *clock_, lockstep_, *controller_, info);
    io_->start();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "uvmsd: %s\n", e.what());
    requestStop();
    exit_code_ = 1;
  }
  rt_ready.store(2);
  ctl.join();
  if (io_) io_->stop();
  return exit_code_;
}

void Daemon::controlThread() {
  FixedRateLoop loop(*clock_, cfg_.period());
  hardware_->start(clock_->now());
  Mode last_mode = Mode::Stopped;
  std::int32_t last_faults = 0;
  LockstepAck pending;
  bool have_pending = false;
  const double eps = cfg_.period() * 1e-6;
  double t_last = 0.0;
  while (!stop_.load()) {
    const bool ran = loop.step([&](double t, std::int64_t) {
      const LoopStats& s = loop.stats();
      core_->setLoopStats(s.cycles, s.deadline_misses, s.skipped, s.cycle_time_last, s.cycleTimeMean(),
                          s.cycle_time_max, s.wakeup.quantile(0.5), s.wakeup.quantile(0.99), s.wakeup.max());
      if (opt_.allocation_count) core_->setCycleAllocations(std::int64_t(opt_.allocation_count()));
      if (opt_.arm_allocation_monitor) opt_.arm_allocation_monitor(true);
      core_->cycle(t);
      if (opt_.arm_allocation_monitor) opt_.arm_allocation_monitor(false);
      t_last = t;
    });
    if (!ran) break;
    core_->noteDeadlineMisses(loop.stats().deadline_misses, t_last);
    if (lockstep_ && io_) {
      for (;;) {
        if (!have_pending) have_pending = io_->ticks().pop(pending);
        if (!have_pending || !(loop.nextDeadline() > pending.t + eps)) break;
        core_->ackLockstep(pending.seq, pending.t);
        have_pending = false;
      }
    }
    if (io_) {
      io_->setTelemetryDropped(std::int64_t(core_->telemetryDropped()));
      io_->notify();
    }
    if (opt_.verbose && (core_->mode() != last_mode || core_->activeFaults() != last_faults)) {
      // Not in the cycle: one short line per change (stderr is unbuffered, no allocation in fprintf for
      // these formats).
      std::fprintf(stderr, "uvmsd: t=%.3f mode %s hold_reason '%s' faults 0x%x\n", t_last,
                   toString(core_->mode()), core_->mode() == Mode::Run ? "" : toString(core_->holdReason()),
                   unsigned(core_->activeFaults()));
      last_mode = core_->mode();
      last_faults = core_->activeFaults();
    }
    if (core_->stopRequested() || core_->mode() == Mode::Stopped) break;
    if (opt_.duration > 0.0 && t_last >= opt_.duration - eps) break;
  }
  // Leave the drives safe: disabled, zero targets.
  HardwareCommand off;
  HardwareFeedback fb;
  const double t = t_last + cfg_.period();
  hardware_->read(t, fb);
  hardware_->write(t, off);
  loop_stats_ = loop.stats();
  requestStop();
}

}  // namespace uvms::daemon
