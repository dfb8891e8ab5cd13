// RefineInFrame on synthetic cluttered scenes: LM-O models splatted into one depth image at
// 0.6-1.2 m with Kinect-like noise and quantisation, poses perturbed by 20 mm / 8 degrees; ICP
// must bring them back to ADD < 0.05 d.
#include "pickpose/eval/refine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <algorithm>
#include <cstdio>
#include <array>
#include <set>
#include <filesystem>
#include <iostream>
#include <unistd.h>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/core/test_support.h"
#include "pickpose/io/test_support.h"

namespace pickpose {
namespace {

using test_support::RandomUnit;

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
    models_ = new std::vector<Model>();
    if (!std::filesystem::exists(std::string(PICKPOSE_SHARED_DATA) + "/lmo/models")) return;
    // Diameters from models_info.json (mm).
    const std::map<int, double> diameters = {{1, 102.099}, {5, 201.404}, {6, 154.546},
                                             {8, 261.472}, {9, 108.999}, {12, 145.543}};
    for (const auto& [id, d] : diameters) {
      const Mesh mesh = test_support::ReadLmoModel(id);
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

struct Scene {
  std::vector<const Model*> placed;
  std::vector<Pose> truth, initial;
  std::vector<double> visible;  // fraction of each object's pixels not hidden by the others
  RgbdFrame frame;
};

// Six objects on a jittered 3 x 2 grid (9 cm spacing, so neighbours overlap in the image) around
// a centre at 0.7-1.1 m, each within +-0.1 m of it in depth; initial poses perturbed by exactly
// 20 mm and 8 degrees in random directions.
Scene MakeScene(const std::vector<Model>& models, Rng& rng) {
  Scene s;
  const double zc = rng.Uniform(0.7, 1.1);
  for (std::size_t i = 0; i < models.size(); ++i) {
    const double x = (static_cast<int>(i % 3) - 1) * 0.09 + rng.Uniform(-0.015, 0.015);
    const double y = (static_cast<int>(i / 3) - 0.5) * 0.09 + rng.Uniform(-0.015, 0.015);
    const double z = zc + rng.Uniform(-0.1, 0.1);
    s.placed.push_back(&models[i]);
    s.truth.push_back(MakePose(AxisAngle(RandomUnit(rng), rng.Uniform(0, M_PI)), Vec3d(x, y, z)));
  }
  s.frame.intrinsics = test_support::LmoKinectIntrinsics();
  s.frame.depth = RenderDepth(s.placed, s.truth, s.frame.intrinsics);
  for (std::size_t i = 0; i < s.placed.size(); ++i) {
    const ImageF alone = RenderDepth({s.placed[i]}, {s.truth[i]}, s.frame.intrinsics);
    int all = 0, seen = 0;
    for (std::size_t p = 0; p < alone.data.size(); ++p) {
      if (alone.data[p] >= 1.3f) continue;
      ++all;
      seen += s.frame.depth.data[p] == alone.data[p];
    }
    s.visible.push_back(all > 0 ? static_cast<double>(seen) / all : 0.0);
  }
  AddKinectNoise(s.frame.depth, rng);
  for (std::size_t i = 0; i < s.placed.size(); ++i) {
    Pose p = s.truth[i];
    p.linear() = AxisAngle(RandomUnit(rng), 8.0 * M_PI / 180.0) * s.truth[i].linear();  // 8 degrees
    p.translation() += 0.020 * RandomUnit(rng);                                         // 20 mm
    s.initial.push_back(p);
  }
  return s;
}

TEST_F(RefineScenes, PerturbedPosesComeBack) {
  if (models_->empty()) GTEST_SKIP() << "LM-O models absent (" << PICKPOSE_SHARED_DATA << "/lmo/models)";
  Rng rng(2024);
  int total = 0, recovered = 0, initially_wrong = 0;
  double worst_ratio = 0;
  for (int scene = 0; scene < 3; ++scene) {
    const Scene sc = MakeScene(*models_, rng);
    const auto& placed = sc.placed;
    const auto& truth = sc.truth;
    const auto& initial = sc.initial;
    std::vector<const PointCloud*> clouds;
    for (const Model* m : placed) clouds.push_back(&m->icp);
    const std::vector<IcpResult> results = RefineInFrame(sc.frame, clouds, initial);
    ASSERT_EQ(results.size(), placed.size());
    for (std::size_t i = 0; i < placed.size(); ++i) {
      const double d = placed[i]->diameter;
      const double before = Add(placed[i]->vertices, initial[i], truth[i]);
      const double after = Add(placed[i]->vertices, results[i].camera_from_model, truth[i]);
      ++total;
      initially_wrong += before >= 0.05 * d;
      recovered += after < 0.05 * d;
      worst_ratio = std::max(worst_ratio, after / d);
      std::cout << "scene " << scene << " obj " << placed[i]->obj_id << " visible " << sc.visible[i]
                << " z " << truth[i].translation().z()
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

// The whole path of `pickpose refine`: a BOP dataset on disk (models, JSON, 16-bit depth PNG),
// a result list, RefineEstimates; rows keep their order, times grow by the refinement time.
TEST_F(RefineScenes, RefineEstimatesOnADatasetOnDisk) {
  if (models_->empty()) GTEST_SKIP() << "LM-O models absent (" << PICKPOSE_SHARED_DATA << "/lmo/models)";
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("pickpose_refine_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "models");
  const fs::path scene_dir = dir / "test" / "000003";
  Rng rng(77);
  const Scene sc = MakeScene(*models_, rng);
  std::vector<BopObjectInfo> infos;
  for (const Model& m : *models_) {
    const fs::path source = test_support::LmoModelPath(m.obj_id);
    fs::copy_file(source, dir / "models" / source.filename());
    BopObjectInfo info;
    info.obj_id = m.obj_id;
    info.diameter = m.diameter;
    info.bounds = ComputeBounds(m.vertices);
    infos.push_back(info);
  }
  const double depth_scale = 0.1;  // raw units of 0.1 mm
  BopImage image;
  image.scene_id = 3;
  image.im_id = 5;
  image.intrinsics = sc.frame.intrinsics;
  image.depth_scale = depth_scale;
  for (std::size_t i = 0; i < sc.placed.size(); ++i) image.gt.push_back({sc.placed[i]->obj_id, sc.truth[i]});
  test_support::WriteBopIndex(dir.string(), infos, sc.frame.intrinsics, depth_scale, {image});
  fs::create_directories(scene_dir / "depth");
  WritePng((scene_dir / "depth" / "000005.png").string(), DepthToRaw(sc.frame.depth, depth_scale));

  const BopDataset dataset = BopDataset::Open(dir.string());
  std::vector<PoseEstimate> estimates;
  for (std::size_t i = 0; i < sc.placed.size(); ++i) {
    PoseEstimate e;
    e.scene_id = 3;
    e.im_id = 5;
    e.obj_id = sc.placed[i]->obj_id;
    e.score = 1.0 - 0.1 * i;
    e.camera_from_object = sc.initial[i];
    e.time = 0.25;
    estimates.push_back(e);
  }
  const std::vector<PoseEstimate> refined = RefineEstimates(dataset, estimates);
  ASSERT_EQ(refined.size(), estimates.size());
  // Oracle: the same frame and model points through RefineInFrame give the same poses.
  RefineModels models(dataset, RefineOptions{});
  std::vector<const PointCloud*> clouds;
  for (const auto& e : estimates) clouds.push_back(&models.Get(e.obj_id));
  const RgbdFrame frame = dataset.LoadFrame(*dataset.FindImage(3, 5));
  std::vector<Pose> initial;
  for (const auto& e : estimates) initial.push_back(e.camera_from_object);
  const std::vector<IcpResult> direct = RefineInFrame(frame, clouds, initial);
  int recovered = 0;
  double before_sum = 0, after_sum = 0;
  for (std::size_t i = 0; i < refined.size(); ++i) {
    EXPECT_EQ(refined[i].obj_id, estimates[i].obj_id);
    EXPECT_EQ(refined[i].score, estimates[i].score);
    EXPECT_GT(refined[i].time, 0.25);
    EXPECT_EQ(refined[i].time, refined[0].time);  // one time per image
    EXPECT_TRUE(refined[i].camera_from_object.isApprox(direct[i].camera_from_model, 1e-12)) << i;
    const double d = sc.placed[i]->diameter;
    const double before = Add(sc.placed[i]->vertices, estimates[i].camera_from_object, sc.truth[i]) / d;
    const double after = Add(sc.placed[i]->vertices, refined[i].camera_from_object, sc.truth[i]) / d;
    before_sum += before;
    after_sum += after;
    recovered += after < 0.05;
    std::cout << "on disk obj " << estimates[i].obj_id << " visible " << sc.visible[i] << ": ADD / d "
              << before << " -> " << after
              << ", inliers " << direct[i].inliers << ", fitness " << direct[i].fitness << "\n";
  }
  std::cout << "on disk: recovered " << recovered << " / " << refined.size() << ", mean ADD / d "
            << before_sum / refined.size() << " -> " << after_sum / refined.size() << ", image time "
            << refined[0].time - 0.25 << " s\n";
  // Accuracy is measured on three scenes above; here the wiring matters (oracle), plus a sanity
  // bound: at least half of the poses come back.
  EXPECT_GE(recovered, static_cast<int>(refined.size()) / 2);
  // A row naming an image that is not in the dataset is an error.
  estimates[0].im_id = 99;
  EXPECT_THROW(RefineEstimates(dataset, estimates), Error);
  fs::remove_all(dir);
}

TEST(RefineInFrame, BadInputIsAnError) {
  RgbdFrame frame;
  frame.intrinsics = test_support::LmoKinectIntrinsics();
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

// A real Kinect frame with exact ground truth, through a BOP dataset as `pickpose refine` reads it:
// milk.pcd is a subset of the PCL scene's points, so the carton's true pose is the identity. The
// model mesh is the carton's visible surface triangulated over its pixel grid (the only model
// there is); the frame's depth is the scene's z in millimetres; intrinsics fitted to the cloud.
TEST(RefineEstimates, RealKinectFrameMilkCarton) {
  const std::string pcl = std::string(PICKPOSE_SHARED_DATA) + "/pcl/";
  if (!std::filesystem::exists(pcl + "milk.pcd") || !std::filesystem::exists(pcl + "milk_cartoon_all_small_clorox.pcd"))
    GTEST_SKIP() << "PCL milk data not found in " << pcl;
  const PointCloud scene = ReadPcd(pcl + "milk_cartoon_all_small_clorox.pcd");
  const PointCloud milk = ReadPcd(pcl + "milk.pcd").Finite();
  const Intrinsics k = IntrinsicsFromOrganizedCloud(scene);
  // The carton's pixels: scene points that are milk points (exact coordinates).
  std::set<std::array<float, 3>> milk_points;
  for (const Vec3f& p : milk.points) milk_points.insert({p.x(), p.y(), p.z()});
  const int w = scene.width, h = scene.height;
  std::vector<int> vertex(scene.size(), -1);
  Mesh mesh;
  ImageF depth(w, h, 1, 0.0f);
  for (std::size_t i = 0; i < scene.size(); ++i) {
    const Vec3f& p = scene.points[i];
    if (!p.allFinite()) continue;
    depth.data[i] = p.z();
    if (milk_points.count({p.x(), p.y(), p.z()})) {
      vertex[i] = static_cast<int>(mesh.vertices.size());
      mesh.vertices.push_back(p);
    }
  }
  ASSERT_GT(mesh.vertices.size(), 10000u);
  auto add = [&](int a, int b, int c) {  // faces counter-clockwise seen from the camera
    if (a < 0 || b < 0 || c < 0) return;
    const Vec3f &pa = mesh.vertices[a], &pb = mesh.vertices[b], &pc = mesh.vertices[c];
    if (std::max({pa.z(), pb.z(), pc.z()}) - std::min({pa.z(), pb.z(), pc.z()}) > 0.01f) return;  // depth edge
    if ((pb - pa).cross(pc - pa).dot(pa) < 0) mesh.faces.push_back(Vec3i(a, b, c));
    else mesh.faces.push_back(Vec3i(a, c, b));
  };
  for (int v = 0; v + 1 < h; ++v)
    for (int u = 0; u + 1 < w; ++u) {
      const std::size_t i = static_cast<std::size_t>(v) * w + u;
      add(vertex[i], vertex[i + 1], vertex[i + w]);
      add(vertex[i + 1], vertex[i + w + 1], vertex[i + w]);
    }
  ASSERT_GT(mesh.faces.size(), 10000u);
  const std::string dir = (std::filesystem::temp_directory_path() / ("pickpose_refine_real_" + std::to_string(::getpid()))).string();
  std::filesystem::remove_all(dir);
  BopObjectInfo info;
  info.obj_id = 1;
  info.diameter = Diameter(mesh.vertices);
  info.bounds = ComputeBounds(mesh.vertices);
  BopImage image;
  image.intrinsics = k;
  image.gt.push_back({1, Pose::Identity()});
  test_support::WriteBopIndex(dir, {info}, k, 1.0, {image});
  WritePly(dir + "/models/obj_000001.ply", mesh, true, 1000.0);
  std::filesystem::create_directories(dir + "/test/000000/depth");
  WritePng(dir + "/test/000000/depth/000000.png", DepthToRaw(depth, 1.0));
  const BopDataset dataset = BopDataset::Open(dir);
  // Five estimates 20 mm / 8 deg off the truth, about the carton's centre.
  const Vec3d c = (0.5f * (info.bounds.min + info.bounds.max)).cast<double>();
  Rng rng(5);
  std::vector<PoseEstimate> estimates;
  for (int i = 0; i < 5; ++i) {
    PoseEstimate e;
    e.obj_id = 1;
    e.camera_from_object.linear() = AxisAngle(RandomUnit(rng), 8 * M_PI / 180);
    e.camera_from_object.translation() = c - e.camera_from_object.linear() * c + 0.02 * RandomUnit(rng);
    estimates.push_back(e);
  }
  const std::vector<PoseEstimate> refined = RefineEstimates(dataset, estimates);
  ASSERT_EQ(refined.size(), estimates.size());
  double worst_t = 0, worst_r = 0;
  for (const PoseEstimate& e : refined) {
    worst_t = std::max(worst_t, e.camera_from_object.translation().norm());
    worst_r = std::max(worst_r, RotationAngle(e.camera_from_object.linear(), Mat3d::Identity()));
  }
  std::printf("real Kinect frame, milk carton (%zu faces): refined from 20 mm / 8 deg, worst %.2f mm / %.2f deg\n",
              mesh.faces.size(), 1e3 * worst_t, worst_r * 180 / M_PI);
  EXPECT_LT(worst_t, 0.002);
  EXPECT_LT(worst_r, 1.0 * M_PI / 180);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace pickpose
