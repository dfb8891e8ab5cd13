// pickpose/calib/capture_io.h: the files of a hand-eye capture set (docs/calibration.md).
//
//   DIR/images/%06d.png   colour images of the target (any names; .png or .jpg)
//   DIR/poses.json        the recorded base_from_hand of every image:
//                           {"frame": "base_from_hand", "units": "m",
//                            "poses": [{"image": "000000.png", "R": [9 numbers, row-major],
//                                       "t": [x, y, z] in metres}, ...]}
//                         "image" names the file in the images folder; without it the poses
//                         are matched to the images in sorted file-name order.
//   DIR/camera.json       BOP camera.json (fx, fy, cx, cy, width, height, depth_scale)
//   DIR/ground_truth.json simulated sets only: the true hand_from_camera and base_from_target
//                         ({"R": [...], "t": [...]} each); never read by the calibration.
// Rotations are accepted within kBopRotationTolerance and orthonormalised (CONVENTIONS.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct RecordedHandPose {
  std::string image;                         // file name in the images folder ("" = by order)
  Pose base_from_hand = Pose::Identity();
};

// {"R": [9 row-major], "t": [3, metres]}
nlohmann::json PoseToJson(const Pose& pose);
// The inverse; throws Error naming `context` for missing or malformed fields or a non-rotation.
Pose PoseFromJson(const nlohmann::json& j, const std::string& context);

void WriteHandPoses(const std::string& path, const std::vector<RecordedHandPose>& poses);
// Throws Error naming the file and entry for anything malformed.
std::vector<RecordedHandPose> ReadHandPoses(const std::string& path);

// The image files (.png, .jpg, .jpeg) of a folder, sorted by name; throws Error when the folder
// does not exist or holds none.
std::vector<std::string> ListImages(const std::string& dir);

// One image file with its recorded pose.
struct CaptureFile {
  std::string image_path;
  Pose base_from_hand = Pose::Identity();
};
// Pairs the images of `images_dir` with the poses of `poses_path`: by the "image" names when the
// entries have them, else by sorted order. Throws Error when the counts differ, a named image is
// missing or named twice.
std::vector<CaptureFile> PairCaptures(const std::string& images_dir, const std::string& poses_path);

}  // namespace pickpose
