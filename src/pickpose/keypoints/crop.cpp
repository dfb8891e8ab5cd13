// pickpose/keypoints/crop.cpp: windows, their intrinsics and sampling (crop.h).
#include "pickpose/keypoints/crop.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"

namespace pickpose {

std::string CropWindow::Check() const {
  if (!(std::isfinite(x0) && std::isfinite(y0))) return "the window origin is not finite";
  if (!(scale > 0 && std::isfinite(scale))) return "the window scale must be positive and finite";
  if (width < 1 || height < 1 || width > 16384 || height > 16384) return "the window size must be in [1, 16384]";
  return "";
}

Intrinsics CropIntrinsics(const Intrinsics& full, const CropWindow& w) {
  Intrinsics k;
  k.width = w.width;
  k.height = w.height;
  k.fx = w.scale * full.fx;
  k.fy = w.scale * full.fy;
  k.cx = w.scale * (full.cx - w.x0);
  k.cy = w.scale * (full.cy - w.y0);
  return k;
}

Vec2d ToWindow(const CropWindow& w, const Vec2d& p) { return {(p.x() - w.x0) * w.scale, (p.y() - w.y0) * w.scale}; }
Vec2d FromWindow(const CropWindow& w, const Vec2d& q) { return {w.x0 + q.x() / w.scale, w.y0 + q.y() / w.scale}; }

CropWindow HalfWindow(const CropWindow& w) {
  CropWindow h;
  h.x0 = w.x0 + 0.5 / w.scale;
  h.y0 = w.y0 + 0.5 / w.scale;
  h.scale = w.scale / 2;
  h.width = w.width / 2;
  h.height = w.height / 2;
  return h;
}

CropWindow ScaledFrameWindow(int frame_width, int frame_height, double scale, int multiple) {
  Require(frame_width > 0 && frame_height > 0 && scale > 0 && multiple > 0, "ScaledFrameWindow: bad arguments");
  CropWindow w;
  w.scale = scale;
  // Window pixel i is centred on full-frame pixels [i / s, (i + 1) / s) whose centre is (i + 0.5) / s - 0.5.
  w.x0 = w.y0 = 0.5 / scale - 0.5;
  const auto round_up = [&](double v) { return (static_cast<int>(std::ceil(v - 1e-9)) + multiple - 1) / multiple * multiple; };
  w.width = round_up(frame_width * scale);
  w.height = round_up(frame_height * scale);
  return w;
}

CropWindow SquareWindowAround(const std::array<double, 4>& box, double pad, int size, double min_side) {
  Require(size > 0 && pad > 0, "SquareWindowAround: bad arguments");
  const double cx = box[0] + (box[2] - 1) / 2, cy = box[1] + (box[3] - 1) / 2;
  const double side = std::max(min_side, pad * std::max(box[2], box[3]));
  CropWindow w;
  w.scale = size / side;
  w.width = w.height = size;
  // Centre of the window (pixel (size - 1) / 2) on the box's centre.
  w.x0 = cx - (size - 1) / (2 * w.scale);
  w.y0 = cy - (size - 1) / (2 * w.scale);
  return w;
}

std::vector<float> SampleWindow(const ImageU8& rgb, const CropWindow& w) {
  Require(rgb.channels == 3 && !rgb.Empty(), "SampleWindow: needs an RGB image, got ", rgb.channels, " channels");
  const std::string problem = w.Check();
  Require(problem.empty(), "SampleWindow: ", problem);
  const int n = std::clamp(static_cast<int>(std::ceil(1 / w.scale - 1e-9)), 1, 4);
  const std::size_t plane = static_cast<std::size_t>(w.width) * w.height;
  std::vector<float> out(3 * plane, 0.0f);
  const int W = rgb.width, H = rgb.height;
  const float inv = 1.0f / (255.0f * n * n);
  for (int j = 0; j < w.height; ++j) {
    for (int i = 0; i < w.width; ++i) {
      float acc[3] = {0, 0, 0};
      for (int b = 0; b < n; ++b) {
        const double y = w.y0 + (j + ((b + 0.5) / n - 0.5)) / w.scale;
        for (int a = 0; a < n; ++a) {
          const double x = w.x0 + (i + ((a + 0.5) / n - 0.5)) / w.scale;
          const int u0 = static_cast<int>(std::floor(x)), v0 = static_cast<int>(std::floor(y));
          const float fx = static_cast<float>(x - u0), fy = static_cast<float>(y - v0);
          for (int dv = 0; dv < 2; ++dv) {
            const int v = v0 + dv;
            if (v < 0 || v >= H) continue;
            const float wy = dv ? fy : 1 - fy;
            for (int du = 0; du < 2; ++du) {
              const int u = u0 + du;
              if (u < 0 || u >= W) continue;
              const float wt = wy * (du ? fx : 1 - fx);
              if (wt == 0) continue;
              const std::uint8_t* px = &rgb.data[(static_cast<std::size_t>(v) * W + u) * 3];
              acc[0] += wt * px[0];
              acc[1] += wt * px[1];
              acc[2] += wt * px[2];
            }
          }
        }
      }
      const std::size_t o = static_cast<std::size_t>(j) * w.width + i;
      out[o] = acc[0] * inv;
      out[plane + o] = acc[1] * inv;
      out[2 * plane + o] = acc[2] * inv;
    }
  }
  return out;
}

namespace {
// Labels 4-connected blobs (label 0: background); returns the label of the largest and its blob.
int LabelLargest(const ImageU8& mask, std::vector<int>& labels, Blob& best) {
  const int W = mask.width, H = mask.height;
  labels.assign(static_cast<std::size_t>(W) * H, 0);
  int next = 0, best_label = 0;
  std::vector<int> stack;
  for (int start = 0; start < W * H; ++start) {
    if (labels[start] || !mask.data[static_cast<std::size_t>(start) * mask.channels]) continue;
    const int label = ++next;
    int count = 0, x0 = W, y0 = H, x1 = -1, y1 = -1;
    stack.assign(1, start);
    labels[start] = label;
    while (!stack.empty()) {
      const int p = stack.back();
      stack.pop_back();
      const int u = p % W, v = p / W;
      ++count;
      x0 = std::min(x0, u); x1 = std::max(x1, u); y0 = std::min(y0, v); y1 = std::max(y1, v);
      const int nb[4][2] = {{u - 1, v}, {u + 1, v}, {u, v - 1}, {u, v + 1}};
      for (const auto& q : nb) {
        if (q[0] < 0 || q[1] < 0 || q[0] >= W || q[1] >= H) continue;
        const int k = q[1] * W + q[0];
        if (labels[k] || !mask.data[static_cast<std::size_t>(k) * mask.channels]) continue;
        labels[k] = label;
        stack.push_back(k);
      }
    }
    if (count > best.pixels) {
      best.pixels = count;
      best.box = {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
      best_label = label;
    }
  }
  return best_label;
}
}  // namespace

Blob LargestBlob(const ImageU8& mask) {
  std::vector<int> labels;
  Blob best;
  LabelLargest(mask, labels, best);
  return best;
}

ImageU8 KeepLargestBlob(const ImageU8& mask) {
  std::vector<int> labels;
  Blob best;
  const int label = LabelLargest(mask, labels, best);
  ImageU8 out(mask.width, mask.height, 1);
  for (std::size_t i = 0; i < labels.size(); ++i) out.data[i] = (label && labels[i] == label) ? 255 : 0;
  return out;
}

}  // namespace pickpose
