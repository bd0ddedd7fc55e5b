// One cooperative agent cycle (algorithm.md 8.4): kinematics, every task, the law's proposal (Paper:
// FIRST_RUN and SECOND_RUN; Constrained: the one-run solve), mu and H, combination with the partner's
// last proposal, the law's re-tune (Paper: qdot = rho + P xdot_c, v = S^-1 (xdot_c - J qdot);
// Constrained: the second iCAT solve under the cooperation constraint), scale factor. Link I/O is not
// included (it is liblcm's). States come from a recorded closed-loop run of the shipped 2-vehicle scenario,
// so activations are realistic. The same program times the one-run single-vehicle cycle of the same agent
// (Controller::update on the same states) and, for reference, engineer T's bench_cycle measures
// BM_CycleSingle. Run with
//   build/<dir>/bench/bench_coop --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "uvms/sim/coop_scenario.hpp"

namespace {

using namespace uvms;
using namespace uvms::coop;
using namespace uvms::sim;

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

struct Recorded {
  std::vector<UvmsState> self;
  std::vector<Vector3> partner;
};

Recorded record(const std::string& scenario, const std::string& policy, double duration) {
  ScenarioOptions o;
  o.policy = policy;
  o.duration = duration;
  CoopScenario s(loadScenario(cfg(scenario)), o);
  Recorded r;
  while (!s.done()) {
    r.self.push_back(s.state(0));
    r.partner.push_back(s.state(1).wTv.translation());
    s.step();
  }
  return r;
}

void coopCycle(benchmark::State& st, const std::string& policy, const std::string& law) {
  const Recorded rec = record("coop_2.yaml", policy, 60.0);
  // A fresh 2-agent pair: agent 0 is timed; agent 1's proposals reach it over the scenario's link in
  // the first cycles, then are held (ZOH) - the combination costs the same. The partner's recorded
  // position arrives every cycle as its message (decoded and validated by the exchange); the
  // exchange timeout is off so that the agent never fades.
  ScenarioConfig sc = loadScenario(cfg("coop_2.yaml"));
  sc.exchange_timeout = 1e9;
  ScenarioOptions o;
  o.policy = policy;
  o.law = law;
  o.duration = 1.0;
  CoopScenario s(sc, o);
  s.run(10);
  CoopAgent& a = s.agent(0);
  ExchangeConfig pc = s.agent(1).exchange().config();
  Exchange partner(pc);
  std::size_t k = 0, failures = 0;
  double t = 0.1;
  int32_t slot = s.stepsDone();
  for (auto _ : st) {
    partner.packPosition(slot - 1, t, rec.partner[k]);
    a.exchange().receive(partner.positionChannel().c_str(), partner.positionBytes(), partner.positionSize());
    Status r = a.optimise(t, rec.self[k], slot++);
    if (ok(r)) r = a.coordinate();
    if (ok(r)) r = a.finish();
    failures += !ok(r);
    benchmark::DoNotOptimize(a.last().ydot.data());
    t += 0.01;
    if (++k == rec.self.size()) k = 0;
  }
  st.counters["failures"] = static_cast<double>(failures);
}

void BM_CoopAgentCycleWeighted(benchmark::State& st) {
  coopCycle(st, "weighted", "paper");
}
void BM_CoopAgentCycleMean(benchmark::State& st) {
  coopCycle(st, "mean", "paper");
}
void BM_CoopAgentCycleProjected(benchmark::State& st) {
  coopCycle(st, "projected", "paper");
}
void BM_CoopAgentCycleWeightedConstrained(benchmark::State& st) {
  coopCycle(st, "weighted", "constrained");
}
void BM_CoopAgentCycleProjectedConstrained(benchmark::State& st) {
  coopCycle(st, "projected", "constrained");
}

// The same agent's hierarchy solved in one run (Controller::update: kinematics, tasks, iCAT).
void BM_SingleVehicleOneRunSameStates(benchmark::State& st) {
  const Recorded rec = record("coop_2.yaml", "weighted", 60.0);
  control::Controller c(cfg("agent_coop.yaml"));
  std::size_t k = 0, failures = 0;
  double t = 0.0;
  for (auto _ : st) {
    c.setPartnerPositions(&rec.partner[k], 1);
    failures += !ok(c.update(t, rec.self[k]));
    benchmark::DoNotOptimize(c.ydot().data());
    t += 0.01;
    if (++k == rec.self.size()) k = 0;
  }
  st.counters["failures"] = static_cast<double>(failures);
}

// Coordination alone for 2 and 3 agents (projection: the 12 x 12 / 18 x 18 eigen-decomposition).
void BM_CombineProjected(benchmark::State& st) {
  const int n = static_cast<int>(st.range(0));
  PolicyParams p;
  p.kind = PolicyKind::Projected;
  Coordinator c(p, n);
  std::vector<Proposal> props(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    props[static_cast<std::size_t>(i)].agent_id = i;
    props[static_cast<std::size_t>(i)].xdot = Vector6::Random();
    props[static_cast<std::size_t>(i)].mu = 0.1 + i;
  }
  Vector6 xc;
  for (auto _ : st) {
    benchmark::DoNotOptimize(c.combine(props.data(), n, 0, xc));
    benchmark::DoNotOptimize(xc.data());
  }
}

}  // namespace

BENCHMARK(BM_CoopAgentCycleWeighted);
BENCHMARK(BM_CoopAgentCycleMean);
BENCHMARK(BM_CoopAgentCycleProjected);
BENCHMARK(BM_CoopAgentCycleWeightedConstrained);
BENCHMARK(BM_CoopAgentCycleProjectedConstrained);
BENCHMARK(BM_SingleVehicleOneRunSameStates);
BENCHMARK(BM_CombineProjected)->Arg(2)->Arg(3)->Arg(8);
BENCHMARK_MAIN();
