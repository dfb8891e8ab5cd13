// pickpose/io/bop.h: BOP datasets (bop_toolkit docs/bop_datasets_format.md) and result CSVs.
//
// Layout (CONVENTIONS.md): DIR/models/ (obj_%06d.ply, models_info.json), optional
// DIR/models_eval/, DIR/camera.json, DIR/<split>/<scene:%06d>/ with scene_camera.json,
// scene_gt.json, optional scene_gt_info.json, scene_photos.json, and optional folders rgb/,
// depth/, mask/, mask_visib/. Everything here is in metres: millimetres are converted on read
// and write (camera_from_object = [cam_R_m2c | cam_t_m2c / 1000]).
#pragma once

#include <array>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct BopObjectInfo {
  int obj_id = 0;
  double diameter = 0;          // metres
  Bounds bounds;                // metres, model frame
  // object_from_object transforms S with P and P * S the same physical pose (metres).
  std::vector<Pose> symmetries_discrete;
  // Continuous symmetries (axis, offset in metres), as in models_info.json.
  struct ContinuousSymmetry { Vec3d axis; Vec3d offset; };
  std::vector<ContinuousSymmetry> symmetries_continuous;
  bool Symmetric() const { return !symmetries_discrete.empty() || !symmetries_continuous.empty(); }
};

// One object instance (ground truth, or a printed photo of the object in scene_photos.json).
struct BopInstance {
  int obj_id = 0;
  Pose camera_from_object = Pose::Identity();
};

// scene_gt_info.json entry (pixels; bbox as x, y, width, height; -1 when absent).
struct BopInstanceInfo {
  std::array<int, 4> bbox_obj{{-1, -1, -1, -1}};
  std::array<int, 4> bbox_visib{{-1, -1, -1, -1}};
  int px_count_all = 0, px_count_valid = 0, px_count_visib = 0;
  double visib_fract = 0;
};

// One entry of test_targets_bop19.json: detect `obj_id` in the image; `inst_count` instances
// are visible (the BOP 6D-localisation task scores the top inst_count estimates).
struct BopTarget {
  int obj_id = 0;
  int inst_count = 1;
};

struct BopImage {
  int scene_id = 0;
  int im_id = 0;
  Intrinsics intrinsics;
  double depth_scale = 1.0;  // raw value * depth_scale = mm
  std::optional<Pose> camera_from_world;  // cam_R_w2c / cam_t_w2c when present
  std::vector<BopInstance> gt;
  std::vector<BopInstanceInfo> gt_info;   // empty or one per gt
  std::vector<BopInstance> photos;        // printed photos (distractors), never objects
  // From test_targets_bop19.json (or _bop24) when the dataset has one: the objects to detect.
  // Empty when the dataset has no targets file (then every object is a target).
  std::vector<BopTarget> targets;
  // Paths; empty when the file does not exist (optional folders).
  std::string rgb_path, depth_path;
  std::string MaskPath(int gt_index, bool visible) const;  // "" when absent
  std::string scene_dir;
};

// What BopDataset::Open reads. Detection never reads ground truth (real test sets often ship
// without it and the BOP challenge hides it): it sets ground_truth = false.
struct BopReadOptions {
  std::string split = "test";
  // true: scene_gt.json, scene_gt_info.json and scene_photos.json are read (when present), and
  // the images are those of scene_camera.json (evaluation). false: those files are never
  // opened, and the images are those with a file in rgb/ or depth/ (detection).
  bool ground_truth = true;
};

// A camera file given on its own (detect --camera): a BOP camera.json (fx, fy, cx, cy, width,
// height, optional depth_scale) or a scene_camera.json (cam_K and depth_scale per image id),
// which needs `image_id` unless it holds a single image. width/height are 0 when the file does
// not give them (scene_camera.json): the caller takes them from the image. Throws Error naming
// the file and the problem.
struct BopCamera {
  Intrinsics intrinsics;
  double depth_scale = 1.0;  // raw depth value * depth_scale = mm
  std::optional<Pose> camera_from_world;  // a scene_camera.json's cam_R_w2c / cam_t_w2c when present
};
BopCamera ReadBopCamera(const std::string& path, std::optional<int> image_id = std::nullopt);

// Rotations read from any BOP file (scene_gt.json, scene_camera.json, result CSVs) are accepted
// when max |(R^T R - I)_ij| <= kBopRotationTolerance and det R > 0 (real annotations such as
// LINEMOD's are orthonormal only to about 1e-2), and replaced by the nearest rotation (SVD).
// Anything else (reflections, scaled or garbage matrices) is an Error naming file and entry.
constexpr double kBopRotationTolerance = 2e-2;

// A BOP models folder on its own (models_info.json, obj_%06d.ply in millimetres), e.g. what the
// server serves. ReadBopModels throws Error naming the file for a missing or malformed index;
// meshes are read on Load.
struct BopModels {
  std::string dir;
  std::map<int, BopObjectInfo> objects;
  const BopObjectInfo& object(int obj_id) const;  // throws for unknown ids
  std::string MeshPath(int obj_id) const;         // throws for unknown ids
  Mesh Load(int obj_id) const;                    // metres
};
BopModels ReadBopModels(const std::string& models_dir);

class BopDataset {
 public:
  // Reads the index (models_info.json, camera.json, test_targets_bop19.json, every scene's
  // JSON files). Images are read lazily. Throws Error naming the file for missing required
  // files or malformed JSON. Required: models/models_info.json, and for every image a camera:
  // its scene_camera.json entry (cam_K, depth_scale) or else camera.json. Optional: camera.json
  // (image sizes come from it; without it LoadFrame takes them from the images), the split
  // folder itself (a models-only dataset has no images), scene_camera.json when camera.json
  // exists, scene_gt.json (test sets without public ground truth), scene_gt_info.json,
  // scene_photos.json, rgb/ (.png, .jpg), depth/, mask/, mask_visib/, and
  // test_targets_bop19.json (or test_targets_bop24.json) in DIR: when present, only its images
  // are listed, each with its targets. Rotations: see kBopRotationTolerance. Images are sorted
  // by (scene_id, im_id).
  static BopDataset Open(const std::string& dir, const BopReadOptions& options);
  static BopDataset Open(const std::string& dir, const std::string& split = "test") {
    BopReadOptions options;
    options.split = split;
    return Open(dir, options);
  }

  const std::string& dir() const { return dir_; }
  const std::string& split() const { return split_; }
  const std::map<int, BopObjectInfo>& objects() const { return objects_; }
  const BopObjectInfo& object(int obj_id) const;  // throws for unknown ids
  const std::vector<BopImage>& images() const { return images_; }
  const BopImage* FindImage(int scene_id, int im_id) const;
  const std::optional<Intrinsics>& camera() const { return camera_; }  // camera.json
  // The targets file read (test_targets_bop19.json or _bop24), empty when there is none.
  const std::string& targets_file() const { return targets_file_; }

  // Path of the model mesh; eval = true prefers models_eval/.
  std::string ModelPath(int obj_id, bool eval = false) const;
  Mesh LoadModel(int obj_id, bool eval = false) const;  // metres
  BopModels models() const;                              // DIR/models
  RgbdFrame LoadFrame(const BopImage& image) const;      // colour and/or depth as available; up from cam_R_w2c
  ImageU8 LoadMask(const BopImage& image, int gt_index, bool visible) const;

 private:
  std::string dir_, split_;
  std::map<int, BopObjectInfo> objects_;
  std::vector<BopImage> images_;
  std::optional<Intrinsics> camera_;
  std::string targets_file_;
};

// Writes BOP files (used by the simulator). All inputs in metres; files get millimetres rounded
// to 1e-6 mm, keys "1", "2", ... in numeric order one per line (like bop_toolkit's save_json),
// numbers as the shortest text that reads back: the same input gives byte-identical files.
void WriteModelsInfo(const std::string& path, const std::vector<BopObjectInfo>& objects);
void WriteCameraJson(const std::string& path, const Intrinsics& intrinsics, double depth_scale);
// Writes scene_gt.json, scene_camera.json, scene_gt_info.json (when gt_info given) and
// scene_photos.json (when any image has photos) for one scene folder.
void WriteSceneJson(const std::string& scene_dir, const std::vector<BopImage>& images);

// One row of a BOP result CSV: scene_id,im_id,obj_id,score,R,t,time.
struct PoseEstimate {
  int scene_id = 0;
  int im_id = 0;
  int obj_id = 0;
  double score = 0;
  Pose camera_from_object = Pose::Identity();  // metres
  double time = -1;  // seconds for the whole image, -1 if unknown
};

// Reads a result CSV; throws Error naming the file, line and problem (missing columns, bad
// numbers, a rotation that is not a rotation within kBopRotationTolerance). Blank lines and
// CRLF line ends are accepted; header columns may come in any order.
// WriteResultsCsv writes the header and one row per estimate (t in mm, shortest exact numbers).
std::vector<PoseEstimate> ReadResultsCsv(const std::string& path);
void WriteResultsCsv(const std::string& path, const std::vector<PoseEstimate>& estimates);

}  // namespace pickpose
