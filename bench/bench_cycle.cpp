// One full control cycle of the shipped missions: kinematics, every task, level stacking, phase switch
// and transitions, iCAT solve (Controller::update). States come from a recorded closed-loop run of the
// mission, so activations are realistic (transport, the switch, positioning). Run with
//   build/<dir>/bench/bench_cycle --benchmark_repetitions=10 --benchmark_report_aggregates_only=true
// and read the median.
#include <benchmark/benchmark.h>

#include <string>
#include <vector>

#include "uvms/control/controller.hpp"
#include "uvms/model/uvms_model.hpp"

namespace {

std::string cfg(const std::string& f) {
  return std::string(UVMS_SOURCE_DIR) + "/config/" + f;
}

// Closed-loop trajectory of the mission (states at dt = 0.01 s).
std::vector<uvms::UvmsState> trajectory(const std::string& mission, double duration) {
  uvms::control::Controller c(cfg(mission));
  uvms::UvmsState s = c.startState();
  std::vector<uvms::UvmsState> out;
  const double dt = 0.01;
  for (int k = 0; k * dt < duration; ++k) {
    out.push_back(s);
    if (!uvms::ok(c.update(k * dt, s))) break;
    uvms::integrate(c.model(), s, c.ydot(), dt);
  }
  return out;
}

void runCycle(benchmark::State& st, const std::string& mission, double duration, int phase) {
  const std::vector<uvms::UvmsState> traj = trajectory(mission, duration);
  uvms::control::Controller c(cfg(mission));
  // phase 0: the whole run in order (transport, switch, positioning); time follows the states.
  const double dt = 0.01;
  std::size_t k = phase == 1 ? traj.size() / 2 : 0;
  double t = static_cast<double>(k) * dt;
  std::size_t failures = 0;
  for (auto _ : st) {
    failures += !uvms::ok(c.update(t, traj[k]));
    benchmark::DoNotOptimize(c.ydot().data());
    t += dt;
    if (++k == traj.size()) k = 0;
  }
  st.counters["failures"] = static_cast<double>(failures);
  st.counters["dof"] = c.dof();
}

void BM_CycleSingle(benchmark::State& st) {
  runCycle(st, "mission_single.yaml", 60.0, 0);
}
void BM_CycleDual(benchmark::State& st) {
  runCycle(st, "mission_dual.yaml", 60.0, 0);
}

// Parts of the single-vehicle cycle.
void BM_KinematicsSingle(benchmark::State& st) {
  uvms::control::Controller c(cfg("mission_single.yaml"));
  uvms::UvmsData d(c.model());
  const uvms::UvmsState s = c.startState();
  for (auto _ : st) {
    benchmark::DoNotOptimize(uvms::updateKinematics(c.model(), s, d));
  }
}

void BM_PrepareSingle(benchmark::State& st) {  // kinematics + all tasks + stacking, no solve
  const std::vector<uvms::UvmsState> traj = trajectory("mission_single.yaml", 60.0);
  uvms::control::Controller c(cfg("mission_single.yaml"));
  std::size_t k = 0;
  double t = 0.0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(c.prepare(t, traj[k]));
    t += 0.01;
    if (++k == traj.size()) k = 0;
  }
}

void BM_SolveSingle(benchmark::State& st) {  // the iCAT solve alone, at states along the mission
  const std::vector<uvms::UvmsState> traj = trajectory("mission_single.yaml", 60.0);
  uvms::control::Controller c(cfg("mission_single.yaml"));
  const std::size_t k = static_cast<std::size_t>(st.range(0)) * traj.size() / 100;
  for (std::size_t j = 0; j <= k; ++j) c.prepare(static_cast<double>(j) * 0.01, traj[j]);
  for (auto _ : st) {
    benchmark::DoNotOptimize(c.solve());
  }
  st.counters["t"] = static_cast<double>(k) * 0.01;
  st.counters["action"] = c.currentAction();
}

void BM_PrepareCoopAgent(benchmark::State& st) {  // what a cooperative agent runs before its two runs
  uvms::control::Controller c(cfg("agent_coop.yaml"));
  uvms::UvmsState s = c.startState();
  const uvms::Vector3 p[1] = {s.wTv.translation() + uvms::Vector3(0.0, 4.0, 0.0)};
  c.setPartnerPositions(p, 1);
  double t = 0.0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(c.prepare(t, s));
    t += 0.01;
  }
}

}  // namespace

BENCHMARK(BM_CycleSingle)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_CycleDual)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_KinematicsSingle)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_PrepareSingle)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_SolveSingle)->Arg(10)->Arg(60)->Unit(benchmark::kMicrosecond);  // % of the first 60 s
BENCHMARK(BM_PrepareCoopAgent)->Unit(benchmark::kMicrosecond);
BENCHMARK_MAIN();
