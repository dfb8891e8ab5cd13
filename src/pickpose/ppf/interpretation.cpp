#include "pickpose/ppf/interpretation.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"

namespace pickpose {

std::string InterpretationOptions::Check() const {
  if (!(max_shared >= 0 && max_shared <= 1)) return "max_shared must be in [0, 1]";
  if (!(min_score >= -1 && min_score <= 1)) return "min_score must be in [-1, 1]";
  if (!(depth_tolerance > 0 && depth_tolerance < 1)) return "depth_tolerance must be in (0, 1) (fraction of the diameter)";
  if (cell < 1 || cell > 64) return "cell must be in [1, 64] pixels";
  return "";
}

std::vector<int> ExplainedCells(const PpfModel& model, const Pose& camera_from_object, const RgbdFrame& frame,
                                double depth_tolerance, int cell) {
  const Intrinsics& k = frame.intrinsics;
  const int cells_per_row = (k.width + cell - 1) / cell;
  const float tolerance = static_cast<float>(depth_tolerance * model.diameter());
  const double step = model.options().tau_d * model.diameter();  // the model's sample spacing
  const Eigen::Isometry3f pose = camera_from_object.cast<float>();
  const PointCloud& points = model.cloud();
  std::vector<int> cells;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Vec3f p = pose * points.points[i];
    const Vec3f n = pose.linear() * points.normals[i];
    if (!(p.z() > 0) || n.dot(p) >= 0) continue;  // behind the camera or facing away
    const Vec2d uv = k.Project(p.cast<double>());
    // Each sample stands for a disc of the sample spacing: the cells whose centre pixel lies in
    // its projected square, where the measured depth agrees with the sample's tangent plane
    // (so that a sparsely sampled large model covers its surface like a dense small one).
    const double radius = std::min(64.0, 0.5 * std::max(k.fx, k.fy) * step / p.z());  // pixels (bounded near the camera)
    const int c0 = static_cast<int>(std::floor((uv.x() - radius) / cell)), c1 = static_cast<int>(std::floor((uv.x() + radius) / cell));
    const int r0 = static_cast<int>(std::floor((uv.y() - radius) / cell)), r1 = static_cast<int>(std::floor((uv.y() + radius) / cell));
    for (int r = std::max(r0, 0); r <= r1; ++r)
      for (int c = std::max(c0, 0); c <= c1 && c < cells_per_row; ++c) {
        const int u = c * cell + cell / 2, v = r * cell + cell / 2;
        if (!frame.depth.Contains(u, v)) continue;
        const float z = frame.depth.At(u, v);
        if (!(z > 0)) continue;
        // Depth of the tangent plane n . (x - p) = 0 along the pixel's ray.
        const Vec3f ray = k.Backproject(u, v, 1.0).cast<float>();
        const float along = n.dot(ray);
        if (std::abs(along) < 1e-6f) continue;
        const float z_plane = n.dot(p) / along;
        if (std::abs(z - z_plane) <= tolerance) cells.push_back(r * cells_per_row + c);
      }
  }
  std::sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
  return cells;
}

int ResolveSharedSurfaces(std::vector<ObjectDetections>& objects, const RgbdFrame& frame,
                          const InterpretationOptions& options) {
  RequireValid(options, "scene interpretation options");
  const std::string why = frame.Check();
  Require(why.empty(), "scene interpretation: invalid frame: ", why);
  struct Candidate {
    std::size_t object = 0, index = 0;
    std::vector<int> cells;
    bool accepted = false;  // may explain pixels away
  };
  std::vector<Candidate> all;
  for (std::size_t o = 0; o < objects.size(); ++o) {
    Require(objects[o].model != nullptr, "scene interpretation: object ", objects[o].obj_id, " has no model");
    for (std::size_t i = 0; i < objects[o].detections.size(); ++i) {
      const Detection& d = objects[o].detections[i];
      Candidate c;
      c.object = o;
      c.index = i;
      c.cells = ExplainedCells(*objects[o].model, d.camera_from_object, frame, options.depth_tolerance, options.cell);
      c.accepted = d.score >= options.min_score;
      all.push_back(std::move(c));
    }
  }
  std::vector<std::vector<char>> drop(objects.size());
  for (std::size_t o = 0; o < objects.size(); ++o) drop[o].assign(objects[o].detections.size(), 0);
  int dropped = 0;
  std::vector<int> shared;
  for (const Candidate& a : all) {
    if (a.cells.empty()) continue;
    for (const Candidate& b : all) {
      if (b.object == a.object || !b.accepted || b.cells.size() <= a.cells.size()) continue;
      // Only a more likely explanation takes pixels away: a wrong pose of a large object over
      // clutter must not remove the true pose of a small one (real frames, docs/ppf.md).
      const Detection& da = objects[a.object].detections[a.index];
      const Detection& db = objects[b.object].detections[b.index];
      if (options.require_more_likely && db.confidence < da.confidence) continue;
      shared.clear();
      std::set_intersection(a.cells.begin(), a.cells.end(), b.cells.begin(), b.cells.end(), std::back_inserter(shared));
      if (static_cast<double>(shared.size()) > options.max_shared * static_cast<double>(a.cells.size())) {
        drop[a.object][a.index] = 1;
        ++dropped;
        break;
      }
    }
  }
  for (std::size_t o = 0; o < objects.size(); ++o) {
    std::vector<Detection> kept;
    for (std::size_t i = 0; i < objects[o].detections.size(); ++i)
      if (!drop[o][i]) kept.push_back(objects[o].detections[i]);
    objects[o].detections = std::move(kept);
  }
  return dropped;
}

}  // namespace pickpose
