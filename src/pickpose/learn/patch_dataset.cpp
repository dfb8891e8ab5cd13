// pickpose/learn/patch_dataset.cpp: view pairs and board-scan pairs (patch_dataset.h).
#include "pickpose/learn/patch_dataset.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/normals.h"

namespace pickpose {
namespace {

double L1(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (std::size_t i = 0; i < a.size(); ++i) s += std::abs(a[i] - b[i]);
  return s;
}

// One posed view: grey, depth, organised cloud with normals, the union of instance masks.
struct View {
  ImageF grey, depth;
  Intrinsics intrinsics;
  Pose camera_from_world = Pose::Identity();
  PointCloud cloud;
  std::vector<int> object_pixels;  // pixel indices on an annotated instance with a normal
};

View LoadView(const BopDataset& dataset, const BopImage& image) {
  View v;
  const RgbdFrame frame = dataset.LoadFrame(image);
  Require(!frame.color.Empty() && !frame.depth.Empty(), "view pairs: image ", image.scene_id, "/", image.im_id,
          " lacks colour or depth");
  v.grey = GreyImage(frame.color);
  v.depth = frame.depth;
  v.intrinsics = frame.intrinsics;
  v.camera_from_world = *image.camera_from_world;
  v.cloud = CloudFromDepth(frame.depth, frame.intrinsics);
  EstimateNormalsOrganized(v.cloud);
  std::vector<std::uint8_t> on(v.cloud.size(), 0);
  for (std::size_t g = 0; g < image.gt.size(); ++g) {
    if (image.MaskPath(static_cast<int>(g), true).empty()) continue;
    const ImageU8 mask = dataset.LoadMask(image, static_cast<int>(g), true);
    if (mask.width != v.cloud.width || mask.height != v.cloud.height) continue;
    for (std::size_t i = 0; i < on.size(); ++i) on[i] |= mask.data[i * mask.channels] > 0;
  }
  for (std::size_t i = 0; i < on.size(); ++i)
    if (on[i] && v.cloud.points[i].allFinite() && v.cloud.normals[i].allFinite()) v.object_pixels.push_back(static_cast<int>(i));
  return v;
}

void Blur(std::vector<float>& p, int size, double sigma) {
  if (sigma <= 0) return;
  const int r = std::max(1, static_cast<int>(std::ceil(2 * sigma)));
  std::vector<double> k(2 * r + 1);
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[i + r] = std::exp(-0.5 * i * i / (sigma * sigma));
  for (double& x : k) x /= sum;
  std::vector<float> tmp(p.size());
  for (int pass = 0; pass < 2; ++pass) {
    for (int j = 0; j < size; ++j)
      for (int i = 0; i < size; ++i) {
        double acc = 0, w = 0;
        for (int t = -r; t <= r; ++t) {
          const int x = pass == 0 ? i + t : i, y = pass == 0 ? j : j + t;
          if (x < 0 || y < 0 || x >= size || y >= size) continue;
          const float val = p[static_cast<std::size_t>(y) * size + x];
          if (val == 0.0f) continue;  // off the surface: not blurred into
          acc += k[t + r] * val;
          w += k[t + r];
        }
        const std::size_t idx = static_cast<std::size_t>(j) * size + i;
        tmp[idx] = p[idx] == 0.0f ? 0.0f : static_cast<float>(w > 0 ? acc / w : p[idx]);
      }
    p.swap(tmp);
  }
}

}  // namespace

void AlignFlip(const std::vector<float>& reference, std::vector<float>& pick) {
  std::vector<float> flipped = pick;
  FlipPatch(flipped.data(), static_cast<int>(flipped.size()));
  if (L1(reference, flipped) < L1(reference, pick)) pick.swap(flipped);
}

PatchPairs ViewPairsFromBop(const BopDataset& dataset, const PatchOptions& patch, const ViewPairOptions& options) {
  RequireValid(patch, "patch options");
  Require(options.pairs >= 0, "view pairs: pairs must be >= 0, got ", options.pairs);
  Require(options.max_view_angle_deg > 0 && options.max_view_angle_deg <= 90,
          "view pairs: max_view_angle_deg must be in (0, 90], got ", options.max_view_angle_deg);
  Require(options.min_view_change_deg >= 0 && options.min_view_change_deg < 180,
          "view pairs: min_view_change_deg must be in [0, 180), got ", options.min_view_change_deg);
  std::map<int, std::vector<const BopImage*>> scenes;
  for (const BopImage& im : dataset.images())
    if (im.camera_from_world && !im.rgb_path.empty() && !im.depth_path.empty()) scenes[im.scene_id].push_back(&im);
  for (auto it = scenes.begin(); it != scenes.end();) it = it->second.size() < 2 ? scenes.erase(it) : std::next(it);
  Require(!scenes.empty(), dataset.dir(), ": no scene with two posed views (scene_camera.json cam_R_w2c / cam_t_w2c, ",
          "rgb and depth); make one with `pickpose sim planks --views 3`");
  PatchPairs out;
  out.size = patch.size;
  const int per_scene = (options.pairs + static_cast<int>(scenes.size()) - 1) / static_cast<int>(scenes.size());
  const double cos_max = std::cos(options.max_view_angle_deg * M_PI / 180.0);
  int scene_index = 0;
  std::vector<float> a, b;
  for (const auto& [scene_id, images] : scenes) {
    if (static_cast<int>(out.count()) >= options.pairs) break;
    Rng rng = Rng::ForItem(static_cast<std::uint64_t>(options.seed), static_cast<std::uint64_t>(scene_index++));
    std::vector<View> views;
    for (const BopImage* im : images) views.push_back(LoadView(dataset, *im));
    int made = 0;
    for (int attempt = 0; attempt < 50 * per_scene && made < per_scene; ++attempt) {
      const std::size_t ia = rng.Below(static_cast<std::uint32_t>(views.size()));
      std::size_t ib = rng.Below(static_cast<std::uint32_t>(views.size() - 1));
      if (ib >= ia) ++ib;
      const View& va = views[ia];
      const View& vb = views[ib];
      if (va.object_pixels.empty()) continue;
      const int px = va.object_pixels[rng.Below(static_cast<std::uint32_t>(va.object_pixels.size()))];
      const Vec3f pa = va.cloud.points[px], na = va.cloud.normals[px];
      if (std::abs(na.dot(pa.normalized())) < cos_max) continue;
      const Pose b_from_a = vb.camera_from_world * va.camera_from_world.inverse();
      const Vec3f pb = (b_from_a * pa.cast<double>()).cast<float>();
      const Vec3f nb = (b_from_a.linear() * na.cast<double>()).cast<float>();
      if (!(pb.z() > 0) || std::abs(nb.dot(pb.normalized())) < cos_max) continue;
      if (options.min_view_change_deg > 0) {
        // The rays from the point to both cameras, in view a's frame.
        const Vec3f to_b = (b_from_a.inverse().translation().cast<float>() - pa).normalized();
        const float change = std::acos(std::clamp(to_b.dot(-pa.normalized()), -1.0f, 1.0f));
        if (change < static_cast<float>(options.min_view_change_deg * M_PI / 180.0)) continue;
      }
      const Vec2d uv = vb.intrinsics.Project(pb.cast<double>());
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      if (!vb.depth.Contains(u, v)) continue;
      const float zb = vb.depth.At(u, v);
      if (!(zb > 0) || std::abs(zb - pb.z()) > options.visibility_tolerance) continue;  // hidden in view b
      const PatchFrame fa{&va.grey, &va.depth, &va.intrinsics}, fb{&vb.grey, &vb.depth, &vb.intrinsics};
      if (!SampleScenePatch(fa, pa, na, patch, &a) || !SampleScenePatch(fb, pb, nb, patch, &b)) continue;
      AlignFlip(a, b);
      out.Add(a, b);
      ++made;
      if (static_cast<int>(out.count()) >= options.pairs) break;
    }
  }
  return out;
}

PatchPairs ScanPairs(const std::vector<Mesh>& meshes, const PatchOptions& patch, const ScanOptions& options) {
  RequireValid(patch, "patch options");
  Require(!meshes.empty(), "scan pairs: no textured meshes");
  struct Face {
    int mesh;
    int tri;
    double cumulative_area;
  };
  std::vector<Face> faces;
  std::vector<ImageF> textures;
  double total = 0;
  for (std::size_t m = 0; m < meshes.size(); ++m) {
    Require(meshes[m].HasTexture(), "scan pairs: mesh ", m, " has no texture");
    textures.push_back(GreyImage(meshes[m].texture));
    for (std::size_t t = 0; t < meshes[m].faces.size(); ++t) {
      const Vec3i& f = meshes[m].faces[t];
      const Vec3f& a = meshes[m].vertices[f[0]];
      total += 0.5 * (meshes[m].vertices[f[1]] - a).cross(meshes[m].vertices[f[2]] - a).norm();
      faces.push_back({static_cast<int>(m), static_cast<int>(t), total});
    }
  }
  Require(total > 0, "scan pairs: the meshes have no area");
  PatchPairs out;
  out.size = patch.size;
  Rng rng(static_cast<std::uint64_t>(options.seed));
  std::map<std::pair<int, int>, SurfaceLookup> lookups;  // per (mesh, triangle)
  std::vector<float> clean, input;
  for (int attempt = 0; attempt < 20 * options.samples && static_cast<int>(out.count()) < options.samples; ++attempt) {
    const double pick = rng.Uniform(0, total);
    const auto it = std::lower_bound(faces.begin(), faces.end(), pick,
                                     [](const Face& f, double x) { return f.cumulative_area < x; });
    if (it == faces.end()) continue;
    const Mesh& mesh = meshes[it->mesh];
    const Vec3i& f = mesh.faces[it->tri];
    const Vec3f &a = mesh.vertices[f[0]], &b = mesh.vertices[f[1]], &c = mesh.vertices[f[2]];
    double s = rng.Uniform(), t = rng.Uniform();
    if (s + t > 1) { s = 1 - s; t = 1 - t; }
    const Vec3f p = a + static_cast<float>(s) * (b - a) + static_cast<float>(t) * (c - a);
    const Vec3f n = (b - a).cross(c - a).normalized();
    auto key = std::make_pair(it->mesh, it->tri);
    auto found = lookups.find(key);
    if (found == lookups.end()) found = lookups.emplace(key, TexturedMeshLookup(mesh, textures[it->mesh], n, 0.001)).first;
    const double angle = rng.Uniform(0, 2 * M_PI);
    const Vec3f seed_axis = n.unitOrthogonal() * static_cast<float>(std::cos(angle)) +
                            n.cross(n.unitOrthogonal()) * static_cast<float>(std::sin(angle));
    if (!SampleTangentPatch(found->second, p, n, seed_axis, patch, &clean)) continue;
    input = clean;
    Blur(input, patch.size, options.blur);
    const double gain = rng.Uniform(1 - options.gain, 1 + options.gain);
    for (float& v : input) {
      if (v == 0.0f) continue;
      v = static_cast<float>(std::clamp(0.5 + gain * (v - 0.5) + rng.Normal(0, options.noise), 0.0, 1.0));
    }
    out.Add(input, clean);
  }
  return out;
}

}  // namespace pickpose
