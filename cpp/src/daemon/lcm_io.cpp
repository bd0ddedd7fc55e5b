#include "uvms/daemon/lcm_io.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <lcm/lcm-cpp.hpp>
#include <stdexcept>
#include <uvms_msgs/action_state_t.hpp>
#include <uvms_msgs/daemon_status_t.hpp>
#include <uvms_msgs/fault_report_t.hpp>
#include <uvms_msgs/lockstep_t.hpp>
#include <uvms_msgs/navigation_t.hpp>
#include <uvms_msgs/supervisor_command_t.hpp>
#include <uvms_msgs/task_state_t.hpp>
#include <uvms_msgs/vehicle_state_t.hpp>

#include "decode_guard.hpp"
#include "uvms/control/controller.hpp"
#include "uvms/daemon/core.hpp"
#include "uvms/daemon/fault_text.hpp"
#include "uvms/daemon/nav_plausibility.hpp"

namespace uvms::daemon {
namespace {

bool finiteArr(const double* v, int n) {
  for (int i = 0; i < n; ++i)
    if (!std::isfinite(v[i])) return false;
  return true;
}

bool unitQuaternion(const double* q) {
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  return std::isfinite(n) && std::fabs(n - 1.0) < 1e-3;
}

void setPose(uvms_msgs::pose_t& p, const double* pos, const double* q) {
  for (int i = 0; i < 3; ++i) p.position[i] = pos[i];
  for (int i = 0; i < 4; ++i) p.orientation[i] = q[i];
}

struct RawHandler {
  LcmIo* io;
  void handle(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    io->handleRaw(channel, rbuf->data, rbuf->data_size);
  }
};

NavPlausibilityConfig navPlausibility(const CoreConfig& k) {
  NavPlausibilityConfig n;
  n.max_age = k.navigation_timeout;
  n.max_future = k.navigation_max_future;
  n.max_jump_m = k.navigation_max_jump_m;
  n.max_jump_rad = k.navigation_max_jump_rad;
  return n;
}

std::int64_t toUtime(double t) {
  return std::int64_t(std::llround(t * 1e6));
}

// A generated message encoded into `buf` (I/O thread: may allocate).
template <class M>
void encode(const M& m, std::vector<std::uint8_t>& buf) {
  const int n = m.getEncodedSize();
  buf.resize(std::size_t(n));
  if (m.encode(buf.data(), 0, n) != n) throw std::runtime_error("cannot encode an outgoing message");
}

}  // namespace

LcmIo::LcmIo(const DaemonConfig& config, Handoff& handoff, Clock& clock, LockstepClock* lockstep,
             const control::Controller& controller, const LoopInfo& loop, MessageAuth* auth)
    : cfg_(config),
      io_(handoff),
      clock_(clock),
      lockstep_(lockstep),
      controller_(controller),
      loop_(loop),
      auth_(auth),
      text_prefix_(auth ? "" : "INSECURE: "),
      nav_check_(navPlausibility(config.core)) {
  lcm_ = std::make_unique<lcm::LCM>(cfg_.lcm.url);
  if (!lcm_->good())
    throw std::runtime_error(cfg_.source + ": lcm.url: cannot open LCM provider '" + cfg_.lcm.url + "'");
  wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (wake_fd_ < 0) throw std::runtime_error("uvmsd: eventfd failed");
  auto* h = new RawHandler{this};  // lives as long as the LCM object (freed in the destructor)
  const LcmChannels& ch = cfg_.lcm.channels;
  lcm_->subscribe(ch.supervisor, &RawHandler::handle, h);
  lcm_->subscribe(ch.navigation, &RawHandler::handle, h);
  if (lockstep_) lcm_->subscribe(ch.clock, &RawHandler::handle, h);
  for (const PartnerConfig& p : cfg_.partners) lcm_->subscribe(p.channel, &RawHandler::handle, h);
  if (cfg_.cooperation.enabled) {
    exchange_prefix_ = "COOP_" + cfg_.cooperation.object + "_";
    if (cfg_.cooperation.has_link) packet_channel_ = exchange_prefix_ + "PKT";
    const std::string& url = cfg_.cooperation.link_url;
    if (!url.empty() && url != cfg_.lcm.url) {
      link_lcm_ = std::make_unique<lcm::LCM>(url);
      if (!link_lcm_->good())
        throw std::runtime_error(cfg_.source + ": cooperation.link.url: cannot open LCM provider '" + url +
                                 "'");
    }
    (link_lcm_ ? *link_lcm_ : *lcm_).subscribe(exchange_prefix_ + ".*", &RawHandler::handle, h);
  }
  handler_ = h;
  for (int i = 0; i < controller_.numTasks(); ++i) {
    task_names_.push_back(controller_.task(i).name());
    task_types_.push_back(controller_.task(i).type());
    task_inequality_.push_back(controller_.task(i).kind() == tasks::TaskKind::Inequality);
    const int l = controller_.taskLevel(i);
    task_levels_.push_back(l >= 0 ? controller_.levelName(l) : std::string());
  }
  for (int k = 0; k < controller_.numLevels(); ++k) level_names_.push_back(controller_.levelName(k));
  for (int a = 0; a < controller_.numActions(); ++a) action_names_.push_back(controller_.actionName(a));
  for (const auto& arm : controller_.model().arms()) arm_dof_.push_back(arm.joints);
}

LcmIo::~LcmIo() {
  stop();
  if (wake_fd_ >= 0) close(wake_fd_);
  lcm_.reset();
  delete static_cast<RawHandler*>(handler_);
}

void LcmIo::start() {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this] { run(); });
}

void LcmIo::stop() {
  if (!running_.exchange(false)) return;
  notify();
  if (thread_.joinable()) thread_.join();
  flushOutgoing();
}

void LcmIo::notify() noexcept {
  const std::uint64_t one = 1;
  ssize_t r = ::write(wake_fd_, &one, sizeof(one));
  (void)r;
}

void LcmIo::run() {
  pollfd fds[3];
  fds[0].fd = lcm_->getFileno();
  fds[0].events = POLLIN;
  fds[1].fd = wake_fd_;
  fds[1].events = POLLIN;
  fds[2].fd = link_lcm_ ? link_lcm_->getFileno() : -1;  // poll ignores a negative fd
  fds[2].events = POLLIN;
  auto window_saved = std::chrono::steady_clock::now();
  while (running_.load()) {
    fds[0].revents = fds[1].revents = fds[2].revents = 0;
    const int n = ::poll(fds, 3, 50);
    // The link's messages first: in lockstep the bridge delivers a cycle's messages before it
    // acknowledges the tick before that cycle, so they are in their socket when the tick is in ours.
    if (n > 0 && (fds[2].revents & POLLIN)) {
      while (link_lcm_->handleTimeout(0) > 0) {
      }
    }
    if (n > 0 && (fds[0].revents & POLLIN)) lcm_->handleTimeout(0);
    if (n > 0 && (fds[1].revents & POLLIN)) {
      std::uint64_t v;
      ssize_t r = ::read(wake_fd_, &v, sizeof(v));
      (void)r;
    }
    flushOutgoing();
    // The replay window to disk once a second (and at stop): after a crash only the messages of the
    // last second before it could be taken a second time.
    const auto now = std::chrono::steady_clock::now();
    if (auth_ && now - window_saved >= std::chrono::seconds(1)) {
      saveWindow(false);
      window_saved = now;
    }
  }
  if (auth_) saveWindow(true);
}

void LcmIo::saveWindow(bool sync) noexcept {
  try {
    auth_->saveWindow(sync);
    window_warned_ = false;
  } catch (const std::exception& e) {
    // Not fatal (the window in memory still holds): said on stderr when the writes start failing.
    if (!window_warned_) std::fprintf(stderr, "uvmsd: warning: %s\n", e.what());
    window_warned_ = true;
  }
}

void LcmIo::reject(const std::string& channel, const char* why) {
  counters_.rejected.fetch_add(1);
  last_rejection_ = channel + ": " + why;
  uvms_msgs::fault_report_t f;
  f.utime = toUtime(clock_.now());
  f.agent_id = std::int16_t(cfg_.agent_id);
  f.seq = fault_seq_++;
  f.t = clock_.now();
  f.code = uvms_msgs::fault_report_t::MESSAGE_REJECTED;
  f.node_id = 0;
  f.detail = std::int32_t(counters_.rejected.load());
  f.active = false;
  f.text = text_prefix_ + ("rejected message on " + channel + ": ") + why;
  lcm_->publish(cfg_.lcm.channels.faults, &f);
}

bool LcmIo::isExchange(const std::string& channel) const noexcept {
  return !exchange_prefix_.empty() && channel.compare(0, exchange_prefix_.size(), exchange_prefix_) == 0;
}

bool LcmIo::senderAllowed(const std::string& channel, std::uint32_t sender) const noexcept {
  const LcmChannels& ch = cfg_.lcm.channels;
  const SecurityConfig& k = cfg_.security;
  if (isExchange(channel)) {
    for (int p : cfg_.cooperation.partners)
      if (sender == std::uint32_t(p)) return true;
    return false;
  }
  if (channel == ch.supervisor) return sender == k.supervisor_id;
  if (channel == ch.navigation) return sender == k.navigation_id;
  if (lockstep_ && channel == ch.clock) return sender == k.clock_id;
  for (const PartnerConfig& p : cfg_.partners)
    if (channel == p.channel) return sender == std::uint32_t(p.agent_id);
  return false;
}

// Tag, authority, replay window, in this order: a forged message never touches the window, and an
// authentic message from a sender that may not send here is refused before it could advance it.
bool LcmIo::authenticate(const std::string& channel, const void* data, std::size_t& size) {
  // Our own exchange messages come back over multicast and the agent would drop them (its own echo):
  // dropped here unverified, neither an HMAC spent nor counted as a rejection. Whatever claims our id
  // is never taken, so nothing is lost if the claim is false.
  std::uint32_t claimed = 0;
  if (isExchange(channel) && auth_->claimedSender(data, size, claimed) &&
      claimed == std::uint32_t(cfg_.agent_id))
    return false;
  Verified v;
  AuthResult r = auth_->verify(channel, data, size, v);
  if (r == AuthResult::Ok && !senderAllowed(channel, v.sender)) r = AuthResult::Unauthorised;
  if (r == AuthResult::Ok && !auth_->accept(channel, v)) r = AuthResult::Replayed;
  switch (r) {
    case AuthResult::Ok:
      size = v.payload_size;
      return true;
    case AuthResult::BadTag:
      counters_.auth_bad_tag.fetch_add(1);
      break;
    case AuthResult::Replayed:
      counters_.auth_replayed.fetch_add(1);
      break;
    case AuthResult::Unauthorised:
      counters_.auth_unauthorised.fetch_add(1);
      break;
  }
  counters_.received.fetch_add(1);
  reject(channel, toString(r));
  return false;
}

void LcmIo::publishBytes(const std::string& channel, const void* data, std::size_t size, lcm::LCM* to) {
  lcm::LCM& l = to ? *to : *lcm_;
  if (!auth_ || isPacket(channel)) {  // a compact packet is signed already (compact_auth.hpp)
    l.publish(channel, data, unsigned(size));
    return;
  }
  auth_->sign(channel, data, size, signed_);
  l.publish(channel, signed_.data(), unsigned(signed_.size()));
}

void LcmIo::publishExchange(const ExchangeRecord& r) {
  publishBytes(r.channel, r.data, std::size_t(r.size), link_lcm_.get());
}

void LcmIo::handleRaw(const std::string& channel, const void* data, std::size_t size) noexcept {
  try {
    // A compact packet carries its own tag, verified with the slot by the agent's exchange
    // (compact_auth.hpp): it has no LCM trailer.
    if (auth_ && !isPacket(channel) && !authenticate(channel, data, size)) return;
    // dispatch() leaves the reason of a failed decode in why_: such a message is malformed (so is one
    // with hostile content, counted where it is found).
    why_.clear();
    dispatch(channel, data, size);
    if (!why_.empty()) counters_.malformed.fetch_add(1);
  } catch (const std::exception&) {
    try {
      reject(channel, "could not be handled (rejected)");
    } catch (...) {
      counters_.rejected.fetch_add(1);
    }
  } catch (...) {
    counters_.rejected.fetch_add(1);
  }
}

void LcmIo::dispatch(const std::string& channel, const void* data, std::size_t size) {
  counters_.received.fetch_add(1);
  const LcmChannels& ch = cfg_.lcm.channels;
  std::string& why = why_;  // reason of a rejected decode (handleRaw counts it as malformed)
  const int len = size > std::size_t(1 << 30) ? -1 : int(size);
  if (!exchange_prefix_.empty() && channel.compare(0, exchange_prefix_.size(), exchange_prefix_) == 0) {
    // Bytes only: the agent's Exchange decodes and validates them in the control thread.
    if (len < 0 || len > coop::kMaxMessageBytes || channel.size() >= sizeof(exchange_rec_.channel))
      return reject(channel, "exchange message too large or channel name too long");
    std::memcpy(exchange_rec_.channel, channel.c_str(), channel.size() + 1);
    if (len > 0) std::memcpy(exchange_rec_.data, data, std::size_t(len));
    exchange_rec_.size = len;
    if (io_.exchange_in.push(exchange_rec_))
      counters_.exchange_in.fetch_add(1);
    else
      counters_.exchange_dropped.fetch_add(1);
    return;
  }
  if (channel == ch.navigation) {
    uvms_msgs::navigation_t m;
    if (!detail::decodeGuarded(m, "navigation_t", data, size, why)) return reject(channel, why.c_str());
    if (m.agent_id != cfg_.agent_id) return reject(channel, "navigation for another agent");
    if (!m.valid) return reject(channel, "navigation flagged invalid by its source");
    if (!finiteArr(m.pose.position, 3) || !finiteArr(m.pose.orientation, 4) || !finiteArr(m.velocity, 6))
      return reject(channel, "non-finite navigation");
    if (!unitQuaternion(m.pose.orientation))
      return reject(channel, "navigation orientation is not a unit quaternion");
    const CoreConfig& k = cfg_.core;
    const double pn =
        std::sqrt(m.pose.position[0] * m.pose.position[0] + m.pose.position[1] * m.pose.position[1] +
                  m.pose.position[2] * m.pose.position[2]);
    const double vn = std::sqrt(m.velocity[0] * m.velocity[0] + m.velocity[1] * m.velocity[1] +
                                m.velocity[2] * m.velocity[2]);
    const double wn = std::sqrt(m.velocity[3] * m.velocity[3] + m.velocity[4] * m.velocity[4] +
                                m.velocity[5] * m.velocity[5]);
    if (pn > k.max_position || vn > k.max_linear_speed || wn > k.max_angular_speed)
      return reject(channel, "navigation out of range");
    // Plausibility (nav_plausibility.hpp): the measurement time on the daemon's clock, then the jump.
    const double now = clock_.now();
    const double t_meas = clock_.fromUtime(m.utime);
    const NavVerdict verdict = nav_check_.check(t_meas, now, m.pose.position, m.pose.orientation, m.velocity);
    if (verdict != NavVerdict::Accepted) {
      counters_.implausible.fetch_add(1);
      (verdict == NavVerdict::TooOld       ? counters_.nav_too_old
       : verdict == NavVerdict::FromFuture ? counters_.nav_from_future
                                           : counters_.nav_jump)
          .fetch_add(1);
      return reject(channel, toString(verdict));
    }
    NavSample s;
    s.t_rx = now;
    s.t_meas = t_meas;
    s.seq = m.seq;
    for (int i = 0; i < 3; ++i) s.position[i] = m.pose.position[i];
    for (int i = 0; i < 4; ++i) s.orientation[i] = m.pose.orientation[i];
    for (int i = 0; i < 6; ++i) s.velocity[i] = m.velocity[i];
    if (!io_.navigation.push(s)) counters_.rejected.fetch_add(1);
    return;
  }
  if (channel == ch.supervisor) {
    uvms_msgs::supervisor_command_t m;
    if (!detail::decodeGuarded(m, "supervisor_command_t", data, size, why))
      return reject(channel, why.c_str());
    if (m.agent_id != cfg_.agent_id && m.agent_id != -1) return reject(channel, "command for another agent");
    if (m.command < uvms_msgs::supervisor_command_t::NONE ||
        m.command > uvms_msgs::supervisor_command_t::SET_ACTION) {
      counters_.malformed.fetch_add(1);
      return reject(channel, "unknown command");
    }
    int action = -1;
    if (m.command == uvms_msgs::supervisor_command_t::SET_ACTION) {
      action = controller_.actionIndex(m.action);
      if (action < 0) {
        counters_.malformed.fetch_add(1);
        return reject(channel, "SET_ACTION names no action of the mission");
      }
    }
    if (m.has_goal && (!finiteArr(m.goal.position, 3) || !unitQuaternion(m.goal.orientation))) {
      counters_.malformed.fetch_add(1);
      return reject(channel, "invalid goal");
    }
    // The whole command is refused (mode and goal unchanged): a RUN towards a goal outside the area
    // must not start the vehicle towards its old goal either.
    if (m.has_goal && !cfg_.operating_area.contains(m.goal.position)) {
      counters_.goals_rejected.fetch_add(1);
      const Vector3& lo = cfg_.operating_area.min;
      const Vector3& hi = cfg_.operating_area.max;
      char why_goal[192];
      std::snprintf(why_goal, sizeof(why_goal),
                    "goal (%.6g, %.6g, %.6g) m outside the operating area [%g, %g] x [%g, %g] x [%g, %g]",
                    m.goal.position[0], m.goal.position[1], m.goal.position[2], lo[0], hi[0], lo[1], hi[1],
                    lo[2], hi[2]);
      return reject(channel, why_goal);
    }
    SupervisorSample s;
    s.t_rx = clock_.now();
    s.seq = m.seq;
    s.command = m.command;
    s.has_goal = m.has_goal;
    s.action = std::int16_t(action);
    for (int i = 0; i < 3; ++i) s.goal_position[i] = m.goal.position[i];
    for (int i = 0; i < 4; ++i) s.goal_orientation[i] = m.goal.orientation[i];
    if (!io_.supervisor.push(s)) counters_.rejected.fetch_add(1);
    return;
  }
  for (std::size_t i = 0; i < cfg_.partners.size(); ++i) {
    if (channel != cfg_.partners[i].channel) continue;
    uvms_msgs::vehicle_state_t m;
    if (!detail::decodeGuarded(m, "vehicle_state_t", data, size, why)) return reject(channel, why.c_str());
    if (m.agent_id != cfg_.partners[i].agent_id) return reject(channel, "state of an unexpected agent");
    if (!finiteArr(m.vehicle_pose.position, 3)) {
      counters_.malformed.fetch_add(1);
      return reject(channel, "non-finite partner position");
    }
    PartnerSample s;
    s.t_rx = clock_.now();
    s.index = int(i);
    for (int k = 0; k < 3; ++k) s.position[k] = m.vehicle_pose.position[k];
    if (!io_.partners.push(s)) counters_.rejected.fetch_add(1);
    return;
  }
  if (lockstep_ && channel == ch.clock) {
    uvms_msgs::lockstep_t m;
    if (!detail::decodeGuarded(m, "lockstep_t", data, size, why)) return reject(channel, why.c_str());
    if (!std::isfinite(m.t) || m.t < last_tick_t_ || m.seq <= last_tick_seq_)
      return reject(channel, "lockstep tick out of order");
    // The first tick sets the daemon's time (a daemon restarted by the simulator joins it where it is);
    // every later one may step it by at most max_tick_step_s.
    if (last_tick_seq_ >= 0 && m.t - lockstep_->now() > cfg_.max_tick_step_s) {
      counters_.tick_too_far.fetch_add(1);
      counters_.implausible.fetch_add(1);
      char why_tick[128];
      std::snprintf(why_tick, sizeof why_tick,
                    "lockstep tick %.3g s ahead of the clock (clock.max_tick_step_s %.3g s)",
                    m.t - lockstep_->now(), cfg_.max_tick_step_s);
      return reject(channel, why_tick);
    }
    LockstepAck tick;
    tick.seq = m.seq;
    tick.t = m.t;
    if (!ticks_.push(tick)) return reject(channel, "too many lockstep ticks pending");
    last_tick_t_ = m.t;
    last_tick_seq_ = m.seq;
    counters_.ticks.fetch_add(1);
    lockstep_->advanceTo(m.t);
    return;
  }
}

void LcmIo::flushOutgoing() {
  // Acks are taken first and published last: the control thread queues a cycle's sample and faults
  // before the ack of that cycle, so a simulator that waits for an ack has the cycle's status, state
  // and fault reports already in its socket.
  LockstepAck acks[64];
  int n_acks = 0;
  while (n_acks < 64 && io_.acks.pop(acks[n_acks])) ++n_acks;
  // Exchange messages of the cycles acknowledged above go out before those acks: in lockstep a partner
  // then has this cycle's proposal in its socket before the simulator's next tick.
  while (io_.exchange_out.pop(exchange_rec_)) {
    exchange_rec_.channel[sizeof(exchange_rec_.channel) - 1] = '\0';
    publishExchange(exchange_rec_);
    counters_.exchange_out.fetch_add(1);
  }
  FaultEvent e;
  while (io_.faults.pop(e)) publishFault(e);
  CycleSample* s = &last_sample_;
  bool any = false;
  while (io_.cycles.pop(*s)) {
    any = true;
    have_sample_ = true;
    const double tel_period = cfg_.lcm.telemetry_rate_hz > 0.0 ? 1.0 / cfg_.lcm.telemetry_rate_hz : 0.0;
    if (s->t - last_telemetry_t_ >= tel_period - 1e-9) {
      publishCycle(*s);
      last_telemetry_t_ = s->t;
    }
    if (s->t - last_status_t_ >= 1.0 / cfg_.lcm.status_rate_hz - 1e-9) {
      publishStatus(*s);
      last_status_t_ = s->t;
    }
  }
  (void)any;
  for (int i = 0; i < n_acks; ++i) {
    uvms_msgs::lockstep_t m;
    m.seq = acks[i].seq;
    m.agent_id = std::int16_t(cfg_.agent_id);
    m.t = acks[i].t;
    m.utime = toUtime(acks[i].t);
    m.cycles = acks[i].cycles;
    lcm_->publish(cfg_.lcm.channels.clock_ack, &m);
  }
}

void LcmIo::publishFault(const FaultEvent& e) {
  using F = uvms_msgs::fault_report_t;
  F f;
  f.utime = toUtime(e.t);
  f.agent_id = std::int16_t(cfg_.agent_id);
  f.seq = fault_seq_++;
  f.t = e.t;
  f.code = e.code;
  f.node_id = e.node_id;
  f.detail = e.detail;
  f.active = e.active;
  f.text = std::string(text_prefix_) + faultText(e);
  lcm_->publish(cfg_.lcm.channels.faults, &f);
  counters_.published.fetch_add(1);
}

void LcmIo::publishCycle(const CycleSample& s) {
  uvms_msgs::vehicle_state_t v;
  v.utime = toUtime(s.t);
  v.agent_id = std::int16_t(cfg_.agent_id);
  v.seq = state_seq_++;
  v.t = s.t;
  v.n_arms = std::int16_t(arm_dof_.size());
  v.arm_dof.assign(arm_dof_.begin(), arm_dof_.end());
  v.n_q = std::int16_t(s.nq);
  v.q.assign(s.q, s.q + s.nq);
  v.qdot.assign(s.qdot_cmd, s.qdot_cmd + s.nq);
  setPose(v.vehicle_pose, s.vehicle_position, s.vehicle_orientation);
  for (int i = 0; i < 6; ++i) v.vehicle_velocity[i] = s.vehicle_velocity_cmd[i];
  setPose(v.tool_pose, s.tool_position, s.tool_orientation);
  for (int i = 0; i < 6; ++i) v.tool_twist[i] = s.tool_twist[i];
  v.n_tool_estimates = std::int8_t(s.n_tool_estimates);
  v.tool_pose_per_arm.resize(std::size_t(s.n_tool_estimates));
  for (int a = 0; a < s.n_tool_estimates; ++a)
    setPose(v.tool_pose_per_arm[std::size_t(a)], s.tool_estimate_position[a], s.tool_estimate_orientation[a]);
  v.constraint_residual = s.constraint_residual;
  for (int i = 0; i < 3; ++i) {
    v.goal_position_error[i] = s.goal_position_error[i];
    v.goal_orientation_error[i] = s.goal_orientation_error[i];
  }
  v.goal_commanded = s.goal_commanded;
  setPose(v.goal, s.goal_position, s.goal_orientation);
  v.status = s.controller_status;
  // Our state is a partner's input (its `partners:` channel): signed like every steering message.
  encode(v, encoded_);
  publishBytes(cfg_.lcm.channels.state, encoded_.data(), encoded_.size());
  if (cfg_.lcm.publish_tasks) {
    uvms_msgs::task_state_t ts;
    ts.utime = v.utime;
    ts.agent_id = v.agent_id;
    ts.seq = v.seq;
    ts.t = s.t;
    ts.n_tasks = std::int16_t(s.n_tasks);
    ts.tasks.resize(std::size_t(s.n_tasks));
    int r = 0;
    for (int i = 0; i < s.n_tasks; ++i) {
      uvms_msgs::task_entry_t& e = ts.tasks[std::size_t(i)];
      e.name = task_names_[std::size_t(i)];
      e.type = task_types_[std::size_t(i)];
      e.level = task_levels_[std::size_t(i)];
      e.inequality = task_inequality_[std::size_t(i)];
      e.rows = std::int16_t(s.task_rows[i]);
      e.level_activation = s.task_level_activation[i];
      e.activation.assign(s.activation + r, s.activation + r + s.task_rows[i]);
      e.reference.assign(s.reference + r, s.reference + r + s.task_rows[i]);
      e.error.assign(s.error + r, s.error + r + s.task_rows[i]);
      e.value.assign(s.value + r, s.value + r + s.task_rows[i]);
      e.velocity.assign(s.velocity + r, s.velocity + r + s.task_rows[i]);
      r += s.task_rows[i];
    }
    lcm_->publish(cfg_.lcm.channels.tasks, &ts);
    uvms_msgs::action_state_t as;
    as.utime = v.utime;
    as.agent_id = v.agent_id;
    as.seq = v.seq;
    as.t = s.t;
    as.action = (s.action >= 0 && std::size_t(s.action) < action_names_.size())
                    ? action_names_[std::size_t(s.action)]
                    : "";
    as.action_index = s.action;
    as.previous_action = "";
    as.switch_time = s.switch_time;
    as.transition_duration = controller_.transitionTime();
    as.transition_enabled = true;
    as.in_transition = s.in_transition;
    as.n_levels = std::int16_t(s.n_levels);
    as.level_names = level_names_;
    as.level_activation.assign(s.level_activation, s.level_activation + s.n_levels);
    lcm_->publish(cfg_.lcm.channels.action, &as);
  }
  counters_.published.fetch_add(1);
}

void LcmIo::publishStatus(const CycleSample& s) {
  uvms_msgs::daemon_status_t m;
  m.utime = toUtime(s.t);
  m.agent_id = std::int16_t(cfg_.agent_id);
  m.seq = status_seq_++;
  m.t = s.t;
  m.mode = s.mode;
  m.mode_name = toString(Mode(s.mode));
  m.active_faults = s.active_faults;
  m.hold_reason = toString(HoldReason(s.hold_reason));
  if (!auth_ && !m.hold_reason.empty()) m.hold_reason = text_prefix_ + m.hold_reason;
  m.rate_hz = loop_.rate_hz;
  m.lockstep = loop_.lockstep;
  m.realtime_sched = loop_.realtime_sched;
  m.memory_locked = loop_.memory_locked;
  m.cycles = s.cycles;
  m.deadline_misses = s.deadline_misses;
  m.skipped_cycles = s.skipped;
  m.cycle_time_last_s = s.cycle_time_last;
  m.cycle_time_mean_s = s.cycle_time_mean;
  m.cycle_time_max_s = s.cycle_time_max;
  m.wakeup_latency_p50_s = s.wakeup_p50;
  m.wakeup_latency_p99_s = s.wakeup_p99;
  m.wakeup_latency_max_s = s.wakeup_max;
  m.cycle_allocations = s.cycle_allocations;
  m.navigation_age_s = s.navigation_age;
  m.supervisor_age_s = s.supervisor_age;
  m.lcm_received = counters_.received.load();
  m.lcm_rejected = counters_.rejected.load();
  m.telemetry_dropped = telemetry_dropped_seen_.load();
  m.can_tx_frames = std::int64_t(s.bus.tx_frames);
  m.can_rx_frames = std::int64_t(s.bus.rx_frames);
  m.can_tx_dropped = std::int64_t(s.bus.tx_dropped);
  m.can_rx_overruns = std::int64_t(s.bus.rx_overruns);
  m.can_error_frames = std::int64_t(s.bus.error_frames);
  m.can_rx_malformed = std::int64_t(s.bus.rx_malformed);
  m.controller_status = s.controller_status;
  m.action = (s.action >= 0 && std::size_t(s.action) < action_names_.size())
                 ? action_names_[std::size_t(s.action)]
                 : "";
  m.coop_mode = s.coop_mode ? s.coop_mode : "";
  m.coop_reason = "";
  if (s.coop_silent_partner >= 0) {
    char why[96];
    std::snprintf(why, sizeof(why), "partner %d silent for %.2f s", int(s.coop_silent_partner),
                  s.coop_silent_age);
    m.coop_reason = why;
  }
  m.coop_partners = s.coop_partners;
  m.coop_partners_fresh = s.coop_partners_fresh;
  m.coop_fade = s.coop_fade;
  m.exchange_dropped = counters_.exchange_dropped.load() + std::int64_t(s.exchange_dropped);
  m.insecure = auth_ == nullptr;
  // The compact packets of a link are verified by the agent (their tag covers the slot): counted here
  // with the LCM messages' refusals.
  m.auth_bad_tag = counters_.auth_bad_tag.load() + std::int64_t(s.packet_bad_tag);
  m.auth_replayed = counters_.auth_replayed.load() + std::int64_t(s.packet_replayed);
  m.auth_unauthorised = counters_.auth_unauthorised.load();
  m.malformed = counters_.malformed.load();
  m.goals_rejected = counters_.goals_rejected.load();
  m.last_rejection = last_rejection_.empty() ? "" : text_prefix_ + last_rejection_;
  if (!auth_ && !m.coop_reason.empty()) m.coop_reason = text_prefix_ + m.coop_reason;
  m.nav_too_old = counters_.nav_too_old.load();
  m.nav_from_future = counters_.nav_from_future.load();
  m.nav_jump = counters_.nav_jump.load();
  m.tick_too_far = counters_.tick_too_far.load();
  // Exchange messages are validated by the agent in the control thread: its count comes with the sample.
  m.exchange_out_of_bounds = std::int64_t(s.exchange_out_of_bounds);
  m.implausible = counters_.implausible.load() + m.exchange_out_of_bounds;
  lcm_->publish(cfg_.lcm.channels.status, &m);
  counters_.published.fetch_add(1);
}

}  // namespace uvms::daemon
