// `pickpose info PATH`: what a mesh, cloud, image or BOP dataset folder holds.
#ifdef PICKPOSE_HAS_IO

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>
#include <string>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"

namespace pickpose::app {
namespace {

namespace fs = std::filesystem;

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

std::string Num(double v, int precision = 4) {
  std::ostringstream o;
  o << std::setprecision(precision) << v;
  return o.str();
}

std::string Vec(const Vec3f& v, int precision = 4) {
  return "(" + Num(v.x(), precision) + ", " + Num(v.y(), precision) + ", " + Num(v.z(), precision) + ")";
}

// Object and scene files in this project are metres or millimetres: a largest extent under 5
// reads as metres (a 3 m pallet scene at most), over 20 as millimetres.
std::string UnitsGuess(float span) {
  if (!(span > 0)) return "unknown (no extent)";
  if (span < 5) return "bounds span " + Num(span) + " -> metres";
  if (span > 20) return "bounds span " + Num(span) + " -> probably millimetres (" + Num(span / 1000) + " m)";
  return "bounds span " + Num(span) + " -> unclear (metres or millimetres)";
}

void PrintBounds(std::ostream& out, const std::vector<Vec3f>& points) {
  const Bounds b = ComputeBounds(points);
  if (!b.Valid()) {
    out << "  bounds:     none (no finite point)\n";
    return;
  }
  const Vec3f size = b.max - b.min;
  out << "  bounds:     min " << Vec(b.min) << "  max " << Vec(b.max) << "\n"
      << "  size:       " << Vec(size) << "\n"
      << "  units:      " << UnitsGuess(size.maxCoeff()) << "\n";
}

void PrintNormals(std::ostream& out, const std::vector<Vec3f>& normals) {
  std::size_t finite = 0;
  for (const auto& n : normals) finite += n.allFinite();
  out << "  normals:    " << (normals.empty() ? "no" : "yes (" + std::to_string(finite) + " valid, normalised on read)")
      << "\n";
}

void InfoMesh(const std::string& path, std::ostream& out) {
  const std::string ext = Lower(fs::path(path).extension().string());
  Mesh mesh;
  if (ext == ".ply") {
    const FileSummary s = SummarizePly(path);
    out << path << "\n  format:     " << s.format << "\n  properties:";
    for (const auto& f : s.fields) out << " " << f;
    out << "\n";
  } else {
    out << path << "\n  format:     obj\n";
  }
  mesh = ReadMesh(path);
  out << "  vertices:   " << mesh.vertices.size() << "\n  triangles:  " << mesh.faces.size() << "\n";
  PrintNormals(out, mesh.normals);
  out << "  colours:    " << (mesh.HasColors() ? "yes" : "no") << "\n"
      << "  uvs:        " << (mesh.uvs.size() == mesh.vertices.size() && !mesh.uvs.empty() ? "yes" : "no") << "\n"
      << "  texture:    "
      << (mesh.texture.Empty() ? std::string("no")
                               : std::to_string(mesh.texture.width) + "x" + std::to_string(mesh.texture.height))
      << "\n";
  PrintBounds(out, mesh.vertices);
}

void InfoPcd(const std::string& path, std::ostream& out) {
  const FileSummary s = SummarizePcd(path);
  out << path << "\n  format:     " << s.format << "\n  fields:    ";
  for (const auto& f : s.fields) out << " " << f;
  out << "\n";
  const PointCloud cloud = ReadPcd(path);
  std::size_t finite = 0;
  for (const auto& p : cloud.points) finite += p.allFinite();
  out << "  points:     " << cloud.size() << " (" << finite << " finite, " << cloud.size() - finite << " NaN)\n"
      << "  layout:     "
      << (cloud.Organized() ? "organised " + std::to_string(cloud.width) + "x" + std::to_string(cloud.height)
                            : "unorganised")
      << "\n";
  PrintNormals(out, cloud.normals);
  out << "  colours:    " << (cloud.HasColors() ? "yes" : "no") << "\n";
  PrintBounds(out, cloud.points);
}

void InfoImage(const std::string& path, std::ostream& out) {
  const ImageInfo info = ReadImageInfo(path);
  out << path << "\n  format:     " << info.format << (info.palette ? " (palette)" : "") << "\n"
      << "  size:       " << info.width << "x" << info.height << "\n"
      << "  channels:   " << info.channels << "\n"
      << "  bit depth:  " << info.bit_depth << "\n";
  if (info.channels == 1 && info.bit_depth == 16) {
    const ImageU16 raw = ReadImageU16(path);
    std::uint16_t lo = 65535, hi = 0;
    std::size_t valid = 0;
    for (std::uint16_t v : raw.data) {
      if (v == 0) continue;
      ++valid;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    out << "  valid:      " << valid << " of " << raw.data.size() << " pixels (" << Num(100.0 * valid / raw.data.size(), 3)
        << " %)\n";
    if (valid > 0) {
      out << "  raw range:  " << lo << " .. " << hi << "  (as depth in mm with depth_scale 1: " << Num(lo / 1000.0)
          << " .. " << Num(hi / 1000.0) << " m)\n";
    }
  } else {
    const ImageU8 im = ReadImageU8(path, true);
    std::vector<double> mean(im.channels, 0.0);
    std::map<int, std::size_t> values;
    for (std::size_t i = 0; i < im.data.size(); ++i) {
      mean[i % im.channels] += im.data[i];
      if (im.channels == 1 && values.size() <= 16) values[im.data[i]]++;
    }
    out << "  mean:      ";
    for (double m : mean) out << " " << Num(m / (static_cast<double>(im.data.size()) / im.channels));
    out << "\n";
    if (im.channels == 1 && values.size() <= 16) {
      out << "  values:     " << values.size() << " distinct (";
      bool first = true;
      for (const auto& [v, n] : values) {
        out << (first ? "" : ", ") << v << ": " << n;
        first = false;
      }
      out << ")" << (values.size() == 2 ? " -> looks like a mask" : "") << "\n";
    }
  }
}

void InfoDataset(const std::string& dir, const std::string& split, std::ostream& out) {
  Require(fs::exists(fs::path(dir) / "models" / "models_info.json"), dir,
          ": a folder, but not a BOP dataset (no models/models_info.json)");
  const BopDataset ds = BopDataset::Open(dir, split);
  out << dir << "\n  format:     BOP dataset\n";
  if (ds.camera()) {
    const Intrinsics& k = *ds.camera();
    out << "  camera:     " << k.width << "x" << k.height << ", fx " << k.fx << ", fy " << k.fy << ", cx " << k.cx
        << ", cy " << k.cy << "\n";
  } else {
    out << "  camera:     no camera.json\n";
  }
  const bool eval = fs::is_directory(fs::path(dir) / "models_eval");
  out << "  models:     " << ds.objects().size() << " objects" << (eval ? " (models_eval/ present)" : "") << "\n";
  for (const auto& [id, o] : ds.objects()) {
    const Vec3f size = o.bounds.Valid() ? Vec3f(o.bounds.max - o.bounds.min) : Vec3f::Zero();
    const bool mesh = fs::exists(ds.ModelPath(id));
    out << "    obj " << std::setw(3) << id << ": diameter " << std::setw(7) << Num(o.diameter * 1000, 5) << " mm, size "
        << Vec(size * 1000, 4) << " mm";
    if (!o.symmetries_discrete.empty()) out << ", " << o.symmetries_discrete.size() << " discrete symmetries";
    if (!o.symmetries_continuous.empty()) out << ", " << o.symmetries_continuous.size() << " continuous symmetries";
    if (!mesh) out << ", MESH MISSING";
    out << "\n";
  }
  // Splits: folders that hold numbered scene folders.
  std::vector<std::string> splits;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (!e.is_directory()) continue;
    for (const auto& s : fs::directory_iterator(e.path())) {
      if (s.is_directory() && fs::exists(s.path() / "scene_camera.json")) {
        splits.push_back(e.path().filename().string());
        break;
      }
    }
  }
  std::sort(splits.begin(), splits.end());
  out << "  splits:    ";
  for (const auto& s : splits) out << " " << s;
  out << (splits.empty() ? " none" : "") << "\n";
  if (!fs::is_directory(fs::path(dir) / split)) {
    out << "  split " << split << ": absent\n";
    return;
  }
  std::map<int, int> scenes;
  std::size_t gt = 0, photos = 0, rgb = 0, depth = 0, info = 0, w2c = 0, jpg = 0;
  std::map<std::string, std::size_t> masks;
  for (const BopImage& im : ds.images()) {
    scenes[im.scene_id]++;
    gt += im.gt.size();
    photos += im.photos.size();
    rgb += !im.rgb_path.empty();
    jpg += im.rgb_path.size() > 4 && Lower(im.rgb_path.substr(im.rgb_path.size() - 4)) == ".jpg";
    depth += !im.depth_path.empty();
    info += !im.gt_info.empty();
    w2c += im.camera_from_world.has_value();
    for (int g = 0; g < static_cast<int>(im.gt.size()); ++g) {
      masks["mask"] += !im.MaskPath(g, false).empty();
      masks["mask_visib"] += !im.MaskPath(g, true).empty();
    }
  }
  const std::size_t n = ds.images().size();
  out << "  split " << split << ": " << scenes.size() << " scenes, " << n << " images, " << gt
      << " ground-truth instances, " << photos << " printed photos\n"
      << "    rgb/        " << rgb << " of " << n << (jpg ? " (" + std::to_string(jpg) + " jpg)" : "") << "\n"
      << "    depth/      " << depth << " of " << n << "\n"
      << "    mask/       " << masks["mask"] << " of " << gt << " instances\n"
      << "    mask_visib/ " << masks["mask_visib"] << " of " << gt << " instances\n"
      << "    scene_gt_info.json for " << info << " of " << n << " images; cam_R_w2c for " << w2c << "\n";
  for (const auto& [scene, count] : scenes) {
    out << "    scene " << std::setw(6) << std::setfill('0') << scene << std::setfill(' ') << ": " << count << " images\n";
  }
}

struct InfoArgs {
  std::string path;
  std::string split = "test";
};

void Info(const InfoArgs& args, std::ostream& out) {
  const std::string& path = args.path;
  Require(fs::exists(path), path, ": no such file or folder");
  if (fs::is_directory(path)) return InfoDataset(path, args.split, out);
  const std::string ext = Lower(fs::path(path).extension().string());
  if (ext == ".ply" || ext == ".obj") return InfoMesh(path, out);
  if (ext == ".pcd") return InfoPcd(path, out);
  if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") return InfoImage(path, out);
  Fail(path, ": unknown file type '", ext, "' (.ply, .obj, .pcd, .png, .jpg or a BOP dataset folder expected)");
}

const RegisterCommand kInfo({
    "info",
    "show what a PLY/OBJ/PCD/PNG/JPG file or a BOP dataset folder holds",
    [](CLI::App& sub) {
      auto args = std::make_shared<InfoArgs>();
      sub.footer(
          "Examples:\n"
          "  pickpose info ../shared/data/lmo/models/obj_000001.ply   counts, fields, bounds, units guess\n"
          "  pickpose info ../shared/data/pcl/milk.pcd                 format, organised size, NaN count\n"
          "  pickpose info ../shared/data/palletizer/small_box/raw_depth.png   bit depth, depth range\n"
          "  pickpose info ../shared/data/lmo --split test             objects, scenes, optional folders");
      sub.add_option("path", args->path, "file or BOP dataset folder")->required();
      sub.add_option("--split", args->split, "dataset split to summarise")->capture_default_str();
      sub.callback([args]() { Info(*args, std::cout); });
    },
    10,
});

}  // namespace
}  // namespace pickpose::app

#endif  // PICKPOSE_HAS_IO
