// pickpose/lpppf/lpppf.h: the local patch point pair feature (plank paper Sec. 3-4).
//
// F_l(m1, m2) = [PPF(m1, m2), l1, l2] (Eq. 6): the 4-D point pair feature (Eq. 4-5) and the
// texture codes l1, l2 of the patches around both points (learn/patch.h, learn/autoencoder.h).
// Offline (Sec. 3, Fig. 7), LpppfModel holds the model's sampled points (a PpfModel: points,
// normals, reference frames, quantiser) and the unit code of every point's scan patch (two per
// point: the patch and the patch turned by 180 degrees, as the grain's sign is unknown).
// Online (Sec. 4.2), the matcher (a PairMatcher for the PPF voting engine, ppf/detector.h)
// matches a scene pair (s_r, s_i) to the model pairs (m_r, m_i) near it in F_l (Eq. 7). A 68-D
// kd-tree over all model pairs is slow (issue 12); instead the 4-D part is looked up in a hash
// table of the model pairs (Drost's, with Vidal's neighbouring bins near borders), and a model
// pair is kept only when both of its points' codes are near the scene points' codes: within
// `max_code_distance`, and among the `candidate_fraction` of model points nearest in code to
// that scene point (per scene point, found once per frame with one matrix product). So the
// codes weigh as a hard gate on the geometric match (docs/planks.md measures the gate).
// Votes then go through Drost's alpha = alpha_m - alpha_s (Eq. 8-9), pose clustering and ICP as
// for PPF, on the top cluster of the scene (Sec. 4.1, PpfOptions::segment).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "pickpose/core/types.h"
#include "pickpose/learn/autoencoder.h"
#include "pickpose/learn/patch.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/ppf/matcher.h"
#include "pickpose/ppf/model.h"

namespace pickpose {

struct LpppfMatchOptions {
  double candidate_fraction = 0.25;  // a scene point matches this fraction of the model points nearest in code
  double max_code_distance = 0;      // unit codes: larger Euclidean distances never match (Eq. 7); 0: from the code size (CodeGateDistance)
  double spread_margin = 0.25;       // fraction of a bin: the 4-D feature near a border also looks up the neighbour

  template <class V> void Visit(V& v) {
    v("candidate_fraction", candidate_fraction, "1", "fraction of the model points (nearest texture codes) a scene point may match");
    v("max_code_distance", max_code_distance, "1", "largest distance between unit texture codes that matches (Eq. 7; 0: from the code size, 1.0 at 32-D)");
    v("spread_margin", spread_margin, "1", "4-D feature values this close to a bin border also look up the neighbouring bin");
  }
  std::string Check() const;
};

// The code gate's distance between unit codes of `code_dim` dimensions: `configured` when it is
// positive, else the distance whose cosine is 0.5 sqrt(32 / code_dim) (at most 0.9): 1.0 for
// the shipped 32-D codes, 0.77 at 16-D, 1.14 at 64-D, 1.22 at 128-D. The cosines of unrelated
// unit codes spread as 1 / sqrt(D) about 0, so this gate lies the same number of spreads out in
// every code size; a fixed distance passes ever fewer pairs as D grows (docs/planks.md,
// Figure 16). Throws Error for code_dim < 1.
double CodeGateDistance(double configured, int code_dim);

class LpppfModel {
 public:
  // From a textured mesh in metres (uvs and texture: the board's scan): a PpfModel of its
  // surface samples and the codes of their scan patches. Throws Error for a mesh without a
  // texture, or when no sampled point has a valid patch.
  static LpppfModel Build(const Mesh& mesh, const PpfModelOptions& model_options, const PatchAutoencoder& encoder,
                          const PatchOptions& patch);

  // The database file (`pickpose detect --dataset --method lpppf` caches it beside the PPF
  // ones): magic "PICKLPF\0", version 1, the patch options (JSON), the encoder's fingerprint
  // (the codes of two fixed probe patches), the geometry (PpfModel::Serialize), the valid
  // flags and the codes, then the FNV-1a checksum of all bytes before it. Save writes a
  // temporary file beside `path` and renames it. Load throws Error naming the file when it is
  // truncated, damaged or of another version, or when `encoder` is not the network the codes
  // were made with (its probe codes differ).
  void Save(const std::string& path, const PatchAutoencoder& encoder) const;
  static LpppfModel Load(const std::string& path, const PatchAutoencoder& encoder);

  const std::shared_ptr<const PpfModel>& geometry() const { return geometry_; }
  // Unit codes, 2 rows per model point (2i: the patch, 2i + 1: turned by 180 degrees); rows of
  // points without a valid patch are zero.
  const Eigen::MatrixXf& codes() const { return codes_; }
  const std::vector<std::uint8_t>& valid() const { return valid_; }
  int code_dim() const { return static_cast<int>(codes_.cols()); }
  const PatchOptions& patch_options() const { return patch_; }

 private:
  std::shared_ptr<const PpfModel> geometry_;
  Eigen::MatrixXf codes_;
  std::vector<std::uint8_t> valid_;
  PatchOptions patch_;
};

// The unit codes of the scene points' patches (plank paper Sec. 4.2: the tangent-plane patch of
// every point of `subsampled` in the organised frame's colour and depth, encoded in one batch).
// `which` gets, per row, the index into `subsampled` of a point with a valid patch; points
// without one (off the image, too little surface) have no row. Empty when none has a patch or
// the organised cloud has no colours.
Eigen::MatrixXf ScenePatchCodes(const PointCloud& subsampled, const PointCloud& organised, const ImageF& depth,
                                const Intrinsics& intrinsics, const PatchAutoencoder& encoder, const PatchOptions& patch,
                                std::vector<int>* which);

// The LPPPF pair matcher. It keeps a reference to the encoder (codes of the scene patches are
// computed in Prepare, once per frame) and the model.
class LpppfMatcher : public PairMatcher {
 public:
  LpppfMatcher(std::shared_ptr<const LpppfModel> model, std::shared_ptr<const PatchAutoencoder> encoder,
               const LpppfMatchOptions& options = {});
  std::size_t NumModelReferences() const override;
  std::size_t NumGroups() const override { return 1; }
  void Match(const ScenePair& pair, std::vector<MatchSpan>& out) const override;
  void MatchBatch(const ScenePair* pairs, int count, std::vector<MatchSpan>& out) const override;
  // Scene patches (colour and depth of the organised frame) and their codes; the candidate
  // model points of every subsampled scene point. Null when the frame has no colour or depth
  // (then nothing matches).
  std::unique_ptr<MatchContext> Prepare(const PointCloud& subsampled, const PointCloud* organised, const ImageF* depth,
                                        const Intrinsics* intrinsics) const override;

 private:
  std::shared_ptr<const LpppfModel> model_;
  std::shared_ptr<const PatchAutoencoder> encoder_;
  LpppfMatchOptions options_;
  // Model pairs by quantised 4-D key (dense key space): pairs_[key_begin_[k] .. key_begin_[k+1]).
  struct Pair {
    std::uint32_t ref;
    std::uint32_t other;
    std::uint16_t alpha_bin;
    float alpha;
  };
  std::vector<std::uint32_t> key_begin_;
  std::vector<Pair> pairs_;
  // Pairs of one key are ordered by their reference point: run_end_[k] is the end of the run of
  // pair k's reference (a reference the scene point's code rules out is skipped as a whole).
  std::vector<std::uint32_t> run_end_;
  // Keys with many pairs: their slot in the per-thread cache of allowed runs (-1: none).
  std::vector<std::int32_t> cache_slot_;
  std::uint32_t cache_slots_ = 0;
};

// PpfOptions for LPPPF on a pile: the top cluster only (Sec. 4.1), every pair votes (no common
// feature cut: the codes make a plank's plane pairs distinct), no per-feature deduplication.
PpfOptions LpppfDetectorOptions(PpfOptions base = {});

}  // namespace pickpose
