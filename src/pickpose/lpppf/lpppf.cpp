// pickpose/lpppf/lpppf.cpp: LPPPF model codes and pair matcher (lpppf.h).
#include "pickpose/lpppf/lpppf.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/ppf/feature.h"

namespace pickpose {
namespace {

constexpr std::uint32_t kFar = 0xFFFFFFFFu;

// Candidate model points of every subsampled scene point (-1 padded), from the codes.
struct LpppfContext : MatchContext {
  int k = 0;
  std::vector<std::int32_t> candidates;  // scene points x k
  const std::int32_t* Of(int i) const { return candidates.data() + static_cast<std::size_t>(i) * k; }
};

// Per-thread scratch of matched entries (spans point into it until the next MatchBatch).
struct Scratch {
  std::vector<PpfModel::Entry> entries;
  std::vector<std::uint32_t> codes;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges;  // per pair: [begin, end)
};
thread_local Scratch scratch;

}  // namespace

std::string LpppfMatchOptions::Check() const {
  if (code_neighbors < 1 || code_neighbors > 256) return "code_neighbors must be in [1, 256]";
  if (!(max_code_distance > 0 && max_code_distance <= 2)) return "max_code_distance must be in (0, 2] (unit codes)";
  if (!(ppf_tolerance >= 0.5 && ppf_tolerance <= 4)) return "ppf_tolerance must be in [0.5, 4] bins";
  return "";
}

LpppfModel LpppfModel::Build(const Mesh& mesh, const PpfModelOptions& model_options, const PatchAutoencoder& encoder,
                             const PatchOptions& patch) {
  Require(mesh.HasTexture(), "LPPPF model: the mesh has no texture (a board scan is needed for the patch codes)");
  RequireValid(patch, "LPPPF patch options");
  Require(patch.size == encoder.options().patch_size, "LPPPF model: patches of ", patch.size,
          " cells, the encoder takes ", encoder.options().patch_size);
  LpppfModel m;
  m.patch_ = patch;
  auto geometry = std::make_shared<PpfModel>(PpfModel::FromMesh(mesh, model_options));
  const PointCloud& cloud = geometry->cloud();
  Require(cloud.size() < (1u << 26), "LPPPF model: too many points");
  const ImageF grey = GreyImage(mesh.texture);
  const std::size_t cells = static_cast<std::size_t>(patch.cells());
  std::vector<float> patches, one;
  std::vector<int> which;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const SurfaceLookup lookup = TexturedMeshLookup(mesh, grey, cloud.normals[i], 0.001);
    if (!SampleTangentPatch(lookup, cloud.points[i], cloud.normals[i], Vec3f::UnitX(), patch, &one)) continue;
    patches.insert(patches.end(), one.begin(), one.end());
    FlipPatch(one.data(), static_cast<int>(cells));
    patches.insert(patches.end(), one.begin(), one.end());
    which.push_back(static_cast<int>(i));
  }
  Require(!which.empty(), "LPPPF model: no sampled point has a valid texture patch");
  Eigen::MatrixXf codes = encoder.Encode(patches.data(), 2 * which.size());
  NormalizeRows(codes);
  m.codes_ = Eigen::MatrixXf::Zero(static_cast<Eigen::Index>(2 * cloud.size()), codes.cols());
  m.valid_.assign(cloud.size(), 0);
  for (std::size_t w = 0; w < which.size(); ++w) {
    m.codes_.row(2 * which[w]) = codes.row(static_cast<Eigen::Index>(2 * w));
    m.codes_.row(2 * which[w] + 1) = codes.row(static_cast<Eigen::Index>(2 * w + 1));
    m.valid_[which[w]] = 1;
  }
  m.geometry_ = std::move(geometry);
  return m;
}

LpppfMatcher::LpppfMatcher(std::shared_ptr<const LpppfModel> model, std::shared_ptr<const PatchAutoencoder> encoder,
                           const LpppfMatchOptions& options)
    : model_(std::move(model)), encoder_(std::move(encoder)), options_(options) {
  Require(model_ && encoder_, "LPPPF matcher: needs a model and an encoder");
  RequireValid(options_, "LPPPF match options");
  Require(encoder_->options().code_dim == model_->code_dim(), "LPPPF matcher: the model's codes have ", model_->code_dim(),
          " dimensions, the encoder gives ", encoder_->options().code_dim, " (built with another network?)");
  const PpfModel& g = *model_->geometry();
  const PointCloud& cloud = g.cloud();
  const std::size_t n = cloud.size();
  Require(n * n <= (1ull << 28), "LPPPF matcher: ", n, " model points are too many for the pair table");
  pair_bins_.assign(n * n, kFar);
  pair_alpha_.assign(n * n, 0);
  pair_alpha_value_.assign(n * n, 0.0f);
  const float max_d2 = static_cast<float>(std::pow(g.options().max_pair_distance * g.diameter(), 2));
  const PpfQuantizer& q = g.quantizer();
  Require(q.distance_bins < 256 && q.angle_bins < 256, "LPPPF matcher: at most 255 bins per feature dimension");
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j || (cloud.points[j] - cloud.points[i]).squaredNorm() > max_d2) continue;
      const PpfFeature f = ComputePpf(cloud.points[i], cloud.normals[i], cloud.points[j], cloud.normals[j]);  // Eq. 4-5
      if (f.distance <= 0) continue;
      int bins[4];
      q.Bins(f, bins);
      pair_bins_[i * n + j] = static_cast<std::uint32_t>(bins[0]) | (static_cast<std::uint32_t>(bins[1]) << 8) |
                              (static_cast<std::uint32_t>(bins[2]) << 16) | (static_cast<std::uint32_t>(bins[3]) << 24);
      const float alpha = PlanarAngle(g.reference_frames()[i] * cloud.points[j]);  // alpha_m, Eq. 8
      pair_alpha_[i * n + j] = static_cast<std::uint8_t>(AlphaBin(alpha, g.options().alpha_bins));
      pair_alpha_value_[i * n + j] = alpha;
    }
}

std::size_t LpppfMatcher::NumModelReferences() const { return model_->geometry()->cloud().size(); }

std::unique_ptr<MatchContext> LpppfMatcher::Prepare(const PointCloud& subsampled, const PointCloud* organised,
                                                    const ImageF* depth, const Intrinsics* intrinsics) const {
  if (!organised || !depth || !intrinsics || !organised->HasColors() || subsampled.empty()) return nullptr;
  Require(subsampled.HasNormals(), "LPPPF: the scene has no normals");
  ImageU8 color(organised->width, organised->height, 3);
  for (std::size_t i = 0; i < organised->colors.size(); ++i)
    for (int c = 0; c < 3; ++c) color.data[3 * i + c] = organised->colors[i][c];
  const ImageF grey = GreyImage(color);
  const PatchFrame frame{&grey, depth, intrinsics};
  const PatchOptions& patch = model_->patch_options();
  std::vector<float> patches, one;
  std::vector<int> which;
  for (std::size_t i = 0; i < subsampled.size(); ++i) {
    if (!SampleScenePatch(frame, subsampled.points[i], subsampled.normals[i], patch, &one)) continue;
    patches.insert(patches.end(), one.begin(), one.end());
    which.push_back(static_cast<int>(i));
  }
  auto ctx = std::make_unique<LpppfContext>();
  ctx->k = options_.code_neighbors;
  ctx->candidates.assign(subsampled.size() * static_cast<std::size_t>(ctx->k), -1);
  if (which.empty()) return ctx;
  Eigen::MatrixXf codes = encoder_->Encode(patches.data(), which.size());
  NormalizeRows(codes);
  // Eq. 7 on unit codes: |a - b|^2 = 2 - 2 a.b; the nearer of each model point's two codes.
  const Eigen::MatrixXf dots = codes * model_->codes().transpose();  // scene x (2 x model)
  const std::size_t n_model = model_->geometry()->cloud().size();
  const float min_dot = static_cast<float>(1.0 - 0.5 * options_.max_code_distance * options_.max_code_distance);
  std::vector<std::pair<float, int>> best;
  for (std::size_t w = 0; w < which.size(); ++w) {
    best.clear();
    for (std::size_t m = 0; m < n_model; ++m) {
      if (!model_->valid()[m]) continue;
      const float d = std::max(dots(static_cast<Eigen::Index>(w), static_cast<Eigen::Index>(2 * m)),
                               dots(static_cast<Eigen::Index>(w), static_cast<Eigen::Index>(2 * m + 1)));
      if (d >= min_dot) best.emplace_back(d, static_cast<int>(m));
    }
    const std::size_t k = std::min<std::size_t>(best.size(), static_cast<std::size_t>(ctx->k));
    std::partial_sort(best.begin(), best.begin() + static_cast<std::ptrdiff_t>(k), best.end(),
                      [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    std::int32_t* out = ctx->candidates.data() + static_cast<std::size_t>(which[w]) * ctx->k;
    for (std::size_t c = 0; c < k; ++c) out[c] = best[c].second;
  }
  return ctx;
}

void LpppfMatcher::Match(const ScenePair& pair, std::vector<MatchSpan>& out) const { MatchBatch(&pair, 1, out); }

void LpppfMatcher::MatchBatch(const ScenePair* pairs, int count, std::vector<MatchSpan>& out) const {
  Scratch& s = scratch;
  s.entries.clear();
  s.codes.clear();
  s.ranges.clear();
  const PpfModel& g = *model_->geometry();
  const PpfQuantizer& q = g.quantizer();
  const std::size_t n = g.cloud().size();
  const float tol = static_cast<float>(options_.ppf_tolerance);
  for (int p = 0; p < count; ++p) {
    const ScenePair& pair = pairs[p];
    const auto begin = static_cast<std::uint32_t>(s.entries.size());
    const auto* ctx = static_cast<const LpppfContext*>(pair.context);
    if (ctx != nullptr) {
      float coord[4];
      q.Coordinates(pair.feature, coord);
      const std::int32_t* cr = ctx->Of(pair.ref);
      const std::int32_t* ci = ctx->Of(pair.other);
      for (int a = 0; a < ctx->k && cr[a] >= 0; ++a) {
        const std::size_t row = static_cast<std::size_t>(cr[a]) * n;
        for (int b = 0; b < ctx->k && ci[b] >= 0; ++b) {
          const std::size_t cell = row + static_cast<std::size_t>(ci[b]);
          const std::uint32_t bins = pair_bins_[cell];
          if (bins == kFar) continue;
          bool near = true;
          for (int d = 0; d < 4 && near; ++d)
            near = std::abs(coord[d] - (static_cast<float>((bins >> (8 * d)) & 0xFFu) + 0.5f)) <= tol;
          if (!near) continue;
          PpfModel::Entry e;
          e.ref = static_cast<std::uint32_t>(cr[a]);
          e.alpha_bin = pair_alpha_[cell];
          e.alpha = pair_alpha_value_[cell];
          s.entries.push_back(e);
          s.codes.push_back((e.ref << 5) | e.alpha_bin);
        }
      }
    }
    s.ranges.emplace_back(begin, static_cast<std::uint32_t>(s.entries.size()));
  }
  for (int p = 0; p < count; ++p) {
    const auto [b, e] = s.ranges[static_cast<std::size_t>(p)];
    if (b == e) continue;
    MatchSpan span;
    span.group = 0;
    span.begin = s.entries.data() + b;
    span.end = s.entries.data() + e;
    span.codes = s.codes.data() + b;
    span.pair = static_cast<std::uint32_t>(p);
    out.push_back(span);
  }
}

PpfOptions LpppfDetectorOptions(PpfOptions base) {
  base.segment = true;
  base.common_features = 0;
  base.deduplicate_votes = false;
  base.calibration.clear();  // the PPF calibration is fitted on PPF's scores of LM-O objects
  return base;
}

}  // namespace pickpose
