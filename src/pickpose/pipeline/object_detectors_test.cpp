#include "pickpose/pipeline/object_detectors.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/eval/pose_error.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/test_util.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

using testing::TempDir;
namespace ts = testing_scene;

const std::string kLmoModels = std::string(PICKPOSE_SHARED_DATA) + "/lmo/models";

// A tabletop frame with the LM-O cat (obj 6) and the duck (obj 9) at known poses.
struct Scene {
  RgbdFrame frame;
  Pose cat, duck;
};

Scene CatAndDuck(const BopModels& models) {
  Rng rng(7);
  Scene s;
  s.cat = Pose::Identity();
  s.cat.linear() = Eigen::AngleAxisd(0.6, Vec3d(0.3, 1, 0.2).normalized()).toRotationMatrix();
  s.cat.translation() = Vec3d(-0.06, 0.02, 0.75);
  s.duck = Pose::Identity();
  s.duck.linear() = Eigen::AngleAxisd(-1.1, Vec3d(1, 0.2, 0.5).normalized()).toRotationMatrix();
  s.duck.translation() = Vec3d(0.08, -0.03, 0.8);
  std::vector<ts::SceneObject> objects(2);
  objects[0].surface = ts::DenseSurface(models.Load(6), 0.0015, rng);
  objects[0].camera_from_object = s.cat;
  objects[0].id = 1;
  objects[1].surface = ts::DenseSurface(models.Load(9), 0.0015, rng);
  objects[1].camera_from_object = s.duck;
  objects[1].id = 2;
  s.frame = ts::Render(objects, ts::LmoIntrinsics(), 0.9, true, rng).frame;
  return s;
}

TEST(ObjectDetectors, FindsEachObjectAndCachesItsDatabase) {
  if (!std::filesystem::exists(kLmoModels + "/models_info.json")) GTEST_SKIP() << "no LM-O models in ../shared/data";
  const BopModels models = ReadBopModels(kLmoModels);
  const Scene scene = CatAndDuck(models);
  TempDir dir;
  DetectorConfig config = LoadDetectorConfig("", "ppf");
  config.detect.threads = 2;
  std::vector<ObjectDetections> found;
  {
    const ObjectDetectors set(models, {6, 9}, config, dir.File("cache"));
    ASSERT_EQ(set.ids(), (std::vector<int>{6, 9}));
    found = set.Detect(scene.frame);
    set.Interpret(found, scene.frame);
  }
  EXPECT_TRUE(std::filesystem::exists(dir.File("cache/obj_000006_ppf.ppf")));
  ASSERT_EQ(found.size(), 2u);
  const Pose truth[2] = {scene.cat, scene.duck};
  for (int i = 0; i < 2; ++i) {
    ASSERT_FALSE(found[i].detections.empty()) << "object " << found[i].obj_id;
    const double d = models.object(found[i].obj_id).diameter;
    EXPECT_LT(Add(found[i].model->cloud().points, found[i].detections[0].camera_from_object, truth[i]), 0.1 * d)
        << "object " << found[i].obj_id;
  }
  // A second set loads the cached databases and, with another worker count, finds the same.
  config.detect.threads = 1;
  const ObjectDetectors cached(models, {6, 9}, config, dir.File("cache"));
  const std::vector<ObjectDetections> again = cached.Detect(scene.frame, {0, -1});
  EXPECT_TRUE(again[0].detections.empty());  // max_estimates 0: not detected
  ASSERT_FALSE(again[1].detections.empty());
  EXPECT_TRUE(again[1].detections[0].camera_from_object.isApprox(found[1].detections[0].camera_from_object, 1e-9));
}

TEST(ObjectDetectors, RefusesWhatCannotWork) {
  TempDir dir;
  const auto message = [](auto f) { return testing::ErrorMessage(f); };
  EXPECT_NE(message([&] { ReadBopModels(dir.File("none")); }).find("not a folder"), std::string::npos);
  EXPECT_NE(message([&] { ReadBopModels(dir.path()); }).find("models_info.json: missing"), std::string::npos);
  EXPECT_NE(message([] { LoadDetectorConfig("", "sift"); }).find("unknown depth method 'sift'"), std::string::npos);
#if defined(PICKPOSE_PIPELINE_LPPPF)
  // LPI (lpppf/lpi.h): the plank defaults, and its config section checked by name.
  EXPECT_TRUE(HasDepthMethod("lpi"));
  const DetectorConfig lpi = LoadDetectorConfig("", "lpi");
  EXPECT_TRUE(lpi.detect.segment);
  EXPECT_EQ(lpi.lpi.Check(), "");
  {
    std::ofstream(dir.File("lpi.json")) << "{\"lpi\": {\"iterations\": 0}}";
  }
  EXPECT_NE(message([&] { LoadDetectorConfig(dir.File("lpi.json"), "lpi"); }).find("lpi"), std::string::npos);
  EXPECT_NE(message([&] { LoadDetectorConfig(dir.File("lpi.json"), "lpi"); }).find("iterations"), std::string::npos);
#endif
  // A models folder with one box; an unknown id and a frame without depth are refused.
  Mesh box = ts::BoxMesh(Vec3f(0.08f, 0.05f, 0.03f));
  WritePly(dir.File("obj_000003.ply"), box, true, 1000.0);
  BopObjectInfo info;
  info.obj_id = 3;
  info.diameter = 0.1;
  info.bounds = ComputeBounds(box.vertices);
  WriteModelsInfo(dir.File("models_info.json"), {info});
  const BopModels models = ReadBopModels(dir.path());
  EXPECT_NE(message([&] { ObjectDetectors(models, {4}, LoadDetectorConfig("", "ppf"), dir.File("c")); })
                .find("object 4 is not in models_info.json"),
            std::string::npos);
  const ObjectDetectors set(models, {}, LoadDetectorConfig("", "ppf"), dir.File("c"));
  EXPECT_EQ(set.ids(), std::vector<int>{3});
  RgbdFrame frame;
  frame.intrinsics = ts::LmoIntrinsics();
  frame.color = ImageU8(640, 480, 3, 0);
  EXPECT_NE(message([&] { set.Detect(frame); }).find("no depth"), std::string::npos);
  frame.depth = ImageF(640, 480, 1, 0.0f);  // all zero: nothing measured, nothing found
  EXPECT_TRUE(set.Detect(frame)[0].detections.empty());
}

}  // namespace
}  // namespace pickpose
