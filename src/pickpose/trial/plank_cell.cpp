#include "pickpose/trial/plank_cell.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/render/renderer.h"
#include "pickpose/render/sensor.h"
#include "pickpose/sim/textures.h"
#include "pickpose/trial/capture.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;
// The bin of `sim planks`: inner 0.90 x 0.70 m, walls 0.25 m, floor centred at (0.65, 0, -base_height).
const Vec2d kBinCentre(0.65, 0.0);
const Vec2d kBinInner(0.90, 0.70);

// The bin's boxes (ground, floor, four walls), as `sim planks` builds them, the floor at z = floor_z.
std::vector<StaticBox> CellBoxes(double floor_z) {
  BinOptions bin;
  bin.inner_length = kBinInner.x();
  bin.inner_width = kBinInner.y();
  return MakeBin(bin, Vec3d(kBinCentre.x(), kBinCentre.y(), floor_z));
}

struct Drawn {
  int body = -1;   // physics body
  int mesh = -1;   // index into meshes
  bool plank = false;
  Vec3d size = Vec3d::Zero();
};

}  // namespace

std::string PlankCellOptions::Check() const {
  if (planks < 1 || planks > 60) return "planks must be in [1, 60]";
  if (camera != "xtion" && camera != "kg3") return "camera must be xtion or kg3";
  if (!(view_height > 0.3 && view_height < 2.0)) return "view_height must be in (0.3, 2) m";
  if (!(base_height >= 0 && base_height <= 1.0)) return "base_height must be in [0, 1] m";
  if (!(settle_time > 0 && settle_time <= 60)) return "settle_time must be in (0, 60] s";
  if (const std::string e = plank.Check(); !e.empty()) return "plank: " + e;
  if (const std::string e = wood.Check(); !e.empty()) return "wood: " + e;
  if (const std::string e = physics.Check(); !e.empty()) return "physics: " + e;
  return "";
}

struct PlankCell::Impl {
  PlankCellOptions options;
  int seed = 0;
  int pile = -1;
  CameraModel camera;
  Arm arm;
  Pose hand_from_camera = Pose::Identity();
  ArmView view;
  WoodPhotoLibrary photos, model_photos;
  Mesh model;
  std::vector<Pose> symmetries = BoxSymmetries();
  // The pile: physics, meshes, renderer.
  std::unique_ptr<PhysicsWorld> world;
  std::vector<Mesh> meshes;
  std::vector<Drawn> drawn;
  std::unique_ptr<Renderer> renderer;
  std::vector<int> handles;
  std::string renderer_name;

  explicit Impl(const PlankCellOptions& o) : options(o), camera(CameraPreset(o.camera)), arm(Arm::FromDescription(ArmDescriptionByName(o.arm))) {}
};

PlankCell::PlankCell(const PlankCellOptions& options, int seed) {
  RequireValid(options, "plank cell");
  impl_ = std::make_unique<Impl>(options);
  Impl& m = *impl_;
  m.seed = seed;
  // The camera beside the flange, as in the simulator's datasets (sim/generator.cpp).
  m.hand_from_camera.translation() = Vec3d(0, 0.055, 0.0);
  if (!options.textures_dir.empty()) m.photos = HoldOutFirstRegion(LoadWoodPhotos(options.textures_dir), &m.model_photos);
  if (!options.model_texture.empty()) m.model_photos = LoadWoodPhoto(options.model_texture);
  // The model: the nominal board, textured with a board the piles never use.
  Rng model_rng(static_cast<std::uint64_t>(seed), 0xB0B0);
  const Vec3d nominal(options.plank.length, options.plank.width, options.plank.thickness);
  Plank model = MakeUntexturedPlank(nominal, options.plank.pixels_per_metre);
  model.mesh.texture = m.model_photos.regions.empty() ? ProceduralWoodTexture(nominal, model.atlas, options.wood, model_rng)
                                                      : PhotoWoodTexture(nominal, model.atlas, m.model_photos, model_rng);
  m.model = std::move(model.mesh);
  // The preset imaging pose: straight above the bin's centre, reached by IK.
  const Vec3d target(kBinCentre.x(), kBinCentre.y(), -options.base_height);
  const Pose base_from_camera = LookAt(target + Vec3d(0, 0, options.view_height), target, Vec3d(1, 0, 0));
  m.view = ReachView(m.arm, m.hand_from_camera, base_from_camera, "plank cell",
                     "the imaging pose " + std::to_string(options.view_height) + " m above the bin");
}

PlankCell::~PlankCell() = default;

void PlankCell::NewPile(int index) {
  Impl& m = *impl_;
  const PlankCellOptions& o = m.options;
  Rng rng = Rng::ForItem(static_cast<std::uint64_t>(m.seed), static_cast<std::uint64_t>(index));
  m.pile = index;
  m.meshes.clear();
  m.drawn.clear();
  std::vector<PhysicsBody> bodies;
  for (const StaticBox& b : CellBoxes(-o.base_height)) {
    PhysicsBody pb;
    pb.box_size = b.size;
    pb.mass = 0;
    pb.world_from_body = b.world_from_box;
    m.drawn.push_back({static_cast<int>(bodies.size()), static_cast<int>(m.meshes.size()), false, b.size});
    m.meshes.push_back(MakeColoredBox(b.size, b.color));
    bodies.push_back(pb);
  }
  WoodOptions wood = o.wood;
  wood.palette = index % 2 == 0 ? "red pine" : "camphor pine";
  for (int i = 0; i < o.planks; ++i) {
    Plank plank = m.photos.regions.empty() ? MakeProceduralPlank(o.plank, wood, rng) : MakePhotoPlank(o.plank, m.photos, rng);
    PhysicsBody pb;
    pb.box_size = plank.size;
    pb.mass = 500 * plank.size.prod();  // pine, about 500 kg/m^3
    m.drawn.push_back({static_cast<int>(bodies.size()), static_cast<int>(m.meshes.size()), true, plank.size});
    m.meshes.push_back(std::move(plank.mesh));
    bodies.push_back(pb);
  }
  // As `sim planks`: yawed by at most +-20 degrees from the bin's long axis, inside the walls.
  PhysicsOptions po = o.physics;
  po.yaw_range_deg = std::min(po.yaw_range_deg, 20.0);
  const double c = std::cos(20 * kPi / 180), sn = std::sin(20 * kPi / 180);
  const double hx = 0.5 * (o.plank.length * c + o.plank.width * sn), hy = 0.5 * (o.plank.length * sn + o.plank.width * c);
  DropRegion region;
  region.center = Vec3d(kBinCentre.x(), kBinCentre.y(), -o.base_height);
  region.half_extent = Vec2d(std::max(0.0, kBinInner.x() / 2 - hx - 0.02), std::max(0.0, kBinInner.y() / 2 - hy - 0.02));
  const SettleResult settled = DropPile(bodies, region, po, rng);
  m.world = std::make_unique<PhysicsWorld>(o.physics);
  std::vector<Drawn> kept;
  for (Drawn d : m.drawn) {
    if (settled.lost[d.body]) continue;
    d.body = m.world->Add(bodies[d.body], settled.world_from_body[d.body]);
    kept.push_back(d);
  }
  m.drawn = std::move(kept);
  m.world->Settle(o.settle_time, -o.base_height);
  m.renderer = CreateRenderer();
  m.renderer_name = m.renderer->Description();
  m.handles.clear();
  for (const Mesh& mesh : m.meshes) m.handles.push_back(m.renderer->AddMesh(mesh));
}

int PlankCell::pile() const { return impl_->pile; }

Observation PlankCell::Capture(Rng& rng) {
  Impl& m = *impl_;
  Require(m.world != nullptr, "PlankCell::Capture: no pile (call NewPile first)");
  std::vector<RenderInstance> instances;
  for (const Drawn& d : m.drawn) {
    if (!m.world->Contains(d.body)) continue;
    RenderInstance ri;
    ri.mesh = m.handles[d.mesh];
    ri.world_from_object = m.world->PoseOf(d.body);
    ri.instance_id = d.body + 1;
    instances.push_back(ri);
  }
  return RenderObservation(*m.renderer, instances, m.camera, m.view, m.hand_from_camera, m.options.noise, rng);
}

std::vector<PlankTruth> PlankCell::Planks() const {
  const Impl& m = *impl_;
  std::vector<PlankTruth> out;
  if (!m.world) return out;
  for (const Drawn& d : m.drawn) {
    if (!d.plank || !m.world->Contains(d.body)) continue;
    const Pose p = m.world->PoseOf(d.body);
    const Vec3d t = p.translation();
    if (std::abs(t.x() - kBinCentre.x()) > 0.5 * kBinInner.x() || std::abs(t.y() - kBinCentre.y()) > 0.5 * kBinInner.y() ||
        t.z() < -m.options.base_height - 0.02)
      continue;  // fell out of the bin
    out.push_back({d.body, p, d.size});
  }
  return out;
}

void PlankCell::TakeAway(int body) { impl_->world->Remove(body); }

SettleSummary PlankCell::Settle() { return impl_->world->Settle(impl_->options.settle_time, -impl_->options.base_height); }

PhysicsWorld& PlankCell::world() { return *impl_->world; }
const Arm& PlankCell::arm() const { return impl_->arm; }
const Mesh& PlankCell::model() const { return impl_->model; }
const std::vector<Pose>& PlankCell::symmetries() const { return impl_->symmetries; }
const ArmView& PlankCell::view() const { return impl_->view; }
std::vector<double> PlankCell::BinRegion() const {
  const double floor = -impl_->options.base_height;
  return {kBinCentre.x() - 0.5 * kBinInner.x(), kBinCentre.y() - 0.5 * kBinInner.y(), floor - 0.01,
          kBinCentre.x() + 0.5 * kBinInner.x(), kBinCentre.y() + 0.5 * kBinInner.y(), floor + 0.5};
}
std::vector<double> PlankCell::ObstacleBoxes() const { return AxisAlignedBoxes(CellBoxes(-impl_->options.base_height)); }
Pose PlankCell::hand_from_camera() const { return impl_->hand_from_camera; }
std::string PlankCell::renderer() const { return impl_->renderer_name; }

}  // namespace pickpose
