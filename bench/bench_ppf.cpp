// bench_ppf: PPF training time per LM-O model and detection time per rendered VGA frame
// (30-70 % occlusion, LM-O intrinsics; src/pickpose/ppf/detector_test_util.h). docs/ppf.md.
#include <benchmark/benchmark.h>

#include "pickpose/ppf/detector_test_util.h"

namespace {

using namespace pickpose;
using namespace pickpose::ppf_test;

void BM_PpfTrain(benchmark::State& state) {
  if (!LmoAvailable()) { state.SkipWithError("LM-O models not found"); return; }
  const int id = static_cast<int>(state.range(0));
  PpfModelOptions o;
  o.method = state.range(1) ? "cppf" : "ppf";
  const Mesh& mesh = LoadLmo(id);
  std::size_t pairs = 0, points = 0;
  for (auto _ : state) {
    const PpfModel m = PpfModel::FromMesh(mesh, o);
    pairs = m.num_entries();
    points = m.cloud().size();
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["pairs"] = static_cast<double>(pairs);
}
BENCHMARK(BM_PpfTrain)->ArgsProduct({{1, 5, 6, 8, 9, 10, 11, 12}, {0}})->Args({1, 1})->Unit(benchmark::kMillisecond);

void BM_PpfDetect(benchmark::State& state) {
  if (!LmoAvailable()) { state.SkipWithError("LM-O models not found"); return; }
  const int id = static_cast<int>(state.range(0));
  PpfOptions options;
  options.threads = static_cast<int>(state.range(1));
  options.refine = state.range(2) != 0;
  const auto& model = LmoModel(id);
  PpfDetector detector(model, options, LmoSymmetries(id));
  Rng rng(9000 + id);
  std::vector<OccludedScene> scenes;
  for (int i = 0; i < 8; ++i) scenes.push_back(MakeOccludedScene(LoadLmo(id), model->diameter(), rng, 0.3, 0.7, id));
  std::size_t k = 0;
  PpfStats stats, sum;
  int n = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(detector.Detect(scenes[k++ % scenes.size()].rendered.frame, &stats));
    sum.preprocess += stats.preprocess;
    sum.voting += stats.voting;
    sum.clustering += stats.clustering;
    sum.verification += stats.verification;
    sum.refinement += stats.refinement;
    ++n;
  }
  state.counters["pre_ms"] = 1e3 * sum.preprocess / n;
  state.counters["vote_ms"] = 1e3 * sum.voting / n;
  state.counters["cluster_ms"] = 1e3 * sum.clustering / n;
  state.counters["verify_ms"] = 1e3 * sum.verification / n;
  state.counters["icp_ms"] = 1e3 * sum.refinement / n;
}
// Args: object, threads, ICP.
BENCHMARK(BM_PpfDetect)->Args({1, 1, 1})->Args({1, 2, 1})->Args({8, 1, 1})->Args({8, 2, 1})->Args({9, 2, 0})
    ->Unit(benchmark::kMillisecond)->Iterations(8);

}  // namespace

BENCHMARK_MAIN();
