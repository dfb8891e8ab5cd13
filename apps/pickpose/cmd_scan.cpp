// pickpose model scan: a textured model for LPPPF from one real RGB-D capture (lpppf/capture_scan.h).
//   pickpose model scan --mesh MESH [--scale 0.001] --rgb PNG --depth PNG --camera JSON
//                       --corners u0,v0,u1,v1,u2,v2,u3,v3 --out MODEL.ply [--texture-size 1024]
// The corners are the image pixels of one instance's top face, in order around it; the
// command prints the taught pose and how much of the model the capture painted, and writes the
// textured mesh (in the input's units, its texture beside it) for `detect --method lpppf`.
#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/core/transform.h"

#if defined(PICKPOSE_HAS_LPPPF)
#include "pickpose/geometry/cloud.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/lpppf/capture_scan.h"
#endif

namespace pickpose::app {
namespace {

struct ScanArgs {
  std::string mesh, rgb, depth, camera, corners, out;
  double scale = 1.0;
  int texture_size = 1024;
};

#if defined(PICKPOSE_HAS_LPPPF)
std::array<Vec2d, 4> ParseCorners(const std::string& text) {
  std::vector<double> v;
  std::stringstream ss(text);
  for (std::string cell; std::getline(ss, cell, ',');) {
    char* end = nullptr;
    const double x = std::strtod(cell.c_str(), &end);
    Require(end != cell.c_str() && *end == '\0' && std::isfinite(x), "--corners: '", cell, "' is not a number");
    v.push_back(x);
  }
  Require(v.size() == 8, "--corners: ", v.size(), " numbers given; 8 expected (u,v of four corners in order around the face)");
  std::array<Vec2d, 4> c;
  for (int i = 0; i < 4; ++i) c[i] = Vec2d(v[2 * i], v[2 * i + 1]);
  return c;
}

void RunScan(const ScanArgs& a) {
  const BopCamera cam = ReadBopCamera(a.camera, std::nullopt);
  Intrinsics k = cam.intrinsics;
  const ImageU16 raw = ReadImageU16(a.depth);
  if (k.width <= 0 || k.height <= 0) k.width = raw.width, k.height = raw.height;
  const std::string why = k.Check();
  Require(why.empty(), a.camera, ": ", why);
  const RgbdFrame frame = ReadRgbdFrame(a.rgb, a.depth, k, cam.depth_scale);
  const Mesh mesh = ReadMesh(a.mesh, a.scale);
  const TaughtPose taught = PoseFromTopFaceCorners(mesh, frame, ParseCorners(a.corners));
  const Pose& camera_from_object = taught.camera_from_object;
  CaptureTextureOptions t;
  t.texture_size = a.texture_size;
  const CaptureTexture scan = TextureFromCapture(mesh, camera_from_object, frame, t);
  WritePly(a.out, scan.mesh, true, 1.0 / a.scale);
  nlohmann::json j = {{"out", a.out},
                      {"camera_from_object", RowMajor(camera_from_object)},
                      {"face_measured_mm", {taught.measured_size[0] * 1000, taught.measured_size[1] * 1000}},
                      {"face_model_mm", {taught.model_size[0] * 1000, taught.model_size[1] * 1000}},
                      {"plane_rms_mm", taught.plane_rms * 1000},
                      {"plane_points", taught.plane_points},
                      {"texels_on_mesh", scan.texels_on_mesh},
                      {"texels_seen", scan.texels_seen}};
  std::cout << j.dump(2) << std::endl;
}
#endif

const RegisterCommand kModelScan{{
    "model",
    "textured models: `model scan --mesh MESH --rgb --depth --camera --corners --out FILE` (for lpppf)",
    [](CLI::App& sub) {
      CLI::App* scan = sub.add_subcommand(
          "scan", "texture a mesh from one RGB-D capture, taught by its top face's four image corners (for lpppf)");
      auto args = std::make_shared<ScanArgs>();
      scan->add_option("--mesh", args->mesh, "the object's mesh with texture coordinates (PLY/OBJ)")->required();
      scan->add_option("--scale", args->scale, "multiplies coordinates: 0.001 for files in mm")->capture_default_str();
      scan->add_option("--rgb", args->rgb, "colour image of the capture")->required();
      scan->add_option("--depth", args->depth, "16-bit depth PNG of the capture")->required();
      scan->add_option("--camera", args->camera, "camera JSON (fx fy cx cy width height [depth_scale])")->required();
      scan->add_option("--corners", args->corners, "u0,v0,u1,v1,u2,v2,u3,v3: the top face's corners in pixels, in order around it")->required();
      scan->add_option("--texture-size", args->texture_size, "texels per side of the painted texture")->capture_default_str();
      scan->add_option("--out", args->out, "textured mesh to write (PLY, the input's units; texture beside it)")->required();
#if defined(PICKPOSE_HAS_LPPPF)
      scan->callback([args] { RunScan(*args); });
#else
      scan->callback([] { Fail("model scan: this build has no lpppf module (libtorch)"); });
#endif
    },
    30}};

}  // namespace
}  // namespace pickpose::app
