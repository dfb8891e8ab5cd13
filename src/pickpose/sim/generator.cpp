#include "pickpose/sim/generator.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/io/output.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/sim/arm.h"
#include "pickpose/sim/textures.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a) { return std::chrono::duration<double>(Clock::now() - a).count(); }

std::string Id6(int id) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%06d", id);
  return buf;
}

// {"obj_id", "cam_R_m2c", "cam_t_m2c" (mm)} as in scene_gt.json.
nlohmann::ordered_json PoseJson(int obj_id, const Pose& camera_from_object) {
  nlohmann::ordered_json e;
  e["obj_id"] = obj_id;
  std::vector<double> r, t;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) r.push_back(camera_from_object.linear()(a, b));
  for (int a = 0; a < 3; ++a) t.push_back(camera_from_object.translation()(a) * 1000.0);
  e["cam_R_m2c"] = r;
  e["cam_t_m2c"] = t;
  return e;
}

std::string Join(const std::string& a, const std::string& b) { return (fs::path(a) / b).string(); }

void MakeDirs(const std::string& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  Require(!ec && fs::is_directory(dir), dir, ": cannot create folder (", ec.message(), ")");
}

// What the scene holds, for rendering and annotation.
enum class Role { kObject, kPhoto, kStatic, kDistractor, kClutter };
struct Item {
  int mesh = -1;          // index into SceneContent::meshes (= renderer handle order)
  int obj_id = 0;         // object id (objects) or photographed object (photos)
  Role role = Role::kStatic;
  int body = -1;          // physics body index
  Pose world_from_item = Pose::Identity();
  double specularity = 0;  // 0..1, clutter mode's specular dropout
  // Photos: the photographed object as the print shows it (centre on the printed face), for
  // scene_photo_objects.json.
  Pose card_from_object = Pose::Identity();
};

struct SceneContent {
  std::vector<Mesh> meshes;
  std::vector<Item> items;
  std::vector<PhysicsBody> bodies;
  DropRegion region;
  Vec3d target = Vec3d::Zero();  // what the cameras look at
  // Clutter mode: its options (null = plain scene) and the direction from the targets towards
  // the cameras (radians about world z; the walls are on the other side).
  const ClutterOptions* clutter = nullptr;
  double front_azimuth = 0;
};

void AddStatic(SceneContent& s, const std::vector<StaticBox>& boxes) {
  for (const auto& b : boxes) {
    Item it;
    it.mesh = static_cast<int>(s.meshes.size());
    s.meshes.push_back(MakeColoredBox(b.size, b.color));
    it.role = Role::kStatic;
    it.body = static_cast<int>(s.bodies.size());  // world_from_item = world_from_body after Settle
    PhysicsBody pb;
    pb.box_size = b.size;
    pb.mass = 0;
    pb.world_from_body = b.world_from_box;
    s.bodies.push_back(pb);
    s.items.push_back(it);
  }
}

// Static geometry with its top surface at z = 0 around `centre` (x, y).
void AddContainer(SceneContent& s, const std::string& kind, const Vec2d& centre, const Vec2d& inner, double wall) {
  const Vec3d c(centre.x(), centre.y(), 0);
  if (kind == "bin") {
    BinOptions b;
    b.inner_length = inner.x();
    b.inner_width = inner.y();
    b.wall_height = wall;
    AddStatic(s, MakeBin(b, c));
  } else if (kind == "table") {
    AddStatic(s, MakeTable(Vec2d(std::max(1.0, inner.x() + 0.4), std::max(0.8, inner.y() + 0.4)), c));
  } else if (kind == "pallet") {
    AddStatic(s, MakePallet(c));
  } else {
    Fail("unknown container '", kind, "' (known: bin, table, pallet)");
  }
}

void AddDistractors(SceneContent& s, int count, Rng& rng) {
  for (int i = 0; i < count; ++i) {
    Vec3d size;
    Item it;
    it.mesh = static_cast<int>(s.meshes.size());
    s.meshes.push_back(MakeDistractorBox(rng, &size));
    it.role = Role::kDistractor;
    it.body = static_cast<int>(s.bodies.size());
    PhysicsBody pb;
    pb.box_size = size;
    pb.mass = 0.05 + 400 * size.prod();
    s.bodies.push_back(pb);
    s.items.push_back(it);
  }
}

// Clutter mode's static surroundings: the colliding ones become static bodies (mesh in the body
// frame), the others are drawn only.
void AddSurroundings(SceneContent& s, std::vector<StaticMesh> meshes) {
  for (auto& m : meshes) {
    Item it;
    it.mesh = static_cast<int>(s.meshes.size());
    s.meshes.push_back(std::move(m.mesh));
    it.role = Role::kStatic;
    it.specularity = m.specularity;
    if ((m.collision_box.array() > 0).all()) {
      it.body = static_cast<int>(s.bodies.size());  // world_from_item = world_from_body after Settle
      PhysicsBody pb;
      pb.box_size = m.collision_box;
      pb.mass = 0;
      pb.world_from_body = m.world_from_mesh;
      s.bodies.push_back(pb);
    } else {
      it.world_from_item = m.world_from_mesh;
    }
    s.items.push_back(it);
  }
}

std::vector<Vec3f> Subsample(const std::vector<Vec3f>& v, std::size_t max_count) {
  if (v.size() <= max_count) return v;
  std::vector<Vec3f> out;
  const double step = static_cast<double>(v.size()) / max_count;
  for (std::size_t i = 0; i < max_count; ++i) out.push_back(v[static_cast<std::size_t>(i * step)]);
  return out;
}

ImageU8 MaskOf(const ImageU16& ids, int id) {
  ImageU8 m(ids.width, ids.height, 1, 0);
  for (std::size_t i = 0; i < ids.data.size(); ++i) m.data[i] = ids.data[i] == id ? 255 : 0;
  return m;
}

std::array<int, 4> BboxOf(const ImageU8& mask, int* count) {
  int x0 = mask.width, y0 = mask.height, x1 = -1, y1 = -1, n = 0;
  for (int v = 0; v < mask.height; ++v)
    for (int u = 0; u < mask.width; ++u)
      if (mask.At(u, v)) {
        ++n;
        x0 = std::min(x0, u); y0 = std::min(y0, v); x1 = std::max(x1, u); y1 = std::max(y1, v);
      }
  *count = n;
  if (n == 0) return {{-1, -1, -1, -1}};
  return {{x0, y0, x1 - x0 + 1, y1 - y0 + 1}};
}

struct Defaults {
  std::string arm, container;
  double distance;
  int distractors;
};

struct Rig {
  CameraModel camera;
  Arm arm;
  Pose hand_from_camera = Pose::Identity();
};

Rig MakeRig(const DatasetOptions& d, const Defaults& def) {
  Rig rig{CameraPreset(d.camera), Arm::FromDescription(ArmDescriptionByName(d.arm.empty() ? def.arm : d.arm)),
          Pose::Identity()};
  // The camera sits beside the flange, looking along the tool axis (approximate mounting of the
  // Xtion bracket / Gen3 vision module: 55 mm off the tool axis).
  rig.hand_from_camera.translation() = Vec3d(0, 0.055, 0.0);
  return rig;
}

// Renders every view of a settled scene and writes its BOP folder.
void RenderScene(const DatasetOptions& d, const Defaults& def, const Rig& rig, int scene_id, SceneContent& s,
                 Rng& rng, GenerationStats& stats, int& done, int total, const ProgressCallback& progress) {
  const auto t0 = Clock::now();
  RendererOptions ro;
  std::unique_ptr<Renderer> renderer = CreateRenderer(ro);
  stats.renderer = renderer->Description();
  std::vector<int> handles;
  for (const auto& m : s.meshes) handles.push_back(renderer->AddMesh(m));
  std::vector<RenderInstance> instances;
  for (std::size_t i = 0; i < s.items.size(); ++i) {
    RenderInstance ri;
    ri.mesh = handles[s.items[i].mesh];
    ri.world_from_object = s.items[i].world_from_item;
    ri.instance_id = static_cast<int>(i) + 1;
    instances.push_back(ri);
  }
  std::vector<ArmView> views;
  if (s.clutter) {
    // A free camera as in LM-O (hand-held Kinect), not the eye-in-hand one: the arm cannot hold
    // the camera 1.3 m from the targets at 60 degrees.
    for (const Pose& p : ClutterCameraPoses(s.target, s.front_azimuth, d.views, *s.clutter, rng)) {
      ArmView v;
      v.base_from_camera = p;
      views.push_back(v);
    }
  } else {
    ViewpointOptions vo;
    vo.views = d.views;
    vo.distance = d.view_distance > 0 ? d.view_distance : def.distance;
    vo.max_tilt_deg = d.max_tilt_deg;
    views = LookAtViews(rig.arm, rig.hand_from_camera, s.target, vo, rng);
  }
  DepthNoiseOptions depth_noise = rig.camera.depth_noise;
  if (s.clutter) {
    depth_noise.far_edge_dropout = s.clutter->far_edge_dropout;
    depth_noise.far_edge_width_px = s.clutter->far_edge_width_px;
    depth_noise.dark_dropout = s.clutter->dark_dropout;
    depth_noise.dark_albedo = s.clutter->dark_albedo;
    depth_noise.specular_dropout = s.clutter->specular_dropout;
  }
  // Clutter mode: what the projector's light meets (unlit colour, each item's specularity),
  // rendered from the depth sensor.
  const auto surface_maps = [&](const Pose& sensor_from_world, const Intrinsics& k) {
    Light flat;
    flat.ambient = 1.0;
    flat.diffuse = 0.0;
    flat.specular = 0.0;
    const RenderOutput r = renderer->Render(instances, sensor_from_world, k, flat);
    SurfaceMaps maps;
    maps.albedo = ImageF(k.width, k.height, 1, 0.0f);
    maps.specularity = ImageF(k.width, k.height, 1, 0.0f);
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        // Rec. 601 luma as the stand-in for the near-infrared albedo.
        maps.albedo.At(u, v) = static_cast<float>(
            (0.299 * r.color.At(u, v, 0) + 0.587 * r.color.At(u, v, 1) + 0.114 * r.color.At(u, v, 2)) / 255.0);
        const int id = r.instance.At(u, v);
        if (id > 0) maps.specularity.At(u, v) = static_cast<float>(s.items[id - 1].specularity);
      }
    return maps;
  };

  const std::string scene_dir = Join(Join(d.out_dir, d.split), Id6(scene_id));
  for (const char* sub : {"rgb", "depth", "mask", "mask_visib"}) MakeDirs(Join(scene_dir, sub));
  const CameraModel& cam = rig.camera;
  std::vector<BopImage> images;
  nlohmann::ordered_json photo_objects = nlohmann::ordered_json::object();
  for (int v = 0; v < static_cast<int>(views.size()); ++v) {
    const Pose camera_from_world = views[v].base_from_camera.inverse();
    Light light;
    light.direction_in_camera = Vec3d(rng.Uniform(-0.4, 0.4), rng.Uniform(-0.6, 0.2), 1.0).normalized();
    RenderOutput out = renderer->Render(instances, camera_from_world, cam.color, light);
    ImageF depth;
    if (cam.separate_depth) {
      const Pose depth_from_world = cam.color_from_depth.inverse() * camera_from_world;
      RenderOutput dr = renderer->Render(instances, depth_from_world, cam.depth, light);
      depth = std::move(dr.depth);
      if (d.noise && s.clutter) {
        const SurfaceMaps maps = surface_maps(depth_from_world, cam.depth);
        ApplyDepthNoise(depth, cam.depth, depth_noise, rng, &maps);
      } else if (d.noise) {
        ApplyDepthNoise(depth, cam.depth, cam.depth_noise, rng);
      }
      depth = RegisterDepth(depth, cam.depth, cam.color, cam.color_from_depth);
    } else {
      depth = std::move(out.depth);
      if (d.noise && s.clutter) {
        const SurfaceMaps maps = surface_maps(camera_from_world, cam.color);
        ApplyDepthNoise(depth, cam.color, depth_noise, rng, &maps);
      } else if (d.noise) {
        ApplyDepthNoise(depth, cam.color, cam.depth_noise, rng);
      }
    }
    if (d.noise) ApplyColorNoise(out.color, cam.color_noise, rng);
    BopImage im;
    im.scene_id = scene_id;
    im.im_id = v;
    im.intrinsics = cam.color;
    im.depth_scale = 1.0;
    im.camera_from_world = camera_from_world;
    const std::string name = Id6(v);
    const std::string name_key = std::to_string(v);
    WritePng(Join(Join(scene_dir, "rgb"), name + ".png"), out.color);
    WritePng(Join(Join(scene_dir, "depth"), name + ".png"), DepthToRaw(depth, 1.0));
    for (std::size_t i = 0; i < s.items.size(); ++i) {
      const Item& it = s.items[i];
      if (it.role == Role::kPhoto) {
        im.photos.push_back({it.obj_id, camera_from_world * it.world_from_item});
        photo_objects[name_key].push_back(PoseJson(it.obj_id, camera_from_world * it.world_from_item * it.card_from_object));
        continue;
      }
      if (it.role != Role::kObject) continue;
      const int gt_index = static_cast<int>(im.gt.size());
      im.gt.push_back({it.obj_id, camera_from_world * it.world_from_item});
      const ImageU8 visib = MaskOf(out.instance, instances[i].instance_id);
      const RenderOutput alone = renderer->RenderAlone(instances[i], camera_from_world, cam.color);
      const ImageU8 full = MaskOf(alone.instance, instances[i].instance_id);
      BopInstanceInfo info;
      info.bbox_obj = BboxOf(full, &info.px_count_all);
      info.bbox_visib = BboxOf(visib, &info.px_count_visib);
      for (std::size_t p = 0; p < visib.data.size(); ++p)
        if (visib.data[p] && depth.data[p] > 0) ++info.px_count_valid;
      info.visib_fract = info.px_count_all > 0 ? static_cast<double>(info.px_count_visib) / info.px_count_all : 0.0;
      im.gt_info.push_back(info);
      const std::string mask_name = name + "_" + Id6(gt_index) + ".png";
      WritePng(Join(Join(scene_dir, "mask"), mask_name), full);
      WritePng(Join(Join(scene_dir, "mask_visib"), mask_name), visib);
    }
    images.push_back(std::move(im));
    ++stats.images;
    ++done;
    if (progress) progress(done, total);
  }
  WriteSceneJson(scene_dir, images);
  if (!photo_objects.empty()) {
    // The photographed objects as the prints show them (RenderPhoto): one entry per entry of
    // scene_photos.json, in its order and layout (what a detector fooled by a photo would report).
    const std::string path = Join(scene_dir, "scene_photo_objects.json");
    std::ofstream out(path);
    out << photo_objects.dump(1) << "\n";
    Require(static_cast<bool>(out), path, ": cannot write");
  }
  stats.render_seconds += Seconds(t0);
}

// Drops the scene's dynamic bodies and copies the settled poses into the items; lost bodies
// (fallen off) are removed from the scene.
void Settle(SceneContent& s, const PhysicsOptions& physics, Rng& rng, GenerationStats& stats) {
  const auto t0 = Clock::now();
  const SettleResult r = DropPile(s.bodies, s.region, physics, rng);
  stats.physics_seconds += Seconds(t0);
  stats.simulated_seconds += r.simulated_time;
  if (!r.at_rest) ++stats.piles_not_at_rest;
  std::vector<Item> kept;
  std::vector<Vec3d> objects;  // where the settled objects are
  for (auto& it : s.items) {
    if (it.role == Role::kClutter) ++stats.clutter_objects;
    if (it.body >= 0) {
      if (r.lost[it.body]) {
        if (it.role == Role::kClutter) ++stats.clutter_lost;
        continue;
      }
      it.world_from_item = r.world_from_body[it.body] * it.world_from_item;
    }
    if (it.role == Role::kObject) objects.push_back(it.world_from_item.translation());
    kept.push_back(it);
  }
  s.items = std::move(kept);
  s.target = PileTarget(objects, s.region.center);
}

void PrepareOutput(const DatasetOptions& d) {
  RequireValid(d, "sim");
  MakeDirs(d.out_dir);
  MakeDirs(Join(d.out_dir, "models"));
  MakeDirs(Join(d.out_dir, d.split));
}

// An item whose mesh lives in its physics body's frame (world_from_item = world_from_body after
// Settle; static bodies keep their world_from_body).
Item DynamicItem(SceneContent& s, Mesh mesh, Role role, int obj_id, PhysicsBody body) {
  Item it;
  it.mesh = static_cast<int>(s.meshes.size());
  s.meshes.push_back(std::move(mesh));
  it.role = role;
  it.obj_id = obj_id;
  it.body = static_cast<int>(s.bodies.size());
  s.bodies.push_back(std::move(body));
  return it;
}

}  // namespace

std::string DatasetOptions::Check() const {
  if (out_dir.empty()) return "the output folder (--out) is empty";
  if (split.empty() || split.find('/') != std::string::npos) return "split must be a plain folder name";
  if (scenes < 1) return "scenes must be >= 1 (got " + std::to_string(scenes) + ")";
  if (seed < 0) return "seed must be >= 0";
  if (views < 1 || views > 100) return "views must be in [1, 100]";
  if (camera != "xtion" && camera != "kg3") return "unknown camera '" + camera + "' (known: xtion, kg3)";
  if (!arm.empty() && arm != "gen3" && arm != "ur5" && arm != "ur10")
    return "unknown arm '" + arm + "' (known: gen3, ur5, ur10)";
  if (!container.empty() && container != "bin" && container != "table" && container != "pallet")
    return "unknown container '" + container + "' (known: bin, table, pallet)";
  if (!(view_distance >= 0 && view_distance < 5)) return "view_distance must be in [0, 5) m";
  if (!(max_tilt_deg >= 0 && max_tilt_deg < 80)) return "max_tilt_deg must be in [0, 80)";
  if (distractors < -1 || distractors > 50) return "distractors must be in [-1, 50]";
  return "";
}

std::string PlankSceneOptions::Check() const {
  if (planks < 1 || planks > 200) return "planks must be in [1, 200] (got " + std::to_string(planks) + ")";
  if (!textures_dir.empty()) {
    std::error_code ec;
    if (!fs::is_directory(textures_dir, ec)) return "texture folder '" + textures_dir + "' does not exist";
  }
  if (!model_texture.empty()) {
    std::error_code ec;
    if (!fs::is_regular_file(model_texture, ec)) return "model texture '" + model_texture + "' is not a file";
  }
  std::string why = plank.Check();
  if (!why.empty()) return why;
  return wood.Check();
}

std::string ObjectSceneOptions::Check() const {
  if (models_dir.empty()) return "the models folder (--models) is empty";
  std::error_code ec;
  if (!fs::is_directory(models_dir, ec)) return "models folder '" + models_dir + "' does not exist";
  if (instances < 1 || instances > 20) return "instances must be in [1, 20]";
  if (photos < 0 || photos > 50) return "photos must be in [0, 50]";
  if (!(photo_thickness > 0 && photo_thickness < 0.01)) return "photo_thickness must be in (0, 10) mm";
  if (!(standing_photo_fraction >= 0 && standing_photo_fraction <= 1)) return "standing_photo_fraction must be in [0, 1]";
  return clutter.Check();
}

Vec3d PileTarget(const std::vector<Vec3d>& objects, const Vec3d& fallback, double fallen) {
  // Counting objects that fell onto the floor pulled the target down and put the camera nearer
  // to the pile than the sensor's minimum range (objects without depth).
  double top = -std::numeric_limits<double>::infinity();
  for (const Vec3d& p : objects) top = std::max(top, p.z());
  Vec3d sum = Vec3d::Zero();
  int n = 0;
  for (const Vec3d& p : objects)
    if (p.z() >= top - fallen) sum += p, ++n;
  return n > 0 ? Vec3d(sum / n) : fallback;
}

std::vector<int> ParseIdList(const std::string& text) {
  std::vector<int> ids;
  std::stringstream in(text);
  std::string tok;
  while (std::getline(in, tok, ',')) {
    const auto b = tok.find_first_not_of(" \t"), e = tok.find_last_not_of(" \t");
    Require(b != std::string::npos, "object id list '", text, "': empty entry");
    tok = tok.substr(b, e - b + 1);
    std::size_t used = 0;
    int id = 0;
    try {
      id = std::stoi(tok, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    Require(used == tok.size() && id > 0, "object id list '", text, "': '", tok, "' is not a positive integer");
    Require(std::find(ids.begin(), ids.end(), id) == ids.end(), "object id list '", text, "': ", id, " twice");
    ids.push_back(id);
  }
  return ids;
}

static GenerationStats GeneratePlankDatasetStaged(const DatasetOptions& d, const PlankSceneOptions& p, const PhysicsOptions& physics,
                                                  const ProgressCallback& progress) {
  const auto t0 = Clock::now();
  RequireValid(p, "sim planks");
  RequireValid(physics, "sim physics");
  const Defaults def{"ur10", "bin", 0.95, 0};
  const Rig rig = MakeRig(d, def);
  PrepareOutput(d);
  WoodPhotoLibrary photos, model_photos;
  if (!p.textures_dir.empty()) photos = HoldOutFirstRegion(LoadWoodPhotos(p.textures_dir), &model_photos);
  if (!p.model_texture.empty()) model_photos = LoadWoodPhoto(p.model_texture);

  // BOP model: one object for the nominal plank size. Its texture is a board the pile never
  // uses (plank paper: the model's codes come from another board): --model-texture, else the
  // library's held-out first region, else procedural from a fixed seed. A plank library instead
  // writes every board as its own object below.
  std::vector<BopObjectInfo> library;
  if (!p.library) {
    Rng model_rng(static_cast<std::uint64_t>(d.seed), 0xB0B0);
    const Vec3d nominal(p.plank.length, p.plank.width, p.plank.thickness);
    Plank model = MakeUntexturedPlank(nominal, p.plank.pixels_per_metre);
    model.mesh.texture = model_photos.regions.empty() ? ProceduralWoodTexture(nominal, model.atlas, p.wood, model_rng)
                                                      : PhotoWoodTexture(nominal, model.atlas, model_photos, model_rng);
    WritePly(Join(Join(d.out_dir, "models"), "obj_000001.ply"), model.mesh, true, 1000.0);
    BopObjectInfo info;
    info.obj_id = 1;
    info.diameter = nominal.norm();
    info.bounds = ComputeBounds(model.mesh.vertices);
    info.symmetries_discrete = BoxSymmetries();
    WriteModelsInfo(Join(Join(d.out_dir, "models"), "models_info.json"), {info});
  }
  const CameraModel cam = CameraPreset(d.camera);
  WriteCameraJson(Join(d.out_dir, "camera.json"), cam.color, 1.0);

  GenerationStats stats;
  int done = 0;
  const int total = d.scenes * d.views;
  const std::string container = d.container.empty() ? def.container : d.container;
  const Vec2d centre(0.65, 0.0);
  for (int scene = 0; scene < d.scenes; ++scene) {
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(d.seed), static_cast<std::uint64_t>(scene));
    SceneContent s;
    const Vec2d inner(0.90, 0.70);
    AddContainer(s, container, centre, inner, 0.25);
    WoodOptions wood = p.wood;
    if (p.mix_palettes) wood.palette = scene % 2 == 0 ? "red pine" : "camphor pine";
    for (int i = 0; i < p.planks; ++i) {
      Plank plank = photos.regions.empty() ? MakeProceduralPlank(p.plank, wood, rng)
                                           : MakePhotoPlank(p.plank, photos, rng);
      PhysicsBody body;
      body.box_size = plank.size;
      body.mass = 500 * plank.size.prod();  // pine, about 500 kg/m^3
      int obj_id = 1;
      if (p.library) {  // the board's intake scan: its own mesh and texture
        obj_id = static_cast<int>(library.size()) + 1;
        WritePly(Join(Join(d.out_dir, "models"), "obj_" + Id6(obj_id) + ".ply"), plank.mesh, true, 1000.0);
        BopObjectInfo info;
        info.obj_id = obj_id;
        info.diameter = plank.size.norm();
        info.bounds = ComputeBounds(plank.mesh.vertices);
        info.symmetries_discrete = BoxSymmetries();
        library.push_back(info);
      }
      s.items.push_back(DynamicItem(s, std::move(plank.mesh), Role::kObject, obj_id, body));
    }
    AddDistractors(s, d.distractors < 0 ? def.distractors : d.distractors, rng);
    // Planks fall yawed by at most +-20 degrees from the bin's long axis, inside the walls.
    PhysicsOptions po = physics;
    po.yaw_range_deg = std::min(po.yaw_range_deg, 20.0);
    const double c = std::cos(20 * kPi / 180), sn = std::sin(20 * kPi / 180);
    const double hx = 0.5 * (p.plank.length * c + p.plank.width * sn), hy = 0.5 * (p.plank.length * sn + p.plank.width * c);
    s.region.center = Vec3d(centre.x(), centre.y(), 0.0);
    s.region.half_extent = Vec2d(std::max(0.0, inner.x() / 2 - hx - 0.02), std::max(0.0, inner.y() / 2 - hy - 0.02));
    Settle(s, po, rng, stats);
    RenderScene(d, def, rig, scene, s, rng, stats, done, total, progress);
    ++stats.scenes;
  }
  if (p.library) WriteModelsInfo(Join(Join(d.out_dir, "models"), "models_info.json"), library);
  stats.total_seconds = Seconds(t0);
  return stats;
}

namespace {

struct SourceModel {
  int obj_id = 0;
  Mesh mesh;  // metres
  BopObjectInfo info;
};

double BruteDiameter(const std::vector<Vec3f>& v) {
  const auto pts = Subsample(v, 3000);
  double best = 0;
  for (std::size_t i = 0; i < pts.size(); ++i)
    for (std::size_t j = i + 1; j < pts.size(); ++j) best = std::max(best, static_cast<double>((pts[i] - pts[j]).squaredNorm()));
  return std::sqrt(best);
}

std::vector<SourceModel> LoadModels(const ObjectSceneOptions& o) {
  std::vector<int> ids = ParseIdList(o.obj_ids);
  const std::string info_path = Join(o.models_dir, "models_info.json");
  nlohmann::json info = nlohmann::json::object();
  if (fs::is_regular_file(info_path)) {
    std::ifstream in(info_path);
    try {
      in >> info;
    } catch (const std::exception& e) {
      Fail(info_path, ": malformed JSON (", e.what(), ")");
    }
    Require(info.is_object(), info_path, ": expected an object keyed by object id");
  }
  if (ids.empty()) {
    for (auto it = info.begin(); it != info.end(); ++it) ids.push_back(ParseIdList(it.key()).at(0));
    if (ids.empty()) {
      for (const auto& e : fs::directory_iterator(o.models_dir)) {
        const std::string n = e.path().filename().string();
        if (n.size() == 14 && n.rfind("obj_", 0) == 0 && n.substr(10) == ".ply") ids.push_back(std::stoi(n.substr(4, 6)));
      }
    }
    std::sort(ids.begin(), ids.end());
  }
  Require(!ids.empty(), o.models_dir, ": no models (no models_info.json entries and no obj_*.ply)");
  std::vector<SourceModel> models;
  for (int id : ids) {
    SourceModel m;
    m.obj_id = id;
    const std::string path = Join(o.models_dir, "obj_" + Id6(id) + ".ply");
    Require(fs::is_regular_file(path), path, ": model of object ", id, " does not exist");
    m.mesh = ReadPly(path, 0.001);
    Require(!m.mesh.vertices.empty() && !m.mesh.faces.empty(), path, ": the model has no faces");
    m.info.obj_id = id;
    m.info.bounds = ComputeBounds(m.mesh.vertices);
    Require(m.info.bounds.Valid(), path, ": no finite vertices");
    const std::string key = std::to_string(id);
    if (info.contains(key) && info[key].contains("diameter") && info[key]["diameter"].is_number()) {
      m.info.diameter = info[key]["diameter"].get<double>() / 1000.0;
      if (info[key].contains("symmetries_discrete")) {
        for (const auto& s : info[key]["symmetries_discrete"]) m.info.symmetries_discrete.push_back(
            PoseFromRowMajor(s.get<std::vector<double>>(), 0.001));
      }
      if (info[key].contains("symmetries_continuous")) {
        for (const auto& s : info[key]["symmetries_continuous"]) {
          const auto a = s.at("axis").get<std::vector<double>>(), off = s.at("offset").get<std::vector<double>>();
          Require(a.size() == 3 && off.size() == 3, info_path, ": object ", id, ": bad continuous symmetry");
          m.info.symmetries_continuous.push_back({Vec3d(a[0], a[1], a[2]), Vec3d(off[0], off[1], off[2]) / 1000.0});
        }
      }
    } else {
      m.info.diameter = BruteDiameter(m.mesh.vertices);
    }
    models.push_back(std::move(m));
  }
  return models;
}

// A "printed photo" of a model: rendered alone from a random view, cropped to the object, on
// white paper. Also returns the metres per pixel of the life-size print and card_from_object:
// the object as a camera looking straight at the print (from above its printed face, image axes
// along the card's +x and -y, MakePhotoCard) sees it, its centre on the printed face (the print is
// life-size at the object's centre, so that pose projects onto the print).
ImageU8 RenderPhoto(Renderer& renderer, int handle, double diameter, double thickness, Rng& rng,
                    double* metres_per_px, Pose* card_from_object) {
  const int size = 256;
  const double dist = 3 * diameter;
  const double f = 0.45 * size * dist / (0.5 * diameter);
  const Intrinsics k{size, size, f, f, (size - 1) / 2.0, (size - 1) / 2.0};
  const double u1 = rng.Uniform(), u2 = rng.Uniform(), u3 = rng.Uniform();
  const double a = std::sqrt(1 - u1), b = std::sqrt(u1);
  const Eigen::Quaterniond q(b * std::cos(2 * kPi * u3), a * std::sin(2 * kPi * u2), a * std::cos(2 * kPi * u2),
                             b * std::sin(2 * kPi * u3));
  RenderInstance ri;
  ri.mesh = handle;
  ri.instance_id = 1;
  ri.world_from_object = MakePose(q.normalized().toRotationMatrix(), Vec3d(0, 0, dist));
  const RenderOutput out = renderer.Render({ri}, Pose::Identity(), k);
  int count = 0;
  const ImageU8 mask = MaskOf(out.instance, 1);
  auto box = BboxOf(mask, &count);
  if (count == 0) box = {{0, 0, size, size}};
  const int margin = 6;
  const int x0 = std::max(0, box[0] - margin), y0 = std::max(0, box[1] - margin);
  const int x1 = std::min(size, box[0] + box[2] + margin), y1 = std::min(size, box[1] + box[3] + margin);
  ImageU8 photo(x1 - x0, y1 - y0, 3, 245);
  for (int v = y0; v < y1; ++v)
    for (int u = x0; u < x1; ++u)
      if (mask.At(u, v))
        for (int c = 0; c < 3; ++c) photo.At(u - x0, v - y0, c) = out.color.At(u, v, c);
  *metres_per_px = dist / f;
  // The photo camera's principal point lies at this point of the printed face (card frame:
  // centred, photo column j at x = -w/2 + (j + 0.5) * mpp, row i at y = h/2 - (i + 0.5) * mpp).
  const double mpp = *metres_per_px;
  const Vec3d principal_on_card(-photo.width * mpp / 2 + (k.cx - x0 + 0.5) * mpp,
                                photo.height * mpp / 2 - (k.cy - y0 + 0.5) * mpp, thickness / 2);
  // card_from_photo_camera: camera x -> card +x, y -> -y, z (into the print) -> -z, and the
  // camera's optical axis at depth dist meets the print at principal_on_card.
  const Mat3d flip = AxisAngle(Vec3d::UnitX(), kPi);
  const Pose card_from_camera = MakePose(flip, principal_on_card - flip * Vec3d(0, 0, dist));
  *card_from_object = card_from_camera * ri.world_from_object;
  return photo;
}

}  // namespace

ImageU8 RenderObjectPhoto(Renderer& renderer, int mesh_handle, double diameter, double thickness, Rng& rng,
                          double* metres_per_px, Pose* card_from_object) {
  return RenderPhoto(renderer, mesh_handle, diameter, thickness, rng, metres_per_px, card_from_object);
}

static GenerationStats GenerateObjectDatasetStaged(const DatasetOptions& d, const ObjectSceneOptions& o,
                                            const PhysicsOptions& physics, const ProgressCallback& progress) {
  const auto t0 = Clock::now();
  RequireValid(o, "sim objects");
  RequireValid(physics, "sim physics");
  const Defaults def{"gen3", "table", 0.7, 2};
  const Rig rig = MakeRig(d, def);
  const std::vector<SourceModel> models = LoadModels(o);
  PrepareOutput(d);
  std::vector<BopObjectInfo> infos;
  for (const auto& m : models) {
    WritePly(Join(Join(d.out_dir, "models"), "obj_" + Id6(m.obj_id) + ".ply"), m.mesh, true, 1000.0);
    infos.push_back(m.info);
  }
  WriteModelsInfo(Join(Join(d.out_dir, "models"), "models_info.json"), infos);
  const CameraModel cam = CameraPreset(d.camera);
  WriteCameraJson(Join(d.out_dir, "camera.json"), cam.color, 1.0);

  GenerationStats stats;
  int done = 0;
  const int total = d.scenes * d.views;
  const std::string container = d.container.empty() ? def.container : d.container;
  const Vec2d centre(0.5, 0.0);
  std::unique_ptr<Renderer> photo_renderer;
  std::vector<int> photo_handles;
  if (o.photos > 0) {
    photo_renderer = CreateRenderer(RendererOptions{});
    for (const auto& m : models) photo_handles.push_back(photo_renderer->AddMesh(m.mesh));
  }
  const bool clutter = o.clutter.objects > 0;
  std::vector<Mesh> user_meshes;
  std::vector<ImageU8> pictures;
  if (clutter && !o.clutter.distractors_dir.empty()) user_meshes = LoadDistractorMeshes(o.clutter.distractors_dir);
  if (clutter && !o.clutter.backgrounds_dir.empty()) pictures = LoadBackgroundImages(o.clutter.backgrounds_dir);
  for (int scene = 0; scene < d.scenes; ++scene) {
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(d.seed), static_cast<std::uint64_t>(scene));
    SceneContent s;
    if (clutter) {
      s.clutter = &o.clutter;
      s.front_azimuth = rng.Uniform(0, 2 * kPi);
      AddSurroundings(s, MakeClutterSurroundings(centre, s.front_azimuth, o.clutter, pictures, rng));
    } else {
      AddContainer(s, container, centre, Vec2d(0.5, 0.4), 0.15);
    }
    // Photos first, so that they lie under the objects; standing ones are static (on a stand).
    for (int k = 0; k < o.photos; ++k) {
      const std::size_t mi = rng.Below(static_cast<std::uint32_t>(models.size()));
      double mpp = 0;
      Pose card_from_object = Pose::Identity();
      const ImageU8 photo = RenderPhoto(*photo_renderer, photo_handles[mi], models[mi].info.diameter,
                                        o.photo_thickness, rng, &mpp, &card_from_object);
      const double w = photo.width * mpp, h = photo.height * mpp;
      Mesh card = MakePhotoCard(photo, w, h, o.photo_thickness);
      PhysicsBody body;
      body.box_size = Vec3d(w, h, o.photo_thickness);
      if (rng.Uniform() < o.standing_photo_fraction) {
        // Upright card: its -y axis (image down, MakePhotoCard) points down, bottom edge on the surface.
        const double yaw = rng.Uniform(0, 2 * kPi);
        const Mat3d r = AxisAngle(Vec3d::UnitZ(), yaw) * AxisAngle(Vec3d::UnitX(), kPi / 2);
        const Vec3d p(centre.x() + rng.Uniform(-0.15, 0.15), centre.y() + rng.Uniform(-0.12, 0.12), h / 2 + 1e-4);
        body.mass = 0;  // static: DropPile leaves it at world_from_body
        body.world_from_body = MakePose(r, p);
        s.items.push_back(DynamicItem(s, std::move(card), Role::kPhoto, models[mi].obj_id, body));
      } else {
        body.mass = 0.005;
        body.upright = true;  // lands printed side up (tilt <= max_tilt_deg)
        s.items.push_back(DynamicItem(s, std::move(card), Role::kPhoto, models[mi].obj_id, body));
      }
      s.items.back().card_from_object = card_from_object;
    }
    const auto add_target = [&](const SourceModel& m) {
      PhysicsBody body;
      body.hull = Subsample(m.mesh.vertices, 4000);
      body.mass = 0.2;
      if (clutter) {  // grippier and slower to roll, so that the heap stays a heap
        body.friction = 0.9;
        body.rolling_friction = 0.01;
      }
      s.items.push_back(DynamicItem(s, m.mesh, Role::kObject, m.obj_id, body));
    };
    if (clutter) {
      // Targets and unknown objects dropped interleaved into one small region, so that they
      // land on, against and under each other: sorted by a random key, uniform in [0, 0.7) for
      // targets and [0.2, 1) for clutter (targets tend to lie lower in the heap, as in LM-O where
      // the clutter is around and in front of them).
      const int targets = o.instances * static_cast<int>(models.size());
      std::vector<std::pair<double, int>> order;  // (key, >= 0: target index, < 0: clutter object)
      for (int i = 0; i < targets; ++i) order.emplace_back(rng.Uniform(0.0, 0.7), i);
      for (int k = 0; k < o.clutter.objects; ++k) order.emplace_back(rng.Uniform(0.2, 1.0), -1 - k);
      std::stable_sort(order.begin(), order.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
      for (const auto& [key, e] : order) {
        if (e >= 0) {
          add_target(models[static_cast<std::size_t>(e) % models.size()]);
          continue;
        }
        ClutterObject c = (!user_meshes.empty() && rng.Uniform() < o.clutter.mesh_fraction)
                              ? MakeMeshClutterObject(user_meshes[rng.Below(static_cast<std::uint32_t>(user_meshes.size()))], rng)
                              : MakeClutterObject(o.clutter, pictures, rng);
        const Bounds b = ComputeBounds(c.mesh.vertices);
        PhysicsBody body;
        body.hull = Subsample(c.mesh.vertices, 4000);
        body.mass = std::clamp(300.0 * (b.max - b.min).cast<double>().prod(), 0.02, 1.5);  // light plastic to full boxes
        body.friction = 0.9;
        body.rolling_friction = 0.01;
        Item it = DynamicItem(s, std::move(c.mesh), Role::kClutter, 0, body);
        it.specularity = c.specularity;
        s.items.push_back(it);
      }
    } else {
      for (int copy = 0; copy < o.instances; ++copy)
        for (const auto& m : models) add_target(m);
    }
    AddDistractors(s, d.distractors < 0 ? def.distractors : d.distractors, rng);
    PhysicsOptions po = physics;
    po.random_orientation = true;
    po.drop_clearance = std::min(po.drop_clearance, 0.05);
    s.region.center = Vec3d(centre.x(), centre.y(), 0.0);
    s.region.half_extent = clutter ? Vec2d::Constant(o.clutter.drop_half_extent) : Vec2d(0.12, 0.10);
    if (clutter) {
      // Into a heap rather than scattered: bodies appear just above the pile and lose energy
      // faster (the plain scenes' damping lets round clutter roll 0.5 m away).
      po.drop_clearance = std::min(po.drop_clearance, 0.02);
      po.linear_damping = std::max(po.linear_damping, 0.5);
      po.angular_damping = std::max(po.angular_damping, 0.7);
    }
    Settle(s, po, rng, stats);
    RenderScene(d, def, rig, scene, s, rng, stats, done, total, progress);
    ++stats.scenes;
  }
  stats.total_seconds = Seconds(t0);
  return stats;
}

// Every dataset is written into StagingPath(out_dir) and renamed to out_dir when its last scene is
// written (io/output.h): a run that fails (full disk, kill) leaves no folder that looks complete.
template <class Generate>
GenerationStats WriteStaged(const DatasetOptions& d, Generate&& generate) {
  RequireValid(d, "sim");
  RequireWritableOutput(d.out_dir);
  RemoveStaging(d.out_dir);
  DatasetOptions staged = d;
  staged.out_dir = StagingPath(d.out_dir);
  GenerationStats stats;
  try {
    stats = generate(staged);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staged.out_dir, ec);  // a full disk gets its space back
    throw;
  }
  CommitStaged(d.out_dir);
  return stats;
}

GenerationStats GeneratePlankDataset(const DatasetOptions& d, const PlankSceneOptions& p, const PhysicsOptions& physics,
                                     const ProgressCallback& progress) {
  return WriteStaged(d, [&](const DatasetOptions& staged) { return GeneratePlankDatasetStaged(staged, p, physics, progress); });
}

GenerationStats GenerateObjectDataset(const DatasetOptions& d, const ObjectSceneOptions& o,
                                      const PhysicsOptions& physics, const ProgressCallback& progress) {
  return WriteStaged(d, [&](const DatasetOptions& staged) { return GenerateObjectDatasetStaged(staged, o, physics, progress); });
}

}  // namespace pickpose
