#include "uvms/daemon/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

namespace uvms::daemon {
namespace {

struct Reader {
  std::string source;
  std::string base_dir;

  [[noreturn]] void fail(const std::string& key, const std::string& problem) const {
    throw std::invalid_argument(source + ": " + key + ": " + problem);
  }
  void allowOnly(const YAML::Node& n, const std::string& ctx, const std::set<std::string>& keys) const {
    if (!n.IsMap()) fail(ctx.empty() ? "(top level)" : ctx, "must be a mapping");
    for (const auto& kv : n) {
      const std::string k = kv.first.as<std::string>();
      if (!keys.count(k)) {
        std::string allowed;
        for (const auto& a : keys) allowed += (allowed.empty() ? "" : ", ") + a;
        fail(ctx.empty() ? k : ctx + "." + k, "unknown key (allowed: " + allowed + ")");
      }
    }
  }
  static std::string join(const std::string& ctx, const std::string& k) {
    return ctx.empty() ? k : ctx + "." + k;
  }

  double number(const YAML::Node& n, const std::string& key) const {
    if (!n.IsScalar()) fail(key, "must be a number");
    try {
      const double v = n.as<double>();
      if (!std::isfinite(v)) fail(key, "must be finite");
      return v;
    } catch (const YAML::Exception&) {
      fail(key, "must be a number (got '" + n.Scalar() + "')");
    }
  }
  double num(const YAML::Node& parent, const std::string& ctx, const std::string& k, double def) const {
    const YAML::Node n = parent[k];
    return n ? number(n, join(ctx, k)) : def;
  }
  double positive(const YAML::Node& parent, const std::string& ctx, const std::string& k, double def) const {
    const double v = num(parent, ctx, k, def);
    if (!(v > 0.0)) fail(join(ctx, k), "must be > 0 (got " + fmt(v) + ")");
    return v;
  }
  double nonNegative(const YAML::Node& parent, const std::string& ctx, const std::string& k,
                     double def) const {
    const double v = num(parent, ctx, k, def);
    if (v < 0.0) fail(join(ctx, k), "must be >= 0 (got " + fmt(v) + ")");
    return v;
  }
  int integer(const YAML::Node& parent, const std::string& ctx, const std::string& k, int def, int lo,
              int hi) const {
    const YAML::Node n = parent[k];
    if (!n) return def;
    const std::string key = join(ctx, k);
    if (!n.IsScalar()) fail(key, "must be an integer");
    long v = 0;
    try {
      v = n.as<long>();
    } catch (const YAML::Exception&) {
      fail(key, "must be an integer (got '" + n.Scalar() + "')");
    }
    if (v < lo || v > hi)
      fail(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] (got " +
                    std::to_string(v) + ")");
    return int(v);
  }
  bool boolean(const YAML::Node& parent, const std::string& ctx, const std::string& k, bool def) const {
    const YAML::Node n = parent[k];
    if (!n) return def;
    try {
      return n.as<bool>();
    } catch (const YAML::Exception&) {
      fail(join(ctx, k),
           "must be true or false (got '" + (n.IsScalar() ? n.Scalar() : std::string("?")) + "')");
    }
  }
  std::string string(const YAML::Node& parent, const std::string& ctx, const std::string& k,
                     const std::string& def, bool required = false) const {
    const YAML::Node n = parent[k];
    if (!n) {
      if (required) fail(join(ctx, k), "missing (required)");
      return def;
    }
    if (!n.IsScalar()) fail(join(ctx, k), "must be a string");
    const std::string v = n.Scalar();
    if (v.empty()) fail(join(ctx, k), "must not be empty");
    return v;
  }
  std::string file(const YAML::Node& parent, const std::string& ctx, const std::string& k,
                   bool required) const {
    std::string v = string(parent, ctx, k, "", required);
    if (v.empty()) return v;
    if (v[0] != '/') v = base_dir + "/" + v;
    std::ifstream f(v);
    if (!f) fail(join(ctx, k), "cannot open '" + v + "'");
    return v;
  }
  static std::string fmt(double v) {
    std::ostringstream o;
    o << v;
    return o.str();
  }
};

void checkBusUrl(const Reader& r, const std::string& key, const std::string& url) {
  if (url.rfind("socketcan:", 0) == 0) {
    if (url.size() <= 10) r.fail(key, "socketcan URL needs an interface name, e.g. socketcan:vcan0");
    return;
  }
  if (url.rfind("udpmc:", 0) == 0) {
    const std::string rest = url.substr(6);
    const auto colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 >= rest.size())
      r.fail(key, "udpmc URL must be udpmc:GROUP:PORT (got '" + url + "')");
    return;
  }
  r.fail(key, "unknown bus URL '" + url + "' (use socketcan:IFACE or udpmc:GROUP:PORT)");
}

DriveGroupConfig readGroup(const Reader& r, const YAML::Node& n, const std::string& ctx,
                           const std::set<std::string>& extra) {
  std::set<std::string> keys = {"bus", "heartbeat_period_ms", "heartbeat_timeout_s"};
  keys.insert(extra.begin(), extra.end());
  r.allowOnly(n, ctx, keys);
  DriveGroupConfig g;
  g.bus = r.string(n, ctx, "bus", "", true);
  checkBusUrl(r, ctx + ".bus", g.bus);
  g.heartbeat_period_ms = r.integer(n, ctx, "heartbeat_period_ms", 20, 1, 65535);
  g.heartbeat_timeout_s = r.positive(n, ctx, "heartbeat_timeout_s", 0.1);
  if (g.heartbeat_timeout_s * 1000.0 <= g.heartbeat_period_ms)
    r.fail(ctx + ".heartbeat_timeout_s", "must exceed heartbeat_period_ms (" +
                                             std::to_string(g.heartbeat_period_ms) + " ms), got " +
                                             Reader::fmt(g.heartbeat_timeout_s) + " s");
  return g;
}

// One bus of joint drives: can.arm (arm name not allowed: every joint of the model) or can.arms[i].
ArmDrivesConfig readArmDrives(const Reader& r, const YAML::Node& n, const std::string& ctx, bool named,
                              std::map<std::string, std::set<int>>& nodes) {
  ArmDrivesConfig g;
  g.key = ctx;
  g.drives = named ? readGroup(r, n, ctx, {"arm", "joints"}) : readGroup(r, n, ctx, {"joints"});
  if (named) g.arm = r.string(n, ctx, "arm", "", true);
  const YAML::Node joints = n["joints"];
  const std::string jkey = ctx + ".joints";
  if (!joints || !joints.IsSequence() || joints.size() == 0)
    r.fail(jkey, "must be a non-empty list of {name, node_id, counts_per_rad, ...}");
  std::set<int>& used = nodes[g.drives.bus];
  for (std::size_t i = 0; i < joints.size(); ++i) {
    const std::string jctx = jkey + "[" + std::to_string(i) + "]";
    const YAML::Node j = joints[i];
    r.allowOnly(
        j, jctx,
        {"name", "node_id", "counts_per_rad", "offset_counts", "velocity_counts_per_rad_s", "max_velocity"});
    JointAxisConfig a;
    a.name = r.string(j, jctx, "name", "", true);
    a.node_id = r.integer(j, jctx, "node_id", 0, 1, 127);
    if (!j["node_id"]) r.fail(jctx + ".node_id", "missing (required)");
    if (!used.insert(a.node_id).second)
      r.fail(jctx + ".node_id", "duplicate node id " + std::to_string(a.node_id) + " on bus " + g.drives.bus);
    a.counts_per_rad = r.num(j, jctx, "counts_per_rad", 0.0);
    if (a.counts_per_rad == 0.0) r.fail(jctx + ".counts_per_rad", "must be non-zero (required)");
    a.offset_counts = r.num(j, jctx, "offset_counts", 0.0);
    a.velocity_counts_per_rad_s = r.num(j, jctx, "velocity_counts_per_rad_s", 0.0);
    if (a.velocity_counts_per_rad_s == 0.0)
      r.fail(jctx + ".velocity_counts_per_rad_s", "must be non-zero (required)");
    a.max_velocity = r.nonNegative(j, jctx, "max_velocity", 0.0);
    g.joints.push_back(a);
  }
  return g;
}

DaemonConfig parse(const YAML::Node& root, const Reader& r) {
  DaemonConfig c;
  c.source = r.source;
  r.allowOnly(root, "",
              {"agent_id", "mission", "vehicle", "loop", "clock", "lcm", "can", "timeouts", "hold",
               "feedback", "supervisor", "partners"});
  c.agent_id = r.integer(root, "", "agent_id", 0, 0, 32767);
  c.mission_file = r.file(root, "", "mission", true);
  c.vehicle_file = r.file(root, "", "vehicle", false);

  if (const YAML::Node n = root["loop"]) {
    r.allowOnly(n, "loop", {"rate_hz", "realtime"});
    c.rate_hz = r.positive(n, "loop", "rate_hz", 100.0);
    if (c.rate_hz > 10000.0) r.fail("loop.rate_hz", "must be <= 10000 (got " + Reader::fmt(c.rate_hz) + ")");
    if (const YAML::Node rt = n["realtime"]) {
      r.allowOnly(rt, "loop.realtime", {"sched_fifo", "priority", "lock_memory", "cpu"});
      c.realtime.sched_fifo = r.boolean(rt, "loop.realtime", "sched_fifo", true);
      c.realtime.priority = r.integer(rt, "loop.realtime", "priority", 80, 1, 99);
      c.realtime.lock_memory = r.boolean(rt, "loop.realtime", "lock_memory", true);
      c.realtime.cpu = r.integer(rt, "loop.realtime", "cpu", -1, -1, 1023);
    }
  }
  if (const YAML::Node n = root["clock"]) {
    r.allowOnly(n, "clock", {"mode"});
    const std::string m = r.string(n, "clock", "mode", "monotonic");
    if (m == "lockstep")
      c.lockstep = true;
    else if (m != "monotonic")
      r.fail("clock.mode", "must be 'monotonic' or 'lockstep' (got '" + m + "')");
  }
  if (const YAML::Node n = root["lcm"]) {
    r.allowOnly(n, "lcm", {"url", "status_rate_hz", "telemetry_rate_hz", "publish_tasks", "channels"});
    c.lcm.url = r.string(n, "lcm", "url", c.lcm.url);
    if (c.lcm.url.find("://") == std::string::npos)
      r.fail("lcm.url",
             "must be an LCM provider URL such as udpm://239.255.76.67:7667?ttl=0 (got '" + c.lcm.url + "')");
    c.lcm.status_rate_hz = r.positive(n, "lcm", "status_rate_hz", 10.0);
    c.lcm.telemetry_rate_hz = r.nonNegative(n, "lcm", "telemetry_rate_hz", 0.0);
    c.lcm.publish_tasks = r.boolean(n, "lcm", "publish_tasks", true);
    if (const YAML::Node ch = n["channels"]) {
      r.allowOnly(
          ch, "lcm.channels",
          {"supervisor", "navigation", "status", "faults", "state", "tasks", "action", "clock", "clock_ack"});
      LcmChannels& k = c.lcm.channels;
      k.supervisor = r.string(ch, "lcm.channels", "supervisor", k.supervisor);
      k.navigation = r.string(ch, "lcm.channels", "navigation", k.navigation);
      k.status = r.string(ch, "lcm.channels", "status", k.status);
      k.faults = r.string(ch, "lcm.channels", "faults", k.faults);
      k.state = r.string(ch, "lcm.channels", "state", k.state);
      k.tasks = r.string(ch, "lcm.channels", "tasks", k.tasks);
      k.action = r.string(ch, "lcm.channels", "action", k.action);
      k.clock = r.string(ch, "lcm.channels", "clock", k.clock);
      k.clock_ack = r.string(ch, "lcm.channels", "clock_ack", k.clock_ack);
    }
  }
  const YAML::Node can = root["can"];
  if (!can) r.fail("can", "missing (required: the arm and thruster drive buses)");
  r.allowOnly(can, "can",
              {"arm", "arms", "thrusters", "sdo_timeout_s", "reset_communication", "boot_wait_s",
               "startup_timeout_s"});
  c.can.sdo_timeout_s = r.positive(can, "can", "sdo_timeout_s", 0.05);
  c.can.reset_communication = r.boolean(can, "can", "reset_communication", true);
  c.can.boot_wait_s = r.nonNegative(can, "can", "boot_wait_s", 1.0);
  c.can.startup_timeout_s = r.positive(can, "can", "startup_timeout_s", 5.0);
  // Node ids must be unique among the drives of one bus (separate buses may reuse them).
  std::map<std::string, std::set<int>> nodes;
  const YAML::Node arm = can["arm"], arms = can["arms"];
  if (arm && arms)
    r.fail("can.arms",
           "give either can.arm (one bus for every joint) or can.arms (one bus per arm), not both");
  if (arm) {
    c.can.arms.push_back(readArmDrives(r, arm, "can.arm", false, nodes));
  } else {
    if (!arms) r.fail("can.arm", "missing (required: can.arm, or can.arms with one bus per arm)");
    if (!arms.IsSequence() || arms.size() == 0)
      r.fail("can.arms",
             "must be a non-empty list of {arm, bus, joints, ...}, one per arm of the vehicle file");
    std::set<std::string> names;
    for (std::size_t i = 0; i < arms.size(); ++i) {
      const std::string ctx = "can.arms[" + std::to_string(i) + "]";
      c.can.arms.push_back(readArmDrives(r, arms[i], ctx, true, nodes));
      if (!names.insert(c.can.arms.back().arm).second)
        r.fail(ctx + ".arm", "arm '" + c.can.arms.back().arm + "' listed twice");
    }
  }
  if (c.can.numJoints() > kMaxJoints)
    r.fail(c.can.arms.size() == 1 ? c.can.arms[0].key + ".joints" : "can.arms",
           "at most " + std::to_string(kMaxJoints) + " joints in all (got " +
               std::to_string(c.can.numJoints()) + ")");
  const YAML::Node thr = can["thrusters"];
  if (!thr) r.fail("can.thrusters", "missing (required; node ids come from the vehicle file's thrusters)");
  c.can.thrusters = readGroup(r, thr, "can.thrusters", {"velocity_counts_per_rad_s", "node_ids"});
  if (const YAML::Node ids = thr["node_ids"]) {
    if (!ids.IsSequence()) r.fail("can.thrusters.node_ids", "must be a list of CANopen node ids (1..127)");
    for (std::size_t i = 0; i < ids.size(); ++i) {
      const std::string key = "can.thrusters.node_ids[" + std::to_string(i) + "]";
      const double v = r.number(ids[i], key);
      if (v != std::floor(v) || v < 1 || v > 127) r.fail(key, "must be an integer in [1, 127]");
      if (!nodes[c.can.thrusters.bus].insert(int(v)).second)
        r.fail(key, "duplicate node id " + std::to_string(int(v)) + " on bus " + c.can.thrusters.bus);
      c.can.thruster_node_ids.push_back(int(v));
    }
  }
  c.can.thruster_velocity_counts_per_rad_s = r.num(thr, "can.thrusters", "velocity_counts_per_rad_s", 1.0);
  if (c.can.thruster_velocity_counts_per_rad_s == 0.0)
    r.fail("can.thrusters.velocity_counts_per_rad_s", "must be non-zero");

  CoreConfig& k = c.core;
  k.period = c.period();
  if (const YAML::Node n = root["timeouts"]) {
    r.allowOnly(n, "timeouts", {"navigation_s", "supervisor_s", "startup_s"});
    k.navigation_timeout = r.positive(n, "timeouts", "navigation_s", k.navigation_timeout);
    k.supervisor_timeout = r.positive(n, "timeouts", "supervisor_s", k.supervisor_timeout);
    k.startup_timeout = r.positive(n, "timeouts", "startup_s", k.startup_timeout);
  }
  if (k.navigation_timeout < c.period())
    r.fail("timeouts.navigation_s",
           "must be at least one control period (" + Reader::fmt(c.period()) + " s)");
  if (const YAML::Node n = root["supervisor"]) {
    r.allowOnly(n, "supervisor", {"required", "auto_run"});
    k.require_supervisor = r.boolean(n, "supervisor", "required", true);
    k.auto_run = r.boolean(n, "supervisor", "auto_run", false);
  }
  if (const YAML::Node n = root["hold"]) {
    r.allowOnly(n, "hold", {"position_gain", "orientation_gain", "max_linear_speed", "max_angular_speed"});
    k.hold.position_gain = r.nonNegative(n, "hold", "position_gain", k.hold.position_gain);
    k.hold.orientation_gain = r.nonNegative(n, "hold", "orientation_gain", k.hold.orientation_gain);
    k.hold.max_linear_speed = r.positive(n, "hold", "max_linear_speed", k.hold.max_linear_speed);
    k.hold.max_angular_speed = r.positive(n, "hold", "max_angular_speed", k.hold.max_angular_speed);
  }
  if (const YAML::Node n = root["feedback"]) {
    r.allowOnly(n, "feedback",
                {"joint_margin_rad", "max_position_m", "max_linear_speed", "max_angular_speed"});
    k.joint_margin = r.nonNegative(n, "feedback", "joint_margin_rad", k.joint_margin);
    k.max_position = r.positive(n, "feedback", "max_position_m", k.max_position);
    k.max_linear_speed = r.positive(n, "feedback", "max_linear_speed", k.max_linear_speed);
    k.max_angular_speed = r.positive(n, "feedback", "max_angular_speed", k.max_angular_speed);
  }
  if (const YAML::Node ps = root["partners"]) {
    if (!ps.IsSequence()) r.fail("partners", "must be a list of {agent_id, channel}");
    if (ps.size() > std::size_t(kMaxPartnerAgents))
      r.fail("partners", "at most " + std::to_string(kMaxPartnerAgents) + " partners");
    std::set<int> ids{c.agent_id};
    for (std::size_t i = 0; i < ps.size(); ++i) {
      const std::string ctx = "partners[" + std::to_string(i) + "]";
      r.allowOnly(ps[i], ctx, {"agent_id", "channel"});
      PartnerConfig p;
      if (!ps[i]["agent_id"]) r.fail(ctx + ".agent_id", "missing (required)");
      p.agent_id = r.integer(ps[i], ctx, "agent_id", 0, 0, 32767);
      if (!ids.insert(p.agent_id).second)
        r.fail(ctx + ".agent_id", "duplicate agent id " + std::to_string(p.agent_id) + " (or our own)");
      p.channel = r.string(ps[i], ctx, "channel", "", true);
      if (p.channel == c.lcm.channels.state)
        r.fail(ctx + ".channel", "is our own state channel '" + p.channel + "' (lcm.channels.state)");
      c.partners.push_back(p);
    }
  }
  c.core.num_partners = int(c.partners.size());
  return c;
}

std::string dirOf(const std::string& path) {
  const auto s = path.find_last_of('/');
  return s == std::string::npos ? std::string(".") : path.substr(0, s);
}

}  // namespace

DaemonConfig loadDaemonConfigString(const std::string& yaml, const std::string& source,
                                    const std::string& base_dir) {
  Reader r{source, base_dir};
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(source + ": (yaml): " + e.what());
  }
  if (!root || root.IsNull()) throw std::invalid_argument(source + ": (top level): empty configuration");
  try {
    return parse(root, r);
  } catch (const YAML::Exception& e) {
    throw std::invalid_argument(source + ": (yaml): " + e.what());
  }
}

DaemonConfig loadDaemonConfig(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::invalid_argument(path + ": cannot open the configuration file");
  std::stringstream ss;
  ss << f.rdbuf();
  return loadDaemonConfigString(ss.str(), path, dirOf(path));
}

}  // namespace uvms::daemon
