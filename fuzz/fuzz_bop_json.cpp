// BOP JSON files read as BopDataset::Open reads them, and a camera file given on its own.
//
// The first byte picks which file of a small, otherwise valid dataset the rest replaces:
// 0 models/models_info.json, 1 camera.json, 2 scene_camera.json, 3 scene_gt.json,
// 4 scene_gt_info.json, 5 test_targets_bop19.json. scripts/fuzz's corpus prefixes real files
// with their selector byte.
#include <filesystem>

#include "fuzz_util.h"
#include "pickpose/io/bop.h"

namespace {

const char* const kFiles[] = {"models/models_info.json", "camera.json", "test/000001/scene_camera.json",
                              "test/000001/scene_gt.json", "test/000001/scene_gt_info.json",
                              "test_targets_bop19.json"};
const char* const kValid[] = {
    R"({"1": {"diameter": 100.0, "min_x": -50, "min_y": -40, "min_z": -30, "size_x": 100, "size_y": 80, "size_z": 60}})",
    R"({"cx": 320, "cy": 240, "depth_scale": 1.0, "fx": 570, "fy": 570, "height": 480, "width": 640})",
    R"({"0": {"cam_K": [570, 0, 320, 0, 570, 240, 0, 0, 1], "depth_scale": 1.0}})",
    R"({"0": [{"cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1], "cam_t_m2c": [0, 0, 500], "obj_id": 1}]})",
    R"({"0": [{"bbox_obj": [1, 2, 30, 40], "bbox_visib": [1, 2, 30, 40], "px_count_all": 100, "px_count_valid": 90, "px_count_visib": 80, "visib_fract": 0.8}]})",
    R"([{"im_id": 0, "inst_count": 1, "obj_id": 1, "scene_id": 1}])"};
constexpr int kNumFiles = 6;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pickpose;
  if (size < 1) return 0;
  const int which = data[0] % kNumFiles;
  const std::string dir = fuzz::ScratchDir() + "/dataset";
  std::filesystem::create_directories(dir + "/models");
  std::filesystem::create_directories(dir + "/test/000001");
  for (int f = 0; f < kNumFiles; ++f) {
    if (f == which) {
      fuzz::WriteInput(std::string("dataset/") + kFiles[f], data + 1, size - 1);
    } else {
      fuzz::WriteInput(std::string("dataset/") + kFiles[f], kValid[f]);
    }
  }
  for (bool ground_truth : {true, false}) {
    BopReadOptions options;
    options.ground_truth = ground_truth;
    fuzz::Expect([&] { BopDataset::Open(dir, options); });
  }
  if (which == 1 || which == 2) {
    const std::string path = dir + "/" + kFiles[which];
    fuzz::Expect([&] { ReadBopCamera(path); });
    fuzz::Expect([&] { ReadBopCamera(path, 0); });
  }
  return 0;
}
