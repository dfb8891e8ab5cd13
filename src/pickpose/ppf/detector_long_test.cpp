// The acceptance check: 50 rendered LM-O scenes per object with 30-70 % occlusion,
// recall of ADD(-S) < 0.1 d (label "long": run with `ctest -L long`). The recall per object is
// printed; the test fails below 90 %.
#include <gtest/gtest.h>

#include <cstdio>

#include "pickpose/ppf/detector_test_util.h"

namespace pickpose {
namespace {

using namespace ppf_test;

class PpfLmoLong : public ::testing::TestWithParam<int> {};

TEST_P(PpfLmoLong, RecallOfFiftyOccludedScenes) {
  if (!LmoAvailable()) GTEST_SKIP() << "LM-O models not found in " << PICKPOSE_SHARED_DATA;
  const int id = GetParam();
  const RecallResult r = RunOccludedScenes(id, 50, 5000 + id, RenderedSceneOptions());
  std::printf("object %d: recall %d / %d (%.1f %%), mean detection time %.3f s\n", id, r.correct, r.scenes,
              100.0 * r.correct / r.scenes, r.seconds / r.scenes);
  EXPECT_GE(r.correct, 45) << "object " << id;
}

INSTANTIATE_TEST_SUITE_P(Lmo, PpfLmoLong, ::testing::Values(1, 5, 6, 8, 9, 10, 11, 12));

}  // namespace
}  // namespace pickpose
