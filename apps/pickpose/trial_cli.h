// apps/pickpose/trial_cli.h: what `trial planks`, `trial objects` and `demo` share: the
// recognisers by method name, the workspace map and the pictures of a pick. Only the CLI includes it.
#pragma once

#include <algorithm>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "command.h"
#include "pickpose/core/error.h"
#include "pickpose/io/config.h"
#include "pickpose/io/image_io.h"
#include "pickpose/ppf/detector.h"
#include "pickpose/sim/content.h"
#include "pickpose/trial/plank_trial.h"
#if defined(PICKPOSE_HAS_LPPPF)
#include "pickpose/lpppf/plank_detector.h"
#include "pickpose/pipeline/object_detectors.h"
#endif
#if defined(PICKPOSE_HAS_JUDGE) && defined(PICKPOSE_HAS_PIPELINE)
#define PICKPOSE_TRIAL_OBJECTS 1
#include "pickpose/grasp/parallel_jaw.h"
#include "pickpose/pipeline/object_detectors.h"
#include "pickpose/trial/object_trial.h"
#endif
#if defined(PICKPOSE_TRIAL_OBJECTS) && defined(PICKPOSE_HAS_KEYPOINTS_NET)
#include "pickpose/keypoints/detector.h"
#include "pickpose/keypoints/keypoints.h"
#include "pickpose/keypoints/network.h"
#include "pickpose/learn/autoencoder.h"  // SetTorchThreads
#endif

namespace pickpose::app {

// The config sections of the plank loop (`trial planks` and the demo's plank half): the cell,
// the controller, the suction gripper and its planning and execution, physics, boards, wood.
inline void ApplyPlankTrialConfig(const nlohmann::json& config, const std::string& path, PlankTrialOptions& o) {
  ApplyConfigSection(config, "trial_cell", o.cell, path);
  ApplyConfigSection(config, "trial_controller", o.controller, path);
  ApplyConfigSection(config, "suction_gripper", o.controller.gripper, path);
  ApplyConfigSection(config, "suction_plan", o.controller.plan, path);
  ApplyConfigSection(config, "arm_links", o.controller.links, path);
  ApplyConfigSection(config, "push", o.controller.push, path);
  ApplyConfigSection(config, "push_run", o.push_run, path);
  ApplyConfigSection(config, "suction_run", o.run, path);
  ApplyConfigSection(config, "sim_physics", o.cell.physics, path);
  ApplyConfigSection(config, "plank", o.cell.plank, path);
  ApplyConfigSection(config, "wood", o.cell.wood, path);
}

// The recogniser the controller uses, by method name.
inline PlankRecognizer MakePlankRecognizer(const std::string& method, const std::string& weights, const Mesh& model,
                                    const nlohmann::json& config, const std::string& config_path) {
  const int threads = ThreadsGiven() ? RequestedThreads() : 0;
  if (method == "lpppf" || method == "lpi") {
#if defined(PICKPOSE_HAS_LPPPF)
    const std::string path = weights.empty() ? DefaultPatchWeightsPath() : weights;
    if (ThreadsGiven()) SetTorchThreads(RequestedThreads());
    auto encoder = std::make_shared<PatchAutoencoder>(PatchAutoencoder::Load(path));
    PlankDetectorConfig c = DefaultPlankDetectorConfig();
    c.method = method;
    c.detect.threads = threads;
    ApplyConfigSection(config, "ppf_model", c.model, config_path);
    ApplyConfigSection(config, "ppf", c.detect, config_path);
    ApplyConfigSection(config, "lpppf_match", c.match, config_path);
    ApplyConfigSection(config, "lpppf_outline", c.outline, config_path);
    ApplyConfigSection(config, "lpi", c.lpi, config_path);
    // The board's symmetries, as sim writes them to models_info.json and dataset mode uses them.
    auto detector = std::make_shared<PlankDetector>(model, encoder, PatchOptionsOf(*encoder, path), c, BoxSymmetriesOf(model));
    return [detector](const RgbdFrame& frame) {
      std::vector<PoseCandidate> out;
      for (const Detection& d : detector->Detect(frame)) out.push_back({d.camera_from_object, d.score});
      return out;
    };
#else
    Fail("--method ", method, ": this build has no libtorch (the learn module); install libtorch-dev and rebuild");
#endif
  }
  if (method == "ppf" || method == "cppf") {
    PpfModelOptions mo;
    mo.method = method;
    PpfOptions po;
    po.threads = threads;
    ApplyConfigSection(config, "ppf_model", mo, config_path);
    ApplyConfigSection(config, "ppf", po, config_path);
    auto detector = std::make_shared<PpfDetector>(std::make_shared<PpfModel>(PpfModel::FromMesh(model, mo)), po,
                                                  BoxSymmetriesOf(model));
    return [detector](const RgbdFrame& frame) {
      std::vector<PoseCandidate> out;
      for (const Detection& d : detector->Detect(frame)) out.push_back({d.camera_from_object, d.score});
      return out;
    };
  }
  Fail("--method '", method, "': known methods are lpppf, lpi, ppf, cppf");
}

// The workspace seen from above, 500 px per metre, base +x to the right and +y up.
//   planks (the plank paper's map): the bin's inside outlined; each pick at its grasp, green held,
//     red grasped and lost, grey no grasp tried.
//   objects (the PVNet paper's Fig. 8): the table outlined and the arm's base (the origin) as a
//     black square; blue circles held, red crosses failed, yellow triangles photos rejected.
enum class WorkspaceView { kPlanks, kObjects };
inline void WriteWorkspaceMap(const std::string& path, const std::vector<PickRecord>& records,
                              WorkspaceView view = WorkspaceView::kPlanks) {
  const bool objects = view == WorkspaceView::kObjects;
  const double x0 = objects ? -0.05 : 0.15, x1 = objects ? 0.85 : 1.15, y0 = objects ? -0.30 : -0.40,
               y1 = objects ? 0.30 : 0.40, ppm = 500;
  const int w = static_cast<int>((x1 - x0) * ppm), h = static_cast<int>((y1 - y0) * ppm);
  ImageU8 img(w, h, 3, 255);
  auto px = [&](double x, double y, int* u, int* v) {
    *u = static_cast<int>((x - x0) * ppm);
    *v = static_cast<int>((y1 - y) * ppm);  // base +y up in the picture
  };
  auto put = [&](int u, int v, int r, int g, int b) {
    if (u < 0 || v < 0 || u >= w || v >= h) return;
    img.At(u, v, 0) = static_cast<std::uint8_t>(r);
    img.At(u, v, 1) = static_cast<std::uint8_t>(g);
    img.At(u, v, 2) = static_cast<std::uint8_t>(b);
  };
  // The outline: the bin's inside (0.90 x 0.70 m around (0.65, 0)) or the table (0.60 x 0.50 m
  // around (0.5, 0), trial/object_cell.cpp).
  const double cx = objects ? 0.5 : 0.65, hx = objects ? 0.30 : 0.45, hy = objects ? 0.25 : 0.35;
  for (double t = 0; t <= 1; t += 0.0005) {
    int u, v;
    for (const auto& [x, y] : {std::pair{cx - hx + 2 * hx * t, -hy}, {cx - hx + 2 * hx * t, hy}, {cx - hx, -hy + 2 * hy * t},
                               {cx + hx, -hy + 2 * hy * t}}) {
      px(x, y, &u, &v);
      put(u, v, 0, 0, 0);
    }
  }
  if (objects) {
    int u, v;
    px(0, 0, &u, &v);
    for (int dv = -5; dv <= 5; ++dv)
      for (int du = -5; du <= 5; ++du) put(u + du, v + dv, 0, 0, 0);
  }
  for (const PickRecord& r : records) {
    int u, v;
    if (objects) {
      for (const Vec3d& q : r.photos_rejected_in_base) {  // yellow triangles
        px(q.x(), q.y(), &u, &v);
        for (int dv = -4; dv <= 4; ++dv)
          for (int du = -5; du <= 5; ++du)
            if (std::abs(du) <= (dv + 4) * 5 / 8) put(u + du, v + dv, 230, 180, 0);
      }
      px(r.grasp_in_base.x(), r.grasp_in_base.y(), &u, &v);
      if (r.success) {  // blue circles
        for (int dv = -5; dv <= 5; ++dv)
          for (int du = -5; du <= 5; ++du)
            if (du * du + dv * dv <= 25 && du * du + dv * dv >= 10) put(u + du, v + dv, 30, 60, 220);
      } else {  // red crosses
        for (int k = -5; k <= 5; ++k)
          for (int t = 0; t <= 1; ++t) put(u + k + t, v + k, 220, 30, 30), put(u + k + t, v - k, 220, 30, 30);
      }
      continue;
    }
    px(r.grasp_in_base.x(), r.grasp_in_base.y(), &u, &v);
    int cr = 150, cg = 150, cb = 150;
    if (r.success) { cr = 20; cg = 160; cb = 40; }
    else if (r.outcome == "no_seal" || r.outcome == "leak" || r.outcome == "dropped") { cr = 210; cg = 30; cb = 30; }
    for (int dv = -4; dv <= 4; ++dv)
      for (int du = -4; du <= 4; ++du)
        if (du * du + dv * dv <= 16) put(u + du, v + dv, cr, cg, cb);
  }
  WritePng(path, img);
}

// Draws on a colour image of the cell seen from `obs`'s camera: points and lines given in the
// base frame, box outlines given by pose and bounds.
class Sketch {
 public:
  explicit Sketch(const Observation& obs)
      : img_(obs.color), camera_from_base_((obs.base_from_hand * obs.hand_from_camera).inverse()), k_(obs.intrinsics) {}
  ImageU8& image() { return img_; }
  void Line(const Vec3d& a, const Vec3d& b, const Rgb8& c) {
    double ua, va, ub, vb;
    if (!Project(a, &ua, &va) || !Project(b, &ub, &vb)) return;
    const int n = static_cast<int>(std::max(std::abs(ub - ua), std::abs(vb - va))) + 1;
    for (int i = 0; i <= n; ++i) {
      const double t = static_cast<double>(i) / n;
      const int u = static_cast<int>(std::lround(ua + t * (ub - ua))), v = static_cast<int>(std::lround(va + t * (vb - va)));
      Dot(u, v, c);
      Dot(u + 1, v, c);
    }
  }
  // The 12 edges of the box [lo, hi] (its frame) placed at base_from_box.
  void Box(const Pose& base_from_box, const Vec3d& lo, const Vec3d& hi, const Rgb8& c) {
    auto corner = [&](int i) { return base_from_box * Vec3d(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z()); };
    for (int i = 0; i < 8; ++i)
      for (int b = 0; b < 3; ++b)
        if (!(i & (1 << b))) Line(corner(i), corner(i | (1 << b)), c);
  }

 private:
  bool Project(const Vec3d& p_base, double* u, double* v) const {
    const Vec3d c = camera_from_base_ * p_base;
    if (c.z() <= 0.01) return false;
    *u = k_.fx * c.x() / c.z() + k_.cx;
    *v = k_.fy * c.y() / c.z() + k_.cy;
    return true;
  }
  void Dot(int u, int v, const Rgb8& c) {
    if (u < 0 || v < 0 || u >= img_.width || v >= img_.height) return;
    for (int ch = 0; ch < 3; ++ch) img_.At(u, v, ch) = c[ch];
  }
  ImageU8 img_;
  Pose camera_from_base_;
  Intrinsics k_;
};

// The colour image of a pick with the estimated board's outline (yellow) and the planned cups
// (green: held, red: not).
inline ImageU8 PickPicture(const Observation& obs, const PickDecision& d, const PickRecord& r, const Bounds& model_bounds,
                           const SuctionGripper& gripper) {
  if (obs.color.Empty()) return obs.color;
  Sketch sketch(obs);
  if (d.candidates > 0) sketch.Box(d.base_from_object, model_bounds.min.cast<double>(), model_bounds.max.cast<double>(), Rgb8(255, 220, 0));
  if (d.grasp.feasible) {
    const Rgb8 c = r.success ? Rgb8(40, 220, 60) : Rgb8(230, 40, 40);
    for (const Vec3d& cup : gripper.CupCentres())
      for (int s = 0; s < 48; ++s) {
        const double a0 = 2 * 3.14159265358979 * s / 48, a1 = 2 * 3.14159265358979 * (s + 1) / 48;
        const double rr = gripper.CupRadius();
        sketch.Line(d.grasp.base_from_tool * (cup + Vec3d(rr * std::cos(a0), rr * std::sin(a0), 0)),
                    d.grasp.base_from_tool * (cup + Vec3d(rr * std::cos(a1), rr * std::sin(a1), 0)), c);
      }
  }
  return sketch.image();
}

#if defined(PICKPOSE_TRIAL_OBJECTS)
// The colour image of an object pick: the chosen estimate's bounding box (yellow) and the two
// fingers open at the grasp (green: held, red: not).
inline ImageU8 ObjectPickPicture(const Observation& obs, const ObjectDecision& d, const PickRecord& r, const Bounds& model_bounds,
                                 const JawGripper& gripper) {
  if (obs.color.Empty()) return obs.color;
  Sketch sketch(obs);
  if (d.chosen >= 0) sketch.Box(d.base_from_object, model_bounds.min.cast<double>(), model_bounds.max.cast<double>(), Rgb8(255, 220, 0));
  if (d.reachable) {
    const Rgb8 c = r.success ? Rgb8(40, 220, 60) : Rgb8(230, 40, 40);
    const auto boxes = JawBoxes(gripper, d.grasp.opening);
    for (int i = 0; i < 2; ++i)
      sketch.Box(d.grasp.base_from_tool * boxes[static_cast<std::size_t>(i)].tool_from_box, -0.5 * boxes[static_cast<std::size_t>(i)].size,
                 0.5 * boxes[static_cast<std::size_t>(i)].size, c);
  }
  return sketch.image();
}

// The object recogniser by method name: ppf or cppf through the pipeline's ObjectDetectors
// (databases cached in `cache_dir`, the interpretation across objects applied), best first; or
// truth, the cell's poses of the objects to pick (a diagnostic, never a controller's input).
// The config sections of the object loop (`trial objects` and the demo's object half).
inline void ApplyObjectTrialConfig(const nlohmann::json& config, const std::string& path, ObjectTrialOptions& o) {
  ApplyConfigSection(config, "object_cell", o.cell, path);
  ApplyConfigSection(config, "object_controller", o.controller, path);
  ApplyConfigSection(config, "jaw_gripper", o.controller.gripper, path);
  ApplyConfigSection(config, "jaw_plan", o.controller.plan, path);
  ApplyConfigSection(config, "arm_links", o.controller.links, path);
  ApplyConfigSection(config, "jaw_run", o.run, path);
  ApplyConfigSection(config, "judge_agreement", o.controller.agreement, path);
  ApplyConfigSection(config, "judge_slices", o.controller.slices, path);
  ApplyConfigSection(config, "sim_physics", o.cell.physics, path);
}

inline ObjectRecognizer MakeObjectRecognizer(const std::string& method, ObjectCell& cell, const std::vector<int>& ids,
                                             const std::string& config_path, const std::string& cache_dir) {
  if (method == "truth")
    return [&cell](const RgbdFrame&, const Pose& base_from_camera) {
      std::vector<ObjectCandidate> out;
      for (const ObjectTruth& t : cell.Objects())
        if (t.target) out.push_back({t.obj_id, base_from_camera.inverse() * t.base_from_object, 1.0});
      return out;
    };
#if defined(PICKPOSE_HAS_KEYPOINTS_NET)
  // The PVNet paper's own recogniser: colour only, one network per object (the shipped weights,
  // data/weights/keypoints_obj_%06d.pkw), each checked against the cell's mesh by its sha256.
  if (method == "keypoints") {
    SetTorchThreads(RequestedThreads());
    struct Net {
      int obj_id;
      std::shared_ptr<const KeypointNetwork> net;
      Mesh mesh;
    };
    auto nets = std::make_shared<std::vector<Net>>();
    KeypointDetectorOptions options;  // the defaults of `detect --method keypoints`
    options.voting.threads = RequestedThreads();
    for (int id : ids) {
      auto net = std::make_shared<const KeypointNetwork>(
          LoadKeypointNetworkFor(id, "", cell.models().MeshPath(id), "--method keypoints"));
      nets->push_back({id, net, cell.mesh(id)});
    }
    // The detector finds the largest blob of its object, and a printed photo of the object is one
    // to a colour network: up to 3 instances per object, each found one greyed out (the square
    // its mask spans, a tenth wider) before looking again, so that the judge sees the real one too.
    return [nets, options](const RgbdFrame& frame, const Pose&) {
      std::vector<ObjectCandidate> out;
      if (frame.color.Empty()) return out;
      for (const Net& n : *nets) {
        ImageU8 rgb = frame.color;
        for (int instance = 0; instance < 3; ++instance) {
          const KeypointDetection d = DetectWithKeypoints(*n.net, rgb, frame.intrinsics, n.mesh, options);
          if (!d.found) break;
          out.push_back({n.obj_id, d.camera_from_object, d.score});
          const CropWindow& w = d.crop_window;
          const double side = w.width / w.scale / options.refine_pad * 1.1;
          const double cx = w.x0 + 0.5 * w.width / w.scale, cy = w.y0 + 0.5 * w.height / w.scale;
          for (int v = std::max(0, static_cast<int>(cy - side / 2)); v < std::min(rgb.height, static_cast<int>(cy + side / 2) + 1); ++v)
            for (int u = std::max(0, static_cast<int>(cx - side / 2)); u < std::min(rgb.width, static_cast<int>(cx + side / 2) + 1); ++u)
              for (int c = 0; c < rgb.channels; ++c) rgb.data[(static_cast<std::size_t>(v) * rgb.width + u) * rgb.channels + c] = 128;
        }
      }
      std::stable_sort(out.begin(), out.end(), [](const ObjectCandidate& x, const ObjectCandidate& y) { return x.score > y.score; });
      return out;
    };
  }
#endif
  Require(HasDepthMethod(method) && method != "lpppf", "--method '", method,
          "': trial objects runs ppf, cppf, keypoints (in builds with libtorch) or truth");
  const std::string cache = cache_dir.empty() ? (std::filesystem::temp_directory_path() / "pickpose_trial_cache").string() : cache_dir;
  auto detectors = std::make_shared<ObjectDetectors>(cell.models(), ids, LoadDetectorConfig(config_path, method), cache);
  return [detectors](const RgbdFrame& frame, const Pose&) {
    std::vector<ObjectDetections> found = detectors->Detect(frame, {});
    detectors->Interpret(found, frame);
    std::vector<ObjectCandidate> out;
    for (const ObjectDetections& o : found)
      for (const Detection& d : o.detections) out.push_back({o.obj_id, d.camera_from_object, d.confidence});
    std::stable_sort(out.begin(), out.end(), [](const ObjectCandidate& x, const ObjectCandidate& y) { return x.score > y.score; });
    return out;
  };
}
#endif

}  // namespace pickpose::app
