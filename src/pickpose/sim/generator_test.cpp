#include "pickpose/sim/generator.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <algorithm>
#include <map>
#include <unistd.h>

#include "pickpose/core/error.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/test_support.h"
#include "pickpose/sim/physics.h"
#include "pickpose/render/renderer.h"
#include "pickpose/sim/test_util.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;

using sim_test::ReadTree;
using sim_test::RendererAvailable;
using sim_test::RunCli;
std::string TempDir(const std::string& name) { return sim_test::TempDir("pickpose_sim", name); }

const std::string kBinary = PICKPOSE_BINARY_DIR "/bin/pickpose";

TEST(Generator, PlankDatasetReadsBackWithConsistentAnnotations) {
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  DatasetOptions d;
  d.out_dir = TempDir("planks");
  d.scenes = 1;
  d.views = 2;
  d.seed = 3;
  PlankSceneOptions p;
  p.planks = 4;
  int calls = 0;
  const GenerationStats stats = GeneratePlankDataset(d, p, PhysicsOptions{}, [&](int done, int total) {
    ++calls;
    EXPECT_EQ(total, 2);
    EXPECT_EQ(done, calls);
  });
  EXPECT_EQ(calls, 2);
  EXPECT_EQ(stats.images, 2);
  const BopDataset ds = BopDataset::Open(d.out_dir);
  ASSERT_EQ(ds.images().size(), 2u);
  ASSERT_EQ(ds.objects().size(), 1u);
  const BopObjectInfo& info = ds.object(1);
  EXPECT_NEAR(info.diameter, std::sqrt(0.6 * 0.6 + 0.1 * 0.1 + 0.02 * 0.02), 1e-6);
  EXPECT_EQ(info.symmetries_discrete.size(), 3u);
  int visible = 0;
  for (const BopImage& im : ds.images()) {
    EXPECT_EQ(im.gt.size(), 4u);
    ASSERT_EQ(im.gt_info.size(), im.gt.size());
    EXPECT_TRUE(im.photos.empty());
    ASSERT_TRUE(im.camera_from_world.has_value());
    const RgbdFrame frame = ds.LoadFrame(im);
    EXPECT_TRUE(frame.Check().empty()) << frame.Check();
    for (std::size_t g = 0; g < im.gt.size(); ++g) {
      const auto& gi = im.gt_info[g];
      EXPECT_GE(gi.visib_fract, 0.0);
      EXPECT_LE(gi.visib_fract, 1.0);
      EXPECT_LE(gi.px_count_visib, gi.px_count_all);
      EXPECT_LE(gi.px_count_valid, gi.px_count_visib);
      if (gi.px_count_visib < 200) continue;
      ++visible;
      // The plank centre projects inside its full-mask box, in front of the camera.
      const Vec3d c = im.gt[g].camera_from_object.translation();
      ASSERT_GT(c.z(), 0.3);
      const Vec2d uv = im.intrinsics.Project(c);
      EXPECT_GE(uv.x(), gi.bbox_obj[0] - 1);
      EXPECT_LE(uv.x(), gi.bbox_obj[0] + gi.bbox_obj[2] + 1);
      EXPECT_GE(uv.y(), gi.bbox_obj[1] - 1);
      EXPECT_LE(uv.y(), gi.bbox_obj[1] + gi.bbox_obj[3] + 1);
      // Visible mask pixels have depth close to the plank's surface (within its half diagonal).
      const ImageU8 mask = ds.LoadMask(im, static_cast<int>(g), true);
      int near = 0, valid = 0;
      for (int v = 0; v < mask.height; ++v)
        for (int u = 0; u < mask.width; ++u) {
          if (!mask.At(u, v) || frame.depth.At(u, v) <= 0) continue;
          ++valid;
          const Vec3d p = im.intrinsics.Backproject(u, v, frame.depth.At(u, v));
          const Vec3d in_obj = im.gt[g].camera_from_object.inverse() * p;
          if (std::abs(in_obj.x()) < 0.31 && std::abs(in_obj.y()) < 0.06 && std::abs(in_obj.z()) < 0.02) ++near;
        }
      EXPECT_GT(near, 0.9 * valid) << "image " << im.im_id << " gt " << g;
    }
  }
  EXPECT_GT(visible, 0);
  fs::remove_all(d.out_dir);
}

TEST(Generator, TwoProcessesWriteByteIdenticalDatasets) {
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  if (!fs::exists(kBinary)) GTEST_SKIP() << kBinary << " not built";
  const std::string a = TempDir("det_a"), b = TempDir("det_b");
  const std::string args = "sim planks --scenes 2 --seed 7 --planks 3 --views 1 --quiet --out ";
  ASSERT_EQ(RunCli(args + a), 0);
  ASSERT_EQ(RunCli(args + b), 0);
  const auto fa = ReadTree(a), fb = ReadTree(b);
  EXPECT_GT(fa.size(), 10u);
  ASSERT_EQ(fa.size(), fb.size());
  for (const auto& [name, bytes] : fa) {
    auto it = fb.find(name);
    ASSERT_TRUE(it != fb.end()) << name;
    EXPECT_TRUE(it->second == bytes) << name << " differs";
  }
  // A different seed gives a different dataset.
  const std::string c = TempDir("det_c");
  ASSERT_EQ(RunCli("sim planks --scenes 2 --seed 8 --planks 3 --views 1 --quiet --out " + c), 0);
  EXPECT_NE(ReadTree(c).at("test/000000/scene_gt.json"), fa.at("test/000000/scene_gt.json"));
  fs::remove_all(a);
  fs::remove_all(b);
  fs::remove_all(c);
}

TEST(Generator, PhotosGoToScenePhotosOnly) {
  if (!test_support::HasLmoModel(1)) GTEST_SKIP() << test_support::LmoModelPath(1) << " absent";
  const std::string models = PICKPOSE_SHARED_DATA "/lmo/models";
  std::string why;
  if (!RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  DatasetOptions d;
  d.out_dir = TempDir("objects");
  d.scenes = 1;
  d.views = 1;
  d.seed = 2;
  d.camera = "kg3";
  ObjectSceneOptions o;
  o.models_dir = models;
  o.obj_ids = "1,5";
  o.photos = 3;
  GenerateObjectDataset(d, o, PhysicsOptions{}, {});
  const BopDataset ds = BopDataset::Open(d.out_dir);
  ASSERT_EQ(ds.images().size(), 1u);
  const BopImage& im = ds.images()[0];
  ASSERT_EQ(im.gt.size(), 2u);
  EXPECT_EQ(im.gt[0].obj_id, 1);
  EXPECT_EQ(im.gt[1].obj_id, 5);
  EXPECT_LE(im.photos.size(), 3u);  // a photo that slid off the table is dropped
  EXPECT_GE(im.photos.size(), 1u);
  ASSERT_TRUE(im.camera_from_world.has_value());
  for (const auto& p : im.photos) {
    EXPECT_TRUE(p.obj_id == 1 || p.obj_id == 5);
    // Standing cards have their printed normal (card z) horizontal, lying ones face up.
    const Vec3d normal = (im.camera_from_world->inverse() * p.camera_from_object).linear().col(2);
    EXPECT_TRUE(std::abs(normal.z()) < 0.2 || normal.z() > 0.8) << "card normal " << normal.transpose();
  }
  EXPECT_TRUE(fs::exists(d.out_dir + "/test/000000/scene_photos.json"));
  // scene_photo_objects.json: one photographed object per photo, in order, centred on the
  // printed face (0.25 mm above the card's middle plane) within the card.
  std::ifstream in(d.out_dir + "/test/000000/scene_photo_objects.json");
  ASSERT_TRUE(in.good());
  const nlohmann::json shown = nlohmann::json::parse(in).at("0");
  ASSERT_EQ(shown.size(), im.photos.size());
  for (std::size_t k = 0; k < im.photos.size(); ++k) {
    EXPECT_EQ(shown[k].at("obj_id").get<int>(), im.photos[k].obj_id);
    const std::vector<double> t = shown[k].at("cam_t_m2c").get<std::vector<double>>();
    const Vec3d in_card = im.photos[k].camera_from_object.inverse() * (Vec3d(t[0], t[1], t[2]) / 1000.0);
    EXPECT_NEAR(in_card.z(), 0.00025, 1e-6) << k;
    EXPECT_LT(in_card.head<2>().norm(), 0.1) << k;
  }
  EXPECT_EQ(ds.objects().size(), 2u);
  EXPECT_NEAR(ds.object(1).diameter, 0.10209, 0.001);  // LM-O ape: 102.09 mm
  fs::remove_all(d.out_dir);
}

// LM-O objects as convex hulls of 48 of their vertices (Bullet keeps all of them:
// max_hull_points = 0), dropped on the table: the exact hull SAT oracle finds no pair (and no
// object and table top) interpenetrating by more than 1 mm, and everything at rest.
TEST(Generator, LmoHullsSettleWithoutInterpenetration) {
  if (!test_support::HasLmoModel(1)) GTEST_SKIP() << test_support::LmoModelPath(1) << " absent";
  const auto table = MakeTable(Vec2d(1.0, 0.8), Vec3d(0.5, 0, 0));
  std::vector<PhysicsBody> bodies;
  for (const auto& b : table) {
    PhysicsBody p;
    p.box_size = b.size;
    p.mass = 0;
    p.world_from_body = b.world_from_box;
    bodies.push_back(p);
  }
  const std::size_t first = bodies.size();
  for (int id : {1, 5, 6, 8, 9, 10, 11, 12}) {
    const Mesh m = test_support::ReadLmoModel(id);
    PhysicsBody p;
    const std::size_t step = m.vertices.size() / 48;
    for (std::size_t i = 0; i < 48; ++i) p.hull.push_back(m.vertices[i * step]);
    p.mass = 0.2;
    bodies.push_back(p);
  }
  PhysicsOptions o;
  o.random_orientation = true;
  o.max_hull_points = 0;
  Rng rng(21);
  const SettleResult r = DropPile(bodies, DropRegion{Vec3d(0.5, 0, 0), Vec2d(0.1, 0.1)}, o, rng);
  EXPECT_TRUE(r.at_rest) << r.simulated_time << " s";
  EXPECT_GE(std::count(r.lost.begin(), r.lost.end(), false), static_cast<long>(first) + 6) << "most stay on the table";
  std::vector<Vec3f> top;  // corners of the table top
  for (int c = 0; c < 8; ++c)
    top.emplace_back((c & 1 ? 0.5f : -0.5f) * table[0].size.x(), (c & 2 ? 0.5f : -0.5f) * table[0].size.y(),
                     (c & 4 ? 0.5f : -0.5f) * table[0].size.z());
  for (std::size_t i = first; i < bodies.size(); ++i) {
    if (r.lost[i]) continue;  // fell off the table: not in contact with anything
    EXPECT_LT(r.linear_velocity[i].norm(), o.linear_rest);
    EXPECT_LT(HullPenetration(bodies[i].hull, r.world_from_body[i], top, table[0].world_from_box), 1e-3) << i;
    for (std::size_t j = first; j < i; ++j) {
      if (r.lost[j]) continue;
      EXPECT_LT(HullPenetration(bodies[i].hull, r.world_from_body[i], bodies[j].hull, r.world_from_body[j]), 1e-3)
          << i << " " << j;
    }
  }
}

TEST(Generator, BadArgumentsFailClearly) {
  if (!fs::exists(kBinary)) GTEST_SKIP() << kBinary << " not built";
  const std::string out = TempDir("bad");
  EXPECT_NE(RunCli("sim planks --scenes 1 --textures /nonexistent/folder --out " + out), 0);
  EXPECT_NE(RunCli("sim planks --scenes 0 --out " + out), 0);
  EXPECT_NE(RunCli("sim planks --scenes 1 --camera kinect9 --out " + out), 0);
  EXPECT_NE(RunCli("sim objects --models /nonexistent --scenes 1 --out " + out), 0);
  // An unreadable mesh.
  const std::string models = TempDir("bad_models");
  std::ofstream(models + "/obj_000001.ply") << "ply\nformat ascii 1.0\nelement vertex 1000000000\nend_header\n1 2 3\n";
  EXPECT_NE(RunCli("sim objects --models " + models + " --obj-ids 1 --scenes 1 --out " + out), 0);
  EXPECT_NE(RunCli("sim objects --models " + models + " --obj-ids 1,x --scenes 1 --out " + out), 0);
  // A config file with an unknown option.
  std::ofstream(models + "/bad.yaml") << "sim_physics:\n  time_stepp: 0.01\n";
  EXPECT_NE(RunCli("sim planks --scenes 1 --config " + models + "/bad.yaml --out " + out), 0);
  // The library says what is wrong.
  DatasetOptions d;
  d.out_dir = out;
  d.scenes = 0;
  PlankSceneOptions p;
  try {
    GeneratePlankDataset(d, p, PhysicsOptions{});
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("scenes"), std::string::npos) << e.what();
  }
  d.scenes = 1;
  p.textures_dir = "/nonexistent/folder";
  try {
    GeneratePlankDataset(d, p, PhysicsOptions{});
    FAIL() << "expected an Error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/folder"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ParseIdList("1,,2"), Error);
  EXPECT_EQ(ParseIdList("1, 5,6"), (std::vector<int>{1, 5, 6}));
  fs::remove_all(out);
  fs::remove_all(models);
}

// Objects that fell off the table onto the floor are not looked at: the cameras aim at the pile.
TEST(PileTarget, IgnoresObjectsThatFellOffTheContainer) {
  const std::vector<Vec3d> on_table{{0.5, 0.0, 0.78}, {0.6, 0.1, 0.80}, {0.55, -0.1, 0.76}};
  std::vector<Vec3d> with_fallen = on_table;
  with_fallen.push_back({1.2, 0.4, 0.04});  // on the floor
  const Vec3d expected = (on_table[0] + on_table[1] + on_table[2]) / 3.0;
  EXPECT_LT((PileTarget(on_table, Vec3d::Zero()) - expected).norm(), 1e-12);
  EXPECT_LT((PileTarget(with_fallen, Vec3d::Zero()) - expected).norm(), 1e-12);
  // A pile 0.3 m tall is one pile.
  const std::vector<Vec3d> tall{{0, 0, 0.1}, {0, 0, 0.4}};
  EXPECT_LT((PileTarget(tall, Vec3d::Zero()) - Vec3d(0, 0, 0.25)).norm(), 1e-12);
  EXPECT_EQ(PileTarget({}, Vec3d(1, 2, 3)), Vec3d(1, 2, 3));
}

}  // namespace
}  // namespace pickpose
