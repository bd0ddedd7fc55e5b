#include "uvms/daemon/canopen_hardware.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace uvms::daemon {

CanopenHardware::CanopenHardware(const DaemonConfig& config, const UvmsModel& model,
                                 const vehicle::ThrusterLayout& layout, const std::string& bus_override) {
  const CanConfig& can = config.can;
  if (int(can.joints.size()) != model.nq())
    throw std::invalid_argument(config.source + ": can.arm.joints: " + std::to_string(can.joints.size()) +
                                " joints configured, the mission model has " + std::to_string(model.nq()));
  if (layout.thrusters.size() > std::size_t(kMaxThrusters))
    throw std::invalid_argument(config.source + ": too many thrusters");
  const std::string arm_url = bus_override.empty() ? can.arm.bus : bus_override;
  const std::string thr_url = bus_override.empty() ? can.thrusters.bus : bus_override;

  // Drive lists per bus URL.
  std::vector<std::string> urls;
  std::vector<canopen::MasterConfig> mcs;
  auto busIndex = [&](const std::string& url) {
    for (std::size_t i = 0; i < urls.size(); ++i)
      if (urls[i] == url) return i;
    urls.push_back(url);
    canopen::MasterConfig mc;
    mc.cycle_period = config.period();
    mc.sdo_timeout = can.sdo_timeout_s;
    mc.reset_communication = can.reset_communication;
    mc.boot_wait = can.boot_wait_s;
    mc.startup_timeout = can.startup_timeout_s;
    mcs.push_back(mc);
    return urls.size() - 1;
  };
  const Vector qmin = model.qMin(), qmax = model.qMax(), vmax = model.qdotMax();
  std::vector<canopen::AxisConversion> joint_conv;
  for (std::size_t k = 0; k < can.joints.size(); ++k) {
    const JointAxisConfig& j = can.joints[k];
    const std::size_t b = busIndex(arm_url);
    canopen::DriveConfig d;
    d.name = j.name;
    d.node_id = std::uint8_t(j.node_id);
    d.heartbeat_period_ms = std::uint16_t(can.arm.heartbeat_period_ms);
    d.heartbeat_timeout = can.arm.heartbeat_timeout_s;
    joint_refs_.push_back({b, mcs[b].drives.size()});
    mcs[b].drives.push_back(d);
    canopen::AxisConversion c;
    c.name = j.name;
    c.counts_per_rad = j.counts_per_rad;
    c.offset_counts = j.offset_counts;
    c.velocity_counts_per_rad_s = j.velocity_counts_per_rad_s;
    c.max_velocity = j.max_velocity > 0.0 ? j.max_velocity : vmax[Eigen::Index(k)];
    c.min_position = qmin[Eigen::Index(k)];
    c.max_position = qmax[Eigen::Index(k)];
    c.validate(config.source + ": can.arm.joints[" + std::to_string(k) + "]");
    joint_conv.push_back(c);
  }
  std::vector<canopen::AxisConversion> thr_conv;
  for (std::size_t k = 0; k < layout.thrusters.size(); ++k) {
    const vehicle::ThrusterSpec& s = layout.thrusters[k];
    int node = s.node_id;
    if (k < can.thruster_node_ids.size()) node = can.thruster_node_ids[k];
    if (node < 1 || node > 127)
      throw std::invalid_argument(config.source + ": can.thrusters.node_ids[" + std::to_string(k) +
                                  "]: thruster '" + s.name + "' has no valid CANopen node id");
    const std::size_t b = busIndex(thr_url);
    canopen::DriveConfig d;
    d.name = s.name;
    d.node_id = std::uint8_t(node);
    d.heartbeat_period_ms = std::uint16_t(can.thrusters.heartbeat_period_ms);
    d.heartbeat_timeout = can.thrusters.heartbeat_timeout_s;
    thruster_refs_.push_back({b, mcs[b].drives.size()});
    mcs[b].drives.push_back(d);
    canopen::AxisConversion c;
    c.name = s.name;
    c.counts_per_rad = 1.0;
    c.velocity_counts_per_rad_s = can.thruster_velocity_counts_per_rad_s;
    c.max_velocity = s.max_speed > 0.0 ? s.max_speed : std::numeric_limits<double>::infinity();
    thr_conv.push_back(c);
  }
  for (std::size_t b = 0; b < urls.size(); ++b) {
    try {
      mcs[b].validate();
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(config.source + ": can (bus " + urls[b] + "): " + e.what());
    }
    BusMaster bm;
    bm.url = urls[b];
    bm.bus = can::openBus(urls[b]);
    bm.master = std::make_unique<canopen::Master>(*bm.bus, mcs[b]);
    masters_.push_back(std::move(bm));
  }
  auto group = [&](const std::vector<AxisRef>& refs,
                   std::vector<canopen::AxisConversion> conv) -> std::unique_ptr<canopen::AxisGroup> {
    // An AxisGroup addresses one master; all axes of a group share a bus by construction.
    std::vector<std::size_t> idx;
    for (const AxisRef& r : refs) idx.push_back(r.drive);
    canopen::Master& m = *masters_[refs.empty() ? 0 : refs.front().bus].master;
    return std::make_unique<canopen::AxisGroup>(m, idx, std::move(conv));
  };
  arm_ = group(joint_refs_, std::move(joint_conv));
  thrusters_ = group(thruster_refs_, std::move(thr_conv));
  q_ = Vector::Zero(Eigen::Index(arm_->size()));
  qdot_ = q_;
  cmd_q_ = q_;
  speed_ = Vector::Zero(Eigen::Index(thrusters_->size()));
  cmd_speed_ = speed_;
}

CanopenHardware::~CanopenHardware() = default;

void CanopenHardware::start(double t) noexcept {
  for (BusMaster& m : masters_) m.master->start(t);
}

void CanopenHardware::fillReport(const AxisRef& a, DriveReport& r) const noexcept {
  const canopen::Master& m = *masters_[a.bus].master;
  const canopen::DriveStatus& s = m.status(a.drive);
  r.node_id = m.driveConfig(a.drive).node_id;
  r.operational = s.operational();
  r.heartbeat_lost = s.heartbeat_lost;
  r.emcy_active = s.emcy_active;
  r.emcy_code = s.emcy_code;
  r.fault = s.config == canopen::ConfigState::Failed || s.state == canopen::cia402::State::Fault ||
            s.state == canopen::cia402::State::FaultReactionActive;
}

Status CanopenHardware::read(double t, HardwareFeedback& fb) noexcept {
  Status st = Status::Ok;
  for (BusMaster& m : masters_) {
    const Status s = m.master->receive(t);
    if (st == Status::Ok) st = s;
  }
  const Status ps = arm_->readPositions(q_);
  if (st == Status::Ok) st = ps;
  (void)arm_->readVelocities(qdot_);
  (void)thrusters_->readVelocities(speed_);
  bool configured = true, failed = false, operational = true;
  for (const BusMaster& m : masters_) configured = configured && m.master->configured();
  for (std::size_t k = 0; k < joint_refs_.size(); ++k) {
    fb.q[k] = q_[Eigen::Index(k)];
    fb.qdot[k] = qdot_[Eigen::Index(k)];
    fb.q_valid[k] = arm_->positionValid(k);
    fillReport(joint_refs_[k], fb.joint_drive[k]);
    const canopen::DriveStatus& s = masters_[joint_refs_[k].bus].master->status(joint_refs_[k].drive);
    failed = failed || s.config == canopen::ConfigState::Failed;
    operational = operational && fb.joint_drive[k].operational;
  }
  for (std::size_t k = 0; k < thruster_refs_.size(); ++k) {
    fb.thruster_speed[k] = speed_[Eigen::Index(k)];
    fillReport(thruster_refs_[k], fb.thruster_drive[k]);
    const canopen::DriveStatus& s = masters_[thruster_refs_[k].bus].master->status(thruster_refs_[k].drive);
    failed = failed || s.config == canopen::ConfigState::Failed;
    operational = operational && fb.thruster_drive[k].operational;
  }
  (void)operational;  // enabling is the core's job (HOLD enables the drives once configured)
  if (configured && !failed) ready_latched_ = true;
  fb.ready = ready_latched_;
  fb.failed = failed;
  BusTotals b;
  for (const BusMaster& m : masters_) {
    const can::BusCounters& c = m.bus->counters();
    b.tx_frames += c.tx_frames;
    b.rx_frames += c.rx_frames;
    b.tx_dropped += c.tx_dropped;
    b.rx_overruns += c.rx_overruns;
    b.error_frames += c.error_frames;
    b.rx_malformed += c.rx_malformed;
    b.rx_errors += c.rx_errors;
  }
  fb.bus = b;
  return st;
}

Status CanopenHardware::write(double t, const HardwareCommand& cmd) noexcept {
  for (std::size_t k = 0; k < arm_->size(); ++k) cmd_q_[Eigen::Index(k)] = cmd.qdot[k];
  for (std::size_t k = 0; k < thrusters_->size(); ++k) cmd_speed_[Eigen::Index(k)] = cmd.thruster_speed[k];
  Status st = arm_->writeVelocities(cmd_q_, cmd.enable);
  const Status ts = thrusters_->writeVelocities(cmd_speed_, cmd.enable);
  if (st == Status::Ok) st = ts;
  if (cmd.fault_reset) {
    for (BusMaster& m : masters_)
      for (std::size_t i = 0; i < m.master->driveCount(); ++i)
        if (m.master->status(i).faulted()) (void)m.master->requestFaultReset(i);
  }
  for (BusMaster& m : masters_) {
    const Status s = m.master->transmit(t);
    if (st == Status::Ok) st = s;
  }
  return st;
}

}  // namespace uvms::daemon
