// The shipped patch autoencoder (data/weights/patch_autoencoder.pae): it loads, carries its
// patch options, and its codes match a board point's camera-degraded scan patch to the clean
// one far more often than a random network's do, on boards that training never saw.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>

#include <nlohmann/json.hpp>

#include "pickpose/core/random.h"
#include "pickpose/io/config.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch_dataset.h"
#include "pickpose/sim/content.h"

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

}  // namespace
}  // namespace pickpose
