// pickpose/lpppf/capture_scan.cpp: see capture_scan.h.
#include "pickpose/lpppf/capture_scan.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "pickpose/core/error.h"

namespace pickpose {

std::string CaptureTextureOptions::Check() const {
  if (texture_size < 16 || texture_size > 8192) return "texture_size must be in [16, 8192]";
  if (!(depth_tolerance > 0) || !std::isfinite(depth_tolerance)) return "depth_tolerance must be positive";
  if (!(max_view_angle > 0 && max_view_angle < M_PI / 2)) return "max_view_angle must be in (0, pi/2)";
  return "";
}

namespace {

// Bilinear RGB of `image` at pixel coordinates (u, v) (pixel centres at integers); false off
// the image.
bool SampleColor(const ImageU8& image, double u, double v, Vec3d* rgb) {
  const int u0 = static_cast<int>(std::floor(u)), v0 = static_cast<int>(std::floor(v));
  if (u0 < 0 || v0 < 0 || u0 + 1 >= image.width || v0 + 1 >= image.height) return false;
  const double a = u - u0, b = v - v0;
  for (int c = 0; c < 3; ++c)
    (*rgb)[c] = (1 - a) * (1 - b) * image.At(u0, v0, c) + a * (1 - b) * image.At(u0 + 1, v0, c) +
                (1 - a) * b * image.At(u0, v0 + 1, c) + a * b * image.At(u0 + 1, v0 + 1, c);
  return true;
}

float DepthAt(const ImageF& depth, double u, double v) {
  const int iu = static_cast<int>(std::lround(u)), iv = static_cast<int>(std::lround(v));
  if (!depth.Contains(iu, iv)) return 0.0f;
  const float z = depth.At(iu, iv);
  return std::isfinite(z) && z > 0 ? z : 0.0f;
}

}  // namespace

CaptureTexture TextureFromCapture(const Mesh& mesh, const Pose& camera_from_object, const RgbdFrame& frame,
                                  const CaptureTextureOptions& options) {
  const std::string why = options.Check();
  Require(why.empty(), "capture texture options: ", why);
  Require(mesh.uvs.size() == mesh.vertices.size() && !mesh.faces.empty(),
          "capture texture: the mesh has no texture coordinates (uvs) to paint");
  Require(!frame.color.Empty() && frame.color.channels == 3, "capture texture: the capture has no colour image");
  Require(!frame.depth.Empty() && frame.depth.width == frame.color.width && frame.depth.height == frame.color.height,
          "capture texture: the capture's depth is missing or not the colour image's size");
  const Intrinsics& k = frame.intrinsics;
  const int n = options.texture_size;
  std::vector<Vec3d> sum(static_cast<std::size_t>(n) * n, Vec3d::Zero());
  std::vector<std::uint8_t> state(static_cast<std::size_t>(n) * n, 0);  // 0 off the layout, 1 on, 2 seen
  const double min_cos = std::cos(options.max_view_angle);

  for (const Vec3i& f : mesh.faces) {
    const Vec3d p[3] = {camera_from_object * mesh.vertices[f[0]].cast<double>(),
                        camera_from_object * mesh.vertices[f[1]].cast<double>(),
                        camera_from_object * mesh.vertices[f[2]].cast<double>()};
    const Vec2d t[3] = {mesh.uvs[f[0]].cast<double>() * n, mesh.uvs[f[1]].cast<double>() * n,
                        mesh.uvs[f[2]].cast<double>() * n};
    const double area = (t[1] - t[0]).x() * (t[2] - t[0]).y() - (t[1] - t[0]).y() * (t[2] - t[0]).x();
    if (std::abs(area) < 1e-12) continue;
    // Outward normal in the camera frame; a face seen from behind or too obliquely paints nothing
    // (its texels are still on the layout).
    const Vec3d normal = (p[1] - p[0]).cross(p[2] - p[0]).normalized();
    const Vec3d centre = (p[0] + p[1] + p[2]) / 3.0;
    const bool faces_camera = normal.dot(-centre.normalized()) >= min_cos;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({t[0].x(), t[1].x(), t[2].x()}))));
    const int x1 = std::min(n - 1, static_cast<int>(std::ceil(std::max({t[0].x(), t[1].x(), t[2].x()}))));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({t[0].y(), t[1].y(), t[2].y()}))));
    const int y1 = std::min(n - 1, static_cast<int>(std::ceil(std::max({t[0].y(), t[1].y(), t[2].y()}))));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const Vec2d c(x + 0.5, y + 0.5);
        // Barycentric coordinates of the texel centre.
        const double w1 = ((c - t[0]).x() * (t[2] - t[0]).y() - (c - t[0]).y() * (t[2] - t[0]).x()) / area;
        const double w2 = ((t[1] - t[0]).x() * (c - t[0]).y() - (t[1] - t[0]).y() * (c - t[0]).x()) / area;
        const double w0 = 1.0 - w1 - w2;
        if (w0 < -1e-6 || w1 < -1e-6 || w2 < -1e-6) continue;
        const std::size_t i = static_cast<std::size_t>(y) * n + x;
        if (state[i] == 0) state[i] = 1;
        if (!faces_camera || state[i] == 2) continue;
        const Vec3d q = w0 * p[0] + w1 * p[1] + w2 * p[2];
        if (q.z() <= 0) continue;
        const Vec2d px = k.Project(q);
        const float z = DepthAt(frame.depth, px.x(), px.y());
        if (z <= 0 || std::abs(z - q.z()) > options.depth_tolerance) continue;
        Vec3d rgb;
        if (!SampleColor(frame.color, px.x(), px.y(), &rgb)) continue;
        sum[i] = rgb;
        state[i] = 2;
      }
  }

  CaptureTexture out;
  Vec3d mean = Vec3d::Zero();
  for (std::size_t i = 0; i < state.size(); ++i) {
    out.texels_on_mesh += state[i] != 0;
    if (state[i] == 2) {
      ++out.texels_seen;
      mean += sum[i];
    }
  }
  Require(out.texels_seen > 0, "capture texture: no texel of the model is seen in the capture at the given pose "
                               "(a wrong pose, model scale or camera?)");
  mean /= out.texels_seen;
  out.mesh = mesh;
  out.mesh.texture = ImageU8(n, n, 4, 0);
  for (std::size_t i = 0; i < state.size(); ++i) {
    const Vec3d& rgb = state[i] == 2 ? sum[i] : mean;
    for (int c = 0; c < 3; ++c)
      out.mesh.texture.data[4 * i + c] = static_cast<std::uint8_t>(std::clamp(std::lround(rgb[c]), 0L, 255L));
    out.mesh.texture.data[4 * i + 3] = state[i] == 2 ? 255 : 0;  // alpha 0: unknown colour
  }
  return out;
}

TaughtPose PoseFromTopFaceCorners(const Mesh& mesh, const RgbdFrame& frame, const std::array<Vec2d, 4>& corners) {
  const Intrinsics& k = frame.intrinsics;
  Require(!frame.depth.Empty() && frame.depth.width == k.width && frame.depth.height == k.height,
          "top-face corners: the capture's depth is missing or not the camera's size");
  Require(mesh.vertices.size() >= 4, "top-face corners: the model has no vertices");
  for (int i = 0; i < 4; ++i)
    Require(std::isfinite(corners[i].x()) && std::isfinite(corners[i].y()) && corners[i].x() >= 0 &&
                corners[i].y() >= 0 && corners[i].x() <= k.width - 1 && corners[i].y() <= k.height - 1,
            "top-face corners: corner ", i + 1, " (", corners[i].x(), ", ", corners[i].y(), ") is outside the ",
            k.width, "x", k.height, " image");
  // Convex, and in order around the face: every turn has the same sign.
  double turn_sign = 0;
  for (int i = 0; i < 4; ++i) {
    const Vec2d a = corners[(i + 1) % 4] - corners[i], b = corners[(i + 2) % 4] - corners[(i + 1) % 4];
    const double cross = a.x() * b.y() - a.y() * b.x();
    Require(std::abs(cross) > 1.0 && (turn_sign == 0 || cross * turn_sign > 0),
            "top-face corners: the four corners are not a convex quadrilateral in order around the face");
    turn_sign = cross;
  }

  // Depth points inside the face, shrunk by 15 % towards its centre (edges are unreliable).
  const Vec2d centre = (corners[0] + corners[1] + corners[2] + corners[3]) / 4.0;
  std::array<Vec2d, 4> inner;
  for (int i = 0; i < 4; ++i) inner[i] = centre + 0.85 * (corners[i] - centre);
  auto inside = [&](const Vec2d& q) {
    for (int i = 0; i < 4; ++i) {
      const Vec2d a = inner[(i + 1) % 4] - inner[i], b = q - inner[i];
      if ((a.x() * b.y() - a.y() * b.x()) * turn_sign < 0) return false;
    }
    return true;
  };
  std::vector<Vec3d> points;
  const int u0 = static_cast<int>(std::floor(std::min({inner[0].x(), inner[1].x(), inner[2].x(), inner[3].x()})));
  const int u1 = static_cast<int>(std::ceil(std::max({inner[0].x(), inner[1].x(), inner[2].x(), inner[3].x()})));
  const int v0 = static_cast<int>(std::floor(std::min({inner[0].y(), inner[1].y(), inner[2].y(), inner[3].y()})));
  const int v1 = static_cast<int>(std::ceil(std::max({inner[0].y(), inner[1].y(), inner[2].y(), inner[3].y()})));
  for (int v = std::max(0, v0); v <= std::min(k.height - 1, v1); ++v)
    for (int u = std::max(0, u0); u <= std::min(k.width - 1, u1); ++u) {
      const float z = frame.depth.At(u, v);
      if (std::isfinite(z) && z > 0 && inside(Vec2d(u, v))) points.push_back(k.Backproject(u, v, z));
    }
  // Least-squares plane, refitted twice to the points within 3 sigma.
  Vec3d normal = Vec3d::UnitZ(), mean = Vec3d::Zero();
  double rms = 0;
  std::vector<Vec3d> kept = points;
  for (int round = 0; round < 3; ++round) {
    Require(kept.size() >= 50, "top-face corners: only ", kept.size(),
            " depth points inside the face (at least 50 needed): no depth there, or wrong corners");
    mean = std::accumulate(kept.begin(), kept.end(), Vec3d::Zero().eval()) / static_cast<double>(kept.size());
    Mat3d cov = Mat3d::Zero();
    for (const Vec3d& p : kept) cov += (p - mean) * (p - mean).transpose();
    Eigen::SelfAdjointEigenSolver<Mat3d> eig(cov);
    normal = eig.eigenvectors().col(0);
    if (normal.dot(mean) > 0) normal = -normal;  // towards the camera
    double ss = 0;
    for (const Vec3d& p : kept) ss += std::pow((p - mean).dot(normal), 2);
    rms = std::sqrt(ss / kept.size());
    if (round == 2) break;
    std::vector<Vec3d> next;
    for (const Vec3d& p : points)
      if (std::abs((p - mean).dot(normal)) <= 3 * rms + 1e-4) next.push_back(p);
    kept.swap(next);
  }
  // The corners' rays meet the plane.
  std::array<Vec3d, 4> c3;
  for (int i = 0; i < 4; ++i) {
    const Vec3d ray = k.Backproject(corners[i].x(), corners[i].y(), 1.0);
    const double denom = ray.dot(normal);
    Require(std::abs(denom) > 1e-6, "top-face corners: the face is seen edge-on");
    c3[i] = ray * (mean.dot(normal) / denom);
  }
  const double e01 = ((c3[1] - c3[0]).norm() + (c3[2] - c3[3]).norm()) / 2;
  const double e12 = ((c3[2] - c3[1]).norm() + (c3[3] - c3[0]).norm()) / 2;
  Vec3d long_dir = e01 >= e12 ? (c3[1] - c3[0]) + (c3[2] - c3[3]) : (c3[2] - c3[1]) + (c3[3] - c3[0]);
  long_dir = (long_dir - long_dir.dot(normal) * normal).normalized();

  // The model's axes by extent: longest, middle, shortest (the up axis of a box lying flat).
  const Bounds bounds = ComputeBounds(mesh.vertices);
  const Vec3d extent = (bounds.max - bounds.min).cast<double>();
  std::array<int, 3> axis = {0, 1, 2};
  std::sort(axis.begin(), axis.end(), [&](int a, int b) { return extent[a] > extent[b]; });
  TaughtPose out;
  out.measured_size = Vec2d(std::max(e01, e12), std::min(e01, e12));
  out.model_size = Vec2d(extent[axis[0]], extent[axis[1]]);
  out.plane_rms = rms;
  out.plane_points = static_cast<int>(kept.size());
  for (int i = 0; i < 2; ++i) {
    const double ratio = out.measured_size[i] / out.model_size[i];
    Require(ratio > 0.7 && ratio < 1.3, "top-face corners: the face measures ", out.measured_size[0] * 1000, " x ",
            out.measured_size[1] * 1000, " mm but the model's largest face is ", out.model_size[0] * 1000, " x ",
            out.model_size[1] * 1000, " mm (another object, wrong corners or a wrong --scale?)");
  }
  // R maps the model's long, middle and up axes to long_dir, mid_dir, normal; mid_dir's sign
  // makes it a rotation.
  Mat3d model_axes = Mat3d::Zero();
  for (int i = 0; i < 3; ++i) model_axes(axis[i], i) = 1.0;
  Vec3d mid_dir = normal.cross(long_dir);
  Mat3d camera_axes;
  camera_axes << long_dir, mid_dir, normal;
  if (camera_axes.determinant() * model_axes.determinant() < 0) camera_axes.col(1) = -mid_dir;
  const Mat3d rotation = camera_axes * model_axes.transpose();
  // The top face's centre: the corners' mean in the camera, the box centre plus half its
  // height along the up axis in the model.
  const Vec3d box_centre = ((bounds.min + bounds.max) / 2).cast<double>();
  Vec3d top_in_model = box_centre;
  top_in_model[axis[2]] += extent[axis[2]] / 2;
  const Vec3d top_in_camera = (c3[0] + c3[1] + c3[2] + c3[3]) / 4.0;
  out.camera_from_object.linear() = rotation;
  out.camera_from_object.translation() = top_in_camera - rotation * top_in_model;
  return out;
}

}  // namespace pickpose
