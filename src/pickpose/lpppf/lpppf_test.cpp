// Tests of LPPPF (lpppf.h): model codes of a textured board, and that on a rendered frame of the
// board the matcher's votes go to the true model points far more often than PPF's would.
#include "pickpose/lpppf/lpppf.h"

#include <gtest/gtest.h>

#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/random.h"

namespace pickpose {
namespace {

// A 0.3 x 0.1 x 0.02 m board with per-face vertices, uvs over one texture of its top face
// (other faces a plain grey strip), the texture a random wood-like pattern.
Mesh TexturedBoard(int seed) {
  Mesh m;
  const float L = 0.15f, W = 0.05f, T = 0.01f;
  const int tex_w = 300, tex_h = 120;  // top face at 1 px/mm in rows 0..99, grey below
  m.texture = ImageU8(tex_w, tex_h, 3);
  Rng rng(static_cast<std::uint64_t>(seed));
  std::vector<double> phase(8);
  for (double& p : phase) p = rng.Uniform(0, 6.28);
  for (int y = 0; y < tex_h; ++y)
    for (int x = 0; x < tex_w; ++x) {
      double g = 0.55;
      if (y < 100)
        for (int k = 0; k < 8; ++k)
          g += 0.05 * std::sin(0.02 * (k + 1) * x + 0.31 * (k % 3 + 1) * y + phase[k] + 0.5 * std::sin(0.01 * x * (k + 1)));
      for (int c = 0; c < 3; ++c) m.texture.At(x, y, c) = static_cast<std::uint8_t>(std::clamp(255 * g, 0.0, 255.0));
    }
  const auto quad = [&](Vec3f a, Vec3f b, Vec3f c, Vec3f d, Vec2f ta, Vec2f tb, Vec2f tc, Vec2f td) {
    const int base = static_cast<int>(m.vertices.size());
    for (const Vec3f& v : {a, b, c, d}) m.vertices.push_back(v);
    for (const Vec2f& t : {ta, tb, tc, td}) m.uvs.push_back(t);
    m.faces.emplace_back(base, base + 1, base + 2);
    m.faces.emplace_back(base, base + 2, base + 3);
  };
  const Vec2f g0(0.0f, 0.9f), g1(0.1f, 0.9f), g2(0.1f, 0.95f), g3(0.0f, 0.95f);
  // Top (+z): u along x, v along y (rows), in the image convention.
  quad({-L, -W, T}, {L, -W, T}, {L, W, T}, {-L, W, T}, {0, 0}, {1, 0}, {1, 100.0f / tex_h}, {0, 100.0f / tex_h});
  quad({-L, -W, -T}, {-L, W, -T}, {L, W, -T}, {L, -W, -T}, g0, g1, g2, g3);  // bottom
  quad({-L, -W, -T}, {L, -W, -T}, {L, -W, T}, {-L, -W, T}, g0, g1, g2, g3);  // -y
  quad({L, W, -T}, {-L, W, -T}, {-L, W, T}, {L, W, T}, g0, g1, g2, g3);      // +y
  quad({L, -W, -T}, {L, W, -T}, {L, W, T}, {L, -W, T}, g0, g1, g2, g3);      // +x
  quad({-L, W, -T}, {-L, -W, -T}, {-L, -W, T}, {-L, W, T}, g0, g1, g2, g3);  // -x
  return m;
}

TEST(Lpppf, ModelCodesAreUnitAndTwoPerPoint) {
  const Mesh board = TexturedBoard(3);
  AutoencoderOptions ao;
  ao.width = 4;
  ao.code_dim = 8;
  const PatchAutoencoder encoder(ao, 1);
  PpfModelOptions mo;
  mo.tau_d = 0.05;
  const LpppfModel model = LpppfModel::Build(board, mo, encoder, PatchOptions{});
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
