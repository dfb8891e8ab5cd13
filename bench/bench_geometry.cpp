// bench_geometry: normals, kd-tree and ICP timings of pickpose::geometry (docs/geometry.md).
//
// Data: the PCL Kinect scene (normals on a real 640x480 frame) and the LM-O driller (ICP), read
// from PICKPOSE_SHARED_DATA; synthetic stand-ins are used when the files are absent.
#include <benchmark/benchmark.h>

#include <cmath>
#include <fstream>
#include <memory>

#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/geometry/segmentation.h"
#include "pickpose/io/mesh_io.h"
#include "geometry_icp_fixture.h"

namespace pickpose {
namespace {

using bench::Exists;
using bench::Icp;
using bench::IcpFixture;
using bench::kData;

// The real Kinect frame (organised 640x480), or a synthetic tilted plane when absent.
const PointCloud& KinectFrame() {
  static const PointCloud cloud = [] {
    const std::string path = kData + "/pcl/milk_cartoon_all_small_clorox.pcd";
    if (Exists(path)) {
      PointCloud c = ReadPcd(path);
      c.normals.clear();
      return c;
    }
    ImageF depth(640, 480, 1, 0.0f);
    for (int v = 0; v < 480; ++v)
      for (int u = 0; u < 640; ++u) depth.At(u, v) = 0.8f + 0.0005f * v;
    return CloudFromDepth(depth, test_support::LmoKinectIntrinsics());
  }();
  return cloud;
}

void BM_NormalsOrganized(benchmark::State& state) {
  PointCloud cloud = KinectFrame();
  OrganizedNormalOptions options;
  options.parallel = state.range(0) != 0;
  for (auto _ : state) {
    EstimateNormalsOrganized(cloud, options);
    benchmark::DoNotOptimize(cloud.normals.data());
  }
  state.counters["pixels"] = static_cast<double>(cloud.size());
}
BENCHMARK(BM_NormalsOrganized)->ArgName("parallel")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

void BM_NormalsKnn(benchmark::State& state) {
  PointCloud cloud = Icp().model;
  for (auto _ : state) {
    EstimateNormalsKnn(cloud, 16, Vec3f::Zero(), true);
    benchmark::DoNotOptimize(cloud.normals.data());
  }
}
BENCHMARK(BM_NormalsKnn)->Unit(benchmark::kMillisecond);

// The PCL tutorial pipeline on the Kinect frame: RANSAC table plane, then Euclidean clusters.
void BM_PlaneRansacKinect(benchmark::State& state) {
  const PointCloud& cloud = KinectFrame();
  for (auto _ : state) benchmark::DoNotOptimize(FitPlaneRansac(cloud));
}
BENCHMARK(BM_PlaneRansacKinect)->Unit(benchmark::kMillisecond);

void BM_EuclideanClustersKinect(benchmark::State& state) {
  const PointCloud& cloud = KinectFrame();
  const PlaneFit table = FitPlaneRansac(cloud);
  std::vector<char> on_plane(cloud.size(), 0);
  for (int i : table.inliers) on_plane[i] = 1;
  std::vector<int> rest;
  for (int i = 0; i < static_cast<int>(cloud.size()); ++i)
    if (!on_plane[i] && cloud.points[i].allFinite()) rest.push_back(i);
  std::size_t clusters = 0;
  for (auto _ : state) clusters = EuclideanClusters(cloud, rest).size();
  state.counters["points"] = static_cast<double>(rest.size());
  state.counters["clusters"] = static_cast<double>(clusters);
}
BENCHMARK(BM_EuclideanClustersKinect)->Unit(benchmark::kMillisecond);

std::vector<Vec3f> RandomPoints(int n) {
  Rng rng(3);
  std::vector<Vec3f> p(n);
  for (auto& q : p) q = Vec3f(rng.Uniform(-0.5, 0.5), rng.Uniform(-0.5, 0.5), rng.Uniform(0.5, 1.5));
  return p;
}

void BM_KdTreeBuild(benchmark::State& state) {
  const std::vector<Vec3f> points = RandomPoints(static_cast<int>(state.range(0)));
  for (auto _ : state) {
    KdTree tree(points);
    benchmark::DoNotOptimize(tree.size());
  }
}
BENCHMARK(BM_KdTreeBuild)->Arg(5000)->Arg(100000)->Unit(benchmark::kMillisecond);

void BM_KdTreeKnn10(benchmark::State& state) {
  const std::vector<Vec3f> points = RandomPoints(100000), queries = RandomPoints(1000);
  const KdTree tree(points);
  std::vector<int> idx;
  std::vector<float> d2;
  for (auto _ : state)
    for (const Vec3f& q : queries) tree.Knn(q, 10, idx, d2);
  state.SetItemsProcessed(state.iterations() * queries.size());
}
BENCHMARK(BM_KdTreeKnn10)->Unit(benchmark::kMicrosecond);

void BM_KdTreeRadius2cm(benchmark::State& state) {
  const std::vector<Vec3f> points = RandomPoints(100000), queries = RandomPoints(1000);
  const KdTree tree(points);
  std::vector<int> idx;
  std::vector<float> d2;
  for (auto _ : state)
    for (const Vec3f& q : queries) tree.Radius(q, 0.02f, idx, d2);
  state.SetItemsProcessed(state.iterations() * queries.size());
}
BENCHMARK(BM_KdTreeRadius2cm)->Unit(benchmark::kMicrosecond);

// The parts of one ICP iteration: the visibility z-buffer and the projective association of the
// 5000 model points (the 6x6 accumulation and solve are a few microseconds on top).
void BM_IcpVisibility(benchmark::State& state) {
  IcpFixture& f = Icp();
  const double spacing = PointSpacing(f.model.points);
  for (auto _ : state) benchmark::DoNotOptimize(VisibleModelPoints(f.model, f.truth, f.k, 0.005, spacing));
}
BENCHMARK(BM_IcpVisibility)->Unit(benchmark::kMicrosecond);

void BM_IcpAssociate5k(benchmark::State& state) {
  IcpFixture& f = Icp();
  const PointCloud moved = Transformed(f.model, f.truth);
  for (auto _ : state) {
    int found = 0;
    for (const Vec3f& p : moved.points) found += f.scene->Associate(p, 0.01f, 2) >= 0;
    benchmark::DoNotOptimize(found);
  }
}
BENCHMARK(BM_IcpAssociate5k)->Unit(benchmark::kMicrosecond);

void BM_PointSpacing5k(benchmark::State& state) {
  IcpFixture& f = Icp();
  for (auto _ : state) benchmark::DoNotOptimize(PointSpacing(f.model.points));
}
BENCHMARK(BM_PointSpacing5k)->Unit(benchmark::kMicrosecond);

// The marginal cost of one more iteration: a refinement of 2 iterations minus one of 1 (one
// stage of 20 mm, the visibility recomputed at every iteration, spacing given).
void BM_IcpMarginalIteration(benchmark::State& state) {
  IcpFixture& f = Icp();
  IcpOptions options;
  options.distance_schedule = {0.02};
  options.visibility_update = 0;
  options.model_spacing = PointSpacing(f.model.points);
  options.max_iterations_per_stage = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(RefineIcp(f.model, *f.scene, f.init, options));
}
BENCHMARK(BM_IcpMarginalIteration)->ArgName("iterations")->Arg(1)->Arg(2)->Unit(benchmark::kMicrosecond);

// One iteration as RefineIcp runs it: one stage, one iteration (includes the per-call set-up:
// model centre, point spacing, and the final inlier statistics).
void BM_IcpOneIteration(benchmark::State& state) {
  IcpFixture& f = Icp();
  IcpOptions options;
  options.distance_schedule = {0.02};
  options.max_iterations_per_stage = 1;
  options.parallel = false;
  for (auto _ : state) benchmark::DoNotOptimize(RefineIcp(f.model, *f.scene, f.init, options));
}
BENCHMARK(BM_IcpOneIteration)->Unit(benchmark::kMicrosecond);

// The whole refinement from 20 mm / 8 degrees (default schedule 20/10/5 mm), with accuracy.
void BM_IcpRefine(benchmark::State& state) {
  IcpFixture& f = Icp();
  IcpOptions options;
  options.parallel = state.range(0) != 0;
  options.model_spacing = state.range(1) ? PointSpacing(f.model.points) : 0.0;
  IcpResult r;
  for (auto _ : state) {
    r = RefineIcp(f.model, *f.scene, f.init, options);
    benchmark::DoNotOptimize(r);
  }
  state.counters["iterations"] = r.iterations;
  state.counters["err_t_mm"] = (r.camera_from_model.translation() - f.truth.translation()).norm() * 1000;
  state.counters["err_r_deg"] = RotationAngle(r.camera_from_model.linear(), f.truth.linear()) * 180 / M_PI;
  state.counters["fitness"] = r.fitness;
}
BENCHMARK(BM_IcpRefine)->ArgNames({"parallel", "spacing_given"})->Args({0, 0})->Args({0, 1})->Args({1, 0})->Unit(benchmark::kMillisecond);

void BM_IcpSceneBuild(benchmark::State& state) {
  IcpFixture& f = Icp();
  for (auto _ : state) {
    IcpScene scene(f.frame, &f.k);
    benchmark::DoNotOptimize(scene.cloud().size());
  }
}
BENCHMARK(BM_IcpSceneBuild)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pickpose

BENCHMARK_MAIN();
