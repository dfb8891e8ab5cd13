// bench_ppf: PPF training time per LM-O model and detection time per rendered VGA frame
// (30-70 % occlusion, LM-O intrinsics; src/pickpose/ppf/detector_test_util.h). docs/ppf.md.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "pickpose/ppf/detector_test_util.h"
#ifdef PICKPOSE_BENCH_WITH_SIM
#include "pickpose/io/bop.h"
#include "pickpose/sim/generator.h"
#endif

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

// Detects in the frames round-robin, one per iteration, and reports the mean stage times.
void RunDetections(benchmark::State& state, const PpfDetector& detector, const std::vector<const RgbdFrame*>& frames) {
  std::size_t k = 0;
  PpfStats stats, sum;
  int n = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(detector.Detect(*frames[k++ % frames.size()], &stats));
    sum.preprocess += stats.preprocess;
    sum.voting += stats.voting;
    sum.clustering += stats.clustering;
    sum.verification += stats.verification;
    sum.refinement += stats.refinement;
    sum.scene_points += stats.scene_points;
    ++n;
  }
  state.counters["pre_ms"] = 1e3 * sum.preprocess / n;
  state.counters["vote_ms"] = 1e3 * sum.voting / n;
  state.counters["cluster_ms"] = 1e3 * sum.clustering / n;
  state.counters["verify_ms"] = 1e3 * sum.verification / n;
  state.counters["icp_ms"] = 1e3 * sum.refinement / n;
  state.counters["scene_pts"] = static_cast<double>(sum.scene_points) / n;
}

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
  std::vector<const RgbdFrame*> frames;
  for (const auto& s : scenes) frames.push_back(&s.rendered.frame);
  RunDetections(state, detector, frames);
}
// Args: object, threads, ICP.
BENCHMARK(BM_PpfDetect)->Args({1, 1, 1})->Args({1, 2, 1})->Args({8, 1, 1})->Args({8, 2, 1})->Args({9, 2, 0})
    ->Unit(benchmark::kMillisecond)->Iterations(8);

#ifdef PICKPOSE_BENCH_WITH_SIM
// Whole VGA frames as a cell sees them: the simulator's table scene with all 8 LM-O objects and
// 2 distractor boxes, xtion depth noise, the eye-in-hand camera 0.7 m above the pile (the
// `pickpose sim objects` defaults). Generated once per run into the temporary folder.
const BopDataset& TableScenes() {
  static const BopDataset dataset = [] {
    const std::string dir = (std::filesystem::temp_directory_path() / "pickpose_bench_ppf_table").string();
    std::filesystem::remove_all(dir);
    DatasetOptions d;
    d.out_dir = dir;
    d.scenes = 2;
    d.views = 2;
    d.seed = 3;
    ObjectSceneOptions o;
    o.models_dir = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
    GenerateObjectDataset(d, o, PhysicsOptions{});
    return BopDataset::Open(dir);
  }();
  return dataset;
}

void BM_PpfDetectTable(benchmark::State& state) {
  if (!LmoAvailable()) { state.SkipWithError("LM-O models not found"); return; }
  const int id = static_cast<int>(state.range(0));
  PpfOptions options;
  options.threads = static_cast<int>(state.range(1));
  const auto& model = LmoModel(id);
  PpfDetector detector(model, options, LmoSymmetries(id));
  const BopDataset& dataset = TableScenes();
  std::vector<RgbdFrame> frames;
  for (const BopImage& image : dataset.images()) frames.push_back(dataset.LoadFrame(image));
  std::vector<const RgbdFrame*> pointers;
  for (const auto& f : frames) pointers.push_back(&f);
  RunDetections(state, detector, pointers);
}
// Args: object, threads.
BENCHMARK(BM_PpfDetectTable)->Args({1, 1})->Args({1, 2})->Args({8, 2})->Unit(benchmark::kMillisecond)->Iterations(8);
#endif

}  // namespace

BENCHMARK_MAIN();
