// Helpers for the io tests: a temporary folder removed at the end of the test.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <string>

namespace pickpose::testing {

class TempDir {
 public:
  TempDir() {
    char tmpl[] = "/tmp/pickpose_io_test_XXXXXX";
    const char* d = mkdtemp(tmpl);
    EXPECT_NE(d, nullptr);
    path_ = d ? d : "/tmp";
  }
  ~TempDir() {
    if (path_.rfind("/tmp/pickpose_io_test_", 0) == 0) {
      const std::string cmd = "rm -rf '" + path_ + "'";
      (void)std::system(cmd.c_str());
    }
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  std::string File(const std::string& name) const { return path_ + "/" + name; }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

inline void WriteText(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline bool Exists(const std::string& path) { return std::ifstream(path).good(); }

// The message of the pickpose::Error that f() throws, or "no error" (tests assert on what a user reads).
template <class F>
std::string ErrorMessage(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "no error";
}

// Runs `statement`, expects pickpose::Error whose message contains `needle`.
#define EXPECT_ERROR_WITH(statement, needle)                                              \
  do {                                                                                    \
    try {                                                                                 \
      statement;                                                                          \
      ADD_FAILURE() << "expected pickpose::Error containing '" << (needle) << "'";        \
    } catch (const ::pickpose::Error& e) {                                                \
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();       \
    }                                                                                     \
  } while (0)

}  // namespace pickpose::testing
