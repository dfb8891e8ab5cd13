#include "pickpose/grasp/parallel_jaw.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"
#include "pickpose/geometry/kdtree.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

bool Finite(const std::vector<double>& v) {
  return std::all_of(v.begin(), v.end(), [](double x) { return std::isfinite(x); });
}

}  // namespace

std::string JawGripper::Check() const {
  if (!(stroke > 0.005 && stroke < 0.5)) return "stroke must be in (5, 500) mm";
  if (!(pad_width > 0.002 && pad_height > 0.002)) return "pad_width and pad_height must exceed 2 mm";
  if (!(finger_thickness > 0.001)) return "finger_thickness must exceed 1 mm";
  if (!(finger_length >= pad_height)) return "finger_length must be at least pad_height";
  if (!(palm_x > 0 && palm_y > 0 && palm_z > 0)) return "palm sizes must be > 0";
  if (!(flange_offset >= finger_length + palm_z - TipDepth())) return "flange_offset must reach behind the palm";
  if (!(grip_force >= 1 && grip_force <= 1000)) return "grip_force must be in [1, 1000] N";
  if (!(friction > 0 && friction <= 2)) return "friction must be in (0, 2]";
  if (!(pad_torsion >= 0 && pad_torsion <= 0.05)) return "pad_torsion must be in [0, 50] mm";
  return "";
}

Pose JawGripper::HandFromTool() const {
  Pose p = Pose::Identity();
  p.translation() = Vec3d(0, 0, flange_offset);
  return p;
}

std::string JawPlanOptions::Check() const {
  if (support_normal.size() != 3 || !Finite(support_normal) ||
      Vec3d(support_normal[0], support_normal[1], support_normal[2]).norm() < 1e-6)
    return "support_normal must be 3 finite numbers, not all zero";
  if (!(yaw_step_deg >= 1 && yaw_step_deg <= 90)) return "yaw_step_deg must be in [1, 90]";
  if (!(clearance >= 0 && clearance < 0.05)) return "clearance must be in [0, 50) mm";
  if (!(grasp_depth > 0 && grasp_depth < 0.3)) return "grasp_depth must be in (0, 300) mm";
  if (!(support_clearance >= 0 && support_clearance < 0.1)) return "support_clearance must be in [0, 100) mm";
  if (!(min_contact_height > 0 && min_contact_height < 0.1)) return "min_contact_height must be in (0, 100) mm";
  if (!(exclude_margin >= 0 && exclude_margin < 0.05)) return "exclude_margin must be in [0, 50) mm";
  if (max_blocking_points < 0) return "max_blocking_points must be >= 0";
  if (!(pregrasp_distance >= 0 && pregrasp_distance < 1)) return "pregrasp_distance must be in [0, 1) m";
  if (!(centre_weight >= 0 && width_weight >= 0 && depth_weight >= 0)) return "centre_weight, width_weight and depth_weight must be >= 0";
  if (!(level_step > 0.001 && level_step < 0.1)) return "level_step must be in (1, 100) mm";
  if (!(max_overhang >= 0 && max_overhang < 0.05)) return "max_overhang must be in [0, 50) mm";
  if (!(max_contact_angle_deg > 0 && max_contact_angle_deg < 90)) return "max_contact_angle_deg must be in (0, 90)";
  if (!(contact_patch > 0 && contact_patch < 0.02)) return "contact_patch must be in (0, 20) mm";
  if (!(pad_edge_margin >= 0 && pad_edge_margin < 0.015)) return "pad_edge_margin must be in [0, 15) mm";
  return "";
}

std::array<JawBox, 3> JawBoxes(const JawGripper& g, double opening) {
  std::array<JawBox, 3> boxes;
  // Fingers: from the fingertip (z = +TipDepth, the pads' lower edge) up to the palm's face.
  const double finger_z = g.TipDepth() - 0.5 * g.finger_length;
  for (int i = 0; i < 2; ++i) {
    boxes[i].tool_from_box.translation() =
        Vec3d((i == 0 ? -1 : 1) * (0.5 * opening + 0.5 * g.finger_thickness), 0, finger_z);
    boxes[i].size = Vec3d(g.finger_thickness, g.pad_width, g.finger_length);
  }
  boxes[2].tool_from_box.translation() = Vec3d(0, 0, g.TipDepth() - g.finger_length - 0.5 * g.palm_z);
  boxes[2].size = Vec3d(std::max(g.palm_x, opening + 2 * g.finger_thickness), g.palm_y, g.palm_z);
  return boxes;
}

JawGrasp PlanJawGrasp(const Pose& base_from_object, const std::vector<Vec3f>& model_points,
                      const std::vector<Vec3f>& points_in_base, const JawGripper& gripper, const JawPlanOptions& o) {
  PointCloud model;
  model.points = model_points;
  return PlanJawGrasp(base_from_object, model, points_in_base, gripper, o);
}

JawGrasp PlanJawGrasp(const Pose& base_from_object, const PointCloud& model_cloud, const std::vector<Vec3f>& points_in_base,
                      const JawGripper& gripper, const JawPlanOptions& o) {
  JawGrasp refusal;
  const std::vector<JawGrasp> grasps = PlanJawGrasps(base_from_object, model_cloud, points_in_base, gripper, o, 1, &refusal);
  return grasps.empty() ? refusal : grasps.front();
}

JawGrasp FlippedJawGrasp(const JawGrasp& grasp) {
  JawGrasp g = grasp;
  Pose turn = Pose::Identity();
  turn.linear() = Eigen::AngleAxisd(kPi, Vec3d::UnitZ()).toRotationMatrix();
  g.base_from_tool = grasp.base_from_tool * turn;
  g.base_from_pregrasp = grasp.base_from_pregrasp * turn;
  g.contacts_in_object = {grasp.contacts_in_object[1], grasp.contacts_in_object[0]};
  g.yaw_deg = grasp.yaw_deg + 180;
  return g;
}

std::vector<JawGrasp> PlanJawGrasps(const Pose& base_from_object, const PointCloud& model_cloud,
                                    const std::vector<Vec3f>& points_in_base, const JawGripper& gripper,
                                    const JawPlanOptions& o, int max_grasps, JawGrasp* refusal) {
  Require(max_grasps >= 1, "PlanJawGrasps: max_grasps must be >= 1, got ", max_grasps);
  std::vector<std::pair<double, JawGrasp>> found;  // (cost, grasp)
  const std::vector<Vec3f>& model_points = model_cloud.points;
  const bool with_normals = model_cloud.HasNormals();
  RequireValid(gripper, "jaw gripper");
  RequireValid(o, "jaw grasp planning");
  Require(base_from_object.matrix().allFinite(), "PlanJawGrasp: the pose is not finite");
  JawGrasp best;
  std::vector<Vec3d> model, normal;  // base frame
  std::vector<int> model_index;
  for (std::size_t i = 0; i < model_points.size(); ++i)
    if (model_points[i].allFinite() && (!with_normals || model_cloud.normals[i].allFinite())) {
      model.push_back(base_from_object * model_points[i].cast<double>());
      if (with_normals) normal.push_back(base_from_object.linear() * model_cloud.normals[i].cast<double>());
      model_index.push_back(static_cast<int>(i));
    }
  if (model.empty()) {
    best.reason = "the model has no finite points";
    if (refusal) *refusal = best;
    return {};
  }
  const Vec3d up = o.SupportNormalUnit();
  const Vec3d e1 = (std::abs(up.x()) < 0.9 ? Vec3d::UnitX() : Vec3d::UnitY()).cross(up).normalized();
  const Vec3d e2 = up.cross(e1);
  Vec3d centre = Vec3d::Zero();
  double top = -std::numeric_limits<double>::infinity(), bottom = std::numeric_limits<double>::infinity();
  for (const Vec3d& p : model) {
    centre += p;
    top = std::max(top, up.dot(p));
    bottom = std::min(bottom, up.dot(p));
  }
  centre /= static_cast<double>(model.size());
  double radius = 0;
  for (const Vec3d& p : model) radius = std::max(radius, (p - centre - up * up.dot(p - centre)).norm());
  // The pads' levels tried (up coordinate of the tool origin): from grasp_depth below the top
  // down in level_step steps to where the fingertips are support_clearance above the bottom.
  const double lowest = bottom + o.support_clearance + gripper.TipDepth();
  std::vector<double> levels;
  for (double l = std::max(top - o.grasp_depth, lowest); l >= lowest - 1e-9 && levels.size() < 20; l -= o.level_step) {
    const double overlap = std::min(top, l + 0.5 * gripper.pad_height) - std::max(bottom, l - 0.5 * gripper.pad_height);
    if (overlap >= o.min_contact_height) levels.push_back(l);
  }
  if (levels.empty()) {
    best.reason = "the object is too flat for the fingers (" + std::to_string(static_cast<int>(1000 * (top - bottom))) +
                  " mm tall)";
    if (refusal) *refusal = best;
    return {};
  }
  // Measured points that could block: near the object across the approach, above the fingertips,
  // and not on the object itself.
  std::vector<Vec3d> obstacles;
  {
    std::vector<Vec3f> model_f;
    model_f.reserve(model.size());
    for (const Vec3d& p : model) model_f.push_back(p.cast<float>());
    const KdTree tree(model_f);
    const double reach = radius + gripper.stroke + std::max(gripper.palm_x, gripper.palm_y) + 0.02;
    const double floor = levels.back() - gripper.TipDepth() - 0.002;
    for (const Vec3f& q : points_in_base) {
      if (!q.allFinite()) continue;
      const Vec3d p = q.cast<double>();
      const Vec3d d = p - centre;
      if (up.dot(p) < floor || (d - up * up.dot(d)).norm() > reach) continue;
      float sq = 0;
      if (tree.Nearest(q, &sq) >= 0 && sq <= o.exclude_margin * o.exclude_margin) continue;
      obstacles.push_back(p);
    }
  }
  int blocked = 0, too_wide = 0, empty = 0, candidates = 0;
  int overhang = 0, slanted = 0, edge = 0;
  for (double yaw = 0; yaw < 180 - 1e-9; yaw += o.yaw_step_deg) {
    const double t = yaw * kPi / 180;
    const Vec3d x = std::cos(t) * e1 + std::sin(t) * e2;  // closing direction
    const Vec3d z = -up;                                  // approach
    const Vec3d y = z.cross(x);
    for (std::size_t li = 0; li < levels.size(); ++li) {
      const double level = levels[li];
      ++candidates;
      // Contact slab (between the pads) and sweep (everything the fingers pass on the way down).
      double a = std::numeric_limits<double>::infinity(), b = -a, a2 = a, b2 = -a;
      int ia = -1, ib = -1;
      for (std::size_t i = 0; i < model.size(); ++i) {
        const Vec3d d = model[i] - centre;
        const double u = x.dot(d), v = y.dot(d), w = up.dot(model[i]);
        if (std::abs(v) <= 0.5 * gripper.pad_width + o.clearance && w >= level - gripper.TipDepth()) {
          a2 = std::min(a2, u);
          b2 = std::max(b2, u);
        }
        if (std::abs(v) <= 0.5 * gripper.pad_width && std::abs(w - level) <= 0.5 * gripper.pad_height) {
          if (u < a) a = u, ia = static_cast<int>(i);
          if (u > b) b = u, ib = static_cast<int>(i);
        }
      }
      if (ia < 0) {
        ++empty;
        continue;
      }
      const double opening = (b2 - a2) + 2 * o.clearance;
      if (opening > gripper.stroke) {
        ++too_wide;
        continue;
      }
      // The pads must close on the widest part of what they pass: where the object is wider
      // above the pads, squeezing drives it up and out of the grip.
      if ((a - a2) > o.max_overhang || (b2 - b) > o.max_overhang) {
        ++overhang;
        continue;
      }
      // Each pad's contact patch (the model points within contact_patch of its extreme) must lie
      // on the pad's face, not at its edge (an edge contact rocks and slips), and, with normals,
      // face the pad (antipodal: its mean normal near -x for pad 0, +x for pad 1).
      {
        Vec3d na = Vec3d::Zero(), nb = Vec3d::Zero();
        double wa = 0, wb = 0;
        int ca = 0, cb = 0;
        for (std::size_t i = 0; i < model.size(); ++i) {
          const Vec3d dd = model[i] - centre;
          const double u = x.dot(dd), v = y.dot(dd), w = up.dot(model[i]);
          if (std::abs(v) > 0.5 * gripper.pad_width || std::abs(w - level) > 0.5 * gripper.pad_height) continue;
          if (u <= a + o.contact_patch) {
            wa += w, ++ca;
            if (with_normals) na += normal[i];
          }
          if (u >= b - o.contact_patch) {
            wb += w, ++cb;
            if (with_normals) nb += normal[i];
          }
        }
        const double face = 0.5 * gripper.pad_height - o.pad_edge_margin;
        if (std::abs(wa / ca - level) > face || std::abs(wb / cb - level) > face) {
          ++edge;
          continue;
        }
        const double cos_max = std::cos(o.max_contact_angle_deg * kPi / 180);
        if (with_normals &&
            (na.norm() < 1e-9 || nb.norm() < 1e-9 || -x.dot(na.normalized()) < cos_max || x.dot(nb.normalized()) < cos_max)) {
          ++slanted;
          continue;
        }
      }
      const double uc = 0.5 * (a2 + b2);
      Pose base_from_tool = Pose::Identity();
      Mat3d r;
      r.col(0) = x;
      r.col(1) = y;
      r.col(2) = z;
      base_from_tool.linear() = r;
      base_from_tool.translation() = centre + uc * x + (level - up.dot(centre)) * up;
      // The fingers and the palm swept from the grasp back to the pre-grasp.
      const Pose tool_from_base = base_from_tool.inverse();
      const auto boxes = JawBoxes(gripper, opening);
      int blocking = 0;
      for (const Vec3d& p : obstacles) {
        const Vec3d q = tool_from_base * p;
        for (const JawBox& box : boxes) {
          const Vec3d l = q - box.tool_from_box.translation();
          if (std::abs(l.x()) <= 0.5 * box.size.x() && std::abs(l.y()) <= 0.5 * box.size.y() &&
              l.z() <= 0.5 * box.size.z() && l.z() >= -0.5 * box.size.z() - o.pregrasp_distance) {
            ++blocking;
            break;
          }
        }
      }
      if (blocking > o.max_blocking_points) {
        ++blocked;
        continue;
      }
      const double cost = o.centre_weight * std::abs(uc) + o.width_weight * (b - a) + o.depth_weight * (levels[0] - level);
      JawGrasp g;
      g.feasible = true;
      g.base_from_tool = base_from_tool;
      g.opening = opening;
      g.contact_width = b - a;
      g.contacts_in_object = {model_points[static_cast<std::size_t>(model_index[ia])].cast<double>(),
                              model_points[static_cast<std::size_t>(model_index[ib])].cast<double>()};
      g.yaw_deg = yaw;
      g.centre_offset = std::abs(uc);
      g.blocking_points = blocking;
      found.emplace_back(cost, g);
    }
  }
  best.candidates = candidates;
  best.blocked = blocked;
  best.too_wide = too_wide;
  best.slanted = slanted + edge;
  if (!found.empty()) {
    // Best first; equal costs keep the order tried (yaw, then level), so the result is deterministic.
    std::stable_sort(found.begin(), found.end(), [](const auto& p, const auto& q) { return p.first < q.first; });
    if (static_cast<int>(found.size()) > max_grasps) found.resize(static_cast<std::size_t>(max_grasps));
    Pose back = Pose::Identity();
    back.translation() = Vec3d(0, 0, -o.pregrasp_distance);
    std::vector<JawGrasp> out;
    for (auto& [cost, g] : found) {
      g.base_from_pregrasp = g.base_from_tool * back;
      g.candidates = candidates;
      g.blocked = blocked;
      g.too_wide = too_wide;
      g.slanted = slanted + edge;
      out.push_back(g);
    }
    return out;
  }
  if (blocked > 0) {
    best.reason = "every closing direction that fits the stroke is blocked by measured points (" + std::to_string(blocked) +
                  " of " + std::to_string(candidates) + " directions)";
  } else if (slanted > 0 || edge > 0) {
    best.reason = "no grasp has both contact patches on the pads' faces (" + std::to_string(edge) +
                  " grasps touch with a pad's edge) and facing the pads within " +
                  std::to_string(static_cast<int>(o.max_contact_angle_deg)) + " degrees (" + std::to_string(slanted) +
                  " would leave the friction cones)";
  } else if (overhang > 0) {
    best.reason = "the object is wider above the pads than between them in every direction that fits (" +
                  std::to_string(overhang) + " of " + std::to_string(candidates) + " grasps): squeezing would push it out";
  } else if (too_wide > 0) {
    best.reason = "the object is wider than the " + std::to_string(static_cast<int>(std::lround(1000 * gripper.stroke))) +
                  " mm stroke in every direction";
  } else {
    best.reason = "no model surface between the pads at the grasp height";
  }
  if (refusal) *refusal = best;
  return {};
}

}  // namespace pickpose
