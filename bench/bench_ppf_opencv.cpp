// bench_ppf_opencv: OpenCV contrib's cv::ppf_match_3d::PPF3DDetector (its sample's parameters
// 0.025, 0.05; ICP(100, 0.005, 2.5, 8)) against pickpose's PpfDetector on the same rendered
// cluttered LM-O scenes (30-70 % occlusion). Prints training time, matching time per frame and
// ADD(-S) < 0.1 d recall of the best pose before and after ICP. Short on purpose: a few scenes.
//   bench_ppf_opencv [scenes_per_object=5] [object ids...]
// With PICKPOSE_OPENCV_BOP=DIR the scenes are instead the first images of a BOP dataset that
// show the object (e.g. the simulator's table scenes: whole VGA frames with a table, all 8 LM-O
// objects and distractors), with its ground truth.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <opencv2/core.hpp>
#include <opencv2/surface_matching.hpp>
#include <opencv2/surface_matching/ppf_helpers.hpp>

#include "pickpose/io/bop.h"
#include "pickpose/ppf/detector_test_util.h"

using namespace pickpose;
using namespace pickpose::ppf_test;
using Clock = std::chrono::steady_clock;

namespace {

double Since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

cv::Mat ModelMat(const Mesh& mesh) {
  cv::Mat m(static_cast<int>(mesh.vertices.size()), 6, CV_32F);
  for (int i = 0; i < m.rows; ++i) {
    for (int c = 0; c < 3; ++c) m.at<float>(i, c) = mesh.vertices[i][c];
    for (int c = 0; c < 3; ++c) m.at<float>(i, 3 + c) = mesh.normals[i][c];
  }
  return m;
}

cv::Mat SceneMat(const RgbdFrame& frame) {
  std::vector<cv::Vec3f> pts;
  for (int v = 0; v < frame.depth.height; ++v)
    for (int u = 0; u < frame.depth.width; ++u) {
      const float z = frame.depth.At(u, v);
      if (z > 0) {
        const Vec3d p = frame.intrinsics.Backproject(u, v, z);
        pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()), static_cast<float>(p.z()));
      }
    }
  cv::Mat xyz(static_cast<int>(pts.size()), 3, CV_32F, pts.data());
  cv::Mat out;
  cv::ppf_match_3d::computeNormalsPC3d(xyz.clone(), out, 6, true, cv::Vec3f(0, 0, 0));  // normals towards the camera
  return out;
}

Pose FromCv(const cv::Matx44d& m) {
  Mat3d r;
  Vec3d t;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) r(i, j) = m(i, j);
    t[i] = m(i, 3);
  }
  return MakePose(Orthonormalize(r), t);
}

}  // namespace

int main(int argc, char** argv) {
  if (!LmoAvailable()) { std::printf("LM-O models not found in %s\n", PICKPOSE_SHARED_DATA); return 0; }
  const int scenes = argc > 1 ? std::atoi(argv[1]) : 5;
  std::vector<int> ids;
  for (int i = 2; i < argc; ++i) ids.push_back(std::atoi(argv[i]));
  if (ids.empty()) ids = {1, 9};
  std::printf("method      obj  train_s  match_s/frame  recall_before_icp  recall_after_icp  scenes\n");
  for (int id : ids) {
    const Mesh& mesh = LoadLmo(id);
    const std::vector<Pose> sym = LmoSymmetries(id);
    auto error = [&](const Pose& p, const Pose& truth) {
      return sym.empty() ? Add(mesh.vertices, p, truth) : AddS(mesh.vertices, p, truth);
    };
    // Ours.
    auto t0 = Clock::now();
    auto model = std::make_shared<PpfModel>(PpfModel::FromMesh(mesh));
    const double our_train = Since(t0);
    const double d = model->diameter();
    PpfOptions no_icp;
    no_icp.refine = false;
    no_icp.min_score = -1;
    PpfOptions with_icp = no_icp;
    with_icp.refine = true;
    PpfDetector ours_raw(model, no_icp, sym), ours_icp(model, with_icp, sym);
    // OpenCV.
    t0 = Clock::now();
    cv::ppf_match_3d::PPF3DDetector cvdet(0.025, 0.05);
    // OpenCV trains on the vertex list with normals; PICKPOSE_OPENCV_OUR_SAMPLES=1 gives it
    // pickpose's sampled model points instead (its training on the full LM-O meshes takes minutes).
    Mesh cv_mesh = mesh;
    if (std::getenv("PICKPOSE_OPENCV_OUR_SAMPLES")) {
      cv_mesh = Mesh{};
      cv_mesh.vertices = model->cloud().points;
      cv_mesh.normals = model->cloud().normals;
    }
    std::printf("  obj %d: opencv trains on %zu vertices\n", id, cv_mesh.vertices.size());
    std::fflush(stdout);
    cvdet.trainModel(ModelMat(cv_mesh));
    const double cv_train = Since(t0);
    std::printf("  obj %d: training pickpose %.3f s, opencv %.3f s\n", id, our_train, cv_train);
    std::fflush(stdout);
    cv::ppf_match_3d::ICP icp(100, 0.005f, 2.5f, 8);

    Rng rng(7000 + id);
    // The scenes: rendered occlusion scenes, or the BOP dataset's images that show the object.
    std::vector<OccludedScene> frames;
    if (const char* bop = std::getenv("PICKPOSE_OPENCV_BOP")) {
      const BopDataset dataset = BopDataset::Open(bop);
      for (const BopImage& image : dataset.images()) {
        if (static_cast<int>(frames.size()) >= scenes) break;
        for (std::size_t g = 0; g < image.gt.size(); ++g)
          if (image.gt[g].obj_id == id) {
            OccludedScene sc;
            sc.rendered.frame = dataset.LoadFrame(image);
            sc.truth = image.gt[g].camera_from_object;
            sc.occlusion = g < image.gt_info.size() ? 1.0 - image.gt_info[g].visib_fract : -1.0;
            frames.push_back(sc);
            break;
          }
      }
    } else {
      for (int s = 0; s < scenes; ++s) frames.push_back(MakeOccludedScene(mesh, d, rng, 0.3, 0.7, id));
    }
    int ours_before = 0, ours_after = 0, cv_before = 0, cv_after = 0;
    double ours_time = 0, cv_time = 0;
    for (int s = 0; s < static_cast<int>(frames.size()); ++s) {
      const OccludedScene& sc = frames[s];
      t0 = Clock::now();
      auto a = ours_raw.Detect(sc.rendered.frame);
      const double t_raw = Since(t0);
      t0 = Clock::now();
      auto b = ours_icp.Detect(sc.rendered.frame);
      const double t_icp = Since(t0);
      ours_time += t_icp;
      if (!a.empty() && error(a[0].camera_from_object, sc.truth) < 0.1 * d) ++ours_before;
      if (!b.empty() && error(b[0].camera_from_object, sc.truth) < 0.1 * d) ++ours_after;

      t0 = Clock::now();
      const cv::Mat scene = SceneMat(sc.rendered.frame);
      std::vector<cv::ppf_match_3d::Pose3DPtr> results;
      const double normals = Since(t0);
      cvdet.match(scene, results, 1.0 / 40.0, 0.05);
      const double match = Since(t0);
      std::printf("  obj %d scene %d: opencv normals %.3f s, match %.3f s (%d scene points)\n", id, s, normals,
                  match - normals, scene.rows);
      std::fflush(stdout);
      if (!results.empty()) {
        if (error(FromCv(results[0]->pose), sc.truth) < 0.1 * d) ++cv_before;
        std::vector<cv::ppf_match_3d::Pose3DPtr> top(results.begin(), results.begin() + std::min<std::size_t>(results.size(), 1));
        icp.registerModelToScene(ModelMat(cv_mesh), scene, top);
        if (error(FromCv(top[0]->pose), sc.truth) < 0.1 * d) ++cv_after;
      }
      const double cv_total = Since(t0);
      cv_time += cv_total;
      std::printf("  obj %d scene %d occlusion %.2f  ours %.3f s (no ICP %.3f s)  opencv match %.3f s (+icp %.3f s)\n",
                  id, s, sc.occlusion, t_icp, t_raw, match, cv_total - match);
      std::fflush(stdout);
    }
    const int n = std::max<int>(1, static_cast<int>(frames.size()));
    std::printf("pickpose    %3d  %7.3f  %13.3f  %17.2f  %16.2f  %6d\n", id, our_train, ours_time / n,
                static_cast<double>(ours_before) / n, static_cast<double>(ours_after) / n, n);
    std::printf("opencv      %3d  %7.3f  %13.3f  %17.2f  %16.2f  %6d\n", id, cv_train, cv_time / n,
                static_cast<double>(cv_before) / n, static_cast<double>(cv_after) / n, n);
    std::fflush(stdout);
  }
  return 0;
}
