// shearband export-lammps SCENE.prm DIR: an input deck of an MPI engine for the
// same scene, whose dumps `shearband average` reads back (interop/README.md).
//  - box: a LAMMPS deck (in.shearband + particles.data), gran/hooke(/history),
//    periodic x and y, fix wall/gran at z = 0, dumps particles.dump (dump
//    custom: id x y z radius vx vy vz) and contacts.dump (compute
//    property/local patom1 patom2
//    + compute pair/local fx fy fz, dump local).
//  - split_bottom / couette: a LIGGGHTS deck with STL mesh walls, the full ring
//    (tested with LIGGGHTS 3.8.0 in tests/test_interop.cc).
#pragma once

#include <string>
#include <vector>

#include "common/scene.h"

namespace shearband::interop
{

  struct ExportResult
  {
    std::string              engine;      // "LAMMPS" or "LIGGGHTS"
    std::vector<std::string> files;       // written, relative to DIR
    std::string              run_command; // how to run it
    long long                particles  = 0;
    double                   time_step  = 0;
    long long                dump_every = 0, steps = 0;
  };

  // Writes the deck into `dir` (created). Throws InputError for what cannot be
  // exported.
  ExportResult
  export_lammps(const Scene &scene, const std::string &dir);

  // LAMMPS' gran/hooke damping is per unit effective mass [1/s]; shearband's
  // gamma_n is in kg/s. For two spheres of the mean radius m_eff = m/2; for a
  // sphere on a wall m_eff = m.
  double
  lammps_pair_damping(const Scene &scene);
  double
  lammps_wall_damping(const Scene &scene);

} // namespace shearband::interop
