// pickpose/ppf/matcher.h: which model pairs a scene pair votes for.
//
// The voting engine (detector.h) is independent of how pairs are matched: a PairMatcher gets a
// scene pair (its 4-D feature and the indices of both points in the subsampled scene, whose
// colours or per-point codes a matcher may read) and appends runs of the model pairs (reference
// index, alpha_m) it matches. Each run carries a `group` (a dense id < NumGroups(), e.g. the hash
// slot): the detector votes at most once per (group, alpha_s bin) and scene reference point
// (Vidal et al. 2018, Sec. 3.3), so groups should identify "the same quantised feature". Runs
// longer than the model's PpfModel::CommonSlotSize(PpfOptions::common_features) do not vote (the
// model's most common features); a matcher whose runs are not table slots sets that option to 0.
// Implementations: Drost's hash table (PPF) and its colour variant (CPPF, Choi 2012); the
// learned LPPPF matcher plugs in here with a kd-tree over [PPF, l1, l2] codes.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/ppf/feature.h"
#include "pickpose/ppf/model.h"

namespace pickpose {

// Per-frame data a matcher derives once from the frame before voting (LPPPF: the patch codes of
// the subsampled scene points); handed back in every ScenePair.
struct MatchContext {
  virtual ~MatchContext() = default;
};

struct ScenePair {
  PpfFeature feature;
  int ref = 0;      // index of the reference point in the subsampled scene
  int other = 0;    // index of the second point
  const PointCloud* scene = nullptr;  // subsampled scene (points, normals, optional colours)
  const MatchContext* context = nullptr;  // PairMatcher::Prepare's result for this frame, or null
};

// A run of matching model pairs (reference index, alpha_m and its bin), stored by the matcher.
struct MatchSpan {
  std::uint32_t group = 0;
  const PpfModel::Entry* begin = nullptr;
  const PpfModel::Entry* end = nullptr;
  // The entries' vote codes (ref << 5) | alpha_bin, parallel to [begin, end): what the detector
  // votes with (PpfModel::slot_codes for runs of a slot). Required.
  const std::uint32_t* codes = nullptr;
  std::uint32_t pair = 0;  // MatchBatch: index of the span's scene pair in the batch
};

class PairMatcher {
 public:
  virtual ~PairMatcher() = default;
  // Number of model reference points (rows of the accumulator).
  virtual std::size_t NumModelReferences() const = 0;
  // Groups are in [0, NumGroups()).
  virtual std::size_t NumGroups() const = 0;
  // Appends the runs of matching model pairs of `pair` to `out` (not cleared). The entries
  // stay valid as long as the matcher lives.
  virtual void Match(const ScenePair& pair, std::vector<MatchSpan>& out) const = 0;
  // Match() of `count` pairs in order, each span tagged with its pair's index. The spans are
  // those of Match() in the same order (valid until the next call on the same thread); an implementation may overlap the memory latency of the
  // pairs' lookups (the hash matcher prefetches). This default calls Match() per pair.
  virtual void MatchBatch(const ScenePair* pairs, int count, std::vector<MatchSpan>& out) const;
  // Whether the matcher needs scene colours.
  virtual bool NeedsColor() const { return false; }
  // Per-frame preparation from the subsampled scene that will vote and the full frame (the
  // organised cloud with colours, its depth and intrinsics; either may be null for bare clouds).
  // Default: nothing.
  virtual std::unique_ptr<MatchContext> Prepare(const PointCloud& subsampled, const PointCloud* organised,
                                                const ImageF* depth, const Intrinsics* intrinsics) const {
    return nullptr;
  }
};

// Drost 2010 hash lookup. With `spread_keys` (Vidal 2018, Sec. 3.3) a feature value close to a
// bin border (within `spread_margin` of a bin width) also looks up the neighbouring bin.
class HashPairMatcher : public PairMatcher {
 public:
  HashPairMatcher(std::shared_ptr<const PpfModel> model, bool spread_keys = true, float spread_margin = 0.25f);
  std::size_t NumModelReferences() const override { return model_->cloud().size(); }
  std::size_t NumGroups() const override { return model_->num_slots(); }
  void Match(const ScenePair& pair, std::vector<MatchSpan>& out) const override;
  // Three passes over the batch: table keys (prefetching their table cells), slots (prefetching
  // their entry ranges), spans. The lookups are random reads in tables of several MB; in a
  // batch their cache misses overlap instead of stalling one after the other.
  void MatchBatch(const ScenePair* pairs, int count, std::vector<MatchSpan>& out) const override;
  bool NeedsColor() const override { return model_->options().UsesColor(); }

  // The most scene pairs MatchBatch takes at once (its scratch lives on the stack).
  static constexpr int kMaxBatch = 64;

 protected:
  // Appends the table keys of a pair (its bins, and neighbouring bins near borders) to `keys`;
  // returns how many.
  int PairKeys(const ScenePair& pair, std::uint64_t* keys) const;
  // Colour codes of the pair's points (0, 0 for the geometric PPF).
  virtual void PairColors(const ScenePair& pair, std::uint32_t* c1, std::uint32_t* c2) const;

  std::shared_ptr<const PpfModel> model_;
  bool spread_keys_;
  float spread_margin_;
};

// CPPF (Choi & Christensen 2012): the hash key includes the HSV codes of both scene points.
// Requires a model built with method "cppf" and a scene with colours.
class ColorPairMatcher : public HashPairMatcher {
 public:
  ColorPairMatcher(std::shared_ptr<const PpfModel> model, bool spread_keys = true, float spread_margin = 0.25f);

 protected:
  void PairColors(const ScenePair& pair, std::uint32_t* c1, std::uint32_t* c2) const override;
};

// The matcher for the model's method ("ppf" -> HashPairMatcher, "cppf" -> ColorPairMatcher).
std::unique_ptr<PairMatcher> MakePairMatcher(std::shared_ptr<const PpfModel> model, bool spread_keys = true,
                                             float spread_margin = 0.25f);

}  // namespace pickpose
