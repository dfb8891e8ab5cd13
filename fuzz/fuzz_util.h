// fuzz/fuzz_util.h: what every harness shares.
//
// The readers take paths, so each input goes to a file in a per-process temporary folder (libFuzzer
// with -jobs/-fork runs several processes; a pid in the name keeps them apart). Only
// pickpose::Error is an accepted outcome: anything else escaping a reader (a std::out_of_range, a
// nlohmann exception, ...) reaches libFuzzer as an uncaught exception and is reported as a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "pickpose/core/error.h"

namespace pickpose::fuzz {

// The process's scratch folder, created once and removed at exit.
inline const std::string& ScratchDir() {
  static const std::string dir = [] {
    const char* base = std::getenv("TMPDIR");
    std::filesystem::path p = std::filesystem::path(base && *base ? base : "/tmp") /
                              ("pickpose-fuzz-" + std::to_string(getpid()));
    std::filesystem::create_directories(p);
    static const std::string keep = p.string();
    std::atexit([] { std::error_code ec; std::filesystem::remove_all(keep, ec); });
    return p.string();
  }();
  return dir;
}

// Writes bytes to ScratchDir()/name and returns the path.
inline std::string WriteInput(const std::string& name, const std::uint8_t* data, std::size_t size) {
  const std::string path = ScratchDir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) std::abort();  // a harness that cannot write its input tests nothing
  return path;
}

inline std::string WriteInput(const std::string& name, const std::string& text) {
  return WriteInput(name, reinterpret_cast<const std::uint8_t*>(text.data()), text.size());
}

// Runs a reader; a pickpose::Error is the refusal the readers promise for bad input.
template <class F>
void Expect(F&& read) {
  try {
    read();
  } catch (const pickpose::Error&) {
  }
}

}  // namespace pickpose::fuzz
