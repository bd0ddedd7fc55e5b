// uvmsd configuration through the core reader (uvms/core/config_map.hpp; every key of
// config/uvmsd_single.yaml documented there).
#include "uvms/daemon/config.hpp"

#include <cctype>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "uvms/coop/grasp.hpp"
#include "uvms/coop/link_setup.hpp"
#include "uvms/core/config_map.hpp"
#include "uvms/daemon/auth.hpp"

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

void checkLcmUrl(const ConfigMap& n, const std::string& key, const std::string& url) {
  if (url.find("://") == std::string::npos)
    n.fail(key, "must be an LCM provider URL such as udpm://239.255.76.67:7667?ttl=0 (got '" + url + "')");
}

void readLcm(ConfigMap& n, LcmConfig& l) {
  n.checkKeys({"url", "status_rate_hz", "telemetry_rate_hz", "publish_tasks", "channels"});
  l.url = nonEmpty(n, "url", l.url);
  checkLcmUrl(n, "url", l.url);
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

// One bus of joint drives: can.arm (no arm name: every joint of the model in its order) or can.arms[i].
// Node ids must be unique among the drives of one bus (separate buses may reuse them).
ArmDrivesConfig readArmDrives(ConfigMap& g, bool named, std::map<std::string, std::set<int>>& nodes) {
  ArmDrivesConfig a;
  a.key = g.keyPath("");
  if (!a.key.empty() && a.key.back() == '.') a.key.pop_back();
  a.drives = named ? readGroup(g, {"arm", "joints"}) : readGroup(g, {"joints"});
  if (named) a.arm = required(g, "arm");
  if (!g.has("joints") || !g.raw("joints").IsSequence() || g.raw("joints").size() == 0)
    g.fail("joints", "must be a non-empty list of {name, node_id, counts_per_rad, ...}");
  std::set<int>& used = nodes[a.drives.bus];
  for (ConfigMap& j : g.childList("joints")) {
    j.checkKeys(
        {"name", "node_id", "counts_per_rad", "offset_counts", "velocity_counts_per_rad_s", "max_velocity"});
    JointAxisConfig x;
    x.name = required(j, "name");
    if (!j.has("node_id")) j.fail("node_id", "missing (required)");
    x.node_id = intIn(j, "node_id", 0, 1, 127);
    if (!used.insert(x.node_id).second)
      j.fail("node_id", "duplicate node id " + std::to_string(x.node_id) + " on bus " + a.drives.bus);
    x.counts_per_rad = j.getDouble("counts_per_rad", 0.0);
    if (x.counts_per_rad == 0.0) j.fail("counts_per_rad", "must be non-zero (required)");
    x.offset_counts = j.getDouble("offset_counts", 0.0);
    x.velocity_counts_per_rad_s = j.getDouble("velocity_counts_per_rad_s", 0.0);
    if (x.velocity_counts_per_rad_s == 0.0)
      j.fail("velocity_counts_per_rad_s", "must be non-zero (required)");
    x.max_velocity = nonNegative(j, "max_velocity", 0.0);
    a.joints.push_back(x);
  }
  return a;
}

void readCan(ConfigMap& can, CanConfig& k) {
  can.checkKeys({"arm", "arms", "thrusters", "sdo_timeout_s", "reset_communication", "boot_wait_s",
                 "startup_timeout_s", "master_heartbeat", "bus_off"});
  const std::string bus_off = can.getString("bus_off", "fault");
  if (bus_off != "fault" && bus_off != "hold") can.fail("bus_off", "must be 'fault' or 'hold'");
  k.bus_off_fault = bus_off == "fault";
  if (can.has("master_heartbeat")) {
    ConfigMap hb = can.child("master_heartbeat");
    hb.checkKeys({"node_id", "period_ms", "drive_timeout_ms"});
    k.master_node_id = intIn(hb, "node_id", k.master_node_id, 0, 127);
    k.master_heartbeat_period_ms = intIn(hb, "period_ms", k.master_heartbeat_period_ms, 1, 65535);
    k.drive_consumer_time_ms = intIn(hb, "drive_timeout_ms", k.drive_consumer_time_ms, 1, 65535);
    if (k.master_node_id != 0 && k.drive_consumer_time_ms <= k.master_heartbeat_period_ms)
      hb.fail("drive_timeout_ms", "must exceed period_ms (" + std::to_string(k.master_heartbeat_period_ms) +
                                      " ms): CiA 301 consumer time > producer time");
  }
  k.sdo_timeout_s = positive(can, "sdo_timeout_s", 0.05);
  k.reset_communication = can.getBool("reset_communication", true);
  k.boot_wait_s = nonNegative(can, "boot_wait_s", 1.0);
  k.startup_timeout_s = positive(can, "startup_timeout_s", 5.0);
  std::map<std::string, std::set<int>> nodes;
  if (can.has("arm") && can.has("arms"))
    can.fail("arms", "give either can.arm (one bus for every joint) or can.arms (one bus per arm), not both");
  if (can.has("arm")) {
    ConfigMap arm = can.child("arm");
    k.arms.push_back(readArmDrives(arm, false, nodes));
  } else {
    if (!can.has("arms")) can.fail("arm", "missing (required: can.arm, or can.arms with one bus per arm)");
    if (!can.raw("arms").IsSequence() || can.raw("arms").size() == 0)
      can.fail("arms",
               "must be a non-empty list of {arm, bus, joints, ...}, one per arm of the vehicle file");
    std::set<std::string> names;
    for (ConfigMap& a : can.childList("arms")) {
      k.arms.push_back(readArmDrives(a, true, nodes));
      if (!names.insert(k.arms.back().arm).second)
        a.fail("arm", "arm '" + k.arms.back().arm + "' listed twice");
    }
  }
  if (k.numJoints() > kMaxJoints)
    can.fail(k.arms.size() == 1 ? (can.has("arm") ? "arm.joints" : "arms") : "arms",
             "at most " + std::to_string(kMaxJoints) + " joints in all (got " +
                 std::to_string(k.numJoints()) + ")");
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
      if (!nodes[k.thrusters.bus].insert(int(v)).second)
        thr.fail(key, "duplicate node id " + std::to_string(int(v)) + " on bus " + k.thrusters.bus);
      k.thruster_node_ids.push_back(int(v));
    }
  }
  k.thruster_velocity_counts_per_rad_s = thr.getDouble("velocity_counts_per_rad_s", 1.0);
  if (k.thruster_velocity_counts_per_rad_s == 0.0) thr.fail("velocity_counts_per_rad_s", "must be non-zero");
  if (k.master_node_id != 0)
    for (const auto& [bus, ids] : nodes)
      if (ids.count(k.master_node_id))
        can.fail("master_heartbeat.node_id", "is the master_node_id " + std::to_string(k.master_node_id) +
                                                 " but a drive on " + bus + " has it");
}

// The exchange timing of a daemon on a link: its messages of cycle k cross the network (and the link
// bridge) after the cycle, hence one transport cycle on top of the link's delay.
coop::ExchangeTiming exchangeTimingOf(const DaemonConfig& c) {
  const CooperationConfig& k = c.cooperation;
  return coop::exchangeTiming(k.link, int(k.partners.size()) + 1, c.period(), k.policy.kind,
                              k.estimate_period_s > 0.0, k.delay_tolerance_s, k.exchange_timeout_s,
                              k.exchange_timeout_intervals, 1, c.source + ": cooperation.");
}

// This agent's place in the link's TDMA round and stagger: its rank among the team's ids (every daemon
// and uvms-linkd order the team alike, by id).
int teamIndexOf(const DaemonConfig& c) {
  int index = 0;
  for (int p : c.cooperation.partners)
    if (p < c.agent_id) ++index;
  return index;
}

// The vehicle as one agent of a cooperating team (config/uvmsd_coop.yaml documents every key).
void readCooperation(ConfigMap& n, DaemonConfig& c) {
  n.checkKeys({"object", "law", "policy", "mu0", "mu_length_m", "output_scaling", "vehicle_velocity_max",
               "grasp_yaw_deg", "goal", "partners", "exchange_timeout_s", "fade_time_s", "agreement_delay",
               "position_period_s", "position_timeout_s", "estimate_period_s", "estimate_time_constant_s",
               "link"});
  CooperationConfig& k = c.cooperation;
  k.enabled = true;
  k.object = nonEmpty(n, "object", k.object);
  for (char ch : k.object)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_'))
      n.fail("object", "letters, digits and '_' only (it names the channels COOP_<object>_*)");
  try {
    k.law = coop::parseLaw(nonEmpty(n, "law", coop::lawName(k.law)));
  } catch (const ConfigError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    n.fail("law", e.what());
  }
  try {
    k.policy.kind = coop::parsePolicy(nonEmpty(n, "policy", coop::policyName(k.policy.kind)));
  } catch (const ConfigError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    n.fail("policy", e.what());
  }
  k.policy.mu0 = positive(n, "mu0", k.policy.mu0);
  k.policy.mu_length_m = nonNegative(n, "mu_length_m", k.policy.mu_length_m);
  k.output_scaling = n.getBool("output_scaling", k.output_scaling);
  const Vector vmax = n.getVector("vehicle_velocity_max", 6, k.vehicle_velocity_max);
  for (int i = 0; i < 6; ++i)
    if (!(vmax[i] > 0.0)) n.fail("vehicle_velocity_max", "every entry must be > 0 (m/s x3, rad/s x3)");
  k.vehicle_velocity_max = vmax;
  k.grasp_yaw_deg = n.getDouble("grasp_yaw_deg", 0.0);
  n.checkRange("grasp_yaw_deg", k.grasp_yaw_deg, -360.0, 360.0);
  if (n.has("goal")) {
    k.has_goal = true;
    k.goal = n.getPose("goal", Isometry::Identity());
    if (k.goal.translation().norm() > c.core.max_position)
      n.fail("goal", "farther than feedback.max_position_m from the origin");
  }
  if (!n.has("partners") || !n.raw("partners").IsSequence() || n.raw("partners").size() == 0)
    n.fail("partners", "must be a non-empty list of the other agents' ids");
  const Vector ids = n.getVector("partners", -1, Vector());
  if (ids.size() + 1 > coop::kMaxAgents)
    n.fail("partners", "at most " + std::to_string(coop::kMaxAgents - 1) + " partners");
  std::set<int> seen{c.agent_id};
  for (Eigen::Index i = 0; i < ids.size(); ++i) {
    const std::string key = "partners[" + std::to_string(i) + "]";
    const double v = ids[i];
    if (v != std::floor(v) || v < 0 || v > 32767) n.fail(key, "must be an agent id in [0, 32767]");
    if (!seen.insert(int(v)).second)
      n.fail(key, "duplicate agent id " + std::to_string(int(v)) + " (or our own agent_id)");
    k.partners.push_back(int(v));
  }
  k.exchange_timeout_s = positive(n, "exchange_timeout_s", k.exchange_timeout_s);
  k.fade_time_s = positive(n, "fade_time_s", k.fade_time_s);
  k.agreement_delay = intIn(n, "agreement_delay", k.agreement_delay, 0, coop::kMaxSyncAgreementDelay);
  k.position_period_s = positive(n, "position_period_s", k.position_period_s);
  k.position_timeout_s = positive(n, "position_timeout_s", k.position_timeout_s);
  if (k.exchange_timeout_s < (k.agreement_delay + 1) * c.period())
    n.fail("exchange_timeout_s", "must cover agreement_delay + 1 control periods (" +
                                     fmt((k.agreement_delay + 1) * c.period()) + " s)");
  if (k.position_timeout_s <= k.position_period_s)
    n.fail("position_timeout_s", "must exceed position_period_s");
  k.estimate_period_s = nonNegative(n, "estimate_period_s", k.estimate_period_s);
  k.estimate_time_constant_s = positive(n, "estimate_time_constant_s", k.estimate_time_constant_s);
  if (n.has("link")) {
    ConfigMap l = n.child("link");
    std::vector<std::string> keys(std::begin(coop::kLinkParamKeys), std::end(coop::kLinkParamKeys));
    keys.insert(keys.end(), {"url", "delay_tolerance_s", "exchange_timeout_intervals"});
    l.checkKeys(keys);
    k.has_link = true;
    k.link = coop::readLinkParams(l);
    k.link_url = l.getString("url", "");
    if (!k.link_url.empty()) checkLcmUrl(l, "url", k.link_url);
    k.delay_tolerance_s = positive(l, "delay_tolerance_s", k.delay_tolerance_s);
    k.exchange_timeout_intervals = positive(l, "exchange_timeout_intervals", k.exchange_timeout_intervals);
    if (n.has("agreement_delay"))
      n.fail("agreement_delay",
             "not used with link: the link's profile sets the delay (coop/link_setup.hpp)");
    try {
      (void)exchangeTimingOf(c);
    } catch (const std::invalid_argument& e) {
      l.fail("profile", e.what());
    }
  }
}

void readCore(ConfigMap& root, DaemonConfig& c) {
  CoreConfig& k = c.core;
  k.period = c.period();
  k.bus_off_fault = c.can.bus_off_fault;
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
    n.checkKeys({"joint_margin_rad", "max_position_m", "max_linear_speed", "max_angular_speed",
                 "navigation_max_future_s", "navigation_max_jump_m", "navigation_max_jump_rad"});
    k.joint_margin = nonNegative(n, "joint_margin_rad", k.joint_margin);
    k.max_position = positive(n, "max_position_m", k.max_position);
    k.max_linear_speed = positive(n, "max_linear_speed", k.max_linear_speed);
    k.max_angular_speed = positive(n, "max_angular_speed", k.max_angular_speed);
    k.navigation_max_future = nonNegative(n, "navigation_max_future_s", k.navigation_max_future);
    k.navigation_max_jump_m = positive(n, "navigation_max_jump_m", k.navigation_max_jump_m);
    k.navigation_max_jump_rad = positive(n, "navigation_max_jump_rad", k.navigation_max_jump_rad);
    // A tolerance beyond the timeout would accept a sample that is stale when it becomes current.
    if (k.navigation_max_future > k.navigation_timeout)
      n.fail("navigation_max_future_s",
             "must not exceed timeouts.navigation_s (" + fmt(k.navigation_timeout) + " s)");
    if (k.navigation_max_jump_rad > 3.14159265358979)
      n.fail("navigation_max_jump_rad", "must be at most pi (a larger bound checks nothing)");
  }
}

// security: the key file and the sender ids (uvms/daemon/auth.hpp has the id scheme).
void readSecurity(ConfigMap& n, DaemonConfig& c, const std::string& base_dir) {
  n.checkKeys({"key_file", "state_dir", "tag_bytes", "supervisor_id", "clock_id", "navigation_id"});
  SecurityConfig& k = c.security;
  // The key file is read when uvmsd starts (it is private to the daemon's user; --check-config may run
  // as another user): here only its name.
  k.key_file = required(n, "key_file");
  if (k.key_file[0] != '/') k.key_file = base_dir + "/" + k.key_file;
  if (n.has("state_dir")) {
    k.state_dir = required(n, "state_dir");
    if (k.state_dir[0] != '/') k.state_dir = base_dir + "/" + k.state_dir;
  }
  k.tag_bytes = intIn(n, "tag_bytes", kDefaultTagBytes, kMinTagBytes, kMaxTagBytes);
  const int max_id = 0x7fffffff;
  k.supervisor_id = std::uint32_t(intIn(n, "supervisor_id", int(kSupervisorId), 0, max_id));
  k.clock_id = std::uint32_t(intIn(n, "clock_id", int(kClockId), 0, max_id));
  k.navigation_id = std::uint32_t(intIn(n, "navigation_id", int(kNavigationIdBase) + c.agent_id, 0, max_id));
  const std::uint32_t own = std::uint32_t(c.agent_id);
  const std::pair<const char*, std::uint32_t> ids[] = {
      {"supervisor_id", k.supervisor_id}, {"clock_id", k.clock_id}, {"navigation_id", k.navigation_id}};
  for (const auto& [key, id] : ids) {
    if (id == own) n.fail(key, "equals agent_id, the vehicle's own sender id");
    for (const auto& [other, id2] : ids)
      if (key != other && id == id2) n.fail(key, std::string("equals ") + other);
  }
}

void readOperatingArea(ConfigMap& n, DaemonConfig& c) {
  n.checkKeys({"min", "max"});
  OperatingArea& a = c.operating_area;
  if (!n.has("min") || !n.has("max"))
    n.fail(n.has("min") ? "max" : "min", "missing (required: x, y, z in m)");
  a.min = n.getPosition("min", Vector3::Zero());
  a.max = n.getPosition("max", Vector3::Zero());
  for (int i = 0; i < 3; ++i) {
    if (!(a.min[i] < a.max[i])) n.fail("max", "every entry must exceed the one of min");
    if (std::fabs(a.min[i]) > c.core.max_position || std::fabs(a.max[i]) > c.core.max_position)
      n.fail(std::fabs(a.min[i]) > c.core.max_position ? "min" : "max",
             "farther than feedback.max_position_m from the origin");
  }
  a.enabled = true;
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
                  "feedback", "supervisor", "partners", "cooperation", "security", "operating_area"});
  c.agent_id = intIn(root, "agent_id", 0, 0, 32767);
  c.mission_file = file(root, "mission", base_dir, true);
  c.vehicle_file = file(root, "vehicle", base_dir, false);
  if (root.has("loop")) {
    ConfigMap n = root.child("loop");
    readLoop(n, c);
  }
  if (root.has("clock")) {
    ConfigMap n = root.child("clock");
    n.checkKeys({"mode", "max_tick_step_s"});
    const std::string m = nonEmpty(n, "mode", "monotonic");
    c.max_tick_step_s = positive(n, "max_tick_step_s", c.max_tick_step_s);
    if (c.max_tick_step_s > 60.0) n.fail("max_tick_step_s", "must be at most 60 s");
    if (m == "lockstep")
      c.lockstep = true;
    else if (m == "utc")
      c.utc_clock = true;
    else if (m != "monotonic")
      n.fail("mode", "must be 'monotonic', 'utc' or 'lockstep' (got '" + m + "')");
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
  if (root.has("security")) {
    ConfigMap n = root.child("security");
    readSecurity(n, c, base_dir);
  }
  if (root.has("operating_area")) {
    ConfigMap n = root.child("operating_area");
    readOperatingArea(n, c);
  }
  c.core.num_partners = int(c.partners.size());
  if (root.has("cooperation")) {
    if (!c.partners.empty())
      root.fail("partners",
                "not used with cooperation: partner positions come over the exchange (cooperation.partners)");
    ConfigMap n = root.child("cooperation");
    readCooperation(n, c);
    if (c.cooperation.has_goal && !c.operating_area.contains(c.cooperation.goal.translation().data()))
      n.fail("goal", "outside operating_area");
    if (!c.lockstep && !c.utc_clock)
      root.fail("clock.mode",
                "cooperation needs a time base the vehicles share, so that their exchange slots line up: "
                "'utc' (clocks disciplined before the dive) or 'lockstep' (hardware in the loop)");
  }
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

coop::AgentConfig agentConfig(const DaemonConfig& c, const std::map<std::uint32_t, crypto::KeyBytes>* keys) {
  const CooperationConfig& k = c.cooperation;
  coop::AgentConfig a;
  a.mission_file = c.mission_file;
  a.id = c.agent_id;
  a.partners = k.partners;
  a.object = k.object;
  a.policy = k.policy;
  a.law = k.law;
  a.output_scaling = k.output_scaling;
  a.vehicle_velocity_max = k.vehicle_velocity_max;
  a.has_goal = k.has_goal;
  a.goal = k.goal;
  a.tool_to_object = coop::graspRotation(k.grasp_yaw_deg * 3.14159265358979323846 / 180.0);
  a.period = c.period();
  a.agreement_delay = k.agreement_delay;
  a.exchange_timeout = k.exchange_timeout_s;
  a.transition_time = k.fade_time_s;
  a.position_period = k.position_period_s;
  a.position_timeout = k.position_timeout_s;
  a.estimate_period = k.estimate_period_s;
  a.estimate_time_constant = k.estimate_time_constant_s;
  if (k.has_link) {
    const coop::ExchangeTiming x = exchangeTimingOf(c);
    const int count = int(k.partners.size()) + 1;
    a.schedule = coop::scheduleFor(k.link, teamIndexOf(c), count, c.period());
    coop::applyExchangeTiming(x, a);
    if (x.delayed) {
      // One signed compact packet per transmission: its 32-bit tag (compact_auth.hpp) takes the
      // vehicles' keys from the key file; the LCM trailer is not added to it.
      std::vector<int> team = k.partners;
      team.push_back(c.agent_id);
      for (int id : team) {
        if (!keys) {
          a.keys[std::uint32_t(id)] = crypto::KeyBytes(crypto::kMinKeyBytes, 0x5a);
          continue;
        }
        const auto it = keys->find(std::uint32_t(id));
        if (it == keys->end())
          throw std::invalid_argument(c.security.key_file + ": no key for agent " + std::to_string(id) +
                                      " (cooperation.link signs the compact packets with it)");
        a.keys[std::uint32_t(id)] = it->second;
      }
    }
  }
  return a;
}

DaemonConfig loadDaemonConfig(const std::string& path) {
  return fromDocument(loadYamlFile(path), path, configDirOf(path));
}

}  // namespace uvms::daemon
