// LPPPF on the two real stacked-box captures of ../shared/data/palletizer (issue 12): both box
// types are taught from one capture (each mesh textured from one box's top face, its corners
// clicked by hand: lpppf/capture_scan.h), then found with the shipped box configuration
// (data/configs/boxes.json: the appearance check on, regions tried from the top down) in the
// other capture, where six small boxes lie in one flush top layer beside one medium box.
//
// The two captures are of the same pallet (nothing moved: sensor noise only), so the five small
// boxes other than the taught one are instances the model never saw; the medium box is the
// taught instance itself. There is no ground truth: each box's pose comes from its four top-face
// corners, clicked by hand in that capture and fitted to its depth like the taught ones (the
// fitted small-box faces measure 260-277 x 157-167 mm against the mesh's 265 x 170 mm, so the
// poses are good to about 5 mm and a few degrees).
//
// Only the pallet's top layer is searched (a pixel region of interest, as cells crop their
// pallet or bin).
//
// A cell recognises the best box, takes it and re-images. Nothing can be taken here, so after
// each round the found box's rendered silhouette is removed from the depth (no measurement
// there, as if the box were gone and the layer below out of view) and the recognisers run again:
// eight rounds for seven boxes. Each round, both models are detected and the detection whose
// print agrees best (the higher NCC, lpppf/appearance.h) is taken.
//
// PICKPOSE_OVERLAY=FILE.png writes the rounds' detections drawn on the capture (docs/planks.md).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "pickpose/eval/overlay.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/zbuffer.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/lpppf/capture_scan.h"
#include "pickpose/pipeline/object_detectors.h"

namespace pickpose {
namespace {

const std::string kPallet = std::string(PICKPOSE_SHARED_DATA) + "/palletizer";
const std::string kSource = PICKPOSE_SOURCE_DIR;

RgbdFrame Capture(const std::string& folder) {
  const BopCamera cam = ReadBopCamera(folder + "/intrinsics.json", std::nullopt);
  return ReadRgbdFrame(folder + "/color_image.png", folder + "/raw_depth.png", cam.intrinsics, cam.depth_scale);
}

std::array<Vec2d, 4> Corners(std::initializer_list<double> uv) {
  std::array<Vec2d, 4> c;
  auto it = uv.begin();
  for (auto& p : c) {
    p.x() = *it++;
    p.y() = *it++;
  }
  return c;
}

// A detection is a box when its centre is within 20 mm of the box's and its up and long axes
// within 5 degrees (the long axis up to its sign: the box is symmetric).
bool Matches(const Pose& found, const Pose& box) {
  const double distance = (found.translation() - box.translation()).norm();
  const double up = found.linear().col(2).dot(box.linear().col(2));
  const double along = std::abs(found.linear().col(0).dot(box.linear().col(0)));
  return distance < 0.020 && up > std::cos(5 * M_PI / 180) && along > std::cos(5 * M_PI / 180);
}

struct BoxType {
  std::string name;
  Mesh mesh;
  std::unique_ptr<PlankDetector> detector;
  std::vector<Pose> boxes;  // hand-fitted poses in the capture searched
  std::vector<bool> found;
};

TEST(Palletizer, TaughtOnOneCaptureLpppfFindsTheFlushTopBoxesOfTheOther) {
  if (!std::filesystem::exists(kPallet + "/small_box/raw_depth.png")) GTEST_SKIP() << kPallet << " absent";
  const RgbdFrame teach = Capture(kPallet + "/medium_box");
  RgbdFrame frame = Capture(kPallet + "/small_box");
  // The pallet's top layer, as a cell crops its pallet (`detect --roi`). Without it the
  // recognisers also take boxes of the lower back row, which have no hand-fitted pose here, and
  // the machine behind (docs/planks.md gives that run too).
  MaskDepthOutsideRoi(frame.depth, ParseRoi("105,298,575,479"));
  const DetectorConfig config = LoadDetectorConfig(kSource + "/data/configs/boxes.json", "lpppf", 0);
  const std::string weights = DefaultPatchWeightsPath();
  auto encoder = std::make_shared<PatchAutoencoder>(PatchAutoencoder::Load(weights));
  const PatchOptions patch = PatchOptionsOf(*encoder, weights);

  std::vector<BoxType> types(2);
  types[0].name = "small";
  types[1].name = "medium";
  // Taught: the small box in the middle of the front layer's back row; the medium box.
  const std::array<Vec2d, 4> taught[2] = {Corners({340, 323, 441, 330, 444, 396, 335, 387}),
                                          Corners({128.75, 302.5, 227.5, 308.75, 217.5, 448.75, 113.75, 443.75})};
  // The boxes of the searched capture: the six small ones of the flush layer (back row l, m, r,
  // then front row), the medium one.
  const std::vector<std::array<Vec2d, 4>> clicked[2] = {
      {Corners({241, 321, 337.5, 331, 334, 391, 235, 382.5}), Corners({340, 323, 441, 330, 444, 396, 335, 387}),
       Corners({446, 331, 552.5, 334, 555, 399, 447.5, 396}), Corners({234, 384, 332.5, 392.5, 327.5, 456, 229, 445}),
       Corners({333, 395, 436, 396, 440, 458, 328, 456}), Corners({454, 406, 560, 404, 562.5, 466, 457.5, 470})},
      {taught[1]}};
  int total = 0;
  for (int t = 0; t < 2; ++t) {
    BoxType& type = types[t];
    const Mesh mesh = ReadMesh(kPallet + "/" + type.name + "_box/" + type.name + "_box_mesh.ply", 0.001);
    const TaughtPose pose = PoseFromTopFaceCorners(mesh, teach, taught[t]);
    const CaptureTexture scan = TextureFromCapture(mesh, pose.camera_from_object, teach);
    EXPECT_GT(scan.texels_seen, 10000) << type.name;
    type.mesh = scan.mesh;
    type.detector = std::make_unique<PlankDetector>(scan.mesh, encoder, patch, PlankConfigOf(config));
    for (const auto& c : clicked[t]) type.boxes.push_back(PoseFromTopFaceCorners(mesh, frame, c).camera_from_object);
    type.found.assign(type.boxes.size(), false);
    total += static_cast<int>(type.boxes.size());
  }

  int right = 0, wrong = 0;
  std::vector<std::pair<int, Pose>> drawn;  // type, pose
  const RgbdFrame original = frame;
  for (int round = 0; round < 8; ++round) {
    int best_type = -1;
    double best_ncc = -2;
    Detection best;
    for (int t = 0; t < 2; ++t) {
      std::vector<double> ncc;
      const std::vector<Detection> dets = types[t].detector->Detect(frame, nullptr, nullptr, nullptr, &ncc);
      if (!dets.empty() && ncc[0] > best_ncc) best_type = t, best_ncc = ncc[0], best = dets[0];
    }
    if (best_type < 0) {
      std::printf("round %d: no detection\n", round + 1);
      break;
    }
    BoxType& type = types[best_type];
    const Pose& pose = best.camera_from_object;
    drawn.emplace_back(best_type, pose);
    int which = -1;
    double nearest = 1e9, up_deg = 0, long_deg = 0;
    for (std::size_t b = 0; b < type.boxes.size(); ++b) {
      if (!type.found[b] && Matches(pose, type.boxes[b])) which = static_cast<int>(b);
      const double d = (pose.translation() - type.boxes[b].translation()).norm() * 1000;
      if (d < nearest) {
        nearest = d;
        const Mat3d& r = pose.linear();
        const Mat3d& g = type.boxes[b].linear();
        up_deg = std::acos(std::clamp(r.col(2).dot(g.col(2)), -1.0, 1.0)) * 180 / M_PI;
        long_deg = std::acos(std::min(1.0, std::abs(r.col(0).dot(g.col(0))))) * 180 / M_PI;
      }
    }
    if (which >= 0) type.found[which] = true;
    which >= 0 ? ++right : ++wrong;
    std::printf("round %d: %s box, NCC %.3f, score %.3f: %s (nearest %s box: centre %.1f mm, up %.1f deg, long axis %.1f deg)\n",
                round + 1, type.name.c_str(), best_ncc, best.score,
                which >= 0 ? ("box " + std::to_string(which + 1)).c_str() : "wrong", type.name.c_str(), nearest, up_deg,
                long_deg);
    // The found box leaves the depth (as if taken).
    const ImageF silhouette = RenderMeshDepth(type.mesh, pose, frame.intrinsics);
    for (std::size_t i = 0; i < silhouette.data.size(); ++i)
      if (silhouette.data[i] > 0) frame.depth.data[i] = 0;
  }
  std::printf("palletizer: %d of %d boxes found, %d wrong, in %zu rounds\n", right, total, wrong, drawn.size());
  if (const char* path = std::getenv("PICKPOSE_OVERLAY")) {
    ImageU8 image = OverlayBase(original);
    std::vector<OverlayItem> items;
    for (const auto& [t, pose] : drawn) {
      OverlayItem item;
      item.model_points = &types[t].detector->geometry().cloud().points;
      item.camera_from_object = pose;
      item.axis_length = 0.08;
      item.point_radius = 0.006;
      items.push_back(item);
    }
    DrawOverlay(image, original.intrinsics, items);
    WritePng(path, image);
  }
  EXPECT_GE(right, 4);
  EXPECT_LE(wrong, 3);
}

}  // namespace
}  // namespace pickpose
