// pickpose/lpppf/lpppf.cpp: LPPPF model codes and pair matcher (lpppf.h).
#include "pickpose/lpppf/lpppf.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <functional>
#include <sstream>

#include "pickpose/core/error.h"
#include "pickpose/core/file_bytes.h"
#include "pickpose/core/fnv1a.h"
#include "pickpose/core/options.h"
#include "pickpose/io/config.h"
#include "pickpose/ppf/feature.h"

namespace pickpose {
namespace {

// Per subsampled scene point, which model points its code may match (a bit per model point).
struct LpppfContext : MatchContext {
  std::uint64_t id = 0;                  // unique per Prepare call (keys the per-thread run cache)
  std::size_t words = 0;                 // 64-bit words per scene point
  std::vector<std::uint64_t> candidates;  // scene points x words; model point m is bit m & 63 of word m >> 6
  const std::uint64_t* Bits(int scene_point) const { return candidates.data() + static_cast<std::size_t>(scene_point) * words; }
};

// Per-thread scratch of matched entries (spans point into it until the next MatchBatch).
struct Scratch {
  std::vector<PpfModel::Entry> entries;
  std::vector<std::uint32_t> codes;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> ranges;  // per pair: [begin, end)
};
thread_local Scratch scratch;

// Per thread, for one (context, scene reference point): the runs of a key's model pairs whose
// reference point the scene reference's code allows. A scene reference pairs with hundreds of
// partners, many with the same key (a board's face: every pair at one distance), so the runs it
// rules out are skipped once per key instead of once per partner.
struct RunCache {
  std::uint64_t context = 0;
  int ref = -1;
  std::uint32_t generation = 0;
  std::vector<std::uint32_t> stamp;  // per cached key (LpppfMatcher::cache_slot_): the generation that filled it
  std::vector<std::uint32_t> first;  // per cached key: its first run in `runs`
  std::vector<std::uint32_t> count;  // per cached key: its number of runs
  std::vector<std::pair<std::uint32_t, std::uint32_t>> runs;  // [begin, end) into the pairs
};
thread_local RunCache run_cache;
std::atomic<std::uint64_t> next_context_id{1};
// Keys with fewer model pairs are scanned directly (the cache's bookkeeping would cost more).
constexpr std::uint32_t kCachedKeyPairs = 32;

}  // namespace

std::string LpppfMatchOptions::Check() const {
  if (!(candidate_fraction > 0 && candidate_fraction <= 1)) return "candidate_fraction must be in (0, 1]";
  if (!(max_code_distance >= 0 && max_code_distance <= 2)) return "max_code_distance must be in [0, 2] (unit codes; 0: from the code size)";
  if (!(spread_margin >= 0 && spread_margin < 0.5)) return "spread_margin must be in [0, 0.5)";
  return "";
}

double CodeGateDistance(double configured, int code_dim) {
  Require(code_dim >= 1, "LPPPF code gate: code size ", code_dim, " must be at least 1");
  if (configured > 0) return configured;
  const double min_cos = std::min(0.9, 0.5 * std::sqrt(32.0 / code_dim));
  return std::sqrt(2.0 - 2.0 * min_cos);  // |a - b|^2 = 2 - 2 a.b for unit codes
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

namespace {

constexpr char kLpppfMagic[8] = {'P', 'I', 'C', 'K', 'L', 'P', 'F', '\0'};
constexpr std::uint32_t kLpppfVersion = 1;

// The encoder's fingerprint: the codes of two fixed patches (a ramp and a checkerboard), which
// any change of the weights moves.
Eigen::MatrixXf ProbeCodes(const PatchAutoencoder& encoder) {
  const int side = encoder.options().patch_size;
  std::vector<float> probes(2 * static_cast<std::size_t>(side) * side);
  for (int v = 0; v < side; ++v)
    for (int u = 0; u < side; ++u) {
      probes[static_cast<std::size_t>(v) * side + u] = static_cast<float>(u + v) / (2.0f * side);
      probes[static_cast<std::size_t>(side * side + v * side + u)] = ((u / 3 + v / 3) % 2) ? 0.8f : 0.2f;
    }
  return encoder.Encode(probes.data(), 2);
}

struct BlobWriter {
  std::ostringstream out{std::ios::binary};
  Fnv1a hash;
  void Bytes(const void* p, std::size_t n) {
    out.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
    hash.Add(p, n);
  }
  template <class T> void Pod(const T& v) { Bytes(&v, sizeof(T)); }
  void Blob(const std::string& b) { Pod(static_cast<std::uint64_t>(b.size())); Bytes(b.data(), b.size()); }
};

struct BlobReader {
  const std::string& bytes;
  const std::string& path;
  std::size_t at = 0;
  Fnv1a hash;
  void Bytes(void* p, std::size_t n) {
    Require(n <= bytes.size() - at, path, ": truncated LPPPF database (needs ", n, " more bytes, ",
            bytes.size() - at, " left)");
    std::memcpy(p, bytes.data() + at, n);
    hash.Add(bytes.data() + at, n);
    at += n;
  }
  template <class T> T Pod() { T v; Bytes(&v, sizeof(T)); return v; }
  std::string Blob() {
    const auto n = Pod<std::uint64_t>();
    Require(n <= bytes.size() - at, path, ": truncated or corrupt LPPPF database (a block of ", n,
            " bytes does not fit the ", bytes.size() - at, " left)");
    std::string b(static_cast<std::size_t>(n), '\0');
    if (n) Bytes(b.data(), static_cast<std::size_t>(n));
    return b;
  }
};

std::string MatrixBytes(const Eigen::MatrixXf& m) {
  BlobWriter w;
  w.Pod(static_cast<std::uint64_t>(m.rows()));
  w.Pod(static_cast<std::uint64_t>(m.cols()));
  // Row-major on disk, whatever Eigen's storage order.
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) w.Pod(m(r, c));
  return std::move(w.out).str();
}

Eigen::MatrixXf MatrixFromBytes(const std::string& b, const std::string& path, const char* what) {
  BlobReader r{b, path, 0, {}};
  const auto rows = r.Pod<std::uint64_t>(), cols = r.Pod<std::uint64_t>();
  Require(cols > 0 && cols <= 4096 && rows <= (b.size() - r.at) / (4 * cols) && rows * cols * 4 == b.size() - r.at, path,
          ": corrupt LPPPF database (", what, ": ", rows, " x ", cols, " floats in ", b.size() - r.at, " bytes)");
  Eigen::MatrixXf m(static_cast<Eigen::Index>(rows), static_cast<Eigen::Index>(cols));
  for (Eigen::Index i = 0; i < m.rows(); ++i)
    for (Eigen::Index c = 0; c < m.cols(); ++c) m(i, c) = r.Pod<float>();
  return m;
}

}  // namespace

void LpppfModel::Save(const std::string& path, const PatchAutoencoder& encoder) const {
  Require(geometry_ != nullptr, path, ": no LPPPF model to save");
  Require(encoder.options().code_dim == code_dim(), path, ": the encoder makes ", encoder.options().code_dim,
          "-D codes, the model holds ", code_dim(), "-D ones");
  BlobWriter w;
  w.Bytes(kLpppfMagic, sizeof(kLpppfMagic));
  w.Pod(kLpppfVersion);
  w.Blob(OptionsToJson(patch_).dump());
  w.Blob(MatrixBytes(ProbeCodes(encoder)));
  w.Blob(geometry_->Serialize());
  w.Blob(std::string(valid_.begin(), valid_.end()));
  w.Blob(MatrixBytes(codes_));
  const std::uint64_t checksum = w.hash.value;
  w.Pod(checksum);
  const std::string bytes = std::move(w.out).str();
  // A second process sharing the cache sees the old file or the new one, never a prefix.
  ReplaceFileBytes(path, bytes);
}

LpppfModel LpppfModel::Load(const std::string& path, const PatchAutoencoder& encoder) {
  const std::string bytes = ReadFileBytes(path, "LPPPF database");
  BlobReader r{bytes, path, 0, {}};
  char magic[8];
  r.Bytes(magic, sizeof(magic));
  Require(std::memcmp(magic, kLpppfMagic, sizeof(magic)) == 0, path, ": not a pickpose LPPPF database (bad magic)");
  const auto version = r.Pod<std::uint32_t>();
  Require(version == kLpppfVersion, path, ": LPPPF database version ", version, ", this build reads version ",
          kLpppfVersion);
  const std::string patch_json = r.Blob();
  const std::string probe = r.Blob();
  const std::string geometry = r.Blob();
  const std::string valid = r.Blob();
  const std::string codes = r.Blob();
  const std::uint64_t expected = r.hash.value;
  const auto checksum = r.Pod<std::uint64_t>();
  Require(r.at == bytes.size(), path, ": ", bytes.size() - r.at, " unexpected bytes at the end");
  Require(checksum == expected, path, ": corrupt LPPPF database (checksum mismatch: truncated, damaged or "
          "half-written; delete it to rebuild)");
  LpppfModel m;
  try {
    ApplyOptions(nlohmann::json::parse(patch_json), m.patch_, path + ": patch options");
  } catch (const nlohmann::json::exception& e) {
    Fail(path, ": corrupt LPPPF database (patch options: ", e.what(), ")");
  }
  RequireValid(m.patch_, path + ": patch options");
  Require(m.patch_.size == encoder.options().patch_size, path, ": the database's patches have ", m.patch_.size,
          " cells, the encoder takes ", encoder.options().patch_size);
  const Eigen::MatrixXf stored_probe = MatrixFromBytes(probe, path, "encoder fingerprint");
  const Eigen::MatrixXf probe_now = ProbeCodes(encoder);
  Require(stored_probe.rows() == probe_now.rows() && stored_probe.cols() == probe_now.cols() &&
              (stored_probe - probe_now).cwiseAbs().maxCoeff() <= 1e-3f * (1.0f + probe_now.cwiseAbs().maxCoeff()),
          path, ": the codes were made with other patch weights than the ones given (the encoder's fingerprint "
          "differs); rebuild the database with these weights");
  m.geometry_ = std::make_shared<PpfModel>(PpfModel::Deserialize(geometry, path));
  const std::size_t n = m.geometry_->cloud().size();
  m.valid_.assign(valid.begin(), valid.end());
  m.codes_ = MatrixFromBytes(codes, path, "codes");
  Require(m.valid_.size() == n && static_cast<std::size_t>(m.codes_.rows()) == 2 * n &&
              m.codes_.cols() == encoder.options().code_dim,
          path, ": corrupt LPPPF database (", m.valid_.size(), " flags and ", m.codes_.rows(), " x ", m.codes_.cols(),
          " codes for ", n, " points and ", encoder.options().code_dim, "-D codes)");
  Require(m.codes_.allFinite(), path, ": corrupt LPPPF database (codes not finite)");
  return m;
}

Eigen::MatrixXf ScenePatchCodes(const PointCloud& subsampled, const PointCloud& organised, const ImageF& depth,
                                const Intrinsics& intrinsics, const PatchAutoencoder& encoder, const PatchOptions& patch,
                                std::vector<int>* which) {
  which->clear();
  if (!organised.HasColors() || subsampled.empty()) return {};
  Require(subsampled.HasNormals(), "LPPPF: the scene has no normals");
  ImageU8 color(organised.width, organised.height, 3);
  for (std::size_t i = 0; i < organised.colors.size(); ++i)
    for (int c = 0; c < 3; ++c) color.data[3 * i + c] = organised.colors[i][c];
  const ImageF grey = GreyImage(color);
  const PatchFrame frame{&grey, &depth, &intrinsics};
  std::vector<float> patches, one;
  for (std::size_t i = 0; i < subsampled.size(); ++i) {
    if (!SampleScenePatch(frame, subsampled.points[i], subsampled.normals[i], patch, &one)) continue;
    patches.insert(patches.end(), one.begin(), one.end());
    which->push_back(static_cast<int>(i));
  }
  if (which->empty()) return {};
  Eigen::MatrixXf codes = encoder.Encode(patches.data(), which->size());
  NormalizeRows(codes);
  return codes;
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
  const float max_d2 = static_cast<float>(std::pow(g.options().max_pair_distance * g.diameter(), 2));
  const PpfQuantizer& q = g.quantizer();
  const std::uint32_t num_keys = q.NumKeys();
  Require(num_keys < (1u << 28), "LPPPF matcher: ", num_keys, " feature keys are too many for a dense table");
  std::vector<std::uint32_t> keys;
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j || (cloud.points[j] - cloud.points[i]).squaredNorm() > max_d2) continue;
      const PpfFeature f = ComputePpf(cloud.points[i], cloud.normals[i], cloud.points[j], cloud.normals[j]);  // Eq. 4-5
      if (f.distance <= 0) continue;
      const float alpha = PlanarAngle(g.reference_frames()[i] * cloud.points[j]);  // alpha_m, Eq. 8
      keys.push_back(q.Key(f));
      pairs.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j),
                       static_cast<std::uint16_t>(AlphaBin(alpha, g.options().alpha_bins)), alpha});
    }
  // Counting sort by key: the pairs of one key are contiguous, in pair order.
  key_begin_.assign(static_cast<std::size_t>(num_keys) + 1, 0);
  for (std::uint32_t k : keys) ++key_begin_[k + 1];
  for (std::size_t k = 0; k < num_keys; ++k) key_begin_[k + 1] += key_begin_[k];
  pairs_.resize(pairs.size());
  std::vector<std::uint32_t> fill(key_begin_.begin(), key_begin_.end() - 1);
  for (std::size_t p = 0; p < pairs.size(); ++p) pairs_[fill[keys[p]]++] = pairs[p];
  run_end_.resize(pairs_.size());
  for (std::size_t k = 0; k < num_keys; ++k) {
    const std::uint32_t b = key_begin_[k], e = key_begin_[k + 1];
    for (std::uint32_t i = e; i > b; --i) {
      const std::uint32_t p = i - 1;
      run_end_[p] = (p + 1 < e && pairs_[p + 1].ref == pairs_[p].ref) ? run_end_[p + 1] : p + 1;
    }
  }
  // Keys with many pairs get a slot in the per-thread run cache (MatchBatch).
  cache_slot_.assign(num_keys, -1);
  for (std::size_t k = 0; k < num_keys; ++k)
    if (key_begin_[k + 1] - key_begin_[k] >= kCachedKeyPairs) cache_slot_[k] = static_cast<std::int32_t>(cache_slots_++);
}

std::size_t LpppfMatcher::NumModelReferences() const { return model_->geometry()->cloud().size(); }

std::unique_ptr<MatchContext> LpppfMatcher::Prepare(const PointCloud& subsampled, const PointCloud* organised,
                                                    const ImageF* depth, const Intrinsics* intrinsics) const {
  if (!organised || !depth || !intrinsics || !organised->HasColors() || subsampled.empty()) return nullptr;
  std::vector<int> which;
  const Eigen::MatrixXf codes =
      ScenePatchCodes(subsampled, *organised, *depth, *intrinsics, *encoder_, model_->patch_options(), &which);
  const std::size_t n_model = model_->geometry()->cloud().size();
  auto ctx = std::make_unique<LpppfContext>();
  ctx->id = next_context_id++;
  ctx->words = (n_model + 63) / 64;
  ctx->candidates.assign(subsampled.size() * ctx->words, 0);
  if (which.empty()) return ctx;
  // Eq. 7 on unit codes: |a - b|^2 = 2 - 2 a.b; the nearer of each model point's two codes.
  const Eigen::MatrixXf dots = codes * model_->codes().transpose();  // scene x (2 x model)
  const double gate = CodeGateDistance(options_.max_code_distance, model_->code_dim());
  const float min_dot = static_cast<float>(1.0 - 0.5 * gate * gate);
  std::vector<float> sim(n_model), sorted;
  std::size_t n_valid = 0;
  for (std::size_t m = 0; m < n_model; ++m) n_valid += model_->valid()[m] ? 1 : 0;
  const std::size_t keep = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(options_.candidate_fraction * n_valid)));
  for (std::size_t w = 0; w < which.size(); ++w) {
    sorted.clear();
    for (std::size_t m = 0; m < n_model; ++m) {
      sim[m] = model_->valid()[m] ? std::max(dots(static_cast<Eigen::Index>(w), static_cast<Eigen::Index>(2 * m)),
                                             dots(static_cast<Eigen::Index>(w), static_cast<Eigen::Index>(2 * m + 1)))
                                  : -2.0f;
      if (model_->valid()[m]) sorted.push_back(sim[m]);
    }
    // The scene point's threshold: its keep-th best similarity, and at least min_dot.
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(keep - 1), sorted.end(), std::greater<float>());
    const float threshold = std::max(min_dot, sorted[keep - 1]);
    std::uint64_t* bits = ctx->candidates.data() + static_cast<std::size_t>(which[w]) * ctx->words;
    for (std::size_t m = 0; m < n_model; ++m)
      if (sim[m] >= threshold) bits[m >> 6] |= 1ull << (m & 63);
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
  const std::uint32_t a = static_cast<std::uint32_t>(q.angle_bins);
  const int limits[4] = {q.distance_bins, q.angle_bins, q.angle_bins, q.angle_bins};
  const std::uint32_t strides[4] = {a * a * a, a * a, a, 1};  // PpfQuantizer::KeyOfBins
  const float margin = static_cast<float>(options_.spread_margin);
  // A matched model pair: its entry and its vote code.
  const auto emit = [&s](const Pair& mp) {
    PpfModel::Entry e;
    e.ref = mp.ref;
    e.alpha_bin = mp.alpha_bin;
    e.alpha = mp.alpha;
    s.entries.push_back(e);
    s.codes.push_back((e.ref << 5) | e.alpha_bin);
  };
  for (int p = 0; p < count; ++p) {
    const ScenePair& pair = pairs[p];
    const auto begin = static_cast<std::uint32_t>(s.entries.size());
    const auto* ctx = static_cast<const LpppfContext*>(pair.context);
    if (ctx != nullptr) {
      // The candidate bits of both scene points, read in the loop below.
      const std::uint64_t* ref_bits = ctx->Bits(pair.ref);
      const std::uint64_t* other_bits = ctx->Bits(pair.other);
      RunCache& rc = run_cache;
      if (rc.context != ctx->id || rc.ref != pair.ref) {  // another reference: a new generation
        if (rc.stamp.size() != cache_slots_ || ++rc.generation == 0) {
          rc.stamp.assign(cache_slots_, 0);
          rc.first.assign(cache_slots_, 0);
          rc.count.assign(cache_slots_, 0);
          rc.generation = 1;
        }
        rc.context = ctx->id;
        rc.ref = pair.ref;
        rc.runs.clear();
      }
      // The 4-D key and its neighbours near bin borders (Vidal 2018, as HashPairMatcher).
      float coord[4];
      q.Coordinates(pair.feature, coord);
      std::uint32_t parts[4][2];
      int counts[4];
      for (int d = 0; d < 4; ++d) {
        const int b = static_cast<int>(coord[d]);
        parts[d][0] = static_cast<std::uint32_t>(b) * strides[d];
        counts[d] = 1;
        const float frac = coord[d] - static_cast<float>(b);
        if (frac < margin && b > 0) parts[d][counts[d]++] = static_cast<std::uint32_t>(b - 1) * strides[d];
        else if (frac > 1.0f - margin && b + 1 < limits[d]) parts[d][counts[d]++] = static_cast<std::uint32_t>(b + 1) * strides[d];
      }
      for (int i0 = 0; i0 < counts[0]; ++i0)
        for (int i1 = 0; i1 < counts[1]; ++i1)
          for (int i2 = 0; i2 < counts[2]; ++i2)
            for (int i3 = 0; i3 < counts[3]; ++i3) {
              const std::uint32_t key = parts[0][i0] + parts[1][i1] + parts[2][i2] + parts[3][i3];
              const std::uint32_t end = key_begin_[key + 1];
              if (const std::int32_t slot = cache_slot_[key]; slot >= 0) {
                // The allowed runs of this key for this reference, found once (RunCache).
                if (rc.stamp[slot] != rc.generation) {
                  rc.stamp[slot] = rc.generation;
                  rc.first[slot] = static_cast<std::uint32_t>(rc.runs.size());
                  for (std::uint32_t k = key_begin_[key]; k < end; k = run_end_[k]) {
                    const std::uint32_t m = pairs_[k].ref;
                    if ((ref_bits[m >> 6] >> (m & 63)) & 1u) rc.runs.emplace_back(k, run_end_[k]);
                  }
                  rc.count[slot] = static_cast<std::uint32_t>(rc.runs.size()) - rc.first[slot];
                }
                for (std::uint32_t r = rc.first[slot], r_end = r + rc.count[slot]; r < r_end; ++r)
                  for (std::uint32_t k = rc.runs[r].first; k < rc.runs[r].second; ++k) {
                    const Pair& mp = pairs_[k];
                    if (!((other_bits[mp.other >> 6] >> (mp.other & 63)) & 1u)) continue;
                    emit(mp);
                  }
                continue;
              }
              for (std::uint32_t k = key_begin_[key]; k < end; ++k) {
                const Pair& mp = pairs_[k];
                // Eq. 7's code part: both points' codes near the scene points' codes (a
                // reference ruled out skips its whole run).
                if (!((ref_bits[mp.ref >> 6] >> (mp.ref & 63)) & 1u)) {
                  k = run_end_[k] - 1;
                  continue;
                }
                if (!((other_bits[mp.other >> 6] >> (mp.other & 63)) & 1u)) continue;
                emit(mp);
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
