// One frame of a granular flow: the particles and the contacts at one time, as
// the DEM's snapshots store it, the DEM's online averaging takes it and the
// LAMMPS import reads it. The averaging stage's input (averaging/averaging.h).
#pragma once

#include <cstdint>
#include <vector>

namespace shearband
{

  struct Frame
  {
    double                    time = 0;
    std::vector<std::int64_t> id;
    std::vector<std::uint8_t> motion; // 0 mobile, else glued
    std::vector<double>       radius, position, velocity; // n, 3n, 3n
    // 2 per contact: the particle ids, or for a wall contact the particle and
    // -1 bottom, -2 inner cylinder, -3 outer cylinder
    std::vector<std::int64_t> pair;
    std::vector<double>       force, branch; // 3 per contact
  };

} // namespace shearband
