// pickpose/keypoints/training_data.cpp: samples for the keypoint network (training_data.h).
#include "pickpose/keypoints/training_data.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"

namespace pickpose {

std::string KeypointDataOptions::Check() const {
  if (min_visible_pixels < 1) return "min_visible_pixels must be at least 1";
  if (!(pad_min >= 1 && pad_max >= pad_min && pad_max < 5)) return "pad_min and pad_max must satisfy 1 <= pad_min <= pad_max < 5";
  if (!(shift >= 0 && shift < 0.5)) return "shift must be in [0, 0.5)";
  if (!(frame_fraction >= 0 && frame_fraction <= 10)) return "frame_fraction must be in [0, 10]";
  if (!(frame_scale > 0 && frame_scale <= 1)) return "frame_scale must be in (0, 1]";
  if (!(frame_scale_jitter >= 1 && frame_scale_jitter < 4)) return "frame_scale_jitter must be in [1, 4)";
  if (!(noise_max >= 0 && blur_probability >= 0 && blur_probability <= 1)) return "noise_max >= 0, blur_probability in [0, 1]";
  if (max_images < 0) return "max_images must be >= 0";
  return "";
}

void WindowTargets(const ImageU8& labels, const std::vector<std::vector<Vec2d>>& keypoints_px, const CropWindow& grid,
                   std::vector<std::uint8_t>& mask, std::vector<float>& vectors) {
  const int K = keypoints_px.empty() ? 0 : static_cast<int>(keypoints_px[0].size());
  const std::size_t n = static_cast<std::size_t>(grid.width) * grid.height;
  mask.assign(n, 0);
  vectors.assign(2 * static_cast<std::size_t>(K) * n, 0.0f);
  for (int j = 0; j < grid.height; ++j) {
    for (int i = 0; i < grid.width; ++i) {
      const Vec2d p = FromWindow(grid, Vec2d(i, j));
      const int u = static_cast<int>(std::lround(p.x())), v = static_cast<int>(std::lround(p.y()));
      if (!labels.Contains(u, v)) continue;
      const int label = labels.At(u, v);
      if (label == 0 || label > static_cast<int>(keypoints_px.size())) continue;
      const std::size_t o = static_cast<std::size_t>(j) * grid.width + i;
      mask[o] = 1;
      const auto& kp = keypoints_px[static_cast<std::size_t>(label - 1)];
      for (int k = 0; k < K; ++k) {
        const Vec2d d = kp[static_cast<std::size_t>(k)] - p;  // Eq. 1
        const double norm = d.norm();
        if (norm < 1e-9) continue;
        vectors[(2 * static_cast<std::size_t>(k)) * n + o] = static_cast<float>(d.x() / norm);
        vectors[(2 * static_cast<std::size_t>(k) + 1) * n + o] = static_cast<float>(d.y() / norm);
      }
    }
  }
}

void AugmentColour(std::vector<float>& img, int width, int height, const KeypointDataOptions& o, std::uint64_t stream) {
  Rng rng = Rng::ForItem(0x6b70617567ULL, stream);
  const std::size_t n = static_cast<std::size_t>(width) * height;
  float* ch[3] = {img.data(), img.data() + n, img.data() + 2 * n};
  // Hue: rotation about the grey axis (1, 1, 1) / sqrt(3) by angle a (Rodrigues), with saturation scaling.
  const double a = rng.Uniform(-o.hue, o.hue), sat = 1 + rng.Uniform(-o.saturation, o.saturation);
  const double c = std::cos(a), s = std::sin(a), t = (1 - c) / 3, r = s / std::sqrt(3.0);
  double M[3][3] = {{c + t, t - r, t + r}, {t + r, c + t, t - r}, {t - r, t + r, c + t}};
  // Saturation: blend with grey, M' = g + sat * (M - g), g = averaging matrix.
  for (auto& row : M)
    for (double& m : row) m = 1.0 / 3 + sat * (m - 1.0 / 3);
  double gain[3];
  for (double& g : gain) g = 1 + rng.Uniform(-o.gain, o.gain);
  const double contrast = 1 + rng.Uniform(-o.contrast, o.contrast), bright = rng.Uniform(-o.brightness, o.brightness);
  const double sigma = rng.Uniform(0, o.noise_max);
  double mean = 0;
  for (std::size_t i = 0; i < n; ++i) mean += (ch[0][i] + ch[1][i] + ch[2][i]) / 3;
  mean /= static_cast<double>(std::max<std::size_t>(n, 1));
  for (std::size_t i = 0; i < n; ++i) {
    const double x[3] = {ch[0][i], ch[1][i], ch[2][i]};
    for (int k = 0; k < 3; ++k) {
      double y = M[k][0] * x[0] + M[k][1] * x[1] + M[k][2] * x[2];
      y = (y * gain[k] - mean) * contrast + mean + bright;
      if (sigma > 0) y += sigma * rng.Normal();
      ch[k][i] = static_cast<float>(std::clamp(y, 0.0, 1.0));
    }
  }
  if (rng.Uniform() < o.blur_probability) {
    std::vector<float> tmp(n);
    for (int k = 0; k < 3; ++k) {
      for (int v = 0; v < height; ++v)
        for (int u = 0; u < width; ++u) {
          float sum = 0;
          int cnt = 0;
          for (int dv = -1; dv <= 1; ++dv)
            for (int du = -1; du <= 1; ++du) {
              const int uu = u + du, vv = v + dv;
              if (uu < 0 || vv < 0 || uu >= width || vv >= height) continue;
              sum += ch[k][static_cast<std::size_t>(vv) * width + uu];
              ++cnt;
            }
          tmp[static_cast<std::size_t>(v) * width + u] = sum / cnt;
        }
      std::copy(tmp.begin(), tmp.end(), ch[k]);
    }
  }
}

KeypointTrainingSet KeypointTrainingSet::Open(const std::string& dir, int obj_id, const KeypointSet& keypoints,
                                              const KeypointDataOptions& options, int crop_size) {
  RequireValid(options, "keypoint training data options");
  Require(crop_size >= 16 && crop_size % 8 == 0, "keypoint training data: crop size ", crop_size);
  KeypointTrainingSet set;
  set.options_ = options;
  set.size_ = crop_size;
  set.K_ = static_cast<int>(keypoints.points.size());
  const BopDataset dataset = BopDataset::Open(dir, options.split);
  int read = 0;
  for (const BopImage& image : dataset.images()) {
    if (options.max_images > 0 && read >= options.max_images) break;
    if (image.rgb_path.empty()) continue;
    std::vector<int> gts;
    for (std::size_t g = 0; g < image.gt.size(); ++g)
      if (image.gt[g].obj_id == obj_id && !image.MaskPath(static_cast<int>(g), true).empty()) gts.push_back(static_cast<int>(g));
    Frame f;
    f.rgb = ReadImageU8(image.rgb_path);
    Require(f.rgb.channels == 3, image.rgb_path, ": not an RGB image");
    f.labels = ImageU8(f.rgb.width, f.rgb.height, 1);
    ++read;
    for (int g : gts) {
      const ImageU8 m = dataset.LoadMask(image, g, true);
      Require(m.width == f.rgb.width && m.height == f.rgb.height, image.MaskPath(g, true), ": mask size differs from the image");
      const int label = static_cast<int>(f.keypoints_px.size()) + 1;
      Require(label < 255, image.scene_dir, ": more than 254 instances of obj ", obj_id);
      int count = 0, x0 = m.width, y0 = m.height, x1 = -1, y1 = -1;
      for (int v = 0; v < m.height; ++v)
        for (int u = 0; u < m.width; ++u)
          if (m.At(u, v)) {
            f.labels.At(u, v) = static_cast<std::uint8_t>(label);
            ++count;
            x0 = std::min(x0, u); x1 = std::max(x1, u); y0 = std::min(y0, v); y1 = std::max(y1, v);
          }
      std::vector<Vec2d> kp;
      for (const Vec3f& p : keypoints.points)
        kp.push_back(image.intrinsics.Project(image.gt[static_cast<std::size_t>(g)].camera_from_object * p.cast<double>()));
      f.keypoints_px.push_back(kp);
      if (count >= options.min_visible_pixels) {
        Instance inst;
        inst.frame = static_cast<int>(set.frames_.size());
        inst.label = label;
        inst.box = {static_cast<double>(x0), static_cast<double>(y0), static_cast<double>(x1 - x0 + 1), static_cast<double>(y1 - y0 + 1)};
        set.instances_.push_back(inst);
      }
    }
    set.frames_.push_back(std::move(f));
  }
  Require(!set.instances_.empty(), dir, ": no image of split '", options.split, "' shows obj ", obj_id,
          " with at least ", options.min_visible_pixels, " visible pixels (rgb and mask_visib needed)");
  return set;
}

int KeypointTrainingSet::frames() const {
  return static_cast<int>(std::lround(options_.frame_fraction * static_cast<double>(instances_.size())));
}

KeypointTrainingData KeypointTrainingSet::Data() const {
  KeypointTrainingData d;
  d.count = crops() + frames();
  d.size = size_;
  d.make = [this](std::uint64_t stream, int index, KeypointSample& s) { Make(stream, index, s); };
  return d;
}

void KeypointTrainingSet::Make(std::uint64_t stream, int index, KeypointSample& sample) const {
  Rng rng = Rng::ForItem(0x6b7064617461ULL, stream);
  const int S = size_;
  CropWindow window;
  const Frame* frame = nullptr;
  if (index < crops()) {
    const Instance& inst = instances_[static_cast<std::size_t>(index)];
    frame = &frames_[static_cast<std::size_t>(inst.frame)];
    const double side = std::max(inst.box[2], inst.box[3]);
    std::array<double, 4> box = inst.box;
    box[0] += rng.Uniform(-options_.shift, options_.shift) * side * options_.pad_max;
    box[1] += rng.Uniform(-options_.shift, options_.shift) * side * options_.pad_max;
    window = SquareWindowAround(box, rng.Uniform(options_.pad_min, options_.pad_max), S);
  } else {
    const int f = (index - crops()) % static_cast<int>(frames_.size());
    frame = &frames_[static_cast<std::size_t>(f)];
    const double j = std::log(options_.frame_scale_jitter);
    window.scale = options_.frame_scale * std::exp(rng.Uniform(-j, j));
    window.width = window.height = S;
    const double span = S / window.scale;  // full-frame pixels the window covers
    double cx = rng.Uniform(0, frame->rgb.width), cy = rng.Uniform(0, frame->rgb.height);
    if (!frame->keypoints_px.empty() && rng.Uniform() < 0.5) {  // near an instance (its centre keypoint)
      const auto& kp = frame->keypoints_px[rng.Below(static_cast<std::uint32_t>(frame->keypoints_px.size()))];
      cx = kp.back().x() + rng.Uniform(-0.35, 0.35) * span;
      cy = kp.back().y() + rng.Uniform(-0.35, 0.35) * span;
    }
    window.x0 = cx - span / 2;
    window.y0 = cy - span / 2;
  }
  sample.image = SampleWindow(frame->rgb, window);
  AugmentColour(sample.image, S, S, options_, stream);
  WindowTargets(frame->labels, frame->keypoints_px, HalfWindow(window), sample.mask, sample.vectors);
  if (frame->keypoints_px.empty()) sample.vectors.assign(2 * static_cast<std::size_t>(K_) * (S / 2) * (S / 2), 0.0f);
}

}  // namespace pickpose
