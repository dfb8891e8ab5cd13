#include "pickpose/ppf/matcher.h"

#include <algorithm>

#include "pickpose/core/error.h"

namespace pickpose {

void PairMatcher::MatchBatch(const ScenePair* pairs, int count, std::vector<MatchSpan>& out) const {
  for (int p = 0; p < count; ++p) {
    const std::size_t first = out.size();
    Match(pairs[p], out);
    for (std::size_t s = first; s < out.size(); ++s) out[s].pair = static_cast<std::uint32_t>(p);
  }
}

HashPairMatcher::HashPairMatcher(std::shared_ptr<const PpfModel> model, bool spread_keys, float spread_margin)
    : model_(std::move(model)), spread_keys_(spread_keys), spread_margin_(spread_margin) {
  Require(model_ != nullptr, "HashPairMatcher: no model");
  Require(spread_margin_ >= 0 && spread_margin_ < 0.5f, "HashPairMatcher: spread_margin must be in [0, 0.5)");
}

void HashPairMatcher::PairColors(const ScenePair&, std::uint32_t* c1, std::uint32_t* c2) const {
  *c1 = 0;
  *c2 = 0;
}

int HashPairMatcher::PairKeys(const ScenePair& pair, std::uint64_t* keys) const {
  const PpfQuantizer& q = model_->quantizer();
  std::uint32_t c1 = 0, c2 = 0;
  if (model_->uses_color()) PairColors(pair, &c1, &c2);
  float coord[4];
  q.Coordinates(pair.feature, coord);
  const std::uint32_t a = static_cast<std::uint32_t>(q.angle_bins);
  const int limits[4] = {q.distance_bins, q.angle_bins, q.angle_bins, q.angle_bins};
  const std::uint32_t strides[4] = {a * a * a, a * a, a, 1};  // PpfQuantizer::KeyOfBins
  // Candidate bins per dimension: the bin itself, plus its neighbour when near a border
  // (Vidal 2018, Sec. 3.3: the scene value may be quantised differently than the model's);
  // each as its part of the key, so that a candidate key is a sum of four parts.
  std::uint32_t parts[4][2];
  int counts[4];
  for (int d = 0; d < 4; ++d) {
    const int b = static_cast<int>(coord[d]);
    parts[d][0] = static_cast<std::uint32_t>(b) * strides[d];
    counts[d] = 1;
    if (spread_keys_) {
      const float frac = coord[d] - static_cast<float>(b);
      if (frac < spread_margin_ && b > 0) parts[d][counts[d]++] = static_cast<std::uint32_t>(b - 1) * strides[d];
      else if (frac > 1.0f - spread_margin_ && b + 1 < limits[d]) parts[d][counts[d]++] = static_cast<std::uint32_t>(b + 1) * strides[d];
    }
  }
  int n = 0;
  for (int i0 = 0; i0 < counts[0]; ++i0)
    for (int i1 = 0; i1 < counts[1]; ++i1) {
      const std::uint32_t k01 = parts[0][i0] + parts[1][i1];
      for (int i2 = 0; i2 < counts[2]; ++i2) {
        const std::uint32_t k012 = k01 + parts[2][i2];
        for (int i3 = 0; i3 < counts[3]; ++i3) keys[n++] = model_->PairKey(k012 + parts[3][i3], c1, c2);
      }
    }
  return n;
}

void HashPairMatcher::Match(const ScenePair& pair, std::vector<MatchSpan>& out) const {
  std::uint64_t keys[16];
  const int n = PairKeys(pair, keys);
  for (int k = 0; k < n; ++k) {
    const std::int64_t slot = model_->FindSlot(keys[k]);
    if (slot < 0) continue;
    out.push_back({static_cast<std::uint32_t>(slot), model_->slot_begin(slot), model_->slot_end(slot),
                   model_->slot_codes(slot)});
  }
}

void HashPairMatcher::MatchBatch(const ScenePair* pairs, int count, std::vector<MatchSpan>& out) const {
  std::uint64_t keys[kMaxBatch * 16];
  std::int64_t slots[kMaxBatch * 16];
  std::uint8_t owner[kMaxBatch * 16];
  for (int first = 0; first < count; first += kMaxBatch) {
    const int batch = std::min(kMaxBatch, count - first);
    int n = 0;
    for (int p = 0; p < batch; ++p) {
      const int m = PairKeys(pairs[first + p], keys + n);
      for (int k = n; k < n + m; ++k) {
        owner[k] = static_cast<std::uint8_t>(p);
        model_->PrefetchKey(keys[k]);
      }
      n += m;
    }
    for (int k = 0; k < n; ++k) {
      slots[k] = model_->FindSlot(keys[k]);
      if (slots[k] >= 0) model_->PrefetchSlot(slots[k]);
    }
    for (int k = 0; k < n; ++k) {
      const std::int64_t slot = slots[k];
      if (slot < 0) continue;
      out.push_back({static_cast<std::uint32_t>(slot), model_->slot_begin(slot), model_->slot_end(slot),
                     model_->slot_codes(slot), static_cast<std::uint32_t>(first + owner[k])});
    }
  }
}

ColorPairMatcher::ColorPairMatcher(std::shared_ptr<const PpfModel> model, bool spread_keys, float spread_margin)
    : HashPairMatcher(std::move(model), spread_keys, spread_margin) {
  Require(model_->options().UsesColor(), "ColorPairMatcher: the model was built with method '",
          model_->options().method, "', not 'cppf'");
}

void ColorPairMatcher::PairColors(const ScenePair& pair, std::uint32_t* c1, std::uint32_t* c2) const {
  // Choi & Christensen 2012: colour of both points in the key.
  *c1 = ColorCode(pair.scene->colors[pair.ref], model_->options());
  *c2 = ColorCode(pair.scene->colors[pair.other], model_->options());
}

std::unique_ptr<PairMatcher> MakePairMatcher(std::shared_ptr<const PpfModel> model, bool spread_keys,
                                             float spread_margin) {
  if (model->options().UsesColor())
    return std::make_unique<ColorPairMatcher>(std::move(model), spread_keys, spread_margin);
  return std::make_unique<HashPairMatcher>(std::move(model), spread_keys, spread_margin);
}

}  // namespace pickpose
