#include "uvms/daemon/core.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <uvms_msgs/fault_report_t.hpp>
#include <uvms_msgs/supervisor_command_t.hpp>

namespace uvms::daemon {

using uvms_msgs::fault_report_t;
using uvms_msgs::supervisor_command_t;

const char* toString(Mode m) noexcept {
  switch (m) {
    case Mode::Init:
      return "INIT";
    case Mode::Hold:
      return "HOLD";
    case Mode::Run:
      return "RUN";
    case Mode::Fault:
      return "FAULT";
    case Mode::Stopped:
      return "STOPPED";
  }
  return "?";
}

const char* toString(HoldReason r) noexcept {
  switch (r) {
    case HoldReason::None:
      return "";
    case HoldReason::Commanded:
      return "commanded";
    case HoldReason::NavigationStale:
      return "navigation stale";
    case HoldReason::SupervisorSilent:
      return "supervisor silent";
    case HoldReason::FeedbackInvalid:
      return "invalid feedback";
    case HoldReason::ControllerError:
      return "controller error";
    case HoldReason::DriveFault:
      return "drive fault";
    case HoldReason::StartupFailed:
      return "drive start-up failed";
    case HoldReason::BusOff:
      return "CAN bus off";
  }
  return "?";
}

namespace {
void saturateNorm(Eigen::Ref<Eigen::Vector3d> v, double m) noexcept {
  const double n = v.norm();
  if (n > m && n > 0.0) v *= m / n;
}
void writePose(const Isometry& T, double* p, double* q) noexcept {
  const Eigen::Quaterniond qq(T.linear());
  p[0] = T.translation().x();
  p[1] = T.translation().y();
  p[2] = T.translation().z();
  q[0] = qq.w();
  q[1] = qq.x();
  q[2] = qq.y();
  q[3] = qq.z();
}
// The object pose from the estimates through every arm: mean position and the normalised mean of the
// sign-aligned quaternions (for two arms exactly the geodesic midpoint of the two rotations).
void writeObjectPose(const UvmsData& d, int arms, double* p, double* q) noexcept {
  Vector3 pos = Vector3::Zero();
  Eigen::Vector4d sum = Eigen::Vector4d::Zero();
  const Eigen::Quaterniond q0(d.arm[0].wTt.linear());
  for (int a = 0; a < arms; ++a) {
    const Isometry& T = d.arm[std::size_t(a)].wTt;
    const Eigen::Quaterniond qa(T.linear());
    pos += T.translation();
    sum += (qa.coeffs().dot(q0.coeffs()) < 0.0 ? -1.0 : 1.0) * qa.coeffs();
  }
  Isometry T = Isometry::Identity();
  T.translation() = pos / double(arms);
  T.linear() = Eigen::Quaterniond(sum).normalized().toRotationMatrix();
  writePose(T, p, q);
}
}  // namespace

DaemonCore::DaemonCore(const CoreConfig& config, control::KinematicLayer& layer, Hardware& hardware,
                       const vehicle::AllocationModel& allocation,
                       const vehicle::VelocityControllerConfig& vcc, Handoff& handoff)
    : cfg_(config),
      layer_(layer),
      controller_(layer.controller()),
      hw_(hardware),
      allocation_(allocation),
      velocity_(vcc),
      alloc_data_(allocation),
      io_(handoff) {
  nq_ = controller_.model().nq();
  nt_ = allocation_.size();
  if (hw_.numJoints() != nq_)
    throw std::invalid_argument("daemon: hardware has " + std::to_string(hw_.numJoints()) +
                                " joints, the mission model " + std::to_string(nq_));
  if (hw_.numThrusters() != nt_)
    throw std::invalid_argument("daemon: hardware has " + std::to_string(hw_.numThrusters()) +
                                " thrusters, the allocation " + std::to_string(nt_));
  if (nq_ > kMaxJoints || nt_ > kMaxThrusters || controller_.model().numArms() > kMaxArms)
    throw std::invalid_argument("daemon: too many joints, thrusters or arms for the daemon's fixed buffers");
  if (!(cfg_.period > 0.0)) throw std::invalid_argument("daemon: period must be > 0");
  q_min_ = controller_.model().qMin();
  q_max_ = controller_.model().qMax();
  state_ = controller_.startState();
  ydot_ = Vector::Zero(controller_.dof());
  ydot_exec_ = Vector::Zero(controller_.dof());
  if (controller_.numTasks() > kMaxTasks || controller_.numLevels() > kMaxLevels)
    throw std::invalid_argument("daemon: too many tasks or levels for the telemetry buffers");
  int rows = 0;
  for (int i = 0; i < controller_.numTasks(); ++i) rows += controller_.task(i).rows();
  if (rows > kMaxTaskRows)
    throw std::invalid_argument("daemon: too many task rows for the telemetry buffers");
  sample_.nq = nq_;
  sample_.n_thrusters = nt_;
  sample_.n_tasks = controller_.numTasks();
  sample_.n_levels = controller_.numLevels();
  const int arms = controller_.model().numArms();
  sample_.n_tool_estimates = arms > 1 ? arms : 0;
  for (int i = 0; i < controller_.numTasks(); ++i) sample_.task_rows[i] = controller_.task(i).rows();
  if (cfg_.auto_run) run_requested_ = true;
}

void DaemonCore::setLoopStats(std::int64_t cycles, std::int64_t misses, std::int64_t skipped, double ct_last,
                              double ct_mean, double ct_max, double p50, double p99, double lmax) noexcept {
  sample_.cycles = cycles;
  sample_.deadline_misses = misses;
  sample_.skipped = skipped;
  sample_.cycle_time_last = ct_last;
  sample_.cycle_time_mean = ct_mean;
  sample_.cycle_time_max = ct_max;
  sample_.wakeup_p50 = p50;
  sample_.wakeup_p99 = p99;
  sample_.wakeup_max = lmax;
}

void DaemonCore::noteDeadlineMisses(std::int64_t total, double t) noexcept {
  if (total > misses_reported_) {
    FaultEvent e;
    e.t = t;
    e.code = fault_report_t::DEADLINE_MISS;
    e.detail = std::int32_t(total);
    e.active = false;  // an event, not a state: reported as raised-and-cleared
    if (!io_.faults.push(e)) ++faults_dropped_;
    misses_reported_ = total;
  }
}

void DaemonCore::ackLockstep(std::int64_t seq, double t) noexcept {
  LockstepAck a;
  a.seq = seq;
  a.t = t;
  a.cycles = cycle_count_;
  (void)io_.acks.push(a);
}

void DaemonCore::setFault(std::int16_t code, bool active, double t, std::int16_t node,
                          std::int32_t detail) noexcept {
  const std::int32_t bit = std::int32_t(1) << (code - 1);
  const bool was = (active_faults_ & bit) != 0;
  if (was == active) return;
  active_faults_ = active ? (active_faults_ | bit) : (active_faults_ & ~bit);
  FaultEvent e;
  e.t = t;
  e.code = code;
  e.node_id = node;
  e.detail = detail;
  e.active = active;
  if (!io_.faults.push(e)) ++faults_dropped_;
}

void DaemonCore::applySupervisor(const SupervisorSample& s, double t) noexcept {
  have_supervisor_ = true;
  supervisor_rx_ = s.t_rx;
  if (s.has_goal && (s.command == supervisor_command_t::SET_GOAL || s.command == supervisor_command_t::RUN)) {
    Isometry g = Isometry::Identity();
    g.translation() = Vector3(s.goal_position[0], s.goal_position[1], s.goal_position[2]);
    g.linear() = Eigen::Quaterniond(s.goal_orientation[0], s.goal_orientation[1], s.goal_orientation[2],
                                    s.goal_orientation[3])
                     .normalized()
                     .toRotationMatrix();
    layer_.setGoal(g);
    goal_commanded_ = true;
    for (int i = 0; i < 3; ++i) goal_position_[i] = s.goal_position[i];
    for (int i = 0; i < 4; ++i) goal_orientation_[i] = s.goal_orientation[i];
  }
  if (s.command == supervisor_command_t::SET_ACTION && s.action >= 0) (void)layer_.setAction(s.action, t);
  switch (s.command) {
    case supervisor_command_t::RUN:
      run_requested_ = true;
      break;
    case supervisor_command_t::HOLD:
      run_requested_ = false;
      break;
    case supervisor_command_t::RESET_FAULTS:
      reset_requested_ = true;
      run_requested_ = false;
      break;
    case supervisor_command_t::SHUTDOWN:
      stop_requested_ = true;
      break;
    default:
      break;
  }
}

void DaemonCore::drainInputs(double t) noexcept {
  NavSample n;
  while (io_.navigation.pop(n)) {
    nav_ = n;
    have_nav_ = true;
  }
  SupervisorSample s;
  while (io_.supervisor.pop(s)) applySupervisor(s, t);
  PartnerSample p;
  while (io_.partners.pop(p)) {
    if (p.index >= 0 && p.index < cfg_.num_partners && p.index < kMaxPartnerAgents) {
      partner_[p.index] = p;
      have_partner_[p.index] = true;
    }
  }
  partners_fresh_ = 0;
  for (int i = 0; i < cfg_.num_partners && i < kMaxPartnerAgents; ++i) {
    if (have_partner_[i] && t - partner_[i].t_rx <= cfg_.partner_timeout) {
      partner_pos_[partners_fresh_] =
          Vector3(partner_[i].position[0], partner_[i].position[1], partner_[i].position[2]);
      ++partners_fresh_;
    }
  }
  if (cfg_.num_partners > 0) (void)layer_.setPartnerPositions(partner_pos_, partners_fresh_);
  // Fresh by the time of the measurement, not of its reception (a delayed sample is older than it looks).
  nav_fresh_ = have_nav_ && (t - nav_.t_meas) <= cfg_.navigation_timeout;
  if (nav_fresh_) {
    state_.wTv.translation() = Vector3(nav_.position[0], nav_.position[1], nav_.position[2]);
    state_.wTv.linear() =
        Eigen::Quaterniond(nav_.orientation[0], nav_.orientation[1], nav_.orientation[2], nav_.orientation[3])
            .toRotationMatrix();
    for (int i = 0; i < 6; ++i) nu_meas_[i] = nav_.velocity[i];
  }
}

void DaemonCore::updateDriveFaults(double t) noexcept {
  static_assert(FaultEvent::kMaxDrives <= 32, "drives_reported_ is a 32-bit mask per code");
  constexpr std::int16_t kCodes[3] = {fault_report_t::HEARTBEAT_LOST, fault_report_t::EMCY,
                                      fault_report_t::DRIVE_FAULT};
  FaultEvent ev[3];
  std::uint32_t failing[3] = {};
  const auto add = [&](int k, int bit, const DriveReport& d, std::int32_t detail) noexcept {
    failing[k] |= std::uint32_t(1) << bit;
    FaultEvent& e = ev[k];
    e.drive_node[e.n_drives] = d.node_id;
    e.drive_detail[e.n_drives] = detail;
    ++e.n_drives;
  };
  for (int i = 0; i < nq_; ++i) {
    const DriveReport& d = fb_.joint_drive[i];
    if (d.heartbeat_lost) add(0, i, d, i);
    if (d.emcy_active) add(1, i, d, d.emcy_code);
    if (d.fault) add(2, i, d, i);
    joint_fault_[i] = d.faulted();
  }
  for (int i = 0; i < nt_; ++i) {
    const DriveReport& d = fb_.thruster_drive[i];
    if (d.heartbeat_lost) add(0, kMaxJoints + i, d, 100 + i);
    if (d.emcy_active) add(1, kMaxJoints + i, d, d.emcy_code);
    if (d.fault) add(2, kMaxJoints + i, d, 100 + i);
    thruster_fault_[i] = d.faulted();
  }
  // Latched until RESET_FAULTS: one report when the first drive fails and one more each time another
  // joins, naming every drive failing then (the text is formatted on the I/O thread).
  for (int k = 0; k < 3; ++k) {
    if ((failing[k] & ~drives_reported_[k]) == 0) continue;
    drives_reported_[k] |= failing[k];
    active_faults_ |= std::int32_t(1) << (kCodes[k] - 1);
    FaultEvent& e = ev[k];
    e.t = t;
    e.code = kCodes[k];
    e.node_id = e.drive_node[0];
    e.detail = e.drive_detail[0];
    e.active = true;
    if (!io_.faults.push(e)) ++faults_dropped_;
  }
  const BusTotals& b = fb_.bus;
  const std::uint64_t errs = b.error_frames + b.rx_overruns + b.tx_dropped + b.rx_malformed + b.rx_errors;
  const std::uint64_t prev = bus_reported_.error_frames + bus_reported_.rx_overruns +
                             bus_reported_.tx_dropped + bus_reported_.rx_malformed + bus_reported_.rx_errors;
  if (errs > prev) {
    FaultEvent e;
    e.t = t;
    e.code = fault_report_t::BUS_ERROR;
    e.detail = std::int32_t(errs);
    e.active = false;  // counted event
    if (!io_.faults.push(e)) ++faults_dropped_;
  }
  bus_reported_ = b;
}

bool DaemonCore::checkFeedback(double t) noexcept {
  bool ok_all = true;
  int bad = -1;
  for (int i = 0; i < nq_; ++i) {
    const double q = fb_.q[i];
    const bool ok_i = fb_.q_valid[i] && std::isfinite(q) && q >= q_min_[i] - cfg_.joint_margin &&
                      q <= q_max_[i] + cfg_.joint_margin;
    if (!ok_i) {
      ok_all = false;
      if (bad < 0) bad = i;
    }
  }
  setFault(fault_report_t::FEEDBACK_INVALID, !ok_all, t, bad >= 0 ? fb_.joint_drive[bad].node_id : 0, bad);
  if (ok_all)
    for (int i = 0; i < nq_; ++i) state_.q[i] = fb_.q[i];
  return ok_all;
}

void DaemonCore::enterHold(HoldReason r) noexcept {
  // Hold where the vehicle was last seen: state_.wTv is the latest valid navigation pose (kept while
  // navigation is stale), so a hold that begins without navigation still holds the right place.
  if ((mode_ == Mode::Run || !hold_pose_valid_) && have_nav_) {
    hold_pose_ = state_.wTv;
    hold_pose_valid_ = true;
  }
  hold_reason_ = r;
}

// CAN bus-off and its recovery (CiA 301: once the controller is back, the nodes are checked and
// configured again before anything moves): FAULT or HOLD, and the restart of the hardware (INIT).
void DaemonCore::busOff(double t) noexcept {
  const bool off = fb_.bus.error_state >= 3;  // can::ErrorState::BusOff
  if (fb_.bus.bus_off_events > bus_off_events_ || off) bus_off_pending_ = true;
  bus_off_events_ = fb_.bus.bus_off_events;
  setFault(fault_report_t::BUS_OFF, bus_off_pending_, t, 0, std::int32_t(fb_.bus.error_state));
  if (!bus_off_pending_) return;
  if (cfg_.bus_off_fault && mode_ != Mode::Fault) {
    enterHold(HoldReason::BusOff);
    mode_ = Mode::Fault;
    run_requested_ = false;
  }  // the hold reaction: HOLD with this reason in the mode machine below
  if (off && reset_requested_) reset_requested_ = false;  // refused: the operator resets after the restart
  const bool recover = !off && (cfg_.bus_off_fault ? reset_requested_ : true);
  if (!recover) return;
  hw_.start(t);  // NMT reset communication, boot-ups, SDO configuration: INIT until ready
  fb_.ready = false;
  mode_ = Mode::Init;
  init_start_ = t;
  hold_reason_ = HoldReason::Commanded;
  bus_off_pending_ = false;
  reset_requested_ = false;
  if (cfg_.bus_off_fault) run_requested_ = false;
  setFault(fault_report_t::BUS_OFF, false, t, 0, 0);
}

void DaemonCore::holdLaw() noexcept {
  nu_ref_.setZero();
  if (!nav_fresh_ || !hold_pose_valid_) return;  // no navigation: zero velocity reference
  const Matrix3 R = state_.wTv.linear();
  Vector3 dp = R.transpose() * (hold_pose_.translation() - state_.wTv.translation());
  Eigen::AngleAxisd aa(R.transpose() * hold_pose_.linear());
  Vector3 dr = aa.axis() * aa.angle();
  if (!dr.allFinite()) dr.setZero();
  Vector3 v = cfg_.hold.position_gain * dp;
  Vector3 w = cfg_.hold.orientation_gain * dr;
  saturateNorm(v, cfg_.hold.max_linear_speed);
  saturateNorm(w, cfg_.hold.max_angular_speed);
  nu_ref_.head<3>() = v;
  nu_ref_.tail<3>() = w;
}

Status DaemonCore::cycle(double t) noexcept {
  Status result = Status::Ok;
  auto note = [&](Status s) {
    if (result == Status::Ok && s != Status::Ok) result = s;
  };
  ++cycle_count_;
  drainInputs(t);
  const Status hs = hw_.read(t, fb_);

  // ---- safety ----
  if (init_start_ < 0.0) init_start_ = t;
  updateDriveFaults(t);
  setFault(fault_report_t::NAV_STALE, mode_ != Mode::Init && !nav_fresh_, t, 0, 0);
  const bool supervisor_fresh = have_supervisor_ && (t - supervisor_rx_) <= cfg_.supervisor_timeout;
  const bool supervisor_ok = supervisor_fresh || !cfg_.require_supervisor;
  setFault(fault_report_t::SUPERVISOR_SILENT, mode_ != Mode::Init && !supervisor_ok, t, 0, 0);

  bool any_drive_fault = false;
  for (int i = 0; i < nq_; ++i) any_drive_fault |= joint_fault_[i];
  for (int i = 0; i < nt_; ++i) any_drive_fault |= thruster_fault_[i];

  // ---- mode machine ----
  if (!stop_requested_) busOff(t);
  if (stop_requested_) {
    mode_ = Mode::Stopped;
  } else if (mode_ == Mode::Init) {
    if (fb_.failed || (t - init_start_) > cfg_.startup_timeout) {
      mode_ = Mode::Fault;
      hold_reason_ = HoldReason::StartupFailed;
    } else if (fb_.ready) {
      mode_ = Mode::Hold;
      hold_reason_ = HoldReason::Commanded;
    }
  }
  (void)hs;  // per-axis validity is checked below
  const bool feedback_ok = mode_ == Mode::Init || mode_ == Mode::Stopped || checkFeedback(t);
  if (mode_ != Mode::Init && mode_ != Mode::Stopped) {
    if (any_drive_fault && mode_ != Mode::Fault) {
      enterHold(HoldReason::DriveFault);
      mode_ = Mode::Fault;
      run_requested_ = false;
    }
    if (mode_ == Mode::Fault) {
      if (reset_requested_ && !any_drive_fault && fb_.ready && !bus_off_pending_) {
        for (std::int16_t c :
             {fault_report_t::HEARTBEAT_LOST, fault_report_t::EMCY, fault_report_t::DRIVE_FAULT})
          setFault(c, false, t, 0, 0);
        for (std::uint32_t& m : drives_reported_) m = 0;
        reset_requested_ = false;
        mode_ = Mode::Hold;
        enterHold(HoldReason::Commanded);
      }
    } else {
      HoldReason why = HoldReason::None;
      if (bus_off_pending_)
        why = HoldReason::BusOff;
      else if (!feedback_ok)
        why = HoldReason::FeedbackInvalid;
      else if (!nav_fresh_)
        why = HoldReason::NavigationStale;
      else if (!supervisor_ok)
        why = HoldReason::SupervisorSilent;
      else if (!run_requested_)
        why = HoldReason::Commanded;
      if (why == HoldReason::None) {
        mode_ = Mode::Run;
        hold_reason_ = HoldReason::None;
      } else {
        enterHold(why);
        mode_ = Mode::Hold;
      }
    }
  }
  if (reset_requested_ && mode_ != Mode::Fault) reset_requested_ = false;

  // ---- kinematic layer ----
  cmd_.enable = mode_ != Mode::Init && mode_ != Mode::Stopped && !fb_.failed;
  cmd_.fault_reset = false;
  for (int i = 0; i < kMaxJoints; ++i) cmd_.qdot[i] = 0.0;
  if (mode_ == Mode::Run) {
    controller_status_ = layer_.command(t, state_, ydot_);
    setFault(fault_report_t::CONTROLLER_ERROR, controller_status_ != Status::Ok, t, 0,
             std::int32_t(controller_status_));
    if (controller_status_ == Status::Ok && ydot_.allFinite()) {
      const bool hold_object = layer_.status().hold_object;
      if (hold_object && !object_hold_ && have_nav_) {
        hold_pose_ = state_.wTv;  // the cooperation faded out: hold the vehicle where it is
        hold_pose_valid_ = true;
      }
      object_hold_ = hold_object;
      for (int i = 0; i < nq_; ++i) cmd_.qdot[i] = ydot_[i];
      if (object_hold_)
        holdLaw();  // the layer's output is zero: keep the vehicle (and so the object) in place
      else
        nu_ref_ = ydot_.segment<6>(nq_);
    } else {
      note(controller_status_ == Status::Ok ? Status::NonFiniteInput : controller_status_);
      enterHold(HoldReason::ControllerError);
      mode_ = Mode::Hold;
      object_hold_ = false;
      holdLaw();
    }
  } else {
    layer_.idle(t);
    object_hold_ = false;
    holdLaw();
  }
  if (mode_ == Mode::Fault && reset_requested_) cmd_.fault_reset = true;

  // ---- vehicle layer ----
  for (int i = 0; i < kMaxThrusters; ++i) cmd_.thruster_speed[i] = 0.0;
  if (mode_ != Mode::Init && mode_ != Mode::Stopped) {
    const Vector6 nu = nav_fresh_ ? nu_meas_ : Vector6::Zero();
    Status vs = velocity_.update(t, nu_ref_, nu, saturated_, tau_);
    if (vs == Status::Ok) vs = vehicle::allocate(allocation_, tau_, alloc_data_);
    saturated_ = alloc_data_.saturated;
    if (vs == Status::Ok) {
      for (int i = 0; i < nt_; ++i) cmd_.thruster_speed[i] = alloc_data_.speed[i];
    } else {
      note(vs);
      tau_.setZero();
    }
  } else {
    tau_.setZero();
    velocity_.reset();
  }
  note(hw_.write(t, cmd_));

  if (any_drive_fault)
    note(Status::DeviceFault);
  else if (!feedback_ok)
    note(Status::NonFiniteInput);
  else if (!nav_fresh_ && mode_ != Mode::Init)
    note(Status::Stale);
  publish(t);
  return result;
}

void DaemonCore::publish(double t) noexcept {
  CycleSample& s = sample_;
  s.t = t;
  s.cycle = cycle_count_;
  s.mode = std::int8_t(mode_);
  s.hold_reason = std::int8_t(mode_ == Mode::Run ? HoldReason::None : hold_reason_);
  s.active_faults = active_faults_;
  s.controller_status = std::int8_t(controller_status_);
  s.action = std::int16_t(controller_.currentAction());
  for (int i = 0; i < nq_; ++i) {
    s.q[i] = state_.q[i];
    s.qdot_cmd[i] = cmd_.qdot[i];
  }
  for (int i = 0; i < nt_; ++i) s.thruster_speed_cmd[i] = cmd_.thruster_speed[i];
  writePose(state_.wTv, s.vehicle_position, s.vehicle_orientation);
  for (int i = 0; i < 6; ++i) s.vehicle_velocity_cmd[i] = nu_ref_[i];
  const UvmsData& d = controller_.data();
  const UvmsModel& m = controller_.model();
  if (s.n_tool_estimates == 0) {
    if (!d.arm.empty()) writePose(d.arm[0].wTt, s.tool_position, s.tool_orientation);
  } else {
    writeObjectPose(d, s.n_tool_estimates, s.tool_position, s.tool_orientation);
    for (int a = 0; a < s.n_tool_estimates; ++a)
      writePose(d.arm[std::size_t(a)].wTt, s.tool_estimate_position[a], s.tool_estimate_orientation[a]);
    // Rigid-grasp residual of the command (eqs. 1-3): Ja qdot_a - Jb qdot_b, arms a and b.
    const ArmModel &ma = m.arm(0), &mb = m.arm(1);
    Vector6 r;
    r.noalias() = d.arm[0].J * Eigen::Map<const Vector>(cmd_.qdot + ma.column, ma.joints);
    r.noalias() -= d.arm[1].J * Eigen::Map<const Vector>(cmd_.qdot + mb.column, mb.joints);
    s.constraint_residual = r.norm();
  }
  const int obj = controller_.objectTaskIndex();
  if (obj >= 0 && controller_.task(obj).rows() >= 6) {
    const tasks::TaskOutput& o = controller_.taskOutput(obj);
    for (int i = 0; i < 3; ++i) {
      s.goal_position_error[i] = o.error[i];
      s.goal_orientation_error[i] = o.error[3 + i];
    }
  }
  s.goal_commanded = goal_commanded_;
  for (int i = 0; i < 3; ++i) s.goal_position[i] = goal_position_[i];
  for (int i = 0; i < 4; ++i) s.goal_orientation[i] = goal_orientation_[i];
  int r = 0;
  const Vector& aT = controller_.levelTransition();
  // The command as executed: the joint velocities sent to the drives and the vehicle velocity reference.
  for (int i = 0; i < nq_; ++i) ydot_exec_[i] = cmd_.qdot[i];
  ydot_exec_.segment<6>(nq_) = nu_ref_;
  for (int i = 0; i < s.n_tasks; ++i) {
    const tasks::TaskOutput& o = controller_.taskOutput(i);
    const int lvl = controller_.taskLevel(i);
    s.task_level_activation[i] = (lvl >= 0 && lvl < aT.size()) ? aT[lvl] : 0.0;
    for (int k = 0; k < s.task_rows[i]; ++k, ++r) {
      s.activation[r] = o.activation[k];
      s.reference[r] = o.reference[k];
      s.error[r] = o.error[k];
      s.value[r] = o.value[k];
      s.velocity[r] = o.J.row(k).dot(ydot_exec_);
    }
  }
  for (int k = 0; k < s.n_levels && k < aT.size(); ++k) s.level_activation[k] = aT[k];
  s.in_transition = controller_.inTransition();
  s.switch_time = controller_.lastSwitchTime();
  s.navigation_age = have_nav_ ? t - nav_.t_meas : -1.0;
  s.supervisor_age = have_supervisor_ ? t - supervisor_rx_ : -1.0;
  s.bus = fb_.bus;
  const control::LayerStatus& ls = layer_.status();
  for (int i = 0; i < 6; ++i) s.tool_twist[i] = mode_ == Mode::Run ? ls.object_twist[i] : 0.0;
  s.coop_mode = ls.mode;
  s.coop_partners = std::int16_t(ls.partners);
  s.coop_partners_fresh = std::int16_t(ls.partners_fresh);
  s.coop_silent_partner = std::int16_t(ls.silent_partner);
  s.coop_silent_age = ls.silent_age;
  s.coop_fade = ls.fade;
  s.exchange_dropped = ls.link_dropped;
  s.exchange_out_of_bounds = ls.exchange_out_of_bounds;
  s.packet_bad_tag = ls.packet_bad_tag;
  s.packet_replayed = ls.packet_replayed;
  if (!io_.cycles.push(s)) ++telemetry_dropped_;
}

}  // namespace uvms::daemon
