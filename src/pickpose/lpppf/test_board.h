// pickpose/lpppf/test_board.h: a small textured board for the lpppf tests (lpppf_test,
// lpi_test). Test code only.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"
#include "pickpose/geometry/zbuffer.h"

namespace pickpose {

// A 0.3 x 0.1 x 0.02 m board with per-face vertices, uvs over one texture of its top face
// (other faces a plain grey strip), the texture a random wood-like pattern.
inline Mesh TexturedBoard(int seed) {
  Mesh m;
  const float L = 0.15f, W = 0.05f, T = 0.01f;
  const int tex_w = 300, tex_h = 120;  // top face at 1 px/mm in rows 0..99, grey below
  m.texture = ImageU8(tex_w, tex_h, 3);
  Rng rng(static_cast<std::uint64_t>(seed));
  std::vector<double> phase(8);
  for (double& p : phase) p = rng.Uniform(0, 6.28);
  for (int y = 0; y < tex_h; ++y)
    for (int x = 0; x < tex_w; ++x) {
      double g = 0.55;
      if (y < 100)
        for (int k = 0; k < 8; ++k)
          g += 0.05 * std::sin(0.02 * (k + 1) * x + 0.31 * (k % 3 + 1) * y + phase[k] + 0.5 * std::sin(0.01 * x * (k + 1)));
      for (int c = 0; c < 3; ++c) m.texture.At(x, y, c) = static_cast<std::uint8_t>(std::clamp(255 * g, 0.0, 255.0));
    }
  const auto quad = [&](Vec3f a, Vec3f b, Vec3f c, Vec3f d, Vec2f ta, Vec2f tb, Vec2f tc, Vec2f td) {
    const int base = static_cast<int>(m.vertices.size());
    for (const Vec3f& v : {a, b, c, d}) m.vertices.push_back(v);
    for (const Vec2f& t : {ta, tb, tc, td}) m.uvs.push_back(t);
    m.faces.emplace_back(base, base + 1, base + 2);
    m.faces.emplace_back(base, base + 2, base + 3);
  };
  const Vec2f g0(0.0f, 0.9f), g1(0.1f, 0.9f), g2(0.1f, 0.95f), g3(0.0f, 0.95f);
  // Top (+z): u along x, v along y (rows), in the image convention.
  quad({-L, -W, T}, {L, -W, T}, {L, W, T}, {-L, W, T}, {0, 0}, {1, 0}, {1, 100.0f / tex_h}, {0, 100.0f / tex_h});
  quad({-L, -W, -T}, {-L, W, -T}, {L, W, -T}, {L, -W, -T}, g0, g1, g2, g3);  // bottom
  quad({-L, -W, -T}, {L, -W, -T}, {L, -W, T}, {-L, -W, T}, g0, g1, g2, g3);  // -y
  quad({L, W, -T}, {-L, W, -T}, {-L, W, T}, {L, W, T}, g0, g1, g2, g3);      // +y
  quad({L, -W, -T}, {L, W, -T}, {L, W, T}, {L, -W, T}, g0, g1, g2, g3);      // +x
  quad({-L, W, -T}, {-L, -W, -T}, {-L, -W, T}, {-L, W, T}, g0, g1, g2, g3);  // -x
  return m;
}

// The 640 x 480 camera (f 600 px) of the synthetic captures.
inline Intrinsics TestBoardCamera() {
  Intrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = k.fy = 600;
  k.cx = 319.5;
  k.cy = 239.5;
  return k;
}

// A synthetic RGB-D capture of TexturedBoard at `camera_from_board`: its depth over a floor
// `floor` metres from the camera, its top face's texture in colour, grey 90 elsewhere.
inline RgbdFrame TexturedBoardCapture(const Mesh& board, const Pose& camera_from_board, const Intrinsics& k,
                                      float floor) {
  RgbdFrame f;
  f.intrinsics = k;
  f.depth = RenderMeshDepth(board, camera_from_board, k);
  f.color = ImageU8(k.width, k.height, 3, 90);
  const Pose board_from_camera = camera_from_board.inverse();
  for (int v = 0; v < k.height; ++v)
    for (int u = 0; u < k.width; ++u) {
      float& z = f.depth.At(u, v);
      if (z <= 0) {
        z = floor;
        continue;
      }
      const Vec3d q = board_from_camera * k.Backproject(u, v, z);
      if (std::abs(q.z() - 0.01) > 1e-3) continue;  // a side face
      // The top face's uv layout: u = (x + L) / 2L, v over rows 0..99 of 120.
      const int tx = std::clamp(static_cast<int>((q.x() + 0.15) / 0.3 * 300), 0, 299);
      const int ty = std::clamp(static_cast<int>((q.y() + 0.05) / 0.1 * 100), 0, 99);
      for (int c = 0; c < 3; ++c) f.color.At(u, v, c) = board.texture.At(tx, ty, c);
    }
  return f;
}

}  // namespace pickpose
