// Tests of the real-object-vs-photo judgments (judge.h) on crafted depth images: a box on a
// table and a printed card of it lying at the same place, seen from 45 degrees (PVNet picking
// paper, Sec. 3.3 and Fig. 6), the card candidate offset along the viewing ray, empty crops and
// bad inputs.
#include "pickpose/judge/judge.h"
#include "pickpose/geometry/zbuffer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

Intrinsics Camera() { return Intrinsics{640, 480, 600.0, 600.0, 319.5, 239.5}; }

// A closed box mesh of `size` (metres) centred at the origin, faces counter-clockwise outside.
Mesh BoxMesh(const Vec3d& size) {
  Mesh m;
  for (int c = 0; c < 8; ++c)
    m.vertices.push_back(Vec3f((c & 1 ? 0.5f : -0.5f) * static_cast<float>(size.x()),
                               (c & 2 ? 0.5f : -0.5f) * static_cast<float>(size.y()),
                               (c & 4 ? 0.5f : -0.5f) * static_cast<float>(size.z())));
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.faces.emplace_back(f[0], f[1], f[2]);
    m.faces.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

Pose Translation(const Vec3d& t) {
  Pose p = Pose::Identity();
  p.translation() = t;
  return p;
}

// Translation, then a turn of `yaw_deg` about the world's vertical.
Pose Placed(const Vec3d& t, double yaw_deg) {
  Pose p = Translation(t);
  p.linear() = Eigen::AngleAxisd(yaw_deg * kPi / 180, Vec3d::UnitZ()).toRotationMatrix();
  return p;
}

// World z up, table at z = 0; the camera 0.6 m from the box centre, `elevation_deg` above the
// table (45: the paper's viewpoint; 70: the simulator's largest tilt, 20 degrees from straight
// down), image y pointing down the world.
const Vec3d kBoxSize(0.10, 0.08, 0.06);
const Vec3d kBoxCentre(0, 0, 0.03);
Pose CameraFromWorld(double elevation_deg = 45) {
  const double e = elevation_deg * kPi / 180;
  const Vec3d dir(0, std::cos(e), -std::sin(e));  // viewing direction
  const Vec3d centre = kBoxCentre, eye = centre - 0.6 * dir;
  Mat3d world_from_camera_r;
  world_from_camera_r.col(0) = Vec3d::UnitX();
  world_from_camera_r.col(2) = dir;
  world_from_camera_r.col(1) = dir.cross(Vec3d::UnitX());
  Pose world_from_camera = Pose::Identity();
  world_from_camera.linear() = world_from_camera_r;
  world_from_camera.translation() = eye;
  return world_from_camera.inverse();
}

// The nearer of two depth images (0 = none).
ImageF Nearest(const ImageF& a, const ImageF& b) {
  ImageF out = a;
  for (std::size_t i = 0; i < out.data.size(); ++i)
    if (b.data[i] > 0 && (out.data[i] == 0 || b.data[i] < out.data[i])) out.data[i] = b.data[i];
  return out;
}

ImageF TableDepth(double elevation_deg) {
  return RenderMeshDepth(BoxMesh(Vec3d(2, 2, 0.02)), CameraFromWorld(elevation_deg) * Translation(Vec3d(0, 0, -0.01)),
                     Camera());
}

struct Scene {
  ImageF depth;
  Pose camera_from_candidate;
};

// The real box on the table; the candidate is its true pose.
Scene RealBox(double elevation_deg = 45, double yaw_deg = 0) {
  const Pose camera_from_box = CameraFromWorld(elevation_deg) * Placed(kBoxCentre, yaw_deg);
  return {Nearest(TableDepth(elevation_deg), RenderMeshDepth(BoxMesh(kBoxSize), camera_from_box, Camera())),
          camera_from_box};
}

// A 0.5 mm card lying on the table where the box was; the candidate is the box as the photo shows
// it (its centre on the card: half of it below the table), moved `offset` metres along the
// viewing ray (positive: away from the camera).
Scene PhotoCard(double offset = 0, double elevation_deg = 45, double yaw_deg = 0) {
  const Pose camera_from_card = CameraFromWorld(elevation_deg) * Placed(Vec3d(0, 0, 0.00025), yaw_deg);
  const ImageF card = RenderMeshDepth(BoxMesh(Vec3d(0.14, 0.11, 0.0005)), camera_from_card, Camera());
  Pose candidate = CameraFromWorld(elevation_deg) * Placed(Vec3d(0, 0, 0.0005), yaw_deg);
  candidate.translation() += offset * candidate.translation().normalized();
  return {Nearest(TableDepth(elevation_deg), card), candidate};
}

Bounds BoxBounds() {
  Bounds b;
  for (const Vec3f& v : BoxMesh(kBoxSize).vertices) b.Extend(v);
  return b;
}

TEST(FitSliceQuadratic, RecoversAnExactQuadratic) {
  std::vector<int> p;
  for (int i = 1; i <= 10; ++i) p.push_back(300 - 70 * i + 6 * i * i);
  const Vec3d a = FitSliceQuadratic(p);
  EXPECT_NEAR(a(0), 300, 1e-6);
  EXPECT_NEAR(a(1), -70, 1e-6);
  EXPECT_NEAR(a(2), 6, 1e-7);
}

TEST(FitSliceQuadratic, PeakInTheMiddleIsConcave) {
  EXPECT_LT(FitSliceQuadratic({0, 0, 5, 40, 80, 80, 40, 5, 0, 0})(2), 0);
  EXPECT_GT(FitSliceQuadratic({80, 40, 5, 0, 0, 0, 0, 5, 40, 80})(2), 0);
  EXPECT_THROW(FitSliceQuadratic({1, 2}), Error);
}

TEST(JudgeBySlices, DefaultRuleAcceptsTheBoxAndRejectsTheCardCutDiagonally) {
  // Defaults (rule "lowest", the crop's depth range, box grown by 1 cm), seen from 45 degrees
  // (the paper's view) and 70: the box's faces and the table beside it spread over the slices
  // and the fit stays positive.
  for (const double elevation : {45.0, 70.0}) {
    const Scene real = RealBox(elevation);
    const SliceJudgment r = JudgeBySlices(real.depth, Camera(), real.camera_from_candidate, BoxBounds());
    EXPECT_EQ(r.verdict, JudgeVerdict::kReal) << elevation << ": " << r.reason;
    ASSERT_EQ(r.counts.size(), 10u);
    EXPECT_GT(r.points, 1000);
    EXPECT_GE(r.lowest, 0);
  }
  // The print of the box turned 40 degrees about the vertical, seen from 45: the card cuts the
  // box through its middle in a diamond whose widest part lies at middle depths, and the
  // parabola fitted to that peak goes negative at the ends.
  const Scene photo = PhotoCard(0, 45, 40);
  const SliceJudgment p = JudgeBySlices(photo.depth, Camera(), photo.camera_from_candidate, BoxBounds());
  EXPECT_EQ(p.verdict, JudgeVerdict::kPhoto) << p.reason;
  EXPECT_GT(p.points, 1000);
  EXPECT_LT(p.lowest, 0);
  EXPECT_LT(p.counts.front(), p.counts[4]);
  EXPECT_LT(p.counts.back(), p.counts[4]);
  int total = 0;
  for (int c : p.counts) total += c;
  EXPECT_EQ(total, p.points);
}

TEST(JudgeBySlices, SquareOnCardIsALimitation) {
  // Known limitation (docs/judge.md): with the box square to the camera the card cuts it in a
  // rectangle whose points spread evenly over the crop's depth range: no middle peak, and the
  // default rule accepts the card.
  const Scene photo = PhotoCard(0, 45, 0);
  const SliceJudgment p = JudgeBySlices(photo.depth, Camera(), photo.camera_from_candidate, BoxBounds());
  EXPECT_EQ(p.verdict, JudgeVerdict::kReal) << p.reason;
}

TEST(JudgeBySlices, CurvatureRuleOnAStraightDownView) {
  // Rule "curvature" (a2 < 0 rejects) over the box's depth range, seen from straight above: the
  // box's top face fills the nearest slice, the table around it the farthest (the paper's "near
  // and far ends"), a U; the card's points sit at middle depths, the nearest and farthest slices
  // empty.
  SliceJudgeOptions o;
  o.rule = "curvature";
  o.range = "box";
  const Scene real = RealBox(90);
  const SliceJudgment r = JudgeBySlices(real.depth, Camera(), real.camera_from_candidate, BoxBounds(), o);
  EXPECT_EQ(r.verdict, JudgeVerdict::kReal) << r.reason;
  EXPECT_GT(r.coefficients(2), 0);
  const Scene photo = PhotoCard(0, 90);
  const SliceJudgment p = JudgeBySlices(photo.depth, Camera(), photo.camera_from_candidate, BoxBounds(), o);
  EXPECT_EQ(p.verdict, JudgeVerdict::kPhoto) << p.reason;
  EXPECT_LT(p.coefficients(2), 0);
  EXPECT_EQ(p.counts.front(), 0);
  EXPECT_EQ(p.counts.back(), 0);
}

TEST(JudgeBySlices, EachRuleMissesAViewTheOtherGets) {
  // Known limitations (docs/judge.md). From straight above, the default rule sees a U with
  // empty middle slices, whose fitted parabola dips below zero: a photo. From 45 or 70 degrees
  // the box hides the table behind it, its faces fill the nearer slices with a peak in the
  // second or third, and rule "curvature" finds the curve opening downwards: a photo. The depth
  // agreement accepts all three views (below).
  const Scene top = RealBox(90);
  EXPECT_EQ(JudgeBySlices(top.depth, Camera(), top.camera_from_candidate, BoxBounds()).verdict, JudgeVerdict::kPhoto);
  SliceJudgeOptions o;
  o.rule = "curvature";
  o.range = "box";
  for (const double elevation : {45.0, 70.0}) {
    const Scene real = RealBox(elevation);
    const SliceJudgment r = JudgeBySlices(real.depth, Camera(), real.camera_from_candidate, BoxBounds(), o);
    EXPECT_EQ(r.verdict, JudgeVerdict::kPhoto) << elevation << ": " << r.reason;
  }
}

TEST(JudgeBySlices, CardFarFromTheCandidateIsNoData) {
  // 10 cm in front of or behind the card, the box (half-depth 5 cm along the ray) holds no point.
  for (const double offset : {-0.1, 0.1}) {
    const Scene photo = PhotoCard(offset);
    const SliceJudgment p = JudgeBySlices(photo.depth, Camera(), photo.camera_from_candidate, BoxBounds());
    EXPECT_EQ(p.verdict, JudgeVerdict::kNoData) << offset << ": " << p.reason;
    EXPECT_EQ(p.points, 0);
  }
}

TEST(JudgeByDepthAgreement, AcceptsTheBoxAndRejectsTheCardAtTheSamePlace) {
  for (const double elevation : {45.0, 70.0, 90.0}) {
    const Scene real = RealBox(elevation);
    const AgreementJudgment r =
        JudgeByDepthAgreement(real.depth, Camera(), real.camera_from_candidate, BoxMesh(kBoxSize));
    EXPECT_EQ(r.verdict, JudgeVerdict::kReal) << elevation << ": " << r.reason;
    EXPECT_GT(r.agree_fraction, 0.95) << elevation;
    EXPECT_EQ(r.behind, 0) << elevation;

    const Scene photo = PhotoCard(0, elevation);
    const AgreementJudgment p =
        JudgeByDepthAgreement(photo.depth, Camera(), photo.camera_from_candidate, BoxMesh(kBoxSize));
    EXPECT_EQ(p.verdict, JudgeVerdict::kPhoto) << elevation << ": " << p.reason;
    EXPECT_GT(p.behind_fraction, 0.5) << elevation;  // the camera sees the card behind the box's surface
  }
}

TEST(JudgeByDepthAgreement, RejectsTheCardWithTheCandidateAnywhereAlongTheRay) {
  // PVNet paper Fig. 6 b-d: on the card, behind it and in front of it, up to 10 cm. At 45 degrees
  // and 5 cm behind the card the box's top face lies on the card and agrees: the shape test
  // (flat measurement where the box has an edge) rejects it.
  for (const double offset : {-0.10, -0.05, -0.02, 0.0, 0.02, 0.035, 0.05, 0.07, 0.10}) {
    const Scene photo = PhotoCard(offset, 45);
    const AgreementJudgment p =
        JudgeByDepthAgreement(photo.depth, Camera(), photo.camera_from_candidate, BoxMesh(kBoxSize));
    EXPECT_EQ(p.verdict, JudgeVerdict::kPhoto) << offset << " m: " << p.reason;
  }
  for (const double offset : {-0.10, -0.05, -0.02, 0.0, 0.07, 0.10}) {
    const Scene photo = PhotoCard(offset, 70);
    const AgreementJudgment p =
        JudgeByDepthAgreement(photo.depth, Camera(), photo.camera_from_candidate, BoxMesh(kBoxSize));
    EXPECT_EQ(p.verdict, JudgeVerdict::kPhoto) << "70 deg, " << offset << " m: " << p.reason;
  }
}

TEST(JudgeByDepthAgreement, FlatTopOnTheCardSeenSteeplyIsALimitation) {
  // Known limitation (docs/judge.md): seen from 70 degrees, with the candidate 2-4 cm behind the
  // card, the box's flat top lies within the tolerance of the card and its sides are thin
  // slivers in the outline's rim: nothing in the depth tells it from a real box.
  const Scene photo = PhotoCard(0.035, 70);
  const AgreementJudgment p = JudgeByDepthAgreement(photo.depth, Camera(), photo.camera_from_candidate, BoxMesh(kBoxSize));
  EXPECT_EQ(p.verdict, JudgeVerdict::kReal) << p.reason;
  EXPECT_LT(p.rendered_relief, AgreementJudgeOptions{}.min_relief);
}

TEST(JudgeByDepthAgreement, ToleratesAFewMillimetresOfPoseError) {
  Scene real = RealBox();
  real.camera_from_candidate.translation() += Vec3d(0.003, -0.002, 0.004);
  const AgreementJudgment r = JudgeByDepthAgreement(real.depth, Camera(), real.camera_from_candidate, BoxMesh(kBoxSize));
  EXPECT_EQ(r.verdict, JudgeVerdict::kReal) << r.reason;
}

TEST(JudgeByDepthAgreement, OccludedRealObjectIsNotCalledReal) {
  // Where something nearer hides the model, nothing shows the object: with most of it hidden
  // the judgment does not accept (in_front counts the occluded pixels).
  Scene real = RealBox();
  const Pose camera_from_wall = CameraFromWorld() * Translation(Vec3d(0, -0.15, 0.05));
  real.depth = Nearest(real.depth, RenderMeshDepth(BoxMesh(Vec3d(0.3, 0.01, 0.3)), camera_from_wall, Camera()));
  const AgreementJudgment r = JudgeByDepthAgreement(real.depth, Camera(), real.camera_from_candidate, BoxMesh(kBoxSize));
  EXPECT_EQ(r.verdict, JudgeVerdict::kPhoto) << r.reason;
  EXPECT_GT(r.in_front, r.agree);
}

TEST(Judge, EmptyCropIsNoData) {
  const ImageF empty(640, 480, 1, 0.0f);
  const Scene real = RealBox();
  const SliceJudgment s = JudgeBySlices(empty, Camera(), real.camera_from_candidate, BoxBounds());
  EXPECT_EQ(s.verdict, JudgeVerdict::kNoData);
  EXPECT_EQ(s.points, 0);
  EXPECT_FALSE(s.reason.empty());
  const AgreementJudgment a = JudgeByDepthAgreement(empty, Camera(), real.camera_from_candidate, BoxMesh(kBoxSize));
  EXPECT_EQ(a.verdict, JudgeVerdict::kNoData) << a.reason;
  EXPECT_EQ(a.missing, a.judged);
  // A candidate outside the image or behind the camera: no data either.
  const Pose behind = Translation(Vec3d(0, 0, -0.5));
  EXPECT_EQ(JudgeBySlices(real.depth, Camera(), behind, BoxBounds()).verdict, JudgeVerdict::kNoData);
  EXPECT_EQ(JudgeByDepthAgreement(real.depth, Camera(), behind, BoxMesh(kBoxSize)).verdict, JudgeVerdict::kNoData);
  const Pose aside = Translation(Vec3d(3, 0, 0.7));
  EXPECT_EQ(JudgeBySlices(real.depth, Camera(), aside, BoxBounds()).verdict, JudgeVerdict::kNoData);
  EXPECT_EQ(JudgeByDepthAgreement(real.depth, Camera(), aside, BoxMesh(kBoxSize)).verdict, JudgeVerdict::kNoData);
}

TEST(Judge, BadInputsAreErrors) {
  const Scene real = RealBox();
  const Mesh box = BoxMesh(kBoxSize);
  const Pose& pose = real.camera_from_candidate;
  const ImageF small(320, 240, 1, 0.5f);
  EXPECT_THROW(JudgeBySlices(small, Camera(), pose, BoxBounds()), Error);
  EXPECT_THROW(JudgeByDepthAgreement(small, Camera(), pose, box), Error);
  ImageF nan = real.depth;
  nan.At(10, 20) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(JudgeBySlices(nan, Camera(), pose, BoxBounds()), Error);
  EXPECT_THROW(JudgeByDepthAgreement(nan, Camera(), pose, box), Error);
  ImageF negative = real.depth;
  negative.At(1, 1) = -0.3f;
  EXPECT_THROW(JudgeByDepthAgreement(negative, Camera(), pose, box), Error);
  Pose bad = pose;
  bad.translation().x() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(JudgeBySlices(real.depth, Camera(), bad, BoxBounds()), Error);
  EXPECT_THROW(JudgeByDepthAgreement(real.depth, Camera(), bad, box), Error);
  Pose scaled = pose;
  scaled.linear() *= 2.0;
  EXPECT_THROW(JudgeByDepthAgreement(real.depth, Camera(), scaled, box), Error);
  EXPECT_THROW(JudgeByDepthAgreement(real.depth, Camera(), pose, Mesh{}), Error);
  EXPECT_THROW(JudgeBySlices(real.depth, Camera(), pose, Bounds{}), Error);
  EXPECT_THROW(JudgeBySlices(real.depth, Camera(), pose, Mesh{}), Error);
  // The mesh overload uses the mesh's bounds.
  EXPECT_EQ(JudgeBySlices(real.depth, Camera(), pose, box).counts, JudgeBySlices(real.depth, Camera(), pose, BoxBounds()).counts);
  Mesh broken = box;
  broken.faces.emplace_back(0, 1, 99);
  EXPECT_THROW(JudgeByDepthAgreement(real.depth, Camera(), pose, broken), Error);
  SliceJudgeOptions so;
  so.slices = 2;
  EXPECT_THROW(JudgeBySlices(real.depth, Camera(), pose, BoxBounds(), so), Error);
  AgreementJudgeOptions ao;
  ao.min_agree = 1.5;
  EXPECT_THROW(JudgeByDepthAgreement(real.depth, Camera(), pose, box, ao), Error);
  try {
    JudgeBySlices(small, Camera(), pose, BoxBounds());
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("320 x 240"), std::string::npos) << e.what();
  }
}

TEST(RenderMeshDepth, BoxFaceAtTheRightDepth) {
  // The box's near face (z = -0.03 in its frame) 0.5 m ahead: depth 0.47 m at the centre pixel.
  const ImageF d = RenderMeshDepth(BoxMesh(kBoxSize), Translation(Vec3d(0, 0, 0.5)), Camera());
  EXPECT_NEAR(d.At(320, 240), 0.47, 1e-5);
  EXPECT_EQ(d.At(0, 0), 0.0f);
  // Half-width 0.05 m at 0.47 m: 63.8 px either side of the principal point.
  EXPECT_GT(d.At(319 + 62, 240), 0.0f);
  EXPECT_EQ(d.At(319 + 66, 240), 0.0f);
}

}  // namespace
}  // namespace pickpose
