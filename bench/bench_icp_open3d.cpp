// bench_icp_open3d: Open3D 0.16 point-to-plane ICP on the same model and frame as
// bench_geometry's BM_IcpRefine (geometry_icp_fixture.h), same 20/10/5 mm schedule with a Tukey
// kernel of the stage distance, 15 iterations per stage at most; accuracy as counters.
// Built only with PICKPOSE_BUILD_PEER_BENCHMARKS=ON. Open3D associates by kd-tree nearest
// neighbour over the whole scene and uses every model point (it has no visibility step); the
// "visible" variant hands it the model points visible at the initial pose, computed once by
// pickpose (a help Open3D does not have on its own).
#include <benchmark/benchmark.h>

#include <open3d/geometry/PointCloud.h>
#include <open3d/pipelines/registration/Registration.h>
#include <open3d/pipelines/registration/RobustKernel.h>
#include <open3d/pipelines/registration/TransformationEstimation.h>

#include "geometry_icp_fixture.h"

namespace pickpose {
namespace {

namespace reg = open3d::pipelines::registration;

open3d::geometry::PointCloud ToOpen3d(const PointCloud& cloud, const std::vector<int>* keep = nullptr) {
  open3d::geometry::PointCloud out;
  auto add = [&](std::size_t i) {
    if (!cloud.points[i].allFinite() || !cloud.normals[i].allFinite()) return;
    out.points_.push_back(cloud.points[i].cast<double>());
    out.normals_.push_back(cloud.normals[i].cast<double>());
  };
  if (keep) {
    for (int i : *keep) add(static_cast<std::size_t>(i));
  } else {
    for (std::size_t i = 0; i < cloud.size(); ++i) add(i);
  }
  return out;
}

Eigen::Matrix4d RefineOpen3d(const open3d::geometry::PointCloud& source, const open3d::geometry::PointCloud& target,
                             const Eigen::Matrix4d& init, int* iterations) {
  Eigen::Matrix4d pose = init;
  for (double distance : {0.02, 0.01, 0.005}) {
    const reg::TransformationEstimationPointToPlane estimation(std::make_shared<reg::TukeyLoss>(distance));
    const reg::RegistrationResult r = reg::RegistrationICP(source, target, distance, pose, estimation,
                                                           reg::ICPConvergenceCriteria(1e-6, 1e-6, 15));
    pose = r.transformation_;
  }
  if (iterations) *iterations = 0;  // Open3D 0.16 does not report its iteration count
  return pose;
}

void Report(benchmark::State& state, const Eigen::Matrix4d& pose) {
  const bench::IcpFixture& f = bench::Icp();
  Pose estimate;
  estimate.matrix() = pose;
  state.counters["err_t_mm"] = (estimate.translation() - f.truth.translation()).norm() * 1000;
  state.counters["err_r_deg"] = RotationAngle(estimate.linear(), f.truth.linear()) * 180 / M_PI;
}

void BM_Open3dIcpRefine(benchmark::State& state) {
  bench::IcpFixture& f = bench::Icp();
  const open3d::geometry::PointCloud target = ToOpen3d(f.frame);
  std::vector<int> visible;
  if (state.range(0)) visible = VisibleModelPoints(f.model, f.init, f.k);
  const open3d::geometry::PointCloud source = ToOpen3d(f.model, state.range(0) ? &visible : nullptr);
  Eigen::Matrix4d pose;
  for (auto _ : state) {
    pose = RefineOpen3d(source, target, f.init.matrix(), nullptr);
    benchmark::DoNotOptimize(pose);
  }
  Report(state, pose);
  state.counters["model_points"] = static_cast<double>(source.points_.size());
  state.counters["scene_points"] = static_cast<double>(target.points_.size());
}
BENCHMARK(BM_Open3dIcpRefine)->ArgName("visible")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

// pickpose on the same data, in the same executable (same machine state) for the time ratio.
void BM_PickposeIcpRefine(benchmark::State& state) {
  bench::IcpFixture& f = bench::Icp();
  IcpResult r;
  for (auto _ : state) {
    r = RefineIcp(f.model, *f.scene, f.init);
    benchmark::DoNotOptimize(r);
  }
  Report(state, r.camera_from_model.matrix());
  state.counters["iterations"] = r.iterations;
}
BENCHMARK(BM_PickposeIcpRefine)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace pickpose

BENCHMARK_MAIN();
