// pickpose/keypoints/keypoints.h: the 3-D keypoints of a model (PVNet, Peng et al. 2019; seed
// 001 Sec. 3.2) and the mesh they belong to.
//
// PVNet's convention: K = 8 surface points chosen by farthest point sampling (FPS) plus the
// centre of the model's bounding box, last (index 8). The surface is sampled densely and
// area-weighted (geometry/sampling.h), and FPS starts from the sample farthest from the samples'
// centroid, as PVNet's fps_utils.farthest_point_sampling(init_center=True) does; each further
// point is the sample farthest from those already chosen.
// A KeypointSet records the sha256 of the mesh file it was made from; a set is refused for any
// other mesh (RequireSameMesh), naming both hashes. Units: metres, object frame.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct KeypointOptions {
  int surface_keypoints = 8;     // FPS points on the surface (PVNet: 8); the centre is added after them
  int surface_samples = 20000;   // dense area-weighted surface samples that FPS chooses from
  int seed = 0;                  // seed of the surface sampling (same seed, same keypoints)

  template <class V> void Visit(V& v) {
    v("surface_keypoints", surface_keypoints, "count", "surface keypoints chosen by farthest point sampling (PVNet: 8); the bounding-box centre is added last");
    v("surface_samples", surface_samples, "count", "area-weighted surface samples that farthest point sampling chooses from");
    v("seed", seed, "-", "seed of the surface sampling");
  }
  std::string Check() const;
};

// Indices of `count` points of `points` by farthest point sampling: the first is the point
// farthest from the centroid of `points`, each next one maximises the distance to the nearest
// point chosen so far (ties: the lowest index). O(count * n). Throws Error when count exceeds
// the number of points or a point is not finite.
std::vector<int> FarthestPointSample(const std::vector<Vec3f>& points, int count);

// PVNet keypoints of a mesh (metres, object frame): options.surface_keypoints FPS surface points
// followed by the centre of the vertices' axis-aligned bounding box. Deterministic for a seed.
// Throws Error for a mesh without faces or surface area, or invalid options.
std::vector<Vec3f> SelectKeypoints(const Mesh& mesh, const KeypointOptions& options = {});

// Lower-case hexadecimal SHA-256 of bytes (OpenSSL libcrypto).
std::string Sha256Hex(std::string_view bytes);
// The identity of a mesh: SHA-256 of its file's bytes, exactly as stored (not of the parsed mesh,
// so a re-exported mesh with equal geometry is a different mesh).
std::string MeshSha256(std::string_view mesh_file_bytes);
// MeshSha256 of the file at `path`; throws Error naming the path when it cannot be read.
std::string MeshFileSha256(const std::string& path);

// Keypoints of one model and the mesh they were made for.
struct KeypointSet {
  std::vector<Vec3f> points;  // metres, object frame; PVNet order: FPS surface points, then the centre
  std::string mesh_sha256;    // MeshSha256 of the mesh file, 64 lower-case hex digits

  // Empty when valid, else what is wrong (fewer than 4 points, a non-finite point, a hash that
  // is not 64 hex digits).
  std::string Check() const;
};

// The keypoint set of a mesh file: reads nothing itself; `mesh` is the parsed file (metres) and
// `mesh_sha256` MeshSha256 of its bytes.
KeypointSet MakeKeypointSet(const Mesh& mesh, const std::string& mesh_sha256, const KeypointOptions& options = {});

// Throws Error when `set` was made for another mesh: "<mesh_name>: the keypoints belong to the
// mesh with sha256 <set's> but this mesh has sha256 <given>". Also refuses an invalid set.
void RequireSameMesh(const KeypointSet& set, const std::string& mesh_sha256, const std::string& mesh_name);

}  // namespace pickpose
