// The daemon's LCM side, on its own non-real-time thread: decodes and validates incoming messages
// (supervisor commands, navigation, lockstep ticks) and hands them to the control thread through the
// SPSC queues of Handoff; takes the control thread's cycle samples, fault events and lockstep acks from
// the queues and publishes vehicle_state_t / task_state_t / action_state_t (telemetry), daemon_status_t
// and fault_report_t. Messages are decoded from raw buffers: a malformed, truncated, wrongly typed or
// non-finite message is counted, reported (fault_report_t MESSAGE_REJECTED) and dropped, never trusted.
// The control thread wakes this thread through an eventfd (a non-blocking write, no allocation).
// A cooperating daemon also moves the cooperative exchange (channels COOP_<object>_*) as bytes in both
// directions; the agent's Exchange in the control thread validates them.
// Authentication (uvms/daemon/auth.hpp, README "Security model"), also on this thread: every message
// received is verified (tag, sender allowed on its channel, replay window) and its trailer stripped
// before it is decoded or handed to the control thread; what steers other vehicles (our
// vehicle_state_t, the outgoing exchange) is signed after it leaves the control thread's queues.
#pragma once
#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "uvms/daemon/auth.hpp"
#include "uvms/daemon/clock.hpp"
#include "uvms/daemon/config.hpp"
#include "uvms/daemon/handoff.hpp"
#include "uvms/daemon/nav_plausibility.hpp"

namespace lcm {
class LCM;
class ReceiveBuffer;
}  // namespace lcm

namespace uvms::control {
class Controller;
}

namespace uvms::daemon {

struct IoCounters {
  std::atomic<std::int64_t> received{0};
  std::atomic<std::int64_t> rejected{0};
  std::atomic<std::int64_t> published{0};
  std::atomic<std::int64_t> ticks{0};
  std::atomic<std::int64_t> exchange_in{0}, exchange_out{0}, exchange_dropped{0};
  // security (daemon_status_t); each also counts in `rejected`
  std::atomic<std::int64_t> auth_bad_tag{0}, auth_replayed{0}, auth_unauthorised{0};
  std::atomic<std::int64_t> malformed{0}, goals_rejected{0};
  // plausibility of navigation (nav_plausibility.hpp); implausible = their sum
  std::atomic<std::int64_t> implausible{0}, nav_too_old{0}, nav_from_future{0}, nav_jump{0};
  std::atomic<std::int64_t> tick_too_far{0};  // lockstep ticks beyond clock.max_tick_step_s (in implausible)
};

struct LoopInfo {  // static facts for daemon_status_t
  double rate_hz = 100.0;
  bool lockstep = false;
  bool realtime_sched = false;
  bool memory_locked = false;
};

class LcmIo {
 public:
  // Opens the LCM provider (throws std::runtime_error if it cannot). `clock` stamps receptions;
  // `lockstep` (may be null) is advanced by clock ticks. The controller gives names for telemetry.
  // `auth` (kept by the caller) verifies and signs; null: insecure (uvmsd --insecure, bench and unit
  // tests), every message taken as it comes and the status says so.
  LcmIo(const DaemonConfig& config, Handoff& handoff, Clock& clock, LockstepClock* lockstep,
        const control::Controller& controller, const LoopInfo& loop, MessageAuth* auth = nullptr);
  ~LcmIo();
  LcmIo(const LcmIo&) = delete;
  LcmIo& operator=(const LcmIo&) = delete;

  void start();  // spawns the I/O thread
  void stop();   // joins it (after publishing what is queued)
  // Wake the I/O thread (control thread, after pushing to the queues). Async-signal and RT safe.
  void notify() noexcept;

  // Handle one raw incoming message (the LCM callback; public so tests can feed bytes directly): verify
  // (when authenticating), then decode and validate. Never throws: every decode goes through
  // decodeGuarded (decode_guard.hpp, which rejects what the generated decoders throw on); anything else
  // thrown while handling is caught here, counted and rejected.
  void handleRaw(const std::string& channel, const void* data, std::size_t size) noexcept;
  // Publish what the control thread queued (called by the I/O thread; public for tests).
  void flushOutgoing();

  const IoCounters& counters() const noexcept { return counters_; }
  void setTelemetryDropped(std::int64_t n) noexcept { telemetry_dropped_seen_.store(n); }
  // Lockstep ticks waiting for the control thread (queue control <- I/O: seq and time).
  SpscQueue<LockstepAck, 256>& ticks() noexcept { return ticks_; }
  lcm::LCM& lcm() noexcept { return *lcm_; }

 private:
  void run();
  void reject(const std::string& channel, const char* why);
  // The sender ids allowed on each channel (authority): the supervisor alone on the command channel, the
  // navigation source, the lockstep clock, each partner on its own state channel, the team on the
  // exchange.
  bool senderAllowed(const std::string& channel, std::uint32_t sender) const noexcept;
  bool isExchange(const std::string& channel) const noexcept;  // COOP_<object>_*
  // COOP_<object>_PKT over a link: a compact packet, which carries its own tag
  bool isPacket(const std::string& channel) const noexcept {
    return !packet_channel_.empty() && channel == packet_channel_;
  }
  void saveWindow(bool sync) noexcept;  // the replay window to its file (warns on failure)
  bool authenticate(const std::string& channel, const void* data, std::size_t& size);
  // Signed if secure (a compact packet as it is); on `to`, default the vehicle's network.
  void publishBytes(const std::string& channel, const void* data, std::size_t size, lcm::LCM* to = nullptr);
  void publishExchange(const ExchangeRecord& r);  // on the exchange's network
  void dispatch(const std::string& channel, const void* data, std::size_t size);
  void publishCycle(const CycleSample& s);
  void publishStatus(const CycleSample& s);
  void publishFault(const FaultEvent& e);

  DaemonConfig cfg_;
  Handoff& io_;
  Clock& clock_;
  LockstepClock* lockstep_;
  const control::Controller& controller_;
  LoopInfo loop_;
  MessageAuth* auth_;
  std::vector<std::uint8_t> encoded_, signed_;  // scratch buffers of publishBytes (I/O thread)
  std::string why_;             // reason of the last failed decode of the message being handled
  std::string last_rejection_;  // "<channel>: <reason>"
  bool window_warned_ = false;
  const char* text_prefix_;  // "INSECURE: " before every status and fault text without authentication
  std::unique_ptr<lcm::LCM> lcm_;
  // The exchange's own LCM network (cooperation.link.url, the modem's; null: the exchange is on lcm_).
  std::unique_ptr<lcm::LCM> link_lcm_;
  void* handler_ = nullptr;
  int wake_fd_ = -1;
  std::atomic<bool> running_{false};
  std::thread thread_;
  IoCounters counters_;
  SpscQueue<LockstepAck, 256> ticks_;
  std::int64_t fault_seq_ = 0, status_seq_ = 0, state_seq_ = 0;
  double last_status_t_ = -1e300, last_telemetry_t_ = -1e300;
  double last_tick_t_ = -1.0;
  std::int64_t last_tick_seq_ = -1;
  NavPlausibility nav_check_;
  std::string exchange_prefix_;  // "COOP_<object>_" when cooperating, else empty
  std::string packet_channel_;   // COOP_<object>_PKT over a link: compact packets carry their own tag
  ExchangeRecord exchange_rec_;
  CycleSample last_sample_;
  bool have_sample_ = false;
  std::atomic<std::int64_t> telemetry_dropped_seen_{0};  // set by the control thread
  // names (configuration)
  std::vector<std::string> task_names_, task_types_, task_levels_, level_names_, action_names_, joint_names_;
  std::vector<bool> task_inequality_;
  std::vector<int> arm_dof_;
};

}  // namespace uvms::daemon
