// Acceptance of the shipped cooperative scenarios: algorithm.md section 10 checks 16-21 for two and
// three vehicles (goal (8, 5, 1) m, R_x(30 deg), T = 150 s, dt = 0.01 s).
#include <gtest/gtest.h>
#include <lcm/eventlog.h>

#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "support/alloc_counter.hpp"
#include "support/temp_path.hpp"
#include "uvms/coop/link_model.hpp"
#include "uvms/sim/coop_scenario.hpp"

using namespace uvms;
using namespace uvms::coop;
using namespace uvms::sim;

namespace {

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

struct Outcome {
  ScenarioMetrics m;
  std::vector<double> ep, eo;
  uint64_t rejected = 0, held = 0, missing = 0;
  int steps = 0;
  double tiltBound = 0.0;
  double dm = 0.0;
};

Outcome runScenario(const std::string& file, const std::string& policy, double dt = -1.0,
                    double duration = -1.0, const std::string& log = "", const std::string& law = "") {
  ScenarioOptions o;
  o.policy = policy;
  o.law = law;
  o.dt = dt;
  o.duration = duration;
  o.log_path = log;
  CoopScenario s(loadScenario(cfg(file)), o);
  s.run();
  s.finishLog();
  Outcome out;
  out.m = s.metrics();
  out.steps = s.stepsDone();
  out.tiltBound = s.tiltBound();
  for (int i = 0; i < s.numAgents(); ++i) {
    const AgentRecords& r = s.records(i);
    out.ep.push_back(r.position_error.col(s.stepsDone() - 1).norm());
    out.eo.push_back(r.orientation_error.col(s.stepsDone() - 1).norm());
    const ExchangeCounters& c = s.agent(i).exchange().counters();
    out.rejected += c.rejected();
    out.held += c.held + c.scale_held;
    out.missing += c.missing + c.scale_missing;
  }
  return out;
}

void expectAcceptance(const Outcome& o, const std::string& what) {
  SCOPED_TRACE(what);
  for (std::size_t i = 0; i < o.ep.size(); ++i) {
    EXPECT_LE(o.ep[i], 0.01) << "agent index " << i;  // check 16, own estimate
    EXPECT_LE(o.eo[i], 0.01) << "agent index " << i;
  }
  EXPECT_LE(o.m.max_object_twist_mismatch, 1e-9);  // check 17
  EXPECT_LE(o.m.max_estimate_drift_m, 0.01);
  EXPECT_GE(o.m.min_vehicle_distance_m, o.m.vvd_min_distance_m - 0.05);  // check 18
  EXPECT_LE(o.m.max_tilt_after_2s_rad, o.tiltBound + 0.02);
  EXPECT_GT(o.m.min_joint_margin_rad, 0.05 - 0.02);  // soft bound 0.05 inside, overshoot <= 0.02
  EXPECT_EQ(o.m.failed_cycles, 0);
  EXPECT_EQ(o.rejected, 0u);
  EXPECT_EQ(o.held, 0u);  // synchronous exchange: every packet of every cycle arrived in time
  EXPECT_EQ(o.missing, 0u);
}

}  // namespace

TEST(CoopScenario, TwoVehiclesWeightedChecks16to18) {
  const Outcome o = runScenario("coop_2.yaml", "weighted");
  EXPECT_EQ(o.steps, 15000);
  expectAcceptance(o, "2 vehicles, weighted");
  std::printf(
      "[coop_2 weighted] err a %.4g m / %.4g rad, b %.4g m / %.4g rad, mismatch %.3g, drift %.4g m, "
      "dmin %.3f (d_m %.3f), tilt %.3f, margin %.3f\n",
      o.ep[0], o.eo[0], o.ep[1], o.eo[1], o.m.max_object_twist_mismatch, o.m.max_estimate_drift_m,
      o.m.min_vehicle_distance_m, o.m.vvd_min_distance_m, o.m.max_tilt_after_2s_rad,
      o.m.min_joint_margin_rad);
}

TEST(CoopScenario, TwoVehiclesBothLaws) {
  // Each law on the 2-vehicle weighted run (the shipped default law is also run by the tests above).
  for (const char* law : {"paper", "constrained"}) {
    const Outcome o = runScenario("coop_2.yaml", "weighted", -1.0, -1.0, "", law);
    expectAcceptance(o, std::string("2 vehicles, weighted, law ") + law);
    std::printf(
        "[coop_2 weighted %s] err a %.4g m / %.4g rad, b %.4g m / %.4g rad, mismatch %.3g, drift %.4g m, "
        "worst violation %.3g / %.3g\n",
        law, o.ep[0], o.eo[0], o.ep[1], o.eo[1], o.m.max_object_twist_mismatch, o.m.max_estimate_drift_m,
        o.m.agent[0].max_safety_row_violation, o.m.agent[1].max_safety_row_violation);
    // The per-agent figures agree with the records they summarise.
    for (std::size_t i = 0; i < 2; ++i) {
      const AgentMetrics& am = o.m.agent[i];
      EXPECT_DOUBLE_EQ(am.final_position_error_m, o.ep[i]);
      EXPECT_LE(am.time_to_1cm_s, 150.0);
      EXPECT_GT(am.time_to_1cm_s, 10.0);  // 9.7 m at <= 0.25 m/s takes > 38 s
      EXPECT_GT(am.speed_ratio, 0.3);
      EXPECT_LE(am.speed_ratio, 1.0 + 1e-9);
      EXPECT_GE(am.min_joint_margin_rad, o.m.min_joint_margin_rad);
      EXPECT_EQ(am.final_safety_activations.size(), 4u);  // JL, MAN, HA, VVD
    }
  }
}

TEST(CoopScenario, TwoVehiclesMeanAndProjected) {
  for (const char* pol : {"mean", "projected"}) {
    const Outcome o = runScenario("coop_2.yaml", pol);
    expectAcceptance(o, std::string("2 vehicles, ") + pol);
    std::printf("[coop_2 %s] err a %.4g m / %.4g rad, b %.4g m / %.4g rad, mismatch %.3g, drift %.4g m\n",
                pol, o.ep[0], o.eo[0], o.ep[1], o.eo[1], o.m.max_object_twist_mismatch,
                o.m.max_estimate_drift_m);
    if (std::string(pol) == "projected") {
      EXPECT_LE(o.m.max_halves_mismatch, 1e-9);  // check 20 in the run
    }
  }
}

TEST(CoopScenario, ThreeVehiclesChecks16to18) {
  for (const char* pol : {"weighted", "mean", "projected"}) {
    const Outcome o = runScenario("coop_3.yaml", pol);
    expectAcceptance(o, std::string("3 vehicles, ") + pol);
    std::printf(
        "[coop_3 %s] err %.4g/%.4g/%.4g m, %.4g/%.4g/%.4g rad, mismatch %.3g, drift %.4g m, dmin %.3f "
        "(d_m %.3f), tilt %.3f\n",
        pol, o.ep[0], o.ep[1], o.ep[2], o.eo[0], o.eo[1], o.eo[2], o.m.max_object_twist_mismatch,
        o.m.max_estimate_drift_m, o.m.min_vehicle_distance_m, o.m.vvd_min_distance_m,
        o.m.max_tilt_after_2s_rad);
  }
}

TEST(CoopScenario, Check21ContinuityHalvesWithDt) {
  for (const char* file : {"coop_2.yaml", "coop_3.yaml"}) {
    const Outcome a = runScenario(file, "weighted", 0.01, 10.0);
    const Outcome b = runScenario(file, "weighted", 0.005, 10.0);
    const double ry = b.m.max_ydot_step / a.m.max_ydot_step;
    const double rx = b.m.max_xc_step / a.m.max_xc_step;
    std::printf("[%s] max |dydot| %.4g -> %.4g (ratio %.3f), max |dxc| %.4g -> %.4g (ratio %.3f)\n", file,
                a.m.max_ydot_step, b.m.max_ydot_step, ry, a.m.max_xc_step, b.m.max_xc_step, rx);
    EXPECT_NEAR(ry, 0.5, 0.1) << file;
    EXPECT_NEAR(rx, 0.5, 0.1) << file;
  }
}

TEST(CoopScenario, DeterministicAndLogHoldsEveryAgentAndMessage) {
  const std::string log = uvms::testing::tempPath("coop_scenario_test.lcm");
  std::remove(log.c_str());
  const Outcome a = runScenario("coop_3.yaml", "weighted", 0.01, 3.0, log);
  const Outcome b = runScenario("coop_3.yaml", "weighted", 0.01, 3.0);
  EXPECT_EQ(a.ep, b.ep);
  EXPECT_EQ(a.m.max_object_twist_mismatch, b.m.max_object_twist_mismatch);
  // The log: every agent's telemetry each cycle and every exchanged message, in time order.
  lcm_eventlog_t* l = lcm_eventlog_create(log.c_str(), "r");
  ASSERT_NE(l, nullptr);
  std::map<std::string, int> count;
  std::map<std::string, int> sizes;
  int64_t lastT = -1;
  bool ordered = true;
  for (lcm_eventlog_event_t* ev = lcm_eventlog_read_next_event(l); ev != nullptr;
       ev = lcm_eventlog_read_next_event(l)) {
    const std::string ch(ev->channel, static_cast<std::size_t>(ev->channellen));
    ++count[ch];
    sizes[ch] = ev->datalen;
    ordered = ordered && ev->timestamp >= lastT;
    lastT = ev->timestamp;
    lcm_eventlog_free_event(ev);
  }
  lcm_eventlog_destroy(l);
  std::remove(log.c_str());
  EXPECT_TRUE(ordered);
  for (int id : {1, 2, 3}) {
    EXPECT_EQ(count["UVMS_STATE_" + std::to_string(id)], 300);
    EXPECT_EQ(count["UVMS_TASKS_" + std::to_string(id)], 300);
    EXPECT_EQ(count["UVMS_ACTION_" + std::to_string(id)], 300);
    EXPECT_EQ(count["UVMS_MISSION_" + std::to_string(id)], 1);
  }
  EXPECT_EQ(count["COOP_BAR_TWIST_MU"], 3 * 300);
  EXPECT_EQ(count["COOP_BAR_SCALE"], 3 * 300);
  EXPECT_EQ(count["COOP_BAR_POS"], 3 * 300);  // every cycle (position_period = dt)
  EXPECT_EQ(sizes["COOP_BAR_TWIST_MU"], 70);
  EXPECT_EQ(sizes["COOP_BAR_SCALE"], 22);
  EXPECT_EQ(sizes["COOP_BAR_POS"], 46);
}

TEST(CoopScenario, VehicleDistanceUsesThePositionsFromTheLink) {
  // No oracle: the vehicle-distance task sees a partner only once its position message arrived (from
  // the second cycle on), and the partner positions it uses are the ones sent, not the current states.
  ScenarioConfig sc = loadScenario(cfg("coop_3.yaml"));
  sc.position_period = 0.5;
  sc.extrapolate_positions = false;  // held: the test compares the position sent
  ScenarioOptions o;
  o.duration = 2.0;
  CoopScenario s(sc, o);
  // agent index 1's position at t = 0 as its navigation reports it (sent then)
  const Vector3 sent1 = s.state(1).wTv.translation() + sc.agents[1].nav_position_bias_m;
  s.run(1);
  EXPECT_EQ(s.agent(0).last().partner_positions, 0);
  EXPECT_EQ(s.agent(0).controller().context().num_partners, 2);
  EXPECT_TRUE(s.agent(0).controller().context().partner_missing[0]);
  s.run(30);
  const control::Controller& c = s.agent(0).controller();
  EXPECT_EQ(s.agent(0).last().partner_positions, 2);
  EXPECT_FALSE(c.context().partner_missing[0]);
  EXPECT_EQ(c.context().partner_position[0], sent1);  // held until the next message at 0.5 s
  EXPECT_NE(s.state(1).wTv.translation() + sc.agents[1].nav_position_bias_m, sent1);  // moved since
  EXPECT_GT(s.agent(0).exchange().counters().positions_accepted, 0u);
  EXPECT_GT(s.metrics().vvd_min_distance_m, 1.0);  // latched d_m = 0.6 d(0)
  // The position messages count in the link's bytes.
  EXPECT_GE(s.link(0).counters().bytes_sent, static_cast<uint64_t>(31 * (70 + 22) + 46));
}

TEST(CoopScenario, RigidObjectHoldsTheGraspsTogether) {
  // With the rigid object (the shipped default) every agent's own object estimate is the same frame in
  // every cycle; without it each agent integrates its own kinematics and the grasp frames drift apart
  // (so the closure is what makes them agree, and this test can fail).
  ScenarioOptions o;
  o.duration = 20.0;
  ScenarioConfig rigid = loadScenario(cfg("coop_2.yaml"));
  ASSERT_TRUE(rigid.rigid_object);
  for (auto& a : rigid.agents) a.nav_position_bias_m.setZero();  // perfect navigation: the closure alone
  CoopScenario a(rigid, o);
  a.run();
  ScenarioConfig loose = rigid;
  loose.rigid_object = false;
  CoopScenario b(loose, o);
  b.run();
  std::printf("[rigid object] estimate drift %.3g m / %.3g rad; free kinematics %.3g m / %.3g rad\n",
              a.metrics().max_estimate_drift_m, a.metrics().max_estimate_drift_rad,
              b.metrics().max_estimate_drift_m, b.metrics().max_estimate_drift_rad);
  EXPECT_LE(a.metrics().max_estimate_drift_m, 1e-9);
  EXPECT_LE(a.metrics().max_estimate_drift_rad, 1e-9);
  EXPECT_GT(b.metrics().max_estimate_drift_m, 1e-4);
  // The closure moves the vehicles by the integration error only: no step in the commands.
  EXPECT_LE(a.metrics().max_ydot_step, b.metrics().max_ydot_step * 1.05 + 1e-6);
  EXPECT_LE(a.metrics().max_object_twist_mismatch, 1e-9);
}

TEST(CoopScenario, SharedEstimateRemovesTheNavigationDisagreement) {
  // The shipped navigation errors (a few mm per vehicle): each agent steers its own estimate, so without
  // sharing the agents end half their disagreement off the goal by their own estimates; with the shared
  // estimate they converge to one estimate and reach the goal by it, without a step in the common
  // velocity (the correction is a first-order filter).
  ScenarioConfig shared = loadScenario(cfg("coop_2.yaml"));
  ASSERT_GT(shared.estimate_period, 0.0);
  ScenarioConfig alone = shared;
  alone.estimate_period = 0.0;
  const Vector3 disagreement = shared.agents[0].nav_position_bias_m - shared.agents[1].nav_position_bias_m;
  ASSERT_GT(disagreement.norm(), 0.005);
  CoopScenario a(shared), b(alone);
  a.run();
  b.run();
  const ScenarioMetrics &ma = a.metrics(), &mb = b.metrics();
  std::printf(
      "[shared estimate] final errors %.3g / %.3g mm, disagreement %.3g mm; alone %.3g / %.3g mm, %.3g mm\n",
      ma.agent[0].final_position_error_m * 1e3, ma.agent[1].final_position_error_m * 1e3,
      ma.final_estimate_disagreement_m * 1e3, mb.agent[0].final_position_error_m * 1e3,
      mb.agent[1].final_position_error_m * 1e3, mb.final_estimate_disagreement_m * 1e3);
  for (int i = 0; i < 2; ++i) {
    EXPECT_LE(ma.agent[static_cast<std::size_t>(i)].final_position_error_m, 0.5e-3);
    EXPECT_LE(ma.agent[static_cast<std::size_t>(i)].final_orientation_error_rad, 0.5e-3);
    EXPECT_GT(mb.agent[static_cast<std::size_t>(i)].final_position_error_m, 0.4 * disagreement.norm());
  }
  EXPECT_LE(ma.final_estimate_disagreement_m, 0.5e-3);
  EXPECT_NEAR(mb.final_estimate_disagreement_m, disagreement.norm(), 1e-6);
  EXPECT_LE(ma.max_xc_step, mb.max_xc_step * 1.05 + 1e-6);
  EXPECT_LE(ma.max_ydot_step, mb.max_ydot_step * 1.05 + 1e-6);
  EXPECT_LE(ma.max_object_twist_mismatch, 1e-9);  // still one common velocity, realised exactly
  EXPECT_EQ(ma.failed_cycles, 0);
}

TEST(CoopScenario, DelayedExchangeAgreesInEveryCycle) {
  // Half a second of latency: the agents combine the proposals and scales of slot k - 51, which every
  // agent has, so all apply the same common velocity in every cycle (no object stretch) and reach the goal;
  // the team starts in the object hold and fades in once everybody has spoken. Predicted partner
  // proposals (each carried forward by the change of the own object reference) are measured against it:
  // they depend on the own estimate, so they differ between agents while the estimates converge.
  ScenarioConfig sc = loadScenario(cfg("coop_2.yaml"));
  ASSERT_FALSE(sc.predict_partners);
  sc.link = "model";
  sc.link_model.latency_s = 0.5;
  ScenarioConfig predicted = sc;
  predicted.predict_partners = true;
  CoopScenario a(sc), b(predicted);
  ASSERT_EQ(a.agreementDelay(), 51);
  a.run();
  b.run();
  const ScenarioMetrics &ma = a.metrics(), &mb = b.metrics();
  for (const auto* m : {&ma, &mb})
    std::printf(
        "[delay 0.5 s] %s: final %.3g / %.3g mm, stretch %.3g mm, hold %.3g s, 1 cm at %.2f s, speed "
        "ratio %.3f\n",
        m == &ma ? "held" : "predicted", m->agent[0].final_position_error_m * 1e3,
        m->agent[1].final_position_error_m * 1e3, m->max_object_stretch_m * 1e3, m->agent[0].time_in_hold_s,
        m->agent[0].time_to_1cm_s, m->agent[0].speed_ratio);
  EXPECT_EQ(ma.failed_cycles, 0);
  EXPECT_LE(ma.max_object_twist_mismatch, 1e-9);
  EXPECT_LE(ma.max_object_stretch_m, 1e-9);
  for (const AgentMetrics& am : ma.agent) {
    EXPECT_LE(am.final_position_error_m, 0.5e-3);
    EXPECT_LE(am.final_orientation_error_rad, 0.5e-3);
    // Until the first message of the partner arrived, and the fade-in it starts is announced ahead.
    EXPECT_NEAR(am.time_in_hold_s, 0.5 + a.fadeLead(), 0.02);
  }
  EXPECT_GT(mb.max_object_stretch_m, 10.0 * ma.max_object_stretch_m);
  EXPECT_GE(mb.agent[0].time_to_1cm_s, ma.agent[0].time_to_1cm_s);
}

TEST(CoopScenario, LostMessagesArePredictedAndTheObjectStretchIsBounded) {
  // 0.5 s latency and 20 % loss: the agent that lost a partner's proposal predicts it (its newest older
  // one moved by the own proposal's change since), while the others use it, so for a while the agents'
  // common velocities differ a little.
  ScenarioConfig sc = loadScenario(cfg("coop_2.yaml"));
  sc.link = "model";
  sc.link_model.latency_s = 0.5;
  sc.link_model.loss = 0.2;
  CoopScenario s(sc);
  s.run();
  const ScenarioMetrics& m = s.metrics();
  std::printf("[20 %% loss] stretch %.3g mm, final %.3g mm\n", m.max_object_stretch_m * 1e3,
              m.agent[0].final_position_error_m * 1e3);
  const ExchangeCounters& c = s.agent(0).exchange().counters();
  EXPECT_GT(c.held, 1000u);
  EXPECT_EQ(c.rejected(), 0u);
  EXPECT_EQ(m.failed_cycles, 0);
  EXPECT_GT(m.max_object_stretch_m, 1e-6);  // the loss does break the exact agreement
  EXPECT_LT(m.max_object_stretch_m, 2e-3);
  for (const AgentMetrics& am : m.agent) EXPECT_LE(am.final_position_error_m, 0.5e-3);
}

// coop_2.yaml with its link block replaced (agent_config made absolute: the copy lives elsewhere).
std::string scenarioWithLink(const std::string& name, const std::string& link) {
  std::ifstream in(cfg("coop_2.yaml"));
  std::stringstream text;
  text << in.rdbuf();
  std::string s = text.str();
  s.replace(s.find("agent_config: agent_coop.yaml"), 29, "agent_config: " + cfg("agent_coop.yaml"));
  const std::size_t a = s.find("\nlink:\n"), b = s.find("\n# Agent i grasps");
  s.replace(a + 1, b - a, link + "\n");
  const std::string path = uvms::testing::tempPath(name);
  std::ofstream(path) << s;
  return path;
}

std::string loadError(const std::string& path) {
  try {
    loadScenario(path);
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(CoopScenario, LinkBlockProfileGivesDefaultsKeysOverride) {
  const std::string memq = scenarioWithLink("link_memq.yaml", "link: {type: memq}");
  EXPECT_EQ(loadScenario(memq).link, "memq");
  const std::string none = scenarioWithLink("link_none.yaml", "");
  EXPECT_EQ(loadScenario(none).link, "memq");
  // A profile makes the model the default type; the other keys override its numbers.
  const std::string ac =
      scenarioWithLink("link_acoustic.yaml", "link: {profile: acoustic, loss: 0.1, seed: 3}");
  ScenarioConfig c = loadScenario(ac);
  EXPECT_EQ(c.link, "model");
  EXPECT_EQ(c.link_model.profile, "acoustic");
  EXPECT_EQ(c.link_model.loss, 0.1);
  EXPECT_EQ(c.link_model.seed, 3u);
  EXPECT_EQ(c.link_model.latency_s, linkProfile("acoustic").latency_s);
  EXPECT_EQ(c.link_model.bitrate_bps, 460.0);
  EXPECT_TRUE(c.link_model.tdma);
  const std::string all = scenarioWithLink(
      "link_all.yaml",
      "link: {type: model, rate_hz: 10, bitrate_bps: 9600, latency_s: 0.2, jitter_s: 0.05, loss: 0.3, burst: "
      "2.5, tdma: true, seed: 9}");
  c = loadScenario(all);
  EXPECT_EQ(c.link_model.profile, "ideal");
  EXPECT_EQ(c.link_model.rate_hz, 10.0);
  EXPECT_EQ(c.link_model.bitrate_bps, 9600.0);
  EXPECT_EQ(c.link_model.latency_s, 0.2);
  EXPECT_EQ(c.link_model.jitter_s, 0.05);
  EXPECT_EQ(c.link_model.loss, 0.3);
  EXPECT_EQ(c.link_model.burst, 2.5);
  EXPECT_TRUE(c.link_model.tdma);
  EXPECT_EQ(c.link_model.seed, 9u);
  // Errors name the file, the key and the problem.
  const std::string f1 = scenarioWithLink("link_bad1.yaml", "link: {type: acoustic}");
  EXPECT_EQ(loadError(f1), f1 + ": link.type: must be memq or model (got 'acoustic')");
  const std::string f2 = scenarioWithLink("link_bad2.yaml", "link: {type: memq, loss: 0.1}");
  EXPECT_EQ(loadError(f2),
            f2 + ": link.loss: applies to type: model only (memq is the in-process LCM transport)");
  const std::string f3 = scenarioWithLink("link_bad3.yaml", "link: {profile: acoustic, loss: 1.5}");
  EXPECT_EQ(loadError(f3), f3 + ": link: loss: must be in [0, 1) (got 1.5)");
  const std::string f4 = scenarioWithLink("link_bad4.yaml", "link: {profile: sonar}");
  EXPECT_NE(loadError(f4).find(f4 + ": link.profile: unknown link profile 'sonar' (one of: ideal, tether"),
            std::string::npos);
  const std::string f5 = scenarioWithLink("link_bad5.yaml", "link: {profile: ideal, latency: 0.1}");
  EXPECT_NE(loadError(f5).find(f5 + ": link.latency: "), std::string::npos);
  // A TDMA slot shorter than the scenario's cycle is refused when the scenario is built.
  ScenarioConfig fast = loadScenario(ac);
  fast.link_model.rate_hz = 500.0;
  EXPECT_THROW(CoopScenario s(fast), std::invalid_argument);
}

TEST(CoopScenario, IdealModelLinkIsTheMemqExchange) {
  // The link model's ideal profile (every cycle, no air time, no latency, no loss) is the paper's
  // synchronous exchange: the run is bit-identical to the one over LCM memq://.
  ScenarioConfig memq = loadScenario(cfg("coop_3.yaml"));
  ScenarioConfig ideal = memq;
  ideal.link = "model";
  ideal.link_model = linkProfile("ideal");
  ScenarioOptions o;
  o.duration = 3.0;
  CoopScenario a(memq, o), b(ideal, o);
  a.run();
  b.run();
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(a.records(i).xc, b.records(i).xc);
    EXPECT_EQ(a.records(i).realised, b.records(i).realised);
    EXPECT_EQ(a.records(i).q, b.records(i).q);
    EXPECT_EQ(b.link(i).counters().dropped_schedule + b.link(i).counters().dropped_busy, 0u);
    EXPECT_EQ(a.link(i).counters().sent, b.link(i).counters().sent);
  }
  EXPECT_EQ(b.metrics().failed_cycles, 0);
}

TEST(CoopScenario, ConfigurationErrors) {
  EXPECT_THROW(loadScenario(cfg("no_such.yaml")), std::invalid_argument);
  ScenarioOptions o;
  o.agents = 4;
  EXPECT_THROW(CoopScenario(loadScenario(cfg("coop_3.yaml")), o), std::invalid_argument);
  o.agents = 1;
  EXPECT_THROW(CoopScenario(loadScenario(cfg("coop_3.yaml")), o), std::invalid_argument);
  o.agents = -1;
  o.policy = "median";
  EXPECT_THROW(CoopScenario(loadScenario(cfg("coop_2.yaml")), o), std::invalid_argument);
  o.policy = "";
  o.law = "hybrid";
  EXPECT_THROW(CoopScenario(loadScenario(cfg("coop_2.yaml")), o), std::invalid_argument);
}

TEST(CoopScenario, StepIsAllocationFree) {
  // The whole scenario step (all agents, positions, estimates, records, metrics) without a log, on the
  // synchronous model link and on the acoustic profile (delayed exchange, signed compact packets).
  for (const char* profile : {"ideal", "acoustic"}) {
    ScenarioConfig sc = loadScenario(cfg("coop_3.yaml"));
    sc.link = "model";
    sc.link_model = linkProfile(profile);
    for (Law law : {Law::Paper, Law::Constrained}) {
      sc.law = law;
      ScenarioOptions o;
      o.duration = 12.0;
      CoopScenario s(sc, o);
      s.run(10);
      uvms::testing::AllocationCounter counter;
      s.run(profile == std::string("ideal") ? 150 : 1000);
      EXPECT_EQ(counter.count(), 0u) << profile << " " << lawName(law);
      if (profile != std::string("ideal")) EXPECT_GT(s.agent(0).packetsSent(), 2);
    }
  }
}

TEST(CoopScenario, EveryLinkProfileCompletesOrEndsSafe) {
  // The standard two-vehicle transport over every named link (README "Cooperation over a real link"),
  // each run paced by its link (the study's runs). The agents keep the link's discipline (no
  // transmission rejected by the model), nothing they receive is rejected, and each profile ends as the
  // README's table says.
  std::map<std::string, ScenarioMetrics> m;
  std::map<std::string, uint64_t> rejectedByLink;
  for (const std::string& name : linkProfileNames()) {
    ScenarioConfig sc = loadScenario(cfg("coop_2.yaml"));
    sc.link = "model";
    sc.link_model = linkProfile(name);
    ScenarioOptions o;
    o.link_paced = true;
    CoopScenario s(sc, o);
    EXPECT_NEAR(s.totalSteps() * s.dt(), linkPacedDuration(sc.duration, s.staleGain()), 1e-6);
    // A partner position lives as long as the link lets positions come: over acoustic one packet in 4
    // carries a position or the estimate (they do not fit together), every 2 s: 3 x 16 s + the 1-s
    // agreement delay (a position survives as many lost packets as a fade decision, link_setup.hpp).
    const double positionTimeout = name == "acoustic" ? 3 * 16.0 + 1.0 : sc.position_timeout;
    if (name != "acoustic-slow") EXPECT_NEAR(s.agent(0).positionTimeout(), positionTimeout, 1e-9) << name;
    s.run();
    m[name] = s.metrics();
    for (int i = 0; i < 2; ++i) {
      rejectedByLink[name] += s.link(i).counters().dropped_busy + s.link(i).counters().dropped_schedule;
      EXPECT_EQ(s.agent(i).exchange().counters().rejected(), 0u) << name;
    }
    const ScenarioMetrics& x = m[name];
    std::printf(
        "[%s] final %.3g / %.3g mm, %.3g mrad, disagreement %.3g mm, stretch %.3g mm, hold %.3g s, "
        "bytes %lld\n",
        name.c_str(), x.agent[0].final_position_error_m * 1e3, x.agent[1].final_position_error_m * 1e3,
        x.agent[0].final_orientation_error_rad * 1e3, x.final_estimate_disagreement_m * 1e3,
        x.max_object_stretch_m * 1e3, x.agent[0].time_in_hold_s,
        static_cast<long long>(x.agent[0].bytes_sent));
    EXPECT_EQ(rejectedByLink[name], 0u) << name;
    EXPECT_EQ(x.failed_cycles, 0) << name;
    // The partners' positions reach the vehicle-distance task on every link (d_m latched), over a slow
    // link carried with the object between its rare position packets (agent.hpp).
    EXPECT_GT(x.vvd_min_distance_m, 0.5) << name;
    EXPECT_GE(x.min_vehicle_distance_m, x.vvd_min_distance_m - 0.05) << name;
    std::printf("[%s] min vehicle distance %.3f m, d_m %.3f m\n", name.c_str(), x.min_vehicle_distance_m,
                x.vvd_min_distance_m);
  }
  for (const char* name : {"ideal", "tether"}) {
    for (const AgentMetrics& a : m[name].agent) {
      EXPECT_LE(a.final_position_error_m, 0.5e-3) << name;
      EXPECT_LE(a.final_orientation_error_rad, 0.5e-3) << name;
    }
    EXPECT_LE(m[name].final_estimate_disagreement_m, 0.5e-3) << name;
  }
  for (const AgentMetrics& a : m["optical"].agent) EXPECT_LE(a.final_position_error_m, 0.01);
  for (const char* name : {"acoustic", "acoustic-slow"})
    for (const AgentMetrics& a : m[name].agent) EXPECT_LE(a.final_position_error_m, 0.02) << name;
  // A lost proposal follows the receiver's own trend (messages.hpp OwnProposalTrend): 2.4 mm on the
  // scenario's link seed, 2.0 - 4.0 mm on seeds 1 - 8 (57.5 mm at most along the partner's slope).
  EXPECT_LT(m["acoustic"].max_object_stretch_m, 0.01);
  EXPECT_LT(m["acoustic-slow"].max_object_stretch_m, 0.01);
}
