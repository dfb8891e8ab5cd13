// ICP refinement of result files: wires io (frames, meshes) and geometry (clouds, normals,
// ICP) together; the maths lives in geometry/icp.h (point-to-plane, Low 2004).
#include "pickpose/eval/refine.h"

#include <chrono>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/random.h"
#include "pickpose/geometry/cloud.h"
#include "pickpose/geometry/sampling.h"

namespace pickpose {

std::string RefineOptions::Check() const {
  if (model_points < 10) return "model_points must be at least 10";
  if (model_points > 10000000) return "model_points must be at most 10000000";
  return "";
}

RefineModels::RefineModels(const BopDataset& dataset, const RefineOptions& options)
    : dataset_(&dataset), options_(options) {
  RequireValid(options_, "refine options");
}

const PointCloud& RefineModels::Get(int obj_id) {
  auto it = cache_.find(obj_id);
  if (it != cache_.end()) return it->second;
  const Mesh mesh = dataset_->LoadModel(obj_id, false);
  Require(!mesh.faces.empty(), dataset_->ModelPath(obj_id, false),
          ": the model has no faces (surface sampling for ICP needs a mesh)");
  // Independent stream per object: the points do not depend on the order objects are met.
  Rng rng = Rng::ForItem(static_cast<std::uint64_t>(options_.seed), static_cast<std::uint64_t>(obj_id));
  PointCloud cloud = SampleSurface(mesh, options_.model_points, rng);
  return cache_.emplace(obj_id, std::move(cloud)).first->second;
}

std::vector<IcpResult> RefineInFrame(const RgbdFrame& frame, const std::vector<const PointCloud*>& models,
                                     const std::vector<Pose>& camera_from_models, const IcpOptions& icp,
                                     const OrganizedNormalOptions& normals) {
  Require(models.size() == camera_from_models.size(),
          "RefineInFrame: one initial pose per model expected, got ", camera_from_models.size(),
          " poses for ", models.size(), " models");
  RequireValid(icp, "icp options");
  RequireValid(normals, "normal options");
  const std::string why = frame.intrinsics.Check();
  Require(why.empty(), "RefineInFrame: invalid intrinsics: ", why);
  Require(!frame.depth.Empty(), "RefineInFrame: the frame has no depth image");
  Require(frame.depth.width == frame.intrinsics.width && frame.depth.height == frame.intrinsics.height,
          "RefineInFrame: depth is ", frame.depth.width, "x", frame.depth.height, " but the intrinsics say ",
          frame.intrinsics.width, "x", frame.intrinsics.height);
  PointCloud cloud = CloudFromDepth(frame.depth, frame.intrinsics);
  EstimateNormalsOrganized(cloud, normals);
  const IcpScene scene(cloud, &frame.intrinsics);
  std::vector<IcpResult> results;
  results.reserve(models.size());
  for (std::size_t i = 0; i < models.size(); ++i) {
    Require(models[i] != nullptr && !models[i]->empty(), "RefineInFrame: model ", i, " is empty");
    Require(camera_from_models[i].matrix().allFinite(), "RefineInFrame: initial pose ", i, " is not finite");
    results.push_back(RefineIcp(*models[i], scene, camera_from_models[i], icp));
  }
  return results;
}

std::vector<PoseEstimate> RefineEstimates(const BopDataset& dataset, const std::vector<PoseEstimate>& estimates,
                                          const RefineOptions& options, const IcpOptions& icp,
                                          const OrganizedNormalOptions& normals) {
  RequireValid(options, "refine options");
  RequireValid(icp, "icp options");
  RefineModels models(dataset, options);
  // Rows of each image, in file order.
  std::map<std::pair<int, int>, std::vector<std::size_t>> rows_of_image;
  for (std::size_t i = 0; i < estimates.size(); ++i) {
    const PoseEstimate& e = estimates[i];
    Require(dataset.FindImage(e.scene_id, e.im_id) != nullptr, dataset.dir(), "/", dataset.split(),
            ": results row ", i + 1, " names scene ", e.scene_id, " image ", e.im_id,
            ", which is not in the dataset");
    rows_of_image[{e.scene_id, e.im_id}].push_back(i);
  }
  std::vector<PoseEstimate> refined = estimates;
  for (const auto& [key, rows] : rows_of_image) {
    const BopImage& image = *dataset.FindImage(key.first, key.second);
    // Model sampling is cached and excluded from the time, like model databases (CONVENTIONS).
    std::vector<const PointCloud*> clouds;
    std::vector<Pose> initial;
    for (std::size_t r : rows) {
      clouds.push_back(&models.Get(estimates[r].obj_id));
      initial.push_back(estimates[r].camera_from_object);
    }
    const RgbdFrame frame = dataset.LoadFrame(image);
    Require(!frame.depth.Empty(), image.scene_dir, ": image ", image.im_id,
            " has no depth image (refinement needs depth)");
    // Timed from the loaded frame: the original time already paid for reading the image.
    const auto start = std::chrono::steady_clock::now();
    const std::vector<IcpResult> results = RefineInFrame(frame, clouds, initial, icp, normals);
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    for (std::size_t k = 0; k < rows.size(); ++k) {
      PoseEstimate& out = refined[rows[k]];
      const bool failed = results[k].inliers < icp.min_correspondences ||
                          !results[k].camera_from_model.matrix().allFinite();
      if (!(failed && options.keep_failed)) out.camera_from_object = results[k].camera_from_model;
      out.time = (estimates[rows[k]].time >= 0 ? estimates[rows[k]].time : 0.0) + seconds;
    }
  }
  return refined;
}

}  // namespace pickpose
