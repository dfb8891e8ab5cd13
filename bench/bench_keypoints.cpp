// bench_keypoints: the geometric stages of PVNet (keypoints module, docs/keypoints.md) at a
// typical object size: the LM-O cat (obj 6) at 0.73 m, about 100 x 100 pixels (a box of the
// cat's size when ../shared/data is absent), its 9 keypoints, and the exact vector field of its
// silhouette with every vector turned by a normal random angle of 0.05 rad. Voting with 1 and 2
// threads, with every pixel or 1000 counting inliers, uncertainty PnP, both together, and the
// mask check (silhouette rasterisation + Eq. 5).
//   taskset -c 0,1 build/bin/bench_keypoints
#include <benchmark/benchmark.h>

#include <cmath>

#include "pickpose/core/random.h"
#include "pickpose/core/test_support.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/test_support.h"
#include "pickpose/keypoints/keypoint_pose.h"

namespace {

using namespace pickpose;

struct Scene {
  Mesh mesh;
  KeypointSet keypoints;
  Intrinsics intrinsics = test_support::LmoKinectIntrinsics();
  Pose truth = MakePose(AxisAngle(Vec3d(-0.4, 1, 0.25).normalized(), 1.2), Vec3d(-0.05, 0.02, 0.73));
  ImageU8 mask;
  VectorField field;
  int foreground = 0;
  int box_width = 0, box_height = 0;  // the mask's bounding box, pixels
};

const Scene& GetScene() {
  static const Scene scene = [] {
    Scene s;
    if (test_support::HasLmoModel(6)) {
      s.mesh = test_support::ReadLmoModel(6);
      s.keypoints = MakeKeypointSet(s.mesh, MeshFileSha256(test_support::LmoModelPath(6)));
    } else {
      s.mesh = test_support::BoxMesh(Vec3f(0.0335f, 0.0638f, 0.0587f));
      s.keypoints = MakeKeypointSet(s.mesh, Sha256Hex("box"));
    }
    s.mask = RenderSilhouette(s.mesh, s.truth, s.intrinsics);
    std::vector<Vec2d> projected;
    for (const Vec3f& p : s.keypoints.points) projected.push_back(s.intrinsics.Project(s.truth * p.cast<double>()));
    s.field = ExactVectorField(s.mask, projected);
    Rng rng(1);
    for (std::size_t i = 0; i < s.field.data.size(); i += 2) {
      const double a = rng.Normal(0, 0.05), c = std::cos(a), sn = std::sin(a);
      const double x = s.field.data[i], y = s.field.data[i + 1];
      s.field.data[i] = static_cast<float>(c * x - sn * y);
      s.field.data[i + 1] = static_cast<float>(sn * x + c * y);
    }
    int u0 = s.mask.width, u1 = -1, v0 = s.mask.height, v1 = -1;
    for (int v = 0; v < s.mask.height; ++v)
      for (int u = 0; u < s.mask.width; ++u)
        if (s.mask.At(u, v)) {
          ++s.foreground;
          u0 = std::min(u0, u), u1 = std::max(u1, u), v0 = std::min(v0, v), v1 = std::max(v1, v);
        }
    s.box_width = u1 - u0 + 1;
    s.box_height = v1 - v0 + 1;
    return s;
  }();
  return scene;
}

void Describe(benchmark::State& state) {
  state.counters["fg_pixels"] = GetScene().foreground;
  state.counters["box_w"] = GetScene().box_width;
  state.counters["box_h"] = GetScene().box_height;
}

// Args: threads, max_inlier_pixels.
void BM_Voting(benchmark::State& state) {
  const Scene& s = GetScene();
  VotingOptions options;
  options.threads = static_cast<int>(state.range(0));
  options.max_inlier_pixels = static_cast<int>(state.range(1));
  for (auto _ : state) benchmark::DoNotOptimize(VoteKeypoints(s.mask, s.field, options));
  Describe(state);
}
BENCHMARK(BM_Voting)->Args({1, 1000})->Args({2, 1000})->Args({1, 0})->Args({2, 0})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_UncertaintyPnp(benchmark::State& state) {
  const Scene& s = GetScene();
  const std::vector<KeypointVote> votes = VoteKeypoints(s.mask, s.field, {});
  for (auto _ : state) benchmark::DoNotOptimize(SolveUncertaintyPnp(s.keypoints.points, votes, s.intrinsics));
}
BENCHMARK(BM_UncertaintyPnp)->Unit(benchmark::kMillisecond)->UseRealTime();

// Voting plus PnP (EstimateKeypointPose), the issue's < 5 ms per object. Arg: threads.
void BM_VotingPlusPnp(benchmark::State& state) {
  const Scene& s = GetScene();
  VotingOptions voting;
  voting.threads = static_cast<int>(state.range(0));
  double rotation = 0, translation = 0;
  for (auto _ : state) {
    const KeypointPose r = EstimateKeypointPose(s.mask, s.field, s.keypoints, s.intrinsics, voting);
    rotation = RotationAngle(r.camera_from_object.linear(), s.truth.linear()) * 180 / M_PI;
    translation = (r.camera_from_object.translation() - s.truth.translation()).norm() * 1000;
  }
  Describe(state);
  state.counters["rot_err_deg"] = rotation;
  state.counters["t_err_mm"] = translation;
}
BENCHMARK(BM_VotingPlusPnp)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// Silhouette rasterisation of the whole mesh at 640 x 480 and Eq. 5.
void BM_MaskCheck(benchmark::State& state) {
  const Scene& s = GetScene();
  for (auto _ : state) benchmark::DoNotOptimize(CheckMaskReprojection(s.mask, s.mesh, s.truth, s.intrinsics));
  state.counters["triangles"] = static_cast<double>(s.mesh.faces.size());
}
BENCHMARK(BM_MaskCheck)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
