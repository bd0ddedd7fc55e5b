// Simulation speed (issue 3): the 120 s single-vehicle mission at dt = 0.01 s, without plotting, must run
// at least 500x faster than real time. Reported as counters: realtime_factor = simulated s / wall s.
// Also: one runner step (controller cycle + records + log) and the controller cycle alone, to show
// where the time goes.
// Measured figures and their history: README "Measured figures". The instruction count per step is
// the machine-independent one (this VM's wall clock moves by 30 % from minute to minute):
//   valgrind --tool=callgrind --toggle-collect='uvms::sim::MissionRunner::run*' \
//     bench_sim --benchmark_filter='BM_SingleMission120s/'      # 10 x 3 missions = 360 000 steps
#include <benchmark/benchmark.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <string>

#include "uvms/sim/mission.hpp"

namespace {

const std::string kSingle = std::string(UVMS_SOURCE_DIR) + "/config/mission_single.yaml";
const std::string kDual = std::string(UVMS_SOURCE_DIR) + "/config/mission_dual.yaml";

void fullMission(benchmark::State& st, const std::string& file, bool log) {
  const std::string path = "/tmp/uvms_bench_sim.lcm";
  double simulated = 0, wall = 0, cpu = 0;
  for (auto _ : st) {
    uvms::sim::MissionOptions o;
    o.dt = 0.01;
    o.duration = 120.0;
    if (log) o.log_path = path;
    uvms::sim::MissionRunner r(file, o);  // configuration (not timed below)
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    r.run();
    r.flushLog();
    const std::clock_t c1 = std::clock();
    const auto t1 = std::chrono::steady_clock::now();
    cpu += static_cast<double>(c1 - c0) / CLOCKS_PER_SEC;
    wall += std::chrono::duration<double>(t1 - t0).count();
    simulated += o.duration;
    benchmark::DoNotOptimize(r.records().position_error(0, r.records().steps - 1));
  }
  st.counters["realtime_factor"] = simulated / wall;     // wall clock (suffers from machine load)
  st.counters["realtime_factor_cpu"] = simulated / cpu;  // process CPU time
  st.counters["wall_per_mission_s"] = wall / static_cast<double>(st.iterations());
  st.counters["us_per_step"] = 1e6 * wall / (simulated / 0.01);
  if (log) std::remove(path.c_str());
}

void BM_SingleMission120s(benchmark::State& st) {
  fullMission(st, kSingle, false);
}
void BM_SingleMission120sWithLog(benchmark::State& st) {
  fullMission(st, kSingle, true);
}
void BM_DualMission120s(benchmark::State& st) {
  if (std::FILE* f = std::fopen(kDual.c_str(), "r")) {
    std::fclose(f);
  } else {
    st.SkipWithError("config/mission_dual.yaml not present");
    return;
  }
  fullMission(st, kDual, false);
}

// The controller cycle alone (kinematics, all tasks, iCAT solve) on the states of the mission.
void BM_ControllerCycle(benchmark::State& st) {
  uvms::sim::MissionOptions o;
  o.duration = 120.0;
  uvms::sim::MissionRunner r(kSingle, o);
  r.run(3000);  // into the positioning phase region
  uvms::control::Controller& c = r.controller();
  const uvms::UvmsState s = r.state();
  double t = r.time();
  for (auto _ : st) {
    benchmark::DoNotOptimize(c.update(t, s));
    t += 1e-9;
  }
}

// Ten repetitions of three missions, reported as mean / median / stddev / cv of every counter: this
// VM's wall clock moves by tens of percent from one second to the next (other tenants), and the
// median over repetitions is the figure that says what the code does rather than what the neighbours do.
BENCHMARK(BM_SingleMission120s)
    ->Unit(benchmark::kMillisecond)
    ->Iterations(3)
    ->Repetitions(10)
    ->ReportAggregatesOnly(true);
BENCHMARK(BM_SingleMission120sWithLog)->Unit(benchmark::kMillisecond)->Iterations(3);
BENCHMARK(BM_DualMission120s)->Unit(benchmark::kMillisecond)->Iterations(2);
BENCHMARK(BM_ControllerCycle)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
