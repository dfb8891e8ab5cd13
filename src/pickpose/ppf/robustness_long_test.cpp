// A 10-million-point cloud (a 4K depth camera's frame is 8.8 million) through the geometry front
// end and the PPF detector: linear memory and time, no crash. Label "long" (tens of seconds, more
// under the sanitizers): ctest -L long.
#include <gtest/gtest.h>

#include <chrono>
#include <memory>

#include "pickpose/core/random.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/geometry/segmentation.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

TEST(PpfRobustnessLong, TenMillionPointCloud) {
  // A noisy bin floor 1 m wide at 0.8-0.9 m with a box-sized bump: points of a dense sensor.
  constexpr int kPoints = 10'000'000;
  PointCloud scene;
  scene.points.resize(kPoints);
  Rng rng(11);
  for (int i = 0; i < kPoints; ++i) {
    const float x = static_cast<float>(rng.Uniform(-0.5, 0.5)), y = static_cast<float>(rng.Uniform(-0.4, 0.4));
    const bool bump = std::abs(x) < 0.05f && std::abs(y) < 0.03f;
    scene.points[i] = Vec3f(x, y, (bump ? 0.80f : 0.85f) + static_cast<float>(rng.Uniform(-0.001, 0.001)));
  }
  auto start = std::chrono::steady_clock::now();
  const PointCloud voxels = VoxelDownsample(scene, 0.005f);
  EXPECT_GT(voxels.size(), 10000u);
  const KdTree tree(scene.points);
  EXPECT_EQ(tree.size(), scene.size());
  const PlaneFit plane = FitPlaneRansac(scene);
  EXPECT_GT(plane.inliers.size(), scene.size() / 2);
  const double front_end = Seconds(start);
  const auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(testing_scene::BoxMesh(Vec3f(0.1f, 0.06f, 0.04f))));
  const PpfDetector detector(model);
  start = std::chrono::steady_clock::now();
  const auto dets = detector.Detect(scene, nullptr);
  const double detect = Seconds(start);
  for (const auto& d : dets) EXPECT_TRUE(d.camera_from_object.matrix().allFinite());
  std::printf("10M points: voxel grid + kd-tree + plane %.1f s, PPF detection %.1f s, %zu detections\n", front_end,
              detect, dets.size());
  EXPECT_LT(front_end + detect, 300.0);
}

}  // namespace
}  // namespace pickpose
