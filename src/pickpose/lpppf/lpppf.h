// pickpose/lpppf/lpppf.h: the local patch point pair feature (plank paper Sec. 3-4).
//
// F_l(m1, m2) = [PPF(m1, m2), l1, l2] (Eq. 6): the 4-D point pair feature (Eq. 4-5) and the
// texture codes l1, l2 of the patches around both points (learn/patch.h, learn/autoencoder.h).
// Offline (Sec. 3, Fig. 7), LpppfModel holds the model's sampled points (a PpfModel: points,
// normals, reference frames, quantiser) and the unit code of every point's scan patch (two per
// point: the patch and the patch turned by 180 degrees, as the grain's sign is unknown).
// Online (Sec. 4.2), the matcher (a PairMatcher for the PPF voting engine, ppf/detector.h)
// matches a scene pair (s_r, s_i) to the model pairs (m_r, m_i) near it in F_l (Eq. 7). A 68-D
// kd-tree over all model pairs is slow (issue 12); instead, per scene point the model points
// whose codes are nearest (the `code_neighbors` nearest within `max_code_distance`) are found
// once per frame (one matrix product), and a pair matches when both points' model candidates
// form a model pair whose 4-D feature lies within `ppf_tolerance` bins of the scene pair's.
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
  int code_neighbors = 12;         // model points per scene point (nearest codes)
  double max_code_distance = 0.6;  // unit codes: larger Euclidean distances never match (Eq. 7)
  double ppf_tolerance = 1.0;      // bins: the scene feature within this of the model pair's bin centre, per dimension

  template <class V> void Visit(V& v) {
    v("code_neighbors", code_neighbors, "count", "model points a scene point may match (nearest texture codes)");
    v("max_code_distance", max_code_distance, "1", "largest distance between unit texture codes that matches (Eq. 7)");
    v("ppf_tolerance", ppf_tolerance, "bins", "a model pair matches when the scene pair's 4-D feature lies within this many bins of its own");
  }
  std::string Check() const;
};

class LpppfModel {
 public:
  // From a textured mesh in metres (uvs and texture: the board's scan): a PpfModel of its
  // surface samples and the codes of their scan patches. Throws Error for a mesh without a
  // texture, or when no sampled point has a valid patch.
  static LpppfModel Build(const Mesh& mesh, const PpfModelOptions& model_options, const PatchAutoencoder& encoder,
                          const PatchOptions& patch);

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
  // Model pair table (N x N): 4-D bins packed in 4 bytes (0xFFFFFFFF: beyond the diameter) and
  // the alpha_m bin.
  std::vector<std::uint32_t> pair_bins_;
  std::vector<std::uint8_t> pair_alpha_;
  std::vector<float> pair_alpha_value_;
};

// PpfOptions for LPPPF on a pile: the top cluster only (Sec. 4.1), every pair votes (no common
// feature cut: the codes make a plank's plane pairs distinct), no per-feature deduplication.
PpfOptions LpppfDetectorOptions(PpfOptions base = {});

}  // namespace pickpose
