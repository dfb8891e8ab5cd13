// pickpose/io/mesh_io.h: meshes and point clouds from PLY, OBJ and PCD files.
//
// Readers check every count in a header against the file size before allocating, so a header
// claiming 4e9 points fails at once with a message naming the file ("... (size check before
// allocation)"). Normals read from files are normalised (real files carry non-unit normals).
// A zero or non-finite normal in a mesh (PLY, OBJ) is replaced by the area-weighted normal of
// its faces, or for a vertex no face uses by the normal of the nearest vertex (the palletizer's
// small_box_mesh.ply has such a vertex); with nothing to take it from it is an error. In a PCD
// cloud such normals become NaN (the invalid normal of pickpose::geometry).
// `scale` multiplies coordinates, on read and on write: ReadPly(path, 0.001) reads a file in
// millimetres (BOP, LM-O) into metres; WritePly(path, mesh_in_metres, binary, 1000) writes
// millimetres. So ReadPly(WritePly(mesh, 1000), 0.001) == mesh.
// Texture coordinates: files (PLY, OBJ) have v pointing up from the bottom row; Mesh::uvs have v
// pointing down (types.h), so readers store 1 - v and writers write 1 - v back.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

// What a file holds, without reading the data (for `pickpose info`).
struct FileSummary {
  std::string format;               // "ply ascii", "ply binary_little_endian", "pcd binary_compressed", ...
  std::int64_t num_points = 0;      // vertices or points
  std::int64_t num_faces = 0;
  int width = 0, height = 0;        // PCD organised size (0 when not given)
  std::vector<std::string> fields;  // e.g. x y z nx ny nz red green blue
};

// PLY: ascii, binary_little_endian and binary_big_endian; vertex x y z, optional nx ny nz,
// red green blue (alpha ignored; float colours in [0, 1] scaled to 255), texture u v (s t,
// texture_u texture_v); faces as vertex_indices / vertex_index lists (polygons are
// fan-triangulated); other elements and properties (scalars and lists) skipped.
// `comment TextureFile name.png` loads the texture relative to the PLY's folder (missing: Error).
// WritePly writes x y z (float), nx ny nz, red green blue (uchar), texture_u texture_v when
// present, faces as `list uchar int vertex_indices`; a texture goes beside as <stem>.png.
// Numbers in ascii files are the shortest text that reads back exactly (deterministic).
Mesh ReadPly(const std::string& path, double scale = 1.0);
void WritePly(const std::string& path, const Mesh& mesh, bool binary = true, double scale = 1.0);
FileSummary SummarizePly(const std::string& path);

// OBJ through tinyobjloader (v, vn, vt, f; the first diffuse texture map when present).
Mesh ReadObj(const std::string& path, double scale = 1.0);

// PCD v0.7: ascii, binary and binary_compressed (LZF). Fields x y z, normal_x.. (or nx..),
// rgb / rgba packed floats. Organised files keep width and height; NaN points kept as NaN.
// Other fields (any COUNT) are skipped. WritePcd writes x y z, normal_x normal_y normal_z and
// rgba (U 4, alpha 255, as PCL's PointXYZRGBA) when present; organised clouds keep their size.
PointCloud ReadPcd(const std::string& path, double scale = 1.0);
enum class PcdFormat { kAscii, kBinary, kBinaryCompressed };
void WritePcd(const std::string& path, const PointCloud& cloud, PcdFormat format = PcdFormat::kBinary);
FileSummary SummarizePcd(const std::string& path);

// Any of the above by extension (.ply, .obj, .pcd); a PCD or face-less PLY gives a mesh with
// no faces. Throws Error naming the file for unknown extensions.
Mesh ReadMesh(const std::string& path, double scale = 1.0);
// A cloud from a mesh file's vertices (or a PCD file).
PointCloud ReadCloud(const std::string& path, double scale = 1.0);
PointCloud VerticesAsCloud(const Mesh& mesh);

}  // namespace pickpose
