// pickpose/core/error.h: the one exception type of the library.
//
// Every function that can fail on user input (files, images, options) throws pickpose::Error
// with a message that names the input and the problem, e.g.
//   "scene.pcd: header claims 4000000000 points (48000000000 bytes) but the file has 1200 bytes".
// The library never prints; the apps catch Error, print what() and exit non-zero.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>

namespace pickpose {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

namespace detail {
inline void Append(std::ostringstream&) {}
template <typename T, typename... Rest>
void Append(std::ostringstream& out, const T& first, const Rest&... rest) {
  out << first;
  Append(out, rest...);
}
}  // namespace detail

// Builds a message from its parts: Fail("file.ply: ", n, " vertices expected").
template <typename... Parts>
[[noreturn]] void Fail(const Parts&... parts) {
  std::ostringstream out;
  detail::Append(out, parts...);
  throw Error(out.str());
}

// Throws Error(message parts) when the condition is false.
template <typename... Parts>
void Require(bool condition, const Parts&... parts) {
  if (!condition) Fail(parts...);
}

}  // namespace pickpose
