// pickpose/ppf/model.h: the PPF model database (Drost 2010; colour variant: Choi & Christensen 2012).
//
// A PpfModel holds the model's sampled points (metres, outward unit normals, optional colours),
// its diameter, and a hash table from a quantised pair feature to the model pairs
// (reference index, alpha_m) that have it (flat arrays; plank paper Eq. 4-9). Pairs are limited
// to `max_pair_distance * diameter`.
//   PPF  key: the quantised 4-D feature (feature.h).
//   CPPF key: the 4-D key plus the quantised HSV colour of both points (Choi 2012, Eq. 3).
// Sampling follows Vidal et al. 2018 / Hinterstoisser et al. 2016: a dense area-weighted surface
// sampling of the mesh (never its vertex list), thinned on a voxel grid of tau_d * diameter where
// points of one voxel are kept only when their normals differ by more than thin_normal_angle.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/ppf/feature.h"

namespace pickpose {

struct PpfModelOptions {
  std::string method = "ppf";        // "ppf" (geometry only) or "cppf" (with colour)
  double tau_d = 0.05;               // fraction of the diameter: sampling and distance step
  int angle_bins = 30;               // bins over [0, pi] for the three feature angles
  int alpha_bins = 30;               // bins over (-pi, pi] for alpha (at most 32)
  double thin_normal_angle = 0.5236; // radians (30 deg): keep voxel-mates with normals this different
  double max_pair_distance = 1.0;    // fraction of the diameter: longer model pairs are not stored
  int dense_samples_per_step2 = 16;  // surface samples per (tau_d * diameter)^2 of area before thinning
  int hue_bins = 8;                  // CPPF: hue bins over [0, 360) degrees
  int saturation_bins = 3;           // CPPF: saturation bins over [0, 1]
  int value_bins = 3;                // CPPF: value (brightness) bins over [0, 1]
  double grey_saturation = 0.15;     // CPPF: below this saturation the hue is not used (grey)
  int cloud_normal_neighbors = 16;   // bare clouds: neighbours for normal estimation
  int seed = 1;                      // surface sampling seed

  template <class V> void Visit(V& v) {
    v("method", method, "-", "ppf (geometry only) or cppf (geometry and colour)");
    v("tau_d", tau_d, "1", "sampling and distance quantisation step as a fraction of the diameter");
    v("angle_bins", angle_bins, "count", "bins over [0, pi] for the feature angles");
    v("alpha_bins", alpha_bins, "count", "bins over (-pi, pi] for the planar angle alpha (<= 32)");
    v("thin_normal_angle", thin_normal_angle, "rad", "points in one voxel are kept when their normals differ by more");
    v("max_pair_distance", max_pair_distance, "1", "longest stored model pair as a fraction of the diameter");
    v("dense_samples_per_step2", dense_samples_per_step2, "count", "surface samples per squared step before thinning");
    v("hue_bins", hue_bins, "count", "CPPF hue bins");
    v("saturation_bins", saturation_bins, "count", "CPPF saturation bins");
    v("value_bins", value_bins, "count", "CPPF value bins");
    v("grey_saturation", grey_saturation, "1", "CPPF: colours less saturated are treated as grey (no hue)");
    v("cloud_normal_neighbors", cloud_normal_neighbors, "count", "neighbours for normals of bare model clouds");
    v("seed", seed, "-", "seed of the surface sampling");
  }
  std::string Check() const;
  bool UsesColor() const { return method == "cppf"; }
};

// Quantised HSV code of a colour, in [0, hue_bins * saturation_bins * value_bins) (Choi 2012).
std::uint32_t ColorCode(const Rgb8& rgb, const PpfModelOptions& options);

class PpfModel {
 public:
  // One stored model pair: reference point index and alpha_m = PlanarAngle(T_{m->g} m_i).
  // alpha_bin = AlphaBin(alpha, alpha_bins): the detector votes for alpha_bin - bin(alpha_s)
  // modulo alpha_bins (Drost 2010 Sec. 3.4, both angles quantised).
  struct Entry {
    std::uint32_t ref = 0;
    std::uint16_t alpha_bin = 0;
    std::uint16_t reserved = 0;
    float alpha = 0;  // radians, (-pi, pi]
  };

  // From a mesh in metres (faces required; vertex colours used by CPPF). Throws Error for
  // meshes without faces or area, NaN vertices, or degenerate (collinear) geometry.
  static PpfModel FromMesh(const Mesh& mesh, const PpfModelOptions& options = {});
  // From a bare cloud in metres. Normals are taken from the cloud when present, else estimated
  // (PCA of neighbours) and oriented outwards (away from the centroid). Throws Error for empty,
  // collinear or coincident clouds.
  static PpfModel FromCloud(const PointCloud& cloud, const PpfModelOptions& options = {});

  // Binary file: magic "PICKPPF\0", version (2), options, sizes (checked against the file size),
  // the arrays, then the FNV-1a checksum of all bytes before it. Save writes a temporary file
  // beside `path` and renames it, so `path` is never seen half-written. Load throws Error naming
  // the file for a truncated, bit-flipped (checksum mismatch) or older-version file.
  void Save(const std::string& path) const;
  static PpfModel Load(const std::string& path);
  // The same bytes in memory (a PPF model inside another file, e.g. an LPPPF database);
  // `name` names the source in errors.
  std::string Serialize() const;
  static PpfModel Deserialize(const std::string& bytes, const std::string& name);

  const PpfModelOptions& options() const { return options_; }
  const PointCloud& cloud() const { return cloud_; }    // sampled points, normals (colours)
  double diameter() const { return diameter_; }          // metres
  const Vec3f& center() const { return center_; }        // bounding-box centre, model frame
  const PpfQuantizer& quantizer() const { return quantizer_; }
  // T_{m->g} of every sampled point (Eq. 8).
  const std::vector<Eigen::Isometry3f>& reference_frames() const { return frames_; }

  // Table key of a model or scene pair: PPF key, or CPPF key with the colour codes of both
  // (Choi & Christensen 2012, Eq. 3: the 4-D feature extended by the colours of both points).
  std::uint64_t PairKey(std::uint32_t ppf_key, std::uint32_t color1, std::uint32_t color2) const {
    if (!uses_color_) return ppf_key;
    return (static_cast<std::uint64_t>(ppf_key) * color_codes_ + color1) * color_codes_ + color2;
  }
  // Slot of a key in the hash table, or -1. Slots are dense in [0, num_slots()). Inline: the
  // voting loop looks up about 3 keys per scene pair.
  std::int64_t FindSlot(std::uint64_t key) const {
    if (!dense_slot_.empty()) return key < dense_slot_.size() ? dense_slot_[key] : -1;
    return FindHashed(key);
  }
  // Open-addressing start slot of a key (splitmix64 finaliser).
  static std::uint64_t HashKey(std::uint64_t x) {
    x ^= x >> 30; x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27; x *= 0x94d049bb133111ebULL;
    return x ^ (x >> 31);
  }
  // Memory hints for batched lookups (matcher.h MatchBatch): start loading what FindSlot(key)
  // and slot_end(slot) will read, so that the lookups of a batch overlap their cache misses.
  void PrefetchKey(std::uint64_t key) const {
    if (!dense_slot_.empty()) {
      if (key < dense_slot_.size()) __builtin_prefetch(dense_slot_.data() + key);
    } else if (!slot_keys_.empty()) {
      __builtin_prefetch(slot_keys_.data() + (HashKey(key) & (slot_keys_.size() - 1)));
    }
  }
  void PrefetchSlot(std::int64_t slot) const { __builtin_prefetch(slot_begin_.data() + slot); }
  std::size_t num_slots() const { return slot_keys_.size(); }
  // Whether keys hold the colour codes of both points (CPPF): options().UsesColor(), cached.
  bool uses_color() const { return uses_color_; }
  const Entry* slot_begin(std::int64_t slot) const { return entries_.data() + slot_begin_[slot]; }
  const Entry* slot_end(std::int64_t slot) const { return entries_.data() + slot_begin_[slot + 1]; }
  // Vote codes of the entries of a slot, (ref << 5) | alpha_bin, parallel to slot_begin..end
  // (4 bytes per entry instead of 12: what the voting loop streams through).
  const std::uint32_t* slot_codes(std::int64_t slot) const { return vote_codes_.data() + slot_begin_[slot]; }
  std::size_t num_entries() const { return entries_.size(); }
  // The smallest slot size S such that the slots with more than S entries hold at most
  // `fraction` of all entries (the model's most common quantised features). 0 <= fraction < 1.
  std::size_t CommonSlotSize(double fraction) const;
  std::size_t num_keys() const { return num_keys_; }

 private:
  void Build();  // frames, pair table from cloud_ and options_

  PpfModelOptions options_;
  PointCloud cloud_;
  double diameter_ = 0;
  Vec3f center_ = Vec3f::Zero();
  PpfQuantizer quantizer_;
  std::vector<Eigen::Isometry3f> frames_;
  // Open-addressing table (power-of-two size, linear probing) of used keys -> range of entries.
  std::vector<std::uint64_t> slot_keys_;     // kEmpty where unused
  std::vector<std::uint32_t> slot_begin_;    // slot_keys_.size() + 1 offsets into entries_
  std::vector<Entry> entries_;
  std::size_t num_keys_ = 0;
  // PPF (no colour): direct key -> slot table over the dense 4-D key space (no hashing).
  std::vector<std::int32_t> dense_slot_;
  void BuildDenseIndex();  // also fills vote_codes_ (after SetKeyOptions)
  std::int64_t FindHashed(std::uint64_t key) const;
  void SetKeyOptions();  // uses_color_, color_codes_ from options_ (before any PairKey)
  bool uses_color_ = false;           // options_.UsesColor(), not a string compare per lookup
  std::uint64_t color_codes_ = 1;     // CPPF: colour codes per point
  std::vector<std::uint32_t> vote_codes_;
};

}  // namespace pickpose
