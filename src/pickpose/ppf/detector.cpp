#include "pickpose/ppf/detector.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <thread>
#include <unordered_map>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/kdtree.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/geometry/sampling.h"
#include "pickpose/geometry/segmentation.h"
#include "pickpose/ppf/calibration.h"

namespace pickpose {

namespace {

using Clock = std::chrono::steady_clock;
double Seconds(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

// Votes of one scene reference point (Drost 2010 Sec. 3.3; Vidal 2018 Sec. 3.3).
struct Voter {
  const PointCloud& scene;
  const PpfModel& model;
  const PairMatcher& matcher;
  const PpfOptions& options;
  const KdTree& index;
  int bins;
  std::size_t max_span;  // longer spans (the model's most common features) do not vote
  std::vector<std::uint8_t> counts;    // votes modulo 256, 32 cells per model point
  std::vector<std::uint32_t> carries;  // votes / 256 of the cells that overflowed (rarely touched)
  std::vector<std::uint32_t> carried;  // cells with a carry at this reference point
  std::vector<std::uint32_t> totals;   // counts + 256 carries (only for references with carries)
  std::vector<int> row_max;
  std::vector<std::uint32_t> flags;
  std::vector<std::uint32_t> touched;
  std::vector<int> neighbours;
  std::vector<MatchSpan> spans;
  std::vector<std::pair<int, int>> best;  // (votes, cell) of the peaks
  const MatchContext* context = nullptr;   // the matcher's per-frame data

  Voter(const PointCloud& s, const PpfModel& m, const PairMatcher& mt, const PpfOptions& o, const KdTree& i,
        std::size_t longest_span)
      : scene(s), model(m), matcher(mt), options(o), index(i), bins(m.options().alpha_bins), max_span(longest_span) {
    // One row of 32 cells per model reference point (alpha_bins <= 32): the cell of a vote
    // code (ref << 5) | alpha_bin is the code with its bin replaced, no multiplication.
    // Votes are counted in 8 bits: the scattered increments are the voting's cost, and a byte
    // per cell keeps the accumulator of a 1000-point model (32 KB) in the L1 cache. A cell that
    // wraps to 0 carries 256 into `carries`; exact counts at any number of votes.
    counts.assign(matcher.NumModelReferences() * 32, 0);
    carries.assign(counts.size(), 0);
    totals.assign(counts.size(), 0);
    row_max.assign(matcher.NumModelReferences(), 0);
    if (options.deduplicate_votes) flags.assign(matcher.NumGroups(), 0);
  }

  // A cell's byte wrapped from 255 to 0.
  void Carry(std::uint32_t cell) {
    if (carries[cell]++ == 0) carried.push_back(cell);
  }

  void Vote(int r, std::vector<PoseHypothesis>& out) {
    const Vec3f& pr = scene.points[r];
    const Vec3f& nr = scene.normals[r];
    const Eigen::Isometry3f scene_g_from_camera = AlignToX(pr, nr);  // T_{s->g}, Eq. 8
    const float max_distance = static_cast<float>(model.options().max_pair_distance * model.diameter());
    index.RadiusUnsorted(pr, max_distance, neighbours);
    // Pairs are matched in batches (the matcher overlaps its table lookups' cache misses), then
    // vote in pair order: the same votes in the same order as one pair at a time.
    constexpr int kBatch = HashPairMatcher::kMaxBatch;
    ScenePair pairs[kBatch];
    std::uint32_t pair_bin[kBatch];
    int batch = 0;
    const auto vote_batch = [&] {
      spans.clear();
      matcher.MatchBatch(pairs, batch, spans);
      for (const MatchSpan& span : spans) {
        if (options.deduplicate_votes) __builtin_prefetch(&flags[span.group]);
        __builtin_prefetch(span.codes);
      }
      for (const MatchSpan& span : spans) {
        const std::size_t length = static_cast<std::size_t>(span.end - span.begin);
        if (length > max_span) continue;  // a common feature: it votes for much of the model
        const int bin_s = static_cast<int>(pair_bin[span.pair]);
        if (options.deduplicate_votes) {
          const std::uint32_t bit = 1u << bin_s;
          std::uint32_t& f = flags[span.group];
          if (f & bit) continue;  // Vidal 2018: this feature already voted at this alpha_s
          if (f == 0) touched.push_back(span.group);
          f |= bit;
        }
        Require(span.codes != nullptr, "PPF voting: the pair matcher gave a span without vote codes");
        std::uint8_t* acc = counts.data();
        const std::uint32_t* code = span.codes;
        for (const std::uint32_t* end = code + length; code != end; ++code) {
          int b = static_cast<int>(*code & 31u) - bin_s;  // Eq. 9, alpha = alpha_m - alpha_s
          b += bins & (b >> 31);                           // modulo bins, without a branch
          const std::uint32_t cell = (*code & ~31u) | static_cast<std::uint32_t>(b);
          if (__builtin_expect(++acc[cell] == 0, 0)) Carry(cell);
        }
      }
      batch = 0;
    };
    const int pair_stride = options.pair_stride;
    for (int j : neighbours) {
      if (j == r) continue;
      // Every pair_stride-th partner, a different subset for each reference (a deterministic
      // function of both indices, so results do not depend on the thread count).
      if (pair_stride > 1 && static_cast<unsigned>(j + r) % static_cast<unsigned>(pair_stride) != 0) continue;
      const Vec3f& pj = scene.points[j];
      ScenePair& pair = pairs[batch];
      pair.feature = ComputePpf(pr, nr, pj, scene.normals[j]);  // Eq. 4-5
      if (pair.feature.distance <= 0) continue;
      pair.ref = r;
      pair.other = j;
      pair.scene = &scene;
      pair.context = context;
      pair_bin[batch] = static_cast<std::uint32_t>(AlphaBin(PlanarAngle(scene_g_from_camera * pj), bins));
      if (++batch == kBatch) vote_batch();
    }
    if (batch > 0) vote_batch();
    for (std::uint32_t g : touched) flags[g] = 0;
    touched.clear();
    if (!carried.empty()) {
      for (std::size_t c = 0; c < counts.size(); ++c) totals[c] = counts[c] + 256u * carries[c];
      Peaks(totals.data(), scene_g_from_camera, out);
      for (std::uint32_t c : carried) carries[c] = 0;
      carried.clear();
    } else {
      Peaks(counts.data(), scene_g_from_camera, out);
    }
    std::fill(counts.begin(), counts.end(), 0);
  }

  // Peaks: the best `peaks_per_reference` cells with at least min_votes and peak_fraction of
  // the maximum (ties: lower cell first). Two passes: the maximum of every row (vectorised),
  // then the cells of the rows that reach the limit.
  template <class Count>
  void Peaks(const Count* acc, const Eigen::Isometry3f& scene_g_from_camera, std::vector<PoseHypothesis>& out) {
    const int rows = static_cast<int>(row_max.size());
    int top = 0;
    for (int row = 0; row < rows; ++row) {
      const Count* cell = acc + (static_cast<std::size_t>(row) << 5);
      Count m = 0;
      for (int b = 0; b < 32; ++b) m = std::max(m, cell[b]);
      row_max[row] = static_cast<int>(m);
      top = std::max(top, static_cast<int>(m));
    }
    if (top < options.min_votes) return;
    const int limit = std::max(options.min_votes, static_cast<int>(std::ceil(options.peak_fraction * top)));
    best.clear();
    for (int row = 0; row < rows; ++row) {
      if (row_max[row] < limit) continue;
      for (int cell = row << 5, end = cell + 32; cell < end; ++cell)
        if (static_cast<int>(acc[cell]) >= limit) best.push_back({static_cast<int>(acc[cell]), cell});
    }
    const std::size_t k = std::min<std::size_t>(options.peaks_per_reference, best.size());
    std::partial_sort(best.begin(), best.begin() + k, best.end(),
                      [](const auto& a, const auto& b) { return a.first != b.first ? a.first > b.first : a.second < b.second; });
    best.resize(k);
    for (const auto& [v, cell] : best) {
      const int ref = cell >> 5, bin = cell & 31;
      PoseHypothesis h;
      h.camera_from_object = PoseFromAlignment(scene_g_from_camera, model.reference_frames()[ref],
                                               // bin b of (bin_m - bin_s) is alpha = b * 2 pi / bins
                                               WrapAngle(static_cast<float>(bin) * 6.2831853f / bins));  // Eq. 8
      h.votes = v;
      out.push_back(h);
    }
  }
};

// How far below min_score an unrefined detection may score and still be refined (ICP raises
// the score of a true pose that clustering left a few millimetres or degrees off).
constexpr double kRefineSlack = 0.1;

// What verification compares a pose with.
struct SceneView {
  const ImageF* depth = nullptr;         // organised depth (metres), or null
  const Intrinsics* intrinsics = nullptr;
  const PointCloud* points = nullptr;    // subsampled scene
  const KdTree* index = nullptr;
};

struct Score {
  double score = 0, fitness = 0, outline = 0, seen = 0;
  int explained = 0;  // visible model points explained by the scene
};

// Silhouette evidence (organised frames): the fraction of the cells just outside the projected
// outline of the visible model points where the measured surface continues the model's depth
// (within `gap` metres). A real object ends at its outline: behind it lies background (farther),
// an occluder (nearer) or no measurement. A pose fitted onto part of a larger surface (a small
// object on a big face of another) has the surface going on all around it.
// Cells are 1.5 projected sampling steps wide, so that the outline has no holes.
double ContradictedOutline(const std::vector<Vec3f>& visible, const SceneView& view, double step, double gap) {
  if (!view.depth || visible.empty()) return 0;
  const Intrinsics& k = *view.intrinsics;
  double zsum = 0;
  for (const Vec3f& p : visible) zsum += p.z();
  const double zmean = zsum / static_cast<double>(visible.size());
  const int cell = std::max(2, static_cast<int>(std::ceil(1.5 * std::max(k.fx, k.fy) * step / zmean)));
  std::vector<Eigen::Vector2i> cells(visible.size());
  int cu0 = std::numeric_limits<int>::max(), cv0 = cu0, cu1 = std::numeric_limits<int>::min(), cv1 = cu1;
  for (std::size_t i = 0; i < visible.size(); ++i) {
    const Vec2d uv = k.Project(visible[i].cast<double>());
    cells[i] = {static_cast<int>(std::floor(uv.x() / cell)), static_cast<int>(std::floor(uv.y() / cell))};
    cu0 = std::min(cu0, cells[i].x()), cu1 = std::max(cu1, cells[i].x());
    cv0 = std::min(cv0, cells[i].y()), cv1 = std::max(cv1, cells[i].y());
  }
  // Grid with a one-cell border; the outline is bounded by the image.
  cu0 -= 1, cv0 -= 1, cu1 += 1, cv1 += 1;
  const int gw = cu1 - cu0 + 1, gh = cv1 - cv0 + 1;
  if (gw <= 0 || gh <= 0 || static_cast<double>(gw) * gh > 4e6) return 0;
  const float inf = std::numeric_limits<float>::infinity();
  std::vector<float> zmin(static_cast<std::size_t>(gw) * gh, inf);
  for (std::size_t i = 0; i < visible.size(); ++i) {
    float& z = zmin[static_cast<std::size_t>(cells[i].y() - cv0) * gw + (cells[i].x() - cu0)];
    z = std::min(z, visible[i].z());
  }
  int ring = 0, contradicted = 0;
  for (int gv = 0; gv < gh; ++gv)
    for (int gu = 0; gu < gw; ++gu) {
      if (zmin[static_cast<std::size_t>(gv) * gw + gu] < inf) continue;
      float zm = inf;  // model depth of the adjacent outline cells
      const int du[4] = {1, -1, 0, 0}, dv[4] = {0, 0, 1, -1};
      for (int n = 0; n < 4; ++n) {
        const int uu = gu + du[n], vv = gv + dv[n];
        if (uu >= 0 && vv >= 0 && uu < gw && vv < gh) zm = std::min(zm, zmin[static_cast<std::size_t>(vv) * gw + uu]);
      }
      if (!(zm < inf)) continue;
      const int u = (gu + cu0) * cell + cell / 2, v = (gv + cv0) * cell + cell / 2;
      if (!view.depth->Contains(u, v)) continue;
      ++ring;
      const float zs = view.depth->At(u, v);
      if (zs > 0 && std::abs(zs - zm) <= gap) ++contradicted;
    }
  return ring > 0 ? static_cast<double>(contradicted) / ring : 0.0;
}

// Visible model points at the pose: facing the camera and in front in a point-splat z-buffer.
// Returns the visible points with their normals (camera frame) in `visible_normals`.
std::vector<Vec3f> VisiblePoints(const PointCloud& model, const Pose& camera_from_object,
                                 const Intrinsics* intrinsics, double splat, double tolerance,
                                 std::vector<Vec3f>& visible_normals) {
  const Eigen::Isometry3f pose = camera_from_object.cast<float>();
  std::vector<Vec3f> facing, facing_normals;
  facing.reserve(model.size());
  for (std::size_t i = 0; i < model.size(); ++i) {
    const Vec3f p = pose * model.points[i];
    const Vec3f n = pose.linear() * model.normals[i];
    if (p.z() > 0 && n.dot(p) < 0) { facing.push_back(p); facing_normals.push_back(n); }  // back-face culling
  }
  if (!intrinsics || facing.empty()) { visible_normals = facing_normals; return facing; }
  // Coarse z-buffer (4x4-pixel cells) of splats of radius `splat` metres.
  const int cell = 4;
  const int w = (intrinsics->width + cell - 1) / cell, h = (intrinsics->height + cell - 1) / cell;
  std::vector<float> zbuf(static_cast<std::size_t>(w) * h, std::numeric_limits<float>::infinity());
  std::vector<Eigen::Vector2i> px(facing.size());
  for (std::size_t i = 0; i < facing.size(); ++i) {
    const Vec2d uv = intrinsics->Project(facing[i].cast<double>());
    const int u = static_cast<int>(std::lround(uv.x())) / cell, v = static_cast<int>(std::lround(uv.y())) / cell;
    px[i] = {uv.x() < -0.5 ? -1 : u, uv.y() < -0.5 ? -1 : v};
    const int r = std::max(0, static_cast<int>(intrinsics->fx * splat / facing[i].z() / cell));
    for (int dv = -r; dv <= r; ++dv)
      for (int du = -r; du <= r; ++du) {
        const int uu = px[i].x() + du, vv = px[i].y() + dv;
        if (px[i].x() < 0 || px[i].y() < 0 || uu < 0 || vv < 0 || uu >= w || vv >= h) continue;
        float& z = zbuf[static_cast<std::size_t>(vv) * w + uu];
        z = std::min(z, facing[i].z());
      }
  }
  std::vector<Vec3f> visible;
  visible_normals.clear();
  for (std::size_t i = 0; i < facing.size(); ++i) {
    const auto [u, v] = std::make_pair(px[i].x(), px[i].y());
    if (u < 0 || v < 0 || u >= w || v >= h) continue;
    if (facing[i].z() <= zbuf[static_cast<std::size_t>(v) * w + u] + tolerance) {
      visible.push_back(facing[i]);
      visible_normals.push_back(facing_normals[i]);
    }
  }
  return visible;
}

// Verification: a visible model point is explained when the scene has a point within `distance`
// whose normal agrees (within 30 degrees); in organised frames the measured depth at its pixel
// must also agree, and a model point in front of the measured depth by more than `distance` is a
// free-space violation. An explained point counts 1 - (r / distance)^2, r its point-to-plane
// residual (depth difference times the cosine of the viewing angle in organised frames), so a
// tight fit outranks a loose one of the same extent (a small object fitted onto a larger one).
Score ScorePose(const PpfModel& model, const Pose& pose, const SceneView& view, double distance,
                double boundary_gap, double boundary_weight) {
  const double step = model.options().tau_d * model.diameter();
  std::vector<Vec3f> normals;
  const std::vector<Vec3f> visible = VisiblePoints(model.cloud(), pose, view.intrinsics, 0.75 * step, 0.5 * step, normals);
  if (visible.size() < 5) return {};
  int explained = 0, violating = 0, occluded = 0;
  double soft = 0;  // explained points weighted by 1 - (residual / distance)^2
  const float near = static_cast<float>(std::max(distance, step));
  const float near2 = near * near;
  const float cos_normal = 0.7071f;  // 45 degrees: scene normals are PCA over ~3 voxels
  for (std::size_t i = 0; i < visible.size(); ++i) {
    const Vec3f& p = visible[i];
    float residual = -1;
    if (view.depth) {
      // Organised frame: compare with the measured depth along the pixel's ray.
      const Vec2d uv = view.intrinsics->Project(p.cast<double>());
      const int u = static_cast<int>(std::lround(uv.x())), v = static_cast<int>(std::lround(uv.y()));
      if (!view.depth->Contains(u, v)) continue;
      const float z = view.depth->At(u, v);
      if (!(z > 0)) continue;  // no measurement: neither explained nor violating
      if (p.z() < z - distance) { ++violating; continue; }  // the model would hide what was measured
      if (std::abs(p.z() - z) > distance) { ++occluded; continue; }  // hidden by the scene
      residual = std::abs(p.z() - z) * std::abs(normals[i].dot(p.normalized()));
    }
    float sq = 0;
    const int j = view.index->Nearest(p, &sq);
    if (j >= 0 && sq <= near2 && view.points->normals[j].dot(normals[i]) > cos_normal) {
      ++explained;
      const float r = residual >= 0 ? residual : std::sqrt(sq);
      soft += std::max(0.0, 1.0 - std::pow(r / distance, 2));
    }
  }
  // Points hidden behind other measured surfaces are no evidence either way: the score is taken
  // over the points the camera could have seen (at least 30 % of the visible model).
  const double seen = std::max(static_cast<double>(visible.size() - occluded), 0.3 * visible.size());
  Score s;
  s.fitness = static_cast<double>(explained) / visible.size();
  s.seen = static_cast<double>(visible.size() - occluded) / visible.size();
  s.explained = explained;
  s.outline = boundary_weight > 0 ? ContradictedOutline(visible, view, step, std::min(distance, boundary_gap)) : 0.0;
  s.score = std::max(-1.0, std::min(1.0, (soft - violating) / seen - boundary_weight * s.outline));
  return s;
}

// The scene without its support planes (PpfOptions::remove_support_plane, docs/ppf.md): planes
// far larger than the model (`d`: its diameter) are removed one after the other, at most
// `support_planes`: a table, then the floor seen past its edge, or the walls of a bin.
PointCloud WithoutSupportPlanes(PointCloud scene, const PpfOptions& options, double d) {
  PlaneRansacOptions plane_options;
  plane_options.distance_threshold = options.plane_distance;
  const std::size_t full_scene = scene.size();
  const float voxel = static_cast<float>(options.scene_step * d);
  for (int plane = 0; plane < options.support_planes && scene.size() >= 50; ++plane) {
    const PlaneFit fit = FitPlaneRansac(scene, plane_options);
    // Plane points: near the plane and with a normal along it (a slice through objects has
    // not). Near: within plane_distance, or the depth noise band (plane_noise z^2) where the
    // plane is farther away, so that no noisy residue of the table is left.
    const Vec3f n = fit.plane.head<3>().cast<float>();
    const float offset = static_cast<float>(fit.plane[3]);
    std::vector<char> in_band(scene.size(), 0);
    std::vector<int> plane_points;
    for (std::size_t i = 0; i < scene.size(); ++i) {
      const Vec3f& p = scene.points[i];
      const float band = std::max(static_cast<float>(options.plane_distance),
                                  static_cast<float>(options.plane_noise) * p.z() * p.z());
      if (std::abs(n.dot(p) + offset) > band) continue;
      in_band[i] = 1;
      // Where the depth noise exceeds two voxels (a far floor) the voxel normals are noise.
      if (!scene.HasNormals() || band > 2 * voxel || std::abs(scene.normals[i].dot(n)) > 0.94f)
        plane_points.push_back(static_cast<int>(i));
    }
    const PointCloud plane_cloud = scene.Select(plane_points);
    const Bounds b = ComputeBounds(plane_cloud.points);
    const double extent = b.Valid() ? (b.max - b.min).cast<double>().norm() : 0.0;
    // The first plane must hold plane_min_fraction of the scene, later ones half of that of
    // what is left (the floor seen past the table's edge, the walls of a bin).
    const double fraction = plane == 0 ? options.plane_min_fraction : 0.5 * options.plane_min_fraction;
    if (plane_points.size() < fraction * (plane == 0 ? full_scene : scene.size()) || !(extent > options.plane_min_extent * d)) break;
    // A support has (almost) nothing behind it: objects rest on it. A plane through the tops of
    // several objects of one height, or slicing a pile, has their lower parts behind it (within
    // a model diameter, outside its band); such a plane is not a support and is kept.
    std::size_t behind = 0;
    for (std::size_t i = 0; i < scene.size(); ++i) {
      if (in_band[i]) continue;
      const float signed_distance = n.dot(scene.points[i]) + offset;
      if (std::abs(signed_distance) <= d && (signed_distance > 0) != (offset > 0)) ++behind;  // not the camera's side
    }
    if (static_cast<double>(behind) > options.plane_max_behind * static_cast<double>(plane_points.size())) break;
    std::vector<char> on_plane(scene.size(), 0);
    for (int i : plane_points) on_plane[i] = 1;
    // Points in the band whose normals are too noisy (a far, grazing table) but that lie next
    // to the plane's points (within 1.5 voxels) belong to it as well.
    const KdTree plane_index(plane_cloud.points);
    const float adjacent2 = static_cast<float>(std::pow(1.5 * options.scene_step * d, 2));
    for (std::size_t i = 0; i < scene.size(); ++i) {
      float sq = 0;
      if (!on_plane[i] && in_band[i] && plane_index.Nearest(scene.points[i], &sq) >= 0 && sq <= adjacent2) on_plane[i] = 1;
    }
    std::vector<int> keep;
    for (std::size_t i = 0; i < scene.size(); ++i)
      if (!on_plane[i]) keep.push_back(static_cast<int>(i));
    scene = scene.Select(keep);
  }
  return scene;
}

}  // namespace

std::string PpfOptions::Check() const {
  if (!(scene_step > 0.005 && scene_step <= 0.5)) return "scene_step must be in (0.005, 0.5] (fraction of the diameter)";
  if (reference_stride < 1) return "reference_stride must be >= 1";
  if (max_references < 0) return "max_references must be >= 0 (0: no limit)";
  if (pair_stride < 1 || pair_stride > 64) return "pair_stride must be in [1, 64]";
  if (!(spread_margin >= 0 && spread_margin < 0.5)) return "spread_margin must be in [0, 0.5) (fraction of a bin)";
  if (peaks_per_reference < 1 || peaks_per_reference > 64) return "peaks_per_reference must be in [1, 64]";
  if (!(common_features >= 0 && common_features < 0.5)) return "common_features must be in [0, 0.5) (fraction of the model's pairs)";
  if (!(peak_fraction >= 0 && peak_fraction <= 1)) return "peak_fraction must be in [0, 1]";
  if (min_votes < 1) return "min_votes must be >= 1";
  if (!(cluster_translation > 0) || !(cluster_rotation > 0)) return "cluster_translation and cluster_rotation must be positive";
  if (max_clusters < 1) return "max_clusters must be >= 1";
  if (!(verify_distance > 0 && verify_distance < 1)) return "verify_distance must be in (0, 1) (fraction of the diameter)";
  if (!(min_score >= -1 && min_score <= 1)) return "min_score must be in [-1, 1]";
  if (!(vote_weight >= 0 && vote_weight <= 1)) return "vote_weight must be in [0, 1]";
  if (!calibration.empty() && calibration.size() != static_cast<std::size_t>(kScoreFeatures))
    return "calibration must be empty or 7 coefficients (intercept, score, fitness, outline, seen, vote_share, vote_density)";
  for (double c : calibration)
    if (!std::isfinite(c)) return "calibration coefficients must be finite";
  if (!(min_probability >= 0 && min_probability <= 1)) return "min_probability must be in [0, 1]";
  if (!(boundary_gap > 0 && boundary_gap < 1)) return "boundary_gap must be in (0, 1) metres";
  if (!(boundary_weight >= 0 && boundary_weight <= 1)) return "boundary_weight must be in [0, 1]";
  if (!(nms_distance >= 0)) return "nms_distance must be >= 0";
  if (max_detections < 1) return "max_detections must be >= 1";
  if (max_refined < 0) return "max_refined must be >= 0";
  if (!(refine_max_drop >= -1 && refine_max_drop <= 2)) return "refine_max_drop must be in [-1, 2]";
  if (!(segment_tolerance > 0)) return "segment_tolerance must be positive (metres)";
  if (!(segment_normal_angle >= 0 && segment_normal_angle < M_PI)) return "segment_normal_angle must be in [0, pi) radians (0: off)";
  if (!(segment_max_view_angle >= 0 && segment_max_view_angle <= M_PI)) return "segment_max_view_angle must be in [0, pi] radians (0: off)";
  if (!(segment_max_tilt >= 0 && segment_max_tilt <= M_PI)) return "segment_max_tilt must be in [0, pi] radians (0: off)";
  if (!(segment_max_extent >= 0)) return "segment_max_extent must be >= 0 diameters (0: off)";
  if (!(segment_margin >= 0 && segment_margin < 1)) return "segment_margin must be in [0, 1) m";
  if (!(segment_plane_distance >= 0)) return "segment_plane_distance must be >= 0 m";
  if (!(segment_min_width >= 0)) return "segment_min_width must be >= 0";
  if (!(plane_distance > 0 && plane_distance < 0.1)) return "plane_distance must be in (0, 0.1) metres";
  if (!(plane_noise >= 0 && plane_noise < 0.1)) return "plane_noise must be in [0, 0.1) metres per square metre of depth";
  if (!(plane_min_fraction >= 0 && plane_min_fraction <= 1)) return "plane_min_fraction must be in [0, 1]";
  if (!(plane_min_extent > 0)) return "plane_min_extent must be positive (fraction of the diameter)";
  if (!(plane_max_behind >= 0)) return "plane_max_behind must be >= 0 (fraction of the plane's points)";
  if (support_planes < 0 || support_planes > 10) return "support_planes must be in [0, 10]";
  if (segment_min_points < 1) return "segment_min_points must be >= 1";
  if (segment_regions < 1 || segment_regions > 100) return "segment_regions must be in [1, 100]";
  if (!up_axis.empty() && (up_axis.size() != 3 || !(Vec3d(up_axis[0], up_axis[1], up_axis[2]).norm() > 0)))
    return "up_axis must be empty or 3 numbers, not all zero";
  if (threads < 0 || threads > 256) return "threads must be in [0, 256] (0 = hardware concurrency)";
  return "";
}

std::vector<PoseHypothesis> VoteHypotheses(const PointCloud& scene, const PpfModel& model,
                                           const PairMatcher& matcher, const PpfOptions& options,
                                           int* num_references, const MatchContext* context) {
  Require(scene.HasNormals(), "PPF voting: the scene has no normals");
  Require(!matcher.NeedsColor() || scene.HasColors(), "CPPF voting: the scene has no colours");
  KdTree index(scene.points);
  std::vector<int> refs;
  std::size_t stride = static_cast<std::size_t>(options.reference_stride);
  if (options.max_references > 0)  // a budget: the stride grows with the scene
    stride = std::max(stride, (scene.size() + options.max_references - 1) / static_cast<std::size_t>(options.max_references));
  for (std::size_t i = 0; i < scene.size(); i += stride) refs.push_back(static_cast<int>(i));
  if (num_references) *num_references = static_cast<int>(refs.size());
  const int threads = WorkerCount(options.threads, refs.size());
  // Common features (docs/ppf.md, "common features"): the largest slots, together at most
  // `common_features` of the model's pairs, each vote for a large part of the model (smooth
  // surface at short range looks alike everywhere); like stop words they only add noise and time.
  const std::size_t longest_span = options.common_features > 0 ? model.CommonSlotSize(options.common_features)
                                                               : std::numeric_limits<std::size_t>::max();
  // Each worker takes an interleaved set of references; results are merged by reference order,
  // so the output does not depend on the number of threads.
  std::vector<std::vector<PoseHypothesis>> per_ref(refs.size());
  auto work = [&](int t) {
    Voter voter(scene, model, matcher, options, index, longest_span);
    voter.context = context;
    for (std::size_t k = static_cast<std::size_t>(t); k < refs.size(); k += static_cast<std::size_t>(threads))
      voter.Vote(refs[k], per_ref[k]);
  };
  RunWorkers(threads, work);
  std::vector<PoseHypothesis> out;
  for (auto& v : per_ref) out.insert(out.end(), v.begin(), v.end());
  return out;
}

std::vector<PoseHypothesis> ClusterPoses(std::vector<PoseHypothesis> hypotheses, const Vec3f& model_center,
                                         double max_translation, double max_rotation,
                                         const std::vector<Pose>& symmetries) {
  std::stable_sort(hypotheses.begin(), hypotheses.end(),
                   [](const PoseHypothesis& a, const PoseHypothesis& b) { return a.votes > b.votes; });
  std::vector<Pose> forms{Pose::Identity()};
  forms.insert(forms.end(), symmetries.begin(), symmetries.end());
  const Vec3d c = model_center.cast<double>();
  struct Cluster {
    Pose representative;
    Vec3d center_representative;
    std::vector<Mat3d> rotations;
    std::vector<double> weights;
    Vec3d center_sum = Vec3d::Zero();
    int votes = 0;
  };
  std::vector<Cluster> clusters;
  const double t2 = max_translation * max_translation;
  // Clusters by the grid cell (edge max_translation) of their representative's centre: a
  // cluster a hypothesis may join lies in the 27 cells around one of its symmetric centres.
  // Candidates are tried in creation order, so the result equals the plain greedy scan.
  const double cell = max_translation > 0 ? max_translation : 1.0;
  auto cell_of = [cell](const Vec3d& p) -> Eigen::Vector3i { return (p / cell).array().floor().cast<int>(); };
  std::unordered_map<std::uint64_t, std::vector<int>> grid;
  std::vector<int> candidates;
  for (const PoseHypothesis& h : hypotheses) {
    bool joined = false;
    candidates.clear();
    for (const Pose& form : forms) {
      const Eigen::Vector3i g = cell_of((h.camera_from_object * form) * c);
      for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
          for (int dx = -1; dx <= 1; ++dx) {
            auto it = grid.find(VoxelKey(g + Eigen::Vector3i(dx, dy, dz)));
            if (it != grid.end()) candidates.insert(candidates.end(), it->second.begin(), it->second.end());
          }
    }
    std::sort(candidates.begin(), candidates.end());
    candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
    for (int id : candidates) {
      Cluster& cl = clusters[id];
      // Symmetry-canonical form: the P * S closest to the cluster's representative.
      int best = -1;
      double best_angle = max_rotation;
      for (std::size_t s = 0; s < forms.size(); ++s) {
        const Pose p = h.camera_from_object * forms[s];
        if ((p * c - cl.center_representative).squaredNorm() > t2) continue;
        const double angle = RotationAngle(p.linear(), cl.representative.linear());
        if (angle < best_angle) { best_angle = angle; best = static_cast<int>(s); }
      }
      if (best < 0) continue;
      const Pose p = h.camera_from_object * forms[best];
      cl.rotations.push_back(p.linear());
      cl.weights.push_back(h.votes);
      cl.center_sum += h.votes * (p * c);
      cl.votes += h.votes;
      joined = true;
      break;
    }
    if (!joined) {
      Cluster cl;
      cl.representative = h.camera_from_object;
      cl.center_representative = h.camera_from_object * c;
      cl.rotations.push_back(h.camera_from_object.linear());
      cl.weights.push_back(h.votes);
      cl.center_sum = h.votes * cl.center_representative;
      cl.votes = h.votes;
      grid[VoxelKey(cell_of(cl.center_representative))].push_back(static_cast<int>(clusters.size()));
      clusters.push_back(std::move(cl));
    }
  }
  std::vector<PoseHypothesis> out;
  out.reserve(clusters.size());
  for (const Cluster& cl : clusters) {
    PoseHypothesis h;
    const Mat3d r = ChordalMean(cl.rotations, cl.weights);  // Hartley 2013 chordal L2 mean
    const Vec3d center = cl.center_sum / cl.votes;
    h.camera_from_object = MakePose(r, center - r * c);
    h.votes = cl.votes;
    out.push_back(h);
  }
  std::stable_sort(out.begin(), out.end(), [](const PoseHypothesis& a, const PoseHypothesis& b) { return a.votes > b.votes; });
  return out;
}

PpfDetector::PpfDetector(std::shared_ptr<const PpfModel> model, const PpfOptions& options, std::vector<Pose> symmetries)
    : PpfDetector(model, model ? MakePairMatcher(model, options.spread_keys, static_cast<float>(options.spread_margin)) : nullptr, options, std::move(symmetries)) {}

PpfDetector::PpfDetector(std::shared_ptr<const PpfModel> model, std::unique_ptr<PairMatcher> matcher,
                         const PpfOptions& options, std::vector<Pose> symmetries)
    : model_(std::move(model)), matcher_(std::move(matcher)), options_(options), symmetries_(std::move(symmetries)) {
  Require(model_ != nullptr, "PpfDetector: no model");
  Require(matcher_ != nullptr, "PpfDetector: no matcher");
  RequireValid(options_, "PPF detector options");
  Require(matcher_->NumModelReferences() == model_->cloud().size(),
          "PpfDetector: the matcher's model has ", matcher_->NumModelReferences(), " reference points, the model ",
          model_->cloud().size());
  model_spacing_ = PointSpacing(model_->cloud().points);  // ICP's surfel size, once per model
}

PpfDetector::PpfDetector(std::shared_ptr<const PpfModel> model, std::unique_ptr<HypothesisSource> source,
                         const PpfOptions& options, std::vector<Pose> symmetries)
    : model_(std::move(model)), source_(std::move(source)), options_(options), symmetries_(std::move(symmetries)) {
  Require(model_ != nullptr, "PpfDetector: no model");
  Require(source_ != nullptr, "PpfDetector: no hypothesis source");
  RequireValid(options_, "PPF detector options");
  model_spacing_ = PointSpacing(model_->cloud().points);
}

PpfDetector::~PpfDetector() = default;

std::vector<Detection> PpfDetector::Detect(const RgbdFrame& frame, PpfStats* stats) const {
  const std::string why = frame.Check();
  Require(why.empty(), "PPF detection: invalid frame: ", why);
  const PointCloud cloud = CloudFromDepth(frame.depth, frame.intrinsics, frame.color.Empty() ? nullptr : &frame.color);
  return Detect(cloud, &frame.intrinsics, stats, {}, frame.up ? &*frame.up : nullptr);
}

namespace {

// Adds `part`'s stage times to `total`; its counts replace total's (the last region tried).
void AddStats(PpfStats& total, const PpfStats& part) {
  total.preprocess += part.preprocess;
  total.describe += part.describe;
  total.voting += part.voting;
  total.clustering += part.clustering;
  total.verification += part.verification;
  total.refinement += part.refinement;
  total.subsample += part.subsample;
  total.planes += part.planes;
  total.scene_points = part.scene_points;
  total.reference_points = part.reference_points;
  total.hypotheses = part.hypotheses;
  total.clusters = part.clusters;
}

}  // namespace

std::vector<Detection> PpfDetector::Detect(const PointCloud& scene_in, const Intrinsics* intrinsics,
                                           PpfStats* stats, const RegionStep& region_step, const Vec3d* up) const {
  Require(up == nullptr || (up->allFinite() && up->norm() > 1e-9), "PPF detection: the up direction is not finite or is zero");
  // With segment: the top region first, then the next ones down while a region gives nothing.
  const int tries = options_.segment ? options_.segment_regions : 1;
  PpfStats total;
  std::vector<Detection> found;
  for (int rank = 0; rank < tries; ++rank) {
    PpfStats st;
    bool no_region = false;
    found = DetectInRegion(scene_in, intrinsics, rank, &st, &no_region, up);
    AddStats(total, st);
    if (region_step) region_step(found);
    if (!found.empty() || no_region) break;
  }
  if (stats) *stats = total;
  return found;
}

std::vector<Detection> PpfDetector::DetectInRegion(const PointCloud& scene_in, const Intrinsics* intrinsics, int region,
                                                   PpfStats* stats, bool* no_region, const Vec3d* up) const {
  PpfStats& st = *stats;
  st = PpfStats{};
  if (region > 0 && !options_.segment) {  // without segment the whole scene is the only region
    *no_region = true;
    return {};
  }
  if (intrinsics) {
    const std::string why = intrinsics->Check();
    Require(why.empty(), "PPF detection: invalid intrinsics: ", why);
  }
  const bool needs_color = matcher_ && matcher_->NeedsColor();
  Require(!needs_color || scene_in.HasColors(), "CPPF detection: the scene has no colours");
  auto t0 = Clock::now();
  const PpfModel& model = *model_;
  const double d = model.diameter();
  // 1. Scene front end.
  PointCloud bare;
  bare.points = scene_in.points;
  bare.colors = scene_in.colors;
  PointCloud scene = VoxelDownsampleWithNormals(bare, static_cast<float>(options_.scene_step * d), Vec3f::Zero(), false);
  if (!needs_color) scene.colors.clear();
  st.subsample = Seconds(t0, Clock::now());
  std::vector<Detection> detections;
  if (scene.size() < 3) {
    st.preprocess = Seconds(t0, Clock::now());
    *no_region = true;
    return detections;  // nothing (or too little) measured: no object
  }
  ImageF depth;
  const bool organised = intrinsics && scene_in.Organized() && scene_in.width == intrinsics->width &&
                         scene_in.height == intrinsics->height;
  if (organised) depth = DepthFromCloud(scene_in);
  if (options_.remove_support_plane) {
    // The support (table, bin floor, pallet) is a plane far larger than the object: it only adds
    // votes for wrong poses and time. A plane no larger than the object (a plank's face) stays.
    // Planes are removed one after the other (a table, then the floor seen past its edge, or
    // the walls of a bin) while they qualify, at most `support_planes`.
    const auto tp = Clock::now();
    scene = WithoutSupportPlanes(std::move(scene), options_, d);
    st.planes = Seconds(tp, Clock::now());
    if (scene.size() < 3) {
      st.preprocess = Seconds(t0, Clock::now());
      *no_region = true;
      return detections;
    }
  }
  if (options_.segment) {
    EuclideanClusterOptions cluster_options;
    cluster_options.tolerance = options_.segment_tolerance;
    cluster_options.min_size = options_.segment_min_points;
    cluster_options.max_normal_angle = options_.segment_normal_angle;
    cluster_options.max_plane_distance = options_.segment_plane_distance;
    const auto clusters = EuclideanClusters(scene, {}, cluster_options);
    if (clusters.empty()) {
      st.preprocess = Seconds(t0, Clock::now());
      *no_region = true;
      return detections;
    }
    // Plank paper 4.1: the top cluster (highest along up, else nearest to the camera).
    std::vector<std::pair<double, std::size_t>> ranked;  // (height, cluster) of the qualifying clusters
    double model_middle_side = 0;
    {
      const Bounds mb = ComputeBounds(model.cloud().points);
      Vec3d side = (mb.max - mb.min).cast<double>();
      std::sort(side.data(), side.data() + 3);
      model_middle_side = side[1];
    }
    // Up: the options' axis, else the frame's (the camera's pose), else none (depth ranks).
    std::optional<Vec3d> up_dir;
    if (!options_.up_axis.empty()) up_dir = Vec3d(options_.up_axis[0], options_.up_axis[1], options_.up_axis[2]).normalized();
    else if (up) up_dir = up->normalized();
    for (std::size_t c = 0; c < clusters.size(); ++c) {
      Vec3d mean = Vec3d::Zero(), normal = Vec3d::Zero();
      Bounds box;
      for (int i : clusters[c]) {
        mean += scene.points[i].cast<double>();
        if (scene.HasNormals()) normal += scene.normals[i].cast<double>();
        box.Extend(scene.points[i]);
      }
      mean /= static_cast<double>(clusters[c].size());
      // Not a top object: a surface turned away from the camera (a bin wall seen from above) or
      // a region far larger than the object.
      if (options_.segment_max_view_angle > 0 && normal.norm() > 0 &&
          normal.normalized().dot(-mean.normalized()) < std::cos(options_.segment_max_view_angle))
        continue;
      // With up known: a surface steeper than segment_max_tilt (a bin wall, which an oblique
      // view may show within segment_max_view_angle of the ray; a board on its edge).
      if (options_.segment_max_tilt > 0 && up_dir && normal.norm() > 0 &&
          normal.normalized().dot(*up_dir) < std::cos(options_.segment_max_tilt))
        continue;
      if (options_.segment_max_extent > 0 && (box.max - box.min).norm() > options_.segment_max_extent * d) continue;
      if (options_.segment_min_width > 0) {
        // Second principal extent of the cluster (uniform spread: 2 sqrt(3) sigma).
        Mat3d cov = Mat3d::Zero();
        for (int i : clusters[c]) {
          const Vec3d q = scene.points[i].cast<double>() - mean;
          cov += q * q.transpose();
        }
        cov /= static_cast<double>(clusters[c].size());
        const Vec3d ev = Eigen::SelfAdjointEigenSolver<Mat3d>(cov).eigenvalues();  // ascending
        if (2.0 * std::sqrt(3.0 * std::max(ev[1], 0.0)) < options_.segment_min_width * model_middle_side) continue;
      }
      const double height = up_dir ? mean.dot(*up_dir) : -mean.z();
      ranked.emplace_back(height, c);
    }
    // The top one, or the region-th below it (stable: equal heights keep cluster order).
    std::stable_sort(ranked.begin(), ranked.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
    if (static_cast<int>(ranked.size()) <= region) {
      st.preprocess = Seconds(t0, Clock::now());
      *no_region = true;
      return detections;
    }
    std::vector<int> keep = clusters[ranked[region].second];
    if (options_.segment_margin > 0) {
      // The region's surroundings within the margin: a board's sides and edges, which a smooth
      // region leaves out but which tell where the board ends.
      const KdTree all(scene.points);
      std::vector<std::uint8_t> in(scene.size(), 0);
      for (int i : keep) in[i] = 1;
      std::vector<int> near;
      const std::size_t core = keep.size();
      for (std::size_t k = 0; k < core; ++k) {
        all.RadiusUnsorted(scene.points[keep[k]], static_cast<float>(options_.segment_margin), near);
        for (int j : near)
          if (!in[j]) { in[j] = 1; keep.push_back(j); }
      }
      std::sort(keep.begin(), keep.end());
    }
    scene = scene.Select(keep);
  }
  st.scene_points = static_cast<int>(scene.size());
  auto t1 = Clock::now();
  st.preprocess = Seconds(t0, t1);
  std::vector<PoseHypothesis> hypotheses;
  if (source_) {
    // 2-3. Hypotheses from the source (its descriptor time in st.describe, the rest as voting).
    hypotheses = source_->Generate(scene, scene_in.Organized() ? &scene_in : nullptr, organised ? &depth : nullptr,
                                   intrinsics, st);
  } else {
    // The matcher's per-frame data (LPPPF: patch codes of the scene points).
    const std::unique_ptr<MatchContext> context =
        matcher_->Prepare(scene, scene_in.Organized() ? &scene_in : nullptr, organised ? &depth : nullptr, intrinsics);
    const auto t1b = Clock::now();
    st.describe = Seconds(t1, t1b);
    t1 = t1b;

    // 2-3. Voting.
    hypotheses = VoteHypotheses(scene, model, *matcher_, options_, &st.reference_points, context.get());
  }
  st.hypotheses = static_cast<int>(hypotheses.size());
  auto t2 = Clock::now();
  st.voting = Seconds(t1, t2) - (source_ ? st.describe : 0.0);

  // 4. Clustering.
  std::vector<PoseHypothesis> clusters = ClusterPoses(std::move(hypotheses), model.center(),
                                                      options_.cluster_translation * d, options_.cluster_rotation, symmetries_);
  st.clusters = static_cast<int>(clusters.size());
  if (static_cast<int>(clusters.size()) > options_.max_clusters) clusters.resize(options_.max_clusters);
  auto t3 = Clock::now();
  st.clustering = Seconds(t2, t3);

  // 5. Verification.
  KdTree scene_index(scene.points);
  SceneView view;
  view.depth = organised ? &depth : nullptr;
  view.intrinsics = intrinsics;
  view.points = &scene;
  view.index = &scene_index;
  const double verify = options_.verify_distance * d;
  detections.resize(clusters.size());
  const int verifiers = WorkerCount(options_.threads, clusters.size());
  RunWorkers(verifiers, [&](int t) {
    for (std::size_t i = static_cast<std::size_t>(t); i < clusters.size(); i += static_cast<std::size_t>(verifiers)) {
      const PoseHypothesis& h = clusters[i];
      const Score s = ScorePose(model, h.camera_from_object, view, verify, options_.boundary_gap, options_.boundary_weight);
      Detection& det = detections[i];
      det.camera_from_object = h.camera_from_object;
      det.votes = h.votes;
      det.score = s.score;
      det.fitness = s.fitness;
      det.outline = s.outline;
      det.seen = s.seen;
      det.explained = s.explained;
    }
  });
  const Vec3d c = model.center().cast<double>();
  // Ranking (docs/ppf.md, "ranking"): under heavy occlusion the scores of the true pose and of a
  // wrong one at the same place (a can turned by 180 degrees) or elsewhere tie within a few
  // hundredths, because both explain the few points that can be seen; the votes still tell
  // them apart. The vote term is relative to the frame's most-voted cluster, in [0, vote_weight].
  const double top_votes = std::max(1, clusters.empty() ? 1 : clusters.front().votes);
  const double reference_stride =
      st.reference_points > 0 ? static_cast<double>(st.scene_points) / st.reference_points : options_.reference_stride;
  const bool calibrated = !options_.calibration.empty();
  const auto rank = [&](Detection& det) {
    det.vote_share = det.votes / top_votes;
    // Votes against what the explained surface could cast: about (explained / stride) reference
    // points on it, each pairing with about `explained / pair_stride` points of it, so a true
    // pose gets a roughly fixed fraction of explained^2 / (stride * pair_stride), whatever else
    // the frame holds (meant to keep a second instance's evidence independent of the first; in
    // the fitted default it adds little to vote_share, docs/ppf.md).
    det.vote_density = det.explained > 0 ? std::min(2.0, det.votes * reference_stride * options_.pair_stride /
                                                               (static_cast<double>(det.explained) * det.explained))
                                         : 0.0;
    if (calibrated) {  // calibration.h: P(correct) from the verification evidence and the votes
      det.probability = CalibratedProbability(det, options_.calibration);
      det.confidence = det.probability;
    } else {
      det.confidence = det.score + options_.vote_weight * det.vote_share;
    }
  };
  const auto nms = [&](std::vector<Detection>& list, double min_score) {
    for (Detection& det : list) rank(det);
    std::stable_sort(list.begin(), list.end(), [](const Detection& a, const Detection& b) {
      return a.confidence != b.confidence ? a.confidence > b.confidence : a.votes > b.votes;
    });
    std::vector<Detection> kept;
    const double limit2 = std::pow(options_.nms_distance * d, 2);
    for (const Detection& det : list) {
      if (det.score < min_score) continue;
      bool overlaps = false;
      for (const Detection& k : kept)
        if ((det.camera_from_object * c - k.camera_from_object * c).squaredNorm() < limit2) { overlaps = true; break; }
      if (!overlaps) kept.push_back(det);
    }
    list = std::move(kept);
  };
  // Before ICP the poses are up to a clustering cell off, and their scores a little low: the ones
  // to be refined need only come within kRefineSlack of min_score; after ICP min_score holds.
  const bool refining = options_.refine && options_.max_refined > 0;
  nms(detections, refining ? options_.min_score - kRefineSlack : options_.min_score);
  auto t4 = Clock::now();
  st.verification = Seconds(t3, t4);

  // 6. ICP refinement and re-scoring.
  if (options_.refine && !detections.empty() && options_.max_refined > 0) {
    // Organised frames: full-resolution points with organised normals and projective
    // association (tighter than the subsampled scene); otherwise the subsampled scene.
    std::unique_ptr<IcpScene> icp_scene_ptr;
    const int n_refine = std::min<int>(options_.max_refined, static_cast<int>(detections.size()));
    if (organised && options_.refine_full_resolution) {
      // Only the pixels near the detections to refine take part: the projected bounding sphere
      // of each (about the model centre, plus twice the first ICP distance). They are copied
      // into a window (the boxes' bounding rectangle, NaN outside the boxes) that gets organised
      // normals and projective association in the camera's pixels.
      const int w = scene_in.width, h = scene_in.height;
      double extent = 0;
      for (const Vec3f& p : model.cloud().points) extent = std::max(extent, (p.cast<double>() - c).norm());
      const double margin = extent + 2.0 * std::max(verify, options_.scene_step * d);
      std::vector<Eigen::Vector4i> boxes;  // u0, v0, u1, v1 (inclusive)
      for (int i = 0; i < n_refine; ++i) {
        const Vec3d center = detections[i].camera_from_object * c;
        if (!(center.z() > margin)) {  // the sphere reaches the camera: every pixel
          boxes.assign(1, Eigen::Vector4i(0, 0, w - 1, h - 1));
          break;
        }
        const Vec2d uv = intrinsics->Project(center);
        const double radius = std::max(intrinsics->fx, intrinsics->fy) * margin / (center.z() - margin);
        const Eigen::Vector4i box(std::max(0, static_cast<int>(std::floor(uv.x() - radius))),
                                  std::max(0, static_cast<int>(std::floor(uv.y() - radius))),
                                  std::min(w - 1, static_cast<int>(std::ceil(uv.x() + radius))),
                                  std::min(h - 1, static_cast<int>(std::ceil(uv.y() + radius))));
        if (box[0] <= box[2] && box[1] <= box[3]) boxes.push_back(box);
      }
      Eigen::Vector4i bound(w, h, -1, -1);
      for (const auto& b : boxes) bound = Eigen::Vector4i(std::min(bound[0], b[0]), std::min(bound[1], b[1]),
                                                          std::max(bound[2], b[2]), std::max(bound[3], b[3]));
      if (boxes.empty()) bound = Eigen::Vector4i(0, 0, 0, 0);  // every sphere off the image: NaN pixels
      if (bound[3] == bound[1]) bound[3] + 1 < h ? ++bound[3] : --bound[1];  // an organised cloud has 2+ rows
      PointCloud window;
      window.width = bound[2] - bound[0] + 1;
      window.height = bound[3] - bound[1] + 1;
      window.points.assign(static_cast<std::size_t>(window.width) * window.height,
                           Vec3f::Constant(std::numeric_limits<float>::quiet_NaN()));
      for (const auto& b : boxes)
        for (int v = b[1]; v <= b[3]; ++v)
          std::copy(scene_in.points.begin() + static_cast<std::ptrdiff_t>(v) * w + b[0],
                    scene_in.points.begin() + static_cast<std::ptrdiff_t>(v) * w + b[2] + 1,
                    window.points.begin() + static_cast<std::ptrdiff_t>(v - bound[1]) * window.width + (b[0] - bound[0]));
      OrganizedNormalOptions normal_options;
      normal_options.parallel = options_.threads != 1;
      EstimateNormalsOrganized(window, normal_options);
      icp_scene_ptr = std::make_unique<IcpScene>(window, *intrinsics, bound[0], bound[1]);
    } else {
      icp_scene_ptr = std::make_unique<IcpScene>(scene, nullptr);
    }
    const IcpScene& icp_scene = *icp_scene_ptr;
    IcpOptions icp;
    const double step = options_.scene_step * d;
    icp.distance_schedule = {std::max(2.0 * verify, 2.0 * step), std::max(verify, step), 0.5 * std::max(verify, step)};
    icp.model_spacing = model_spacing_;
    // The refinements are independent: one per worker at a time, each written to its own slot.
    const int refiners = WorkerCount(options_.threads, static_cast<std::size_t>(n_refine));
    RunWorkers(refiners, [&](int t) {
      for (int i = t; i < n_refine; i += refiners) {
        Detection& det = detections[i];
        const IcpResult r = RefineIcp(model.cloud(), icp_scene, det.camera_from_object, icp, intrinsics);
        if (!r.camera_from_model.matrix().allFinite()) continue;
        const Score s = ScorePose(model, r.camera_from_model, view, verify, options_.boundary_gap, options_.boundary_weight);
        if (s.score >= det.score - options_.refine_max_drop) {
          det.camera_from_object = r.camera_from_model;
          det.score = s.score;
          det.fitness = s.fitness;
          det.outline = s.outline;
          det.seen = s.seen;
          det.explained = s.explained;
        }
      }
    });
    nms(detections, options_.min_score);
  }
  if (calibrated)
    detections.erase(std::remove_if(detections.begin(), detections.end(),
                                    [&](const Detection& det) { return det.probability < options_.min_probability; }),
                     detections.end());
  if (static_cast<int>(detections.size()) > options_.max_detections) detections.resize(options_.max_detections);
  st.refinement = Seconds(t4, Clock::now());
  return detections;
}

}  // namespace pickpose
