#include "pickpose/sim/packaging.h"

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/core/transform.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/sim/clutter.h"
#include "pickpose/sim/content.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

BopObjectInfo InfoOf(int id, const Mesh& mesh) {
  BopObjectInfo info;
  info.obj_id = id;
  info.bounds = ComputeBounds(mesh.vertices);
  // The diameter of a convex shape is the largest vertex distance (exact for these meshes).
  double d2 = 0;
  for (const Vec3f& a : mesh.vertices)
    for (const Vec3f& b : mesh.vertices) d2 = std::max(d2, static_cast<double>((a - b).squaredNorm()));
  info.diameter = std::sqrt(d2);
  return info;
}

PackagingObject Box(int id, const std::string& name, const Vec3d& size, Rng& rng) {
  PackagingObject o;
  o.name = name;
  o.mesh = MakeUvBox(size);
  o.mesh.texture = ProceduralPattern(Pattern::kPrint, 256, 256, rng);
  o.info = InfoOf(id, o.mesh);
  o.info.symmetries_discrete = BoxSymmetries();
  return o;
}

PackagingObject Can(int id, double radius, double height, Rng& rng) {
  PackagingObject o;
  o.name = "can";
  const double r = radius, h = height;
  // Bottom disc, side, top disc (outward normals; the side's seam closes at 2 pi).
  o.mesh = MakeRevolution({{{0, -h / 2}, {r, -h / 2}}, {{r, -h / 2}, {r, h / 2}}, {{r, h / 2}, {0, h / 2}}}, 48);
  o.mesh.texture = ProceduralPattern(Pattern::kStripes, 256, 256, rng);
  o.info = InfoOf(id, o.mesh);
  o.info.symmetries_continuous.push_back({Vec3d::UnitZ(), Vec3d::Zero()});
  return o;
}

}  // namespace

std::vector<PackagingObject> MakePackagingObjects(std::uint64_t seed) {
  Rng rng(seed, 0x9AC6);
  std::vector<PackagingObject> set;
  set.push_back(Box(1, "carton", Vec3d(0.055, 0.040, 0.105), rng));
  set.push_back(Can(2, 0.033, 0.115, rng));
  set.push_back(Box(3, "flat box", Vec3d(0.070, 0.050, 0.045), rng));
  return set;
}

void WritePackagingModels(const std::string& models_dir, std::uint64_t seed) {
  std::error_code ec;
  std::filesystem::create_directories(models_dir, ec);
  Require(!ec, models_dir, ": cannot create the models folder (", ec.message(), ")");
  std::vector<BopObjectInfo> infos;
  for (const PackagingObject& o : MakePackagingObjects(seed)) {
    char name[32];
    std::snprintf(name, sizeof name, "obj_%06d.ply", o.info.obj_id);
    WritePly((std::filesystem::path(models_dir) / name).string(), o.mesh, true, 1000);  // BOP: millimetres
    infos.push_back(o.info);
  }
  WriteModelsInfo((std::filesystem::path(models_dir) / "models_info.json").string(), infos);
}

}  // namespace pickpose
