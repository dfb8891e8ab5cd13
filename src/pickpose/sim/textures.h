// pickpose/sim/textures.h: plank textures cropped from photos of real boards (`--textures DIR`).
//
// Every image of DIR (.png, .jpg, .jpeg; sorted by file name) whose sides are both >= 64 px is a
// source; its grain is taken to run along its longer side. The VSB wood-defect poster
// (vsb_wood_boards_poster.png, 1306 x 720: board photos under a title banner and coloured defect
// boxes) is recognised by name and size, and only its clean rectangles (VsbPosterCleanRegions)
// are used, with vertical grain. A plank's atlas (content.h) is filled face by face from random
// crops of one source, scaled so that the crop's across-grain side spans the face and mirrored
// along the grain when the crop is shorter than the face.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "pickpose/core/random.h"
#include "pickpose/core/types.h"
#include "pickpose/sim/content.h"

namespace pickpose {

struct WoodPhotoRegion {
  int image = 0;                 // index into WoodPhotoLibrary::images
  std::array<int, 4> rect{};     // x, y, width, height in pixels
  bool grain_vertical = false;   // grain along the rectangle's y axis
};

struct WoodPhotoLibrary {
  std::vector<std::string> paths;
  std::vector<ImageU8> images;   // RGB
  std::vector<WoodPhotoRegion> regions;
};

// Clean (annotation- and banner-free) wood rectangles of the VSB poster, in its pixels.
std::vector<std::array<int, 4>> VsbPosterCleanRegions();

// Throws Error when DIR is not a folder, an image cannot be read, or no usable image is found.
WoodPhotoLibrary LoadWoodPhotos(const std::string& dir);
// One board photo as a library of one region (the whole image; grain along its longer side).
// Throws Error naming the file when it is unreadable or smaller than 64 x 64 pixels.
WoodPhotoLibrary LoadWoodPhoto(const std::string& path);
// Splits a library of several regions into the first region (the model's board) and the rest
// (the pile's boards), so that the model's texture is never a pile board's. A library of one
// region is returned whole as the pile's and `held_out` gets the same region.
WoodPhotoLibrary HoldOutFirstRegion(const WoodPhotoLibrary& library, WoodPhotoLibrary* held_out);

// Fills the atlas of a plank of `size` from one randomly chosen region of the library.
ImageU8 PhotoWoodTexture(const Vec3d& size, const PlankAtlas& atlas, const WoodPhotoLibrary& library, Rng& rng);
Plank MakePhotoPlank(const PlankOptions& plank, const WoodPhotoLibrary& library, Rng& rng);

}  // namespace pickpose
