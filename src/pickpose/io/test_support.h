// pickpose/io/test_support.h: fixtures that need io (the LM-O models of ../shared/data, BOP
// datasets written to disk), shared by the tests and benchmarks of io and the modules above it.
// Not part of the library API: include it only from *_test.cpp, bench/ and test scene helpers.
// Needs PICKPOSE_SHARED_DATA (every pickpose_test target has it).
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "pickpose/core/types.h"
#include "pickpose/io/bop.h"
#include "pickpose/io/mesh_io.h"

namespace pickpose::test_support {

// An LM-O model file: ../shared/data/lmo/models/obj_%06d.ply, or BOP's reduced evaluation model
// in lmo/models_eval/ when `eval`. Millimetres on disk.
inline std::string LmoModelPath(int obj_id, bool eval = false) {
  char name[32];
  std::snprintf(name, sizeof name, "/obj_%06d.ply", obj_id);
  return std::string(PICKPOSE_SHARED_DATA) + (eval ? "/lmo/models_eval" : "/lmo/models") + name;
}

// Whether that file is there (tests skip, benchmarks fall back, when it is not).
inline bool HasLmoModel(int obj_id, bool eval = false) { return std::ifstream(LmoModelPath(obj_id, eval)).good(); }

// The LM-O model in metres. Throws Error when the file is absent or malformed.
inline Mesh ReadLmoModel(int obj_id, bool eval = false) { return ReadPly(LmoModelPath(obj_id, eval), 0.001); }

// The index of a BOP dataset at `dir`, written with io's own writers: models/models_info.json of
// `objects`, camera.json of `camera` at `depth_scale`, and the JSON files of `images` in
// test/<scene_id:%06d>/, one folder a scene (folders made as needed). Meshes and images are the
// caller's to add.
inline void WriteBopIndex(const std::string& dir, const std::vector<BopObjectInfo>& objects, const Intrinsics& camera,
                          double depth_scale, const std::vector<BopImage>& images) {
  std::filesystem::create_directories(dir + "/models");
  WriteModelsInfo(dir + "/models/models_info.json", objects);
  WriteCameraJson(dir + "/camera.json", camera, depth_scale);
  std::map<int, std::vector<BopImage>> scenes;
  for (const BopImage& image : images) scenes[image.scene_id].push_back(image);
  for (const auto& [scene_id, scene] : scenes) {
    char name[32];
    std::snprintf(name, sizeof name, "/test/%06d", scene_id);
    WriteSceneJson(dir + name, scene);
  }
}

}  // namespace pickpose::test_support
