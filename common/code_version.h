// Which code made an output. Every file shearband writes states it, and
// `shearband run` redoes a stage whose code changed (see app/pipeline.cc for
// the policy).
#pragma once

#include <string>

namespace shearband
{

  // `git describe --always --dirty` of the source tree at build time ("no git"
  // without one).
  std::string
  code_git();

  // A digest (FNV-1a, 64 bit, hex) of the running executable: it changes with
  // every build that changes the code, committed or not. Computed once per
  // process.
  std::string
  code_digest();

  // "shearband 0.1.0, git <describe>, binary <digest>": the line outputs carry.
  std::string
  code_identity();

} // namespace shearband
