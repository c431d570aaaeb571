#include "continuum/gmsh_check.h"

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "common/errors.h"

namespace shearband::continuum
{

  namespace
  {

    // The numbers on one line; false if a token is not a non-negative integer.
    bool
    counts(const std::string &line, std::vector<std::uint64_t> &out)
    {
      out.clear();
      std::istringstream in(line);
      std::string        token;
      while (in >> token)
        {
          if (token.empty() ||
              token.find_first_not_of("0123456789") != std::string::npos ||
              token.size() > 19)
            return false;
          out.push_back(std::stoull(token));
        }
      return !out.empty();
    }

    std::string
    trimmed(const std::string &line)
    {
      const auto b = line.find_first_not_of(" \t\r"),
                 e = line.find_last_not_of(" \t\r");
      return b == std::string::npos ? std::string() : line.substr(b, e - b + 1);
    }

  } // namespace

  void
  check_gmsh_file(const std::string &path, const std::string &entry)
  {
    std::error_code      ec;
    const std::uintmax_t size = std::filesystem::file_size(path, ec);
    if (ec)
      throw InputError(path, entry, "cannot open the mesh file");
    std::ifstream in(path, std::ios::binary);
    if (!in)
      throw InputError(path, entry, "cannot open the mesh file");
    auto refuse = [&](const std::string &why) {
      throw InputError(path, entry, "not a readable Gmsh .msh mesh: " + why);
    };
    std::string line;
    if (!std::getline(in, line) || trimmed(line) != "$MeshFormat")
      refuse("it does not start with $MeshFormat");
    if (!std::getline(in, line))
      refuse("it ends inside $MeshFormat");
    std::istringstream format(line);
    std::string        version;
    int                file_type = -1;
    format >> version >> file_type;
    const int major = version.empty() ? 0 : version[0] - '0';
    if (major != 2 && major != 4)
      refuse("version '" + version + "' (ASCII 2.x and 4.x are read)");
    if (file_type != 0)
      refuse(
        "a binary .msh (save it as ASCII: Gmsh -format msh2 or msh4 without -bin)");
    // Every node and every element takes at least 8 bytes of the file ("1 0 0
    // 0\n").
    const std::uint64_t most  = size / 8;
    bool                nodes = false, elements = false;
    while (std::getline(in, line))
      {
        const std::string section = trimmed(line);
        if (section != "$Nodes" && section != "$Elements")
          continue;
        const std::string end =
          section == "$Nodes" ? "$EndNodes" : "$EndElements";
        std::vector<std::uint64_t> header;
        if (!std::getline(in, line) || !counts(line, header))
          refuse(section + " has no count line");
        // 2.x: "count"; 4.x: "blocks count min_tag max_tag".
        if (header.size() != (major == 2 ? 1u : 4u))
          refuse(section + " has a count line of " +
                 std::to_string(header.size()) + " numbers");
        const std::uint64_t n = major == 2 ? header[0] : header[1];
        if (n == 0 || n > most)
          refuse(section + " claims " + std::to_string(n) +
                 " entries, more than a file of " + std::to_string(size) +
                 " bytes can hold");
        if (major == 4 && header[0] > n)
          refuse(section + " has more blocks than entries");
        std::uint64_t lines  = 0;
        bool          closed = false;
        while (std::getline(in, line))
          {
            if (trimmed(line) == end)
              {
                closed = true;
                break;
              }
            ++lines;
          }
        if (!closed)
          refuse(section + " is not closed by " + end +
                 " (the file is truncated)");
        if (lines < n)
          refuse(section + " claims " + std::to_string(n) +
                 " entries but has " + std::to_string(lines) + " lines");
        (section == "$Nodes" ? nodes : elements) = true;
      }
    if (!nodes)
      refuse("no $Nodes section");
    if (!elements)
      refuse("no $Elements section");
  }

} // namespace shearband::continuum
