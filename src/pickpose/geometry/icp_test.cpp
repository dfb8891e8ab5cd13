#include "pickpose/geometry/icp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <Eigen/Eigenvalues>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/sampling.h"
#ifdef PICKPOSE_TEST_WITH_IO
#include "pickpose/core/test_support.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/test_support.h"
#endif

namespace pickpose {
namespace {

#ifdef PICKPOSE_TEST_WITH_IO
// Rotation error about axes other than `axis` (model frame): the angle of R_err with its
// component about `axis` removed (swing-twist decomposition).
double SwingAngle(const Mat3d& estimate, const Mat3d& truth, const Vec3d& axis_in_model) {
  const Eigen::Quaterniond q(truth.transpose() * estimate);  // error in the model frame
  const Vec3d v(q.x(), q.y(), q.z());
  const Vec3d twist_v = axis_in_model * axis_in_model.dot(v);
  Eigen::Quaterniond twist(q.w(), twist_v.x(), twist_v.y(), twist_v.z());
  twist.normalize();
  const Eigen::Quaterniond swing = q * twist.conjugate();
  return 2 * std::atan2(swing.vec().norm(), std::abs(swing.w()));
}

Vec3d LongAxis(const PointCloud& cloud) {
  Vec3d mean = Vec3d::Zero();
  for (const Vec3f& p : cloud.points) mean += p.cast<double>();
  mean /= static_cast<double>(cloud.size());
  Mat3d c = Mat3d::Zero();
  for (const Vec3f& p : cloud.points) c += (p.cast<double>() - mean) * (p.cast<double>() - mean).transpose();
  return Eigen::SelfAdjointEigenSolver<Mat3d>(c).eigenvectors().col(2);
}

class IcpLmo : public ::testing::TestWithParam<int> {};

// LM-O models: the scene is a rendered view (with self-occlusion) of a different, dense sampling
// of the mesh; the model (5000 samples) starts 20 mm and 8 degrees off the truth.
TEST_P(IcpLmo, RecoversPerturbedPoseFromRenderedView) {
  const int obj_id = GetParam();
  if (!test_support::HasLmoModel(obj_id)) GTEST_SKIP() << test_support::LmoModelPath(obj_id) << " not found";
  const Mesh mesh = test_support::ReadLmoModel(obj_id);
  Rng model_rng(1), scene_rng(2), pose_rng(100 + obj_id);
  const PointCloud model = SampleSurface(mesh, 5000, model_rng);
  const PointCloud dense = SampleSurface(mesh, 400000, scene_rng);  // a different sampling
  const Intrinsics k = test_support::LmoKinectIntrinsics();
  // Ground truth: in front of the camera, turned so that the object shows several sides.
  const Pose camera_from_model =
      MakePose(AxisAngle(Vec3d(1, 0.5, 0.2).normalized(), 2.2), Vec3d(0.03, -0.02, 0.7));
  PointCloud scene = CloudFromDepth(SplatDepth(dense, camera_from_model, k), k);
  EstimateNormalsOrganized(scene);
  const IcpScene icp_scene(scene, &k);
  // The glue (11) is nearly a body of revolution: the rotation about its long axis is barely
  // constrained by its shape (BOP lists it as symmetric), so that component is checked loosely.
  const bool glue = obj_id == 11;
  const Vec3d long_axis = LongAxis(model);
  double worst_t = 0, worst_r = 0, worst_swing = 0;
  for (int trial = 0; trial < 3; ++trial) {
    Vec3d axis(pose_rng.Normal(), pose_rng.Normal(), pose_rng.Normal());
    Vec3d dir(pose_rng.Normal(), pose_rng.Normal(), pose_rng.Normal());
    axis.normalize(), dir.normalize();
    Pose init = camera_from_model;
    init.linear() = AxisAngle(axis, 8.0 * M_PI / 180) * camera_from_model.linear();
    init.translation() += 0.02 * dir;
    const IcpResult r = RefineIcp(model, icp_scene, init);
    const double et = (r.camera_from_model.translation() - camera_from_model.translation()).norm();
    const double er = RotationAngle(r.camera_from_model.linear(), camera_from_model.linear()) * 180 / M_PI;
    const double swing = SwingAngle(r.camera_from_model.linear(), camera_from_model.linear(), long_axis) * 180 / M_PI;
    worst_t = std::max(worst_t, et), worst_r = std::max(worst_r, er), worst_swing = std::max(worst_swing, swing);
    EXPECT_TRUE(r.converged) << "trial " << trial;
    EXPECT_LT(et, 0.0005) << "trial " << trial << " rms " << r.rms << " iterations " << r.iterations;
    if (glue) {
      EXPECT_LT(swing, 0.2) << "trial " << trial;
      EXPECT_LT(er, 0.6) << "trial " << trial;
    } else {
      EXPECT_LT(er, 0.2) << "trial " << trial;
    }
    EXPECT_GT(r.fitness, 0.95);
    EXPECT_LT(r.rms, 0.0005);
  }
  std::cout << "[ INFO     ] obj " << obj_id << ": worst of 3 trials " << worst_t * 1000 << " mm, " << worst_r
            << " deg (" << worst_swing << " deg about axes other than the long one)\n";
}

INSTANTIATE_TEST_SUITE_P(AllObjects, IcpLmo, ::testing::Values(1, 5, 6, 8, 9, 10, 11, 12));
#endif

// A synthetic scene (sphere + box corner as one mesh would need io; here: a box) for the paths
// that do not need data files.
Mesh Box(float sx, float sy, float sz) {
  Mesh m;
  for (int i = 0; i < 8; ++i) m.vertices.push_back(Vec3f((i & 1) * sx, ((i >> 1) & 1) * sy, ((i >> 2) & 1) * sz) - Vec3f(sx, sy, sz) / 2);
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.faces.push_back(Vec3i(q[0], q[1], q[2]));
    m.faces.push_back(Vec3i(q[0], q[2], q[3]));
  }
  return m;
}

struct BoxScene {
  Intrinsics k = test_support::LmoKinectIntrinsics();
  PointCloud model, scene;
  Pose truth = MakePose(AxisAngle(Vec3d(0.3, 1, 0.2).normalized(), 0.7), Vec3d(-0.02, 0.01, 0.6));
  Pose init;
  BoxScene() {
    const Mesh box = Box(0.12f, 0.08f, 0.05f);
    Rng a(1), b(2);
    model = SampleSurface(box, 3000, a);
    scene = CloudFromDepth(SplatDepth(SampleSurface(box, 200000, b), truth, k), k);
    EstimateNormalsOrganized(scene);
    init = truth;
    init.linear() = AxisAngle(Vec3d(1, -1, 0.5).normalized(), 5 * M_PI / 180) * truth.linear();
    init.translation() += Vec3d(0.008, -0.005, 0.006);
  }
};

#ifdef PICKPOSE_TEST_WITH_IO
// A real Kinect frame with exact ground truth: milk.pcd is a subset of the PCL scene's points, so
// the carton's true pose is the identity. The model is that view thinned to a 3 mm voxel grid (its
// points are voxel means, not scene points); ICP from 20 mm / 8 deg perturbations must return to
// the identity with projective association on the real organised frame.
TEST(RefineIcp, RealKinectFrameMilkCartonFromPerturbations) {
  const std::string dir = std::string(PICKPOSE_SHARED_DATA) + "/pcl/";
  if (!std::ifstream(dir + "milk.pcd") || !std::ifstream(dir + "milk_cartoon_all_small_clorox.pcd"))
    GTEST_SKIP() << "PCL milk data not found in " << dir;
  PointCloud frame = ReadPcd(dir + "milk_cartoon_all_small_clorox.pcd");
  frame.normals.clear();
  frame.colors.clear();
  const Intrinsics k = IntrinsicsFromOrganizedCloud(frame);
  EstimateNormalsOrganized(frame);
  const IcpScene scene(frame, &k);
  PointCloud milk = ReadPcd(dir + "milk.pcd").Finite();
  milk.normals.clear();
  milk.colors.clear();
  PointCloud model = VoxelDownsample(milk, 0.003f);
  EstimateNormalsKnn(model, 16, Vec3f::Zero());  // the camera is at the origin of this view
  Rng rng(33);
  double worst_t = 0, worst_r = 0;
  for (int trial = 0; trial < 10; ++trial) {
    const Vec3d axis = Vec3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized();
    const Vec3d shift = Vec3d(rng.Normal(), rng.Normal(), rng.Normal()).normalized() * 0.02;
    // Perturbed about the carton's centre (a rotation about the camera would move it far away).
    Vec3d c = Vec3d::Zero();
    for (const Vec3f& p : model.points) c += p.cast<double>();
    c /= static_cast<double>(model.size());
    Pose init = Pose::Identity();
    init.linear() = AxisAngle(axis, 8 * M_PI / 180);
    init.translation() = c - init.linear() * c + shift;
    const IcpResult r = RefineIcp(model, scene, init, IcpOptions{}, &k);
    worst_t = std::max(worst_t, r.camera_from_model.translation().norm());
    worst_r = std::max(worst_r, RotationAngle(r.camera_from_model.linear(), Mat3d::Identity()));
  }
  std::printf("real Kinect frame (fx %.1f fy %.1f cx %.1f cy %.1f): milk carton from 20 mm / 8 deg, worst %.2f mm / %.2f deg\n",
              k.fx, k.fy, k.cx, k.cy, 1e3 * worst_t, worst_r * 180 / M_PI);
  EXPECT_LT(worst_t, 0.002);
  EXPECT_LT(worst_r, 1.0 * M_PI / 180);
}
#endif

TEST(RefineIcp, ParallelEqualsSerial) {
  const BoxScene s;
  const IcpScene scene(s.scene, &s.k);
  IcpOptions options;
  options.parallel = false;
  const IcpResult serial = RefineIcp(s.model, scene, s.init, options);
  options.parallel = true;
  const IcpResult parallel = RefineIcp(s.model, scene, s.init, options);
  EXPECT_EQ(serial.camera_from_model.matrix(), parallel.camera_from_model.matrix());
  EXPECT_EQ(serial.iterations, parallel.iterations);
  EXPECT_EQ(serial.inliers, parallel.inliers);
  EXPECT_LT((serial.camera_from_model.translation() - s.truth.translation()).norm(), 0.0005);
}

// A window of the organised frame (a crop around the object, as the PPF detector refines in)
// gives the same refinement as the whole frame, with indices into the window; windows that
// leave the image are refused.
TEST(RefineIcp, WindowOfTheFrameEqualsTheWholeFrame) {
  const BoxScene s;
  int u0 = s.k.width, v0 = s.k.height, u1 = -1, v1 = -1;  // bounding box of the measured pixels
  for (int v = 0; v < s.scene.height; ++v)
    for (int u = 0; u < s.scene.width; ++u)
      if (s.scene.points[static_cast<std::size_t>(v) * s.scene.width + u].allFinite())
        u0 = std::min(u0, u), v0 = std::min(v0, v), u1 = std::max(u1, u), v1 = std::max(v1, v);
  ASSERT_GT(u1, u0);
  u0 = std::max(0, u0 - 3), v0 = std::max(0, v0 - 3);
  u1 = std::min(s.k.width - 1, u1 + 3), v1 = std::min(s.k.height - 1, v1 + 3);
  PointCloud window;
  window.width = u1 - u0 + 1;
  window.height = v1 - v0 + 1;
  for (int v = v0; v <= v1; ++v)
    for (int u = u0; u <= u1; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * s.scene.width + u;
      window.points.push_back(s.scene.points[i]);
      window.normals.push_back(s.scene.normals[i]);
    }
  ASSERT_LT(window.size(), s.scene.size() / 2) << "the test needs a real crop";
  const IcpScene full(s.scene, &s.k);
  const IcpScene crop(window, s.k, u0, v0);
  const IcpResult a = RefineIcp(s.model, full, s.init);
  const IcpResult b = RefineIcp(s.model, crop, s.init);
  EXPECT_EQ(a.camera_from_model.matrix(), b.camera_from_model.matrix());
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(a.inliers, b.inliers);
  // Association: the window index of a pixel's own point.
  const int u = (u0 + u1) / 2, v = (v0 + v1) / 2;
  const Vec3f p = s.scene.points[static_cast<std::size_t>(v) * s.scene.width + u];
  if (p.allFinite()) EXPECT_EQ(crop.Associate(p, 0.001f, 0), (v - v0) * window.width + (u - u0));
  EXPECT_THROW(IcpScene(window, s.k, s.k.width - window.width + 1, v0), Error);
  EXPECT_THROW(IcpScene(window, s.k, -1, v0), Error);
}

TEST(RefineIcp, UnorganisedSceneUsesKdTree) {
  const BoxScene s;
  const PointCloud finite = s.scene.Finite();
  ASSERT_FALSE(finite.Organized());
  const IcpScene scene(finite);  // no intrinsics: kd-tree association, every model point used
  EXPECT_EQ(scene.intrinsics(), nullptr);
  const IcpResult all = RefineIcp(s.model, scene, s.init);
  // With all model points (hidden ones pair with nothing farther than the stage distance only
  // near the visible surface) the result is rougher but close; with the render camera it is tight.
  EXPECT_LT((all.camera_from_model.translation() - s.truth.translation()).norm(), 0.003);
  const IcpResult visible = RefineIcp(s.model, scene, s.init, IcpOptions{}, &s.k);
  EXPECT_LT((visible.camera_from_model.translation() - s.truth.translation()).norm(), 0.0005);
  EXPECT_LT(RotationAngle(visible.camera_from_model.linear(), s.truth.linear()), 0.2 * M_PI / 180);
  // Associate: a scene point is its own nearest neighbour.
  EXPECT_EQ(scene.Associate(finite.points[10], 0.001f, 0), 10);
  EXPECT_EQ(scene.Associate(Vec3f(5, 5, 5), 0.01f, 0), -1);
}

TEST(RefineIcp, BadInputGivesErrorOrNoMotion) {
  const BoxScene s;
  const IcpScene scene(s.scene, &s.k);
  PointCloud no_normals = s.model;
  no_normals.normals.clear();
  EXPECT_THROW(RefineIcp(no_normals, scene, s.init), Error);
  Pose nan_pose = s.init;
  nan_pose.translation().x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(RefineIcp(s.model, scene, nan_pose), Error);
  IcpOptions bad;
  bad.kernel = "huber";
  EXPECT_THROW(RefineIcp(s.model, scene, s.init, bad), Error);
  bad = IcpOptions{};
  bad.distance_schedule.clear();
  EXPECT_FALSE(bad.Check().empty());
  EXPECT_TRUE(IcpOptions{}.Check().empty());
  PointCloud scene_without_normals = s.scene;
  scene_without_normals.normals.clear();
  EXPECT_THROW(IcpScene(scene_without_normals, &s.k), Error);
  Intrinsics wrong = s.k;
  wrong.width = 320;
  EXPECT_THROW(IcpScene(s.scene, &wrong), Error);
  // An empty scene or an empty model: no pairs, the pose is returned unchanged, not converged.
  const IcpScene empty(PointCloud{});
  const IcpResult r = RefineIcp(s.model, empty, s.init);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.inliers, 0);
  EXPECT_TRUE(r.camera_from_model.isApprox(s.init));
  PointCloud empty_model;
  empty_model.normals = {};
  const IcpResult e = RefineIcp(empty_model, scene, s.init);
  EXPECT_FALSE(e.converged);
  // A model far outside the view: nothing visible.
  const IcpResult far = RefineIcp(s.model, scene, MakePose(Mat3d::Identity(), Vec3d(0, 0, -1)));
  EXPECT_FALSE(far.converged);
  EXPECT_EQ(far.fitness, 0.0);
  // NaN scene points are ignored.
  PointCloud holes = s.scene;
  for (std::size_t i = 0; i < holes.size(); i += 3) holes.points[i] = Vec3f::Constant(NAN);
  const IcpScene holey(holes, &s.k);
  const IcpResult h = RefineIcp(s.model, holey, s.init);
  EXPECT_LT((h.camera_from_model.translation() - s.truth.translation()).norm(), 0.001);
}

}  // namespace
}  // namespace pickpose
