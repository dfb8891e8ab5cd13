// pickpose/sim/packaging.h: a ready BOP object set of packaging items (a printed carton, a can, a
// flat box), made procedurally, for object-picking cells that have no scanned models yet and for
// the main job's object half (`pickpose demo`, `pickpose sim packaging`).
//
// The PVNet picking paper (../shared/seeds/001_f404d570fec9f784.txt) aims at "industrial
// packaging logistics environments where the real object is mixed with its wrapping paper
// photos": these are such objects, each within the Robotiq 2F-85's 85 mm stroke across at least
// one side. Each is printed with a procedural pattern (a texture, so printed photos of it and
// CPPF see a label); symmetries in models_info.json are those of the shape, which is what a
// grasp and ADD-S need (the print would break them for an appearance method).
#pragma once

#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/io/bop.h"

namespace pickpose {

struct PackagingObject {
  std::string name;    // carton, can, flat box
  BopObjectInfo info;  // id, diameter, bounds, symmetries (metres)
  Mesh mesh;           // metres, centred on its bounding box, normals, uvs and a printed texture
};

// The set (ids 1, 2, 3). `seed` draws the prints only; the shapes are fixed:
//   1 carton 55 x 40 x 105 mm (discrete symmetries of a box), 2 can 66 mm across, 115 mm tall
//   (continuous about z), 3 flat box 70 x 50 x 45 mm.
std::vector<PackagingObject> MakePackagingObjects(std::uint64_t seed = 1);

// Writes the set as a BOP models folder: obj_%06d.ply in millimetres, each with its texture
// obj_%06d.png, and models_info.json. Creates the folder; throws Error when it cannot write.
void WritePackagingModels(const std::string& models_dir, std::uint64_t seed = 1);

}  // namespace pickpose
