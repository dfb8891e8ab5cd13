// fuzz_make_seeds OUT_DIR: small valid inputs for every harness, written by the library's own
// writers, so the seeds always match the current file formats (e.g. the PPF database version).
// scripts/fuzz adds real files from ../shared/data beside them.
#include <filesystem>
#include <fstream>
#include <iostream>

#include "pickpose/io/bop.h"
#include "pickpose/io/image_io.h"
#include "pickpose/io/mesh_io.h"
#include "pickpose/ppf/model.h"
#include "request_fields.h"
#ifdef PICKPOSE_FUZZ_HAS_LEARN
#include "pickpose/learn/autoencoder.h"
#endif

namespace fs = std::filesystem;
using namespace pickpose;

namespace {

Mesh Box() {
  Mesh m;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1 ? 0.05f : -0.05f, i & 2 ? 0.03f : -0.03f, i & 4 ? 0.02f : -0.02f);
  m.faces = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
             {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (const auto& v : m.vertices) {
    m.normals.push_back(v.normalized());
    m.colors.emplace_back(static_cast<std::uint8_t>(100 + 1000 * v.x()), 80, 200);
    m.uvs.emplace_back(v.x() + 0.5f, v.y() + 0.5f);
  }
  return m;
}

void Text(const fs::path& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

// The BOP harness reads a selector byte first (fuzz_bop_json.cpp).
void Selected(const fs::path& path, char selector, const std::string& text) {
  Text(path, std::string(1, selector) + text);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_make_seeds OUT_DIR\n";
    return 2;
  }
  const fs::path out = argv[1];
  for (const char* f : {"fuzz_ply", "fuzz_pcd", "fuzz_obj", "fuzz_image", "fuzz_bop_json", "fuzz_results_csv",
                        "fuzz_config", "fuzz_ppf_model", "fuzz_autoencoder_weights", "fuzz_detect_request"})
    fs::create_directories(out / f);
  const Mesh box = Box();
  WritePly((out / "fuzz_ply" / "box_ascii.ply").string(), box, false, 1000);
  WritePly((out / "fuzz_ply" / "box_binary.ply").string(), box, true, 1000);
  PointCloud cloud = VerticesAsCloud(box);
  WritePcd((out / "fuzz_pcd" / "box_ascii.pcd").string(), cloud, PcdFormat::kAscii);
  WritePcd((out / "fuzz_pcd" / "box_binary.pcd").string(), cloud, PcdFormat::kBinary);
  WritePcd((out / "fuzz_pcd" / "box_compressed.pcd").string(), cloud, PcdFormat::kBinaryCompressed);
  cloud.width = 4;
  cloud.height = 2;
  WritePcd((out / "fuzz_pcd" / "organised.pcd").string(), cloud, PcdFormat::kBinaryCompressed);
  Text(out / "fuzz_obj" / "box.obj",
       "# box\nv -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nv 0 0 1\nvn 0 0 -1\nvn 0 0 1\nvt 0 0\nvt 1 0\nvt 1 1\n"
       "f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/2/1\nf 1/1/2 2/2/2 5/3/2\nf 2//2 3//2 5//2\nf 3 4 5\nf 4 1 5 2\n");
  ImageU8 rgb(6, 4, 3), grey(5, 3, 1), rgba(3, 3, 4);
  for (std::size_t i = 0; i < rgb.data.size(); ++i) rgb.data[i] = static_cast<std::uint8_t>(i * 7);
  for (std::size_t i = 0; i < grey.data.size(); ++i) grey.data[i] = static_cast<std::uint8_t>(i * 13);
  for (std::size_t i = 0; i < rgba.data.size(); ++i) rgba.data[i] = static_cast<std::uint8_t>(i * 5);
  ImageU16 depth(6, 4, 1);
  for (std::size_t i = 0; i < depth.data.size(); ++i) depth.data[i] = static_cast<std::uint16_t>(i % 5 ? 500 + 37 * i : 0);
  WritePng((out / "fuzz_image" / "rgb.png").string(), rgb);
  WritePng((out / "fuzz_image" / "grey.png").string(), grey);
  WritePng((out / "fuzz_image" / "rgba.png").string(), rgba);
  WritePng((out / "fuzz_image" / "depth16.png").string(), depth);
  WriteJpeg((out / "fuzz_image" / "rgb.jpg").string(), rgb, 90);
  WriteJpeg((out / "fuzz_image" / "grey.jpg").string(), grey, 50);
  const fs::path bop = out / "fuzz_bop_json";
  Selected(bop / "models_info.json", 0, R"({"1": {"diameter": 100.0, "min_x": -50, "min_y": -40, "min_z": -30, "size_x": 100, "size_y": 80, "size_z": 60, "symmetries_discrete": [[-1, 0, 0, 0, 0, -1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]], "symmetries_continuous": [{"axis": [0, 0, 1], "offset": [0, 0, 0]}]}})");
  Selected(bop / "camera.json", 1, R"({"cx": 320, "cy": 240, "depth_scale": 0.1, "fx": 570, "fy": 570, "height": 480, "width": 640})");
  Selected(bop / "scene_camera.json", 2, R"({"0": {"cam_K": [570, 0, 320, 0, 570, 240, 0, 0, 1], "depth_scale": 1.0, "cam_R_w2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_w2c": [0, 0, 0]}, "3": {"cam_K": [570, 0, 320, 0, 570, 240, 0, 0, 1], "depth_scale": 1.0}})");
  Selected(bop / "scene_gt.json", 3, R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 500], "obj_id": 1}, {"cam_R_m2c": [0, -1, 0, 1, 0, 0, 0, 0, 1], "cam_t_m2c": [10, 0, 600], "obj_id": 1}]})");
  Selected(bop / "scene_gt_info.json", 4, R"({"0": [{"bbox_obj": [1, 2, 30, 40], "bbox_visib": [1, 2, 30, 40], "px_count_all": 100, "px_count_valid": 90, "px_count_visib": 80, "visib_fract": 0.8}]})");
  Selected(bop / "test_targets_bop19.json", 5, R"([{"im_id": 0, "inst_count": 1, "obj_id": 1, "scene_id": 1}])");
  std::vector<PoseEstimate> estimates(3);
  for (int i = 0; i < 3; ++i) {
    estimates[i].scene_id = 1;
    estimates[i].im_id = i;
    estimates[i].obj_id = 5 + i;
    estimates[i].score = 0.25 * i;
    estimates[i].camera_from_object.translation() = Vec3d(0.01 * i, -0.02, 0.7);
    estimates[i].time = i == 2 ? -1 : 0.125;
  }
  WriteResultsCsv((out / "fuzz_results_csv" / "results.csv").string(), estimates);
  Text(out / "fuzz_config" / "detect.json",
       std::string(1, '\0') + R"({"ppf": {"scene_step": 0.03, "refine": true}, "icp": {"max_iterations_per_stage": 20, "distance_schedule": [0.01, 0.005], "kernel": "tukey"}, "ppf_model": {"method": "cppf", "tau_d": 0.04}, "plane_ransac": {"max_iterations": 100}})");
  Text(out / "fuzz_config" / "detect.yaml",
       std::string(1, '\1') + "ppf:\n  refine: false\nicp:\n  max_iterations_per_stage: 12\n  distance_schedule: [0.02, 0.004]\neuclidean_cluster:\n  min_points: 50\nnormals: {}\n");
  PpfModelOptions o;
  o.tau_d = 0.45;  // few points: small seeds run faster
  PpfModel::FromMesh(box, o).Save((out / "fuzz_ppf_model" / "box_ppf.ppf").string());
  o.method = "cppf";
  PpfModel::FromMesh(box, o).Save((out / "fuzz_ppf_model" / "box_cppf.ppf").string());
  // A detection request: 8x6 depth and colour, camera, every optional field (request_fields.h).
  {
    ImageU16 raw(8, 6, 1);
    ImageU8 colour(8, 6, 3, 90);
    for (std::size_t i = 0; i < raw.data.size(); ++i) raw.data[i] = static_cast<std::uint16_t>(i % 7 ? 600 + i : 0);
    const fs::path d = out / "fuzz_detect_request";
    WritePng((d / "depth.tmp").string(), raw);
    WritePng((d / "color.tmp").string(), colour);
    WriteJpeg((d / "color_jpg.tmp").string(), colour, 80);
    const auto bytes = [](const fs::path& p) {
      std::ifstream in(p, std::ios::binary);
      return std::string(std::istreambuf_iterator<char>(in), {});
    };
    const std::string depth = bytes(d / "depth.tmp"), png = bytes(d / "color.tmp"), jpg = bytes(d / "color_jpg.tmp");
    for (const char* t : {"depth.tmp", "color.tmp", "color_jpg.tmp"}) fs::remove(d / t);
    const std::string camera = R"({"fx": 7.5, "fy": 7.5, "cx": 3.5, "cy": 2.5, "depth_scale": 1.0})";
    using fuzz::EncodeField;
    Text(d / "minimal.bin", EncodeField(0, depth) + EncodeField(2, camera));
    Text(d / "full.bin", EncodeField(0, depth) + EncodeField(1, png) + EncodeField(2, camera) + EncodeField(3, "1,5,8") +
                             EncodeField(4, "ppf") + EncodeField(5, "1,1,6,4") +
                             EncodeField(6, R"({"R": [1, 0, 0, 0, 1, 0, 0, 0, 1], "t": [0.1, 0.2, 0.3]})") +
                             EncodeField(7, "1") + EncodeField(8, "suction") + EncodeField(9, "3"));
    Text(d / "jpeg.bin", EncodeField(0, depth) + EncodeField(1, jpg) + EncodeField(2, camera) + EncodeField(4, "cppf"));
    Text(d / "keypoints.bin", EncodeField(1, jpg) + EncodeField(2, camera) + EncodeField(4, "keypoints"));
  }
#ifdef PICKPOSE_FUZZ_HAS_LEARN
  AutoencoderOptions small;
  small.width = 4;
  small.code_dim = 4;
  PatchAutoencoder(small, 1).Save((out / "fuzz_autoencoder_weights" / "small.pae").string());
#endif
  return 0;
}
