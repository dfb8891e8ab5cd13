// Tests of clutter mode: the content builders (clutter.h) and `sim objects --clutter N`.
#include "pickpose/sim/clutter.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <set>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/render/renderer.h"
#include "pickpose/sim/test_util.h"
#include "pickpose/sim/generator.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

using sim_test::ReadTree;
using sim_test::RendererAvailable;
using sim_test::RunCli;
std::string TempDir(const std::string& name) { return sim_test::TempDir("pickpose_clutter", name); }

const std::string kBinary = PICKPOSE_BINARY_DIR "/bin/pickpose";

// A small BOP models folder of four coloured targets (boxes and a cylinder of 6-10 cm), so the
// tests need no shared data.
std::string WriteTargetModels(const std::string& dir) {
  const std::string models = dir + "/models";
  fs::create_directories(models);
  const Vec3d sizes[3] = {Vec3d(0.10, 0.06, 0.05), Vec3d(0.08, 0.08, 0.04), Vec3d(0.06, 0.05, 0.09)};
  for (int i = 0; i < 3; ++i) {
    Mesh m = MakeColoredBox(sizes[i], Rgb8(200, static_cast<std::uint8_t>(60 * i), 40));
    WritePly(models + "/obj_00000" + std::to_string(i + 1) + ".ply", m, true, 1000.0);
  }
  Mesh c = MakeRevolution({{{0, -0.04}, {0.035, -0.04}}, {{0.035, -0.04}, {0.035, 0.04}}, {{0.035, 0.04}, {0, 0.04}}}, 20);
  c.uvs.clear();
  c.colors.assign(c.vertices.size(), Rgb8(40, 200, 220));
  WritePly(models + "/obj_000004.ply", c, true, 1000.0);
  return models;
}

// One user distractor mesh (a 12 cm box, mm) for --distractors-dir.
std::string WriteDistractors(const std::string& dir) {
  const std::string d = dir + "/distractors";
  fs::create_directories(d);
  Mesh m = MakeColoredBox(Vec3d(0.12, 0.03, 0.03), Rgb8(250, 250, 0));
  m.colors.clear();  // no colour: recoloured at random
  WritePly(d + "/stick.ply", m, true, 1000.0);
  return d;
}

TEST(ClutterOptions, DefaultsAreValidAndOff) {
  const ClutterOptions o;
  EXPECT_EQ(o.Check(), "");
  EXPECT_EQ(o.objects, 0);  // plain scenes unless asked
  EXPECT_EQ(ObjectSceneOptions{}.clutter.objects, 0);
  ClutterOptions bad = o;
  bad.min_size = 0.3;
  EXPECT_NE(bad.Check(), "");
  bad = o;
  bad.min_distance = 1.5;
  bad.max_distance = 1.0;
  EXPECT_NE(bad.Check(), "");
  bad = o;
  bad.distractors_dir = "/nonexistent/dir";
  EXPECT_NE(bad.Check().find("/nonexistent/dir"), std::string::npos);
  bad = o;
  bad.dark_dropout = 2;
  EXPECT_NE(bad.Check(), "");
}

TEST(ClutterContent, RevolutionNormalsPointOutwards) {
  const double r = 0.05, h = 0.1;
  const Mesh m = MakeRevolution({{{0, 0}, {r, 0}}, {{r, 0}, {r, h}}, {{r, h}, {0, h}}}, 16);
  ASSERT_TRUE(m.HasNormals());
  ASSERT_EQ(m.uvs.size(), m.vertices.size());
  const Bounds b = ComputeBounds(m.vertices);
  EXPECT_NEAR(b.max.z(), h, 1e-6);
  EXPECT_NEAR(b.max.x(), r, 1e-6);
  const Vec3f centre(0, 0, static_cast<float>(h / 2));
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    EXPECT_NEAR(m.normals[i].norm(), 1.0, 1e-5);
    EXPECT_GE(m.normals[i].dot(m.vertices[i] - centre), -1e-6) << i;
  }
  // Faces counter-clockwise seen from outside: face normal along the vertex normals.
  for (const Vec3i& f : m.faces) {
    const Vec3f n = (m.vertices[f[1]] - m.vertices[f[0]]).cross(m.vertices[f[2]] - m.vertices[f[0]]);
    if (n.norm() < 1e-12f) continue;  // degenerate at the axis
    EXPECT_GT(n.dot(m.normals[f[0]] + m.normals[f[1]] + m.normals[f[2]]), 0.0f);
  }
}

TEST(ClutterContent, ObjectsHaveEveryKindSizeAndAppearance) {
  ClutterOptions o;
  Rng rng(21);
  std::set<std::string> kinds;
  int textured = 0, dark = 0, shiny = 0;
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    const ClutterObject c = MakeClutterObject(o, {}, rng);
    kinds.insert(c.kind);
    ASSERT_FALSE(c.mesh.faces.empty());
    ASSERT_TRUE(c.mesh.HasColors() || c.mesh.HasTexture()) << c.kind;
    const Bounds b = ComputeBounds(c.mesh.vertices);
    const double extent = (b.max - b.min).maxCoeff();
    EXPECT_GE(extent, o.min_size * 0.99) << c.kind;
    EXPECT_LE(extent, o.max_size * 1.01) << c.kind;
    EXPECT_LT(((b.max + b.min) / 2).norm(), 1e-4) << c.kind;  // centred
    textured += c.mesh.HasTexture();
    if (c.mesh.HasColors() && c.mesh.colors[0].cast<int>().maxCoeff() < 45) ++dark;
    shiny += c.specularity > 0;
    EXPECT_GE(c.specularity, 0.0);
    EXPECT_LE(c.specularity, 1.0);
  }
  EXPECT_EQ(kinds, (std::set<std::string>{"box", "cylinder", "ellipsoid", "torus", "cup", "bowl", "l-shape", "bottle"}));
  EXPECT_GT(textured, n / 5);
  EXPECT_GT(dark, n / 20);
  EXPECT_GT(shiny, n / 8);
}

TEST(ClutterContent, PatternsAreDeterministicAndNotFlat) {
  for (Pattern p : {Pattern::kWood, Pattern::kChecker, Pattern::kNoise, Pattern::kStripes, Pattern::kPrint}) {
    Rng a(3), b(3);
    const ImageU8 x = ProceduralPattern(p, 96, 64, a), y = ProceduralPattern(p, 96, 64, b);
    EXPECT_TRUE(x.data == y.data);
    EXPECT_EQ(x.channels, 3);
    std::set<int> values(x.data.begin(), x.data.end());
    EXPECT_GT(values.size(), 2u);
  }
  // A crop of a picture: only the picture's colours (here two).
  ImageU8 pic(64, 48, 3, 10);
  for (int v = 0; v < 48; ++v)
    for (int u = 32; u < 64; ++u)
      for (int c = 0; c < 3; ++c) pic.At(u, v, c) = 250;
  Rng rng(4);
  int crops = 0;
  for (int i = 0; i < 20; ++i) {
    Rng probe = rng;
    const bool picture = probe.Below(2) == 0;
    const ImageU8 s = RandomSurface({pic}, 40, 30, rng);
    EXPECT_EQ(s.width, 40);
    if (!picture) continue;
    ++crops;
    for (std::uint8_t x : s.data) EXPECT_TRUE(x >= 10 && x <= 250);
  }
  EXPECT_GT(crops, 3);
}

TEST(ClutterContent, SurroundingsKeepClearOfTheTargets) {
  ClutterOptions o;
  const Vec2d centre(0.5, 0.0);
  for (int seed = 0; seed < 20; ++seed) {
    Rng rng(seed);
    const double front = rng.Uniform(0, 2 * kPi);
    const auto meshes = MakeClutterSurroundings(centre, front, o, {}, rng);
    ASSERT_GE(meshes.size(), 8u);
    int colliding = 0;
    for (std::size_t i = 0; i < meshes.size(); ++i) {
      const StaticMesh& m = meshes[i];
      if ((m.collision_box.array() > 0).all()) {
        ++colliding;  // the table top (top at z = 0) and the floor
        const double top = m.world_from_mesh.translation().z() + m.collision_box.z() / 2;
        EXPECT_TRUE(std::abs(top) < 1e-9 || top < -0.7) << "seed " << seed << " mesh " << i;
        continue;
      }
      for (const Vec3f& p : m.mesh.vertices) {
        const Vec3d w = m.world_from_mesh * p.cast<double>();
        if (w.z() < 0) continue;  // below the table top
        ASSERT_GE((w.head<2>() - centre).norm(), 0.3) << "seed " << seed << " mesh " << i << " at " << w.transpose();
      }
    }
    EXPECT_EQ(colliding, 2) << "seed " << seed;
    // Something stands behind the targets (seen from the front) and above the table: the wall.
    const Vec2d back(-std::cos(front), -std::sin(front));
    bool behind = false;
    for (const auto& m : meshes)
      for (const Vec3f& p : m.mesh.vertices) {
        const Vec3d w = m.world_from_mesh * p.cast<double>();
        if (w.z() > 0.5 && (w.head<2>() - centre).dot(back) > 0.25) behind = true;
      }
    EXPECT_TRUE(behind) << "seed " << seed;
  }
}

TEST(ClutterContent, CameraPosesFollowTheOptions) {
  ClutterOptions o;
  const Vec3d target(0.5, 0.1, 0.05);
  Rng rng(8);
  const double front = 1.0;
  const auto poses = ClutterCameraPoses(target, front, 200, o, rng);
  ASSERT_EQ(poses.size(), 200u);
  for (const Pose& base_from_camera : poses) {
    const Vec3d eye = base_from_camera.translation();
    const Vec3d axis = base_from_camera.linear().col(2);  // optical axis (z) in the base frame
    EXPECT_NEAR(base_from_camera.linear().determinant(), 1.0, 1e-9);
    const double dist = (eye - target).norm();
    EXPECT_GT(dist, o.min_distance - 0.05);
    EXPECT_LT(dist, o.max_distance + 0.05);
    const double tilt = std::acos(-axis.z()) * 180 / kPi;
    EXPECT_GT(tilt, o.min_tilt_deg - 3);
    EXPECT_LT(tilt, o.max_tilt_deg + 3);
    // The target is in the image, near its centre.
    const Vec3d in_camera = base_from_camera.inverse() * target;
    EXPECT_GT(in_camera.z(), 0);
    EXPECT_LT(std::hypot(in_camera.x(), in_camera.y()) / in_camera.z(), 0.1);
    // Upright image: camera y (image down) points downwards in the world, up to the roll.
    EXPECT_LT(base_from_camera.linear().col(1).z(), 0.0);
    // From the front side.
    const double az = std::atan2(eye.y() - target.y(), eye.x() - target.x());
    EXPECT_LT(std::abs(std::remainder(az - front, 2 * kPi)) * 180 / kPi, o.azimuth_range_deg + 8);  // aim offset: a few degrees
  }
}

TEST(ClutterContent, DistractorMeshesLoadInMillimetres) {
  const std::string dir = TempDir("meshes");
  const std::string d = WriteDistractors(dir);
  const auto meshes = LoadDistractorMeshes(d);
  ASSERT_EQ(meshes.size(), 1u);
  const Bounds b = ComputeBounds(meshes[0].vertices);
  EXPECT_NEAR((b.max - b.min).x(), 0.12, 1e-5);
  Rng rng(1);
  const ClutterObject c = MakeMeshClutterObject(meshes[0], rng);
  EXPECT_TRUE(c.mesh.HasColors());
  EXPECT_THROW(LoadDistractorMeshes(dir + "/missing"), Error);
  EXPECT_THROW(LoadDistractorMeshes(dir), Error);  // holds only a folder
  fs::remove_all(dir);
}

// `sim objects --clutter N`: the unknown objects are dropped and drawn but never annotated; the
// targets are partly hidden, with a spread of visible fractions.
TEST(ClutterDataset, UnknownObjectsAreNotAnnotatedAndOccludeTargets) {
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  const std::string dir = TempDir("dataset");
  DatasetOptions d;
  d.out_dir = dir + "/out";
  d.scenes = 3;
  d.views = 2;
  d.seed = 5;
  ObjectSceneOptions o;
  o.models_dir = WriteTargetModels(dir);
  o.instances = 2;
  o.clutter.objects = 10;
  o.clutter.distractors_dir = WriteDistractors(dir);
  const GenerationStats stats = GenerateObjectDataset(d, o, PhysicsOptions{});
  EXPECT_EQ(stats.clutter_objects, 3 * 10);
  EXPECT_LE(stats.clutter_lost, 3);
  const BopDataset ds = BopDataset::Open(d.out_dir);
  ASSERT_EQ(ds.images().size(), 6u);
  std::vector<double> visib;
  for (const BopImage& im : ds.images()) {
    // Only the 4 x 2 targets (less any that fell off the table) are annotated.
    EXPECT_LE(im.gt.size(), 8u);
    EXPECT_GE(im.gt.size(), 6u);
    for (const auto& g : im.gt) EXPECT_TRUE(g.obj_id >= 1 && g.obj_id <= 4);
    for (const auto& gi : im.gt_info) visib.push_back(gi.visib_fract);
    // The unknown objects are in the image: many pixels with depth near the targets belong to
    // no target's visible mask.
    const RgbdFrame frame = ds.LoadFrame(im);
    std::vector<std::uint8_t> target(frame.depth.data.size(), 0);
    std::vector<double> z;
    for (std::size_t g = 0; g < im.gt.size(); ++g) {
      const ImageU8 mask = ds.LoadMask(im, static_cast<int>(g), true);
      for (std::size_t p = 0; p < mask.data.size(); ++p) target[p] |= mask.data[p];
      z.push_back(im.gt[g].camera_from_object.translation().z());
    }
    std::sort(z.begin(), z.end());
    // LM-O-like distances (a target that rolled away may be nearer or farther).
    const double zmed = z[z.size() / 2];
    EXPECT_GT(zmed, 0.65) << "image " << im.scene_id << "/" << im.im_id;
    EXPECT_LT(zmed, 1.35) << "image " << im.scene_id << "/" << im.im_id;
    const double zmin = zmed - 0.2, zmax = zmed + 0.2;
    int unknown = 0, targets = 0;
    for (std::size_t p = 0; p < target.size(); ++p) {
      if (target[p]) ++targets;
      if (!target[p] && frame.depth.data[p] > zmin && frame.depth.data[p] < zmax) ++unknown;
    }
    EXPECT_GT(unknown, targets / 2) << "image " << im.scene_id << "/" << im.im_id;
  }
  std::sort(visib.begin(), visib.end());
  ASSERT_FALSE(visib.empty());
  const auto partly = std::count_if(visib.begin(), visib.end(), [](double v) { return v > 0.05 && v < 0.9; });
  EXPECT_GE(partly, static_cast<long>(visib.size() / 5)) << "too few partly occluded targets";
  EXPECT_GT(visib.back() - visib.front(), 0.5);
  if (!HasFailure()) fs::remove_all(dir);
}

// Two processes give byte-identical clutter datasets; `--clutter 0` is the plain mode, byte for
// byte.
TEST(ClutterDataset, DeterministicAndZeroIsThePlainMode) {
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  if (!fs::exists(kBinary)) GTEST_SKIP() << kBinary << " not built";
  const std::string dir = TempDir("det");
  const std::string models = WriteTargetModels(dir), distractors = WriteDistractors(dir);
  const std::string args = "sim objects --models " + models + " --clutter 6 --distractors-dir " + distractors +
                           " --scenes 2 --views 1 --seed 9 --quiet --out ";
  ASSERT_EQ(RunCli(args + dir + "/a"), 0);
  ASSERT_EQ(RunCli(args + dir + "/b"), 0);
  const auto fa = ReadTree(dir + "/a"), fb = ReadTree(dir + "/b");
  EXPECT_GT(fa.size(), 10u);
  EXPECT_TRUE(fa == fb);
  const std::string plain = "sim objects --models " + models + " --scenes 1 --views 1 --seed 9 --quiet --out ";
  ASSERT_EQ(RunCli(plain + dir + "/p"), 0);
  ASSERT_EQ(RunCli(plain + dir + "/q --clutter 0"), 0);
  EXPECT_TRUE(ReadTree(dir + "/p") == ReadTree(dir + "/q"));
  EXPECT_FALSE(ReadTree(dir + "/p").at("test/000000/scene_gt.json") == fa.at("test/000000/scene_gt.json"));
  // A bad distractor folder is an error naming it.
  EXPECT_NE(RunCli("sim objects --models " + models + " --clutter 3 --distractors-dir " + dir +
                   "/none --scenes 1 --quiet --out " + dir + "/e"),
            0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace pickpose
