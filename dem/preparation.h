// Initial states: glued wall particles, mobile particles inserted without
// overlap on a loose lattice, or read from a LAMMPS text dump.
#pragma once

#include <random>
#include <string>

#include "common/scene.h"
#include "dem/system.h"

namespace shearband::dem
{

  // Fills system.particles with mobile particles (ids 0..N-1) and glued wall
  // particles (ids N..), sets masses and allocates springs. Positions come from
  // `particles/initial file` when set, else from a loose lattice above the
  // bottom.
  void
  populate(System &system, const Scene &scene, std::mt19937_64 &rng);

  // The speed cap while settling: an impact at this speed on the heaviest
  // partner overlaps by 2 % of the smallest radius (the run stops above 5 %).
  double
  settling_speed_limit(const Scene &scene);

  // Number of mobile particles that fill the scene to its fill height at volume
  // fraction 0.6 (used when particles/number = 0).
  long long
  mobile_count_for_fill_height(const Scene &scene);

  // Reads `ITEM: ATOMS` of the last snapshot in a LAMMPS text dump: id x y z
  // radius (any column order), vx vy vz if present. Throws InputError on
  // malformed input.
  struct DumpParticle
  {
    long long id;
    double    x, y, z, radius, vx, vy, vz;
  };
  std::vector<DumpParticle>
  read_lammps_dump(const std::string &path);

} // namespace shearband::dem
