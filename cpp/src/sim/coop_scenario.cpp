#include "uvms/sim/coop_scenario.hpp"

#include <lcm/eventlog.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "uvms/coop/compact.hpp"
#include "uvms/coop/grasp.hpp"
#include "uvms/coop/link_model.hpp"
#include "uvms/coop/link_setup.hpp"
#include "uvms/model/lie.hpp"
#include "uvms/sim/mission.hpp"
#include "uvms/sim/telemetry.hpp"
#include "uvms/tasks/config.hpp"

namespace uvms::sim {

using coop::AgentConfig;
using coop::AgentCycle;
using coop::CoopAgent;
using coop::LcmBus;
using coop::LcmLink;
using coop::ModelLink;
using coop::ModelMedium;
using coop::PolicyKind;

namespace {

constexpr double kPi = 3.14159265358979323846;

std::string resolve(const std::string& base, const std::string& rel) {
  namespace fs = std::filesystem;
  fs::path p(rel);
  if (p.is_absolute()) return p.string();
  return (fs::path(base).parent_path() / p).lexically_normal().string();
}

}  // namespace

ScenarioConfig loadScenario(const std::string& path) {
  using tasks::ConfigMap;
  ConfigMap root(tasks::loadYamlFile(path), path, "");
  ScenarioConfig c;
  c.file = path;
  c.agent_config = resolve(path, root.requireString("agent_config"));
  if (!std::filesystem::exists(c.agent_config))
    root.fail("agent_config", "file '" + c.agent_config + "' does not exist");
  c.object = root.getString("object", "OBJ");
  const std::string pol = root.getString("policy", "weighted");
  try {
    c.policy.kind = coop::parsePolicy(pol);
  } catch (const std::invalid_argument& e) {
    root.fail("policy", e.what());
  }
  c.policy.mu0 = root.getDouble("mu0", 1e-3);
  root.checkPositive("mu0", c.policy.mu0);
  c.policy.mu_length_m = root.getDouble("mu_length_m", 0.0);
  root.checkNonNegative("mu_length_m", c.policy.mu_length_m);
  const std::string law = root.getString("law", coop::lawName(c.law));
  try {
    c.law = coop::parseLaw(law);
  } catch (const std::invalid_argument& e) {
    root.fail("law", e.what());
  }
  c.output_scaling = root.getBool("output_scaling", true);
  c.position_period = root.getDouble("position_period", c.position_period);
  root.checkPositive("position_period", c.position_period);
  c.position_timeout = root.getDouble("position_timeout", c.position_timeout);
  root.checkPositive("position_timeout", c.position_timeout);
  c.extrapolate_positions = root.getBool("extrapolate_positions", c.extrapolate_positions);
  c.rigid_object = root.getBool("rigid_object", c.rigid_object);
  c.exchange_timeout = root.getDouble("exchange_timeout", c.exchange_timeout);
  root.checkPositive("exchange_timeout", c.exchange_timeout);
  c.transition_time = root.getDouble("transition_time", c.transition_time);
  root.checkNonNegative("transition_time", c.transition_time);
  c.estimate_period = root.getDouble("estimate_period", c.estimate_period);
  root.checkNonNegative("estimate_period", c.estimate_period);
  c.estimate_time_constant = root.getDouble("estimate_time_constant", c.estimate_time_constant);
  root.checkPositive("estimate_time_constant", c.estimate_time_constant);
  c.predict_partners = root.getBool("predict_partners", c.predict_partners);
  c.exchange_timeout_intervals = root.getDouble("exchange_timeout_intervals", c.exchange_timeout_intervals);
  root.checkPositive("exchange_timeout_intervals", c.exchange_timeout_intervals);
  c.delay_tolerance_s = root.getDouble("delay_tolerance_s", c.delay_tolerance_s);
  root.checkPositive("delay_tolerance_s", c.delay_tolerance_s);
  const Vector vmax = root.getVector("vehicle_velocity_max", 6, c.vehicle_velocity_max);
  for (int i = 0; i < 6; ++i)
    if (!(vmax(i) > 0.0) || !std::isfinite(vmax(i)))
      root.fail("vehicle_velocity_max", "every entry must be > 0");
  c.vehicle_velocity_max = vmax;
  c.dt = root.getDouble("dt", 0.01);
  root.checkPositive("dt", c.dt);
  c.duration = root.getDouble("duration", 150.0);
  root.checkPositive("duration", c.duration);
  c.object_start = root.getPose("object_start", Isometry::Identity());
  c.goal = root.getPose("goal", Isometry::Identity());
  c.goal_tolerance_m = root.getDouble("goal_tolerance_m", 0.01);
  root.checkPositive("goal_tolerance_m", c.goal_tolerance_m);
  c.goal_tolerance_rad = root.getDouble("goal_tolerance_rad", 0.01);
  root.checkPositive("goal_tolerance_rad", c.goal_tolerance_rad);
  if (root.has("link")) {
    // link: {type: memq|model, profile, <model keys>}: the profile gives the defaults, every other key
    // overrides one (link_model.hpp; config/README.md, "Inter-vehicle link").
    ConfigMap l = root.child("link");
    c.link = l.getString("type", l.has("profile") ? "model" : "memq");
    if (c.link != "memq" && c.link != "model") l.fail("type", "must be memq or model (got '" + c.link + "')");
    if (c.link == "memq") {
      for (const char* k : coop::kLinkParamKeys)
        if (l.has(k)) l.fail(k, "applies to type: model only (memq is the in-process LCM transport)");
    } else {
      c.link_model = coop::readLinkParams(l);
    }
    l.finish();
  }
  auto list = root.childList("agents");
  if (list.size() < 2) root.fail("agents", "at least two agents are needed");
  if (static_cast<int>(list.size()) > coop::kMaxAgents)
    root.fail("agents", "at most " + std::to_string(coop::kMaxAgents) + " agents");
  for (auto& a : list) {
    ScenarioAgent sa;
    sa.id = a.requireInt("id");
    if (sa.id < 0 || sa.id > 32767) a.fail("id", "must be in 0..32767");
    for (const auto& o : c.agents)
      if (o.id == sa.id) a.fail("id", "duplicate agent id " + std::to_string(sa.id));
    sa.grasp_yaw_deg = a.getDouble("grasp_yaw_deg", 0.0);
    sa.nav_position_bias_m = a.getVector("nav_position_bias_m", 3, Vector::Zero(3));
    sa.nav_position_drift_mps = a.getVector("nav_position_drift_mps", 3, Vector::Zero(3));
    if (!sa.nav_position_bias_m.allFinite() || sa.nav_position_bias_m.norm() > 10.0)
      a.fail("nav_position_bias_m", "must be finite and at most 10 m long");
    if (!sa.nav_position_drift_mps.allFinite() || sa.nav_position_drift_mps.norm() > 0.1)
      a.fail("nav_position_drift_mps", "must be finite and at most 0.1 m/s long");
    a.finish();
    c.agents.push_back(sa);
  }
  root.finish();
  return c;
}

CoopScenario::CoopScenario(const ScenarioConfig& cfgIn, const ScenarioOptions& opt) : cfg_(cfgIn), opt_(opt) {
  const std::string where = "coop scenario '" + cfg_.file + "': ";
  if (opt.agents >= 0) {
    if (opt.agents < 2 || opt.agents > static_cast<int>(cfg_.agents.size()))
      throw std::invalid_argument(where + "agents: " + std::to_string(opt.agents) +
                                  " requested, the file defines " + std::to_string(cfg_.agents.size()) +
                                  " (at least 2)");
    cfg_.agents.resize(static_cast<std::size_t>(opt.agents));
  }
  if (!opt.policy.empty()) cfg_.policy.kind = coop::parsePolicy(opt.policy);
  if (!opt.law.empty()) cfg_.law = coop::parseLaw(opt.law);
  if (opt.dt > 0.0) cfg_.dt = opt.dt;
  if (opt.duration > 0.0) cfg_.duration = opt.duration;
  if (!opt.link_profile.empty()) {
    cfg_.link = "model";
    cfg_.link_model = coop::linkProfile(opt.link_profile);
  }
  coop::LinkOverrides over;
  over.latency_s = opt.link_latency_s;
  over.loss = opt.link_loss;
  over.bitrate_bps = opt.link_bitrate_bps;
  over.seed = opt.link_seed;
  if (over.any() && cfg_.link == "memq")
    throw std::invalid_argument(where + "link: latency, loss, bit rate and seed need a link-model profile");
  if (cfg_.link != "memq")
    cfg_.link_model = coop::applyOverrides(cfg_.link_model, over, cfg_.policy.kind, where);
  if (!(std::isfinite(cfg_.dt) && cfg_.dt > 0.0 && std::isfinite(cfg_.duration) && cfg_.duration > 0.0))
    throw std::invalid_argument(where + "dt and duration must be finite and > 0");
  goal_ = opt.has_goal ? opt.goal : cfg_.goal;
  if (!goal_.matrix().allFinite()) throw std::invalid_argument(where + "goal is not finite");
  const int N = static_cast<int>(cfg_.agents.size());

  // Exchange timing from the link (link_setup.hpp): synchronous (the paper) on LCM memq:// or a model
  // link without delay and rate limit; otherwise the delayed exchange (agent.hpp).
  const bool modelLink = cfg_.link != "memq";
  const coop::LinkParams lp = modelLink ? cfg_.link_model : coop::linkProfile("ideal");  // memq: same cycle
  timing_ = coop::exchangeTiming(lp, N, cfg_.dt, cfg_.policy.kind, cfg_.estimate_period > 0.0,
                                 cfg_.delay_tolerance_s, cfg_.exchange_timeout,
                                 cfg_.exchange_timeout_intervals, 0, where);
  if (opt.link_paced) cfg_.duration = coop::linkPacedDuration(cfg_.duration, timing_.stale_gain);
  total_ = static_cast<int>(std::llround(cfg_.duration / cfg_.dt));
  if (total_ < 1) throw std::invalid_argument(where + "duration shorter than one cycle");
  if (total_ > 100000000) throw std::invalid_argument(where + "duration / dt exceeds 1e8 cycles");

  // Agents: each its own controller; its vehicle starts where its arm at q0 holds the object grasped
  // at the object start pose rotated by grasp_yaw about the object z axis.
  for (int i = 0; i < N; ++i) {
    AgentConfig ac;
    ac.mission_file = cfg_.agent_config;
    ac.id = cfg_.agents[static_cast<std::size_t>(i)].id;
    for (int j = 0; j < N; ++j)
      if (j != i) ac.partners.push_back(cfg_.agents[static_cast<std::size_t>(j)].id);
    ac.object = cfg_.object;
    ac.policy = cfg_.policy;
    ac.output_scaling = cfg_.output_scaling;
    ac.law = cfg_.law;
    ac.vehicle_velocity_max = cfg_.vehicle_velocity_max;
    ac.has_goal = true;
    ac.goal = goal_;
    ac.tool_to_object =
        coop::graspRotation(cfg_.agents[static_cast<std::size_t>(i)].grasp_yaw_deg * kPi / 180.0);
    // slot = step index; synchronous (algorithm.md 8.2) or delayed (agent.hpp).
    ac.period = cfg_.dt;
    coop::applyExchangeTiming(timing_, ac);
    ac.predict_partners = cfg_.predict_partners;
    if (modelLink) ac.schedule = coop::scheduleFor(lp, i, N, cfg_.dt);
    if (timing_.delayed) {
      // One process, no secret to keep: every agent's key is generated from its id (the packets carry
      // real tags, so sizes, air time and the receivers' checks are those of the vehicles).
      for (const ScenarioAgent& sa : cfg_.agents) {
        crypto::KeyBytes key(32);
        for (std::size_t b = 0; b < key.size(); ++b)
          key[b] = static_cast<uint8_t>((sa.id * 97 + static_cast<int>(b) * 31 + 7) & 0xff);
        ac.keys[static_cast<uint32_t>(sa.id)] = key;
      }
    }
    ac.estimate_period = cfg_.estimate_period;
    ac.estimate_time_constant = cfg_.estimate_time_constant;
    ac.transition_time = cfg_.transition_time;
    ac.position_period = cfg_.position_period;
    ac.position_timeout = cfg_.position_timeout;
    ac.extrapolate_positions = cfg_.extrapolate_positions;
    agents_.push_back(std::make_unique<CoopAgent>(ac));
    states_.push_back(coop::graspStartState(agents_.back()->model(), cfg_.object_start, ac.tool_to_object));
    kin_.emplace_back(agents_.back()->model());
    toolToObject_.push_back(ac.tool_to_object);
  }
  measured_ = states_;
  stretch_.assign(static_cast<std::size_t>(N * N), Vector3::Zero());
  holdCycles_.assign(static_cast<std::size_t>(N), 0);
  // Bounds for the metrics, from the parsed tasks (as the controller uses them): the tilt bound of the
  // horizontal-attitude task (none: no bound, +inf); d_m of the vehicle-distance task is latched in the
  // first cycles and read in record(). Inequality tasks are the safety rows of the metrics.
  tiltMax_ = std::numeric_limits<double>::infinity();
  safetyTasks_.resize(static_cast<std::size_t>(N));
  for (int i = 0; i < N; ++i) {
    const control::Controller& c = agents_[static_cast<std::size_t>(i)]->controller();
    for (int k = 0; k < c.numTasks(); ++k) {
      if (c.task(k).kind() == tasks::TaskKind::Inequality)
        safetyTasks_[static_cast<std::size_t>(i)].push_back(k);
      if (i == 0 && c.task(k).type() == "horizontal_attitude")
        tiltMax_ = std::min(tiltMax_, c.task(k).rowBound(0));
    }
  }
  met_.vvd_min_distance_m = 0.0;

  // Links: bytes only.
  if (cfg_.link == "memq") {
    bus_ = std::make_unique<LcmBus>("memq://");
    for (int i = 0; i < N; ++i) links_.push_back(std::make_unique<LcmLink>(*bus_, 64 * coop::kMaxAgents));
  } else {
    try {
      medium_ = std::make_unique<ModelMedium>(cfg_.link_model, N, cfg_.dt);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(where + "link: " + e.what());
    }
    for (int i = 0; i < N; ++i) links_.push_back(std::make_unique<ModelLink>(*medium_, i));
  }

  // Records.
  t_ = Vector::Zero(total_);
  rec_.resize(static_cast<std::size_t>(N));
  prevYdot_.resize(static_cast<std::size_t>(N));
  lastAbove1cm_.assign(static_cast<std::size_t>(N), -1);
  speedSum_.assign(static_cast<std::size_t>(N), 0.0);
  refSpeedSum_.assign(static_cast<std::size_t>(N), 0.0);
  met_.agent.resize(static_cast<std::size_t>(N));
  for (int i = 0; i < N; ++i) {
    AgentRecords& r = rec_[static_cast<std::size_t>(i)];
    const int nq = agents_[static_cast<std::size_t>(i)]->model().nq();
    r.id = agents_[static_cast<std::size_t>(i)]->id();
    r.q.setZero(nq, total_);
    r.qdot.setZero(nq, total_);
    r.vehicle_position.setZero(3, total_);
    r.vehicle_velocity.setZero(6, total_);
    r.object_position.setZero(3, total_);
    r.position_error.setZero(3, total_);
    r.orientation_error.setZero(3, total_);
    r.xstar.setZero(6, total_);
    r.xc.setZero(6, total_);
    r.realised.setZero(6, total_);
    r.mu.setZero(total_);
    r.scale.setZero(total_);
    r.tilt.setZero(total_);
    r.partners_fresh.setZero(total_);
    r.status.setZero(total_);
    r.partner_positions.setZero(total_);
    r.mode.setZero(total_);
    r.fade.setZero(total_);
    r.true_object_position.setZero(3, total_);
    AgentMetrics& am = met_.agent[static_cast<std::size_t>(i)];
    am.id = r.id;
    const control::Controller& c = agents_[static_cast<std::size_t>(i)]->controller();
    for (int k : safetyTasks_[static_cast<std::size_t>(i)])
      am.final_safety_activations.emplace_back(c.task(k).name(), Vector::Zero(c.task(k).rows()));
    prevYdot_[static_cast<std::size_t>(i)] =
        Vector::Zero(agents_[static_cast<std::size_t>(i)]->model().dof());
  }

  // Logs: one telemetry log per agent and one of the exchanged messages while running, merged into
  // log_path (time order) by finishLog().
  if (!opt_.log_path.empty()) {
    for (int i = 0; i < N; ++i) {
      const CoopAgent& a = *agents_[static_cast<std::size_t>(i)];
      const control::Controller& c = a.controller();
      sim::TelemetryLayout lay;
      lay.agentId = a.id();
      lay.channelSuffix = true;
      lay.armDof.push_back(a.model().arm(0).joints);
      lay.toolEstimates = 0;
      for (int k = 0; k < c.numLevels(); ++k) lay.levels.push_back(c.levelName(k));
      for (int k = 0; k < c.numTasks(); ++k)
        lay.tasks.push_back({c.task(k).name(), c.task(k).type(), c.levelName(c.taskLevel(k)),
                             c.task(k).rows(), c.task(k).kind() == tasks::TaskKind::Inequality});
      const std::string p = opt_.log_path + ".agent" + std::to_string(a.id()) + ".part";
      tlogPaths_.push_back(p);
      tlogs_.push_back(std::make_unique<sim::TelemetryLog>(p, lay));
      auto& m = tlogs_.back()->mission;
      m.scenario = "coop";
      m.config_file = cfg_.file;
      m.dt = cfg_.dt;
      m.duration = cfg_.duration;
      sim::toPose(goal_, m.goal);
      sim::toPose(cfg_.object_start, m.start_tool_pose);
      m.goal_tolerance_m = cfg_.goal_tolerance_m;
      m.goal_tolerance_rad = cfg_.goal_tolerance_rad;
      m.tilt_max_rad = tiltMax_;
      const UvmsModel& model = a.model();
      const Vector qmin = model.qMin(), qmax = model.qMax(), vm = model.qdotMax();
      for (int j = 0; j < model.nq(); ++j) {
        m.joint_names[static_cast<std::size_t>(j)] = model.arm(0).joint_names[static_cast<std::size_t>(j)];
        m.q_min[static_cast<std::size_t>(j)] = qmin(j);
        m.q_max[static_cast<std::size_t>(j)] = qmax(j);
        m.qdot_max[static_cast<std::size_t>(j)] = vm(j);
      }
      for (int k = 0; k < c.numActions(); ++k) m.action_names.push_back(c.actionName(k));
      if (!ok(tlogs_.back()->writeMission(0))) throw std::runtime_error(where + "cannot write the log " + p);
      tlogs_.back()->action.transition_enabled = true;
      tlogs_.back()->action.transition_duration = c.transitionTime();
    }
    exLogPath_ = opt_.log_path + ".exchange.part";
    exLog_ = lcm_eventlog_create(exLogPath_.c_str(), "w");
    if (exLog_ == nullptr) throw std::runtime_error(where + "cannot open the log " + exLogPath_);
  }
}

CoopScenario::~CoopScenario() {
  try {
    finishLog();
  } catch (...) {
  }
}

void CoopScenario::logMessage(const char* channel, const uint8_t* data, int size, double t) noexcept {
  if (exLog_ == nullptr || size <= 0) return;
  lcm_eventlog_event_t ev;
  ev.eventnum = exLogged_++;
  ev.timestamp = static_cast<int64_t>(std::llround(t * 1e6));
  ev.channellen = static_cast<int32_t>(std::strlen(channel));
  ev.datalen = size;
  ev.channel = const_cast<char*>(channel);
  ev.data = const_cast<uint8_t*>(data);
  lcm_eventlog_write_event(static_cast<lcm_eventlog_t*>(exLog_), &ev);
}

Status CoopScenario::step() noexcept {
  if (done()) return Status::InvalidArgument;
  const int N = numAgents();
  const double t = static_cast<double>(k_) * cfg_.dt;
  Status first = Status::Ok;
  auto note = [&first](Status s) {
    if (ok(first) && !ok(s)) first = s;
  };
  const auto slot = static_cast<int32_t>(k_);
  for (int i = 0; i < N; ++i) {
    const auto ui = static_cast<std::size_t>(i);
    const ScenarioAgent& sa = cfg_.agents[ui];
    measured_[ui] = states_[ui];  // same sizes: no allocation
    measured_[ui].wTv.translation() += sa.nav_position_bias_m + sa.nav_position_drift_mps * t;
    note(agents_[ui]->optimise(t, measured_[ui], slot));
  }
  for (int i = 0; i < N; ++i) {
    CoopAgent& a = *agents_[static_cast<std::size_t>(i)];
    coop::Link& l = *links_[static_cast<std::size_t>(i)];
    if (ok(a.sendProposal(l, t)))
      logMessage(a.exchange().twistChannel().c_str(), a.exchange().proposalBytes(),
                 a.exchange().proposalSize(), t);
    // The partners' vehicle-distance task gets this position only through the link (no oracle).
    const uint64_t sent = l.counters().sent;
    if (ok(a.sendPosition(l, t)) && l.counters().sent > sent)
      logMessage(a.exchange().positionChannel().c_str(), a.exchange().positionBytes(),
                 a.exchange().positionSize(), t);
    const uint64_t sentBefore = l.counters().sent;
    if (ok(a.sendEstimate(l, t)) && l.counters().sent > sentBefore)
      logMessage(a.exchange().estimateChannel().c_str(), a.exchange().estimateBytes(),
                 a.exchange().estimateSize(), t);
  }
  for (int i = 0; i < N; ++i)
    agents_[static_cast<std::size_t>(i)]->receive(*links_[static_cast<std::size_t>(i)], t);
  for (int i = 0; i < N; ++i) note(agents_[static_cast<std::size_t>(i)]->coordinate());
  for (int i = 0; i < N; ++i) {
    CoopAgent& a = *agents_[static_cast<std::size_t>(i)];
    coop::Link& l = *links_[static_cast<std::size_t>(i)];
    const uint64_t sent = l.counters().sent;
    if (!ok(a.sendScale(l, t)) || l.counters().sent == sent) continue;
    if (a.config().compact) {
      logMessage(a.exchange().packetChannel().c_str(), a.exchange().packetBytes(), a.exchange().packetSize(),
                 t);
      continue;
    }
    // Delayed exchange: the proposal went out in this step as well.
    if (l.counters().sent > sent + 1)
      logMessage(a.exchange().twistChannel().c_str(), a.exchange().proposalBytes(),
                 a.exchange().proposalSize(), t);
    logMessage(a.exchange().scaleChannel().c_str(), a.exchange().scaleBytes(), a.exchange().scaleSize(), t);
  }
  for (int i = 0; i < N; ++i)
    agents_[static_cast<std::size_t>(i)]->receive(*links_[static_cast<std::size_t>(i)], t);
  for (int i = 0; i < N; ++i) note(agents_[static_cast<std::size_t>(i)]->finish());
  t_(k_) = t;
  record(first);
  finishMetrics();
  if (!tlogs_.empty()) logCycle();
  for (int i = 0; i < N; ++i) {
    const CoopAgent& a = *agents_[static_cast<std::size_t>(i)];
    note(integrate(a.model(), states_[static_cast<std::size_t>(i)], a.last().ydot, cfg_.dt));
  }
  if (cfg_.rigid_object) holdRigidObject();
  ++k_;
  return first;
}

// The carried object is rigid and the grasps are stiff (the closed chain of the paper's section IV):
// after every kinematic step the vehicles, the compliant part of the chain, are placed so that each arm
// holds the one object, at the mean of the poses the arms would put it at (mean position, chordal mean
// rotation). Without it each agent integrates its own kinematics and the grasp frames drift apart by
// the integration error (4.7 mm over the shipped two-vehicle transport), which no rigid object allows.
// The hardware-in-the-loop fleet closes the chain the same way (uvms.hil.fleet), so simulation and HIL
// model the same object.
void CoopScenario::holdRigidObject() noexcept {
  const std::size_t N = agents_.size();
  Vector3 p = Vector3::Zero();
  Matrix3 R = Matrix3::Zero();
  for (std::size_t i = 0; i < N; ++i) {
    if (!ok(updateKinematics(agents_[i]->model(), states_[i], kin_[i]))) return;  // keep the free step
    const Isometry wTo = kin_[i].arm[0].wTt * toolToObject_[i];
    p += wTo.translation();
    R += wTo.linear();
  }
  Isometry obj = Isometry::Identity();
  obj.translation() = p / static_cast<double>(N);
  obj.linear() = orthonormalize(R / static_cast<double>(N));
  for (std::size_t i = 0; i < N; ++i) {
    // wTv' = wTo (tool_to_object)^-1 wTt^-1 wTv: the vehicle moved rigidly with its arm's grasp.
    const Isometry vTt = states_[i].wTv.inverse() * kin_[i].arm[0].wTt;
    states_[i].wTv = obj * toolToObject_[i].inverse() * vTt.inverse();
    states_[i].wTv.linear() = orthonormalize(states_[i].wTv.linear());
  }
}

int CoopScenario::run(int max_steps) noexcept {
  int n = 0;
  while (!done() && (max_steps < 0 || n < max_steps)) {
    step();
    ++n;
  }
  return n;
}

void CoopScenario::record(Status s) noexcept {
  const int N = numAgents();
  const int k = k_;
  if (!ok(s)) ++met_.failed_cycles;
  for (int i = 0; i < N; ++i) {
    const CoopAgent& a = *agents_[static_cast<std::size_t>(i)];
    const AgentCycle& c = a.last();
    const UvmsState& st = states_[static_cast<std::size_t>(i)];
    AgentRecords& r = rec_[static_cast<std::size_t>(i)];
    r.q.col(k) = st.q;
    r.qdot.col(k) = c.qdot;
    r.vehicle_position.col(k) = st.wTv.translation();
    r.vehicle_velocity.col(k) = c.v;
    r.object_position.col(k) = c.object_pose.translation();
    const Vector6 e = cartesianError(c.object_pose, goal_);
    r.position_error.col(k) = e.head<3>();
    r.orientation_error.col(k) = e.tail<3>();
    r.xstar.col(k) = c.xstar;
    r.xc.col(k) = c.xc;
    r.realised.col(k) = c.realised_twist;
    r.mu(k) = c.mu;
    r.scale(k) = c.scale;
    r.tilt(k) = sim::MissionRunner::tiltOf(st.wTv);
    r.partners_fresh(k) = c.partners_fresh;
    r.status(k) = static_cast<int>(c.status);
    r.partner_positions(k) = c.partner_positions;
    r.mode(k) = static_cast<int>(c.mode);
    r.fade(k) = c.fade;
    // The navigation error shifts the own estimate by the vehicle's position error (a rigid translation).
    const ScenarioAgent& sa = cfg_.agents[static_cast<std::size_t>(i)];
    r.true_object_position.col(k) =
        c.own_object_pose.translation() - sa.nav_position_bias_m - sa.nav_position_drift_mps * t_(k);
    if (c.mode == coop::CoopMode::HoldingObject) ++holdCycles_[static_cast<std::size_t>(i)];
    recordAgentMetrics(i);
    if (t_(k) >= 2.0 - 1e-9) met_.max_tilt_after_2s_rad = std::max(met_.max_tilt_after_2s_rad, r.tilt(k));
    const UvmsModel& m = a.model();
    const Vector& qmin = m.arm(0).q_min;
    const Vector& qmax = m.arm(0).q_max;
    for (int j = 0; j < m.nq(); ++j)
      met_.min_joint_margin_rad =
          std::min(met_.min_joint_margin_rad, std::min(st.q(j) - qmin(j), qmax(j) - st.q(j)));
    met_.min_scale = std::min(met_.min_scale, c.scale);
    if (k > 0)
      met_.max_ydot_step =
          std::max(met_.max_ydot_step, (c.ydot - prevYdot_[static_cast<std::size_t>(i)]).norm());
    prevYdot_[static_cast<std::size_t>(i)] = c.ydot;
    for (int j = i + 1; j < N; ++j) {
      const AgentCycle& cj = agents_[static_cast<std::size_t>(j)]->last();
      met_.max_object_twist_mismatch =
          std::max(met_.max_object_twist_mismatch, (c.realised_twist - cj.realised_twist).norm());
      met_.max_estimate_drift_m = std::max(
          met_.max_estimate_drift_m, (c.object_pose.translation() - cj.object_pose.translation()).norm());
      met_.max_estimate_drift_rad = std::max(
          met_.max_estimate_drift_rad, versorLemma(c.object_pose.linear(), cj.object_pose.linear()).norm());
      met_.final_estimate_disagreement_m =
          (c.object_pose.translation() - cj.object_pose.translation()).norm();
      met_.final_estimate_disagreement_rad =
          versorLemma(c.object_pose.linear(), cj.object_pose.linear()).norm();
      Vector3& stretch = stretch_[static_cast<std::size_t>(i * N + j)];
      stretch += (c.realised_twist.head<3>() - cj.realised_twist.head<3>()) * cfg_.dt;
      met_.max_object_stretch_m = std::max(met_.max_object_stretch_m, stretch.norm());
      met_.min_vehicle_distance_m =
          std::min(met_.min_vehicle_distance_m,
                   (st.wTv.translation() - states_[static_cast<std::size_t>(j)].wTv.translation()).norm());
    }
  }
  if (cfg_.policy.kind == PolicyKind::Projected) {
    const auto& h = agents_[0]->coordinator().halves();
    for (int i = 0; i < h.cols(); ++i)
      for (int j = i + 1; j < h.cols(); ++j)
        met_.max_halves_mismatch = std::max(met_.max_halves_mismatch, (h.col(i) - h.col(j)).norm());
  }
  const Vector6& xc = agents_[0]->last().xc;
  if (k > 0) met_.max_xc_step = std::max(met_.max_xc_step, (xc - prevXc_).norm());
  prevXc_ = xc;
}

// Per-agent figures of AgentMetrics (definitions in coop_scenario.hpp), updated every cycle.
void CoopScenario::recordAgentMetrics(int i) noexcept {
  const auto ui = static_cast<std::size_t>(i);
  const int k = k_;
  const CoopAgent& a = *agents_[ui];
  const AgentCycle& c = a.last();
  const control::Controller& ctl = a.controller();
  const AgentRecords& r = rec_[ui];
  AgentMetrics& am = met_.agent[ui];
  if (r.position_error.col(k).norm() >= 0.01) lastAbove1cm_[ui] = k;
  speedSum_[ui] += c.realised_twist.head<3>().norm();
  refSpeedSum_[ui] += c.xref.head<3>().norm();
  am.max_tilt_rad = std::max(am.max_tilt_rad, r.tilt(k));
  const UvmsModel& m = a.model();
  const Vector& qmin = m.arm(0).q_min;
  const Vector& qmax = m.arm(0).q_max;
  for (int j = 0; j < m.nq(); ++j)
    am.min_joint_margin_rad =
        std::min(am.min_joint_margin_rad, std::min(r.q(j, k) - qmin(j), qmax(j) - r.q(j, k)));
  const Vector& aT = ctl.levelTransition();
  std::size_t n = 0;
  for (int ti : safetyTasks_[ui]) {
    const tasks::TaskOutput& o = ctl.taskOutput(ti);
    const double levelA = aT(ctl.taskLevel(ti));
    Vector& fin = am.final_safety_activations[n++].second;
    for (int row = 0; row < o.activation.size(); ++row) {
      const double act = o.activation(row) * levelA;
      fin(row) = act;
      const double ref = o.reference(row);
      if (act < 0.5 || ref == 0.0) continue;
      const double against = -(ref > 0.0 ? 1.0 : -1.0) * o.J.row(row).dot(c.ydot);
      if (against > am.max_safety_row_violation) {
        am.max_safety_row_violation = against;
        am.violation_task = ti;
        am.violation_row = row;
        am.violation_t = t_(k);
      }
    }
    // d_m of the vehicle-distance task, latched when the first partner position arrived.
    if (ctl.task(ti).partnerSlots() > 0)
      for (int row = 0; row < o.activation.size(); ++row) {
        const double dm = ctl.task(ti).rowBound(row);
        if (std::isfinite(dm) && (met_.vvd_min_distance_m <= 0.0 || dm < met_.vvd_min_distance_m))
          met_.vvd_min_distance_m = dm;
      }
  }
}

void CoopScenario::finishMetrics() noexcept {
  const int last = k_;
  for (int i = 0; i < numAgents(); ++i) {
    const auto ui = static_cast<std::size_t>(i);
    AgentMetrics& am = met_.agent[ui];
    const AgentRecords& r = rec_[ui];
    am.final_position_error_m = r.position_error.col(last).norm();
    am.final_orientation_error_rad = r.orientation_error.col(last).norm();
    // Position bias only: the true object has the own estimate's orientation.
    am.true_final_position_error_m = (goal_.translation() - r.true_object_position.col(last)).norm();
    am.true_final_orientation_error_rad =
        versorLemma(agents_[ui]->last().own_object_pose.linear(), goal_.linear()).norm();
    am.time_in_hold_s = static_cast<double>(holdCycles_[ui]) * cfg_.dt;
    am.bytes_sent = static_cast<int64_t>(links_[ui]->counters().bytes_sent);
    const int above = lastAbove1cm_[ui];
    am.time_to_1cm_s = above == last ? std::numeric_limits<double>::quiet_NaN() : t_(above + 1);
    const double steps = static_cast<double>(last + 1);
    am.mean_speed_mps = speedSum_[ui] / steps;
    am.mean_ref_speed_mps = refSpeedSum_[ui] / steps;
    am.speed_ratio = am.mean_ref_speed_mps > 0.0 ? am.mean_speed_mps / am.mean_ref_speed_mps
                                                 : std::numeric_limits<double>::quiet_NaN();
  }
}

void CoopScenario::logCycle() noexcept {
  const int k = k_;
  for (int i = 0; i < numAgents(); ++i) {
    const CoopAgent& a = *agents_[static_cast<std::size_t>(i)];
    const control::Controller& c = a.controller();
    const AgentRecords& r = rec_[static_cast<std::size_t>(i)];
    sim::TelemetryLog& L = *tlogs_[static_cast<std::size_t>(i)];
    auto& v = L.vehicle;
    const UvmsState& st = states_[static_cast<std::size_t>(i)];
    for (int j = 0; j < a.model().nq(); ++j) {
      v.q[static_cast<std::size_t>(j)] = st.q(j);
      v.qdot[static_cast<std::size_t>(j)] = r.qdot(j, k);
    }
    uvms_msgs::pose_t p;
    sim::toPose(st.wTv, p);
    v.vehicle_pose = p;
    sim::toPose(a.last().object_pose, p);
    v.tool_pose = p;
    for (int j = 0; j < 3; ++j) {
      v.goal_position_error[j] = r.position_error(j, k);
      v.goal_orientation_error[j] = r.orientation_error(j, k);
    }
    for (int j = 0; j < 6; ++j) {
      v.vehicle_velocity[j] = r.vehicle_velocity(j, k);
      v.tool_twist[j] = r.realised(j, k);
    }
    v.constraint_residual = 0.0;
    v.status = static_cast<int8_t>(r.status(k));
    auto& ts = L.tasks;
    const Vector& aT = c.levelTransition();
    for (int ti = 0; ti < c.numTasks(); ++ti) {
      auto& e = ts.tasks[static_cast<std::size_t>(ti)];
      const tasks::TaskOutput& o = c.taskOutput(ti);
      for (int row = 0; row < e.rows; ++row) {
        e.activation[static_cast<std::size_t>(row)] = o.activation(row);
        e.reference[static_cast<std::size_t>(row)] = o.reference(row);
        e.error[static_cast<std::size_t>(row)] = o.error(row);
        e.value[static_cast<std::size_t>(row)] = o.value(row);
        e.velocity[static_cast<std::size_t>(row)] = o.J.row(row).dot(a.last().ydot);
      }
      e.level_activation = aT(c.taskLevel(ti));
    }
    auto& ac = L.action;
    const int cur = c.currentAction();
    L.setActionNames(cur >= 0 ? c.actionName(cur) : "", "");
    ac.action_index = static_cast<int16_t>(cur);
    ac.switch_time = c.lastSwitchTime();
    ac.in_transition = c.inTransition();
    for (int l = 0; l < ac.n_levels; ++l) ac.level_activation[static_cast<std::size_t>(l)] = aT(l);
    L.writeCycle(static_cast<int64_t>(std::llround(t_(k) * 1e6)), t_(k));
  }
}

void CoopScenario::finishLog() {
  if (logFinished_ || opt_.log_path.empty()) return;
  logFinished_ = true;
  for (auto& l : tlogs_) l->flush();
  tlogs_.clear();  // closes the files
  if (exLog_ != nullptr) lcm_eventlog_destroy(static_cast<lcm_eventlog_t*>(exLog_));
  exLog_ = nullptr;
  // k-way merge by timestamp (ties: agents in order, then the exchange log).
  std::vector<std::string> parts = tlogPaths_;
  parts.push_back(exLogPath_);
  std::vector<lcm_eventlog_t*> in;
  std::vector<lcm_eventlog_event_t*> head;
  for (const auto& p : parts) {
    lcm_eventlog_t* l = lcm_eventlog_create(p.c_str(), "r");
    if (l == nullptr) throw std::runtime_error("coop scenario: cannot reopen log part " + p);
    in.push_back(l);
    head.push_back(lcm_eventlog_read_next_event(l));
  }
  lcm_eventlog_t* out = lcm_eventlog_create(opt_.log_path.c_str(), "w");
  if (out == nullptr) throw std::runtime_error("coop scenario: cannot open the log " + opt_.log_path);
  int64_t n = 0;
  for (;;) {
    int best = -1;
    for (std::size_t i = 0; i < head.size(); ++i)
      if (head[i] != nullptr &&
          (best < 0 || head[i]->timestamp < head[static_cast<std::size_t>(best)]->timestamp))
        best = static_cast<int>(i);
    if (best < 0) break;
    lcm_eventlog_event_t* ev = head[static_cast<std::size_t>(best)];
    ev->eventnum = n++;
    lcm_eventlog_write_event(out, ev);
    lcm_eventlog_free_event(ev);
    head[static_cast<std::size_t>(best)] = lcm_eventlog_read_next_event(in[static_cast<std::size_t>(best)]);
  }
  lcm_eventlog_destroy(out);
  for (auto* l : in) lcm_eventlog_destroy(l);
  for (const auto& p : parts) std::remove(p.c_str());
}

}  // namespace uvms::sim
