// pickpose/lpppf/lpi.cpp: the LPI baseline (lpi.h): code correspondences, RANSAC, then the PPF
// detector's clustering, verification and ICP.
#include "pickpose/lpppf/lpi.h"

#include <Eigen/Geometry>
#include <nanoflann.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/core/random.h"

namespace pickpose {
namespace {

using Clock = std::chrono::steady_clock;
using RowMatrixXf = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// Draws per sample's second and third match before the sample is given up (lpi.cpp, RANSAC).
constexpr int kTries = 200;

// Kabsch / Umeyama 1991 (Eq. 40-42, scale fixed at 1): the rigid motion minimising
// sum_j |scene_j - (R model_j + t)|^2 over the given pairs.
Pose FitRigid(const std::vector<Vec3f>& scene_points, const std::vector<Vec3f>& model_points,
              const std::vector<PointMatch>& matches, const int* chosen, int count) {
  Eigen::Matrix3Xd src(3, count), dst(3, count);
  for (int j = 0; j < count; ++j) {
    const PointMatch& m = matches[static_cast<std::size_t>(chosen[j])];
    src.col(j) = model_points[static_cast<std::size_t>(m.model)].cast<double>();
    dst.col(j) = scene_points[static_cast<std::size_t>(m.scene)].cast<double>();
  }
  Pose p = Pose::Identity();
  p.matrix() = Eigen::umeyama(src, dst, false);
  return p;
}

// The matches grouped by scene point: matches [begin[g], begin[g + 1]) are scene point g's.
struct Groups {
  std::vector<int> begin;
};

struct Evidence {
  int inliers = 0;
  std::uint64_t sample = std::numeric_limits<std::uint64_t>::max();  // ties: the earlier sample
  Pose pose = Pose::Identity();
  bool Better(const Evidence& o) const { return inliers != o.inliers ? inliers > o.inliers : sample < o.sample; }
};

}  // namespace

std::string LpiOptions::Check() const {
  if (neighbours < 1 || neighbours > 64) return "neighbours must be in [1, 64]";
  if (!(max_code_distance >= 0 && max_code_distance <= 2)) return "max_code_distance must be in [0, 2] (unit codes; 0: from the code size)";
  if (!(ratio > 0 && ratio <= 1)) return "ratio must be in (0, 1] (1: no ratio test)";
  if (iterations < 1 || iterations > 10000000) return "iterations must be in [1, 1e7]";
  if (!(inlier_distance > 0 && inlier_distance <= 1)) return "inlier_distance must be in (0, 1] (fraction of the diameter)";
  if (!(inlier_normal_angle >= 0 && inlier_normal_angle <= M_PI)) return "inlier_normal_angle must be in [0, pi] radians (0: unchecked)";
  if (!(min_sample_distance >= 0 && min_sample_distance < 1)) return "min_sample_distance must be in [0, 1) (fraction of the diameter)";
  if (min_inliers < 3) return "min_inliers must be at least 3 (a sample's own points)";
  if (poses < 1) return "poses must be at least 1";
  if (candidates < 1 || candidates > 1000) return "candidates must be in [1, 1000]";
  if (refits < 0) return "refits must be >= 0";
  if (seed < 0) return "seed must be >= 0";
  return "";
}

std::vector<RansacPose> RansacRigidPoses(const std::vector<Vec3f>& scene_points, const std::vector<Vec3f>& scene_normals,
                                         const std::vector<Vec3f>& model_points, const std::vector<Vec3f>& model_normals,
                                         const std::vector<PointMatch>& matches_in, double model_diameter,
                                         const LpiOptions& options, int threads) {
  RequireValid(options, "LPI options");
  Require(model_diameter > 0, "RANSAC: the model diameter must be positive");
  const bool use_normals = options.inlier_normal_angle > 0 && scene_normals.size() == scene_points.size() &&
                           model_normals.size() == model_points.size();
  for (const PointMatch& m : matches_in)
    Require(m.scene >= 0 && static_cast<std::size_t>(m.scene) < scene_points.size() && m.model >= 0 &&
                static_cast<std::size_t>(m.model) < model_points.size(),
            "RANSAC: match (", m.scene, ", ", m.model, ") out of range");
  // Matches ordered by scene point (stable: a point's candidates stay nearest code first).
  std::vector<PointMatch> matches = matches_in;
  std::stable_sort(matches.begin(), matches.end(), [](const PointMatch& a, const PointMatch& b) { return a.scene < b.scene; });
  Groups groups;
  for (std::size_t i = 0; i < matches.size(); ++i)
    if (i == 0 || matches[i].scene != matches[i - 1].scene) groups.begin.push_back(static_cast<int>(i));
  const int num_groups = static_cast<int>(groups.begin.size());
  groups.begin.push_back(static_cast<int>(matches.size()));

  const double threshold = options.inlier_distance * model_diameter;
  const float thr2 = static_cast<float>(threshold * threshold);
  const float min_cos = static_cast<float>(std::cos(options.inlier_normal_angle));
  const float min_sample2 = static_cast<float>(std::pow(options.min_sample_distance * model_diameter, 2));
  // Residual test of one match under a pose.
  const auto fits = [&](const Eigen::Matrix3f& r, const Vec3f& t, const PointMatch& m) {
    const Vec3f q = r * model_points[static_cast<std::size_t>(m.model)] + t;
    if ((q - scene_points[static_cast<std::size_t>(m.scene)]).squaredNorm() > thr2) return false;
    return !use_normals ||
           (r * model_normals[static_cast<std::size_t>(m.model)]).dot(scene_normals[static_cast<std::size_t>(m.scene)]) >= min_cos;
  };
  // Two matches can both be right: other scene points, further apart than min_sample_distance,
  // at the distance of their model points (within twice the inlier distance).
  const auto consistent = [&](const PointMatch& p, const PointMatch& q) {
    if (p.scene == q.scene) return false;
    const float ds2 = (scene_points[static_cast<std::size_t>(p.scene)] - scene_points[static_cast<std::size_t>(q.scene)]).squaredNorm();
    if (ds2 < min_sample2) return false;
    const float dm = (model_points[static_cast<std::size_t>(p.model)] - model_points[static_cast<std::size_t>(q.model)]).norm();
    return std::abs(std::sqrt(ds2) - dm) <= 2.0f * static_cast<float>(threshold);
  };
  std::vector<std::uint8_t> explained(static_cast<std::size_t>(num_groups), 0);
  // Inlier scene points of a pose among the groups not yet explained; per inlier, the index of
  // its nearest fitting match (for the refit).
  const auto count = [&](const Pose& pose, std::vector<int>* best_match) {
    const Eigen::Matrix3f r = pose.linear().cast<float>();
    const Vec3f t = pose.translation().cast<float>();
    int n = 0;
    for (int g = 0; g < num_groups; ++g) {
      if (explained[static_cast<std::size_t>(g)]) continue;
      for (int k = groups.begin[g]; k < groups.begin[g + 1]; ++k)
        if (fits(r, t, matches[static_cast<std::size_t>(k)])) {
          ++n;
          if (best_match) best_match->push_back(k);
          break;
        }
    }
    return n;
  };

  Vec3d model_center = Vec3d::Zero();
  for (const Vec3f& p : model_points) model_center += p.cast<double>();
  if (!model_points.empty()) model_center /= static_cast<double>(model_points.size());
  std::vector<RansacPose> out;
  std::vector<int> active;  // matches of unexplained scene points
  for (int round = 0; round < options.poses; ++round) {
    active.clear();
    int live_groups = 0;
    for (int g = 0; g < num_groups; ++g) {
      if (explained[static_cast<std::size_t>(g)]) continue;
      ++live_groups;
      for (int k = groups.begin[g]; k < groups.begin[g + 1]; ++k) active.push_back(k);
    }
    if (live_groups < std::max(3, options.min_inliers)) break;
    const auto n_active = static_cast<std::uint32_t>(active.size());
    // Fischler & Bolles 1981: minimal samples of 3 correspondences, each from its own stream.
    const int workers = WorkerCount(threads, static_cast<std::size_t>(options.iterations));
    std::vector<std::vector<Evidence>> found(static_cast<std::size_t>(workers));
    RunWorkers(workers, [&](int w) {
      std::vector<Evidence>& mine = found[static_cast<std::size_t>(w)];
      for (int i = w; i < options.iterations; i += workers) {
        const std::uint64_t sample = static_cast<std::uint64_t>(round) * static_cast<std::uint64_t>(options.iterations) +
                                     static_cast<std::uint64_t>(i);
        Rng rng = Rng::ForItem(static_cast<std::uint64_t>(options.seed), sample);
        // Guided by rigidity (a rigid motion keeps distances): the first match at random, the
        // second drawn until it is consistent with the first (scene points spread apart, scene
        // and model distances equal within 2 inlier distances), the third until consistent with
        // both: by rejection, uniform over the consistent matches, at most kTries draws each.
        int chosen[3];
        chosen[0] = active[rng.Below(n_active)];
        const PointMatch& first = matches[static_cast<std::size_t>(chosen[0])];
        bool drawn = false;
        for (int tries = 0; tries < kTries && !drawn; ++tries) {
          chosen[1] = active[rng.Below(n_active)];
          drawn = consistent(first, matches[static_cast<std::size_t>(chosen[1])]);
        }
        if (!drawn) continue;
        const PointMatch& second = matches[static_cast<std::size_t>(chosen[1])];
        drawn = false;
        for (int tries = 0; tries < kTries && !drawn; ++tries) {
          chosen[2] = active[rng.Below(n_active)];
          const PointMatch& third = matches[static_cast<std::size_t>(chosen[2])];
          drawn = consistent(first, third) && consistent(second, third);
        }
        if (!drawn) continue;
        const PointMatch& a = matches[static_cast<std::size_t>(chosen[0])];
        const PointMatch& b = matches[static_cast<std::size_t>(chosen[1])];
        const PointMatch& c = matches[static_cast<std::size_t>(chosen[2])];
        const Pose pose = FitRigid(scene_points, model_points, matches, chosen, 3);
        if (!pose.matrix().allFinite()) continue;
        const Eigen::Matrix3f r = pose.linear().cast<float>();
        const Vec3f t = pose.translation().cast<float>();
        if (!fits(r, t, a) || !fits(r, t, b) || !fits(r, t, c)) continue;
        Evidence e;
        e.inliers = count(pose, nullptr);
        e.sample = sample;
        e.pose = pose;
        if (e.inliers >= options.min_inliers) mine.push_back(e);
      }
    });
    // Every worker's samples, best first (ties: the earlier sample): the same order on any
    // number of threads.
    std::vector<Evidence> ranked;
    for (const auto& f : found) ranked.insert(ranked.end(), f.begin(), f.end());
    std::sort(ranked.begin(), ranked.end(), [](const Evidence& a, const Evidence& b) { return a.Better(b); });
    if (ranked.empty()) break;
    // The best `candidates` samples whose poses differ (model centres 10 % of the diameter or
    // 12 degrees apart, as the PPF pose clustering's defaults); only the best one's inliers
    // leave the pool.
    std::vector<Evidence> chosen_poses;
    for (const Evidence& e : ranked) {
      if (static_cast<int>(chosen_poses.size()) >= options.candidates) break;
      bool distinct = true;
      for (const Evidence& c : chosen_poses) {
        const double shift = (e.pose * model_center - c.pose * model_center).norm();
        const double turn = Eigen::AngleAxisd(e.pose.linear().transpose() * c.pose.linear()).angle();
        if (shift < 0.1 * model_diameter && turn < 0.2094) { distinct = false; break; }
      }
      if (distinct) chosen_poses.push_back(e);
    }
    std::vector<RansacPose> round_poses;
    for (Evidence top : chosen_poses) {
      // Least-squares refits on the inliers (each inlier's nearest fitting match), kept while they
      // explain at least as many scene points.
      std::vector<int> support;
      count(top.pose, &support);
      for (int f = 0; f < options.refits && support.size() >= 3; ++f) {
        const Pose refit = FitRigid(scene_points, model_points, matches, support.data(), static_cast<int>(support.size()));
        if (!refit.matrix().allFinite()) break;
        std::vector<int> next;
        const int n = count(refit, &next);
        if (n < top.inliers) break;
        top.pose = refit;
        top.inliers = n;
        support = std::move(next);
      }
      RansacPose rp;
      rp.camera_from_object = top.pose;
      for (int k : support) rp.inliers.push_back(matches[static_cast<std::size_t>(k)].scene);
      std::sort(rp.inliers.begin(), rp.inliers.end());
      round_poses.push_back(std::move(rp));
    }
    // The best pose's scene points leave the pool of the next round.
    const std::vector<int>& first = round_poses.front().inliers;
    for (int g = 0; g < num_groups; ++g)
      if (std::binary_search(first.begin(), first.end(), matches[static_cast<std::size_t>(groups.begin[g])].scene))
        explained[static_cast<std::size_t>(g)] = 1;
    for (RansacPose& rp : round_poses) out.push_back(std::move(rp));
  }
  return out;
}

// The model's valid codes (both turns of each point's patch) in a nanoflann kd-tree.
struct LpiHypotheses::Index {
  using Tree = nanoflann::KDTreeEigenMatrixAdaptor<RowMatrixXf, -1, nanoflann::metric_L2_Simple>;
  RowMatrixXf codes;            // rows: valid model codes
  std::vector<int> row_point;   // model point of each row
  std::unique_ptr<Tree> tree;
};

LpiHypotheses::LpiHypotheses(std::shared_ptr<const LpppfModel> model, std::shared_ptr<const PatchAutoencoder> encoder,
                             const LpiOptions& options, int threads)
    : model_(std::move(model)), encoder_(std::move(encoder)), options_(options), threads_(threads),
      index_(std::make_unique<Index>()) {
  Require(model_ && encoder_, "LPI: needs a model and an encoder");
  RequireValid(options_, "LPI options");
  Require(encoder_->options().code_dim == model_->code_dim(), "LPI: the model's codes have ", model_->code_dim(),
          " dimensions, the encoder gives ", encoder_->options().code_dim, " (built with another network?)");
  const std::size_t n = model_->geometry()->cloud().size();
  for (std::size_t i = 0; i < n; ++i)
    if (model_->valid()[i]) {
      index_->row_point.push_back(static_cast<int>(i));
      index_->row_point.push_back(static_cast<int>(i));
    }
  Require(!index_->row_point.empty(), "LPI: the model has no valid patch code");
  index_->codes.resize(static_cast<Eigen::Index>(index_->row_point.size()), model_->code_dim());
  Eigen::Index r = 0;
  for (std::size_t i = 0; i < n; ++i)
    if (model_->valid()[i]) {
      index_->codes.row(r++) = model_->codes().row(static_cast<Eigen::Index>(2 * i));
      index_->codes.row(r++) = model_->codes().row(static_cast<Eigen::Index>(2 * i + 1));
    }
  index_->tree = std::make_unique<Index::Tree>(model_->code_dim(), std::cref(index_->codes), 10);
}

LpiHypotheses::~LpiHypotheses() = default;

std::vector<PointMatch> LpiHypotheses::Match(const Eigen::MatrixXf& scene_codes, const std::vector<int>& which) const {
  Require(static_cast<std::size_t>(scene_codes.rows()) == which.size(), "LPI: ", scene_codes.rows(), " codes for ",
          which.size(), " scene points");
  std::vector<PointMatch> out;
  if (which.empty()) return out;
  Require(scene_codes.cols() == model_->code_dim(), "LPI: scene codes of ", scene_codes.cols(), " dimensions, the model's ",
          model_->code_dim());
  const int k = options_.neighbours;
  // Each model point has two rows: 2 (k + 1) rows hold at least k + 1 distinct points.
  const std::size_t rows = std::min<std::size_t>(2 * static_cast<std::size_t>(k + 1), index_->row_point.size());
  std::vector<Eigen::Index> idx(rows);
  std::vector<float> d2(rows);
  std::vector<float> query(static_cast<std::size_t>(scene_codes.cols()));
  std::vector<std::pair<int, float>> distinct;  // (model point, code distance), nearest first
  const float max_d = static_cast<float>(CodeGateDistance(options_.max_code_distance, model_->code_dim()));
  for (std::size_t s = 0; s < which.size(); ++s) {
    for (Eigen::Index c = 0; c < scene_codes.cols(); ++c) query[static_cast<std::size_t>(c)] = scene_codes(static_cast<Eigen::Index>(s), c);
    nanoflann::KNNResultSet<float, Eigen::Index> result(rows);
    result.init(idx.data(), d2.data());
    index_->tree->index->findNeighbors(result, query.data(), nanoflann::SearchParams());
    const std::size_t found = result.size();
    distinct.clear();
    for (std::size_t j = 0; j < found && static_cast<int>(distinct.size()) <= k; ++j) {
      const int m = index_->row_point[static_cast<std::size_t>(idx[j])];
      bool seen = false;
      for (const auto& [p, dist] : distinct) seen = seen || p == m;
      if (!seen) distinct.emplace_back(m, std::sqrt(std::max(0.0f, d2[j])));
    }
    const int kept = std::min<int>(k, static_cast<int>(distinct.size()));
    // Lowe 2004, Sec. 7.1, for k candidates: the k-th nearest model point clearly nearer than
    // the (k + 1)-th, else the point's texture is ambiguous.
    if (options_.ratio < 1 && static_cast<int>(distinct.size()) > k &&
        distinct[static_cast<std::size_t>(k - 1)].second > options_.ratio * distinct[static_cast<std::size_t>(k)].second)
      continue;
    for (int j = 0; j < kept; ++j) {
      if (distinct[static_cast<std::size_t>(j)].second > max_d) break;
      out.push_back({which[s], distinct[static_cast<std::size_t>(j)].first, distinct[static_cast<std::size_t>(j)].second});
    }
  }
  return out;
}

std::vector<PoseHypothesis> LpiHypotheses::Generate(const PointCloud& scene, const PointCloud* organised, const ImageF* depth,
                                                    const Intrinsics* intrinsics, PpfStats& stats) const {
  std::vector<PoseHypothesis> out;
  if (!organised || !depth || !intrinsics || !organised->HasColors() || scene.empty()) return out;
  const auto t0 = Clock::now();
  // Steps 1-2: the scene points' codes (as LPPPF's, lpppf.h) and their nearest model codes.
  std::vector<int> which;
  const Eigen::MatrixXf codes =
      ScenePatchCodes(scene, *organised, *depth, *intrinsics, *encoder_, model_->patch_options(), &which);
  const std::vector<PointMatch> matches = Match(codes, which);
  stats.describe = std::chrono::duration<double>(Clock::now() - t0).count();
  stats.reference_points = static_cast<int>(which.size());
  // Step 3: RANSAC poses; their inlier counts are their votes.
  const PpfModel& g = *model_->geometry();
  const std::vector<RansacPose> poses = RansacRigidPoses(scene.points, scene.normals, g.cloud().points, g.cloud().normals,
                                                         matches, g.diameter(), options_, threads_);
  for (const RansacPose& p : poses) {
    PoseHypothesis h;
    h.camera_from_object = p.camera_from_object;
    h.votes = static_cast<int>(p.inliers.size());
    out.push_back(h);
  }
  return out;
}

std::unique_ptr<PpfDetector> MakeLpiDetector(std::shared_ptr<const LpppfModel> model,
                                             std::shared_ptr<const PatchAutoencoder> encoder, const LpiOptions& options,
                                             const PpfOptions& detect, std::vector<Pose> symmetries) {
  Require(model != nullptr, "LPI detector: no model");
  auto geometry = model->geometry();
  auto source = std::make_unique<LpiHypotheses>(std::move(model), std::move(encoder), options, detect.threads);
  return std::make_unique<PpfDetector>(std::move(geometry), std::move(source), detect, std::move(symmetries));
}

}  // namespace pickpose
