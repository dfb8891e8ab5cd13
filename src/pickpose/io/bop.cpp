// BOP datasets (bop_toolkit docs/bop_datasets_format.md) and BOP result CSVs
// (bop_toolkit docs/bop_challenge: scene_id,im_id,obj_id,score,R,t,time).
#include "pickpose/io/bop.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/file_util.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using nlohmann::ordered_json;
using io_detail::FormatDouble;
using io_detail::IsFile;
using io_detail::JoinPath;

json ReadJson(const std::string& path) {
  const std::string text = io_detail::ReadFileBytes(path);
  try {
    return json::parse(text);
  } catch (const json::exception& e) {
    Fail(path, ": malformed JSON: ", e.what());
  }
}

std::string Id6(int id) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%06d", id);
  return buf;
}

int ParseId(const std::string& key, const std::string& path) {
  std::int64_t v = 0;
  Require(io_detail::ParseInt64(key, &v) && v >= 0 && v <= 99999999, path, ": key '", key,
          "' is not a non-negative integer id");
  return static_cast<int>(v);
}

std::vector<double> Numbers(const json& j, std::size_t n, const std::string& context) {
  Require(j.is_array() && j.size() == n, context, ": expected an array of ", n, " numbers, got ", j.dump());
  std::vector<double> out;
  for (const auto& v : j) {
    Require(v.is_number() && std::isfinite(v.get<double>()), context, ": expected finite numbers, got ", j.dump());
    out.push_back(v.get<double>());
  }
  return out;
}

double Number(const json& obj, const char* key, const std::string& context) {
  auto it = obj.find(key);
  Require(it != obj.end(), context, ": missing key '", key, "'");
  Require(it->is_number() && std::isfinite(it->get<double>()), context, ": '", key, "' must be a finite number, got ",
          it->dump());
  return it->get<double>();
}

// Rotation from 9 row-major numbers, checked (not just projected) and then replaced by the
// nearest rotation: annotation-precision matrices (LINEMOD's, orthonormal to about 1e-2) pass,
// reflections and scaled or garbage matrices do not (kBopRotationTolerance).
Mat3d CheckedRotation(const std::vector<double>& r, const std::string& context) {
  Mat3d m;
  m << r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8];
  const double err = (m.transpose() * m - Mat3d::Identity()).cwiseAbs().maxCoeff();
  const double det = m.determinant();
  Require(det > 0, context, ": R is not a rotation matrix (det = ", det,
          det < 0 ? ": a reflection)" : ")");
  Require(err <= kBopRotationTolerance, context, ": R is not a rotation matrix (max |(R^T R - I)_ij| = ", err,
          " exceeds the tolerance ", kBopRotationTolerance, ", det = ", det, ")");
  return Orthonormalize(m);
}

Pose PoseFromBop(const json& entry, const char* r_key, const char* t_key, const std::string& context) {
  Require(entry.contains(r_key) && entry.contains(t_key), context, ": missing ", r_key, " or ", t_key);
  const Mat3d r = CheckedRotation(Numbers(entry[r_key], 9, context + "." + r_key), context);
  const std::vector<double> t = Numbers(entry[t_key], 3, context + "." + t_key);
  return MakePose(r, Vec3d(t[0], t[1], t[2]) / 1000.0);  // mm -> m
}

std::vector<BopInstance> ReadInstances(const json& list, const std::string& context) {
  Require(list.is_array(), context, ": expected a list of instances");
  std::vector<BopInstance> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string c = context + "[" + std::to_string(i) + "]";
    BopInstance inst;
    Require(list[i].is_object() && list[i].contains("obj_id") && list[i]["obj_id"].is_number_integer(), c,
            ": missing integer obj_id");
    inst.obj_id = list[i]["obj_id"].get<int>();
    inst.camera_from_object = PoseFromBop(list[i], "cam_R_m2c", "cam_t_m2c", c);
    out.push_back(inst);
  }
  return out;
}

Intrinsics IntrinsicsFromK(const std::vector<double>& k, int width, int height) {
  Intrinsics in;
  in.width = width;
  in.height = height;
  in.fx = k[0];
  in.cx = k[2];
  in.fy = k[4];
  in.cy = k[5];
  return in;
}

// The optional image file of an image id in `folder`, trying the given extensions.
std::string FindImageFile(const std::string& scene_dir, const char* folder, int im_id,
                      std::initializer_list<const char*> exts) {
  for (const char* ext : exts) {
    const std::string p = JoinPath(JoinPath(scene_dir, folder), Id6(im_id) + ext);
    if (IsFile(p)) return p;
  }
  return "";
}

// Image ids of the files %06d.<ext> in scene_dir/folder (none when the folder is absent).
std::vector<int> ImageIdsInFolder(const std::string& scene_dir, const char* folder) {
  std::vector<int> ids;
  const std::string dir = JoinPath(scene_dir, folder);
  if (!io_detail::IsDirectory(dir)) return ids;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    if (!entry.is_regular_file()) continue;
    std::string ext = entry.path().extension().string();
    for (auto& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (ext != ".png" && ext != ".jpg" && ext != ".jpeg" && ext != ".tif" && ext != ".tiff") continue;
    std::int64_t id = 0;
    if (io_detail::ParseInt64(entry.path().stem().string(), &id) && id >= 0 && id <= 99999999)
      ids.push_back(static_cast<int>(id));
  }
  Require(!ec, dir, ": cannot list folder (", ec.message(), ")");
  return ids;
}

// test_targets_bop19.json: [{"im_id", "inst_count", "obj_id", "scene_id"}, ...];
// test_targets_bop24.json: [{"im_id", "scene_id"}, ...] (every object of the dataset).
// Returns (scene_id, im_id) -> targets (an empty list: every object).
std::map<std::pair<int, int>, std::vector<BopTarget>> ReadTargets(const std::string& path) {
  const json list = ReadJson(path);
  Require(list.is_array(), path, ": expected a list of {scene_id, im_id, obj_id, inst_count}");
  std::map<std::pair<int, int>, std::vector<BopTarget>> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string c = path + "[" + std::to_string(i) + "]";
    const json& e = list[i];
    Require(e.is_object(), c, ": expected an object");
    auto id = [&](const char* key) {
      auto it = e.find(key);
      Require(it != e.end() && it->is_number_integer() && it->get<std::int64_t>() >= 0, c, ": '", key,
              "' must be a non-negative integer");
      return static_cast<int>(it->get<std::int64_t>());
    };
    auto& targets = out[{id("scene_id"), id("im_id")}];
    if (!e.contains("obj_id")) continue;  // bop24: every object
    BopTarget t;
    t.obj_id = id("obj_id");
    t.inst_count = e.contains("inst_count") ? id("inst_count") : 1;
    Require(t.inst_count >= 1, c, ": inst_count must be at least 1");
    targets.push_back(t);
  }
  return out;
}

BopObjectInfo ParseObjectInfo(int obj_id, const json& j, const std::string& context) {
  Require(j.is_object(), context, ": expected an object");
  BopObjectInfo o;
  o.obj_id = obj_id;
  o.diameter = Number(j, "diameter", context) / 1000.0;
  Require(o.diameter > 0, context, ": diameter must be positive");
  if (j.contains("min_x")) {
    const Vec3d mn(Number(j, "min_x", context), Number(j, "min_y", context), Number(j, "min_z", context));
    const Vec3d sz(Number(j, "size_x", context), Number(j, "size_y", context), Number(j, "size_z", context));
    Require((sz.array() >= 0).all(), context, ": negative size");
    o.bounds.min = (mn / 1000.0).cast<float>();
    o.bounds.max = ((mn + sz) / 1000.0).cast<float>();
  }
  if (j.contains("symmetries_discrete")) {
    const json& list = j["symmetries_discrete"];
    Require(list.is_array(), context, ": symmetries_discrete must be a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string c = context + ".symmetries_discrete[" + std::to_string(i) + "]";
      Require(list[i].is_array() && (list[i].size() == 16 || list[i].size() == 12), c, ": expected 16 numbers");
      const std::vector<double> m = Numbers(list[i], list[i].size(), c);
      CheckedRotation({m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]}, c);
      o.symmetries_discrete.push_back(PoseFromRowMajor(m, 0.001));  // mm -> m
    }
  }
  if (j.contains("symmetries_continuous")) {
    const json& list = j["symmetries_continuous"];
    Require(list.is_array(), context, ": symmetries_continuous must be a list");
    for (std::size_t i = 0; i < list.size(); ++i) {
      const std::string c = context + ".symmetries_continuous[" + std::to_string(i) + "]";
      Require(list[i].is_object() && list[i].contains("axis"), c, ": expected {\"axis\": [...], \"offset\": [...]}");
      const std::vector<double> a = Numbers(list[i]["axis"], 3, c + ".axis");
      std::vector<double> off{0, 0, 0};
      if (list[i].contains("offset")) off = Numbers(list[i]["offset"], 3, c + ".offset");
      Vec3d axis(a[0], a[1], a[2]);
      Require(axis.norm() > 0, c, ": zero axis");
      o.symmetries_continuous.push_back({axis.normalized(), Vec3d(off[0], off[1], off[2]) / 1000.0});
    }
  }
  return o;
}

std::array<int, 4> Bbox(const json& e, const char* key, const std::string& context) {
  std::array<int, 4> b{{-1, -1, -1, -1}};
  if (!e.contains(key)) return b;
  const std::vector<double> v = Numbers(e[key], 4, context + "." + key);
  for (int k = 0; k < 4; ++k) b[k] = static_cast<int>(std::lround(v[k]));
  return b;
}

}  // namespace

std::string BopImage::MaskPath(int gt_index, bool visible) const {
  if (scene_dir.empty() || gt_index < 0) return "";
  const std::string p = JoinPath(JoinPath(scene_dir, visible ? "mask_visib" : "mask"),
                                 Id6(im_id) + "_" + Id6(gt_index) + ".png");
  return IsFile(p) ? p : "";
}

namespace {
std::map<int, BopObjectInfo> ReadModelsInfo(const std::string& info_path) {
  const json info = ReadJson(info_path);
  Require(info.is_object(), info_path, ": expected an object keyed by object id");
  std::map<int, BopObjectInfo> objects;
  for (auto it = info.begin(); it != info.end(); ++it) {
    const int id = ParseId(it.key(), info_path);
    objects[id] = ParseObjectInfo(id, it.value(), info_path + ": object " + it.key());
  }
  return objects;
}
}  // namespace

BopModels ReadBopModels(const std::string& models_dir) {
  Require(io_detail::IsDirectory(models_dir), models_dir, ": not a folder (a BOP models folder expected)");
  const std::string info_path = JoinPath(models_dir, "models_info.json");
  Require(IsFile(info_path), info_path, ": missing (a BOP models folder has models_info.json)");
  BopModels m;
  m.dir = models_dir;
  m.objects = ReadModelsInfo(info_path);
  Require(!m.objects.empty(), info_path, ": lists no objects");
  return m;
}

const BopObjectInfo& BopModels::object(int obj_id) const {
  auto it = objects.find(obj_id);
  if (it == objects.end()) Fail(dir, ": object ", obj_id, " is not in models_info.json");
  return it->second;
}

std::string BopModels::MeshPath(int obj_id) const {
  object(obj_id);
  return JoinPath(dir, "obj_" + Id6(obj_id) + ".ply");
}

Mesh BopModels::Load(int obj_id) const { return ReadPly(MeshPath(obj_id), 0.001); }

BopModels BopDataset::models() const {
  BopModels m;
  m.dir = JoinPath(dir_, "models");
  m.objects = objects_;
  return m;
}

BopDataset BopDataset::Open(const std::string& dir, const BopReadOptions& options) {
  Require(io_detail::IsDirectory(dir), dir, ": not a folder (a BOP dataset folder expected)");
  BopDataset ds;
  ds.dir_ = dir;
  ds.split_ = options.split;
  const std::string info_path = JoinPath(dir, "models/models_info.json");
  Require(IsFile(info_path), info_path, ": missing (every BOP dataset has models/models_info.json)");
  ds.objects_ = ReadModelsInfo(info_path);

  const std::string cam_path = JoinPath(dir, "camera.json");
  double default_depth_scale = 1.0;
  if (IsFile(cam_path)) {
    const json cam = ReadJson(cam_path);
    Require(cam.is_object(), cam_path, ": expected an object");
    Intrinsics k;
    k.fx = Number(cam, "fx", cam_path);
    k.fy = Number(cam, "fy", cam_path);
    k.cx = Number(cam, "cx", cam_path);
    k.cy = Number(cam, "cy", cam_path);
    k.width = static_cast<int>(Number(cam, "width", cam_path));
    k.height = static_cast<int>(Number(cam, "height", cam_path));
    const std::string why = k.Check();
    Require(why.empty(), cam_path, ": ", why);
    if (cam.contains("depth_scale")) default_depth_scale = Number(cam, "depth_scale", cam_path);
    ds.camera_ = k;
  }

  // test_targets_bop19.json (BOP 2019-2023) or test_targets_bop24.json: the images to detect
  // and, per image, the objects.
  std::map<std::pair<int, int>, std::vector<BopTarget>> targets;
  for (const char* name : {"test_targets_bop19.json", "test_targets_bop24.json"}) {
    const std::string p = JoinPath(dir, name);
    if (options.split.rfind("test", 0) == 0 && IsFile(p)) {
      targets = ReadTargets(p);
      ds.targets_file_ = p;
      break;
    }
  }

  // Scenes: every folder of the split whose name is a number. A dataset without the split
  // folder (models only, like ../shared/data/lmo) has no images.
  const std::string split_dir = JoinPath(dir, options.split);
  if (!io_detail::IsDirectory(split_dir)) return ds;
  std::vector<std::pair<int, std::string>> scenes;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(split_dir, ec)) {
    const std::string name = entry.path().filename().string();
    std::int64_t id = 0;
    if (entry.is_directory() && io_detail::ParseInt64(name, &id) && id >= 0 && id <= 99999999)
      scenes.emplace_back(static_cast<int>(id), entry.path().string());
  }
  Require(!ec, split_dir, ": cannot list folder (", ec.message(), ")");
  std::sort(scenes.begin(), scenes.end());
  const int width = ds.camera_ ? ds.camera_->width : 0, height = ds.camera_ ? ds.camera_->height : 0;
  for (const auto& scene : scenes) {
    // Not a structured binding: C++17 lambdas (below) cannot capture those (clang refuses).
    const int scene_id = scene.first;
    const std::string& scene_dir = scene.second;
    const std::string cam_file = JoinPath(scene_dir, "scene_camera.json");
    Require(IsFile(cam_file) || ds.camera_, cam_file,
            ": missing (every scene folder needs scene_camera.json unless the dataset has camera.json)");
    const json scene_cam = IsFile(cam_file) ? ReadJson(cam_file) : json::object();
    Require(scene_cam.is_object(), cam_file, ": expected an object keyed by image id");
    auto optional = [&](const char* name) {
      const std::string p = JoinPath(scene_dir, name);
      return options.ground_truth && IsFile(p) ? std::make_pair(p, ReadJson(p))
                                               : std::make_pair(std::string(), json());
    };
    const auto [gt_file, scene_gt] = optional("scene_gt.json");
    const auto [info_file, gt_info] = optional("scene_gt_info.json");
    const auto [photo_file, photos] = optional("scene_photos.json");

    // The image ids: evaluation lists scene_camera.json's (the images annotated); detection
    // lists the images that exist (rgb/ or depth/ files), as the BOP toolkit's inference does.
    std::vector<int> ids;
    if (options.ground_truth) {
      for (auto it = scene_cam.begin(); it != scene_cam.end(); ++it) ids.push_back(ParseId(it.key(), cam_file));
    } else {
      ids = ImageIdsInFolder(scene_dir, "rgb");
      const std::vector<int> depth_ids = ImageIdsInFolder(scene_dir, "depth");
      ids.insert(ids.end(), depth_ids.begin(), depth_ids.end());
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    if (!targets.empty())  // only the images the targets file names
      ids.erase(std::remove_if(ids.begin(), ids.end(), [&, sid = scene_id](int im) { return !targets.count({sid, im}); }),
                ids.end());

    std::vector<BopImage> images;
    for (const int im_id : ids) {
      BopImage im;
      im.scene_id = scene_id;
      im.im_id = im_id;
      im.scene_dir = scene_dir;
      const std::string key = std::to_string(im_id);
      const std::string c = cam_file + ": image " + key;
      if (scene_cam.contains(key)) {
        const json& e = scene_cam[key];
        Require(e.is_object() && e.contains("cam_K"), c, ": missing cam_K");
        im.intrinsics = IntrinsicsFromK(Numbers(e["cam_K"], 9, c + ".cam_K"), width, height);
        Require(im.intrinsics.fx > 0 && im.intrinsics.fy > 0, c, ": cam_K has non-positive focal lengths");
        im.depth_scale = e.contains("depth_scale") ? Number(e, "depth_scale", c) : default_depth_scale;
        if (e.contains("cam_R_w2c")) im.camera_from_world = PoseFromBop(e, "cam_R_w2c", "cam_t_w2c", c);
      } else {
        // An image file without a scene_camera.json entry: the dataset's camera.json.
        Require(ds.camera_.has_value(), c, ": no entry, and the dataset has no camera.json");
        im.intrinsics = *ds.camera_;
        im.depth_scale = default_depth_scale;
      }
      Require(im.depth_scale > 0, c, ": depth_scale must be positive");
      if (!gt_file.empty() && scene_gt.contains(key)) im.gt = ReadInstances(scene_gt[key], gt_file + ": image " + key);
      if (!info_file.empty() && gt_info.contains(key)) {
        const json& list = gt_info[key];
        const std::string ci = info_file + ": image " + key;
        Require(list.is_array() && list.size() == im.gt.size(), ci, ": expected ", im.gt.size(),
                " entries (one per ground-truth instance)");
        for (std::size_t g = 0; g < list.size(); ++g) {
          const std::string cg = ci + "[" + std::to_string(g) + "]";
          Require(list[g].is_object(), cg, ": expected an object");
          BopInstanceInfo gi;
          gi.bbox_obj = Bbox(list[g], "bbox_obj", cg);
          gi.bbox_visib = Bbox(list[g], "bbox_visib", cg);
          if (list[g].contains("px_count_all")) gi.px_count_all = static_cast<int>(Number(list[g], "px_count_all", cg));
          if (list[g].contains("px_count_valid")) gi.px_count_valid = static_cast<int>(Number(list[g], "px_count_valid", cg));
          if (list[g].contains("px_count_visib")) gi.px_count_visib = static_cast<int>(Number(list[g], "px_count_visib", cg));
          if (list[g].contains("visib_fract")) gi.visib_fract = Number(list[g], "visib_fract", cg);
          im.gt_info.push_back(gi);
        }
      }
      if (!photo_file.empty() && photos.contains(key))
        im.photos = ReadInstances(photos[key], photo_file + ": image " + key);
      if (auto t = targets.find({scene_id, im_id}); t != targets.end()) im.targets = t->second;
      im.rgb_path = FindImageFile(scene_dir, "rgb", im.im_id, {".png", ".jpg", ".jpeg"});
      im.depth_path = FindImageFile(scene_dir, "depth", im.im_id, {".png"});
      Require(options.ground_truth || !targets.empty() || !im.rgb_path.empty() || !im.depth_path.empty(), c,
              ": has neither an rgb/ nor a depth/ image");
      images.push_back(std::move(im));
    }
    for (auto& im : images) ds.images_.push_back(std::move(im));
  }
  return ds;
}

BopCamera ReadBopCamera(const std::string& path, std::optional<int> image_id) {
  const json j = ReadJson(path);
  Require(j.is_object(), path, ": expected a BOP camera.json (fx, fy, cx, cy, width, height) or a scene_camera.json "
          "(cam_K per image id)");
  BopCamera cam;
  if (j.contains("fx")) {  // camera.json
    Intrinsics& k = cam.intrinsics;
    k.fx = Number(j, "fx", path);
    k.fy = Number(j, "fy", path);
    k.cx = Number(j, "cx", path);
    k.cy = Number(j, "cy", path);
    const double w = Number(j, "width", path), h = Number(j, "height", path);
    Require(w >= 1 && h >= 1 && w <= 65536 && h <= 65536 && w == std::floor(w) && h == std::floor(h), path,
            ": width and height must be whole numbers of pixels in [1, 65536], got ", w, " x ", h);
    k.width = static_cast<int>(w);
    k.height = static_cast<int>(h);
    const std::string why = k.Check();
    Require(why.empty(), path, ": ", why);
    if (j.contains("depth_scale")) cam.depth_scale = Number(j, "depth_scale", path);
  } else {  // scene_camera.json
    std::string key;
    if (image_id) {
      key = std::to_string(*image_id);
      Require(j.contains(key), path, ": no image ", *image_id, " (the file has ", j.size(), " images)");
    } else {
      Require(j.size() == 1, path, ": a scene_camera.json with ", j.size(),
              " images needs --image-id to say which image's camera to use");
      key = j.begin().key();
    }
    ParseId(key, path);
    const json& e = j[key];
    const std::string c = path + ": image " + key;
    Require(e.is_object() && e.contains("cam_K"), c, ": missing cam_K");
    cam.intrinsics = IntrinsicsFromK(Numbers(e["cam_K"], 9, c + ".cam_K"), 0, 0);
    Require(cam.intrinsics.fx > 0 && cam.intrinsics.fy > 0, c, ": cam_K has non-positive focal lengths");
    if (e.contains("depth_scale")) cam.depth_scale = Number(e, "depth_scale", c);
    if (e.contains("cam_R_w2c")) cam.camera_from_world = PoseFromBop(e, "cam_R_w2c", "cam_t_w2c", c);
  }
  Require(cam.depth_scale > 0, path, ": depth_scale must be positive, got ", cam.depth_scale);
  return cam;
}

const BopObjectInfo& BopDataset::object(int obj_id) const {
  auto it = objects_.find(obj_id);
  if (it == objects_.end()) Fail(dir_, ": object ", obj_id, " is not in models/models_info.json");
  return it->second;
}

const BopImage* BopDataset::FindImage(int scene_id, int im_id) const {
  // images_ is sorted by (scene_id, im_id) (Open sorts scenes, then images in each scene).
  const auto key = std::make_pair(scene_id, im_id);
  auto it = std::lower_bound(images_.begin(), images_.end(), key, [](const BopImage& im, const std::pair<int, int>& k) {
    return std::make_pair(im.scene_id, im.im_id) < k;
  });
  return it != images_.end() && it->scene_id == scene_id && it->im_id == im_id ? &*it : nullptr;
}

std::string BopDataset::ModelPath(int obj_id, bool eval) const {
  object(obj_id);  // throws for unknown ids
  const std::string name = "obj_" + Id6(obj_id) + ".ply";
  if (eval) {
    const std::string p = JoinPath(JoinPath(dir_, "models_eval"), name);
    if (IsFile(p)) return p;
  }
  return JoinPath(JoinPath(dir_, "models"), name);
}

Mesh BopDataset::LoadModel(int obj_id, bool eval) const { return ReadPly(ModelPath(obj_id, eval), 0.001); }

RgbdFrame BopDataset::LoadFrame(const BopImage& image) const {
  const std::string what = image.scene_dir + ": image " + std::to_string(image.im_id);
  Require(!image.rgb_path.empty() || !image.depth_path.empty(), what, ": has neither rgb/ nor depth/ image");
  Intrinsics k = image.intrinsics;
  if (k.width <= 0 || k.height <= 0) {  // no camera.json: the size comes from the image
    const std::string any = image.depth_path.empty() ? image.rgb_path : image.depth_path;
    if (image.depth_path.empty()) {
      const ImageU8 c = ReadImageU8(any);
      k.width = c.width;
      k.height = c.height;
    } else {
      const ImageU16 d = ReadImageU16(any);
      k.width = d.width;
      k.height = d.height;
    }
  }
  // The world of cam_R_w2c is the robot base, z up (docs/io.md).
  std::optional<Vec3d> up;
  if (image.camera_from_world) up = UpInCamera(*image.camera_from_world);
  if (!image.depth_path.empty()) {
    RgbdFrame frame = ReadRgbdFrame(image.rgb_path, image.depth_path, k, image.depth_scale);
    frame.up = up;
    return frame;
  }
  RgbdFrame frame;
  frame.up = up;
  frame.intrinsics = k;
  const std::string why = k.Check();
  Require(why.empty(), what, ": camera: ", why);
  frame.color = ReadImageU8(image.rgb_path);
  Require(frame.color.width == k.width && frame.color.height == k.height, image.rgb_path, ": image is ",
          frame.color.width, "x", frame.color.height, " but the camera is ", k.width, "x", k.height);
  return frame;
}

ImageU8 BopDataset::LoadMask(const BopImage& image, int gt_index, bool visible) const {
  Require(gt_index >= 0 && gt_index < static_cast<int>(image.gt.size()), image.scene_dir, ": image ", image.im_id,
          " has no ground-truth instance ", gt_index);
  const std::string p = image.MaskPath(gt_index, visible);
  Require(!p.empty(), image.scene_dir, ": no ", visible ? "mask_visib" : "mask", " file for image ", image.im_id,
          " instance ", gt_index);
  ImageU8 m = ReadImageU8(p, true);
  if (m.channels > 1) {  // keep the first channel
    ImageU8 one(m.width, m.height, 1);
    for (std::size_t i = 0; i < one.data.size(); ++i) one.data[i] = m.data[i * m.channels];
    m = std::move(one);
  }
  return m;
}

// --------------------------------------------------------------------------------- writers

namespace {

// Writes {"k": v, ...} with one key per line (as bop_toolkit's save_json), keys in the given
// order, values compact. nlohmann prints doubles as the shortest round-trip text, so the same
// input always gives the same bytes.
void WriteKeyedJson(const std::string& path, const std::vector<std::pair<std::string, ordered_json>>& entries) {
  std::string out = "{\n";
  for (std::size_t i = 0; i < entries.size(); ++i) {
    out += "  " + json(entries[i].first).dump() + ": " + entries[i].second.dump();
    out += i + 1 < entries.size() ? ",\n" : "\n";
  }
  out += "}\n";
  io_detail::WriteFileBytes(path, out);
}

// Millimetres rounded to 1e-6 mm (a nanometre): 0.1234 m is written 123.4, not
// 123.39999999999999, and the text stays deterministic.
double Mm(double metres) { return std::round(metres * 1e9) / 1e6; }
// A float in metres through its shortest decimal text first: -0.01f is written -10, not
// -9.999999776482582.
double MmFromFloat(float metres) {
  double v = 0;
  io_detail::ParseDouble(io_detail::FormatFloat(metres), &v);
  return Mm(v);
}

ordered_json MmVector(const Vec3d& v_in_m) {
  return ordered_json::array({Mm(v_in_m.x()), Mm(v_in_m.y()), Mm(v_in_m.z())});
}

ordered_json RowMajor9(const Mat3d& r) {
  return ordered_json::array({r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2)});
}

ordered_json InstancesJson(const std::vector<BopInstance>& list) {
  ordered_json a = ordered_json::array();
  for (const BopInstance& inst : list) {
    ordered_json e;
    e["cam_R_m2c"] = RowMajor9(inst.camera_from_object.linear());
    e["cam_t_m2c"] = MmVector(inst.camera_from_object.translation());
    e["obj_id"] = inst.obj_id;
    a.push_back(e);
  }
  return a;
}

void RequireFinitePose(const Pose& p, const std::string& context) {
  Require(p.matrix().allFinite(), context, ": pose has non-finite values");
}

}  // namespace

void WriteModelsInfo(const std::string& path, const std::vector<BopObjectInfo>& objects) {
  std::vector<BopObjectInfo> sorted = objects;
  std::sort(sorted.begin(), sorted.end(), [](const BopObjectInfo& a, const BopObjectInfo& b) { return a.obj_id < b.obj_id; });
  std::vector<std::pair<std::string, ordered_json>> entries;
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    const BopObjectInfo& o = sorted[i];
    Require(i == 0 || sorted[i - 1].obj_id != o.obj_id, path, ": object ", o.obj_id, " listed twice");
    Require(std::isfinite(o.diameter) && o.diameter > 0, path, ": object ", o.obj_id, " has diameter ", o.diameter);
    Require(o.bounds.Valid(), path, ": object ", o.obj_id, " has empty bounds");
    ordered_json e;
    e["diameter"] = Mm(o.diameter);
    const char* axes[3] = {"x", "y", "z"};
    for (int k = 0; k < 3; ++k) e[std::string("min_") + axes[k]] = MmFromFloat(o.bounds.min[k]);
    for (int k = 0; k < 3; ++k)
      e[std::string("size_") + axes[k]] = std::round((MmFromFloat(o.bounds.max[k]) - MmFromFloat(o.bounds.min[k])) * 1e6) / 1e6;
    if (!o.symmetries_discrete.empty()) {
      ordered_json list = ordered_json::array();
      for (const Pose& s : o.symmetries_discrete) {
        RequireFinitePose(s, path + ": object " + std::to_string(o.obj_id));
        std::vector<double> m = RowMajor(s, 1.0);
        for (int k : {3, 7, 11}) m[k] = Mm(m[k]);  // m -> mm
        list.push_back(m);
      }
      e["symmetries_discrete"] = list;
    }
    if (!o.symmetries_continuous.empty()) {
      ordered_json list = ordered_json::array();
      for (const auto& s : o.symmetries_continuous) {
        ordered_json c;
        c["axis"] = ordered_json::array({s.axis.x(), s.axis.y(), s.axis.z()});
        c["offset"] = MmVector(s.offset);
        list.push_back(c);
      }
      e["symmetries_continuous"] = list;
    }
    entries.emplace_back(std::to_string(o.obj_id), e);
  }
  WriteKeyedJson(path, entries);
}

void WriteCameraJson(const std::string& path, const Intrinsics& intrinsics, double depth_scale) {
  const std::string why = intrinsics.Check();
  Require(why.empty(), path, ": ", why);
  Require(std::isfinite(depth_scale) && depth_scale > 0, path, ": depth_scale must be positive");
  ordered_json j;
  j["cx"] = intrinsics.cx;
  j["cy"] = intrinsics.cy;
  j["depth_scale"] = depth_scale;
  j["fx"] = intrinsics.fx;
  j["fy"] = intrinsics.fy;
  j["height"] = intrinsics.height;
  j["width"] = intrinsics.width;
  io_detail::WriteFileBytes(path, j.dump(2) + "\n");
}

void WriteSceneJson(const std::string& scene_dir, const std::vector<BopImage>& images) {
  std::error_code ec;
  fs::create_directories(scene_dir, ec);
  Require(!ec && io_detail::IsDirectory(scene_dir), scene_dir, ": cannot create folder (", ec.message(), ")");
  std::vector<BopImage> sorted = images;
  std::stable_sort(sorted.begin(), sorted.end(), [](const BopImage& a, const BopImage& b) { return a.im_id < b.im_id; });
  bool any_info = false, any_photos = false;
  for (std::size_t i = 0; i < sorted.size(); ++i) {
    Require(i == 0 || sorted[i - 1].im_id != sorted[i].im_id, scene_dir, ": image ", sorted[i].im_id, " listed twice");
    any_info |= !sorted[i].gt_info.empty();
    any_photos |= !sorted[i].photos.empty();
  }
  std::vector<std::pair<std::string, ordered_json>> cam, gt, info, photos;
  for (const BopImage& im : sorted) {
    const std::string key = std::to_string(im.im_id);
    const std::string c = scene_dir + ": image " + key;
    const Intrinsics& k = im.intrinsics;
    Require(std::isfinite(k.fx) && std::isfinite(k.fy) && k.fx > 0 && k.fy > 0 && std::isfinite(k.cx) &&
                std::isfinite(k.cy), c, ": invalid intrinsics");
    Require(std::isfinite(im.depth_scale) && im.depth_scale > 0, c, ": depth_scale must be positive");
    ordered_json e;
    e["cam_K"] = ordered_json::array({k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0});
    if (im.camera_from_world) {
      RequireFinitePose(*im.camera_from_world, c);
      e["cam_R_w2c"] = RowMajor9(im.camera_from_world->linear());
      e["cam_t_w2c"] = MmVector(im.camera_from_world->translation());
    }
    e["depth_scale"] = im.depth_scale;
    cam.emplace_back(key, e);
    for (const auto& inst : im.gt) RequireFinitePose(inst.camera_from_object, c);
    for (const auto& inst : im.photos) RequireFinitePose(inst.camera_from_object, c);
    gt.emplace_back(key, InstancesJson(im.gt));
    if (any_info) {
      Require(im.gt_info.size() == im.gt.size(), c, ": ", im.gt_info.size(), " gt_info entries for ", im.gt.size(),
              " ground-truth instances");
      ordered_json list = ordered_json::array();
      for (const BopInstanceInfo& gi : im.gt_info) {
        ordered_json g;
        g["bbox_obj"] = gi.bbox_obj;
        g["bbox_visib"] = gi.bbox_visib;
        g["px_count_all"] = gi.px_count_all;
        g["px_count_valid"] = gi.px_count_valid;
        g["px_count_visib"] = gi.px_count_visib;
        g["visib_fract"] = gi.visib_fract;
        list.push_back(g);
      }
      info.emplace_back(key, list);
    }
    if (any_photos) photos.emplace_back(key, InstancesJson(im.photos));
  }
  WriteKeyedJson(JoinPath(scene_dir, "scene_camera.json"), cam);
  WriteKeyedJson(JoinPath(scene_dir, "scene_gt.json"), gt);
  if (any_info) WriteKeyedJson(JoinPath(scene_dir, "scene_gt_info.json"), info);
  if (any_photos) WriteKeyedJson(JoinPath(scene_dir, "scene_photos.json"), photos);
}

// ------------------------------------------------------------------------------ result CSV

namespace {

const char* const kCsvColumns[] = {"scene_id", "im_id", "obj_id", "score", "R", "t", "time"};

std::vector<std::string> SplitComma(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = line.find(',', start);
    std::string cell = line.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    cell.erase(0, cell.find_first_not_of(" \t"));
    cell.erase(cell.find_last_not_of(" \t\r") + 1);
    out.push_back(cell);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

}  // namespace

std::vector<PoseEstimate> ReadResultsCsv(const std::string& path) {
  const std::string text = io_detail::ReadFileBytes(path);
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::vector<int> column(7, -1);  // position of each expected column in the header
  bool header = false;
  std::vector<PoseEstimate> out;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    const std::vector<std::string> cells = SplitComma(line);
    if (!header) {
      for (std::size_t i = 0; i < cells.size(); ++i)
        for (int k = 0; k < 7; ++k)
          if (cells[i] == kCsvColumns[k]) column[k] = static_cast<int>(i);
      for (int k = 0; k < 7; ++k)
        Require(column[k] >= 0, path, ": line ", line_no, ": header lacks column '", kCsvColumns[k],
                "' (expected scene_id,im_id,obj_id,score,R,t,time)");
      Require(cells.size() == 7, path, ": line ", line_no, ": header has ", cells.size(), " columns, expected 7");
      header = true;
      continue;
    }
    const std::string where = path + ": line " + std::to_string(line_no);
    Require(cells.size() == 7, where, ": ", cells.size(), " columns, expected 7 (scene_id,im_id,obj_id,score,R,t,time)");
    auto cell = [&](int k) -> const std::string& { return cells[column[k]]; };
    auto integer = [&](int k) {
      std::int64_t v = 0;
      Require(io_detail::ParseInt64(cell(k), &v) && v >= 0 && v <= 99999999, where, ": ", kCsvColumns[k], " '",
              cell(k), "' is not a non-negative integer");
      return static_cast<int>(v);
    };
    auto numbers = [&](int k, std::size_t n) {
      const auto tok = io_detail::SplitWhitespace(cell(k));
      Require(tok.size() == n, where, ": ", kCsvColumns[k], " has ", tok.size(), " numbers, expected ", n);
      std::vector<double> v(n);
      for (std::size_t i = 0; i < n; ++i)
        Require(io_detail::ParseDouble(tok[i], &v[i]) && std::isfinite(v[i]), where, ": ", kCsvColumns[k], " value '",
                std::string(tok[i]), "' is not a finite number");
      return v;
    };
    PoseEstimate e;
    e.scene_id = integer(0);
    e.im_id = integer(1);
    e.obj_id = integer(2);
    e.score = numbers(3, 1)[0];
    const Mat3d r = CheckedRotation(numbers(4, 9), where);
    const std::vector<double> t = numbers(5, 3);
    e.camera_from_object = MakePose(r, Vec3d(t[0], t[1], t[2]) / 1000.0);  // mm -> m
    e.time = numbers(6, 1)[0];
    out.push_back(e);
  }
  Require(header, path, ": empty file (expected the header scene_id,im_id,obj_id,score,R,t,time)");
  return out;
}

void WriteResultsCsv(const std::string& path, const std::vector<PoseEstimate>& estimates) {
  std::string out = "scene_id,im_id,obj_id,score,R,t,time\n";
  for (const PoseEstimate& e : estimates) {
    Require(std::isfinite(e.score) && std::isfinite(e.time), path, ": estimate for scene ", e.scene_id, " image ",
            e.im_id, " has a non-finite score or time");
    RequireFinitePose(e.camera_from_object, path);
    const Mat3d& r = e.camera_from_object.linear();
    const Vec3d t = e.camera_from_object.translation() * 1000.0;
    out += std::to_string(e.scene_id) + "," + std::to_string(e.im_id) + "," + std::to_string(e.obj_id) + "," +
           FormatDouble(e.score) + ",";
    for (int i = 0; i < 9; ++i) out += (i ? " " : "") + FormatDouble(r(i / 3, i % 3));
    out += ",";
    for (int i = 0; i < 3; ++i) out += (i ? " " : "") + FormatDouble(t[i]);
    out += "," + FormatDouble(e.time) + "\n";
  }
  io_detail::WriteFileBytes(path, out);
}

}  // namespace pickpose
