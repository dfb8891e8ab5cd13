// pickpose/core/file_bytes.h: whole files read and written as bytes, for every module's formats
// (io's readers, the PPF and LPPPF databases).
#pragma once

#include <string>

namespace pickpose {

// The whole file. Throws Error "<path>: cannot open <what> (...)" when it does not exist, is not
// a regular file or cannot be read, and names a short read.
std::string ReadFileBytes(const std::string& path, const std::string& what = "");
// Writes (truncates) the file; throws Error naming the path on failure.
void WriteFileBytes(const std::string& path, const std::string& bytes);
// Replaces the file as a whole: writes a temporary file beside it (named with the process id)
// and renames it over `path`, so another process reading `path` (a second `detect` sharing a
// cache) sees the old file or the new one, never a prefix. The temporary file is removed when
// anything fails; throws Error naming the path.
void ReplaceFileBytes(const std::string& path, const std::string& bytes);

}  // namespace pickpose
