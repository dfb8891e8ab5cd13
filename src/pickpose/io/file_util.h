// pickpose/io/file_util.h: small helpers shared by the io readers and writers (internal to io).
//
// Numbers are parsed and printed with std::from_chars / std::to_chars: locale independent and,
// for printing, the shortest text that reads back to the same double (deterministic output).
#pragma once

#include <charconv>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "pickpose/core/file_bytes.h"

namespace pickpose::io_detail {

// Whole files as bytes (core/file_bytes.h).
using ::pickpose::ReadFileBytes;
using ::pickpose::WriteFileBytes;
// Size of a file in bytes, -1 when it does not exist or is not a regular file.
std::int64_t FileSize(const std::string& path);
bool IsDirectory(const std::string& path);
bool IsFile(const std::string& path);
// Folder of a path ("" for a bare file name), and path joining.
std::string DirName(const std::string& path);
std::string JoinPath(const std::string& dir, const std::string& name);
// Lower-case extension without the dot ("ply"), "" when none.
std::string Extension(const std::string& path);

inline bool HostIsLittleEndian() {
  const std::uint16_t one = 1;
  unsigned char first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

// Whitespace-separated tokens of a line.
std::vector<std::string_view> SplitWhitespace(std::string_view line);

// Parses the whole token as a double (accepts a leading '+', "nan", "inf"); false otherwise.
bool ParseDouble(std::string_view token, double* value);
// Parses the whole token as a base-10 integer; false for non-integers or overflow.
bool ParseInt64(std::string_view token, std::int64_t* value);

// Shortest round-trip text of a number (deterministic, locale independent).
std::string FormatDouble(double value);
std::string FormatFloat(float value);

}  // namespace pickpose::io_detail
