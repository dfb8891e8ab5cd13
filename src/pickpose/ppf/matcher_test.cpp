// Pair matchers: the batched lookup (MatchBatch, with prefetching) gives exactly the spans of
// one Match() per pair, in order, for the geometric (dense key table) and colour (hashed) keys,
// and the interface's default MatchBatch does the same for a matcher that only has Match().
#include "pickpose/ppf/matcher.h"

#include <gtest/gtest.h>

#include "pickpose/core/random.h"
#include "pickpose/ppf/test_scene.h"

namespace pickpose {
namespace {

// Pairs of the model's own points (all of which match) and of random ones (most of which miss).
std::vector<ScenePair> SomePairs(const PointCloud& cloud, Rng& rng, int count) {
  std::vector<ScenePair> pairs;
  const int n = static_cast<int>(cloud.size());
  while (static_cast<int>(pairs.size()) < count) {
    ScenePair p;
    p.ref = static_cast<int>(rng.Below(static_cast<std::uint32_t>(n)));
    p.other = static_cast<int>(rng.Below(static_cast<std::uint32_t>(n)));
    p.scene = &cloud;
    p.feature = ComputePpf(cloud.points[p.ref], cloud.normals[p.ref], cloud.points[p.other], cloud.normals[p.other]);
    if (p.feature.distance <= 0) continue;
    if (pairs.size() % 3 == 2) p.feature.angle_n1_d = static_cast<float>(rng.Uniform(0, M_PI));  // a random feature
    pairs.push_back(p);
  }
  return pairs;
}

void ExpectBatchEqualsSingle(const PairMatcher& matcher, const std::vector<ScenePair>& pairs) {
  std::vector<MatchSpan> single, batch;
  for (std::size_t p = 0; p < pairs.size(); ++p) {
    const std::size_t first = single.size();
    matcher.Match(pairs[p], single);
    for (std::size_t s = first; s < single.size(); ++s) single[s].pair = static_cast<std::uint32_t>(p);
  }
  matcher.MatchBatch(pairs.data(), static_cast<int>(pairs.size()), batch);
  ASSERT_EQ(batch.size(), single.size());
  ASSERT_GT(single.size(), pairs.size() / 2) << "most model pairs match";
  for (std::size_t s = 0; s < single.size(); ++s) {
    EXPECT_EQ(batch[s].group, single[s].group) << s;
    EXPECT_EQ(batch[s].begin, single[s].begin) << s;
    EXPECT_EQ(batch[s].end, single[s].end) << s;
    EXPECT_EQ(batch[s].codes, single[s].codes) << s;
    EXPECT_EQ(batch[s].pair, single[s].pair) << s;
  }
}

class MatchOnly : public PairMatcher {
 public:
  explicit MatchOnly(std::unique_ptr<PairMatcher> inner) : inner_(std::move(inner)) {}
  std::size_t NumModelReferences() const override { return inner_->NumModelReferences(); }
  std::size_t NumGroups() const override { return inner_->NumGroups(); }
  void Match(const ScenePair& pair, std::vector<MatchSpan>& out) const override { inner_->Match(pair, out); }

 private:
  std::unique_ptr<PairMatcher> inner_;
};

TEST(PairMatcher, BatchEqualsOnePairAtATime) {
  Mesh box = testing_scene::BoxMesh(Vec3f(0.08f, 0.05f, 0.03f));
  box.colors.resize(box.vertices.size());
  for (std::size_t i = 0; i < box.colors.size(); ++i) box.colors[i] = Rgb8(40 * i, 255 - 30 * i, 90);
  for (const std::string method : {"ppf", "cppf"}) {
    PpfModelOptions o;
    o.method = method;
    auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(box, o));
    Rng rng(7);
    // More pairs than one internal batch (HashPairMatcher::kMaxBatch), and a ragged last one.
    const std::vector<ScenePair> pairs = SomePairs(model->cloud(), rng, 3 * HashPairMatcher::kMaxBatch + 5);
    SCOPED_TRACE(method);
    ExpectBatchEqualsSingle(*MakePairMatcher(model), pairs);
    ExpectBatchEqualsSingle(*MakePairMatcher(model, false), pairs);
    ExpectBatchEqualsSingle(MatchOnly(MakePairMatcher(model)), pairs);  // the interface's default
  }
}

}  // namespace
}  // namespace pickpose
