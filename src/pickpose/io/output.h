// pickpose/io/output.h: outputs that are never seen half-written.
//
// A long job (a simulated dataset, a training run, a trial report) that fails on the way (a full
// disk, a read-only folder, a kill) must not leave a file or a BOP folder that looks complete. It
// writes to StagingPath(path) and calls CommitStaged at the end, which renames the staging file
// or folder to `path` (rename is atomic within one file system). A failed run leaves at most
// the staging path, named "<path>.partial", which the next run to the same path removes.
#pragma once

#include <string>

namespace pickpose {

// "<path>.partial" (trailing slashes of `path` ignored).
std::string StagingPath(const std::string& path);

// Creates the folders above `path` and checks that a file can be created there (a probe file,
// removed at once), so that a job fails in its first second rather than after an hour of
// work. Throws Error "<path>: cannot write into <folder> (<reason>)". Works as root too: root
// ignores permission bits, but not a parent that is a regular file or a read-only mount.
void RequireWritableOutput(const std::string& path);

// Writes `content` to StagingPath(path), then renames it to `path` (CommitStaged): a full disk
// leaves neither a truncated `path` nor the staging file. Throws Error "<path>: write error
// (disk full?)" or "<path>: cannot open for writing".
void WriteFileStaged(const std::string& path, const std::string& content);

// Removes a staging file or folder left by an earlier failed run (no-op when there is none).
void RemoveStaging(const std::string& path);

// Renames StagingPath(path) to `path`. An existing file is replaced. An existing folder is
// replaced only when it is empty or a BOP dataset (it holds camera.json or models/), and its
// entries the staging folder lacks are kept (moved into the new folder): a run that writes the
// split "test" replaces test/, models/ and camera.json but keeps a train/ written before. Any other
// folder is an Error, never deleted. Throws Error naming the paths on failure.
void CommitStaged(const std::string& path);

}  // namespace pickpose
