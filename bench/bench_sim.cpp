// bench_sim: simulator speed. Pile settling (20 planks dropped into a bin, target < 2 s wall)
// and end-to-end dataset images per second (physics + rendering + noise + PNG writing).
//   build-sim/bin/bench_sim --benchmark_min_time=1x
#include <benchmark/benchmark.h>

#include <filesystem>

#include "pickpose/sim/content.h"
#ifdef PICKPOSE_SIM_GENERATOR
#include "pickpose/sim/generator.h"
#endif
#include "pickpose/sim/physics.h"

namespace {

using namespace pickpose;

void BM_SettlePlanks(benchmark::State& state) {
  const int planks = static_cast<int>(state.range(0));
  std::vector<PhysicsBody> bodies;
  for (const auto& b : MakeBin(BinOptions{}, Vec3d(0.65, 0, 0))) {
    PhysicsBody p;
    p.box_size = b.size;
    p.mass = 0;
    p.world_from_body = b.world_from_box;
    bodies.push_back(p);
  }
  Rng size_rng(1);
  for (int i = 0; i < planks; ++i) {
    PhysicsBody p;
    p.box_size = SamplePlankSize(PlankOptions{}, size_rng);
    p.mass = 500 * p.box_size.prod();
    bodies.push_back(p);
  }
  PhysicsOptions o;
  o.yaw_range_deg = 20;
  const DropRegion region{Vec3d(0.65, 0, 0), Vec2d(0.13, 0.15)};
  double simulated = 0;
  int at_rest = 0, runs = 0;
  for (auto _ : state) {
    Rng rng = Rng::ForItem(42, static_cast<std::uint64_t>(runs));
    const SettleResult r = DropPile(bodies, region, o, rng);
    simulated += r.simulated_time;
    at_rest += r.at_rest ? 1 : 0;
    ++runs;
  }
  state.counters["simulated_s"] = simulated / runs;
  state.counters["at_rest"] = static_cast<double>(at_rest) / runs;
}
BENCHMARK(BM_SettlePlanks)->Arg(20)->Unit(benchmark::kMillisecond);

#ifdef PICKPOSE_SIM_GENERATOR
void BM_PlankDatasetImages(benchmark::State& state) {
  const auto dir = std::filesystem::temp_directory_path() / "pickpose_bench_sim";
  GenerationStats last;
  for (auto _ : state) {
    DatasetOptions d;
    d.out_dir = dir.string();
    d.scenes = 1;
    d.views = static_cast<int>(state.range(0));
    PlankSceneOptions p;
    p.planks = 20;
    last = GeneratePlankDataset(d, p, PhysicsOptions{});
  }
  std::filesystem::remove_all(dir);
  state.counters["images_per_s_render_write"] = last.images / last.render_seconds;
  state.counters["physics_s"] = last.physics_seconds;
  state.SetLabel(last.renderer);
}
BENCHMARK(BM_PlankDatasetImages)->Arg(5)->Unit(benchmark::kMillisecond)->Iterations(1);
#endif

}  // namespace

BENCHMARK_MAIN();
