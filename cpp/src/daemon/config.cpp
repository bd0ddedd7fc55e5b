// uvmsd configuration through the core reader (uvms/core/config_map.hpp; every key of
// config/uvmsd_single.yaml documented there).
#include "uvms/daemon/config.hpp"

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>

#include "uvms/core/config_map.hpp"

namespace uvms::daemon {
namespace {

std::string fmt(double v) {
  std::ostringstream o;
  o << v;
  return o.str();
}

int intIn(ConfigMap& m, const std::string& key, int def, int lo, int hi) {
  const int v = m.getInt(key, def);
  m.checkRange(key, v, lo, hi);
  return v;
}
double positive(ConfigMap& m, const std::string& key, double def) {
  const double v = m.getDouble(key, def);
  m.checkPositive(key, v);
  return v;
}
double nonNegative(ConfigMap& m, const std::string& key, double def) {
  const double v = m.getDouble(key, def);
  m.checkNonNegative(key, v);
  return v;
}
std::string nonEmpty(ConfigMap& m, const std::string& key, const std::string& def) {
  const std::string v = m.getString(key, def);
  if (v.empty()) m.fail(key, "must not be empty");
  return v;
}
std::string required(ConfigMap& m, const std::string& key) {
  if (!m.has(key)) m.fail(key, "missing (required)");
  return nonEmpty(m, key, "");
}
// A file named relative to the configuration's directory; it must exist.
std::string file(ConfigMap& m, const std::string& key, const std::string& base_dir, bool is_required) {
  if (!is_required && !m.has(key)) return "";
  std::string v = required(m, key);
  if (v[0] != '/') v = base_dir + "/" + v;
  if (!std::ifstream(v)) m.fail(key, "cannot open '" + v + "'");
  return v;
}

void checkBusUrl(const ConfigMap& m, const std::string& key, const std::string& url) {
  if (url.rfind("socketcan:", 0) == 0) {
    if (url.size() <= 10) m.fail(key, "socketcan URL needs an interface name, e.g. socketcan:vcan0");
    return;
  }
  if (url.rfind("udpmc:", 0) == 0) {
    const std::string rest = url.substr(6);
    const auto colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 >= rest.size())
      m.fail(key, "udpmc URL must be udpmc:GROUP:PORT (got '" + url + "')");
    return;
  }
  m.fail(key, "unknown bus URL '" + url + "' (use socketcan:IFACE or udpmc:GROUP:PORT)");
}

DriveGroupConfig readGroup(ConfigMap& g, std::vector<std::string> keys) {
  for (const char* k : {"bus", "heartbeat_period_ms", "heartbeat_timeout_s"}) keys.push_back(k);
  g.checkKeys(keys);
  DriveGroupConfig d;
  d.bus = required(g, "bus");
  checkBusUrl(g, "bus", d.bus);
  d.heartbeat_period_ms = intIn(g, "heartbeat_period_ms", 20, 1, 65535);
  d.heartbeat_timeout_s = positive(g, "heartbeat_timeout_s", 0.1);
  if (d.heartbeat_timeout_s * 1000.0 <= d.heartbeat_period_ms)
    g.fail("heartbeat_timeout_s", "must exceed heartbeat_period_ms (" +
                                      std::to_string(d.heartbeat_period_ms) + " ms), got " +
                                      fmt(d.heartbeat_timeout_s) + " s");
  return d;
}

void readLoop(ConfigMap& n, DaemonConfig& c) {
  n.checkKeys({"rate_hz", "realtime"});
  c.rate_hz = positive(n, "rate_hz", 100.0);
  if (c.rate_hz > 10000.0) n.fail("rate_hz", "must be <= 10000 (got " + fmt(c.rate_hz) + ")");
  if (n.has("realtime")) {
    ConfigMap rt = n.child("realtime");
    rt.checkKeys({"sched_fifo", "priority", "lock_memory", "cpu"});
    c.realtime.sched_fifo = rt.getBool("sched_fifo", true);
    c.realtime.priority = intIn(rt, "priority", 80, 1, 99);
    c.realtime.lock_memory = rt.getBool("lock_memory", true);
    c.realtime.cpu = intIn(rt, "cpu", -1, -1, 1023);
  }
}

void readLcm(ConfigMap& n, LcmConfig& l) {
  n.checkKeys({"url", "status_rate_hz", "telemetry_rate_hz", "publish_tasks", "channels"});
  l.url = nonEmpty(n, "url", l.url);
  if (l.url.find("://") == std::string::npos)
    n.fail("url",
           "must be an LCM provider URL such as udpm://239.255.76.67:7667?ttl=0 (got '" + l.url + "')");
  l.status_rate_hz = positive(n, "status_rate_hz", 10.0);
  l.telemetry_rate_hz = nonNegative(n, "telemetry_rate_hz", 0.0);
  l.publish_tasks = n.getBool("publish_tasks", true);
  if (n.has("channels")) {
    ConfigMap ch = n.child("channels");
    LcmChannels& k = l.channels;
    std::pair<const char*, std::string*> names[] = {
        {"supervisor", &k.supervisor}, {"navigation", &k.navigation}, {"status", &k.status},
        {"faults", &k.faults},         {"state", &k.state},           {"tasks", &k.tasks},
        {"action", &k.action},         {"clock", &k.clock},           {"clock_ack", &k.clock_ack}};
    std::vector<std::string> keys;
    for (const auto& [key, value] : names) keys.push_back(key);
    ch.checkKeys(keys);
    for (const auto& [key, value] : names) *value = nonEmpty(ch, key, *value);
  }
}

void readCan(ConfigMap& can, CanConfig& k) {
  can.checkKeys(
      {"arm", "thrusters", "sdo_timeout_s", "reset_communication", "boot_wait_s", "startup_timeout_s"});
  k.sdo_timeout_s = positive(can, "sdo_timeout_s", 0.05);
  k.reset_communication = can.getBool("reset_communication", true);
  k.boot_wait_s = nonNegative(can, "boot_wait_s", 1.0);
  k.startup_timeout_s = positive(can, "startup_timeout_s", 5.0);
  if (!can.has("arm")) can.fail("arm", "missing (required)");
  ConfigMap arm = can.child("arm");
  k.arm = readGroup(arm, {"joints"});
  if (!arm.has("joints") || !arm.raw("joints").IsSequence() || arm.raw("joints").size() == 0)
    arm.fail("joints", "must be a non-empty list of {name, node_id, counts_per_rad, ...}");
  std::vector<ConfigMap> joints = arm.childList("joints");
  if (joints.size() > std::size_t(kMaxJoints))
    arm.fail("joints", "at most " + std::to_string(kMaxJoints) + " joints");
  std::set<int> nodes;
  for (ConfigMap& j : joints) {
    j.checkKeys(
        {"name", "node_id", "counts_per_rad", "offset_counts", "velocity_counts_per_rad_s", "max_velocity"});
    JointAxisConfig a;
    a.name = required(j, "name");
    if (!j.has("node_id")) j.fail("node_id", "missing (required)");
    a.node_id = intIn(j, "node_id", 0, 1, 127);
    if (!nodes.insert(a.node_id).second) j.fail("node_id", "duplicate node id " + std::to_string(a.node_id));
    a.counts_per_rad = j.getDouble("counts_per_rad", 0.0);
    if (a.counts_per_rad == 0.0) j.fail("counts_per_rad", "must be non-zero (required)");
    a.offset_counts = j.getDouble("offset_counts", 0.0);
    a.velocity_counts_per_rad_s = j.getDouble("velocity_counts_per_rad_s", 0.0);
    if (a.velocity_counts_per_rad_s == 0.0)
      j.fail("velocity_counts_per_rad_s", "must be non-zero (required)");
    a.max_velocity = nonNegative(j, "max_velocity", 0.0);
    k.joints.push_back(a);
  }
  if (!can.has("thrusters"))
    can.fail("thrusters", "missing (required; node ids come from the vehicle file's thrusters)");
  ConfigMap thr = can.child("thrusters");
  k.thrusters = readGroup(thr, {"velocity_counts_per_rad_s", "node_ids"});
  if (thr.has("node_ids")) {
    if (!thr.raw("node_ids").IsSequence())
      thr.fail("node_ids", "must be a list of CANopen node ids (1..127)");
    const Vector ids = thr.getVector("node_ids", -1, Vector());
    for (Eigen::Index i = 0; i < ids.size(); ++i) {
      const std::string key = "node_ids[" + std::to_string(i) + "]";
      const double v = ids[i];
      if (v != std::floor(v) || v < 1 || v > 127) thr.fail(key, "must be an integer in [1, 127]");
      if (!nodes.insert(int(v)).second) thr.fail(key, "duplicate node id " + std::to_string(int(v)));
      k.thruster_node_ids.push_back(int(v));
    }
  }
  k.thruster_velocity_counts_per_rad_s = thr.getDouble("velocity_counts_per_rad_s", 1.0);
  if (k.thruster_velocity_counts_per_rad_s == 0.0) thr.fail("velocity_counts_per_rad_s", "must be non-zero");
}

void readCore(ConfigMap& root, DaemonConfig& c) {
  CoreConfig& k = c.core;
  k.period = c.period();
  if (root.has("timeouts")) {
    ConfigMap n = root.child("timeouts");
    n.checkKeys({"navigation_s", "supervisor_s", "startup_s"});
    k.navigation_timeout = positive(n, "navigation_s", k.navigation_timeout);
    k.supervisor_timeout = positive(n, "supervisor_s", k.supervisor_timeout);
    k.startup_timeout = positive(n, "startup_s", k.startup_timeout);
  }
  if (k.navigation_timeout < c.period())
    throw ConfigError(root.file() + ": timeouts.navigation_s: must be at least one control period (" +
                      fmt(c.period()) + " s)");
  if (root.has("supervisor")) {
    ConfigMap n = root.child("supervisor");
    n.checkKeys({"required", "auto_run"});
    k.require_supervisor = n.getBool("required", true);
    k.auto_run = n.getBool("auto_run", false);
  }
  if (root.has("hold")) {
    ConfigMap n = root.child("hold");
    n.checkKeys({"position_gain", "orientation_gain", "max_linear_speed", "max_angular_speed"});
    k.hold.position_gain = nonNegative(n, "position_gain", k.hold.position_gain);
    k.hold.orientation_gain = nonNegative(n, "orientation_gain", k.hold.orientation_gain);
    k.hold.max_linear_speed = positive(n, "max_linear_speed", k.hold.max_linear_speed);
    k.hold.max_angular_speed = positive(n, "max_angular_speed", k.hold.max_angular_speed);
  }
  if (root.has("feedback")) {
    ConfigMap n = root.child("feedback");
    n.checkKeys({"joint_margin_rad", "max_position_m", "max_linear_speed", "max_angular_speed"});
    k.joint_margin = nonNegative(n, "joint_margin_rad", k.joint_margin);
    k.max_position = positive(n, "max_position_m", k.max_position);
    k.max_linear_speed = positive(n, "max_linear_speed", k.max_linear_speed);
    k.max_angular_speed = positive(n, "max_angular_speed", k.max_angular_speed);
  }
}

void readPartners(ConfigMap& root, DaemonConfig& c) {
  if (!root.has("partners")) return;
  std::vector<ConfigMap> ps = root.childList("partners");
  if (ps.size() > std::size_t(kMaxPartnerAgents))
    root.fail("partners", "at most " + std::to_string(kMaxPartnerAgents) + " partners");
  std::set<int> ids{c.agent_id};
  for (ConfigMap& p : ps) {
    p.checkKeys({"agent_id", "channel"});
    PartnerConfig pc;
    if (!p.has("agent_id")) p.fail("agent_id", "missing (required)");
    pc.agent_id = intIn(p, "agent_id", 0, 0, 32767);
    if (!ids.insert(pc.agent_id).second)
      p.fail("agent_id", "duplicate agent id " + std::to_string(pc.agent_id) + " (or our own)");
    pc.channel = required(p, "channel");
    if (pc.channel == c.lcm.channels.state)
      p.fail("channel", "is our own state channel '" + pc.channel + "' (lcm.channels.state)");
    c.partners.push_back(pc);
  }
}

DaemonConfig parse(ConfigMap root, const std::string& base_dir) {
  DaemonConfig c;
  c.source = root.file();
  root.checkKeys({"agent_id", "mission", "vehicle", "loop", "clock", "lcm", "can", "timeouts", "hold",
                  "feedback", "supervisor", "partners"});
  c.agent_id = intIn(root, "agent_id", 0, 0, 32767);
  c.mission_file = file(root, "mission", base_dir, true);
  c.vehicle_file = file(root, "vehicle", base_dir, false);
  if (root.has("loop")) {
    ConfigMap n = root.child("loop");
    readLoop(n, c);
  }
  if (root.has("clock")) {
    ConfigMap n = root.child("clock");
    n.checkKeys({"mode"});
    const std::string m = nonEmpty(n, "mode", "monotonic");
    if (m == "lockstep")
      c.lockstep = true;
    else if (m != "monotonic")
      n.fail("mode", "must be 'monotonic' or 'lockstep' (got '" + m + "')");
  }
  if (root.has("lcm")) {
    ConfigMap n = root.child("lcm");
    readLcm(n, c.lcm);
  }
  if (!root.has("can")) root.fail("can", "missing (required: the arm and thruster drive buses)");
  ConfigMap can = root.child("can");
  readCan(can, c.can);
  readCore(root, c);
  readPartners(root, c);
  c.core.num_partners = int(c.partners.size());
  return c;
}

}  // namespace

namespace {
DaemonConfig fromDocument(const YAML::Node& root, const std::string& source, const std::string& base_dir) {
  if (!root || root.IsNull()) throw ConfigError(source + ": <document>: empty configuration");
  return parse(ConfigMap(root, source, ""), base_dir);
}
}  // namespace

DaemonConfig loadDaemonConfigString(const std::string& yaml, const std::string& source,
                                    const std::string& base_dir) {
  return fromDocument(loadYamlString(yaml, source), source, base_dir);
}

DaemonConfig loadDaemonConfig(const std::string& path) {
  return fromDocument(loadYamlFile(path), path, configDirOf(path));
}

}  // namespace uvms::daemon
