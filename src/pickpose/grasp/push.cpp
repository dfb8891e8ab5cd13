#include "pickpose/grasp/push.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {

std::string PushOptions::Check() const {
  if (!(depth_below_top > 0 && depth_below_top < 0.2)) return "depth_below_top must be in (0, 0.2) m";
  if (!(min_bite > 0 && min_bite <= depth_below_top)) return "min_bite must be in (0, depth_below_top]";
  if (!(standoff >= 0 && standoff < 0.5)) return "standoff must be in [0, 0.5) m";
  if (!(distance > 0 && distance < 1)) return "distance must be in (0, 1) m";
  if (!(lift >= 0 && lift < 1)) return "lift must be in [0, 1) m";
  if (!(clearance >= 0 && clearance < 0.1)) return "clearance must be in [0, 0.1) m";
  if (!(wall_margin >= 0 && wall_margin < 0.5)) return "wall_margin must be in [0, 0.5) m";
  if (!(floor_margin >= 0 && floor_margin < 0.5)) return "floor_margin must be in [0, 0.5) m";
  if (!(max_slide >= 0 && max_slide < 1)) return "max_slide must be in [0, 1) m";
  return "";
}

std::array<Vec3d, 8> BoxCorners(const Pose& base_from_object, const Bounds& b) {
  const Vec3d lo = b.min.cast<double>(), hi = b.max.cast<double>();
  std::array<Vec3d, 8> corners;
  for (int i = 0; i < 8; ++i)
    corners[i] = base_from_object * Vec3d((i & 1) ? hi.x() : lo.x(), (i & 2) ? hi.y() : lo.y(), (i & 4) ? hi.z() : lo.z());
  return corners;
}

double HighestCorner(const Pose& base_from_object, const Bounds& b) {
  double z = -std::numeric_limits<double>::infinity();
  for (const Vec3d& c : BoxCorners(base_from_object, b)) z = std::max(z, c.z());
  return z;
}

Vec3d PusherSize(const SuctionGripper& g) {
  const Vec2d palm = g.PalmSize();
  return Vec3d(palm.x(), palm.y(), g.cup_height + g.palm_thickness);
}

namespace {

// The feasible sweeps, one per direction, preferred first; `reason` says why none when empty.
std::vector<PushPlan> Plan(const Pose& base_from_object, const Bounds& bounds, const std::vector<Vec3f>& points,
                           const SuctionGripper& g, const std::vector<double>& region, const PushOptions& o,
                           std::string* reason) {
  RequireValid(o, "push options");
  RequireValid(g, "suction gripper");
  Require(base_from_object.matrix().allFinite(), "PlanPush: the object pose is not finite");
  Require(bounds.Valid() && bounds.min.allFinite() && bounds.max.allFinite(), "PlanPush: invalid model bounds");
  Require(region.size() == 6 && region[0] < region[3] && region[1] < region[4] && region[2] < region[5],
          "PlanPush: the region must be 6 numbers x0, y0, z0, x1, y1, z1 with x0 < x1, y0 < y1, z0 < z1");
  std::vector<PushPlan> plans;
  PushPlan out;
  const Vec3d lo = bounds.min.cast<double>(), hi = bounds.max.cast<double>();
  const Vec3d half = 0.5 * (hi - lo);
  const Vec3d centre = base_from_object * (0.5 * (lo + hi));
  const std::array<Vec3d, 8> corners = BoxCorners(base_from_object, bounds);
  out.top_z = HighestCorner(base_from_object, bounds);
  int long_axis = 0;
  for (int a = 1; a < 3; ++a)
    if (half[a] > half[long_axis]) long_axis = a;
  const Vec2d along_board = base_from_object.linear().col(long_axis).head<2>();
  const Vec2d region_centre(0.5 * (region[0] + region[3]), 0.5 * (region[1] + region[4]));
  Vec2d to_centre = region_centre - centre.head<2>();
  if (to_centre.norm() < 1e-6) to_centre = Vec2d(1, 0);
  std::vector<Vec2d> directions;
  if (along_board.norm() < 0.3) {
    directions.push_back(to_centre.normalized());  // standing on its end: towards the middle
  } else {
    Vec2d d(-along_board.y(), along_board.x());
    d.normalize();
    if (d.dot(to_centre) < 0) d = -d;
    directions = {d, -d};
  }
  const Vec3d size = PusherSize(g);
  const double hx = 0.5 * size.x(), hy = 0.5 * size.y();
  // Footprint (a rectangle hx by hy about xy, x along `along`) inside the region less the margin.
  auto inside = [&](const Vec2d& xy, const Vec2d& along, const Vec2d& d) {
    for (double sx : {-1.0, 1.0})
      for (double sy : {-1.0, 1.0}) {
        const Vec2d p = xy + sx * hx * along + sy * hy * d;
        if (p.x() < region[0] + o.wall_margin || p.x() > region[3] - o.wall_margin ||
            p.y() < region[1] + o.wall_margin || p.y() > region[4] - o.wall_margin)
          return false;
      }
    return true;
  };
  std::vector<double> slides{0.0};
  for (double s = 0.02; s <= o.max_slide + 1e-9; s += 0.02) {
    slides.push_back(s);
    slides.push_back(-s);
  }
  std::string first_reason;
  for (const Vec2d& d : directions) {
    const Vec2d along(-d.y(), d.x());
    double near_side = 0;  // the board's extent behind its centre along -d
    for (const Vec3d& c : corners) near_side = std::max(near_side, -(c.head<2>() - centre.head<2>()).dot(d));
    const Vec2d start0 = centre.head<2>() - d * (near_side + hy + o.standoff);
    const Vec2d end0 = start0 + d * (o.standoff + o.distance);
    // The measured points any slide's start footprint can cover (within the slide and the
    // footprint's half diagonal of start0), found once for all slides.
    const double reach = o.max_slide + std::hypot(hx, hy) + 1e-6;
    std::vector<Vec3f> near_start;
    for (const Vec3f& p : points)
      if (p.allFinite() && (p.head<2>().cast<double>() - start0).norm() <= reach) near_start.push_back(p);
    for (double s : slides) {
      const Vec2d start = start0 + s * along, end = end0 + s * along;
      if (!inside(start, along, d) || !inside(end, along, d)) {
        if (first_reason.empty()) first_reason = "the pusher does not fit inside the pick region beside the board";
        continue;
      }
      // The start's column: the highest measured point under the pusher's footprint there.
      double column = -std::numeric_limits<double>::infinity();
      for (const Vec3f& p : near_start) {
        const Vec2d q = p.head<2>().cast<double>() - start;
        if (std::abs(q.dot(along)) <= hx && std::abs(q.dot(d)) <= hy) column = std::max(column, double(p.z()));
      }
      const double z = std::max({out.top_z - o.depth_below_top, column + o.clearance, region[2] + o.floor_margin});
      if (z > out.top_z - o.min_bite) {
        if (first_reason.empty())
          first_reason = column + o.clearance > region[2] + o.floor_margin
                             ? "something measured beside the board reaches up to its top"
                             : "the board is too low to push";
        continue;
      }
      Mat3d r;
      const Vec3d tz(0, 0, -1), tx(along.x(), along.y(), 0);
      r << tx, tz.cross(tx), tz;
      out.feasible = true;
      out.direction = Vec3d(d.x(), d.y(), 0);
      out.base_from_start = MakePose(r, Vec3d(start.x(), start.y(), z));
      out.base_from_end = MakePose(r, Vec3d(end.x(), end.y(), z));
      out.base_from_above = MakePose(r, Vec3d(start.x(), start.y(), z + o.lift));
      plans.push_back(out);
      break;
    }
  }
  *reason = first_reason.empty() ? "no push fits" : first_reason;
  return plans;
}

}  // namespace

PushPlan PlanPush(const Pose& base_from_object, const Bounds& bounds, const std::vector<Vec3f>& points,
                  const SuctionGripper& g, const std::vector<double>& region, const PushOptions& o) {
  std::string reason;
  const std::vector<PushPlan> plans = Plan(base_from_object, bounds, points, g, region, o, &reason);
  if (!plans.empty()) return plans.front();
  PushPlan none;
  none.reason = reason;
  return none;
}

std::vector<PushPlan> PlanPushes(const Pose& base_from_object, const Bounds& bounds, const std::vector<Vec3f>& points,
                                 const SuctionGripper& g, const std::vector<double>& region, const PushOptions& o,
                                 std::string* reason) {
  std::string why;
  std::vector<PushPlan> plans = Plan(base_from_object, bounds, points, g, region, o, &why);
  if (reason) *reason = plans.empty() ? why : "";
  return plans;
}

}  // namespace pickpose
