// RefineInFrame on synthetic cluttered scenes: LM-O models splatted into one depth image at
// 0.6-1.2 m with Kinect-like noise and quantisation, poses perturbed by 20 mm / 8 degrees; ICP
// must bring them back to ADD < 0.05 d.
#include "pickpose/eval/refine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <iostream>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/io/mesh_io.h"

namespace pickpose {
namespace {

Intrinsics Kinect() {
  Intrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = 572.4114;
  k.fy = 573.57043;
  k.cx = 325.2611;
  k.cy = 242.04899;
  return k;
}

Vec3d RandomUnit(Rng& rng) {
  for (;;) {
    const Vec3d v(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    if (v.norm() > 0.1 && v.norm() <= 1.0) return v.normalized();
  }
}

double MeshArea(const Mesh& mesh) {
  double area = 0;
  for (const Vec3i& f : mesh.faces)
    area += 0.5 * (mesh.vertices[f[1]] - mesh.vertices[f[0]]).cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]).norm();
  return area;
}

struct Model {
  int obj_id = 0;
  double diameter = 0;          // metres
  std::vector<Vec3f> vertices;  // metric points for ADD
  PointCloud dense;             // ~2 points per mm^2, for rendering
  PointCloud icp;               // 4000 points with normals, for ICP
};

// Point-splat z-buffer: every dense surface point writes its depth into the 2 x 2 pixels around
// its projection (nearest wins), over a background plane at 1.3 m.
ImageF RenderDepth(const std::vector<const Model*>& models, const std::vector<Pose>& poses, const Intrinsics& k) {
  ImageF depth(k.width, k.height, 1, 1.3f);
  for (std::size_t m = 0; m < models.size(); ++m)
    for (const Vec3f& p : models[m]->dense.points) {
      const Vec3d c = poses[m] * p.cast<double>();
      if (c.z() <= 0.1) continue;
      const Vec2d uv = k.Project(c);
      const int u0 = static_cast<int>(std::floor(uv.x())), v0 = static_cast<int>(std::floor(uv.y()));
      for (int dv = 0; dv <= 1; ++dv)
        for (int du = 0; du <= 1; ++du)
          if (depth.Contains(u0 + du, v0 + dv)) {
            float& z = depth.At(u0 + du, v0 + dv);
            z = std::min(z, static_cast<float>(c.z()));
          }
    }
  return depth;
}

// Kinect-like depth: axial noise sigma = 1.2 mm + 1.9 mm (z - 0.4)^2 (Nguyen et al. 2012), then
// quantised to disparity steps of 2.85e-3 z^2 metres (Khoshelham and Elberink 2012).
void AddKinectNoise(ImageF& depth, Rng& rng) {
  for (float& z : depth.data) {
    if (z <= 0) continue;
    const double sigma = 0.0012 + 0.0019 * (z - 0.4) * (z - 0.4);
    const double noisy = z + rng.Normal(0.0, sigma);
    const double step = 2.85e-3 * noisy * noisy;
    z = static_cast<float>(std::round(noisy / step) * step);
  }
}

class RefineScenes : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string dir = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";
    models_ = new std::vector<Model>();
    if (!std::filesystem::exists(dir)) return;
    // Diameters from models_info.json (mm).
    const std::map<int, double> diameters = {{1, 102.099}, {5, 201.404}, {6, 154.546},
                                             {8, 261.472}, {9, 108.999}, {12, 145.543}};
    for (const auto& [id, d] : diameters) {
      char name[32];
      std::snprintf(name, sizeof name, "/obj_%06d.ply", id);
      const Mesh mesh = ReadPly(dir + name, 0.001);
      Model m;
      m.obj_id = id;
      m.diameter = d / 1000.0;
      m.vertices = mesh.vertices;
      Rng rng = Rng::ForItem(3, static_cast<std::uint64_t>(id));
      m.dense = SampleSurface(mesh, static_cast<int>(MeshArea(mesh) / (0.7e-3 * 0.7e-3)), rng);
      m.icp = SampleSurface(mesh, 4000, rng);
      models_->push_back(std::move(m));
    }
  }
  static void TearDownTestSuite() {
    delete models_;
    models_ = nullptr;
  }
  static std::vector<Model>* models_;
};
std::vector<Model>* RefineScenes::models_ = nullptr;

TEST_F(RefineScenes, PerturbedPosesComeBack) {
  if (models_->empty()) GTEST_SKIP() << "LM-O models absent (" << PICKPOSE_SHARED_DATA << "/lmo/models)";
  const Intrinsics k = Kinect();
  Rng rng(2024);
  int total = 0, recovered = 0, initially_wrong = 0;
  double worst_ratio = 0;
  for (int scene = 0; scene < 3; ++scene) {
    // Six objects on a jittered 3 x 2 grid (9 cm spacing, so neighbours overlap in the image)
    // around a centre at 0.7-1.1 m, each within +-0.1 m of it in depth.
    const double zc = rng.Uniform(0.7, 1.1);
    std::vector<const Model*> placed;
    std::vector<Pose> truth;
    for (std::size_t i = 0; i < models_->size(); ++i) {
      const double x = (static_cast<int>(i % 3) - 1) * 0.09 + rng.Uniform(-0.015, 0.015);
      const double y = (static_cast<int>(i / 3) - 0.5) * 0.09 + rng.Uniform(-0.015, 0.015);
      const double z = zc + rng.Uniform(-0.1, 0.1);
      placed.push_back(&(*models_)[i]);
      truth.push_back(MakePose(AxisAngle(RandomUnit(rng), rng.Uniform(0, M_PI)), Vec3d(x, y, z)));
    }
    RgbdFrame frame;
    frame.intrinsics = k;
    frame.depth = RenderDepth(placed, truth, k);
    AddKinectNoise(frame.depth, rng);

    std::vector<const PointCloud*> clouds;
    std::vector<Pose> initial;
    for (std::size_t i = 0; i < placed.size(); ++i) {
      Pose p = truth[i];
      p.linear() = AxisAngle(RandomUnit(rng), 8.0 * M_PI / 180.0) * truth[i].linear();  // 8 degrees
      p.translation() += 0.020 * RandomUnit(rng);                                       // 20 mm
      clouds.push_back(&placed[i]->icp);
      initial.push_back(p);
    }
    const std::vector<IcpResult> results = RefineInFrame(frame, clouds, initial);
    ASSERT_EQ(results.size(), placed.size());
    for (std::size_t i = 0; i < placed.size(); ++i) {
      const double d = placed[i]->diameter;
      const double before = Add(placed[i]->vertices, initial[i], truth[i]);
      const double after = Add(placed[i]->vertices, results[i].camera_from_model, truth[i]);
      ++total;
      initially_wrong += before >= 0.05 * d;
      recovered += after < 0.05 * d;
      worst_ratio = std::max(worst_ratio, after / d);
      std::cout << "scene " << scene << " obj " << placed[i]->obj_id << " z " << truth[i].translation().z()
                << " m: ADD " << before * 1000 << " mm -> " << after * 1000 << " mm (0.05 d = " << 50 * d
                << " mm), inliers " << results[i].inliers << "\n";
    }
  }
  const double fraction = static_cast<double>(recovered) / total;
  std::cout << "recovered " << recovered << " / " << total << " = " << fraction
            << " (ADD < 0.05 d), worst ADD / d = " << worst_ratio << "\n";
  RecordProperty("recovered_fraction", std::to_string(fraction));
  EXPECT_EQ(initially_wrong, total);  // the perturbation alone fails ADD < 0.05 d everywhere
  EXPECT_GE(fraction, 0.9);
}

TEST(RefineInFrame, BadInputIsAnError) {
  RgbdFrame frame;
  frame.intrinsics = Kinect();
  PointCloud model;
  model.points = {Vec3f(0, 0, 0)};
  model.normals = {Vec3f(0, 0, 1)};
  // No depth.
  EXPECT_THROW(RefineInFrame(frame, {&model}, {Pose::Identity()}), Error);
  frame.depth = ImageF(640, 480, 1, 1.0f);
  // Pose count mismatch, empty model, bad intrinsics.
  EXPECT_THROW(RefineInFrame(frame, {&model}, {}), Error);
  PointCloud empty;
  EXPECT_THROW(RefineInFrame(frame, {&empty}, {Pose::Identity()}), Error);
  frame.intrinsics.fx = -1;
  EXPECT_THROW(RefineInFrame(frame, {&model}, {Pose::Identity()}), Error);
  RefineOptions bad;
  bad.model_points = 0;
  EXPECT_FALSE(bad.Check().empty());
}

}  // namespace
}  // namespace pickpose
