// pickpose/eval/refine.h: ICP refinement of every pose in a BOP result file against its depth.
//
// Per image: the depth frame becomes an organised cloud with normals (CloudFromDepth,
// EstimateNormalsOrganized) and one IcpScene; each estimate of the image is refined from its
// pose by point-to-plane ICP (geometry/icp.h) with model points sampled on the model mesh
// (cached per object). The refinement time of the image is added to its time column.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "pickpose/geometry/icp.h"
#include "pickpose/geometry/normals.h"
#include "pickpose/io/bop.h"

namespace pickpose {

struct RefineOptions {
  int model_points = 4000;  // points sampled on each model's surface for ICP
  int seed = 1;             // seed of the surface sampling (deterministic)
  bool keep_failed = true;  // keep the input pose when ICP reports too few correspondences
  template <class V> void Visit(V& v) {
    v("model_points", model_points, "count", "points sampled on each model's surface for ICP");
    v("seed", seed, "-", "seed of the model surface sampling");
    v("keep_failed", keep_failed, "-", "keep the input pose where ICP finds too few correspondences");
  }
  std::string Check() const;
};

// Model points with outward normals, sampled once per object (metres, model frame).
class RefineModels {
 public:
  RefineModels(const BopDataset& dataset, const RefineOptions& options);
  const PointCloud& Get(int obj_id);  // samples the model mesh (models/, not models_eval/)

 private:
  const BopDataset* dataset_;
  RefineOptions options_;
  std::map<int, PointCloud> cache_;
};

// Refines each model's pose in one frame (depth required; one IcpScene for all of them).
// `models[i]` is refined from `camera_from_models[i]`. Returns one result per model.
std::vector<IcpResult> RefineInFrame(const RgbdFrame& frame, const std::vector<const PointCloud*>& models,
                                     const std::vector<Pose>& camera_from_models,
                                     const IcpOptions& icp = {},
                                     const OrganizedNormalOptions& normals = {});

// Every estimate refined (same order as the input). Rows whose image is not in the dataset
// are an Error (naming the row). time = original time + refinement time of the image (seconds;
// the refinement time alone when the original is unknown).
std::vector<PoseEstimate> RefineEstimates(const BopDataset& dataset,
                                          const std::vector<PoseEstimate>& estimates,
                                          const RefineOptions& options = {},
                                          const IcpOptions& icp = {},
                                          const OrganizedNormalOptions& normals = {});

}  // namespace pickpose
