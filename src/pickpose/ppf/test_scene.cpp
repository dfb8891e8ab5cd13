#include "pickpose/ppf/test_scene.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/core/test_support.h"

namespace pickpose::testing_scene {

Mesh BoxMesh(const Vec3f& s) {
  Mesh m;
  const Vec3f h = 0.5f * s;
  for (int i = 0; i < 8; ++i)
    m.vertices.push_back(Vec3f((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(), (i & 4) ? h.z() : -h.z()));
  // Counter-clockwise seen from outside.
  m.faces = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
             {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

Intrinsics LmoIntrinsics() { return test_support::LmoKinectIntrinsics(); }

PointCloud DenseSurface(const Mesh& mesh, double spacing, Rng& rng) {
  const double area = SurfaceArea(mesh);
  const int count = static_cast<int>(std::clamp(area / (spacing * spacing), 1000.0, 2000000.0));
  return SampleSurface(mesh, count, rng);
}

RenderedScene Render(const std::vector<SceneObject>& objects, const Intrinsics& k, double background_z,
                     bool quantize, Rng& rng) {
  RenderedScene out;
  out.frame.intrinsics = k;
  out.frame.depth = ImageF(k.width, k.height, 1, 0.0f);
  out.frame.color = ImageU8(k.width, k.height, 3, 0);
  out.labels = Image<int>(k.width, k.height, 1, 0);
  ImageF& depth = out.frame.depth;
  for (const SceneObject& o : objects) {
    const Eigen::Isometry3f pose = o.camera_from_object.cast<float>();
    const bool colors = o.surface.HasColors();
    // Sample spacing from the count and the surface: the splat covers it.
    for (std::size_t i = 0; i < o.surface.size(); ++i) {
      const Vec3f p = pose * o.surface.points[i];
      const Vec3f n = pose.linear() * o.surface.normals[i];
      if (p.z() <= 0.05f || n.dot(p) >= 0) continue;  // behind the camera or back-facing
      const Vec2d uv = k.Project(p.cast<double>());
      const int u0 = static_cast<int>(std::lround(uv.x())), v0 = static_cast<int>(std::lround(uv.y()));
      const int r = 1 + static_cast<int>(k.fx * 0.0008 / p.z());
      for (int dv = -r; dv <= r; ++dv)
        for (int du = -r; du <= r; ++du) {
          const int u = u0 + du, v = v0 + dv;
          if (!depth.Contains(u, v)) continue;
          float& z = depth.At(u, v);
          if (z == 0 || p.z() < z) {
            z = p.z();
            out.labels.At(u, v) = o.id;
            for (int c = 0; c < 3; ++c) out.frame.color.At(u, v, c) = colors ? o.surface.colors[i][c] : 128;
          }
        }
    }
  }
  if (background_z > 0) {
    // A slanted table-like plane: z = background_z + 0.3 * y_normalised.
    for (int v = 0; v < k.height; ++v)
      for (int u = 0; u < k.width; ++u) {
        const double ray_y = (v - k.cy) / k.fy;
        const double z = background_z / (1.0 - 0.3 * ray_y);
        float& d = depth.At(u, v);
        if (d == 0 || z < d) {
          d = static_cast<float>(z);
          out.labels.At(u, v) = 0;
          for (int c = 0; c < 3; ++c) out.frame.color.At(u, v, c) = static_cast<std::uint8_t>(90 + 20 * c);
        }
      }
  }
  if (quantize) {
    // Kinect disparity quantisation: depth steps of 2.85e-3 z^2 (Khoshelham & Elberink 2012),
    // plus a little jitter so that steps are not aligned with the objects.
    for (float& z : depth.data) {
      if (z <= 0) continue;
      const double step = 2.85e-3 * z * z;
      z = static_cast<float>(std::round((z + rng.Normal(0, 0.15 * step)) / step) * step);
    }
  }
  return out;
}

int CountLabel(const Image<int>& labels, int id) {
  return static_cast<int>(std::count(labels.data.begin(), labels.data.end(), id));
}

Mat3d RandomRotation(Rng& rng) {
  Eigen::Quaterniond q(rng.Normal(), rng.Normal(), rng.Normal(), rng.Normal());
  return q.normalized().toRotationMatrix();
}

}  // namespace pickpose::testing_scene
