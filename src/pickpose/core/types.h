// pickpose/core/types.h: the data types every module shares.
//
// Units: metres and radians everywhere in the library (CONVENTIONS.md). Files in millimetres
// (BOP, LM-O meshes) are converted at the I/O edge.
// Frames: camera x right, y down, z forward (OpenCV); pixel centres at integer coordinates.
// Transforms are Eigen::Isometry3d named b_from_a: x_in_b = b_from_a * x_in_a.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

namespace pickpose {

using Vec2f = Eigen::Vector2f;
using Vec3f = Eigen::Vector3f;
using Vec3d = Eigen::Vector3d;
using Vec2d = Eigen::Vector2d;
using Vec3i = Eigen::Vector3i;
using Rgb8 = Eigen::Matrix<std::uint8_t, 3, 1>;
using Mat3d = Eigen::Matrix3d;
using Mat4d = Eigen::Matrix4d;
// A rigid transform b_from_a (rotation + translation in metres).
using Pose = Eigen::Isometry3d;

// Pinhole camera with OpenCV conventions (no distortion: images are assumed rectified).
struct Intrinsics {
  int width = 0;   // pixels
  int height = 0;  // pixels
  double fx = 0, fy = 0;  // focal lengths, pixels
  double cx = 0, cy = 0;  // principal point, pixels (pixel centres at integers)

  // Empty when valid, else a sentence naming what is wrong (non-positive size or focal length,
  // non-finite values, principal point far outside the image).
  std::string Check() const;
  bool Valid() const { return Check().empty(); }

  // Pixel of a camera-frame point (z > 0 expected).
  Vec2d Project(const Vec3d& p_in_camera) const {
    return {fx * p_in_camera.x() / p_in_camera.z() + cx, fy * p_in_camera.y() / p_in_camera.z() + cy};
  }
  // Camera-frame point at pixel (u, v) with depth z along the optical axis.
  Vec3d Backproject(double u, double v, double z) const {
    return {(u - cx) * z / fx, (v - cy) * z / fy, z};
  }
  Mat3d K() const;
  // Same camera at another resolution (principal point and focals scaled).
  Intrinsics Scaled(double factor) const;
};

// A dense row-major image with interleaved channels.
template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  int channels = 1;
  std::vector<T> data;

  Image() = default;
  Image(int w, int h, int c = 1, T fill = T{}) : width(w), height(h), channels(c),
      data(static_cast<std::size_t>(w) * h * c, fill) {}
  bool Empty() const { return width <= 0 || height <= 0; }
  std::size_t Index(int u, int v, int c = 0) const {
    return (static_cast<std::size_t>(v) * width + u) * channels + c;
  }
  T& At(int u, int v, int c = 0) { return data[Index(u, v, c)]; }
  const T& At(int u, int v, int c = 0) const { return data[Index(u, v, c)]; }
  bool Contains(int u, int v) const { return u >= 0 && v >= 0 && u < width && v < height; }
};

using ImageU8 = Image<std::uint8_t>;    // colour (3 channels RGB) or 8-bit masks (1 channel)
using ImageU16 = Image<std::uint16_t>;  // raw depth as stored in PNG files
using ImageF = Image<float>;            // metric depth in metres (0 = no measurement)

// One RGB-D capture. depth is z along the optical axis in metres, 0 where there is no measurement
// (NaN never appears in a frame built by pickpose's readers). color may be empty (depth-only).
struct RgbdFrame {
  ImageU8 color;  // RGB, 3 channels
  ImageF depth;   // metres
  Intrinsics intrinsics;
  // Up (against gravity) in the camera frame, when the camera's pose in a gravity-aligned base
  // is known: a cell's hand-eye chain (base_from_camera.inverse() * z), or a BOP image's
  // cam_R_w2c (world = robot base, z up: docs/io.md). Need not be unit length.
  std::optional<Vec3d> up;
  // Empty when valid, else what is wrong (size mismatch with intrinsics or colour, NaN depth).
  std::string Check() const;
};

// A point cloud; organised when width * height == size() (row-major, invalid points NaN),
// unorganised when height == 1 or 0. normals and colors are either empty or one per point.
struct PointCloud {
  std::vector<Vec3f> points;   // metres
  std::vector<Vec3f> normals;  // unit length (scene: towards the camera; model: outwards)
  std::vector<Rgb8> colors;
  int width = 0;
  int height = 0;

  std::size_t size() const { return points.size(); }
  bool empty() const { return points.empty(); }
  bool HasNormals() const { return !normals.empty() && normals.size() == points.size(); }
  bool HasColors() const { return !colors.empty() && colors.size() == points.size(); }
  bool Organized() const {
    return width > 0 && height > 1 && static_cast<std::size_t>(width) * height == points.size();
  }
  // The cloud with the given points kept (in that order), unorganised.
  PointCloud Select(const std::vector<int>& indices) const;
  // The cloud without NaN points, unorganised.
  PointCloud Finite() const;
};

// A triangle mesh. Per-vertex attributes are empty or one per vertex. uvs index texture
// (u right, v down, in [0, 1]); plank meshes have per-face vertices so faces can carry their own
// uvs and normals.
struct Mesh {
  std::vector<Vec3f> vertices;  // metres
  std::vector<Vec3f> normals;   // unit, outwards
  std::vector<Rgb8> colors;
  std::vector<Vec2f> uvs;
  std::vector<Vec3i> faces;     // counter-clockwise seen from outside
  ImageU8 texture;              // RGB, or RGBA whose alpha 0 marks texels of unknown colour; optional

  bool HasNormals() const { return !normals.empty() && normals.size() == vertices.size(); }
  bool HasColors() const { return !colors.empty() && colors.size() == vertices.size(); }
  bool HasTexture() const { return !texture.Empty() && uvs.size() == vertices.size(); }
};

// Axis-aligned bounds of a set of points.
struct Bounds {
  Vec3f min = Vec3f::Constant(std::numeric_limits<float>::max());
  Vec3f max = Vec3f::Constant(std::numeric_limits<float>::lowest());
  void Extend(const Vec3f& p) { min = min.cwiseMin(p); max = max.cwiseMax(p); }
  bool Valid() const { return (min.array() <= max.array()).all(); }
};
Bounds ComputeBounds(const std::vector<Vec3f>& points);  // skips non-finite points

}  // namespace pickpose
