// Reader of LAMMPS/LIGGGHTS text dumps (`dump custom` and `dump local`), plain
// or gzip-compressed: every snapshot of a file with its TIMESTEP, TIME (when
// `dump_modify time yes` wrote it), BOX BOUNDS and the named columns.
//
// In common/ because both dem/ (particles/initial file) and interop/ (the
// import) read dumps; it needs InputError and zlib only.
//
// Format (LAMMPS manual, `dump`): each snapshot is
//   [ITEM: TIME / t]  ITEM: TIMESTEP / n  ITEM: NUMBER OF ATOMS|ENTRIES / N
//   ITEM: BOX BOUNDS flags / 3 lines "lo hi [tilt]"  ITEM: ATOMS|ENTRIES col...
//   / N rows
// Errors name the file and the line: "FILE: line 17: ...", always an
// InputError.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace shearband::lammps
{

  struct DumpSnapshot
  {
    long long   timestep = 0;
    double      time     = 0; // from ITEM: TIME; NaN when the file has none
    double      lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0};
    std::string boundary; // the BOX BOUNDS flags, e.g. "pp pp fm"
    bool        has_box = false;
    bool local = false; // ITEM: ENTRIES (dump local) rather than ITEM: ATOMS
    std::vector<std::string> columns;
    std::size_t              rows = 0;
    std::vector<double>      values; // rows x columns, row-major
    long first_line = 0; // the line of its first ITEM (for messages)
    long data_line  = 0; // the line of its first row

    int
    column(const std::string &name) const; // -1 when absent
    double
    at(std::size_t row, int col) const
    {
      return values[row * columns.size() + std::size_t(col)];
    }
  };

  // Every snapshot in `path` (gzip is recognised by its magic bytes, any name).
  // `entry` is the parameter named in errors (e.g. "particles/initial file"),
  // or "".
  std::vector<DumpSnapshot>
  read_dump_file(const std::string &path, const std::string &entry = "");

  // What the file's first snapshot holds: not_a_dump (it does not start with
  // ITEM: TIMESTEP or ITEM: TIME), atoms (dump custom) or entries (dump local).
  enum class DumpKind
  {
    not_a_dump,
    atoms,
    entries
  };
  DumpKind
  dump_kind(const std::string &path);

  // The particles of a `dump custom` snapshot, whatever the column order:
  // id; x y z (or xs ys zs scaled, or xu yu zu unwrapped); radius or diameter;
  // optional vx vy vz, omegax omegay omegaz, type, mass, and glued (or v_glued:
  // non-zero marks a glued wall particle, as export-lammps' LIGGGHTS deck
  // writes it). Absent optional columns are 0 (has_velocity / has_omega /
  // has_mass say which were there).
  struct DumpParticles
  {
    std::vector<long long> id;
    std::vector<int>       type;
    std::vector<double>    position, velocity, omega; // 3 per particle
    std::vector<double>    radius, mass;
    std::vector<unsigned char>
         glued; // 1: a glued wall particle (not part of the flow)
    bool has_velocity = false, has_omega = false, has_mass = false;
    std::size_t
    size() const
    {
      return id.size();
    }
  };
  DumpParticles
  particles_of(const DumpSnapshot &s,
               const std::string  &path,
               const std::string  &entry = "");

} // namespace shearband::lammps
