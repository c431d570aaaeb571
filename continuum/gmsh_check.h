// A structural check of a Gmsh .msh file before deal.II's GridIn reads it.
// GridIn trusts the counts written in the file and allocates by them, so a
// truncated or corrupted file (a count of 10^12, a section cut off) can take
// all the memory before it fails. This check reads the file once, line by line,
// and refuses it unless it is an ASCII Gmsh 2.x or 4.x mesh whose $Nodes and
// $Elements counts fit in the file's size and whose sections are closed. No
// deal.II here: it is plain C++.
#pragma once

#include <string>

namespace shearband::continuum
{

  // Throws InputError(PATH, ENTRY, why) for a file that fails the check.
  void
  check_gmsh_file(const std::string &path, const std::string &entry);

} // namespace shearband::continuum
