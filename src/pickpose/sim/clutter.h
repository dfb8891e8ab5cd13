// pickpose/sim/clutter.h: cluttered scenes like real cells and Occlusion LINEMOD (LM-O) frames
// (`pickpose sim objects --clutter N`, docs/simulator.md "Clutter mode").
//
// Real frames differ from the plain object scenes in what surrounds the targets: many unknown
// objects touching, stacking on and occluding them; a cluttered background at other depths
// (walls, shelves, boxes, a monitor, cables); textured table tops; the structured-light
// artefacts of dark, shiny and edge surfaces; and a camera about a metre away looking obliquely,
// as in LM-O's hand-held Kinect captures (Brachmann et al. 2014). This header makes the content;
// generator.cpp drops it with the targets (physics.h) and renders it.
// Units: metres and radians; world z up, the table top at z = 0.
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"
#include "pickpose/sim/content.h"

namespace pickpose {

struct ClutterOptions {
  int objects = 0;                 // unknown objects per scene; 0 = clutter mode off (plain scenes)
  std::string distractors_dir;     // extra unknown objects: every .ply / .obj of the folder (mm)
  std::string backgrounds_dir;     // optional images: random crops on posters, boxes, table tops
  double mesh_fraction = 0.3;      // 1: share of unknown objects drawn from distractors_dir when given
  double min_size = 0.03;          // m: smallest largest-extent of a procedural object
  double max_size = 0.25;          // m: largest largest-extent (log-uniform in between)
  double drop_half_extent = 0.05;  // m: half side of the square where targets and clutter drop
  double min_distance = 0.8;       // m: camera to the targets (LM-O: about 0.8-1.3 m)
  double max_distance = 1.3;       // m
  double min_tilt_deg = 30.0;      // deg: optical axis from straight down
  double max_tilt_deg = 60.0;      // deg
  double azimuth_range_deg = 50.0; // deg: views within +- this of the scene's front (walls behind)
  double roll_deg = 10.0;          // deg: +- roll about the optical axis (hand-held camera)
  bool background = true;          // walls, shelves, boxes, monitor, cables around the table
  // Sensor effects switched on in clutter mode (DepthNoiseOptions of the same names).
  double far_edge_dropout = 0.7;   // probability of losing a far-side edge band pixel
  double far_edge_width_px = 3.0;  // px: widest far-side band
  double dark_dropout = 0.9;       // probability of no depth on black surfaces
  double dark_albedo = 0.12;       // albedo above which dark dropout vanishes
  double specular_dropout = 0.6;   // probability of no depth at specularity 1
  template <class V> void Visit(V& v) {
    v("objects", objects, "-", "unknown clutter objects per scene (0 = off)");
    v("distractors_dir", distractors_dir, "-", "folder of extra unknown meshes (.ply/.obj, mm)");
    v("backgrounds_dir", backgrounds_dir, "-", "folder of images for printed patterns (optional)");
    v("mesh_fraction", mesh_fraction, "1", "share of unknown objects from distractors_dir");
    v("min_size", min_size, "m", "smallest procedural object extent");
    v("max_size", max_size, "m", "largest procedural object extent");
    v("drop_half_extent", drop_half_extent, "m", "half side of the shared drop region");
    v("min_distance", min_distance, "m", "nearest camera to targets distance");
    v("max_distance", max_distance, "m", "farthest camera to targets distance");
    v("min_tilt_deg", min_tilt_deg, "deg", "smallest tilt of the optical axis from straight down");
    v("max_tilt_deg", max_tilt_deg, "deg", "largest tilt of the optical axis from straight down");
    v("azimuth_range_deg", azimuth_range_deg, "deg", "views within +- this of the scene's front");
    v("roll_deg", roll_deg, "deg", "+- camera roll about the optical axis");
    v("background", background, "-", "walls, shelves, boxes, monitor and cables around the table");
    v("far_edge_dropout", far_edge_dropout, "1", "sensor: far-side edge band dropout probability");
    v("far_edge_width_px", far_edge_width_px, "px", "sensor: widest far-side band");
    v("dark_dropout", dark_dropout, "1", "sensor: dropout probability on black surfaces");
    v("dark_albedo", dark_albedo, "1", "sensor: albedo above which dark dropout vanishes");
    v("specular_dropout", specular_dropout, "1", "sensor: dropout probability at specularity 1");
  }
  std::string Check() const;
};

// Procedural printed patterns (table tops, walls, boxes, object prints), deterministic from the Rng.
enum class Pattern { kWood, kChecker, kNoise, kStripes, kPrint };
ImageU8 ProceduralPattern(Pattern pattern, int width, int height, Rng& rng);
// A random pattern, or (when `pictures` is not empty, half of the time) a random crop of one of
// them resampled to width x height.
ImageU8 RandomSurface(const std::vector<ImageU8>& pictures, int width, int height, Rng& rng);

// A surface of revolution about z: each strip is a polyline of (r, z) points with smooth normals
// inside the strip (strips meet at sharp edges). Traversed so that the outward side lies to the
// right ((dz, -dr) is the outward normal: bottom centre -> rim -> top for a cylinder). uvs: u
// around (0..1), v along the profile (0..1). No colours, no texture.
Mesh MakeRevolution(const std::vector<std::vector<Vec2d>>& strips, int segments);
// A box with uvs 0..1 on every face (for a texture over each face). Centred on its origin.
Mesh MakeUvBox(const Vec3d& size);
// A tube of `radius` along a polyline (cables), closed by no caps; uvs along and around.
Mesh MakeTube(const std::vector<Vec3d>& path, double radius, int sides = 8);
// Appends `part` moved by `to_mesh_from_part` (normals rotated) to `mesh`; both with or without uvs.
void AppendMesh(Mesh& mesh, const Mesh& part, const Pose& to_mesh_from_part);

// An unknown object: a box, cylinder, ellipsoid, torus, cup, bowl, L-shape or bottle of random
// size (largest extent min_size * (max_size / min_size)^sqrt(u), u uniform: median 13 cm for
// 3-25 cm) with a random colour (sometimes
// dark) or a printed pattern, centred near its origin. `specularity` (0..1) says how shiny it is
// (for the sensor's specular dropout).
struct ClutterObject {
  std::string kind;         // "box", "cylinder", ...
  Mesh mesh;                // metres, colours or texture
  double specularity = 0;
};
ClutterObject MakeClutterObject(const ClutterOptions& options, const std::vector<ImageU8>& pictures, Rng& rng);
// The user mesh `source` (metres) recoloured with a random colour when it has neither colours
// nor texture.
ClutterObject MakeMeshClutterObject(const Mesh& source, Rng& rng);

// Static surroundings. Meshes with a nonzero collision box take part in the physics (static
// bodies): only the table top and the floor, since DropPile drops each body above the top of
// every body present (a shelf would raise the drop height to a metre); the rest stands at least
// 0.3 m from the targets and is drawn only.
struct StaticMesh {
  Mesh mesh;
  Pose world_from_mesh = Pose::Identity();
  Vec3d collision_box = Vec3d::Zero();  // m: box centred on the mesh origin; zero = drawn only
  double specularity = 0;
};
// A textured table top (top surface at z = 0) around `centre`, reaching back to a wall; behind it
// (opposite `front_azimuth`, the direction from the targets towards the cameras) a wall 0.3-1.3 m
// from the centre with posters, optionally a side wall, a shelf with boxes, a monitor-like slab,
// boxes on the table and the floor, and cables lying on the table; all at least 0.3 m from
// `centre` (outside the drop region). Only the table top and the floor when background is false.
std::vector<StaticMesh> MakeClutterSurroundings(const Vec2d& centre, double front_azimuth, const ClutterOptions& options,
                                                const std::vector<ImageU8>& pictures, Rng& rng);

// Camera poses (base_from_camera, OpenCV axes) looking at `target` from min_distance to
// max_distance, tilted min_tilt_deg to max_tilt_deg from straight down, at azimuths within
// +-azimuth_range_deg of front_azimuth, image up towards world up, rolled by +-roll_deg, aimed
// within 3 cm of the target. A free (hand-held or tripod) camera as in LM-O, not the arm's.
std::vector<Pose> ClutterCameraPoses(const Vec3d& target, double front_azimuth, int views, const ClutterOptions& options,
                                     Rng& rng);

// Every .ply / .obj of `dir` (sorted by name) read in millimetres as metres; throws Error when
// the folder is missing, holds none, or a mesh has no faces.
std::vector<Mesh> LoadDistractorMeshes(const std::string& dir);
// Every .png / .jpg / .jpeg of `dir` (sorted) of at least 32 x 32 px, as RGB; throws Error when
// the folder is missing or holds none.
std::vector<ImageU8> LoadBackgroundImages(const std::string& dir);

}  // namespace pickpose
