// The shipped patch autoencoder (data/weights/patch_autoencoder.pae): it loads, carries its
// patch options, and its codes match a board point's camera-degraded scan patch to the clean
// one far more often than a random network's do, on boards that training never saw; and the
// codes of one surface point seen from two arm poses at least 30 degrees apart are nearer to
// each other than to other points' codes, on simulated piles that training never saw (issue
// 12's descriptor-invariance test).
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/io/config.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch_dataset.h"
#include "pickpose/sim/content.h"
#include "pickpose/sim/generator.h"
#include "pickpose/sim/test_util.h"

namespace pickpose {
namespace {

const std::string kWeights = std::string(PICKPOSE_SOURCE_DIR) + "/data/weights/patch_autoencoder.pae";

// Retrieval: the fraction of samples whose input code's nearest target code (of all the
// samples' targets, other points of the same boards) is its own.
double PairAccuracy(const PatchAutoencoder& ae, const PatchPairs& data) {
  const std::size_t n = data.count();
  Eigen::MatrixXf a = ae.Encode(data.inputs.data(), n), b = ae.Encode(data.targets.data(), n);
  NormalizeRows(a);
  NormalizeRows(b);
  const Eigen::MatrixXf dots = a * b.transpose();
  int hits = 0;
  for (std::size_t i = 0; i < n; ++i) {
    Eigen::Index best = 0;
    dots.row(static_cast<Eigen::Index>(i)).maxCoeff(&best);
    hits += best == static_cast<Eigen::Index>(i);
  }
  return static_cast<double>(hits) / static_cast<double>(n);
}

TEST(ShippedPatchWeights, LoadAndBeatARandomNetworkOnUnseenBoards) {
  ASSERT_TRUE(std::filesystem::exists(kWeights)) << kWeights;
  const PatchAutoencoder trained = PatchAutoencoder::Load(kWeights);
  const nlohmann::json meta = nlohmann::json::parse(trained.metadata());
  ASSERT_TRUE(meta.contains("patch"));
  PatchOptions patch;
  ApplyOptions(meta.at("patch"), patch, "metadata");
  std::vector<Mesh> boards;
  for (int k = 0; k < 4; ++k) {
    Rng rng = Rng::ForItem(424242, static_cast<std::uint64_t>(k));  // seeds training never used
    WoodOptions wood;
    wood.palette = k % 2 ? "camphor pine" : "red pine";
    boards.push_back(MakeProceduralPlank(PlankOptions{}, wood, rng).mesh);
  }
  ScanOptions scans;
  scans.samples = 300;
  scans.seed = 99;
  const PatchPairs data = ScanPairs(boards, patch, scans);
  ASSERT_EQ(data.count(), 300u);
  const PatchAutoencoder random(trained.options(), 12345);
  const double a_trained = PairAccuracy(trained, data), a_random = PairAccuracy(random, data);
  std::printf("retrieval among %zu patches: trained %.3f, random %.3f\n", data.count(), a_trained, a_random);
  EXPECT_GT(a_trained, 0.85);
  EXPECT_GT(a_trained, a_random + 0.15);  // measured: 0.963 against 0.710
}

PatchOptions ShippedPatchOptions(const PatchAutoencoder& trained) {
  const nlohmann::json meta = nlohmann::json::parse(trained.metadata());
  PatchOptions patch;
  if (meta.contains("patch")) ApplyOptions(meta.at("patch"), patch, "metadata");
  return patch;
}

TEST(ShippedPatchWeights, CodesOfOnePointFromTwoViewsThirtyDegreesApartAreNearest) {
  std::string why;
  if (!sim_test::RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  ASSERT_TRUE(std::filesystem::exists(kWeights)) << kWeights;
  const PatchAutoencoder trained = PatchAutoencoder::Load(kWeights);
  const PatchOptions patch = ShippedPatchOptions(trained);
  // Two piles, three arm poses each, tilted up to 35 degrees from straight down, of a seed
  // that neither training (900001) nor any benchmark uses.
  DatasetOptions d;
  d.out_dir = sim_test::TempDir("pickpose_lpppf", "view_pairs");
  d.scenes = 2;
  d.views = 3;
  d.seed = 515151;
  d.max_tilt_deg = 35;
  GeneratePlankDataset(d, PlankSceneOptions{}, PhysicsOptions{});
  ViewPairOptions views;
  views.pairs = 300;
  views.seed = 7;
  views.min_view_change_deg = 30;
  const PatchPairs data = ViewPairsFromBop(BopDataset::Open(d.out_dir), patch, views);
  std::filesystem::remove_all(d.out_dir);
  ASSERT_GE(data.count(), 100u) << "too few view pairs 30 degrees apart";
  const PatchAutoencoder random(trained.options(), 12345);
  const double a_trained = PairAccuracy(trained, data), a_random = PairAccuracy(random, data);
  std::printf("view pairs >= 30 deg apart, retrieval among %zu: trained %.3f, random %.3f\n", data.count(), a_trained,
              a_random);
  EXPECT_GT(a_trained, 0.4);
  EXPECT_GT(a_trained, a_random + 0.25);  // measured: 0.580 against 0.127 (150 pairs)
}

TEST(ViewPairs, TheViewChangeFilterIsChecked) {
  std::string why;
  if (!sim_test::RendererAvailable(&why)) GTEST_SKIP() << "no EGL renderer: " << why;
  DatasetOptions d;
  d.out_dir = sim_test::TempDir("pickpose_lpppf", "view_change");
  d.scenes = 1;
  d.views = 2;
  d.seed = 3;
  PlankSceneOptions planks;
  planks.planks = 4;
  GeneratePlankDataset(d, planks, PhysicsOptions{});
  const BopDataset ds = BopDataset::Open(d.out_dir);
  ViewPairOptions views;
  views.pairs = 50;
  views.min_view_change_deg = 179;  // two views of one pile are never this far apart
  EXPECT_EQ(ViewPairsFromBop(ds, PatchOptions{}, views).count(), 0u);
  views.min_view_change_deg = -1;
  EXPECT_THROW(ViewPairsFromBop(ds, PatchOptions{}, views), Error);
  std::filesystem::remove_all(d.out_dir);
}

}  // namespace
}  // namespace pickpose
