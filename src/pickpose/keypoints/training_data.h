// pickpose/keypoints/training_data.h: training samples for the keypoint network (network.h)
// from a BOP dataset with masks, e.g. one `pickpose sim objects --clutter N` wrote.
//
// Two kinds of samples, both a CropWindow (crop.h) of a frame resampled to S x S:
//  - crops: for every annotated instance of the object with enough visible pixels, a square
//    window around its visible bbox (bbox_visib), its side pad in [pad_min, pad_max] times the
//    box's longer side and its centre shifted by up to `shift` of the side: what the second
//    pass sees;
//  - frames: the whole frame downscaled by about frame_scale (x / jitter .. x jitter), a random
//    S x S window of it, half of them centred near an instance: what the coarse pass sees.
// Targets on the output grid (HalfWindow): the object's visible mask (mask_visib, every
// instance of the object) and, at each object pixel p, the unit vector of Eq. 1 towards each
// projected keypoint of the instance p belongs to (the GT pose projected with the frame's
// intrinsics; direction is unchanged by the window's shift and scale).
// Colour augmentation on the input: brightness, contrast, saturation, hue (a rotation about the
// grey axis), per-channel gain, Gaussian noise and sometimes a 3 x 3 blur.
// Frames and label maps are decoded once and kept in memory (about 1.2 MB per 640 x 480 frame).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/keypoints/crop.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/network.h"

namespace pickpose {

struct KeypointDataOptions {
  std::string split = "train";   // the dataset's split folder
  int min_visible_pixels = 200;  // instances with fewer visible pixels give no crop sample
  double pad_min = 1.1, pad_max = 1.7;  // crop side / longer side of the visible box
  double shift = 0.15;           // crop centre shift, fraction of the side (each axis, uniform)
  double frame_fraction = 1.0;   // frame samples per crop sample (the shipped cat: 1.0)
  double frame_scale = 0.25;     // the coarse pass's downscale
  double frame_scale_jitter = 1.3;  // frame samples scale in [frame_scale / j, frame_scale * j]
  double brightness = 0.15, contrast = 0.35, saturation = 0.4, hue = 0.3, gain = 0.1;  // jitter amplitudes
  double noise_max = 0.04;       // Gaussian noise sigma drawn in [0, noise_max] (intensity in [0, 1])
  double blur_probability = 0.3; // a 3 x 3 box blur
  int max_images = 0;            // read at most this many images (0: all)

  template <class V> void Visit(V& v) {
    v("split", split, "-", "split folder of the dataset");
    v("min_visible_pixels", min_visible_pixels, "pixels", "instances with fewer visible pixels give no crop sample");
    v("pad_min", pad_min, "1", "smallest crop side over the visible box's longer side");
    v("pad_max", pad_max, "1", "largest crop side over the visible box's longer side");
    v("shift", shift, "1", "crop centre shift as a fraction of the side");
    v("frame_fraction", frame_fraction, "1", "downscaled-frame samples per crop sample");
    v("frame_scale", frame_scale, "1", "downscale of the coarse pass's frames");
    v("frame_scale_jitter", frame_scale_jitter, "1", "frame samples are scaled within this factor of frame_scale");
    v("brightness", brightness, "1", "brightness offset amplitude");
    v("contrast", contrast, "1", "contrast factor amplitude");
    v("saturation", saturation, "1", "saturation factor amplitude");
    v("hue", hue, "rad", "hue rotation amplitude");
    v("gain", gain, "1", "per-channel gain amplitude");
    v("noise_max", noise_max, "1", "largest Gaussian noise sigma");
    v("blur_probability", blur_probability, "1", "probability of a 3 x 3 blur");
    v("max_images", max_images, "count", "images read at most (0: all)");
  }
  std::string Check() const;
};

// The Eq. 1 targets of one window: the mask and vectors on `grid` (a window's output grid) from
// a label map (0: background, i + 1: instance i) and each instance's projected keypoints
// (full-frame pixels). Nearest-pixel lookup of the label map. Layout as KeypointSample.
void WindowTargets(const ImageU8& labels, const std::vector<std::vector<Vec2d>>& keypoints_px, const CropWindow& grid,
                   std::vector<std::uint8_t>& mask, std::vector<float>& vectors);

// Colour augmentation of a planar 3 x n image in [0, 1] (width w for the blur), in place.
void AugmentColour(std::vector<float>& image, int width, int height, const KeypointDataOptions& options, std::uint64_t stream);

class KeypointTrainingSet {
 public:
  // Reads every image of `split` with rgb and mask_visib and the instances of obj_id.
  // Throws Error naming the dataset when nothing is usable.
  static KeypointTrainingSet Open(const std::string& dataset_dir, int obj_id, const KeypointSet& keypoints,
                                  const KeypointDataOptions& options, int crop_size);
  int crops() const { return static_cast<int>(instances_.size()); }
  int frames() const;
  int images() const { return static_cast<int>(frames_.size()); }
  // The training data for KeypointNetwork::Train (crops first, then frames).
  KeypointTrainingData Data() const;
  void Make(std::uint64_t stream, int index, KeypointSample& sample) const;

 private:
  struct Frame {
    ImageU8 rgb, labels;
    std::vector<std::vector<Vec2d>> keypoints_px;  // per instance of the object
  };
  struct Instance {
    int frame = 0, label = 0;
    std::array<double, 4> box{};
  };
  KeypointDataOptions options_;
  int size_ = 128, K_ = 9;
  std::vector<Frame> frames_;
  std::vector<Instance> instances_;
};

}  // namespace pickpose
