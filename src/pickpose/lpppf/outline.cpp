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
                const OutlineRefineOptions& o) {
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
  out.value = static_cast<double>(agree - free_space - continuing) / rendered;
  out.residual = agree > 0 ? residual / agree : 1e9;
  return out;
}

Pose Shifted(const Pose& camera_from_object, double dx, double dy, double turn, double roll = 0) {
  Pose object_delta = Pose::Identity();
  object_delta.linear() = (Eigen::AngleAxisd(turn, Vec3d::UnitZ()) * Eigen::AngleAxisd(roll, Vec3d::UnitX())).toRotationMatrix();
  object_delta.translation() = Vec3d(dx, dy, 0);
  return camera_from_object * object_delta;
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
  if (threads < 0 || threads > 256) return "threads must be in [0, 256] (0 = hardware concurrency)";
  return "";
}

OutlineFit RefineOutline(const Mesh& mesh, const Pose& camera_from_object, const ImageF& depth,
                         const Intrinsics& intrinsics, const OutlineRefineOptions& options) {
  RequireValid(options, "outline refinement options");
  Require(intrinsics.Valid(), "outline refinement: invalid intrinsics: ", intrinsics.Check());
  Require(depth.width == intrinsics.width && depth.height == intrinsics.height, "outline refinement: depth ",
          depth.width, " x ", depth.height, " does not match the intrinsics' ", intrinsics.width, " x ", intrinsics.height);
  OutlineFit fit;
  fit.camera_from_object = camera_from_object;
  const Agreement start = Score(mesh, camera_from_object, depth, intrinsics, options);
  if (start.rendered == 0) return fit;
  fit.initial = start.value;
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
        scores[i] = Score(mesh, Shifted(camera_from_object, c.dx, c.dy, c.turn, c.roll), depth, intrinsics, options);
      }
    });
  };
  Agreement best = start;
  double bx = 0, by = 0, bt = 0;
  std::vector<Candidate> list;
  const int nx = static_cast<int>(std::floor(options.search_x / options.coarse_step + 1e-9));
  const int ny = static_cast<int>(std::floor(options.search_y / options.coarse_step + 1e-9));
  for (int i = -nx; i <= nx; ++i)
    for (int j = -ny; j <= ny; ++j) list.push_back({i * options.coarse_step, j * options.coarse_step, 0.0, 0.0});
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
  list.clear();
  for (int t = -nt; t <= nt; ++t)
    if (t != 0) list.push_back({bx, by, t * options.turn_step, 0.0});
  evaluate(list);
  for (std::size_t k = 0; k < list.size(); ++k)
    if (scores[k].value > best.value) { best = scores[k]; bt = list[k].turn; }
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
      best = Score(mesh, Shifted(camera_from_object, bx, by, bt), depth, intrinsics, options);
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
  fit.agreement = best.value;
  fit.rendered = best.rendered;
  return fit;
}

}  // namespace pickpose
