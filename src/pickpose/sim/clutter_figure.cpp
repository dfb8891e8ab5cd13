// clutter_figure: a picture of RGB-D frames for docs/simulator.md, one row per frame (colour,
// depth coloured near red to far blue, black = no measurement), downscaled.
//   clutter_figure OUT.png SCALE RGB DEPTH DEPTH_SCALE [RGB DEPTH DEPTH_SCALE ...]
// DEPTH_SCALE: mm per depth unit (BOP). Depth colours span the 2nd to 98th percentile of each frame.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "pickpose/io/image_io.h"

namespace {

using pickpose::ImageF;
using pickpose::ImageU8;

ImageU8 ColourDepth(const ImageF& depth) {
  std::vector<float> valid;
  for (float z : depth.data)
    if (z > 0) valid.push_back(z);
  float lo = 0, hi = 1;
  if (!valid.empty()) {
    std::sort(valid.begin(), valid.end());
    lo = valid[valid.size() * 2 / 100];
    hi = std::max(lo + 1e-3f, valid[valid.size() * 98 / 100]);
  }
  ImageU8 out(depth.width, depth.height, 3, 0);
  for (int v = 0; v < depth.height; ++v)
    for (int u = 0; u < depth.width; ++u) {
      const float z = depth.At(u, v);
      if (z <= 0) continue;
      const double t = std::clamp((z - lo) / (hi - lo), 0.0f, 1.0f);
      // red (near) -> yellow -> green -> cyan -> blue (far)
      const double h = 4 * t;
      const int k = std::min(3, static_cast<int>(h));
      const double f = h - k;
      double r = 0, g = 0, b = 0;
      if (k == 0) r = 1, g = f;
      else if (k == 1) r = 1 - f, g = 1;
      else if (k == 2) g = 1, b = f;
      else g = 1 - f, b = 1;
      out.At(u, v, 0) = static_cast<std::uint8_t>(255 * r);
      out.At(u, v, 1) = static_cast<std::uint8_t>(255 * g);
      out.At(u, v, 2) = static_cast<std::uint8_t>(255 * b);
    }
  return out;
}

// Box-filter downscale by an integer factor.
ImageU8 Down(const ImageU8& im, int f) {
  ImageU8 out(im.width / f, im.height / f, 3, 0);
  for (int v = 0; v < out.height; ++v)
    for (int u = 0; u < out.width; ++u)
      for (int c = 0; c < 3; ++c) {
        int sum = 0;
        for (int dv = 0; dv < f; ++dv)
          for (int du = 0; du < f; ++du) sum += im.At(u * f + du, v * f + dv, c);
        out.At(u, v, c) = static_cast<std::uint8_t>(sum / (f * f));
      }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 6 || (argc - 3) % 3 != 0) {
    std::fprintf(stderr, "usage: clutter_figure OUT.png SCALE RGB DEPTH DEPTH_SCALE [RGB DEPTH DEPTH_SCALE ...]\n");
    return 2;
  }
  try {
    const int f = std::max(1, std::atoi(argv[2]));
    std::vector<ImageU8> tiles;
    int width = 0, height = 0;
    const int gap = 4;
    std::vector<std::pair<ImageU8, ImageU8>> rows;
    for (int i = 3; i + 2 < argc; i += 3) {
      ImageU8 rgb = pickpose::ReadImageU8(argv[i]);
      const ImageF depth = pickpose::DepthFromRaw(pickpose::ReadImageU16(argv[i + 1]), std::atof(argv[i + 2]));
      rows.emplace_back(Down(rgb, f), Down(ColourDepth(depth), f));
      width = std::max(width, rows.back().first.width + gap + rows.back().second.width);
      height += rows.back().first.height + (rows.size() > 1 ? gap : 0);
    }
    ImageU8 out(width, height, 3, 255);
    int y = 0;
    for (const auto& [a, b] : rows) {
      for (int v = 0; v < a.height; ++v)
        for (int u = 0; u < a.width; ++u)
          for (int c = 0; c < 3; ++c) out.At(u, y + v, c) = a.At(u, v, c);
      for (int v = 0; v < b.height && y + v < height; ++v)
        for (int u = 0; u < b.width; ++u)
          for (int c = 0; c < 3; ++c) out.At(a.width + gap + u, y + v, c) = b.At(u, v, c);
      y += a.height + gap;
    }
    pickpose::WritePng(argv[1], out);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "clutter_figure: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
