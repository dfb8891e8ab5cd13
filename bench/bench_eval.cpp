// bench_eval: cost of the pose errors on an LM-O evaluation model (eggbox, obj 10): ADD, ADD-S
// with a kd-tree built per call and prebuilt, MSSD and MSPD with its symmetry.
#include <benchmark/benchmark.h>

#include "pickpose/core/transform.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/core/test_support.h"
#include "pickpose/io/test_support.h"

namespace {

using namespace pickpose;

const std::vector<Vec3f>& EggboxPoints() {
  static const std::vector<Vec3f> points = [] {
    if (!test_support::HasLmoModel(10, /*eval=*/true)) return std::vector<Vec3f>{};
    return test_support::ReadLmoModel(10, /*eval=*/true).vertices;
  }();
  return points;
}

const Pose kTruth = MakePose(AxisAngle(Vec3d(1, 2, 3), 0.7), Vec3d(0.05, -0.02, 0.9));
const Pose kEstimate = MakePose(AxisAngle(Vec3d(1, 2, 3.1), 0.72), Vec3d(0.052, -0.018, 0.905));
const Pose kSymmetry = MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d::Zero());

#define REQUIRE_DATA(state)                                     \
  if (EggboxPoints().empty()) {                                 \
    state.SkipWithError("LM-O models_eval/obj_000010.ply absent"); \
    return;                                                     \
  }

void BM_Add(benchmark::State& state) {
  REQUIRE_DATA(state);
  for (auto _ : state) benchmark::DoNotOptimize(Add(EggboxPoints(), kEstimate, kTruth));
  state.counters["points"] = static_cast<double>(EggboxPoints().size());
}
BENCHMARK(BM_Add)->Unit(benchmark::kMicrosecond);

void BM_AddS_TreePerCall(benchmark::State& state) {
  REQUIRE_DATA(state);
  for (auto _ : state) benchmark::DoNotOptimize(AddS(EggboxPoints(), kEstimate, kTruth));
}
BENCHMARK(BM_AddS_TreePerCall)->Unit(benchmark::kMicrosecond);

void BM_AddS_PrebuiltTree(benchmark::State& state) {
  REQUIRE_DATA(state);
  const KdTree tree(EggboxPoints());
  for (auto _ : state) benchmark::DoNotOptimize(AddS(tree, EggboxPoints(), kEstimate, kTruth));
}
BENCHMARK(BM_AddS_PrebuiltTree)->Unit(benchmark::kMicrosecond);

void BM_Mssd(benchmark::State& state) {
  REQUIRE_DATA(state);
  for (auto _ : state) benchmark::DoNotOptimize(Mssd(EggboxPoints(), kEstimate, kTruth, {kSymmetry}));
}
BENCHMARK(BM_Mssd)->Unit(benchmark::kMicrosecond);

void BM_Mspd(benchmark::State& state) {
  REQUIRE_DATA(state);
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  for (auto _ : state) benchmark::DoNotOptimize(Mspd(EggboxPoints(), k, kEstimate, kTruth, {kSymmetry}));
}
BENCHMARK(BM_Mspd)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
