#include "pickpose/io/output.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <system_error>

#include "pickpose/core/error.h"

namespace pickpose {

namespace fs = std::filesystem;

namespace {

std::string Trimmed(const std::string& path) {
  std::string p = path;
  while (p.size() > 1 && p.back() == '/') p.pop_back();
  return p;
}

}  // namespace

std::string StagingPath(const std::string& path) { return Trimmed(path) + ".partial"; }

void RequireWritableOutput(const std::string& path) {
  Require(!path.empty(), "an output path is empty");
  const fs::path target = fs::absolute(Trimmed(path));
  const fs::path parent = target.parent_path();
  std::error_code ec;
  fs::create_directories(parent, ec);
  Require(!ec && fs::is_directory(parent), path, ": cannot write into ", parent.string(), " (",
          ec ? ec.message() : "not a folder", ")");
  const fs::path probe = parent / (".pickpose-probe-" + std::to_string(getpid()));
  {
    std::ofstream out(probe);
    out << "probe";
    out.close();
    Require(out.good(), path, ": cannot write into ", parent.string(), " (cannot create a file there)");
  }
  fs::remove(probe, ec);
}

void WriteFileStaged(const std::string& path, const std::string& content) {
  const std::string staging = StagingPath(path);
  {
    std::ofstream out(staging, std::ios::binary | std::ios::trunc);
    Require(out.good(), path, ": cannot open for writing");
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out.good()) {
      std::error_code ec;
      fs::remove(staging, ec);
      Fail(path, ": write error (disk full?)");
    }
  }
  CommitStaged(path);
}

void RemoveStaging(const std::string& path) {
  std::error_code ec;
  fs::remove_all(StagingPath(path), ec);
  Require(!ec, StagingPath(path), ": cannot remove the staging left by an earlier run (", ec.message(), ")");
}

void CommitStaged(const std::string& path) {
  const std::string target = Trimmed(path), staging = StagingPath(path);
  std::error_code ec;
  Require(fs::exists(staging, ec), staging, ": nothing staged to commit");
  if (fs::is_directory(target, ec)) {
    const bool replaceable = fs::is_empty(target, ec) || fs::exists(fs::path(target) / "camera.json") ||
                             fs::is_directory(fs::path(target) / "models");
    Require(replaceable, target, ": exists and is not a dataset folder: refusing to replace it (the new output is in ",
            staging, ")");
    for (const auto& entry : fs::directory_iterator(target)) {
      const fs::path kept = fs::path(staging) / entry.path().filename();
      if (fs::exists(kept)) continue;  // replaced by the new output
      fs::rename(entry.path(), kept, ec);
      Require(!ec, target, ": cannot keep ", entry.path().string(), " (", ec.message(), ")");
    }
    const std::string old = target + ".old" + std::to_string(getpid());
    fs::rename(target, old, ec);
    Require(!ec, target, ": cannot move the previous output aside (", ec.message(), ")");
    fs::rename(staging, target, ec);
    if (ec) {
      std::error_code ignored;
      fs::rename(old, target, ignored);
      Fail(target, ": cannot rename ", staging, " to it (", ec.message(), ")");
    }
    fs::remove_all(old, ec);  // the previous dataset; a failure here leaves only a stray folder
    return;
  }
  fs::rename(staging, target, ec);  // replaces an existing file atomically
  Require(!ec, target, ": cannot rename ", staging, " to it (", ec.message(), ")");
}

}  // namespace pickpose
