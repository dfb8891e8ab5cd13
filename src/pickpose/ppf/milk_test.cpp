// The real PCL Kinect scene: the milk carton model is an exact subset of the scene's points.
// The model is moved by a known random pose before its database is built; the detector must
// return the inverse of that pose (5 mm, 3 degrees).
#include <gtest/gtest.h>

#include <filesystem>

#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

TEST(PpfMilk, RecoversTheKnownPoseInTheRealKinectScene) {
  const std::string dir = std::string(PICKPOSE_SHARED_DATA) + "/pcl/";
  if (!std::filesystem::exists(dir + "milk.pcd") || !std::filesystem::exists(dir + "milk_cartoon_all_small_clorox.pcd"))
    GTEST_SKIP() << "PCL milk data not found in " << dir;
  const PointCloud scene = ReadPcd(dir + "milk_cartoon_all_small_clorox.pcd");
  PointCloud milk = ReadPcd(dir + "milk.pcd").Finite();
  milk.normals.clear();
  Rng rng(2024);
  const Pose object_from_camera = MakePose(testing_scene::RandomRotation(rng), Vec3d(0.3, -0.2, 0.5));
  for (auto& p : milk.points) p = (object_from_camera * p.cast<double>()).cast<float>();
  auto model = std::make_shared<PpfModel>(PpfModel::FromCloud(milk));
  PpfOptions options;
  options.min_score = 0.3;
  PpfDetector detector(model, options);
  const auto dets = detector.Detect(scene, nullptr);
  ASSERT_FALSE(dets.empty());
  const Pose truth = object_from_camera.inverse();
  const double t = (dets[0].camera_from_object.translation() - truth.translation()).norm();
  const double r = RotationAngle(dets[0].camera_from_object.linear(), truth.linear());
  EXPECT_LT(t, 0.005) << "rotation error " << r * 180 / M_PI << " deg, score " << dets[0].score;
  EXPECT_LT(r, 3.0 * M_PI / 180.0) << "translation error " << t;
}

}  // namespace
}  // namespace pickpose
