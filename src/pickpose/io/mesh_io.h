// pickpose/io/mesh_io.h: meshes and point clouds from PLY, OBJ and PCD files.
//
// Readers check every count in a header against the file size before allocating, so a header
// claiming 4e9 points fails at once with a message naming the file. Normals read from files are
// normalised (real files carry non-unit normals); zero normals become NaN-free (0, 0, 1) only
// when the caller asks for it, otherwise they are reported as an error.
// `scale` multiplies coordinates: 0.001 for files in millimetres (BOP, LM-O), 1 for metres.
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
// red green blue (alpha ignored), texture u v (s t, texture_u texture_v); faces as
// vertex_indices / vertex_index lists (polygons are fan-triangulated); other elements skipped.
Mesh ReadPly(const std::string& path, double scale = 1.0);
void WritePly(const std::string& path, const Mesh& mesh, bool binary = true, double scale = 1.0);
FileSummary SummarizePly(const std::string& path);

// OBJ through tinyobjloader (v, vn, vt, f; the first diffuse texture map when present).
Mesh ReadObj(const std::string& path, double scale = 1.0);

// PCD v0.7: ascii, binary and binary_compressed (LZF). Fields x y z, normal_x.. (or nx..),
// rgb / rgba packed floats. Organised files keep width and height; NaN points kept as NaN.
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
