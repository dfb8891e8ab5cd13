#include "pickpose/io/bop.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/test_support.h"
#include "pickpose/io/test_util.h"

namespace pickpose {
namespace {

using testing::Exists;
using testing::ReadText;
using testing::TempDir;
using testing::WriteText;

const std::string kData = PICKPOSE_SHARED_DATA;

Intrinsics Camera() {
  Intrinsics k;
  k.width = 16;
  k.height = 12;
  k.fx = 20.5;
  k.fy = 21.25;
  k.cx = 7.5;
  k.cy = 5.75;
  return k;
}

Pose SomePose(double angle, double x) {
  return MakePose(AxisAngle(Vec3d(1, 2, 3).normalized(), angle), Vec3d(x, -0.02, 0.7));
}

BopObjectInfo Object(int id) {
  BopObjectInfo o;
  o.obj_id = id;
  o.diameter = 0.1 * id;
  o.bounds.min = Vec3f(-0.01f, -0.02f, -0.03f);
  o.bounds.max = Vec3f(0.01f, 0.02f, 0.03f * id);
  return o;
}

// A two-scene dataset written with the library's own writers.
void WriteDataset(const std::string& dir, bool with_images) {
  BopObjectInfo a = Object(1), b = Object(12);
  b.symmetries_discrete.push_back(MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d(0.001, 0.002, 0)));
  b.symmetries_continuous.push_back({Vec3d::UnitZ(), Vec3d(0, 0, 0.005)});
  std::vector<BopImage> scene1(2);
  for (int i = 0; i < 2; ++i) {
    scene1[i].scene_id = 1;
    scene1[i].im_id = i * 5;
    scene1[i].intrinsics = Camera();
    scene1[i].depth_scale = 0.1;
    scene1[i].gt = {{1, SomePose(0.3 + i, 0.01)}, {12, SomePose(1.1, -0.05)}};
    BopInstanceInfo info;
    info.bbox_obj = {{1, 2, 3, 4}};
    info.bbox_visib = {{2, 3, 1, 1}};
    info.px_count_all = 12;
    info.px_count_valid = 10;
    info.px_count_visib = 5;
    info.visib_fract = 5.0 / 12;
    scene1[i].gt_info = {info, info};
  }
  scene1[1].camera_from_world = SomePose(2.0, 0.3);
  scene1[1].photos = {{12, SomePose(0.5, 0.1)}};
  BopImage scene3;
  scene3.scene_id = 3;
  scene3.im_id = 7;
  scene3.intrinsics = Camera();
  scene3.depth_scale = 0.1;
  test_support::WriteBopIndex(dir, {b, a}, Camera(), 0.1, {scene1[0], scene1[1], scene3});
  Mesh m;
  m.vertices = {{0, 0, 0}, {0.01f, 0, 0}, {0, 0.01f, 0}};
  m.faces = {{0, 1, 2}};
  WritePly(dir + "/models/obj_000001.ply", m, true, 1000.0);
  WritePly(dir + "/models/obj_000012.ply", m, true, 1000.0);
  if (with_images) {
    const std::string s = dir + "/test/000001";
    std::filesystem::create_directories(s + "/rgb");
    std::filesystem::create_directories(s + "/depth");
    std::filesystem::create_directories(s + "/mask_visib");
    WritePng(s + "/rgb/000000.png", ImageU8(16, 12, 3, 50));
    WriteJpeg(s + "/rgb/000005.jpg", ImageU8(16, 12, 3, 90));
    WritePng(s + "/depth/000000.png", ImageU16(16, 12, 1, 7000));  // 700 mm at scale 0.1
    ImageU8 mask(16, 12, 1, 0);
    mask.At(3, 4) = 255;
    WritePng(s + "/mask_visib/000000_000001.png", mask);
  }
}

void ExpectSamePose(const Pose& a, const Pose& b) {
  EXPECT_LT(RotationAngle(a.linear(), b.linear()), 1e-9);
  EXPECT_LT((a.translation() - b.translation()).norm(), 1e-9);  // files hold mm to 1e-6 mm
}

TEST(Bop, WrittenDatasetReadsBack) {
  TempDir tmp;
  const std::string dir = tmp.File("ds");
  WriteDataset(dir, true);
  const BopDataset ds = BopDataset::Open(dir);
  ASSERT_EQ(ds.objects().size(), 2u);
  const BopObjectInfo& b = ds.object(12);
  EXPECT_NEAR(b.diameter, 1.2, 1e-12);
  EXPECT_NEAR(b.bounds.max.z(), 0.36f, 1e-7f);
  ASSERT_EQ(b.symmetries_discrete.size(), 1u);
  ExpectSamePose(b.symmetries_discrete[0], MakePose(AxisAngle(Vec3d::UnitZ(), M_PI), Vec3d(0.001, 0.002, 0)));
  ASSERT_EQ(b.symmetries_continuous.size(), 1u);
  EXPECT_NEAR(b.symmetries_continuous[0].offset.z(), 0.005, 1e-12);
  EXPECT_TRUE(b.Symmetric());
  EXPECT_FALSE(ds.object(1).Symmetric());
  EXPECT_THROW(ds.object(2), Error);
  ASSERT_TRUE(ds.camera().has_value());
  EXPECT_DOUBLE_EQ(ds.camera()->fy, 21.25);

  ASSERT_EQ(ds.images().size(), 3u);
  const BopImage* im0 = ds.FindImage(1, 0);
  const BopImage* im5 = ds.FindImage(1, 5);
  const BopImage* im7 = ds.FindImage(3, 7);
  ASSERT_TRUE(im0 && im5 && im7);
  EXPECT_EQ(ds.FindImage(2, 0), nullptr);
  EXPECT_EQ(ds.FindImage(1, 3), nullptr);
  EXPECT_EQ(ds.FindImage(4, 0), nullptr);
  for (const BopImage& im : ds.images()) EXPECT_EQ(ds.FindImage(im.scene_id, im.im_id), &im);
  EXPECT_DOUBLE_EQ(im0->depth_scale, 0.1);
  EXPECT_DOUBLE_EQ(im0->intrinsics.cx, 7.5);
  EXPECT_EQ(im0->intrinsics.width, 16);
  ASSERT_EQ(im5->gt.size(), 2u);
  EXPECT_EQ(im5->gt[1].obj_id, 12);
  ExpectSamePose(im5->gt[0].camera_from_object, SomePose(1.3, 0.01));
  ASSERT_EQ(im5->gt_info.size(), 2u);
  EXPECT_EQ(im5->gt_info[1].bbox_obj[3], 4);
  EXPECT_NEAR(im5->gt_info[0].visib_fract, 5.0 / 12, 1e-15);
  ASSERT_TRUE(im5->camera_from_world.has_value());
  ExpectSamePose(*im5->camera_from_world, SomePose(2.0, 0.3));
  ASSERT_EQ(im5->photos.size(), 1u);
  EXPECT_TRUE(im0->photos.empty());
  EXPECT_TRUE(im7->gt.empty());
  EXPECT_TRUE(im7->gt_info.empty());

  // Optional folders really are optional.
  EXPECT_FALSE(im0->rgb_path.empty());
  EXPECT_NE(im5->rgb_path.find(".jpg"), std::string::npos);
  EXPECT_TRUE(im5->depth_path.empty());
  EXPECT_TRUE(im7->rgb_path.empty());
  const RgbdFrame f0 = ds.LoadFrame(*im0);
  EXPECT_TRUE(f0.Check().empty()) << f0.Check();
  EXPECT_FLOAT_EQ(f0.depth.At(0, 0), 0.7f);
  const RgbdFrame f5 = ds.LoadFrame(*im5);
  EXPECT_TRUE(f5.depth.Empty());
  // Up in the camera frame from cam_R_w2c (world = robot base, z up), absent without it.
  EXPECT_EQ(f0.up.has_value(), im0->camera_from_world.has_value());
  ASSERT_TRUE(f5.up.has_value());
  EXPECT_TRUE(f5.up->isApprox(im5->camera_from_world->linear() * Vec3d::UnitZ(), 1e-12));
  EXPECT_EQ(f5.color.width, 16);
  EXPECT_THROW(ds.LoadFrame(*im7), Error);
  EXPECT_TRUE(im0->MaskPath(0, true).empty());
  EXPECT_FALSE(im0->MaskPath(1, true).empty());
  EXPECT_TRUE(im0->MaskPath(1, false).empty());
  EXPECT_EQ(ds.LoadMask(*im0, 1, true).At(3, 4), 255);
  EXPECT_THROW(ds.LoadMask(*im0, 0, true), Error);
  EXPECT_THROW(ds.LoadMask(*im0, 2, true), Error);

  const Mesh model = ds.LoadModel(1);
  EXPECT_NEAR(model.vertices[1].x(), 0.01f, 1e-9f);
  EXPECT_NE(ds.ModelPath(1, true).find("/models/"), std::string::npos);  // no models_eval/
  EXPECT_THROW(ds.ModelPath(3), Error);

  // Another split that does not exist: no images, not an error.
  EXPECT_TRUE(BopDataset::Open(dir, "train").images().empty());
}

TEST(Bop, WritersAreDeterministicAndUseStringKeysAndMillimetres) {
  TempDir tmp;
  WriteDataset(tmp.File("a"), false);
  WriteDataset(tmp.File("b"), false);
  for (const char* f : {"/models/models_info.json", "/camera.json", "/test/000001/scene_gt.json",
                        "/test/000001/scene_camera.json", "/test/000001/scene_gt_info.json",
                        "/test/000001/scene_photos.json", "/test/000003/scene_gt.json"}) {
    EXPECT_EQ(ReadText(tmp.File("a") + f), ReadText(tmp.File("b") + f)) << f;
  }
  EXPECT_FALSE(Exists(tmp.File("a") + "/test/000003/scene_photos.json"));
  EXPECT_FALSE(Exists(tmp.File("a") + "/test/000003/scene_gt_info.json"));
  const std::string info = ReadText(tmp.File("a") + "/models/models_info.json");
  EXPECT_LT(info.find("\"1\": {"), info.find("\"12\": {"));  // numeric order
  EXPECT_NE(info.find("\"diameter\":1200.0,\"min_x\":-10.0,\"min_y\":-20.0"), std::string::npos) << info;
  EXPECT_NE(info.find("\"size_z\":60.0}"), std::string::npos) << info;
  const std::string gt = ReadText(tmp.File("a") + "/test/000001/scene_gt.json");
  EXPECT_NE(gt.find("\"5\": ["), std::string::npos);
  EXPECT_NE(gt.find("700"), std::string::npos);  // cam_t_m2c z in mm
}

TEST(Bop, BadDatasetsGiveErrorsNamingTheFile) {
  TempDir tmp;
  const std::string dir = tmp.File("ds");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "not a folder");
  WriteDataset(dir, false);
  const std::string info = dir + "/models/models_info.json";
  const std::string good_info = ReadText(info);
  WriteText(info, "{\"1\": {\"diameter\": 10");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "models_info.json: malformed JSON");
  WriteText(info, "{\"x\": {\"diameter\": 10}}");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "not a non-negative integer id");
  WriteText(info, "{\"1\": {\"size\": 10}}");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "missing key 'diameter'");
  WriteText(info, "{\"1\": {\"diameter\": 10, \"symmetries_discrete\": [[2,0,0,0, 0,1,0,0, 0,0,1,0, 0,0,0,1]]}}");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "not a rotation");
  WriteText(info, good_info);

  const std::string gt = dir + "/test/000001/scene_gt.json";
  const std::string good_gt = ReadText(gt);
  WriteText(gt, "{\"0\": [{\"obj_id\": 1, \"cam_R_m2c\": [1, 0, 0, 0, 1, 0, 0, 0], \"cam_t_m2c\": [0, 0, 1]}]}");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "scene_gt.json");
  WriteText(gt, "{\"0\": [{\"obj_id\": 1, \"cam_R_m2c\": [1, 0, 0, 0, 1, 0, 0, 0, -1], \"cam_t_m2c\": [0, 0, 1]}]}");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "not a rotation");
  WriteText(gt, good_gt);
  const std::string gi = dir + "/test/000001/scene_gt_info.json";
  WriteText(gi, "{\"0\": [{}]}");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "one per ground-truth instance");
  std::filesystem::remove(gi);
  EXPECT_EQ(BopDataset::Open(dir).images().size(), 3u);  // scene_gt_info.json is optional

  std::filesystem::remove(dir + "/test/000003/scene_camera.json");
  EXPECT_EQ(BopDataset::Open(dir).images().size(), 2u);  // camera.json serves scene 3's images
  const std::string camera = ReadText(dir + "/camera.json");
  std::filesystem::remove(dir + "/camera.json");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "000003/scene_camera.json: missing");
  WriteText(dir + "/camera.json", camera);
  std::filesystem::remove(info);
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "models_info.json: missing");
}

// R * (I + E) with |E_ij| about `size`: a rotation to annotation precision (LINEMOD's).
std::string NearRotationText(const Mat3d& r, double size) {
  Mat3d e;
  e << 0.3, -0.8, 0.5, 0.9, -0.2, -0.6, 0.1, 0.7, -0.4;
  const Mat3d m = r * (Mat3d::Identity() + size * e);
  std::string out;
  for (int i = 0; i < 9; ++i) out += (i ? ", " : "") + std::to_string(m(i / 3, i % 3));
  return out;
}

TEST(Bop, AnnotationPrecisionRotationsAreOrthonormalised) {
  TempDir tmp;
  const std::string dir = tmp.File("ds");
  WriteDataset(dir, false);
  const std::string gt = dir + "/test/000001/scene_gt.json";
  std::filesystem::remove(dir + "/test/000001/scene_gt_info.json");
  const Mat3d r = AxisAngle(Vec3d(1, 2, 3).normalized(), 0.7);
  // LM-O's worst annotations: max |(R^T R - I)_ij| about 9e-3, det about 1.014.
  auto scene_gt = [&](const std::string& second_r) {
    return "{\"0\": [{\"obj_id\": 1, \"cam_R_m2c\": [1, 0, 0, 0, 1, 0, 0, 0, 1], \"cam_t_m2c\": [0, 0, 700]}, "
           "{\"obj_id\": 12, \"cam_R_m2c\": [" + second_r + "], \"cam_t_m2c\": [10, 20, 800]}], \"5\": []}";
  };
  WriteText(gt, scene_gt(NearRotationText(r, 6e-3)));
  const BopDataset ds = BopDataset::Open(dir);
  const Mat3d read = ds.images()[0].gt[1].camera_from_object.linear();
  EXPECT_LT((read.transpose() * read - Mat3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_NEAR(read.determinant(), 1.0, 1e-12);
  EXPECT_LT(RotationAngle(read, r), 0.01);  // the nearest rotation is near the intended one

  // A reflection and a scaled matrix are refused, naming file, image and instance.
  Mat3d reflection = r;
  reflection.col(2) *= -1;
  WriteText(gt, scene_gt(NearRotationText(reflection, 0)));
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "scene_gt.json: image 0[1]: R is not a rotation matrix (det = -");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "reflection");
  WriteText(gt, scene_gt(NearRotationText(1.05 * r, 0)));
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "scene_gt.json: image 0[1]: R is not a rotation matrix (max |(R^T R - I)_ij|");
  WriteText(gt, scene_gt(NearRotationText(r, 0.03)));  // beyond the 2e-2 tolerance
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "exceeds the tolerance 0.02");
  WriteText(gt, scene_gt("1, 2, 3, 4, 5, 6, 7, 8, 10"));
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "image 0[1]: R is not a rotation");

  // The same tolerance for scene_camera.json's cam_R_w2c and result CSVs.
  const std::string csv = tmp.File("r.csv");
  auto csv_row = [](std::string rotation) {  // the CSV's R is space-separated
    for (char& c : rotation)
      if (c == ',') c = ' ';
    return "scene_id,im_id,obj_id,score,R,t,time\n1,0,1,0.5," + rotation + ",0 0 700,1\n";
  };
  WriteText(csv, csv_row(NearRotationText(r, 6e-3)));
  const std::vector<PoseEstimate> rows = ReadResultsCsv(csv);
  ASSERT_EQ(rows.size(), 1u);
  const Mat3d rr = rows[0].camera_from_object.linear();
  EXPECT_LT((rr.transpose() * rr - Mat3d::Identity()).cwiseAbs().maxCoeff(), 1e-12);
  WriteText(csv, csv_row(NearRotationText(1.05 * r, 0)));
  EXPECT_ERROR_WITH(ReadResultsCsv(csv), "r.csv: line 2: R is not a rotation matrix");
}

BopDataset OpenForDetection(const std::string& dir) {
  BopReadOptions options;
  options.ground_truth = false;
  return BopDataset::Open(dir, options);
}

TEST(Bop, DetectionNeverReadsGroundTruthAndListsImageFiles) {
  TempDir tmp;
  const std::string dir = tmp.File("ds");
  WriteDataset(dir, true);
  // Ground truth that would not parse: detection never opens it.
  WriteText(dir + "/test/000001/scene_gt.json", "{not json");
  WriteText(dir + "/test/000001/scene_gt_info.json", "{not json");
  EXPECT_ERROR_WITH(BopDataset::Open(dir), "scene_gt.json: malformed JSON");
  BopDataset ds = OpenForDetection(dir);
  // Images with files: scene 1's 0 (rgb + depth) and 5 (jpg); scene 3's image 7 has none.
  ASSERT_EQ(ds.images().size(), 2u);
  EXPECT_EQ(ds.images()[0].im_id, 0);
  EXPECT_EQ(ds.images()[1].im_id, 5);
  EXPECT_TRUE(ds.images()[0].gt.empty());
  EXPECT_TRUE(ds.images()[1].photos.empty());
  // Without scene_gt.json at all (a hidden test set) too.
  std::filesystem::remove(dir + "/test/000001/scene_gt.json");
  std::filesystem::remove(dir + "/test/000001/scene_gt_info.json");
  EXPECT_EQ(OpenForDetection(dir).images().size(), 2u);
  EXPECT_EQ(BopDataset::Open(dir).images().size(), 3u);  // evaluation lists scene_camera.json's
  // An image file without a scene_camera.json entry gets camera.json's intrinsics.
  WritePng(dir + "/test/000001/depth/000009.png", ImageU16(16, 12, 1, 5000));
  ds = OpenForDetection(dir);
  ASSERT_EQ(ds.images().size(), 3u);
  EXPECT_EQ(ds.images()[2].im_id, 9);
  EXPECT_DOUBLE_EQ(ds.images()[2].intrinsics.fx, Camera().fx);
  EXPECT_NEAR(ds.LoadFrame(ds.images()[2]).depth.At(3, 3), 0.5, 1e-6);  // camera.json's 0.1 mm
}

TEST(Bop, TestTargetsSelectImagesAndObjects) {
  TempDir tmp;
  const std::string dir = tmp.File("ds");
  WriteDataset(dir, true);
  WriteText(dir + "/test_targets_bop19.json",
            "[{\"im_id\": 5, \"inst_count\": 2, \"obj_id\": 12, \"scene_id\": 1},"
            " {\"im_id\": 5, \"inst_count\": 1, \"obj_id\": 1, \"scene_id\": 1}]");
  for (const BopDataset& ds : {OpenForDetection(dir), BopDataset::Open(dir)}) {
    ASSERT_EQ(ds.images().size(), 1u);
    const BopImage& im = ds.images()[0];
    EXPECT_EQ(im.im_id, 5);
    ASSERT_EQ(im.targets.size(), 2u);
    EXPECT_EQ(im.targets[0].obj_id, 12);
    EXPECT_EQ(im.targets[0].inst_count, 2);
    EXPECT_NE(ds.targets_file().find("test_targets_bop19.json"), std::string::npos);
  }
  WriteText(dir + "/test_targets_bop19.json", "[{\"im_id\": 5, \"obj_id\": -1, \"scene_id\": 1}]");
  EXPECT_ERROR_WITH(OpenForDetection(dir), "test_targets_bop19.json[0]: 'obj_id' must be a non-negative integer");
  WriteText(dir + "/test_targets_bop19.json", "{}");
  EXPECT_ERROR_WITH(OpenForDetection(dir), "test_targets_bop19.json: expected a list");
}

TEST(Bop, PerImageCamerasAndDepthScales) {
  TempDir tmp;
  const std::string dir = tmp.File("ds");
  WriteDataset(dir, true);
  // Image 0 has its own cam_K and depth_scale 0.25 (camera.json says 0.1).
  WriteText(dir + "/test/000001/scene_camera.json",
            "{\"0\": {\"cam_K\": [30, 0, 8, 0, 31, 6, 0, 0, 1], \"depth_scale\": 0.25},"
            " \"5\": {\"cam_K\": [20.5, 0, 7.5, 0, 21.25, 5.75, 0, 0, 1]}}");
  const BopDataset ds = OpenForDetection(dir);
  ASSERT_EQ(ds.images().size(), 2u);
  EXPECT_DOUBLE_EQ(ds.images()[0].intrinsics.fx, 30);
  EXPECT_DOUBLE_EQ(ds.images()[0].intrinsics.cy, 6);
  EXPECT_DOUBLE_EQ(ds.images()[0].depth_scale, 0.25);
  EXPECT_DOUBLE_EQ(ds.images()[1].depth_scale, 0.1);  // camera.json's default
  const RgbdFrame frame = ds.LoadFrame(ds.images()[0]);
  EXPECT_NEAR(frame.depth.At(2, 2), 7000 * 0.25 / 1000, 1e-6);
  EXPECT_DOUBLE_EQ(frame.intrinsics.fx, 30);
}

TEST(Bop, ReadBopCameraTakesCameraJsonOrSceneCameraJson) {
  TempDir tmp;
  const std::string cam = tmp.File("camera.json");
  WriteCameraJson(cam, Camera(), 0.1);
  BopCamera c = ReadBopCamera(cam);
  EXPECT_EQ(c.intrinsics.width, 16);
  EXPECT_DOUBLE_EQ(c.depth_scale, 0.1);
  const std::string scene = tmp.File("scene_camera.json");
  WriteText(scene, "{\"1\": {\"cam_K\": [1066.778, 0.0, 312.9869, 0.0, 1067.487, 241.3109, 0.0, 0.0, 1.0], "
                   "\"depth_scale\": 0.1, \"cam_R_w2c\": [1, 0, 0, 0, -1, 0, 0, 0, -1], \"cam_t_w2c\": [0, 0, 1000]}, "
                   "\"2\": {\"cam_K\": [500, 0, 320, 0, 500, 240, 0, 0, 1]}}");
  c = ReadBopCamera(scene, 1);
  ASSERT_TRUE(c.camera_from_world.has_value());  // a camera looking straight down from 1 m
  EXPECT_TRUE((c.camera_from_world->linear() * Vec3d::UnitZ()).isApprox(Vec3d(0, 0, -1)));
  EXPECT_NEAR(c.camera_from_world->translation().z(), 1.0, 1e-12);
  EXPECT_FALSE(ReadBopCamera(scene, 2).camera_from_world.has_value());
  EXPECT_DOUBLE_EQ(c.intrinsics.fx, 1066.778);
  EXPECT_DOUBLE_EQ(c.intrinsics.cy, 241.3109);
  EXPECT_EQ(c.intrinsics.width, 0);  // the caller takes the size from the image
  EXPECT_DOUBLE_EQ(c.depth_scale, 0.1);
  EXPECT_DOUBLE_EQ(ReadBopCamera(scene, 2).depth_scale, 1.0);
  EXPECT_ERROR_WITH(ReadBopCamera(scene), "2 images needs --image-id");
  EXPECT_ERROR_WITH(ReadBopCamera(scene, 3), "no image 3");
  WriteText(scene, "{\"1\": {\"cam_K\": [0, 0, 312, 0, 1067, 241, 0, 0, 1]}}");
  EXPECT_ERROR_WITH(ReadBopCamera(scene), "non-positive focal lengths");
  WriteText(cam, "{\"fx\": 500, \"fy\": 500, \"cx\": 320, \"cy\": 240, \"width\": 640.5, \"height\": 480}");
  EXPECT_ERROR_WITH(ReadBopCamera(cam), "whole numbers of pixels");
  WriteText(cam, "[1, 2]");
  EXPECT_ERROR_WITH(ReadBopCamera(cam), "expected a BOP camera.json");
}

// The real BOP-format sets of ../shared/data/real read as the BOP toolkit reads them.
TEST(Bop, SharedRealSetsRead) {
  const std::string ycbv = kData + "/real/ycbv_2frames";
  if (!Exists(ycbv + "/models/models_info.json")) GTEST_SKIP() << ycbv << " absent";
  const BopDataset ds = BopDataset::Open(ycbv);
  ASSERT_EQ(ds.images().size(), 2u);
  EXPECT_EQ(ds.images()[0].targets.size(), 3u);
  EXPECT_EQ(ds.images()[1].targets.size(), 4u);
  EXPECT_DOUBLE_EQ(ds.images()[0].depth_scale, 0.1);
  const RgbdFrame frame = ds.LoadFrame(ds.images()[0]);
  EXPECT_EQ(frame.depth.width, 640);
  // Depth unit 0.1 mm: the frame's median valid depth is a table scene's, 0.5-1.5 m.
  std::vector<float> z;
  for (float d : frame.depth.data)
    if (d > 0) z.push_back(d);
  ASSERT_GT(z.size(), 100000u);
  std::nth_element(z.begin(), z.begin() + z.size() / 2, z.end());
  EXPECT_GT(z[z.size() / 2], 0.5f);
  EXPECT_LT(z[z.size() / 2], 1.5f);
  EXPECT_EQ(OpenForDetection(ycbv).images().size(), 2u);

  const std::string sygrid = kData + "/real/sygrid_pile0";
  const BopDataset pile = OpenForDetection(sygrid);
  ASSERT_EQ(pile.images().size(), 1u);
  EXPECT_NE(pile.images()[0].rgb_path.find(".jpg"), std::string::npos);
  EXPECT_EQ(pile.LoadFrame(pile.images()[0]).color.channels, 3);
  EXPECT_EQ(BopDataset::Open(sygrid).images()[0].gt.size(), 15u);
}

TEST(Bop, SharedLmoModelsInfo) {
  const std::string dir = kData + "/lmo";
  if (!Exists(dir + "/models/models_info.json")) GTEST_SKIP() << dir << " absent";
  const BopDataset ds = BopDataset::Open(dir);
  EXPECT_EQ(ds.objects().size(), 8u);
  EXPECT_NEAR(ds.object(1).diameter, 0.102099, 1e-9);
  EXPECT_NEAR(ds.object(1).bounds.min.x(), -0.0379343f, 1e-7f);
  EXPECT_EQ(ds.object(10).symmetries_discrete.size(), 1u);
  EXPECT_NEAR(ds.object(10).symmetries_discrete[0].translation().y(), 0.000694388, 1e-6);
  EXPECT_TRUE(ds.object(11).Symmetric());
  EXPECT_FALSE(ds.object(8).Symmetric());
  ASSERT_TRUE(ds.camera().has_value());
  EXPECT_DOUBLE_EQ(ds.camera()->fx, 572.4114);
  EXPECT_NE(ds.ModelPath(1, true).find("models_eval"), std::string::npos);
  EXPECT_EQ(ds.LoadModel(1, true).vertices.size(), 2825u);
}

// ----------------------------------------------------------------------------- result CSV

TEST(ResultsCsv, RoundTrip) {
  TempDir tmp;
  std::vector<PoseEstimate> in(3);
  for (int i = 0; i < 3; ++i) {
    in[i].scene_id = 1 + i / 2;
    in[i].im_id = i * 10;
    in[i].obj_id = 5 + i;
    in[i].score = 0.125 * i + 1e-9;
    in[i].camera_from_object = SomePose(0.4 * i + 0.1, 0.01 * i);
    in[i].time = i == 2 ? -1 : 0.37;
  }
  const std::string path = tmp.File("r.csv");
  WriteResultsCsv(path, in);
  EXPECT_EQ(ReadText(path).substr(0, 38), "scene_id,im_id,obj_id,score,R,t,time\n1");
  const std::vector<PoseEstimate> out = ReadResultsCsv(path);
  ASSERT_EQ(out.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(out[i].scene_id, in[i].scene_id);
    EXPECT_EQ(out[i].im_id, in[i].im_id);
    EXPECT_EQ(out[i].obj_id, in[i].obj_id);
    EXPECT_EQ(out[i].score, in[i].score);
    EXPECT_EQ(out[i].time, in[i].time);
    ExpectSamePose(out[i].camera_from_object, in[i].camera_from_object);
  }
  // bop_toolkit's own rows (6-digit rotations) and CRLF line ends read too.
  WriteText(path, "scene_id,im_id,obj_id,score,R,t,time\r\n2,3,1,0.9,1 0 0 0 0.999999 0 0 0 1,10 -20 700.5,1.5\r\n");
  const auto rows = ReadResultsCsv(path);
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_NEAR(rows[0].camera_from_object.translation().z(), 0.7005, 1e-12);
}

TEST(ResultsCsv, BadRowsNameFileAndLine) {
  TempDir tmp;
  const std::string p = tmp.File("bad.csv");
  const std::string head = "scene_id,im_id,obj_id,score,R,t,time\n";
  const std::string r = "1 0 0 0 1 0 0 0 1";
  WriteText(p, "");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "empty file");
  WriteText(p, "scene_id,im_id,obj_id,score,R,t\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "lacks column 'time'");
  WriteText(p, head + "1,2,3,0.5," + r + ",0 0 1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "line 2: 6 columns");
  WriteText(p, head + "1,2,3,0.5," + r + ",0 0,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "t has 2 numbers");
  WriteText(p, head + "\n1,2,3,0.5,1 0 0 0 1 0 0 0,0 0 1,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "line 3: R has 8 numbers");
  WriteText(p, head + "1,2,3,high," + r + ",0 0 1,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "score value 'high'");
  WriteText(p, head + "1,x,3,0.5," + r + ",0 0 1,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "im_id 'x'");
  WriteText(p, head + "1,2,3,0.5,1 0 0 0 1 0 0 0 -1,0 0 1,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "not a rotation");
  WriteText(p, head + "1,2,3,0.5,2 0 0 0 2 0 0 0 2,0 0 1,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "not a rotation");
  WriteText(p, head + "1,2,3,0.5," + r + ",0 nan 1,1\n");
  EXPECT_ERROR_WITH(ReadResultsCsv(p), "not a finite number");
  WriteText(p, head + "1,2,3,0.5," + r + ",0 0 1,1\n");
  EXPECT_EQ(ReadResultsCsv(p).size(), 1u);  // the same row, valid, reads
}

}  // namespace
}  // namespace pickpose
