#include "pickpose/grasp/suction.h"

#include <algorithm>
#include <cmath>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/transform.h"

namespace pickpose {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Height map of the measured points in the face frame: per cell the highest point (face z, out
// of the object) and whether a point lies on the face plane (within support_distance).
struct HeightMap {
  double x0 = 0, y0 = 0, cell = 0;
  int nx = 0, ny = 0;
  std::vector<float> top;        // -inf where empty
  std::vector<std::uint8_t> on;  // a point on the face plane
  std::vector<float> fixed;      // highest point of a known obstacle box over the cell (-inf: none)

  int Index(double x, double y) const {
    const int i = static_cast<int>(std::floor((x - x0) / cell));
    const int j = static_cast<int>(std::floor((y - y0) / cell));
    if (i < 0 || j < 0 || i >= nx || j >= ny) return -1;
    return j * nx + i;
  }
};

}  // namespace

std::string SuctionGripper::Check() const {
  if (!(cup_diameter > 0.005 && cup_diameter < 0.5)) return "cup_diameter must be in (0.005, 0.5) m";
  if (rows < 1 || columns < 1 || rows * columns > 64) return "rows and columns must be >= 1 (at most 64 cups)";
  if (!(row_spacing >= 0 && column_spacing >= 0)) return "spacings must be >= 0";
  if (rows > 1 && row_spacing < cup_diameter) return "row_spacing must be at least the cup diameter";
  if (columns > 1 && column_spacing < cup_diameter) return "column_spacing must be at least the cup diameter";
  if (!(cup_height > 0 && stroke >= 0 && stroke < cup_height)) return "need cup_height > stroke >= 0";
  if (!(palm_thickness > 0 && palm_margin >= 0)) return "palm_thickness must be > 0, palm_margin >= 0";
  if (!(flange_offset >= cup_height + palm_thickness)) return "flange_offset must reach behind the palm";
  if (!(vacuum_pressure > 0 && vacuum_pressure <= 101325)) return "vacuum_pressure must be in (0, 101325] Pa";
  if (!(seal_tolerance > 0 && seal_tolerance < 0.02)) return "seal_tolerance must be in (0, 0.02) m";
  if (!(seal_fraction > 0 && seal_fraction <= 1)) return "seal_fraction must be in (0, 1]";
  if (!(max_seal_tilt_deg >= 0 && max_seal_tilt_deg < 90)) return "max_seal_tilt_deg must be in [0, 90)";
  return "";
}

double SuctionGripper::CupForce() const { return vacuum_pressure * kPi * CupRadius() * CupRadius(); }

std::vector<Vec3d> SuctionGripper::CupCentres() const {
  std::vector<Vec3d> c;
  for (int r = 0; r < rows; ++r)
    for (int k = 0; k < columns; ++k)
      c.emplace_back((k - 0.5 * (columns - 1)) * column_spacing, (r - 0.5 * (rows - 1)) * row_spacing, 0.0);
  return c;
}

Vec2d SuctionGripper::PalmSize() const {
  return Vec2d((columns - 1) * column_spacing + cup_diameter + 2 * palm_margin,
               (rows - 1) * row_spacing + cup_diameter + 2 * palm_margin);
}

Pose SuctionGripper::HandFromTool() const { return MakePose(Mat3d::Identity(), Vec3d(0, 0, flange_offset)); }

std::string SuctionPlanOptions::Check() const {
  if (!(edge_margin >= 0 && edge_margin < 0.1)) return "edge_margin must be in [0, 0.1) m";
  if (!(support_distance > 0 && support_distance < 0.05)) return "support_distance must be in (0, 0.05) m";
  if (!(min_cup_support >= 0 && min_cup_support <= 1)) return "min_cup_support must be in [0, 1]";
  if (!(full_support >= 0 && full_support <= 1)) return "full_support must be in [0, 1]";
  if (!(clearance > 0 && clearance < 0.2)) return "clearance must be in (0, 0.2) m";
  if (!(cell >= 0.001 && cell <= 0.05)) return "cell must be in [0.001, 0.05] m";
  if (!(max_shift >= 0 && max_shift <= 1)) return "max_shift must be in [0, 1] m";
  if (!(shift_step > 0)) return "shift_step must be > 0";
  if (!(max_turn_deg >= 0 && max_turn_deg <= 15)) return "max_turn_deg must be in [0, 15]";
  if (!(turn_step_deg > 0 && turn_step_deg <= 15)) return "turn_step_deg must be in (0, 15]";
  if (!(pregrasp_distance >= 0 && pregrasp_distance <= 1)) return "pregrasp_distance must be in [0, 1] m";
  if (!(max_face_tilt_deg >= 0 && max_face_tilt_deg <= 90)) return "max_face_tilt_deg must be in [0, 90]";
  if (obstacles.size() % 6 != 0) return "obstacles must be 6 numbers per box (centre x, y, z, size x, y, z)";
  for (std::size_t i = 0; i < obstacles.size(); ++i)
    if (!std::isfinite(obstacles[i]) || (i % 6 >= 3 && obstacles[i] < 0))
      return "obstacles must be finite, with sizes >= 0";
  return "";
}

namespace {

// The grasp on one face of the box (axis, sign: outward normal sign * r.col(axis)), as
// PlanSuctionGrasp describes; feasible = false with a reason when nothing fits on it.
SuctionGrasp PlanOnFace(const Pose& base_from_object, const Vec3d& lo, const Vec3d& hi, int axis, double sign,
                        const std::vector<Vec3f>& points, const SuctionGripper& g, const SuctionPlanOptions& o) {
  SuctionGrasp out;
  const Vec3d centre = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  const Mat3d& r = base_from_object.linear();
  const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
  const int ax = half[a1] >= half[a2] ? a1 : a2;  // the face's longer side: the rows of cups
  const int ay = ax == a1 ? a2 : a1;
  const Vec3d fz = sign * r.col(axis);
  const Vec3d fx = r.col(ax);
  const Vec3d fy = fz.cross(fx);
  Mat3d face_r;
  face_r << fx, fy, fz;
  Vec3d face_centre_obj = centre;
  face_centre_obj[axis] += sign * half[axis];
  out.base_from_face = MakePose(face_r, base_from_object * face_centre_obj);
  const double lx = half[ax], ly = half[ay];  // face half sizes along face x, y
  const std::vector<Vec3d> cups = g.CupCentres();
  const double rad = g.CupRadius();
  // The cups centred on the face is the best fit there is (a slide only moves a cup outwards).
  for (const Vec3d& cup : cups)
    if (std::abs(cup.x()) + rad > lx - o.edge_margin || std::abs(cup.y()) + rad > ly - o.edge_margin) {
      out.reason = "the cups do not fit on the estimated face";
      return out;
    }

  // Height map over the face and the gripper's reach beyond it.
  const Vec2d palm = g.PalmSize();
  HeightMap map;
  map.cell = o.cell;
  const double ext_x = lx + o.max_shift + 0.5 * palm.x(), ext_y = ly + 0.5 * palm.y();
  map.x0 = -ext_x;
  map.y0 = -ext_y;
  map.nx = static_cast<int>(std::ceil(2 * ext_x / o.cell));
  map.ny = static_cast<int>(std::ceil(2 * ext_y / o.cell));
  map.top.assign(static_cast<std::size_t>(map.nx) * map.ny, -1e30f);
  map.on.assign(map.top.size(), 0);
  const Pose face_from_base = out.base_from_face.inverse();
  for (const Vec3f& p : points) {
    if (!p.allFinite()) continue;
    const Vec3d q = face_from_base * p.cast<double>();
    if (q.z() < -0.1 || q.z() > 0.5) continue;
    const int idx = map.Index(q.x(), q.y());
    if (idx < 0) continue;
    map.top[idx] = std::max(map.top[idx], static_cast<float>(q.z()));
    if (std::abs(q.z()) <= o.support_distance) map.on[idx] = 1;
  }
  // The known obstacle boxes: over each cell, the highest point of the cell's centre line (along
  // the face normal, the same -0.1 .. 0.5 m as the measured points) inside a box (slab method).
  map.fixed.assign(map.top.size(), -1e30f);
  if (!o.obstacles.empty()) {
    const Vec3d up = out.base_from_face.linear().col(2);
    for (int j = 0; j < map.ny; ++j)
      for (int i = 0; i < map.nx; ++i) {
        const Vec3d start = out.base_from_face * Vec3d(map.x0 + (i + 0.5) * map.cell, map.y0 + (j + 0.5) * map.cell, 0.0);
        float& top = map.fixed[static_cast<std::size_t>(j) * map.nx + i];
        for (std::size_t b = 0; b + 5 < o.obstacles.size(); b += 6) {
          double t0 = -0.1, t1 = 0.5;
          for (int a = 0; a < 3 && t0 <= t1; ++a) {
            const double lo_a = o.obstacles[b + a] - 0.5 * o.obstacles[b + 3 + a];
            const double hi_a = o.obstacles[b + a] + 0.5 * o.obstacles[b + 3 + a];
            if (std::abs(up[a]) < 1e-12) {
              if (start[a] < lo_a || start[a] > hi_a) t0 = 1, t1 = 0;
              continue;
            }
            double ta = (lo_a - start[a]) / up[a], tb = (hi_a - start[a]) / up[a];
            if (ta > tb) std::swap(ta, tb);
            t0 = std::max(t0, ta);
            t1 = std::min(t1, tb);
          }
          if (t0 <= t1) top = std::max(top, static_cast<float>(t1));
        }
      }
  }

  // Candidate grasps: the face turned about its normal through its centre by up to
  // max_turn_deg (a yaw error of the estimate swings the outer cups, 250 mm out, 4 mm per
  // degree: the measured support decides), the centre slid along (and a little across) the
  // turned face; the smallest slide and turn first (1 degree weighs as 1 cm).
  struct Candidate {
    Vec2d centre;
    double turn;  // rad
  };
  std::vector<Candidate> candidates;
  const int nsx = static_cast<int>(std::floor(o.max_shift / o.shift_step + 1e-9));
  const int nsy = static_cast<int>(std::floor(0.25 * 2 * ly / o.shift_step + 1e-9));
  const int nt = o.turn_step_deg > 0 ? static_cast<int>(std::floor(o.max_turn_deg / o.turn_step_deg + 1e-9)) : 0;
  for (int i = -nsx; i <= nsx; ++i)
    for (int j = -nsy; j <= nsy; ++j)
      for (int k = -nt; k <= nt; ++k)
        candidates.push_back({Vec2d(i * o.shift_step, j * o.shift_step), k * o.turn_step_deg * kPi / 180});
  auto cost = [](const Candidate& c) {
    const double turn_cm = c.turn * 180 / kPi * 0.01;  // 1 degree ~ 1 cm
    return c.centre.squaredNorm() + turn_cm * turn_cm;
  };
  std::stable_sort(candidates.begin(), candidates.end(),
                   [&](const Candidate& a, const Candidate& b) { return cost(a) < cost(b) - 1e-15; });

  std::string first_reason;
  // The palm's footprint in the tool frame, each cell with the height above the face that
  // blocks it: `clearance` under a cup (widened by the clearance), else the palm's height (it
  // rides the cups' length above the face, less half the stroke and the clearance).
  struct PalmCell {
    double x, y, limit;
  };
  std::vector<PalmCell> palm_cells;
  {
    const double palm_height = g.cup_height - 0.5 * g.stroke - o.clearance;
    const double wide = rad + o.clearance;
    for (double y = -0.5 * palm.y(); y <= 0.5 * palm.y(); y += o.cell)
      for (double x = -0.5 * palm.x(); x <= 0.5 * palm.x(); x += o.cell) {
        bool under_cup = false;
        for (const Vec3d& cup : cups) under_cup = under_cup || (Vec2d(x, y) - cup.head<2>()).squaredNorm() <= wide * wide;
        palm_cells.push_back({x, y, under_cup ? o.clearance : palm_height});
      }
  }
  // Two passes: a grasp where every cup has its whole lip on the measured face (full_support)
  // first, anywhere; only then one that meets min_cup_support.
  for (const double need : {std::max(o.full_support, o.min_cup_support), o.min_cup_support}) {
    for (const Candidate& cand : candidates) {
      const Vec2d& c = cand.centre;
      const double ct = std::cos(cand.turn), st = std::sin(cand.turn);
      // A point of the gripper (tool x, y) in the estimated face's frame.
      auto place = [&](double x, double y) {
        const Vec2d q = c + Vec2d(x, y);
        return Vec2d(ct * q.x() - st * q.y(), st * q.x() + ct * q.y());
      };
      // 1. Every cup on the (turned) estimated face, edge_margin inside.
      bool inside = true;
      for (const Vec3d& cup : cups)
        inside = inside && std::abs(c.x() + cup.x()) + rad <= lx - o.edge_margin &&
                 std::abs(c.y() + cup.y()) + rad <= ly - o.edge_margin;
      if (!inside) {
        if (first_reason.empty()) first_reason = "the cups do not fit on the estimated face";
        continue;
      }
      // 2. Every cup on a measured surface in the face plane: of the cells under its lip that hold
      // a measurement (at least half of them must), the fraction on the face plane.
      double min_support = 1;
      for (const Vec3d& cup : cups) {
        const Vec2d p = place(cup.x(), cup.y());
        int n = 0, measured = 0, on = 0;
        for (double y = -rad; y <= rad; y += o.cell)
          for (double x = -rad; x <= rad; x += o.cell) {
            if (x * x + y * y > rad * rad) continue;
            ++n;
            const int idx = map.Index(p.x() + x, p.y() + y);
            if (idx < 0 || map.top[idx] < -1e29f) continue;
            ++measured;
            if (map.on[idx]) ++on;
          }
        const double support = measured * 2 >= n && measured > 0 ? static_cast<double>(on) / measured : 0.0;
        min_support = std::min(min_support, support);
      }
      if (min_support < need) {
        if (first_reason.empty())
          first_reason = "a cup is not on a measured surface of the face (support " + std::to_string(min_support) + ")";
        continue;
      }
      // 3. Nothing measured in the gripper's way (palm_cells' limits), and no known obstacle.
      int blocking = 0, fixed = 0;
      for (const PalmCell& cell : palm_cells) {
        const Vec2d p = place(cell.x, cell.y);
        const int idx = map.Index(p.x(), p.y());
        if (idx >= 0 && map.top[idx] > cell.limit) ++blocking;
        if (idx >= 0 && map.fixed[idx] > cell.limit) ++fixed;
      }
      if (fixed > 0) {
        if (first_reason.empty()) first_reason = "the gripper would meet a known obstacle box (the bin, a wall) over " +
                                                 std::to_string(fixed) + " cells";
        continue;
      }
      if (blocking > 2) {
        if (first_reason.empty()) first_reason = "something lies above the face under the gripper (" +
                                                 std::to_string(blocking) + " cells)";
        continue;
      }
      out.feasible = true;
      out.shift = c;
      out.turn_deg = cand.turn * 180 / kPi;
      out.min_support = min_support;
      out.blocking_cells = blocking;
      break;
    }
    if (out.feasible || need <= o.min_cup_support) break;
  }
  if (!out.feasible) {
    out.reason = first_reason.empty() ? "no grasp position" : first_reason;
    return out;
  }
  // Tool: z into the object (against the face normal), x along the face's length.
  Mat3d tool_r;
  const double turn = out.turn_deg * kPi / 180;
  const Vec3d tz = -fz, tx = std::cos(turn) * fx + std::sin(turn) * fy, ty = tz.cross(tx);
  tool_r << tx, ty, tz;
  const Vec3d origin = out.base_from_face * Vec3d(std::cos(turn) * out.shift.x() - std::sin(turn) * out.shift.y(),
                                                  std::sin(turn) * out.shift.x() + std::cos(turn) * out.shift.y(), 0.0);
  out.base_from_tool = MakePose(tool_r, origin);
  out.base_from_pregrasp = MakePose(tool_r, origin - o.pregrasp_distance * tz);
  return out;
}

}  // namespace

SuctionGrasp PlanSuctionGrasp(const Pose& base_from_object, const Bounds& bounds, const std::vector<Vec3f>& points,
                              const SuctionGripper& g, const SuctionPlanOptions& o) {
  RequireValid(g, "suction gripper");
  RequireValid(o, "suction plan options");
  Require(base_from_object.matrix().allFinite(), "PlanSuctionGrasp: the object pose is not finite");
  Require(bounds.Valid() && bounds.min.allFinite() && bounds.max.allFinite(), "PlanSuctionGrasp: invalid model bounds");
  const Vec3d lo = bounds.min.cast<double>(), hi = bounds.max.cast<double>();
  const Mat3d& r = base_from_object.linear();
  // The box's faces by how far their outward normal points upwards in the base frame, the most
  // upward first; those tilted beyond max_face_tilt_deg are not tried. A board leaning at 50
  // degrees shows its edge most upwards, where the cups do not fit, and its broad face next.
  struct Face {
    int axis;
    double sign, up;
  };
  std::vector<Face> faces;
  for (int a = 0; a < 3; ++a)
    for (double s : {1.0, -1.0}) faces.push_back({a, s, s * r(2, a)});
  std::stable_sort(faces.begin(), faces.end(), [](const Face& x, const Face& y) { return x.up > y.up; });
  const double min_up = std::cos(o.max_face_tilt_deg * kPi / 180);
  SuctionGrasp first;
  for (std::size_t f = 0; f < faces.size(); ++f) {
    if (faces[f].up < min_up) {
      if (f == 0)
        first.reason = "the top face is tilted " + std::to_string(std::acos(std::clamp(faces[f].up, -1.0, 1.0)) * 180 / kPi) +
                       " deg from horizontal (limit " + std::to_string(o.max_face_tilt_deg) + ")";
      break;
    }
    SuctionGrasp grasp = PlanOnFace(base_from_object, lo, hi, faces[f].axis, faces[f].sign, points, g, o);
    if (grasp.feasible) return grasp;
    if (f == 0) first = std::move(grasp);
  }
  return first;
}

}  // namespace pickpose
