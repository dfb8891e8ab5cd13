#include "pickpose/core/types.h"

#include <cmath>
#include <sstream>

namespace pickpose {

std::string Intrinsics::Check() const {
  std::ostringstream why;
  if (width <= 0 || height <= 0) {
    why << "image size " << width << "x" << height << " is not positive";
  } else if (!(std::isfinite(fx) && std::isfinite(fy) && std::isfinite(cx) && std::isfinite(cy))) {
    why << "intrinsics contain non-finite values";
  } else if (fx <= 0 || fy <= 0) {
    why << "focal lengths fx=" << fx << ", fy=" << fy << " must be positive";
  } else if (cx < -0.5 * width || cx > 1.5 * width || cy < -0.5 * height || cy > 1.5 * height) {
    why << "principal point (" << cx << ", " << cy << ") lies far outside the " << width << "x"
        << height << " image";
  }
  return why.str();
}

Mat3d Intrinsics::K() const {
  Mat3d k;
  k << fx, 0, cx, 0, fy, cy, 0, 0, 1;
  return k;
}

Intrinsics Intrinsics::Scaled(double factor) const {
  // Pixel centres at integers: u' + 0.5 = factor * (u + 0.5).
  Intrinsics s = *this;
  s.width = static_cast<int>(std::lround(width * factor));
  s.height = static_cast<int>(std::lround(height * factor));
  s.fx = fx * factor;
  s.fy = fy * factor;
  s.cx = (cx + 0.5) * factor - 0.5;
  s.cy = (cy + 0.5) * factor - 0.5;
  return s;
}

std::string RgbdFrame::Check() const {
  std::ostringstream why;
  const std::string k = intrinsics.Check();
  if (!k.empty()) return "camera: " + k;
  if (up && !(up->allFinite() && up->norm() > 1e-9)) return "the up direction is not finite or is zero";
  if (depth.Empty()) {
    why << "depth image is empty";
  } else if (depth.width != intrinsics.width || depth.height != intrinsics.height) {
    why << "depth image is " << depth.width << "x" << depth.height << " but the camera is "
        << intrinsics.width << "x" << intrinsics.height;
  } else if (!color.Empty() && (color.width != depth.width || color.height != depth.height)) {
    why << "colour image is " << color.width << "x" << color.height << " but depth is "
        << depth.width << "x" << depth.height;
  } else {
    for (float z : depth.data) {
      if (!std::isfinite(z) || z < 0) {
        why << "depth contains a non-finite or negative value";
        break;
      }
    }
  }
  return why.str();
}

PointCloud PointCloud::Select(const std::vector<int>& indices) const {
  PointCloud out;
  out.points.reserve(indices.size());
  const bool n = HasNormals(), c = HasColors();
  for (int i : indices) {
    out.points.push_back(points[i]);
    if (n) out.normals.push_back(normals[i]);
    if (c) out.colors.push_back(colors[i]);
  }
  out.width = static_cast<int>(out.points.size());
  out.height = 1;
  return out;
}

PointCloud PointCloud::Finite() const {
  std::vector<int> keep;
  keep.reserve(points.size());
  for (std::size_t i = 0; i < points.size(); ++i)
    if (points[i].allFinite()) keep.push_back(static_cast<int>(i));
  return Select(keep);
}

Bounds ComputeBounds(const std::vector<Vec3f>& points) {
  Bounds b;
  for (const auto& p : points)
    if (p.allFinite()) b.Extend(p);
  return b;
}

}  // namespace pickpose
