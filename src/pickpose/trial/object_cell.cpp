#include "pickpose/trial/object_cell.h"

#include <algorithm>
#include <cmath>
#include <array>
#include <map>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/sim/content.h"
#include "pickpose/sim/generator.h"
#include "pickpose/trial/capture.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
// The table: top 0.60 x 0.50 m at z = 0, centred at (0.5, 0) in front of the arm's base.
const Vec2d kTableCentre(0.5, 0.0);
const Vec2d kTableSize(0.60, 0.50);
constexpr double kPhotoThickness = 0.0005;  // m, as `sim objects`

struct Drawn {
  int body = -1;
  int mesh = -1;
  int obj_id = 0;      // 0: the table
  bool target = false;
  bool photo = false;
  Pose card_from_object = Pose::Identity();  // photos
};

// Vertex clustering: every vertex moves to the mean of the vertices in its `cell`-metre grid
// cell, and faces that collapse are dropped. Keeps the physics mesh of a scanned model (15-30k
// triangles in LM-O) to a few thousand, so that GImpact stays fast; the surface moves by less
// than a cell.
Mesh SimplifyMesh(const Mesh& mesh, double cell) {
  std::map<std::array<long, 3>, int> index;
  std::vector<Vec3d> sum;
  std::vector<int> count, remap(mesh.vertices.size(), -1);
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    const Vec3f& v = mesh.vertices[i];
    const std::array<long, 3> key = {std::lround(std::floor(v.x() / cell)), std::lround(std::floor(v.y() / cell)),
                                     std::lround(std::floor(v.z() / cell))};
    const auto [it, added] = index.emplace(key, static_cast<int>(sum.size()));
    if (added) {
      sum.emplace_back(Vec3d::Zero());
      count.push_back(0);
    }
    sum[static_cast<std::size_t>(it->second)] += v.cast<double>();
    ++count[static_cast<std::size_t>(it->second)];
    remap[i] = it->second;
  }
  Mesh out;
  for (std::size_t k = 0; k < sum.size(); ++k) out.vertices.push_back((sum[k] / count[k]).cast<float>());
  for (const auto& f : mesh.faces) {
    const Vec3i g(remap[static_cast<std::size_t>(f[0])], remap[static_cast<std::size_t>(f[1])], remap[static_cast<std::size_t>(f[2])]);
    if (g[0] != g[1] && g[1] != g[2] && g[0] != g[2]) out.faces.push_back(g);
  }
  return out;
}

}  // namespace

std::string ObjectCellOptions::Check() const {
  if (models_dir.empty()) return "models_dir is empty";
  if (obj_ids.empty()) return "obj_ids is empty (the objects to pick)";
  for (double id : obj_ids)
    if (!(id >= 1 && id < 1e6 && id == std::floor(id))) return "obj_ids must be positive integers";
  if (instances < 1 || instances > 10) return "instances must be in [1, 10]";
  if (others < 0 || others > 20) return "others must be in [0, 20]";
  if (photos < 0 || photos > 20) return "photos must be in [0, 20]";
  if (camera != "kg3" && camera != "xtion") return "camera must be kg3 or xtion";
  if (!(view_distance > 0.2 && view_distance < 1.5)) return "view_distance must be in (0.2, 1.5) m";
  if (!(view_tilt_deg >= 0 && view_tilt_deg <= 60)) return "view_tilt_deg must be in [0, 60]";
  if (!(settle_time > 0 && settle_time <= 60)) return "settle_time must be in (0, 60] s";
  if (!(object_friction > 0 && object_friction <= 2)) return "object_friction must be in (0, 2]";
  if (!(upright_fraction >= 0 && upright_fraction <= 1)) return "upright_fraction must be in [0, 1]";
  if (!(physics_mesh_cell > 0.0005 && physics_mesh_cell < 0.02)) return "physics_mesh_cell must be in (0.5, 20) mm";
  if (const std::string e = physics.Check(); !e.empty()) return "physics: " + e;
  return "";
}

struct ObjectCell::Impl {
  ObjectCellOptions options;
  int seed = 0;
  int table = -1;
  CameraModel camera;
  Arm arm;
  Pose hand_from_camera = Pose::Identity();
  ArmView view;
  BopModels models;
  std::map<int, Mesh> meshes_by_id;
  std::map<int, std::vector<Vec3f>> hulls;  // convex hull vertices of each model (the drop; the other objects)
  std::map<int, Mesh> physics_meshes;       // simplified models: the targets' concave shapes on the table
  std::vector<int> targets;
  std::unique_ptr<PhysicsWorld> world;
  std::vector<Mesh> meshes;
  std::vector<Drawn> drawn;
  std::unique_ptr<Renderer> renderer;
  std::vector<int> handles;
  std::string renderer_name;
  std::unique_ptr<Renderer> photo_renderer;  // the printed photos (RenderObjectPhoto), one handle per model
  std::map<int, int> photo_handles;

  explicit Impl(const ObjectCellOptions& o)
      : options(o), camera(CameraPreset(o.camera)), arm(Arm::FromDescription(ArmDescriptionByName(o.arm))) {}

  Observation Render(const ArmView& v, Rng& rng) {
    std::vector<RenderInstance> instances;
    for (const Drawn& d : drawn) {
      if (!world->Contains(d.body)) continue;
      RenderInstance ri;
      ri.mesh = handles[static_cast<std::size_t>(d.mesh)];
      ri.world_from_object = world->PoseOf(d.body);
      ri.instance_id = d.body + 1;
      instances.push_back(ri);
    }
    return RenderObservation(*renderer, instances, camera, v, hand_from_camera, options.noise, rng);
  }
};

ObjectCell::ObjectCell(const ObjectCellOptions& options, int seed) {
  RequireValid(options, "object cell");
  impl_ = std::make_unique<Impl>(options);
  Impl& m = *impl_;
  m.seed = seed;
  m.hand_from_camera.translation() = Vec3d(0, 0.055, 0.0);  // beside the flange, as sim/generator.cpp
  m.models = ReadBopModels(options.models_dir);
  for (double id : options.obj_ids) m.targets.push_back(static_cast<int>(id));
  for (int id : m.targets) m.models.object(id);  // unknown ids fail here, naming the folder
  for (const auto& [id, info] : m.models.objects) {
    m.meshes_by_id[id] = m.models.Load(id);
    m.hulls[id] = ConvexHullVertices(m.meshes_by_id[id].vertices);
    if (std::find(m.targets.begin(), m.targets.end(), id) != m.targets.end())
      m.physics_meshes[id] = SimplifyMesh(m.meshes_by_id[id], options.physics_mesh_cell);
  }
  // The preset view: view_distance from the table's centre, tilted towards the arm's base.
  const double tilt = options.view_tilt_deg * kPi / 180;
  const Vec3d target(kTableCentre.x(), kTableCentre.y(), 0.0);
  const Vec3d eye = target + options.view_distance * Vec3d(-std::sin(tilt), 0, std::cos(tilt));
  m.view = ReachView(m.arm, m.hand_from_camera, LookAt(eye, target, Vec3d(1, 0, 0)), "object cell",
                     "the imaging pose " + std::to_string(options.view_distance) + " m from the table");
}

ObjectCell::~ObjectCell() = default;

void ObjectCell::NewTable(int index) {
  Impl& m = *impl_;
  const ObjectCellOptions& o = m.options;
  Rng rng = Rng::ForItem(static_cast<std::uint64_t>(m.seed), static_cast<std::uint64_t>(index));
  m.table = index;
  m.meshes.clear();
  m.drawn.clear();
  m.renderer = CreateRenderer();
  m.renderer_name = m.renderer->Description();
  m.handles.clear();
  std::vector<PhysicsBody> bodies;
  const auto add_mesh = [&](Mesh mesh) {
    m.meshes.push_back(std::move(mesh));
    m.handles.push_back(m.renderer->AddMesh(m.meshes.back()));
    return static_cast<int>(m.meshes.size()) - 1;
  };
  for (const StaticBox& b : MakeTable(kTableSize, Vec3d(kTableCentre.x(), kTableCentre.y(), 0))) {
    PhysicsBody pb;
    pb.box_size = b.size;
    pb.mass = 0;
    pb.world_from_body = b.world_from_box;
    m.drawn.push_back({static_cast<int>(bodies.size()), add_mesh(MakeColoredBox(b.size, b.color))});
    bodies.push_back(pb);
  }
  // Photos first (they lie under the objects), printed side up.
  for (int k = 0; k < o.photos; ++k) {
    const int id = m.targets[rng.Below(static_cast<std::uint32_t>(m.targets.size()))];
    if (!m.photo_renderer) m.photo_renderer = CreateRenderer();
    if (!m.photo_handles.count(id)) m.photo_handles[id] = m.photo_renderer->AddMesh(m.meshes_by_id.at(id));
    const int handle = m.photo_handles.at(id);
    double mpp = 0;
    Pose card_from_object = Pose::Identity();
    const ImageU8 photo =
        RenderObjectPhoto(*m.photo_renderer, handle, m.models.object(id).diameter, kPhotoThickness, rng, &mpp, &card_from_object);
    const double w = photo.width * mpp, h = photo.height * mpp;
    PhysicsBody pb;
    pb.box_size = Vec3d(w, h, kPhotoThickness);
    pb.mass = 0.005;
    pb.upright = true;
    Drawn d{static_cast<int>(bodies.size()), add_mesh(MakePhotoCard(photo, w, h, kPhotoThickness)), id, false, true};
    d.card_from_object = card_from_object;
    m.drawn.push_back(d);
    bodies.push_back(pb);
  }
  // The targets' instances and the other models, in a random order.
  std::vector<std::pair<int, bool>> objects;  // (obj_id, target)
  for (int id : m.targets)
    for (int i = 0; i < o.instances; ++i) objects.emplace_back(id, true);
  std::vector<int> others;
  for (const auto& [id, info] : m.models.objects)
    if (std::find(m.targets.begin(), m.targets.end(), id) == m.targets.end()) others.push_back(id);
  for (int i = 0; i < o.others && !others.empty(); ++i)
    objects.emplace_back(others[rng.Below(static_cast<std::uint32_t>(others.size()))], false);
  for (std::size_t i = objects.size(); i > 1; --i) std::swap(objects[i - 1], objects[rng.Below(static_cast<std::uint32_t>(i))]);
  for (const auto& [id, target] : objects) {
    const Mesh& mesh = m.meshes_by_id.at(id);
    PhysicsBody pb;
    pb.hull = m.hulls.at(id);
    pb.mass = 0.2;
    pb.friction = o.object_friction;
    pb.upright = rng.Uniform() < o.upright_fraction;
    m.drawn.push_back({static_cast<int>(bodies.size()), add_mesh(mesh), id, target, false});
    bodies.push_back(pb);
  }
  PhysicsOptions po = o.physics;
  po.random_orientation = true;
  po.drop_clearance = std::min(po.drop_clearance, 0.05);
  DropRegion region;
  region.center = Vec3d(kTableCentre.x(), kTableCentre.y(), 0.0);
  region.half_extent = Vec2d(0.16, 0.14);
  const SettleResult settled = DropPile(bodies, region, po, rng);
  m.world = std::make_unique<PhysicsWorld>(o.physics);
  std::vector<Drawn> kept;
  for (Drawn d : m.drawn) {
    const std::size_t k = static_cast<std::size_t>(d.body);
    if (settled.lost[k]) continue;
    // The targets with their real (simplified) concave shape, so that the fingers close on the
    // surface the planner reads; everything else keeps its convex hull (docs/trials.md).
    d.body = d.target ? m.world->AddMesh(m.physics_meshes.at(d.obj_id), bodies[k].mass, bodies[k].friction, settled.world_from_body[k])
                      : m.world->Add(bodies[k], settled.world_from_body[k]);
    kept.push_back(d);
  }
  m.drawn = std::move(kept);
  m.world->Settle(o.settle_time);
}

int ObjectCell::table() const { return impl_->table; }

Observation ObjectCell::Capture(Rng& rng) {
  Require(impl_->world != nullptr, "ObjectCell::Capture: no table (call NewTable first)");
  return impl_->Render(impl_->view, rng);
}

std::optional<Observation> ObjectCell::Look(const Pose& base_from_camera, Rng& rng) {
  Impl& m = *impl_;
  Require(m.world != nullptr, "ObjectCell::Look: no table (call NewTable first)");
  Require(base_from_camera.matrix().allFinite(), "ObjectCell::Look: the camera pose is not finite");
  const auto q = m.arm.Inverse(base_from_camera * m.hand_from_camera.inverse(), rng, IkOptions{}, &m.view.joints);
  if (!q) return std::nullopt;
  ArmView v;
  v.joints = *q;
  v.base_from_hand = m.arm.Forward(*q);
  v.base_from_camera = v.base_from_hand * m.hand_from_camera;
  return m.Render(v, rng);
}

std::vector<ObjectTruth> ObjectCell::Objects() const {
  const Impl& m = *impl_;
  std::vector<ObjectTruth> out;
  if (!m.world) return out;
  for (const Drawn& d : m.drawn) {
    if (d.obj_id == 0 || d.photo || !m.world->Contains(d.body)) continue;
    const Pose p = m.world->PoseOf(d.body);
    const Vec3d t = p.translation();
    if (std::abs(t.x() - kTableCentre.x()) > 0.5 * kTableSize.x() || std::abs(t.y() - kTableCentre.y()) > 0.5 * kTableSize.y() ||
        t.z() < -0.01)
      continue;  // fell off the table
    out.push_back({d.body, d.obj_id, d.target, false, p});
  }
  return out;
}

std::vector<ObjectTruth> ObjectCell::Photos() const {
  const Impl& m = *impl_;
  std::vector<ObjectTruth> out;
  if (!m.world) return out;
  for (const Drawn& d : m.drawn)
    if (d.photo && m.world->Contains(d.body))
      out.push_back({d.body, d.obj_id, false, true, m.world->PoseOf(d.body) * d.card_from_object, m.world->PoseOf(d.body)});
  return out;
}

void ObjectCell::TakeAway(int body) { impl_->world->Remove(body); }
SettleSummary ObjectCell::Settle() { return impl_->world->Settle(impl_->options.settle_time); }
PhysicsWorld& ObjectCell::world() { return *impl_->world; }
const Arm& ObjectCell::arm() const { return impl_->arm; }
const BopModels& ObjectCell::models() const { return impl_->models; }
const Mesh& ObjectCell::mesh(int obj_id) const {
  const auto it = impl_->meshes_by_id.find(obj_id);
  Require(it != impl_->meshes_by_id.end(), "ObjectCell: no model ", obj_id);
  return it->second;
}
const ArmView& ObjectCell::view() const { return impl_->view; }
std::vector<double> ObjectCell::ObstacleBoxes() const { return AxisAlignedBoxes(MakeTable(kTableSize, Vec3d(kTableCentre.x(), kTableCentre.y(), 0))); }
std::vector<double> ObjectCell::TableRegion() const {
  return {kTableCentre.x() - 0.5 * kTableSize.x(), kTableCentre.y() - 0.5 * kTableSize.y(), -0.01,
          kTableCentre.x() + 0.5 * kTableSize.x(), kTableCentre.y() + 0.5 * kTableSize.y(), 0.4};
}
Pose ObjectCell::hand_from_camera() const { return impl_->hand_from_camera; }
std::string ObjectCell::renderer() const { return impl_->renderer_name; }

}  // namespace pickpose
