#include "pickpose/ppf/model.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <sstream>
#include <unordered_map>

#include <Eigen/Eigenvalues>

#include "pickpose/core/error.h"
#include "pickpose/core/file_bytes.h"
#include "pickpose/core/fnv1a.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/sampling.h"

namespace pickpose {

namespace {

constexpr std::uint64_t kEmpty = ~std::uint64_t{0};
constexpr char kMagic[8] = {'P', 'I', 'C', 'K', 'P', 'P', 'F', '\0'};
// Version 2 ends with the FNV-1a checksum of every byte before it (version 1 had none).
constexpr std::uint32_t kVersion = 2;

// Keeps points whose normal differs by more than `angle` from every kept point of its voxel
// (Vidal et al. 2018, Sec. 3.1; Hinterstoisser et al. 2016).
PointCloud ThinByVoxelAndNormal(const PointCloud& dense, float step, double angle) {
  const float cos_limit = static_cast<float>(std::cos(angle));
  std::unordered_map<std::uint64_t, std::vector<int>> kept;
  std::vector<int> keep;
  for (std::size_t i = 0; i < dense.size(); ++i) {
    const Vec3f& p = dense.points[i];
    const Eigen::Vector3i c((p / step).array().floor().cast<int>());
    auto& list = kept[VoxelKey(c)];
    bool distinct = true;
    for (int k : list) {
      if (dense.normals[k].dot(dense.normals[i]) > cos_limit) { distinct = false; break; }
    }
    if (distinct) { list.push_back(static_cast<int>(i)); keep.push_back(static_cast<int>(i)); }
  }
  std::sort(keep.begin(), keep.end());
  PointCloud out = dense.Select(keep);
  return out;
}

// lambda_mid / lambda_max of the points' covariance (0 for collinear or coincident points).
double PlanarityRatio(const std::vector<Vec3f>& points) {
  Eigen::Vector3d mu = Eigen::Vector3d::Zero();
  int n = 0;
  for (const auto& p : points) if (p.allFinite()) { mu += p.cast<double>(); ++n; }
  if (n < 3) return 0;
  mu /= n;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) {
    if (!p.allFinite()) continue;
    const Eigen::Vector3d d = p.cast<double>() - mu;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov / n);
  const Eigen::Vector3d ev = eig.eigenvalues();
  if (!(ev(2) > 0)) return 0;
  return ev(1) / ev(2);
}

void RequireNotDegenerate(const std::vector<Vec3f>& points, double diameter, const std::string& what) {
  Require(diameter > 0 && std::isfinite(diameter), what, ": all points coincide (diameter 0): no pose can be defined");
  Require(PlanarityRatio(points) > 1e-8, what, ": all points are collinear: the rotation about their line is undefined");
}

// ---- binary I/O -------------------------------------------------------------------------------
struct Writer {
  std::ostream& out;
  Fnv1a hash;
  void Bytes(const void* p, std::size_t n) {
    out.write(static_cast<const char*>(p), static_cast<std::streamsize>(n));
    hash.Add(p, n);
  }
  template <class T> void Pod(const T& v) { Bytes(&v, sizeof(T)); }
  void String(const std::string& s) { Pod(static_cast<std::uint32_t>(s.size())); Bytes(s.data(), s.size()); }
  template <class T> void Vector(const std::vector<T>& v) {
    Pod(static_cast<std::uint64_t>(v.size()));
    if (!v.empty()) Bytes(v.data(), v.size() * sizeof(T));
  }
};

struct Reader {
  const char* data;  // the next unread byte
  std::string path;
  std::uint64_t remaining;
  Fnv1a hash;
  void Bytes(void* p, std::size_t n) {
    Require(n <= remaining, path, ": truncated PPF model file (needs ", n, " more bytes, ", remaining, " left)");
    if (n) std::memcpy(p, data, n);
    data += n;
    remaining -= n;
    hash.Add(p, n);
  }
  template <class T> T Pod() { T v; Bytes(&v, sizeof(T)); return v; }
  std::string String() {
    const auto n = Pod<std::uint32_t>();
    Require(n <= remaining && n < (1u << 20), path, ": corrupt string length ", n);
    std::string s(n, '\0');
    Bytes(s.data(), n);
    return s;
  }
  template <class T> std::vector<T> Vector() {
    const auto n = Pod<std::uint64_t>();
    Require(n <= remaining / sizeof(T), path, ": truncated or corrupt PPF model file (an array of ", n,
            " elements does not fit the ", remaining, " bytes left)");
    std::vector<T> v(n);
    if (n) Bytes(v.data(), n * sizeof(T));
    return v;
  }
};

struct OptionsWriter {
  Writer* w;
  void operator()(const char* name, bool& v, const char*, const char*) { w->String(name); w->Pod<std::uint8_t>(v); }
  void operator()(const char* name, int& v, const char*, const char*) { w->String(name); w->Pod<std::int32_t>(v); }
  void operator()(const char* name, double& v, const char*, const char*) { w->String(name); w->Pod(v); }
  void operator()(const char* name, std::string& v, const char*, const char*) { w->String(name); w->String(v); }
};
struct OptionsReader {
  Reader* r;
  void Name(const char* name) {
    const std::string got = r->String();
    Require(got == name, r->path, ": expected option '", name, "' in the PPF model file, found '", got, "'");
  }
  void operator()(const char* name, bool& v, const char*, const char*) { Name(name); v = r->Pod<std::uint8_t>() != 0; }
  void operator()(const char* name, int& v, const char*, const char*) { Name(name); v = r->Pod<std::int32_t>(); }
  void operator()(const char* name, double& v, const char*, const char*) { Name(name); v = r->Pod<double>(); }
  void operator()(const char* name, std::string& v, const char*, const char*) { Name(name); v = r->String(); }
};

}  // namespace

std::string PpfModelOptions::Check() const {
  if (method != "ppf" && method != "cppf") return "method must be 'ppf' or 'cppf', got '" + method + "'";
  if (!(tau_d > 0.005 && tau_d <= 0.5)) return "tau_d must be in (0.005, 0.5] (fraction of the diameter)";
  if (angle_bins < 4 || angle_bins > 90) return "angle_bins must be in [4, 90]";
  if (alpha_bins < 4 || alpha_bins > 32) return "alpha_bins must be in [4, 32]";
  if (!(thin_normal_angle >= 0 && thin_normal_angle <= M_PI)) return "thin_normal_angle must be in [0, pi] radians";
  if (!(max_pair_distance > tau_d && max_pair_distance <= 2.0)) return "max_pair_distance must be in (tau_d, 2] (fraction of the diameter)";
  if (dense_samples_per_step2 < 1 || dense_samples_per_step2 > 1000) return "dense_samples_per_step2 must be in [1, 1000]";
  // The product in 64 bits: each count may be anything a config or database file holds (a product
  // of ints overflowed, undefined behaviour found by fuzz_ppf_model).
  if (hue_bins < 1 || saturation_bins < 1 || value_bins < 1 ||
      std::int64_t{hue_bins} * saturation_bins * value_bins > 4096)
    return "hue_bins, saturation_bins and value_bins must be >= 1 with a product <= 4096";
  if (!(grey_saturation >= 0 && grey_saturation < 1)) return "grey_saturation must be in [0, 1)";
  if (cloud_normal_neighbors < 3) return "cloud_normal_neighbors must be >= 3";
  return "";
}

std::uint32_t ColorCode(const Rgb8& rgb, const PpfModelOptions& o) {
  // HSV (Choi & Christensen 2012 use HSV for its robustness to illumination).
  const float r = rgb[0] / 255.0f, g = rgb[1] / 255.0f, b = rgb[2] / 255.0f;
  const float mx = std::max({r, g, b}), mn = std::min({r, g, b});
  const float v = mx, s = mx > 0 ? (mx - mn) / mx : 0.0f;
  float h = 0;
  if (mx > mn) {
    if (mx == r) h = 60.0f * std::fmod((g - b) / (mx - mn), 6.0f);
    else if (mx == g) h = 60.0f * ((b - r) / (mx - mn) + 2.0f);
    else h = 60.0f * ((r - g) / (mx - mn) + 4.0f);
    if (h < 0) h += 360.0f;
  }
  const auto bin = [](float x, int n) { return std::clamp(static_cast<int>(x * n), 0, n - 1); };
  const int hb = s < o.grey_saturation ? 0 : bin(h / 360.0f, o.hue_bins);
  const int sb = bin(s, o.saturation_bins);
  const int vb = bin(v, o.value_bins);
  return static_cast<std::uint32_t>((hb * o.saturation_bins + sb) * o.value_bins + vb);
}

void PpfModel::BuildDenseIndex() {
  Require(cloud_.size() < (1u << 27), "PPF model: ", cloud_.size(), " points are too many (at most 2^27)");
  vote_codes_.resize(entries_.size());
  for (std::size_t i = 0; i < entries_.size(); ++i) vote_codes_[i] = (entries_[i].ref << 5) | entries_[i].alpha_bin;
  dense_slot_.clear();
  if (options_.UsesColor()) return;
  dense_slot_.assign(quantizer_.NumKeys(), -1);
  for (std::size_t s = 0; s < slot_keys_.size(); ++s)
    if (slot_keys_[s] != kEmpty && slot_keys_[s] < dense_slot_.size()) dense_slot_[slot_keys_[s]] = static_cast<std::int32_t>(s);
}

std::int64_t PpfModel::FindHashed(std::uint64_t key) const {
  if (slot_keys_.empty()) return -1;
  const std::size_t mask = slot_keys_.size() - 1;
  for (std::size_t s = HashKey(key) & mask;; s = (s + 1) & mask) {
    if (slot_keys_[s] == key) return static_cast<std::int64_t>(s);
    if (slot_keys_[s] == kEmpty) return -1;
  }
}

std::size_t PpfModel::CommonSlotSize(double fraction) const {
  Require(fraction >= 0 && fraction < 1, "PpfModel::CommonSlotSize: fraction ", fraction, " is not in [0, 1)");
  // Entries per slot size, then the sizes from the largest down while their entries fit.
  std::vector<std::size_t> entries_of_size;
  for (std::size_t s = 0; s + 1 < slot_begin_.size(); ++s) {
    const std::size_t n = slot_begin_[s + 1] - slot_begin_[s];
    if (n >= entries_of_size.size()) entries_of_size.resize(n + 1, 0);
    entries_of_size[n] += n;
  }
  const double budget = fraction * static_cast<double>(entries_.size());
  double above = 0;  // entries in slots larger than the candidate size
  std::size_t size = entries_of_size.empty() ? 0 : entries_of_size.size() - 1;
  while (size > 0 && above + static_cast<double>(entries_of_size[size]) <= budget) above += entries_of_size[size--];
  return size;
}

PpfModel PpfModel::FromMesh(const Mesh& mesh, const PpfModelOptions& options) {
  RequireValid(options, "PPF model options");
  Require(!mesh.vertices.empty(), "PPF model: the mesh has no vertices");
  Require(!mesh.faces.empty(), "PPF model: the mesh has no faces (use a point cloud model instead)");
  for (const auto& v : mesh.vertices) Require(v.allFinite(), "PPF model: the mesh has non-finite vertices");
  const double diameter = Diameter(mesh.vertices);
  RequireNotDegenerate(mesh.vertices, diameter, "PPF model mesh");
  const double area = SurfaceArea(mesh);
  Require(area > 0, "PPF model: the mesh has zero surface area");
  const double step = options.tau_d * diameter;
  const double wanted = area / (step * step) * options.dense_samples_per_step2;
  const int count = static_cast<int>(std::clamp(wanted, 2000.0, 400000.0));
  Rng rng(static_cast<std::uint64_t>(options.seed));
  const PointCloud dense = SampleSurface(mesh, count, rng);
  PpfModel model;
  model.options_ = options;
  model.diameter_ = diameter;
  model.cloud_ = ThinByVoxelAndNormal(dense, static_cast<float>(step), options.thin_normal_angle);
  if (!options.UsesColor()) model.cloud_.colors.clear();
  Require(!options.UsesColor() || model.cloud_.HasColors(),
          "CPPF model: the mesh has no vertex colours (use method ppf)");
  const Bounds b = ComputeBounds(mesh.vertices);
  model.center_ = 0.5f * (b.min + b.max);
  model.Build();
  return model;
}

PpfModel PpfModel::FromCloud(const PointCloud& input, const PpfModelOptions& options) {
  RequireValid(options, "PPF model options");
  const PointCloud cloud = input.Finite();
  Require(!cloud.empty(), "PPF model: the cloud has no finite points");
  const double diameter = Diameter(cloud.points);
  RequireNotDegenerate(cloud.points, diameter, "PPF model cloud");
  const double step = options.tau_d * diameter;
  PpfModel model;
  model.options_ = options;
  model.diameter_ = diameter;
  if (cloud.HasNormals()) {
    PointCloud normalised = cloud;
    std::vector<int> keep;
    for (std::size_t i = 0; i < normalised.size(); ++i) {
      const float n = normalised.normals[i].norm();
      if (std::isfinite(n) && n > 1e-6f) { normalised.normals[i] /= n; keep.push_back(static_cast<int>(i)); }
    }
    Require(!keep.empty(), "PPF model: every normal of the cloud is zero or NaN");
    model.cloud_ = ThinByVoxelAndNormal(normalised.Select(keep), static_cast<float>(step), options.thin_normal_angle);
  } else {
    // Normals from full-resolution moments around each voxel, oriented away from the centroid.
    model.cloud_ = VoxelDownsampleWithNormals(cloud, static_cast<float>(step), Vec3f::Zero(), true);
    Require(model.cloud_.size() >= 2, "PPF model: no normals could be estimated from the cloud (",
            cloud.size(), " points, too sparse or degenerate at a step of ", step, " m)");
  }
  if (!options.UsesColor()) model.cloud_.colors.clear();
  Require(!options.UsesColor() || model.cloud_.HasColors(), "CPPF model: the cloud has no colours (use method ppf)");
  const Bounds b = ComputeBounds(cloud.points);
  model.center_ = 0.5f * (b.min + b.max);
  model.Build();
  return model;
}

void PpfModel::SetKeyOptions() {
  uses_color_ = options_.UsesColor();
  color_codes_ = static_cast<std::uint64_t>(options_.hue_bins) * options_.saturation_bins * options_.value_bins;
}

void PpfModel::Build() {
  SetKeyOptions();
  const std::size_t n = cloud_.size();
  Require(n >= 2 && n < (1u << 31), "PPF model: ", n, " sampled points (need at least 2)");
  quantizer_.distance_step = static_cast<float>(options_.tau_d * diameter_);
  quantizer_.angle_bins = options_.angle_bins;
  quantizer_.distance_bins = static_cast<int>(std::ceil(options_.max_pair_distance / options_.tau_d)) + 1;
  RequireValid(quantizer_, "PPF quantiser");
  frames_.resize(n);
  for (std::size_t i = 0; i < n; ++i) frames_[i] = AlignToX(cloud_.points[i], cloud_.normals[i]);
  std::vector<std::uint32_t> colors(n, 0);
  if (options_.UsesColor())
    for (std::size_t i = 0; i < n; ++i) colors[i] = ColorCode(cloud_.colors[i], options_);

  const float max_d2 = static_cast<float>(std::pow(options_.max_pair_distance * diameter_, 2));
  std::vector<std::uint64_t> keys;
  std::vector<Entry> pairs;
  keys.reserve(n * (n - 1));
  pairs.reserve(n * (n - 1));
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3f& pi = cloud_.points[i];
    const Vec3f& ni = cloud_.normals[i];
    for (std::size_t j = 0; j < n; ++j) {
      if (i == j) continue;
      const Vec3f& pj = cloud_.points[j];
      if ((pj - pi).squaredNorm() > max_d2) continue;  // pairs limited to the diameter
      const PpfFeature f = ComputePpf(pi, ni, pj, cloud_.normals[j]);
      if (f.distance <= 0) continue;
      keys.push_back(PairKey(quantizer_.Key(f), colors[i], colors[j]));
      const float alpha = PlanarAngle(frames_[i] * pj);  // alpha_m, Eq. 8
      pairs.push_back({static_cast<std::uint32_t>(i), static_cast<std::uint16_t>(AlphaBin(alpha, options_.alpha_bins)), 0, alpha});
    }
  }
  Require(!pairs.empty(), "PPF model: no point pairs within the diameter");
  std::vector<std::uint64_t> unique = keys;
  std::sort(unique.begin(), unique.end());
  unique.erase(std::unique(unique.begin(), unique.end()), unique.end());
  num_keys_ = unique.size();
  std::size_t capacity = 16;
  while (capacity < 2 * unique.size()) capacity *= 2;
  slot_keys_.assign(capacity, kEmpty);
  for (std::uint64_t k : unique) {
    for (std::size_t s = HashKey(k) & (capacity - 1);; s = (s + 1) & (capacity - 1)) {
      if (slot_keys_[s] == kEmpty) { slot_keys_[s] = k; break; }
    }
  }
  // Counting sort of the pairs by slot: entries of one key are contiguous, in pair order.
  std::vector<std::uint32_t> slot_of(keys.size());
  slot_begin_.assign(capacity + 1, 0);
  for (std::size_t p = 0; p < keys.size(); ++p) {
    slot_of[p] = static_cast<std::uint32_t>(FindSlot(keys[p]));
    ++slot_begin_[slot_of[p] + 1];
  }
  for (std::size_t s = 0; s < capacity; ++s) slot_begin_[s + 1] += slot_begin_[s];
  entries_.resize(pairs.size());
  std::vector<std::uint32_t> fill(slot_begin_.begin(), slot_begin_.end() - 1);
  for (std::size_t p = 0; p < pairs.size(); ++p) entries_[fill[slot_of[p]]++] = pairs[p];
  BuildDenseIndex();
}

std::string PpfModel::Serialize() const {
  std::ostringstream out(std::ios::binary);
  Writer w{out, {}};
  w.Bytes(kMagic, sizeof(kMagic));
  w.Pod(kVersion);
  PpfModelOptions o = options_;
  OptionsWriter ow{&w};
  o.Visit(ow);
  w.Pod(diameter_);
  w.Pod(center_.x()); w.Pod(center_.y()); w.Pod(center_.z());
  w.Vector(cloud_.points);
  w.Vector(cloud_.normals);
  w.Vector(cloud_.colors);
  w.Pod(static_cast<std::uint64_t>(num_keys_));
  w.Vector(slot_keys_);
  w.Vector(slot_begin_);
  w.Vector(entries_);
  const std::uint64_t checksum = w.hash.value;
  w.Pod(checksum);
  return std::move(out).str();
}

void PpfModel::Save(const std::string& path) const {
  // Another process (a second `detect` sharing the cache) may read `path` while this one writes:
  // it sees the old file or the new one, never a prefix.
  ReplaceFileBytes(path, Serialize());
}

PpfModel PpfModel::Load(const std::string& path) {
  return Deserialize(ReadFileBytes(path, "PPF model file"), path);
}

PpfModel PpfModel::Deserialize(const std::string& bytes, const std::string& path) {
  Reader r{bytes.data(), path, static_cast<std::uint64_t>(bytes.size()), {}};
  char magic[8];
  r.Bytes(magic, sizeof(magic));
  Require(std::memcmp(magic, kMagic, sizeof(magic)) == 0, path, ": not a pickpose PPF model file (bad magic)");
  const auto version = r.Pod<std::uint32_t>();
  Require(version == kVersion, path, ": PPF model file version ", version, ", this build reads version ", kVersion);
  PpfModel m;
  OptionsReader orr{&r};
  m.options_.Visit(orr);
  RequireValid(m.options_, path + ": options");
  m.diameter_ = r.Pod<double>();
  Require(std::isfinite(m.diameter_) && m.diameter_ > 0, path, ": invalid diameter");
  const float cx = r.Pod<float>(), cy = r.Pod<float>(), cz = r.Pod<float>();
  m.center_ = Vec3f(cx, cy, cz);
  m.cloud_.points = r.Vector<Vec3f>();
  m.cloud_.normals = r.Vector<Vec3f>();
  m.cloud_.colors = r.Vector<Rgb8>();
  m.cloud_.width = static_cast<int>(m.cloud_.points.size());
  m.cloud_.height = 1;
  Require(m.cloud_.normals.size() == m.cloud_.points.size() && m.cloud_.points.size() >= 2,
          path, ": point and normal counts disagree");
  Require(m.cloud_.colors.empty() || m.cloud_.colors.size() == m.cloud_.points.size(), path, ": colour count disagrees");
  Require(!m.options_.UsesColor() || m.cloud_.HasColors(), path, ": CPPF model without colours");
  m.num_keys_ = r.Pod<std::uint64_t>();
  m.slot_keys_ = r.Vector<std::uint64_t>();
  m.slot_begin_ = r.Vector<std::uint32_t>();
  m.entries_ = r.Vector<Entry>();
  const std::uint64_t expected = r.hash.value;
  const auto checksum = r.Pod<std::uint64_t>();
  Require(r.remaining == 0, path, ": ", r.remaining, " unexpected bytes at the end");
  // Before the table is checked, so that a flipped bit reads as what it is. Fuzz builds skip the
  // comparison, or the fuzzer would never get past it to the checks below (fuzz/).
#ifndef FUZZING_BUILD_MODE_UNSAFE_FOR_PRODUCTION
  Require(checksum == expected, path, ": corrupt PPF model file (checksum mismatch: truncated, damaged or "
          "half-written; delete it to rebuild)");
#else
  (void)checksum;
  (void)expected;
#endif
  const std::size_t cap = m.slot_keys_.size();
  Require(cap >= 16 && (cap & (cap - 1)) == 0 && m.slot_begin_.size() == cap + 1 &&
          m.slot_begin_.back() == m.entries_.size() && m.num_keys_ <= cap / 2, path, ": inconsistent hash table");
  for (std::size_t s = 0; s < cap; ++s) Require(m.slot_begin_[s] <= m.slot_begin_[s + 1], path, ": corrupt table offsets");
  for (const Entry& e : m.entries_)
    Require(e.ref < m.cloud_.size() && e.alpha_bin < m.options_.alpha_bins, path, ": corrupt table entry (point ", e.ref, ")");
  m.quantizer_.distance_step = static_cast<float>(m.options_.tau_d * m.diameter_);
  m.quantizer_.angle_bins = m.options_.angle_bins;
  m.quantizer_.distance_bins = static_cast<int>(std::ceil(m.options_.max_pair_distance / m.options_.tau_d)) + 1;
  m.frames_.resize(m.cloud_.size());
  for (std::size_t i = 0; i < m.cloud_.size(); ++i) {
    Require(m.cloud_.points[i].allFinite() && std::abs(m.cloud_.normals[i].norm() - 1.0f) < 1e-3f, path,
            ": point ", i, " is not finite or its normal is not unit length");
    m.frames_[i] = AlignToX(m.cloud_.points[i], m.cloud_.normals[i]);
  }
  m.SetKeyOptions();
  m.BuildDenseIndex();
  return m;
}

}  // namespace pickpose
