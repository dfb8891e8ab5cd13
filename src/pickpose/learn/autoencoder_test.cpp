// Tests of the patch autoencoder (autoencoder.h): Table 1's shapes, a tiny training that lowers
// the loss, save / load, resuming from a checkpoint, and refusal of corrupt files.
#include "pickpose/learn/autoencoder.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"

namespace pickpose {
namespace {

namespace fs = std::filesystem;

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("pickpose_ae_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(path);
  }
  ~TempDir() { fs::remove_all(path); }
  std::string File(const std::string& name) const { return (path / name).string(); }
};

// Striped patches of random phase and direction (a learnable family), target = input.
PatchPairs Stripes(int n, int seed) {
  PatchPairs data;
  Rng rng(static_cast<std::uint64_t>(seed));
  std::vector<float> p(22 * 22);
  for (int k = 0; k < n; ++k) {
    const double a = rng.Uniform(0, M_PI), phase = rng.Uniform(0, 6.28), period = rng.Uniform(4, 9);
    for (int j = 0; j < 22; ++j)
      for (int i = 0; i < 22; ++i)
        p[j * 22 + i] = static_cast<float>(0.5 + 0.4 * std::sin((std::cos(a) * i + std::sin(a) * j) * 6.28 / period + phase));
    data.Add(p, p);
  }
  return data;
}

AutoencoderOptions Tiny() {
  AutoencoderOptions o;
  o.width = 4;
  o.code_dim = 8;
  return o;
}

TEST(Autoencoder, CodesHaveTheCodeSizeAndTable1CountsMultiplyAdds) {
  PatchAutoencoder ae(Tiny(), 3);
  const PatchPairs data = Stripes(5, 1);
  const Eigen::MatrixXf codes = ae.Encode(data.inputs.data(), 5);
  EXPECT_EQ(codes.rows(), 5);
  EXPECT_EQ(codes.cols(), 8);
  EXPECT_EQ(ae.Reconstruct(data.inputs.data(), 5).size(), 5u * 22 * 22);
  PatchAutoencoder table1(AutoencoderOptions{}, 1);
  EXPECT_NEAR(table1.EncoderMultiplyAdds() / 1e6, 72.0, 3.0);  // about 72 M per patch
}

TEST(Autoencoder, TinyTrainingLowersTheLossAndSavesAndLoads) {
  TempDir dir;
  PatchAutoencoder ae(Tiny(), 3);
  // Four prototypes (half-plane edges in four directions, as at a board's border) with noise.
  PatchPairs data;
  Rng rng(7);
  std::vector<float> p(22 * 22), clean(22 * 22);
  for (int k = 0; k < 128; ++k) {
    const int type = k % 4;
    for (int j = 0; j < 22; ++j)
      for (int i = 0; i < 22; ++i) {
        const int c = type == 0 ? i : type == 1 ? 21 - i : type == 2 ? j : 21 - j;
        clean[j * 22 + i] = c < 11 ? 0.9f : 0.1f;
        p[j * 22 + i] = clean[j * 22 + i] + static_cast<float>(rng.Normal(0, 0.05));
      }
    data.Add(p, clean);
  }
  TrainOptions t;
  t.epochs = 12;
  t.batch = 16;
  t.learning_rate = 3e-3;
  const auto history = ae.Train(data, t);
  ASSERT_EQ(history.size(), 12u);
  EXPECT_LT(history.back().train_loss, 0.7 * history.front().train_loss);
  EXPECT_GE(history.back().validation_loss, 0.0);
  ae.Save(dir.File("w.pae"));
  const PatchAutoencoder loaded = PatchAutoencoder::Load(dir.File("w.pae"));
  EXPECT_EQ(loaded.options().width, 4);
  const Eigen::MatrixXf a = ae.Encode(data.inputs.data(), 10), b = loaded.Encode(data.inputs.data(), 10);
  EXPECT_EQ((a - b).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(Autoencoder, ResumesFromACheckpoint) {
  TempDir dir;
  const PatchPairs data = Stripes(64, 4);
  TrainOptions t;
  t.epochs = 4;
  t.batch = 16;
  PatchAutoencoder full(Tiny(), 5);
  const auto straight = full.Train(data, t);
  TrainOptions first = t;
  first.epochs = 2;
  first.checkpoint = dir.File("ck");
  PatchAutoencoder part(Tiny(), 5);
  part.Train(data, first);
  PatchAutoencoder resumed(Tiny(), 99);  // another initialisation: the checkpoint replaces it
  const auto history = resumed.Train(data, t, dir.File("ck"));
  ASSERT_EQ(history.size(), 4u);
  EXPECT_NEAR(history[3].train_loss, straight[3].train_loss, 1e-5);
  const Eigen::MatrixXf a = full.Encode(data.inputs.data(), 4), b = resumed.Encode(data.inputs.data(), 4);
  EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-4f);
  // A checkpoint of another network is refused.
  AutoencoderOptions wide = Tiny();
  wide.width = 6;
  PatchAutoencoder other(wide, 1);
  EXPECT_THROW(other.Train(data, t, dir.File("ck")), Error);
}

std::string Message(const std::string& path) {
  try {
    PatchAutoencoder::Load(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(Autoencoder, CorruptOrTruncatedWeightsAreRefused) {
  TempDir dir;
  PatchAutoencoder ae(Tiny(), 3);
  ae.Save(dir.File("w.pae"));
  std::string bytes;
  {
    std::ifstream in(dir.File("w.pae"), std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  const auto write = [&](const std::string& name, const std::string& content) {
    std::ofstream out(dir.File(name), std::ios::binary);
    out << content;
    return dir.File(name);
  };
  EXPECT_NE(Message(write("trunc", bytes.substr(0, bytes.size() / 2))).find("truncated"), std::string::npos);
  std::string flipped = bytes;
  flipped[bytes.size() - 200] ^= 0x55;
  EXPECT_NE(Message(write("flip", flipped)).find("checksum"), std::string::npos);
  EXPECT_NE(Message(write("magic", "not a network at all, just text")).find("bad magic"), std::string::npos);
  EXPECT_NE(Message(write("empty", "")).find("not a pickpose"), std::string::npos);
  EXPECT_NE(Message(dir.File("missing")).find("cannot open"), std::string::npos);
}

TEST(Autoencoder, BadOptionsAndDataAreRefused) {
  AutoencoderOptions o;
  o.patch_size = 20;
  EXPECT_THROW(PatchAutoencoder ae(o), Error);
  PatchAutoencoder ae(Tiny(), 1);
  PatchPairs bad = Stripes(4, 1);
  bad.inputs[7] = NAN;
  TrainOptions t;
  t.epochs = 1;
  EXPECT_THROW(ae.Train(bad, t), Error);
  PatchPairs one = Stripes(1, 1);
  EXPECT_THROW(ae.Train(one, t), Error);
}

}  // namespace
}  // namespace pickpose
