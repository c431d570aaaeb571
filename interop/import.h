// Import of other DEM engines' output into shearband's averaging (issue #7):
// LAMMPS/LIGGGHTS text dumps and MercuryDPM .data/.fstat files become
// Frame objects and go through the same averaging::add_frame as the embedded
// engine's snapshots, so fields.h5 has the same layout and the same averaging
// grid. Formats and limits: interop/README.md.
#pragma once

#include <string>
#include <vector>

#include "averaging/averaging.h"
#include "common/fields_file.h"
#include "common/scene.h"

namespace shearband::interop
{

  enum class InputKind
  {
    run_directory,
    lammps_particles,
    lammps_contacts,
    mercury_data,
    mercury_fstat
  };

  // By content for LAMMPS dumps (ITEM: ATOMS / ITEM: ENTRIES), by extension for
  // MercuryDPM (.data, .fstat). Throws InputError for anything else.
  InputKind
  classify_input(const std::string &path);

  // Frames of LAMMPS `dump custom` particle files and (optionally) `dump local`
  // contact files, matched by TIMESTEP; snapshots before averaging/start time
  // are skipped. Contact columns: see interop/README.md.
  std::vector<Frame>
  lammps_frames(const Scene                    &scene,
                const std::vector<std::string> &particle_files,
                const std::vector<std::string> &contact_files);

  // Frames of MercuryDPM .data files (3-d: per step "N t xmin ymin zmin xmax
  // ymax zmax", then N rows "x y z vx vy vz radius ...") and .fstat files
  // (contact rows "t i j cx cy cz delta delta_t fn ft nx ny nz tx ty tz"),
  // matched by time.
  std::vector<Frame>
  mercury_frames(const Scene                    &scene,
                 const std::vector<std::string> &data_files,
                 const std::vector<std::string> &fstat_files);

  // shearband average for files: classifies, reads, averages with the scene's
  // grid. `source` is recorded in fields.h5 (what the fields were made from).
  FieldsData
  average_files(const Scene &scene, const std::vector<std::string> &inputs);

  // The branch vector from particle i at xi to particle j at xj in the scene's
  // periodicity: minimum image in x and y for the box, the image rotated by 0
  // or
  // +-Phi for a ring sector, plain difference otherwise.
  void
  branch_vector(const Scene  &scene,
                const double *xi,
                const double *xj,
                double       *l);

} // namespace shearband::interop
