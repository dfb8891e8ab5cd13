#include "pickpose/sim/textures.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "pickpose/core/error.h"
#include "pickpose/io/image_io.h"

namespace pickpose {
namespace {

const std::string kWood = PICKPOSE_SHARED_DATA "/wood";

TEST(Textures, PosterRegionsAreCleanWood) {
  const std::string poster = kWood + "/vsb_wood_boards_poster.png";
  if (!std::filesystem::exists(poster)) GTEST_SKIP() << poster << " absent";
  const ImageU8 img = ReadImageU8(poster);
  ASSERT_EQ(img.width, 1306);
  ASSERT_EQ(img.height, 720);
  for (const auto& r : VsbPosterCleanRegions()) {
    ASSERT_GE(r[0], 0);
    ASSERT_LE(r[0] + r[2], img.width);
    ASSERT_LE(r[1] + r[3], img.height);
    int bad = 0;
    for (int v = r[1]; v < r[1] + r[3]; ++v)
      for (int u = r[0]; u < r[0] + r[2]; ++u) {
        const int R = img.At(u, v, 0), G = img.At(u, v, 1), B = img.At(u, v, 2);
        // Wood is warm (R >= G >= B roughly) and not dark; annotations are saturated green,
        // red, pink or blue, the banner is white/black, the belt is dark grey.
        const bool annotation = G > R + 20 || B > G + 25 || (R > 200 && G < 120) || R < 90;
        const bool white = R > 250 && G > 250 && B > 250;
        if (annotation || white) ++bad;
      }
    EXPECT_LT(bad, 0.002 * r[2] * r[3]) << "region " << r[0] << "," << r[1] << " has " << bad << " non-wood pixels";
  }
}

TEST(Textures, PlanksFromThePosterAreDeterministic) {
  if (!std::filesystem::exists(kWood + "/vsb_wood_boards_poster.png")) GTEST_SKIP() << kWood << " absent";
  const WoodPhotoLibrary lib = LoadWoodPhotos(kWood);
  EXPECT_EQ(lib.regions.size(), VsbPosterCleanRegions().size());
  Rng a(1), b(1);
  const Plank pa = MakePhotoPlank(PlankOptions{}, lib, a), pb = MakePhotoPlank(PlankOptions{}, lib, b);
  EXPECT_EQ(pa.mesh.texture.data, pb.mesh.texture.data);
  ASSERT_TRUE(pa.mesh.HasTexture());
  // Every texel of the top face comes from wood (warm, not white).
  const PlankAtlas atlas = MakePlankAtlas(pa.size, PlankOptions{}.pixels_per_metre);
  const auto& r = atlas.rect[0];
  for (int v = r[1]; v < r[1] + r[3]; v += 7)
    for (int u = r[0]; u < r[0] + r[2]; u += 7) {
      EXPECT_GE(pa.mesh.texture.At(u, v, 0) + 25, pa.mesh.texture.At(u, v, 2));
    }
}

TEST(Textures, MissingOrEmptyFolderThrows) {
  EXPECT_THROW(LoadWoodPhotos("/nonexistent/folder"), Error);
  const auto empty = std::filesystem::temp_directory_path() / "pickpose_sim_empty_textures";
  std::filesystem::create_directories(empty);
  EXPECT_THROW(LoadWoodPhotos(empty.string()), Error);
  std::filesystem::remove_all(empty);
}

}  // namespace
}  // namespace pickpose

namespace pickpose {
namespace {

// The model's board is held out of the pile's library (plank paper: the model's codes come
// from a board the pile never uses).
TEST(WoodPhotos, FirstRegionIsHeldOutForTheModel) {
  WoodPhotoLibrary lib;
  lib.images.push_back(ImageU8(100, 100, 3));
  lib.paths.push_back("a.png");
  lib.regions.push_back({0, {{0, 0, 50, 100}}, true});
  lib.regions.push_back({0, {{50, 0, 50, 100}}, true});
  lib.regions.push_back({0, {{0, 0, 100, 50}}, false});
  WoodPhotoLibrary model;
  const WoodPhotoLibrary pile = HoldOutFirstRegion(lib, &model);
  ASSERT_EQ(model.regions.size(), 1u);
  EXPECT_EQ(model.regions[0].rect[0], 0);
  EXPECT_EQ(model.regions[0].rect[2], 50);
  ASSERT_EQ(pile.regions.size(), 2u);
  for (const auto& r : pile.regions) EXPECT_FALSE(r.rect == model.regions[0].rect);
  WoodPhotoLibrary one;
  one.images = lib.images;
  one.regions.assign(1, lib.regions[0]);
  EXPECT_EQ(HoldOutFirstRegion(one, &model).regions.size(), 1u);
  EXPECT_THROW(LoadWoodPhoto("/nonexistent/board.png"), Error);
}

}  // namespace
}  // namespace pickpose
