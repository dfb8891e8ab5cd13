#include "pickpose/sim/textures.h"

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"

namespace pickpose {
namespace {

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

// Bilinear lookup of an RGB image at continuous pixel coordinates (pixel centres at integers).
void Sample(const ImageU8& img, double x, double y, std::uint8_t* out) {
  x = std::clamp(x, 0.0, img.width - 1.0);
  y = std::clamp(y, 0.0, img.height - 1.0);
  const int x0 = std::min(static_cast<int>(x), img.width - 2 < 0 ? 0 : img.width - 2);
  const int y0 = std::min(static_cast<int>(y), img.height - 2 < 0 ? 0 : img.height - 2);
  const int x1 = std::min(x0 + 1, img.width - 1), y1 = std::min(y0 + 1, img.height - 1);
  const double fx = x - x0, fy = y - y0;
  for (int c = 0; c < 3; ++c) {
    const double v = (1 - fx) * (1 - fy) * img.At(x0, y0, c) + fx * (1 - fy) * img.At(x1, y0, c) +
                     (1 - fx) * fy * img.At(x0, y1, c) + fx * fy * img.At(x1, y1, c);
    out[c] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
  }
}

// Mirror-tiles t into [0, len).
double Mirror(double t, double len) {
  const double period = 2 * len;
  t = std::fmod(t, period);
  if (t < 0) t += period;
  return t < len ? t : period - t;
}

}  // namespace

// Read off the poster (1306 x 720): the seven board photos minus the title banner (y 305-425),
// the subtitle strip (x 250-1055, y 430-480), the green/red knot boxes, the pink crack bars and
// the blue resin-pocket outline, and the dark conveyor belt at the top right.
std::vector<std::array<int, 4>> VsbPosterCleanRegions() {
  return {
      {{60, 15, 365, 200}},   // top left, above the knot boxes
      {{450, 112, 405, 188}}, // top middle, below the knot box
      {{905, 198, 380, 88}},  // top right, below the belt, above the small boxes
      {{15, 440, 230, 128}},  // bottom 1, above the knot box
      {{15, 606, 305, 98}},   // bottom 1, below the knot box
      {{340, 484, 305, 220}}, // bottom 2 (clean board)
      {{664, 484, 122, 180}}, // bottom 3, left of the crack bars
      {{986, 484, 122, 220}}, // bottom 4, left of the resin pocket
      {{1190, 440, 98, 264}}, // bottom 4, right of the resin pocket
  };
}

WoodPhotoLibrary LoadWoodPhotos(const std::string& dir) {
  namespace fs = std::filesystem;
  std::error_code ec;
  Require(fs::is_directory(dir, ec), "--textures ", dir, ": not a folder");
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    const std::string ext = Lower(e.path().extension().string());
    if (ext == ".png" || ext == ".jpg" || ext == ".jpeg") files.push_back(e.path().string());
  }
  Require(!ec, "--textures ", dir, ": cannot list the folder (", ec.message(), ")");
  std::sort(files.begin(), files.end());
  WoodPhotoLibrary lib;
  for (const auto& f : files) {
    ImageU8 img = ReadImageU8(f);  // throws naming the file
    if (img.width < 64 || img.height < 64) continue;
    const int index = static_cast<int>(lib.images.size());
    const bool poster = fs::path(f).filename() == "vsb_wood_boards_poster.png" && img.width == 1306 && img.height == 720;
    if (poster) {
      for (const auto& r : VsbPosterCleanRegions()) lib.regions.push_back({index, r, true});
    } else {
      lib.regions.push_back({index, {{0, 0, img.width, img.height}}, img.height > img.width});
    }
    lib.paths.push_back(f);
    lib.images.push_back(std::move(img));
  }
  Require(!lib.regions.empty(), "--textures ", dir, ": no .png/.jpg image of at least 64 x 64 pixels");
  return lib;
}

WoodPhotoLibrary LoadWoodPhoto(const std::string& path) {
  ImageU8 img = ReadImageU8(path);  // throws naming the file
  Require(img.width >= 64 && img.height >= 64, path, ": a board photo needs at least 64 x 64 pixels, got ", img.width,
          " x ", img.height);
  WoodPhotoLibrary lib;
  lib.regions.push_back({0, {{0, 0, img.width, img.height}}, img.height > img.width});
  lib.paths.push_back(path);
  lib.images.push_back(std::move(img));
  return lib;
}

WoodPhotoLibrary HoldOutFirstRegion(const WoodPhotoLibrary& library, WoodPhotoLibrary* held_out) {
  WoodPhotoLibrary pile = library;
  *held_out = library;
  if (library.regions.size() < 2) return pile;
  held_out->regions.assign(1, library.regions.front());
  pile.regions.erase(pile.regions.begin());
  return pile;
}

ImageU8 PhotoWoodTexture(const Vec3d& size, const PlankAtlas& atlas, const WoodPhotoLibrary& lib, Rng& rng) {
  Require(!lib.regions.empty(), "PhotoWoodTexture: empty texture library");
  const WoodPhotoRegion& region = lib.regions[rng.Below(static_cast<std::uint32_t>(lib.regions.size()))];
  const ImageU8& img = lib.images[region.image];
  const auto& r = region.rect;
  const double along_len = region.grain_vertical ? r[3] : r[2];
  const double across_len = region.grain_vertical ? r[2] : r[3];
  // One scale for the whole plank: the top face's width spans 60-100% of the crop's across side.
  const double face_width_px = atlas.rect[0][3];
  const double scale = across_len * rng.Uniform(0.6, 1.0) / face_width_px;  // source px per texel
  ImageU8 tex(atlas.width, atlas.height, 3, 200);
  std::uint8_t rgb[3];
  for (int f = 0; f < 6; ++f) {
    const auto& fr = atlas.rect[f];
    const double across_needed = fr[3] * scale;
    const double off_across = rng.Uniform(0, std::max(0.0, across_len - across_needed));
    const double off_along = rng.Uniform(0, along_len);
    const bool flip = rng.Below(2) == 1;
    for (int py = fr[1] - 1; py <= fr[1] + fr[3]; ++py) {
      for (int px = fr[0] - 1; px <= fr[0] + fr[2]; ++px) {
        if (!tex.Contains(px, py)) continue;
        const double s = std::clamp(px + 0.5 - fr[0], 0.0, static_cast<double>(fr[2]));
        const double t = std::clamp(py + 0.5 - fr[1], 0.0, static_cast<double>(fr[3]));
        const double along = Mirror(off_along + (flip ? -s : s) * scale, along_len);
        const double across = std::min(off_across + t * scale, across_len - 1e-6);
        const double x = region.grain_vertical ? r[0] + across : r[0] + along;
        const double y = region.grain_vertical ? r[1] + along : r[1] + across;
        Sample(img, x - 0.5, y - 0.5, rgb);
        for (int c = 0; c < 3; ++c) tex.At(px, py, c) = rgb[c];
      }
    }
  }
  return tex;
}

Plank MakePhotoPlank(const PlankOptions& plank, const WoodPhotoLibrary& library, Rng& rng) {
  Plank p = MakeUntexturedPlank(SamplePlankSize(plank, rng), plank.pixels_per_metre);
  p.mesh.texture = PhotoWoodTexture(p.size, p.atlas, library, rng);
  return p;
}

}  // namespace pickpose
