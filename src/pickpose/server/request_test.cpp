#include "pickpose/server/request.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"

namespace pickpose {
namespace {

std::string Message(const std::map<std::string, std::string>& fields, const RequestLimits& limits = {}) {
  try {
    ParseDetectRequest(fields, limits);
  } catch (const Error& e) {
    return e.what();
  }
  return "no error";
}


std::string DepthPng(int w, int h, std::uint16_t value) {
  ImageU16 depth(w, h, 1);
  for (auto& v : depth.data) v = value;
  return EncodePng(depth);
}

std::map<std::string, std::string> Fields() {
  return {{"depth", DepthPng(8, 6, 1000)},
          {"color", EncodePng(ImageU8(8, 6, 3, 90))},
          {"camera", R"({"fx": 5, "fy": 5, "cx": 4, "cy": 3, "depth_scale": 0.5})"}};
}

TEST(DetectRequest, ParsesEveryField) {
  auto f = Fields();
  f["obj_ids"] = "5, 1,5";
  f["method"] = "cppf";
  f["roi"] = "2,1,5,4";
  f["base_from_camera"] = R"({"R": [0,-1,0, 1,0,0, 0,0,1], "t": [0.1, 0.2, 0.9]})";
  f["judge"] = "1";
  f["grasp"] = "suction";
  f["max_detections"] = "3";
  const DetectRequest r = ParseDetectRequest(f);
  EXPECT_EQ(r.frame.intrinsics.width, 8);
  EXPECT_EQ(r.frame.intrinsics.height, 6);
  EXPECT_FLOAT_EQ(r.frame.depth.At(3, 2), 0.5f);  // 1000 * 0.5 mm
  EXPECT_EQ(r.frame.depth.At(0, 0), 0.0f);        // outside the roi
  EXPECT_EQ(r.frame.color.channels, 3);
  EXPECT_EQ(r.obj_ids, (std::vector<int>{5, 1}));
  EXPECT_EQ(r.method, "cppf");
  ASSERT_TRUE(r.base_from_camera.has_value());
  EXPECT_NEAR((*r.base_from_camera * Vec3d(1, 0, 0)).y(), 1.2, 1e-12);
  EXPECT_TRUE(r.judge);
  EXPECT_EQ(r.grasp, "suction");
  EXPECT_EQ(r.max_detections, 3);
  EXPECT_TRUE(r.frame.Check().empty());
}

TEST(DetectRequest, NamesTheFieldAndTheProblem) {
  const auto with = [](const std::string& name, const std::string& value) {
    auto f = Fields();
    f[name] = value;
    return f;
  };
  const auto without = [](const std::string& name) {
    auto f = Fields();
    f.erase(name);
    return f;
  };
  EXPECT_NE(Message(without("depth")).find("field 'depth' is missing"), std::string::npos);
  EXPECT_NE(Message(without("camera")).find("field 'camera' is missing"), std::string::npos);
  EXPECT_NE(Message(with("obj_id", "5")).find("unknown field 'obj_id'"), std::string::npos);
  EXPECT_NE(Message(with("depth", "garbage")).find("field 'depth'"), std::string::npos);
  EXPECT_NE(Message(with("depth", EncodePng(ImageU8(8, 6, 3, 1)))).find("single-channel"), std::string::npos);
  EXPECT_NE(Message(with("color", "\x89PNG\r\n\x1a\n broken")).find("field 'color'"), std::string::npos);
  EXPECT_NE(Message(with("color", EncodePng(ImageU8(9, 6, 3, 1)))).find("field 'color' is 9x6 but field 'depth' is 8x6"),
            std::string::npos);
  EXPECT_NE(Message(with("camera", "{fx: 5}")).find("field 'camera': not valid JSON"), std::string::npos);
  EXPECT_NE(Message(with("camera", R"({"fx": 5, "fy": 5, "cx": 4, "cy": 3})")).find("missing \"depth_scale\""), std::string::npos);
  EXPECT_NE(Message(with("camera", R"({"fx": -5, "fy": 5, "cx": 4, "cy": 3, "depth_scale": 1})")).find("focal lengths"),
            std::string::npos);
  EXPECT_NE(Message(with("camera", R"({"fx": 5, "fy": 5, "cx": 4, "cy": 3, "depth_scale": 1, "width": 640, "height": 480})"))
                .find("says 640x480 but field 'depth' is 8x6"),
            std::string::npos);
  EXPECT_NE(Message(with("obj_ids", "1,x")).find("field 'obj_ids': 'x'"), std::string::npos);
  EXPECT_NE(Message(with("roi", "9,9,20,20")).find("field 'roi'"), std::string::npos);
  EXPECT_NE(Message(with("base_from_camera", R"({"R": [1,0,0, 0,1,0, 0,0,2], "t": [0,0,0]})")).find("R is not a rotation"),
            std::string::npos);
  EXPECT_NE(Message(with("base_from_camera", R"({"R": [1,0,0], "t": [0,0,0]})")).find("9 numbers"), std::string::npos);
  EXPECT_NE(Message(with("judge", "yes")).find("field 'judge'"), std::string::npos);
  EXPECT_NE(Message(with("grasp", "magnet")).find("field 'grasp'"), std::string::npos);
  EXPECT_NE(Message(with("max_detections", "-2")).find("field 'max_detections'"), std::string::npos);
  RequestLimits small;
  small.max_side = 7;
  EXPECT_NE(Message(Fields(), small).find("8x6 pixels; at most 7 per side"), std::string::npos);
}

// A stream frame is checked on arrival from the headers alone; its pixels are decoded later.
TEST(DetectRequest, CheckReadsHeadersOnly) {
  auto f = Fields();
  f["depth"] = DepthPng(64, 48, 1000);
  f["color"] = EncodePng(ImageU8(64, 48, 3, 90));
  f["depth"].resize(f["depth"].size() - 20);  // the pixels are cut, the header is intact
  EXPECT_NO_THROW(CheckDetectFields(f));
  EXPECT_NE(Message(f).find("field 'depth'"), std::string::npos);
  f["color"] = EncodePng(ImageU8(65, 48, 3, 90));
  EXPECT_THROW(CheckDetectFields(f), Error);
  f.erase("camera");
  EXPECT_THROW(CheckDetectFields(f), Error);
}

// The keypoint method reads colour only: its frames may come without depth, never without colour.
TEST(DetectRequest, KeypointFramesNeedNoDepth) {
  auto f = Fields();
  f.erase("depth");
  EXPECT_NE(Message(f).find("field 'depth' is missing"), std::string::npos);
  f["method"] = "keypoints";
  const DetectRequest r = ParseDetectRequest(f);
  EXPECT_TRUE(r.frame.depth.Empty());
  EXPECT_EQ(r.frame.color.width, 8);
  EXPECT_EQ(r.frame.intrinsics.height, 6);
  f.erase("color");
  EXPECT_NE(Message(f).find("field 'color' is missing"), std::string::npos);
}

TEST(DetectRequest, PoseJsonRoundTrips) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(0.7, Vec3d(1, 2, 3).normalized()).toRotationMatrix();
  p.translation() = Vec3d(0.1, -0.2, 1.5);
  const Pose q = ParsePoseJson(PoseJson(p), "pose");
  EXPECT_TRUE(q.isApprox(p, 1e-12));
}

}  // namespace
}  // namespace pickpose
