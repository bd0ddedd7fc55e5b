// Kinematics cost per control cycle: updateKinematics (single and dual arm) and integrate.
#include <benchmark/benchmark.h>

#include <string>

#include "uvms/model/uvms_model.hpp"

namespace {

void runUpdate(benchmark::State& st, const char* file) {
  const uvms::UvmsModel m = uvms::UvmsModel::fromYamlFile(std::string(UVMS_SOURCE_DIR) + "/config/" + file);
  uvms::UvmsData d(m);
  for (auto _ : st) {
    d.state.q[0] += 1e-9;
    benchmark::DoNotOptimize(uvms::updateKinematics(m, d));
    benchmark::DoNotOptimize(d.arm[0].Jt.data());
  }
}

void BM_UpdateKinematicsSingle(benchmark::State& st) {
  runUpdate(st, "vehicle_single.yaml");
}
void BM_UpdateKinematicsDual(benchmark::State& st) {
  runUpdate(st, "vehicle_dual.yaml");
}

void BM_Integrate(benchmark::State& st) {
  const uvms::UvmsModel m =
      uvms::UvmsModel::fromYamlFile(std::string(UVMS_SOURCE_DIR) + "/config/vehicle_single.yaml");
  uvms::UvmsState s(m);
  const uvms::Vector ydot = uvms::Vector::Constant(m.dof(), 1e-3);
  for (auto _ : st) {
    benchmark::DoNotOptimize(uvms::integrate(m, s, ydot, 0.01));
    benchmark::DoNotOptimize(s.q.data());
  }
}

}  // namespace

BENCHMARK(BM_UpdateKinematicsSingle);
BENCHMARK(BM_UpdateKinematicsDual);
BENCHMARK(BM_Integrate);
BENCHMARK_MAIN();
