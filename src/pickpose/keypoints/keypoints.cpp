#include "pickpose/keypoints/keypoints.h"

#include <openssl/evp.h>

#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/sampling.h"

namespace pickpose {

std::string KeypointOptions::Check() const {
  if (surface_keypoints < 3 || surface_keypoints > 64)
    return "surface_keypoints must be in [3, 64] (PVNet uses 8; PnP needs at least 4 keypoints with the centre)";
  if (surface_samples < surface_keypoints || surface_samples > 10000000)
    return "surface_samples must be at least surface_keypoints and at most 10000000";
  return "";
}

std::vector<int> FarthestPointSample(const std::vector<Vec3f>& points, int count) {
  const int n = static_cast<int>(points.size());
  Require(count >= 0 && count <= n, "FarthestPointSample: ", count, " points asked of ", n);
  std::vector<int> chosen;
  if (count == 0) return chosen;
  Vec3d centroid = Vec3d::Zero();
  for (int i = 0; i < n; ++i) {
    Require(points[i].allFinite(), "FarthestPointSample: point ", i, " is not finite");
    centroid += points[i].cast<double>();
  }
  centroid /= n;
  // PVNet fps_utils (init_center): the first point is the one farthest from the centroid.
  int first = 0;
  double best = -1;
  for (int i = 0; i < n; ++i) {
    const double d = (points[i].cast<double>() - centroid).squaredNorm();
    if (d > best) best = d, first = i;
  }
  chosen.push_back(first);
  std::vector<float> nearest(n, std::numeric_limits<float>::max());
  int last = first;
  while (static_cast<int>(chosen.size()) < count) {
    int next = 0;
    float farthest = -1;
    for (int i = 0; i < n; ++i) {
      nearest[i] = std::min(nearest[i], (points[i] - points[last]).squaredNorm());
      if (nearest[i] > farthest) farthest = nearest[i], next = i;
    }
    chosen.push_back(next);
    last = next;
  }
  return chosen;
}

std::vector<Vec3f> SelectKeypoints(const Mesh& mesh, const KeypointOptions& options) {
  RequireValid(options, "SelectKeypoints");
  Require(!mesh.vertices.empty(), "SelectKeypoints: the mesh has no vertices");
  Rng rng(static_cast<std::uint64_t>(options.seed));
  const PointCloud samples = SampleSurface(mesh, options.surface_samples, rng);
  std::vector<Vec3f> keypoints;
  for (int i : FarthestPointSample(samples.points, options.surface_keypoints)) keypoints.push_back(samples.points[i]);
  const Bounds bounds = ComputeBounds(mesh.vertices);
  Require(bounds.Valid(), "SelectKeypoints: the mesh has no finite vertex");
  keypoints.push_back((0.5f * (bounds.min + bounds.max)).eval());  // PVNet: the bounding-box centre, last
  return keypoints;
}

std::string Sha256Hex(std::string_view bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), digest, &length, EVP_sha256(), nullptr) != 1)
    Fail("Sha256Hex: OpenSSL could not compute the digest of ", bytes.size(), " bytes");
  static const char kHex[] = "0123456789abcdef";
  std::string hex;
  hex.reserve(2 * length);
  for (unsigned int i = 0; i < length; ++i) {
    hex.push_back(kHex[digest[i] >> 4]);
    hex.push_back(kHex[digest[i] & 15]);
  }
  return hex;
}

std::string MeshSha256(std::string_view mesh_file_bytes) { return Sha256Hex(mesh_file_bytes); }

std::string MeshFileSha256(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  Require(in.good(), path, ": cannot open the mesh file to hash it");
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  Require(!in.bad(), path, ": read error while hashing the mesh file");
  return MeshSha256(bytes);
}

namespace {
bool IsSha256Hex(const std::string& s) {
  if (s.size() != 64) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}
}  // namespace

std::string KeypointSet::Check() const {
  if (points.size() < 4) return "a keypoint set needs at least 4 points (has " + std::to_string(points.size()) + ")";
  for (std::size_t i = 0; i < points.size(); ++i)
    if (!points[i].allFinite()) return "keypoint " + std::to_string(i) + " is not finite";
  if (!IsSha256Hex(mesh_sha256))
    return "mesh_sha256 must be 64 lower-case hex digits (got \"" + mesh_sha256 + "\")";
  return "";
}

KeypointSet MakeKeypointSet(const Mesh& mesh, const std::string& mesh_sha256, const KeypointOptions& options) {
  KeypointSet set{SelectKeypoints(mesh, options), mesh_sha256};
  RequireValid(set, "MakeKeypointSet");
  return set;
}

void RequireSameMesh(const KeypointSet& set, const std::string& mesh_sha256, const std::string& mesh_name) {
  RequireValid(set, mesh_name + ": keypoint set");
  Require(set.mesh_sha256 == mesh_sha256, mesh_name, ": the keypoints belong to the mesh with sha256 ",
          set.mesh_sha256, " but this mesh has sha256 ", mesh_sha256);
}

}  // namespace pickpose
