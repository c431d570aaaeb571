// Files that appear whole or not at all: each is written to PATH.tmp and
// renamed onto PATH, so a crash leaves the old file or the new one, never half
// of one.
#pragma once

#include <string>

namespace shearband
{

  // Where a file is written before it is committed: PATH.tmp.
  std::string
  temporary_path(const std::string &path);

  // Renames temporary_path(path), written by the caller (a stream, the HDF5
  // library), onto path. Throws RunError naming both when it cannot (the
  // temporary is removed).
  void
  commit_temporary(const std::string &path);

  // Writes content (text or binary) to temporary_path(path) and commits it.
  void
  write_file_atomic(const std::string &path, const std::string &content);

} // namespace shearband
