// pickpose/sim/content.h: what the simulator puts in a scene (planks, bins, tables, pallets,
// distractors, printed photo cards) as render meshes plus collision shapes.
//
// Planks are cuboids with the long axis along x, width along y, thickness along z, centred on
// their origin. Their meshes have per-face vertices (24 vertices, 12 triangles) so every face has
// its own normal and uvs into one texture per plank ("wood atlas", see PlankUv below).
// BOP mapping (docs/simulator.md): one obj_id per nominal plank size; every instance has its own
// size variation (a few mm) and texture, which the BOP model (nominal size, mean texture) does
// not show; the box's discrete symmetries (rotations by pi about x, y, z) go to models_info.json.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"

namespace pickpose {

struct PlankOptions {
  double length = 0.600;      // m, along x
  double width = 0.100;       // m, along y
  double thickness = 0.020;   // m, along z
  double size_jitter = 0.003; // m: each dimension varies uniformly by +- this per instance
  double pixels_per_metre = 1000;  // texture resolution (1 px/mm)
  template <class V> void Visit(V& v) {
    v("length", length, "m", "nominal plank length (x)");
    v("width", width, "m", "nominal plank width (y)");
    v("thickness", thickness, "m", "nominal plank thickness (z)");
    v("size_jitter", size_jitter, "m", "uniform +- variation of each dimension per instance");
    v("pixels_per_metre", pixels_per_metre, "px/m", "texture resolution");
  }
  std::string Check() const;
};

// Per-instance size: nominal +- size_jitter (uniform) in each dimension.
Vec3d SamplePlankSize(const PlankOptions& options, Rng& rng);

// Texture atlas layout of a box of size (L, W, T) at `pixels_per_metre`: one row of faces after
// the other, each face's u along x (the grain): top (+z, L x W), bottom (-z, L x W), side +y
// (L x T), side -y (L x T), then the two end faces (+x, -x; W x T each) side by side.
// Rows are pixel rectangles in the texture.
struct PlankAtlas {
  int width = 0, height = 0;  // texture pixels
  // Pixel rectangle (x0, y0, w, h) of each face: 0 top, 1 bottom, 2 side +y, 3 side -y, 4 end +x,
  // 5 end -x.
  std::array<std::array<int, 4>, 6> rect{};
};
PlankAtlas MakePlankAtlas(const Vec3d& size, double pixels_per_metre);

// Box mesh (24 vertices, 12 triangles, outward normals, counter-clockwise faces) of full size
// `size` centred on the origin, with uvs into the atlas layout above. Texture left empty.
Mesh MakeBoxMesh(const Vec3d& size, const PlankAtlas& atlas);
// Box mesh with one vertex colour everywhere (bins, tables, distractors), no uvs.
Mesh MakeColoredBox(const Vec3d& size, const Rgb8& color);

// Procedural wood: a solid texture from the log the board was sawn from (growth rings around a
// pith parallel to the long axis, seen as stripes along the grain on the faces and as arcs on
// the ends), fine grain noise, knots (branches: dark ellipses with distorted rings around) and
// colour variation; deterministic from the Rng.
struct WoodOptions {
  std::string palette = "red pine";  // "red pine" or "camphor pine"
  double ring_spacing = 0.004;       // m: mean distance between growth rings
  double pith_distance = 0.12;       // m: mean distance of the log's pith from the board centre
  double knots_per_metre = 2.0;      // mean knots per metre of board length
  double knot_radius = 0.012;        // m: mean knot radius
  double grain_contrast = 0.12;      // 0..1: strength of the fine grain streaks
  template <class V> void Visit(V& v) {
    v("palette", palette, "-", "colour palette: red pine or camphor pine");
    v("ring_spacing", ring_spacing, "m", "mean growth ring spacing");
    v("pith_distance", pith_distance, "m", "mean distance from the pith to the board centre");
    v("knots_per_metre", knots_per_metre, "1/m", "mean number of knots per metre");
    v("knot_radius", knot_radius, "m", "mean knot radius");
    v("grain_contrast", grain_contrast, "1", "fine grain streak strength");
  }
  std::string Check() const;
};

// Paints the atlas of a plank of `size`: every texel is coloured from its 3D position on the
// board's surface. Throws Error for an unknown palette.
ImageU8 ProceduralWoodTexture(const Vec3d& size, const PlankAtlas& atlas, const WoodOptions& options, Rng& rng);

// A plank: its size, its atlas layout and its box mesh with uvs into the atlas.
struct Plank {
  Vec3d size = Vec3d::Zero();  // m
  PlankAtlas atlas;            // layout of mesh.texture
  Mesh mesh;                   // textured (but by MakeUntexturedPlank)
};
// The plank of full size `size` with its atlas at `pixels_per_metre`; texture left empty for the
// caller to paint (ProceduralWoodTexture, PhotoWoodTexture).
Plank MakeUntexturedPlank(const Vec3d& size, double pixels_per_metre);
// A complete plank: mesh of the sampled size with a procedural texture.
Plank MakeProceduralPlank(const PlankOptions& plank, const WoodOptions& wood, Rng& rng);

// Static scene geometry as boxes (sizes and poses in the world frame, world z up).
struct StaticBox {
  Vec3d size = Vec3d::Zero();          // m, full edge lengths
  Pose world_from_box = Pose::Identity();
  Rgb8 color = Rgb8(128, 128, 128);
};

struct BinOptions {
  double inner_length = 0.90;   // m, along x
  double inner_width = 0.70;    // m, along y
  double wall_height = 0.25;    // m above the floor
  double wall_thickness = 0.02; // m
  template <class V> void Visit(V& v) {
    v("inner_length", inner_length, "m", "inner size along x");
    v("inner_width", inner_width, "m", "inner size along y");
    v("wall_height", wall_height, "m", "wall height above the floor");
    v("wall_thickness", wall_thickness, "m", "wall and floor thickness");
  }
  std::string Check() const;
};

// A bin whose inner floor is centred at `floor_center` (the top surface of its floor): floor + 4
// walls; a big ground slab under it.
std::vector<StaticBox> MakeBin(const BinOptions& options, const Vec3d& floor_center);
// A table top (size x, y; 0.04 m thick) whose top surface is centred at `top_center`.
std::vector<StaticBox> MakeTable(const Vec2d& size, const Vec3d& top_center);
// Axis-aligned boxes as 6 numbers each (centre x, y, z, size x, y, z), the layout of
// LinkCheckOptions::obstacles (sim/arm.h). Throws Error for a box that is turned.
std::vector<double> AxisAlignedBoxes(const std::vector<StaticBox>& boxes);
// A EUR pallet (1.2 x 0.8 m: deck boards, blocks), top surface centred at `top_center`.
std::vector<StaticBox> MakePallet(const Vec3d& top_center);

// A simple distractor: a box of random size (3-8 cm) and colour.
Mesh MakeDistractorBox(Rng& rng, Vec3d* size);

// A printed photo: a thin card (thickness along z) with `photo` as its texture on the top face
// (+z, uvs covering the whole image, image u along +x, image v (down) along -y, so that it reads
// unmirrored from above) and white edges/back. Card size in metres.
Mesh MakePhotoCard(const ImageU8& photo, double width_x, double height_y, double thickness);

// Discrete symmetries of a box centred on its origin: the rotations by pi about x, y and z
// (object_from_object, metres; identity not included).
std::vector<Pose> BoxSymmetries();
// Those of BoxSymmetries() that map every vertex of `mesh` onto one of its vertices within
// `tolerance` (m): all three for a box centred on its origin and aligned with its axes (a board
// of sim planks), none for a shape they do not fit. What sim writes to models_info.json for
// such a board, for callers that have only the mesh (the pick trials' recogniser).
std::vector<Pose> BoxSymmetriesOf(const Mesh& mesh, double tolerance = 1e-5);

}  // namespace pickpose
