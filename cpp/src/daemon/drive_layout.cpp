#include "uvms/daemon/drive_layout.hpp"

#include <limits>
#include <map>
#include <stdexcept>

namespace uvms::daemon {
namespace {

std::string armNames(const UvmsModel& model) {
  std::string s;
  for (const ArmModel& a : model.arms()) s += (s.empty() ? "" : ", ") + a.name;
  return s;
}

}  // namespace

DriveLayout resolveDrives(const DaemonConfig& config, const UvmsModel& model,
                          const vehicle::ThrusterLayout& layout, const std::string& bus_override) {
  const CanConfig& can = config.can;
  auto fail = [&](const std::string& key, const std::string& problem) {
    throw std::invalid_argument(config.source + ": " + key + ": " + problem);
  };
  // The loader keeps node ids unique per configured bus; an override may merge buses.
  std::map<std::string, std::map<int, std::string>> used;
  auto claim = [&](const std::string& url, int node, const std::string& key) {
    const auto [it, fresh] = used[url].emplace(node, key);
    if (!fresh)
      fail(key, "node id " + std::to_string(node) + " is also " + it->second + " on bus " + url +
                    (bus_override.empty() ? "" : " (--can puts every drive on this one bus)"));
  };

  DriveLayout out;
  const Vector qmin = model.qMin(), qmax = model.qMax(), vmax = model.qdotMax();
  std::vector<bool> covered(std::size_t(model.numArms()), false);
  for (const ArmDrivesConfig& g : can.arms) {
    AxisGroupSpec s;
    s.key = g.key;
    s.url = bus_override.empty() ? g.drives.bus : bus_override;
    const int n = int(g.joints.size());
    if (g.arm.empty()) {  // can.arm: every joint of the model, in its order
      if (n != model.nq())
        fail(g.key + ".joints",
             std::to_string(n) + " joints configured, the mission model has " + std::to_string(model.nq()));
      covered.assign(covered.size(), true);
    } else {
      const int a = model.armIndex(g.arm);
      if (a < 0)
        fail(g.key + ".arm", "no arm '" + g.arm + "' in the vehicle file (arms: " + armNames(model) + ")");
      const ArmModel& am = model.arm(a);
      if (n != am.joints)
        fail(g.key + ".joints", std::to_string(n) + " joints configured, arm '" + g.arm +
                                    "' of the mission model has " + std::to_string(am.joints));
      s.first = am.column;
      covered[std::size_t(a)] = true;
    }
    for (int k = 0; k < n; ++k) {
      const JointAxisConfig& j = g.joints[std::size_t(k)];
      const std::string key = g.key + ".joints[" + std::to_string(k) + "]";
      const Eigen::Index q = s.first + k;
      claim(s.url, j.node_id, key);
      canopen::DriveConfig d;
      d.name = j.name;
      d.node_id = std::uint8_t(j.node_id);
      d.heartbeat_period_ms = std::uint16_t(g.drives.heartbeat_period_ms);
      d.heartbeat_timeout = g.drives.heartbeat_timeout_s;
      s.drives.push_back(d);
      canopen::AxisConversion c;
      c.name = j.name;
      c.counts_per_rad = j.counts_per_rad;
      c.offset_counts = j.offset_counts;
      c.velocity_counts_per_rad_s = j.velocity_counts_per_rad_s;
      c.max_velocity = j.max_velocity > 0.0 ? j.max_velocity : vmax[q];
      c.min_position = qmin[q];
      c.max_position = qmax[q];
      c.validate(config.source + ": " + key);
      s.axes.push_back(c);
    }
    out.joints.push_back(std::move(s));
  }
  for (std::size_t a = 0; a < covered.size(); ++a)
    if (!covered[a])
      fail("can.arms", "arm '" + model.arm(int(a)).name + "' of the vehicle file has no entry (one per arm)");

  if (layout.thrusters.size() > std::size_t(kMaxThrusters))
    fail("can.thrusters", "at most " + std::to_string(kMaxThrusters) + " thrusters (the vehicle file has " +
                              std::to_string(layout.thrusters.size()) + ")");
  if (!can.thruster_node_ids.empty() && can.thruster_node_ids.size() != layout.thrusters.size())
    fail("can.thrusters.node_ids", std::to_string(can.thruster_node_ids.size()) + " ids for " +
                                       std::to_string(layout.thrusters.size()) + " thrusters");
  AxisGroupSpec& t = out.thrusters;
  t.key = "can.thrusters";
  t.url = bus_override.empty() ? can.thrusters.bus : bus_override;
  for (std::size_t k = 0; k < layout.thrusters.size(); ++k) {
    const vehicle::ThrusterSpec& s = layout.thrusters[k];
    const std::string key = "can.thrusters.node_ids[" + std::to_string(k) + "]";
    const int node = k < can.thruster_node_ids.size() ? can.thruster_node_ids[k] : s.node_id;
    if (node < 1 || node > 127) fail(key, "thruster '" + s.name + "' has no valid CANopen node id");
    claim(t.url, node, key);
    canopen::DriveConfig d;
    d.name = s.name;
    d.node_id = std::uint8_t(node);
    d.heartbeat_period_ms = std::uint16_t(can.thrusters.heartbeat_period_ms);
    d.heartbeat_timeout = can.thrusters.heartbeat_timeout_s;
    t.drives.push_back(d);
    canopen::AxisConversion c;
    c.name = s.name;
    c.counts_per_rad = 1.0;
    c.velocity_counts_per_rad_s = can.thruster_velocity_counts_per_rad_s;
    c.max_velocity = s.max_speed > 0.0 ? s.max_speed : std::numeric_limits<double>::infinity();
    t.axes.push_back(c);
  }
  return out;
}

}  // namespace uvms::daemon
