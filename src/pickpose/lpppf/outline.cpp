// pickpose/lpppf/outline.cpp: outline refinement against the measured depth (outline.h).
#include "pickpose/lpppf/outline.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "pickpose/core/error.h"
#include "pickpose/core/options.h"
#include "pickpose/core/parallel.h"
#include "pickpose/geometry/zbuffer.h"

namespace pickpose {
namespace {

struct Agreement {
  double value = -1e9;
  int rendered = 0;
  double residual = 1e9;  // mean |measured - rendered| depth over the agreeing pixels, metres
};

Agreement Score(const Mesh& mesh, const Pose& pose, const ImageF& depth, const Intrinsics& K,
                const OutlineRefineOptions& o, double norm = 0) {
  Agreement out;
  const DepthWindow win = RenderMeshDepthWindow(mesh, pose, K, o.band, /*cull_back_faces=*/true);  // a closed board
  if (win.z.empty()) return out;
  const float tol = static_cast<float>(o.depth_tolerance);
  int agree = 0, free_space = 0, continuing = 0, rendered = 0;
  double residual = 0;
  thread_local std::vector<std::uint8_t> visited;
  visited.assign(win.z.size(), 0);
  for (int y = 0; y < win.h; ++y)
    for (int x = 0; x < win.w; ++x) {
      const float zr = win.z[static_cast<std::size_t>(y) * win.w + x];
      if (zr <= 0) continue;
      ++rendered;
      const int u = win.u0 + x, v = win.v0 + y;
      const float zm = depth.At(u, v);
      if (zm > 0) {
        if (std::abs(zm - zr) < tol) {
          ++agree;
          residual += std::abs(zm - zr);
        } else if (zm > zr + tol) {
          ++free_space;  // the camera sees past the model
        }
      }
      // An outline pixel: do the measured pixels just outside continue its surface?
      const bool edge = x == 0 || y == 0 || x == win.w - 1 || y == win.h - 1 ||
                        win.z[static_cast<std::size_t>(y) * win.w + x - 1] <= 0 ||
                        win.z[static_cast<std::size_t>(y) * win.w + x + 1] <= 0 ||
                        win.z[static_cast<std::size_t>(y - 1) * win.w + x] <= 0 ||
                        win.z[static_cast<std::size_t>(y + 1) * win.w + x] <= 0;
      if (!edge) continue;
      for (int dy = -o.band; dy <= o.band; ++dy)
        for (int dx = -o.band; dx <= o.band; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx < 0 || yy < 0 || xx >= win.w || yy >= win.h) continue;
          const std::size_t idx = static_cast<std::size_t>(yy) * win.w + xx;
          if (win.z[idx] > 0 || visited[idx]) continue;
          visited[idx] = 1;
          const float zo = depth.At(win.u0 + xx, win.v0 + yy);
          if (zo > 0 && std::abs(zo - zr) < tol) ++continuing;
        }
    }
  if (rendered == 0) return out;
  out.rendered = rendered;
  out.value = static_cast<double>(agree - free_space - continuing) / (norm > 0 ? norm : rendered);
  out.residual = agree > 0 ? residual / agree : 1e9;
  return out;
}

Pose Shifted(const Pose& camera_from_object, double dx, double dy, double turn, double roll = 0) {
  Pose object_delta = Pose::Identity();
  object_delta.linear() = (Eigen::AngleAxisd(turn, Vec3d::UnitZ()) * Eigen::AngleAxisd(roll, Vec3d::UnitX())).toRotationMatrix();
  object_delta.translation() = Vec3d(dx, dy, 0);
  return camera_from_object * object_delta;
}


// Plane fit of the measured face turned towards the camera (z = +-the board's half thickness in
// the object frame): least squares z = a x + b y + c over the measured points that agree with
// the rendering and lie on that face, `face_margin` inside its edges (the sensor blurs edges),
// then once more over the points within 3 robust sigmas of the first plane. Returns the pose
// whose face lies on that plane, the face's in-plane position and turn kept (the pose turned
// about the face points' centroid). Unchanged when too few points or the correction is larger
// than `face_max_shift` / `face_max_tilt` (a wrong board).
// `box`: the mesh's bounds (ComputeBounds).
Pose FitFace(const Mesh& mesh, const Bounds& box, const Pose& pose, const ImageF& depth, const Intrinsics& K,
             const OutlineRefineOptions& o) {
  const DepthWindow win = RenderMeshDepthWindow(mesh, pose, K, 0, /*cull_back_faces=*/true);
  if (win.z.empty()) return pose;
  const Vec3d lo = box.min.cast<double>(), hi = box.max.cast<double>();
  // The face towards the camera: +z when the object's z axis points at the camera.
  const Vec3d axis = pose.linear().col(2);
  const bool top_is_max = axis.dot(pose.translation()) < 0;
  const double face_z = top_is_max ? hi.z() : lo.z();
  const Pose object_from_camera = pose.inverse();
  const double tol = o.depth_tolerance;
  std::vector<Vec3d> pts;
  for (int y = 0; y < win.h; ++y)
    for (int x = 0; x < win.w; ++x) {
      const float zr = win.z[static_cast<std::size_t>(y) * win.w + x];
      if (zr <= 0) continue;
      const int u = win.u0 + x, v = win.v0 + y;
      const float zm = depth.At(u, v);
      if (!(zm > 0) || std::abs(zm - zr) >= tol) continue;
      const Vec3d p = object_from_camera * K.Backproject(u, v, zm);
      if (std::abs(p.z() - face_z) >= tol) continue;
      if (p.x() < lo.x() + o.face_margin || p.x() > hi.x() - o.face_margin || p.y() < lo.y() + o.face_margin ||
          p.y() > hi.y() - o.face_margin)
        continue;
      pts.push_back(p);
    }
  constexpr std::size_t kMinPoints = 30;
  if (pts.size() < kMinPoints) return pose;
  Eigen::Vector3d abc = Eigen::Vector3d::Zero();
  std::vector<char> use(pts.size(), 1);
  for (int pass = 0; pass < 2; ++pass) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
    Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
    std::size_t n = 0;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (!use[i]) continue;
      const Eigen::Vector3d row(pts[i].x(), pts[i].y(), 1.0);
      A += row * row.transpose();
      rhs += row * pts[i].z();
      ++n;
    }
    if (n < kMinPoints) return pose;
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
    if (ldlt.info() != Eigen::Success || ldlt.rcond() < 1e-12) return pose;
    abc = ldlt.solve(rhs);
    if (pass == 1) break;
    std::vector<double> res(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i)
      res[i] = std::abs(pts[i].z() - (abc[0] * pts[i].x() + abc[1] * pts[i].y() + abc[2]));
    std::vector<double> sorted = res;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double sigma = std::max(1.4826 * sorted[sorted.size() / 2], 0.0005);
    for (std::size_t i = 0; i < pts.size(); ++i) use[i] = res[i] <= 3.0 * sigma;
  }
  Vec3d centroid = Vec3d::Zero();
  int n = 0;
  for (std::size_t i = 0; i < pts.size(); ++i)
    if (use[i]) { centroid += pts[i]; ++n; }
  centroid /= std::max(n, 1);
  // The face point under the centroid moves onto the fitted plane, the face's normal onto the
  // plane's normal (the shortest turn).
  const Vec3d from(centroid.x(), centroid.y(), face_z);
  const Vec3d to(centroid.x(), centroid.y(), abc[0] * centroid.x() + abc[1] * centroid.y() + abc[2]);
  const Vec3d normal = Vec3d(-abc[0], -abc[1], 1.0).normalized();
  const Eigen::Quaterniond turn = Eigen::Quaterniond::FromTwoVectors(Vec3d::UnitZ(), normal);
  if ((to - from).norm() > o.face_max_shift || turn.angularDistance(Eigen::Quaterniond::Identity()) > o.face_max_tilt)
    return pose;
  Pose delta = Pose::Identity();
  delta.linear() = turn.toRotationMatrix();
  delta.translation() = to - delta.linear() * from;
  return pose * delta;
}

}  // namespace

std::string OutlineRefineOptions::Check() const {
  if (detections < 0) return "detections must be >= 0";
  if (!(search_x >= 0 && search_y >= 0 && search_x < 1 && search_y < 1)) return "search_x and search_y must be in [0, 1) m";
  if (!(coarse_step > 0 && fine_step > 0 && fine_step <= coarse_step)) return "steps must be positive, fine_step <= coarse_step";
  if ((search_x / coarse_step + 1) * (search_y / coarse_step + 1) > 1e5) return "the coarse grid is too large (search / coarse_step)";
  if (!(search_turn >= 0 && search_turn < 0.5)) return "search_turn must be in [0, 0.5) rad";
  if (!(turn_step > 0)) return "turn_step must be positive";
  if (!(depth_tolerance > 0 && depth_tolerance < 0.5)) return "depth_tolerance must be in (0, 0.5) m";
  if (band < 1 || band > 20) return "band must be in [1, 20] pixels";
  if (!(plateau >= 0 && plateau < 1)) return "plateau must be in [0, 1)";
  if (!(search_roll >= 0 && search_roll < 0.5 && roll_step > 0)) return "search_roll must be in [0, 0.5) rad and roll_step positive";
  if (!(search_along >= 0 && search_along <= 1 && along_step > 0)) return "search_along must be in [0, 1] and along_step positive";
  if (search_along > 0 && along_step < 0.001) return "along_step must be at least 0.001 m";
  if (!(pivot_fraction >= 0 && pivot_fraction <= 1)) return "pivot_fraction must be in [0, 1]";
  if (!(face_margin >= 0 && face_margin < 0.5)) return "face_margin must be in [0, 0.5) m";
  if (!(face_max_shift >= 0 && face_max_shift < 1 && face_max_tilt >= 0 && face_max_tilt < 1.5))
    return "face_max_shift must be in [0, 1) m and face_max_tilt in [0, 1.5) rad";
  if (!(evidence_shift >= 0 && evidence_shift < 1)) return "evidence_shift must be in [0, 1) m";
  if (!(min_along_evidence >= 0 && min_along_evidence <= 2)) return "min_along_evidence must be in [0, 2]";
  if (min_along_evidence > 0 && evidence_shift <= 0) return "min_along_evidence needs evidence_shift > 0";
  if (threads < 0 || threads > 256) return "threads must be in [0, 256] (0 = hardware concurrency)";
  return "";
}

OutlineFit RefineOutline(const Mesh& mesh, const Pose& input_pose, const ImageF& depth,
                         const Intrinsics& intrinsics, const OutlineRefineOptions& options) {
  RequireValid(options, "outline refinement options");
  Require(intrinsics.Valid(), "outline refinement: invalid intrinsics: ", intrinsics.Check());
  Require(depth.width == intrinsics.width && depth.height == intrinsics.height, "outline refinement: depth ",
          depth.width, " x ", depth.height, " does not match the intrinsics' ", intrinsics.width, " x ", intrinsics.height);
  OutlineFit fit;
  fit.camera_from_object = input_pose;
  const Bounds box = ComputeBounds(mesh.vertices);
  if (!box.Valid() || Score(mesh, input_pose, depth, intrinsics, options).rendered == 0) return fit;
  // The search starts from the pose with its face on the measured plane (the voting's pose is
  // a few millimetres off along the normal, and ICP slides along the board).
  const Pose camera_from_object =
      options.fit_face ? FitFace(mesh, box, input_pose, depth, intrinsics, options) : input_pose;
  // Every candidate's agreement counts its pixels against the starting pose's rendered pixels,
  // not its own: a pose slid partly out of the image or under a neighbour would otherwise agree
  // as well with fewer pixels.
  Agreement start = Score(mesh, camera_from_object, depth, intrinsics, options);
  const double norm = options.count_pixels ? start.rendered : 0.0;
  if (norm > 0) start = Score(mesh, camera_from_object, depth, intrinsics, options, norm);
  fit.initial = start.value;
  // The board's extent along its length.
  const double half_length = 0.5 * (box.max.x() - box.min.x()), mid_x = 0.5 * (box.max.x() + box.min.x());
  // Each stage scores a list of candidate poses, in parallel (each into its own slot), then
  // chooses among them in list order: the result does not depend on the number of threads.
  struct Candidate {
    double dx, dy, turn, roll;
  };
  std::vector<Agreement> scores;
  const auto evaluate = [&](const std::vector<Candidate>& list) {
    scores.assign(list.size(), Agreement{});
    const int workers = WorkerCount(options.threads, list.size());
    RunWorkers(workers, [&](int t) {
      for (std::size_t i = static_cast<std::size_t>(t); i < list.size(); i += static_cast<std::size_t>(workers)) {
        const Candidate& c = list[i];
        scores[i] = Score(mesh, Shifted(camera_from_object, c.dx, c.dy, c.turn, c.roll), depth, intrinsics, options, norm);
      }
    });
  };
  Agreement best = start;
  double bx = 0, by = 0, bt = 0;
  std::vector<Candidate> list;
  // The long search: shifts by up to +-`along` along the board's length at turn bt, from
  // (bx, by). Returns whether it moved the board.
  const double along = options.search_along * 2.0 * half_length;
  const bool long_search = along > options.search_x;
  const auto search_along = [&] {
    const int nl = static_cast<int>(std::floor(along / options.along_step + 1e-9));
    const double ux = std::cos(bt), uy = std::sin(bt), x0 = bx, y0 = by;
    list.clear();
    for (int i = -nl; i <= nl; ++i)
      if (i != 0) list.push_back({x0 + i * options.along_step * ux, y0 + i * options.along_step * uy, bt, 0.0});
    evaluate(list);
    bool moved = false;
    for (std::size_t k = 0; k < list.size(); ++k)
      if (scores[k].value > best.value) { best = scores[k]; bx = list[k].dx; by = list[k].dy; moved = true; }
    list.clear();
    return moved;
  };
  // Along the length first, far and coarse: the voting can leave a board a third of its length
  // off when one end is hidden or out of the image.
  if (long_search) search_along();
  const int nx = static_cast<int>(std::floor(options.search_x / options.coarse_step + 1e-9));
  const int ny = static_cast<int>(std::floor(options.search_y / options.coarse_step + 1e-9));
  const double cx0 = bx;
  for (int i = -nx; i <= nx; ++i)
    for (int j = -ny; j <= ny; ++j) list.push_back({cx0 + i * options.coarse_step, j * options.coarse_step, 0.0, 0.0});
  evaluate(list);
  for (std::size_t k = 0; k < list.size(); ++k)
    if (scores[k].value > best.value) { best = scores[k]; bx = list[k].dx; by = list[k].dy; }
  const int nf = static_cast<int>(std::ceil(options.coarse_step / options.fine_step - 1e-9));
  const int nt = static_cast<int>(std::floor(options.search_turn / options.turn_step + 1e-9));
  // The fine grid of shifts around (cx, cy) at `turn`.
  const auto fine_grid = [&](double cx, double cy, double turn) {
    std::vector<Candidate> grid;
    for (int i = -nf; i <= nf; ++i)
      for (int j = -nf; j <= nf; ++j) grid.push_back({cx + i * options.fine_step, cy + j * options.fine_step, turn, 0.0});
    return grid;
  };
  // Fine: shifts around the coarse best, then turns there, then shifts once more.
  const auto shifts = [&](double turn) {
    list = fine_grid(bx, by, turn);
    evaluate(list);
    for (std::size_t k = 0; k < list.size(); ++k)
      if (scores[k].value > best.value) { best = scores[k]; bx = list[k].dx; by = list[k].dy; bt = turn; }
  };
  shifts(0.0);
  // Turns about the centre and, with pivot_fraction > 0, about two points towards the ends: a
  // board turned about one end that lies right (the other end under a neighbour) needs the
  // turn and a shift across together. Turns are by +-search_turn from the current turn bt.
  std::vector<double> pivots = {0.0};
  if (options.pivot_fraction > 0) {
    pivots.push_back(mid_x + options.pivot_fraction * half_length);
    pivots.push_back(mid_x - options.pivot_fraction * half_length);
  }
  const auto turns = [&] {
    list.clear();
    for (double px : pivots)
      for (int t = -nt; t <= nt; ++t) {
        if (t == 0) continue;
        const double turn = bt + t * options.turn_step;
        // The pivot (px, 0) of the board at (bx, by, bt) stays: p' = Rz(turn) (p - pivot) + pivot.
        list.push_back({bx + px * (std::cos(bt) - std::cos(turn)), by + px * (std::sin(bt) - std::sin(turn)), turn, 0.0});
      }
    evaluate(list);
    for (std::size_t k = 0; k < list.size(); ++k)
      if (scores[k].value > best.value) { best = scores[k]; bx = list[k].dx; by = list[k].dy; bt = list[k].turn; }
  };
  turns();
  // A board a few degrees off in the voting can leave the long search above at the wrong place
  // along its length: once turned, the long search again along the turned axis, and when that
  // moves the board, the turns again from there.
  if (options.along_after_turn && bt != 0.0 && long_search && search_along()) {
    shifts(bt);
    turns();
  }
  shifts(bt);
  // A board a few millimetres shorter or narrower than the model (size jitter) fits equally
  // well over a plateau of shifts: take the plateau's centre, not its first cell.
  {
    list = fine_grid(bx, by, bt);
    evaluate(list);
    double sx = 0, sy = 0;
    int count = 0;
    for (std::size_t k = 0; k < list.size(); ++k)
      if (scores[k].value >= best.value - options.plateau) { sx += list[k].dx; sy += list[k].dy; ++count; }
    if (count > 0) {
      bx = sx / count;
      by = sy / count;
      best = Score(mesh, Shifted(camera_from_object, bx, by, bt), depth, intrinsics, options, norm);
    }
  }
  // Roll about the long axis: the agreement's tolerance cannot sense it; the depth residual of
  // the agreeing pixels can. Among rolls that agree about as well, the smallest residual.
  double br = 0;
  if (options.search_roll > 0) {
    const int nr = static_cast<int>(std::floor(options.search_roll / options.roll_step + 1e-9));
    list.clear();
    for (int r = -nr; r <= nr; ++r)
      if (r != 0) list.push_back({bx, by, bt, r * options.roll_step});
    evaluate(list);
    Agreement best_roll = best;
    for (std::size_t k = 0; k < list.size(); ++k)
      if (scores[k].value >= best.value - options.plateau && scores[k].residual < best_roll.residual) {
        best_roll = scores[k];
        br = list[k].roll;
      }
    best = best_roll;
  }
  fit.camera_from_object = Shifted(camera_from_object, bx, by, bt, br);
  if (options.fit_face) {
    fit.camera_from_object = FitFace(mesh, box, fit.camera_from_object, depth, intrinsics, options);
    best = Score(mesh, fit.camera_from_object, depth, intrinsics, options, norm);
  }
  fit.agreement = best.value;
  fit.rendered = best.rendered;
  // Stage 6: the along evidence, from one slide each way along the board's (final) length.
  const double length = 2.0 * half_length;
  if (options.evidence_shift > 0 && best.rendered > 0 && length > 0) {
    double loss = 1e9;
    for (const double s : {-options.evidence_shift, options.evidence_shift})
      loss = std::min(loss, best.value - Score(mesh, Shifted(fit.camera_from_object, s, 0, 0), depth, intrinsics,
                                               options, norm).value);
    fit.along_evidence = std::max(0.0, loss) / (options.evidence_shift / length);
  }
  return fit;
}

}  // namespace pickpose
