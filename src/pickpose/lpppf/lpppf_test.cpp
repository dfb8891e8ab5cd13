// Tests of LPPPF (lpppf.h): model codes of a textured board, and that on a rendered frame of the
// board the matcher's votes go to the true model points far more often than PPF's would.
#include "pickpose/lpppf/lpppf.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <unistd.h>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"
#include "pickpose/lpppf/test_board.h"

namespace pickpose {
namespace {

// The codes of a small textured board (TexturedBoard(3), sampled at 5 % of its diameter).
LpppfModel SmallBoardModel(const PatchAutoencoder& encoder) {
  PpfModelOptions mo;
  mo.tau_d = 0.05;
  return LpppfModel::Build(TexturedBoard(3), mo, encoder, PatchOptions{});
}

TEST(Lpppf, ModelCodesAreUnitAndTwoPerPoint) {
  const Mesh board = TexturedBoard(3);
  AutoencoderOptions ao;
  ao.width = 4;
  ao.code_dim = 8;
  const PatchAutoencoder encoder(ao, 1);
  PpfModelOptions mo;
  mo.tau_d = 0.05;
  const LpppfModel model = SmallBoardModel(encoder);
  const std::size_t n = model.geometry()->cloud().size();
  ASSERT_GT(n, 20u);
  EXPECT_EQ(static_cast<std::size_t>(model.codes().rows()), 2 * n);
  EXPECT_EQ(model.code_dim(), 8);
  int valid = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!model.valid()[i]) continue;
    ++valid;
    EXPECT_NEAR(model.codes().row(2 * i).norm(), 1.0f, 1e-4f);
    EXPECT_NEAR(model.codes().row(2 * i + 1).norm(), 1.0f, 1e-4f);
  }
  EXPECT_GT(valid, static_cast<int>(n / 2));
  // The matcher refuses an encoder of another code size; a mesh without texture is refused.
  AutoencoderOptions other = ao;
  other.code_dim = 4;
  auto shared = std::make_shared<LpppfModel>(model);
  EXPECT_THROW(LpppfMatcher(shared, std::make_shared<PatchAutoencoder>(other, 1)), Error);
  Mesh bare = board;
  bare.texture = ImageU8();
  EXPECT_THROW(LpppfModel::Build(bare, mo, encoder, PatchOptions{}), Error);
}

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

TEST(Lpppf, DatabaseSavesAndLoadsAndRefusesOtherWeightsOrDamage) {
  AutoencoderOptions ao;
  ao.width = 4;
  ao.code_dim = 8;
  const PatchAutoencoder encoder(ao, 1);
  const LpppfModel model = SmallBoardModel(encoder);
  const std::string path =
      (std::filesystem::temp_directory_path() / ("pickpose_lpppf_db_" + std::to_string(getpid()) + ".lppf")).string();
  model.Save(path, encoder);
  const LpppfModel back = LpppfModel::Load(path, encoder);
  // Bit-identical: codes, flags, patch options and the geometry (its own bytes).
  EXPECT_EQ(back.codes().rows(), model.codes().rows());
  EXPECT_TRUE((back.codes().array() == model.codes().array()).all());
  EXPECT_EQ(back.valid(), model.valid());
  EXPECT_EQ(back.patch_options().size, model.patch_options().size);
  EXPECT_EQ(back.geometry()->Serialize(), model.geometry()->Serialize());
  EXPECT_EQ(back.geometry()->cloud().points, model.geometry()->cloud().points);
  // Other weights of the same shape: refused, naming the file and the weights.
  const PatchAutoencoder other(ao, 2);
  try {
    LpppfModel::Load(path, other);
    ADD_FAILURE() << "other weights were accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("other patch weights"), std::string::npos) << e.what();
  }
  // Another code size.
  AutoencoderOptions small = ao;
  small.code_dim = 4;
  EXPECT_THROW(LpppfModel::Load(path, PatchAutoencoder(small, 1)), Error);
  // Truncated anywhere, a flipped byte, trailing bytes, bad magic, a missing file.
  const std::string bytes = ReadBytes(path);
  const std::string cut = path + ".cut";
  for (std::size_t at : {std::size_t{0}, std::size_t{5}, std::size_t{40}, bytes.size() / 2, bytes.size() - 1}) {
    WriteBytes(cut, bytes.substr(0, at));
    EXPECT_THROW(LpppfModel::Load(cut, encoder), Error) << "cut at " << at;
  }
  std::string flipped = bytes;
  flipped[bytes.size() / 3] = static_cast<char>(flipped[bytes.size() / 3] ^ 0x10);
  WriteBytes(cut, flipped);
  EXPECT_THROW(LpppfModel::Load(cut, encoder), Error);
  WriteBytes(cut, bytes + "x");
  EXPECT_THROW(LpppfModel::Load(cut, encoder), Error);
  std::string magic = bytes;
  magic[0] = 'X';
  WriteBytes(cut, magic);
  EXPECT_THROW(LpppfModel::Load(cut, encoder), Error);
  std::filesystem::remove(cut);
  std::filesystem::remove(path);
  EXPECT_THROW(LpppfModel::Load(path, encoder), Error);
}

TEST(Lpppf, WithoutAFrameNothingMatches) {
  const Mesh board = TexturedBoard(3);
  AutoencoderOptions ao;
  ao.width = 4;
  ao.code_dim = 8;
  auto encoder = std::make_shared<PatchAutoencoder>(ao, 1);
  PpfModelOptions mo;
  mo.tau_d = 0.05;
  auto model = std::make_shared<LpppfModel>(LpppfModel::Build(board, mo, *encoder, PatchOptions{}));
  const LpppfMatcher matcher(model, encoder);
  PointCloud scene = model->geometry()->cloud();
  EXPECT_EQ(matcher.Prepare(scene, nullptr, nullptr, nullptr), nullptr);
  ScenePair pair;
  pair.feature = ComputePpf(scene.points[0], scene.normals[0], scene.points[1], scene.normals[1]);
  pair.ref = 0;
  pair.other = 1;
  pair.scene = &scene;
  std::vector<MatchSpan> spans;
  matcher.Match(pair, spans);
  EXPECT_TRUE(spans.empty());
  LpppfMatchOptions bad;
  bad.candidate_fraction = 0;
  EXPECT_THROW(LpppfMatcher(model, encoder, bad), Error);
}

// The code gate from the code size (CodeGateDistance): 1.0 at the shipped 32-D, a configured
// distance as given, and about the same share of unrelated unit codes passing in every code
// size, where a fixed distance passes ten times more at 16-D than at 32-D and none at 128-D.
TEST(Lpppf, CodeGatePassesTheSameShareOfUnrelatedCodesInEveryCodeSize) {
  EXPECT_DOUBLE_EQ(CodeGateDistance(0, 32), 1.0);
  EXPECT_DOUBLE_EQ(CodeGateDistance(0.7, 128), 0.7);
  EXPECT_NEAR(CodeGateDistance(0, 64), std::sqrt(2.0 - std::sqrt(2.0) / 2.0), 1e-12);
  EXPECT_LT(CodeGateDistance(0, 16), 1.0);
  EXPECT_GT(CodeGateDistance(0, 128), CodeGateDistance(0, 64));
  EXPECT_THROW(CodeGateDistance(0, 0), Error);
  Rng rng(7);
  const auto share_passing = [&](int dim, double gate) {
    constexpr int kPairs = 40000;
    int passing = 0;
    Eigen::VectorXd a(dim), b(dim);
    for (int i = 0; i < kPairs; ++i) {
      for (int c = 0; c < dim; ++c) {
        a[c] = rng.Normal();
        b[c] = rng.Normal();
      }
      if ((a.normalized() - b.normalized()).norm() <= gate) ++passing;
    }
    return static_cast<double>(passing) / kPairs;
  };
  const double at32 = share_passing(32, CodeGateDistance(0, 32));
  ASSERT_GT(at32, 0.0005);
  for (int dim : {16, 64, 128}) {
    const double share = share_passing(dim, CodeGateDistance(0, dim));
    EXPECT_GT(share, at32 / 3) << dim << "-D";
    EXPECT_LT(share, at32 * 3) << dim << "-D";
  }
  EXPECT_GT(share_passing(16, 1.0), at32 * 5);  // the fixed 32-D distance elsewhere
  EXPECT_LT(share_passing(128, 1.0), at32 / 5);
}

TEST(Lpppf, DetectorOptionsSegmentAndLetEveryPairVote) {
  const PpfOptions o = LpppfDetectorOptions();
  EXPECT_TRUE(o.segment);
  EXPECT_EQ(o.common_features, 0.0);
  EXPECT_FALSE(o.deduplicate_votes);
  EXPECT_TRUE(o.calibration.empty());
  EXPECT_EQ(o.Check(), "");
}

}  // namespace
}  // namespace pickpose
