// pickpose/keypoints/crop.h: the image windows the keypoint network sees (docs/keypoints.md,
// "Finding the crop"), and how intrinsics follow a window.
//
// A CropWindow maps a full frame to a width x height grid by a shift and one scale:
//   pixel (i, j) of the window  <->  full-frame point (x0 + i / scale, y0 + j / scale)
// (pixel centres at integers, OpenCV). Projection commutes with it: a camera point projected
// with CropIntrinsics(full, w) lands at ToWindow(w, full.Project(p)), exactly, because
//   u' = (u - x0) s = s fx X / Z + s (cx - x0),   so fx' = s fx, cx' = s (cx - x0)   (and y alike).
// The unit vectors of Eq. 1 are unchanged by a shift and a uniform scale, so a vector field
// predicted in a window votes in the window's intrinsics with no correction.
// The network's output grid is the input window at half resolution (output pixel j covers input
// pixels 2j and 2j + 1): HalfWindow(w) = {x0 + 0.5 / s, y0 + 0.5 / s, s / 2}.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pickpose/core/types.h"

namespace pickpose {

struct CropWindow {
  double x0 = 0, y0 = 0;  // full-frame point of the window's pixel (0, 0), pixels
  double scale = 1;       // window pixels per full-frame pixel (> 0)
  int width = 0, height = 0;  // window size, pixels
  std::string Check() const;
};

// The window's camera: fx' = s fx, fy' = s fy, cx' = s (cx - x0), cy' = s (cy - y0), the window's size.
Intrinsics CropIntrinsics(const Intrinsics& full, const CropWindow& window);
// Full-frame pixel -> window pixel, and back.
Vec2d ToWindow(const CropWindow& window, const Vec2d& full_px);
Vec2d FromWindow(const CropWindow& window, const Vec2d& window_px);
// The network's output grid for input `window` (half resolution; width and height halved).
CropWindow HalfWindow(const CropWindow& window);

// The whole frame scaled by `scale` (pixel i covers full pixels [i / s, (i + 1) / s)), its size
// rounded up to a multiple of `multiple` (the extra rows and columns lie outside the frame).
CropWindow ScaledFrameWindow(int frame_width, int frame_height, double scale, int multiple);
// A square size x size window centred on the box (x, y, w, h in full-frame pixels, as BOP's
// bbox_visib: pixels x..x+w-1), its side `pad` times the box's longer side (at least min_side px).
CropWindow SquareWindowAround(const std::array<double, 4>& box, double pad, int size, double min_side = 16);

// The window's pixels sampled from an RGB image: 3 x height x width floats in [0, 1] (planar,
// channel-major, R G B). Each window pixel averages n x n bilinear samples spread over its
// footprint (n = ceil(1 / scale), at most 4; 1 when enlarging), so a downscaled frame is not
// aliased; points outside the image read 0 (black). Throws Error for a non-RGB image.
std::vector<float> SampleWindow(const ImageU8& rgb, const CropWindow& window);

// The largest 4-connected blob of non-zero pixels: its pixel count and bounding box
// (x, y, w, h, pixels). pixels = 0 (and the box zeros) for an empty mask.
struct Blob {
  int pixels = 0;
  std::array<int, 4> box{{0, 0, 0, 0}};
};
Blob LargestBlob(const ImageU8& mask);
// The mask with only the largest blob kept (255), everything else 0.
ImageU8 KeepLargestBlob(const ImageU8& mask);

}  // namespace pickpose
