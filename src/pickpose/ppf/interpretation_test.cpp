// Tests of the cross-object scene interpretation (interpretation.h) on rendered frames.
#include "pickpose/ppf/interpretation.h"

#include <gtest/gtest.h>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

using namespace testing_scene;

// A large box and, beside it, a small one; the small box's model also "fits" flat on the large
// box's top face (its top face in the top face's plane), which the detector alone would accept.
struct TwoBoxes {
  Mesh big = BoxMesh(Vec3f(0.30f, 0.20f, 0.10f));
  Mesh small = BoxMesh(Vec3f(0.06f, 0.04f, 0.02f));
  std::shared_ptr<PpfModel> big_model = std::make_shared<PpfModel>(PpfModel::FromMesh(big));
  std::shared_ptr<PpfModel> small_model = std::make_shared<PpfModel>(PpfModel::FromMesh(small));
  Pose camera_from_big = MakePose(AxisAngle(Vec3d::UnitX(), 0.3), Vec3d(-0.05, 0, 0.9));
  Pose camera_from_small = camera_from_big * MakePose(Mat3d::Identity(), Vec3d(0.22, 0.02, -0.04));
  // On the big box's top face (z = -0.05 faces the camera at this tilt): the small box's top
  // face (z = -0.01 in its frame) lies in the big one's.
  Pose camera_from_fake = camera_from_big * MakePose(Mat3d::Identity(), Vec3d(0.03, 0.0, -0.04));
  RenderedScene scene;
  TwoBoxes() {
    Rng rng(4);
    SceneObject a, b;
    a.surface = DenseSurface(big, 0.0015, rng);
    a.camera_from_object = camera_from_big;
    a.id = 1;
    b.surface = DenseSurface(small, 0.0015, rng);
    b.camera_from_object = camera_from_small;
    b.id = 2;
    scene = Render({a, b}, LmoIntrinsics(), 0, true, rng);
  }
  Detection At(const Pose& pose, double score) const {
    Detection d;
    d.camera_from_object = pose;
    d.score = score;
    return d;
  }
};

TEST(ExplainedCells, CoverWhatTheModelShowsAndNothingElsewhere) {
  const TwoBoxes s;
  const auto big = ExplainedCells(*s.big_model, s.camera_from_big, s.scene.frame, 0.05, 4);
  const auto fake = ExplainedCells(*s.small_model, s.camera_from_fake, s.scene.frame, 0.05, 4);
  const auto small = ExplainedCells(*s.small_model, s.camera_from_small, s.scene.frame, 0.05, 4);
  EXPECT_GT(big.size(), 200u);
  EXPECT_GT(fake.size(), 10u) << "the fake pose explains the big box's top face";
  EXPECT_GT(small.size(), 10u);
  // Moved 20 cm away from anything measured, the small box explains nothing.
  const Pose away = MakePose(Mat3d::Identity(), Vec3d(0, 0, -0.2)) * s.camera_from_small;
  EXPECT_TRUE(ExplainedCells(*s.small_model, away, s.scene.frame, 0.05, 4).empty());
}

TEST(ResolveSharedSurfaces, DropsAPoseFittedOntoAnotherObjectsFace) {
  const TwoBoxes s;
  std::vector<ObjectDetections> objects(2);
  objects[0].obj_id = 1;
  objects[0].model = s.big_model;
  objects[0].detections = {s.At(s.camera_from_big, 0.8)};
  objects[1].obj_id = 2;
  objects[1].model = s.small_model;
  // The fake pose scores higher than the real small box: alone, it would be the answer.
  objects[1].detections = {s.At(s.camera_from_fake, 0.9), s.At(s.camera_from_small, 0.85)};
  EXPECT_EQ(ResolveSharedSurfaces(objects, s.scene.frame), 1);
  ASSERT_EQ(objects[0].detections.size(), 1u) << "the big box is kept: the small one covers little of it";
  ASSERT_EQ(objects[1].detections.size(), 1u);
  EXPECT_TRUE(objects[1].detections[0].camera_from_object.isApprox(s.camera_from_small));
  // The big box explains nothing away when it is not accepted.
  objects[1].detections = {s.At(s.camera_from_fake, 0.9), s.At(s.camera_from_small, 0.85)};
  objects[0].detections[0].score = 0.3;
  EXPECT_EQ(ResolveSharedSurfaces(objects, s.scene.frame), 0);
  EXPECT_EQ(objects[1].detections.size(), 2u);
}

TEST(ResolveSharedSurfaces, BadInputIsAnError) {
  const TwoBoxes s;
  std::vector<ObjectDetections> objects(1);
  objects[0].detections = {s.At(s.camera_from_big, 0.8)};
  EXPECT_THROW(ResolveSharedSurfaces(objects, s.scene.frame), Error) << "no model";
  objects[0].model = s.big_model;
  InterpretationOptions bad;
  bad.max_shared = 2;
  EXPECT_THROW(ResolveSharedSurfaces(objects, s.scene.frame, bad), Error);
  RgbdFrame nan_frame = s.scene.frame;
  nan_frame.depth.At(1, 1) = std::nanf("");
  EXPECT_THROW(ResolveSharedSurfaces(objects, nan_frame), Error);
  std::vector<ObjectDetections> none;
  EXPECT_EQ(ResolveSharedSurfaces(none, s.scene.frame), 0);
}

}  // namespace
}  // namespace pickpose
