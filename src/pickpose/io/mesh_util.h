// pickpose/io/mesh_util.h: checks applied to every mesh read from a file (internal to io).
#pragma once

#include <string>

#include "pickpose/core/types.h"

namespace pickpose::io_detail {

// Checks that vertices are finite and face indices in range; normalises normals. A zero or
// non-finite normal is replaced by the area-weighted mean of the adjacent faces' normals
// (a real file, palletizer/small_box_mesh.ply, carries one); a vertex that no face uses takes the
// normal of the nearest vertex with a valid one. A mesh without any valid normal to take from is
// an error naming `path`.
void FinishMesh(Mesh& mesh, const std::string& path);

// Scales and checks a scale factor (finite, > 0).
void RequireScale(double scale, const std::string& path);

}  // namespace pickpose::io_detail
