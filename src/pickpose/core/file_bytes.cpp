// pickpose/core/file_bytes.cpp: see file_bytes.h.
#include "pickpose/core/file_bytes.h"

#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <memory>

#include "pickpose/core/error.h"

namespace pickpose {
namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { if (f) std::fclose(f); }
};

}  // namespace

std::string ReadFileBytes(const std::string& path, const std::string& what) {
  const std::string name = what.empty() ? std::string() : " " + what;
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode))
    Fail(path, ": cannot open", name, " (no such file or not a regular file)");
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "rb"));
  if (!f) Fail(path, ": cannot open", name, " for reading (", std::strerror(errno), ")");
  std::string bytes(static_cast<std::size_t>(st.st_size), '\0');
  const std::size_t got = bytes.empty() ? 0 : std::fread(bytes.data(), 1, bytes.size(), f.get());
  if (got != bytes.size()) Fail(path, ": read ", got, " of ", bytes.size(), " bytes");
  return bytes;
}

void WriteFileBytes(const std::string& path, const std::string& bytes) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "wb"));
  if (!f) Fail(path, ": cannot open for writing (", std::strerror(errno), ")");
  const std::size_t put = bytes.empty() ? 0 : std::fwrite(bytes.data(), 1, bytes.size(), f.get());
  if (put != bytes.size() || std::fflush(f.get()) != 0) Fail(path, ": write failed (", std::strerror(errno), ")");
  std::FILE* raw = f.release();
  if (std::fclose(raw) != 0) Fail(path, ": write failed on close (", std::strerror(errno), ")");
}

void ReplaceFileBytes(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  std::error_code ec;
  try {
    WriteFileBytes(tmp, bytes);
  } catch (const Error& e) {
    std::filesystem::remove(tmp, ec);
    Fail(path, ": write error (", e.what(), ")");
  }
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    Fail(path, ": cannot replace the file (", ec.message(), ")");
  }
}

}  // namespace pickpose
