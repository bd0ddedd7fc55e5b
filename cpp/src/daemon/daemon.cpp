#include "uvms/daemon/daemon.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <stdexcept>
#include <thread>

#include "uvms/coop/agent_layer.hpp"
#include "uvms/core/config_map.hpp"
#include "uvms/daemon/canopen_hardware.hpp"
#include "uvms/daemon/drive_layout.hpp"

namespace uvms::daemon {
namespace {

// Thrusters and velocity controller: from the mission's vehicle file as the controller's model read it
// (the file is read once), or from the configuration's own `vehicle:` file.
vehicle::VehicleActuationConfig loadActuation(const DaemonConfig& c, const control::Controller& ctl) {
  return c.vehicle_file.empty() ? vehicle::vehicleActuation(ctl.model().spec())
                                : vehicle::loadVehicleActuation(c.vehicle_file);
}

// The keys of security.key_file; `missing` says why the file is needed when none is named.
std::map<std::uint32_t, KeyBytes> readKeys(const DaemonConfig& c, const char* missing) {
  const SecurityConfig& k = c.security;
  if (k.key_file.empty()) throw std::invalid_argument(c.source + ": security.key_file: missing: " + missing);
  try {
    return loadKeyFile(k.key_file);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(c.source + ": security.key_file: " + e.what() +
                                " (README \"Security model\"; --insecure exists for bench experiments only)");
  }
}

constexpr const char* kAuthNeedsKeys =
    "uvmsd authenticates every command, navigation, clock and partner message with the keys of this file "
    "(README \"Security model\"; `uvmsctl keys generate`); --insecure exists for bench experiments only";

// The message authentication of a daemon from its key file's keys: every sender it hears from must have
// a key there, and itself; its boot counter; the tag length. Throws with the file and the problem.
std::unique_ptr<MessageAuth> messageAuth(const DaemonConfig& c,
                                         const std::map<std::uint32_t, KeyBytes>& keys) {
  const SecurityConfig& k = c.security;
  std::vector<std::pair<std::uint32_t, std::string>> need = {{std::uint32_t(c.agent_id), "agent_id"},
                                                             {k.supervisor_id, "security.supervisor_id"},
                                                             {k.navigation_id, "security.navigation_id"}};
  if (c.lockstep) need.emplace_back(k.clock_id, "security.clock_id");
  for (const PartnerConfig& p : c.partners) need.emplace_back(std::uint32_t(p.agent_id), "partners.agent_id");
  for (int p : c.cooperation.partners) need.emplace_back(std::uint32_t(p), "cooperation.partners");
  for (const auto& [id, key] : need)
    if (!keys.count(id))
      throw std::invalid_argument(k.key_file + ": no key for sender " + std::to_string(id) + " (" + key +
                                  " of " + c.source + ")");
  const std::string dir = k.state_dir.empty() ? configDirOf(k.key_file) : k.state_dir;
  const std::uint32_t boot = nextBootCounter(bootCounterFile(dir, std::uint32_t(c.agent_id)));
  auto auth = std::make_unique<MessageAuth>(keys, std::uint32_t(c.agent_id), boot, k.tag_bytes);
  auth->persistWindow(replayWindowFile(dir, std::uint32_t(c.agent_id)));
  return auth;
}

}  // namespace

std::string checkConfiguration(const std::string& path) {
  const DaemonConfig c = loadDaemonConfig(path);
  std::unique_ptr<coop::CoopAgent> agent;
  std::unique_ptr<control::Controller> own;
  if (c.cooperation.enabled)
    agent = std::make_unique<coop::CoopAgent>(agentConfig(c));
  else
    own = std::make_unique<control::Controller>(c.mission_file);
  const control::Controller& ctl = agent ? agent->controller() : *own;
  const vehicle::VehicleActuationConfig act = loadActuation(c, ctl);
  const vehicle::AllocationModel alloc(act.layout);
  const DriveLayout drives = resolveDrives(c, ctl.model(), act.layout);
  if (c.security.key_file.empty())
    throw std::invalid_argument(path +
                                ": security.key_file: missing (required; uvmsd --insecure exists for "
                                "bench experiments only)");
  std::ostringstream o;
  o << path << ": OK: agent " << c.agent_id << ", " << c.rate_hz << " Hz, "
    << (c.lockstep    ? "lockstep"
        : c.utc_clock ? "utc"
                      : "monotonic")
    << " clock, " << ctl.model().nq() << " joints on ";
  for (std::size_t i = 0; i < c.can.arms.size(); ++i) {
    const ArmDrivesConfig& g = c.can.arms[i];
    o << (i ? ", " : "") << (g.arm.empty() ? "" : "arm " + g.arm + ": ")
      << (c.can.arms.size() > 1 ? std::to_string(g.joints.size()) + " on " : "") << drives.joints[i].url;
  }
  o << ", " << act.layout.thrusters.size() << " thrusters on " << drives.thrusters.url << ", "
    << ctl.numTasks() << " tasks, " << ctl.numActions() << " actions, LCM " << c.lcm.url;
  if (agent) {
    const coop::AgentConfig& a = agent->config();
    o << ", cooperating on " << a.object << " with " << a.partners.size() << " partner(s), law "
      << coop::lawName(a.law) << ", policy " << coop::policyName(a.policy.kind);
  }
  o << ", LCM authenticated with " << c.security.key_file;
  return o.str();
}

Daemon::Daemon(const DaemonConfig& config, const DaemonOptions& options) : cfg_(config), opt_(options) {
  if (!opt_.lcm_override.empty()) cfg_.lcm.url = opt_.lcm_override;
  if (opt_.lockstep >= 0) cfg_.lockstep = opt_.lockstep == 1;
  if (opt_.lockstep == 0) cfg_.utc_clock = false;
  if (!opt_.key_file_override.empty()) cfg_.security.key_file = opt_.key_file_override;
  // The key file is read once: for the LCM messages' tags and for the compact packets of a link.
  std::map<std::uint32_t, KeyBytes> keys;
  if (opt_.insecure) {
    std::fprintf(stderr,
                 "uvmsd: WARNING: --insecure: LCM messages are NOT authenticated: anyone on the network can "
                 "command, steer and stop this vehicle. For bench experiments only.\n");
  } else {
    keys = readKeys(cfg_, kAuthNeedsKeys);
    auth_ = messageAuth(cfg_, keys);
  }
  if (cfg_.cooperation.enabled && !cfg_.lockstep && !cfg_.utc_clock)
    throw std::invalid_argument(
        cfg_.source + ": clock.mode: --monotonic: cooperation needs the shared utc or lockstep clock");
  if (cfg_.cooperation.enabled) {
    // The compact packets of a link carry their own tag: the team's keys, also with --insecure.
    if (cfg_.cooperation.has_link && opt_.insecure)
      keys = readKeys(cfg_,
                      "cooperation.link signs its compact packets with the team's keys of this file, also "
                      "with --insecure");
    agent_ = std::make_unique<coop::CoopAgent>(agentConfig(cfg_, &keys));
    exchange_link_ = std::make_unique<HandoffLink>(handoff_);
    layer_ = std::make_unique<coop::AgentLayer>(*agent_, *exchange_link_);
  } else {
    controller_ = std::make_unique<control::Controller>(cfg_.mission_file);
    layer_ = std::make_unique<control::ControllerLayer>(*controller_);
  }
  const control::Controller& ctl = layer_->controller();
  actuation_ = loadActuation(cfg_, ctl);
  allocation_ = std::make_unique<vehicle::AllocationModel>(actuation_.layout);
  hardware_ = std::make_unique<CanopenHardware>(cfg_, ctl.model(), actuation_.layout, opt_.bus_override);
  if (cfg_.lockstep) {
    std::fprintf(stderr,
                 "uvmsd: lockstep clock: time advances only with the simulator's ticks on %s; for "
                 "hardware-in-the-loop tests, never on a vehicle (clock.mode monotonic or utc)\n",
                 cfg_.lcm.channels.clock.c_str());
    auto c = std::make_unique<LockstepClock>();
    lockstep_ = c.get();
    clock_ = std::move(c);
  } else if (cfg_.utc_clock) {
    clock_ = std::make_unique<UtcClock>();
  } else {
    clock_ = std::make_unique<MonotonicClock>();
  }
  core_ = std::make_unique<DaemonCore>(cfg_.core, *layer_, *hardware_, *allocation_, actuation_.controller,
                                       handoff_);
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
    io_ =
        std::make_unique<LcmIo>(cfg_, handoff_, *clock_, lockstep_, layer_->controller(), info, auth_.get());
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
  // A cooperating daemon runs its cycles on the shared grid k * period: the exchange slot of a cycle is
  // then the same number on every vehicle.
  FixedRateLoop loop(*clock_, cfg_.period(), cfg_.cooperation.enabled);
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
