// pickpose/sim/test_util.h: helpers shared by the simulator's tests (generator_test,
// clutter_test). Not part of the library API: include it only from *_test.cpp.
// Needs PICKPOSE_BINARY_DIR (every pickpose_test target has it).
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

#include "pickpose/core/error.h"
#include "pickpose/render/renderer.h"

namespace pickpose::sim_test {

// A fresh folder temp/<prefix>_<name>_<pid> (emptied if it exists).
inline std::string TempDir(const std::string& prefix, const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path p = fs::temp_directory_path() / (prefix + "_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

// Whether a renderer can be created here; the reason in `why` when not.
inline bool RendererAvailable(std::string* why) {
  try {
    CreateRenderer();
    return true;
  } catch (const Error& e) {
    *why = e.what();
    return false;
  }
}

// Every regular file under `dir`: relative path -> bytes (for byte-identity checks).
inline std::map<std::string, std::string> ReadTree(const std::string& dir) {
  namespace fs = std::filesystem;
  std::map<std::string, std::string> files;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (!e.is_regular_file()) continue;
    std::ifstream in(e.path(), std::ios::binary);
    files[fs::relative(e.path(), dir).string()] =
        std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  return files;
}

// Runs the pickpose binary with `args`, output discarded; returns std::system's status.
inline int RunCli(const std::string& args) {
  const std::string binary = PICKPOSE_BINARY_DIR "/bin/pickpose";
  return std::system(("\"" + binary + "\" " + args + " >/dev/null 2>&1").c_str());
}

}  // namespace pickpose::sim_test
