#include "interop/import.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include "common/contact_law.h"
#include "common/errors.h"
#include "common/lammps_dump.h"

namespace shearband::interop
{

  namespace fs = std::filesystem;
  using lammps::dump_kind;
  using lammps::DumpKind;
  using lammps::DumpParticles;
  using lammps::DumpSnapshot;
  using lammps::particles_of;
  using lammps::read_dump_file;

  InputKind
  classify_input(const std::string &path)
  {
    std::error_code ec;
    if (!fs::exists(path, ec))
      throw InputError(path, "", "the input does not exist");
    if (fs::is_directory(path, ec))
      return InputKind::run_directory;
    std::string ext = fs::path(path).extension().string();
    if (ext == ".gz")
      ext = fs::path(path).stem().extension().string();
    if (ext == ".data")
      return InputKind::mercury_data;
    if (ext == ".fstat")
      return InputKind::mercury_fstat;
    switch (dump_kind(path))
      {
        case DumpKind::atoms:
          return InputKind::lammps_particles;
        case DumpKind::entries:
          return InputKind::lammps_contacts;
        default:
          break;
      }
    throw InputError(
      path,
      "",
      "not a shearband run directory, a LAMMPS/LIGGGHTS text dump (ITEM: TIMESTEP ...), "
      "a MercuryDPM .data or a .fstat file");
  }

  void
  branch_vector(const Scene  &scene,
                const double *xi,
                const double *xj,
                double       *l)
  {
    for (int q = 0; q < 3; ++q)
      l[q] = xj[q] - xi[q];
    const auto &g = scene.geometry;
    if (g.type == GeometryType::box)
      {
        l[0] -= g.box_lx * std::round(l[0] / g.box_lx);
        l[1] -= g.box_ly * std::round(l[1] / g.box_ly);
        return;
      }
    if (g.sector_angle >= 360)
      return;
    // Rotational periodicity: j's images at +-Phi; the nearest one is the
    // partner.
    const double phi  = g.sector_angle * pi / 180;
    double       best = l[0] * l[0] + l[1] * l[1];
    for (double a : {phi, -phi})
      {
        const double x  = std::cos(a) * xj[0] - std::sin(a) * xj[1],
                     y  = std::sin(a) * xj[0] + std::cos(a) * xj[1];
        const double dx = x - xi[0], dy = y - xi[1];
        if (dx * dx + dy * dy < best)
          {
            best = dx * dx + dy * dy;
            l[0] = dx;
            l[1] = dy;
          }
      }
  }

  namespace
  {

    double
    snapshot_time(const DumpSnapshot &s,
                  const Scene        &scene,
                  const std::string  &path)
    {
      if (std::isfinite(s.time))
        return s.time;
      if (!(scene.dem.time_step > 0))
        throw InputError(
          path,
          "dem/time step",
          "the dump has no ITEM: TIME (dump_modify time yes), so the time is TIMESTEP x dem/time step; "
          "set dem/time step to the run's time step");
      return double(s.timestep) * scene.dem.time_step;
    }

    // The box of the dump must be the scene's (the averaging grid and the
    // minimum image use the scene's box size).
    void
    check_box(const DumpSnapshot &s,
              const Scene        &scene,
              const std::string  &path)
    {
      const auto &g = scene.geometry;
      if (g.type != GeometryType::box || !s.has_box)
        return;
      const double L[2] = {g.box_lx, g.box_ly};
      for (int d = 0; d < 2; ++d)
        if (std::abs((s.hi[d] - s.lo[d]) - L[d]) > 1e-6 * L[d])
          throw InputError(path,
                           "geometry/box size",
                           "line " + std::to_string(s.first_line) +
                             ": the dump's box is " +
                             std::to_string(s.hi[0] - s.lo[0]) + " x " +
                             std::to_string(s.hi[1] - s.lo[1]) +
                             " m, the scene's " + std::to_string(L[0]) + " x " +
                             std::to_string(L[1]) + " m");
    }

    // Which columns of a dump local snapshot are the two ids, the force on the
    // first particle and (optionally) the branch vector.
    struct ContactColumns
    {
      int    id1 = -1, id2 = -1, f[3] = {-1, -1, -1}, b[3] = {-1, -1, -1};
      double branch_sign =
        1; // +1: b is x_2 - x_1 (bx by bz); -1: LAMMPS dx = x_1 - x_2
    };

    ContactColumns
    contact_columns(const DumpSnapshot &s, const std::string &path)
    {
      ContactColumns c;
      auto           find = [&](std::initializer_list<const char *> names) {
        for (const char *n : names)
          if (s.column(n) >= 0)
            return s.column(n);
        return -1;
      };
      c.id1             = find({"id1", "patom1", "atom1"});
      c.id2             = find({"id2", "patom2", "atom2"});
      const char *fn[3] = {"fx", "fy", "fz"};
      for (int q = 0; q < 3; ++q)
        c.f[q] = s.column(fn[q]);
      const char *bn[3] = {"bx", "by", "bz"};
      const char *dn[3] = {"dx", "dy", "dz"};
      for (int q = 0; q < 3; ++q)
        c.b[q] = s.column(bn[q]);
      if (c.b[0] < 0)
        {
          for (int q = 0; q < 3; ++q)
            c.b[q] = s.column(dn[q]);
          c.branch_sign = -1;
        }
      const bool named =
        c.id1 >= 0 && c.id2 >= 0 && c.f[0] >= 0 && c.f[1] >= 0 && c.f[2] >= 0;
      if (named)
        return c;
      // LAMMPS before 2022 cannot name dump local columns (no dump_modify
      // colname): the header is "c_ids[1] c_ids[2] c_pair[1] c_pair[2]
      // c_pair[3] [...]". The order is then the one export-lammps writes: id1
      // id2 fx fy fz [dx dy dz] (an optional leading 'index' column is
      // skipped).
      const int first = s.columns.front() == "index" ? 1 : 0;
      const int n     = int(s.columns.size()) - first;
      if (n != 5 && n != 8)
        throw InputError(
          path,
          "",
          "line " + std::to_string(s.data_line - 1) +
            ": ITEM: ENTRIES must name the columns id1 id2 fx fy fz "
            "(optionally bx by bz, or LAMMPS' dx dy dz), or hold exactly 5 or 8 unnamed columns in that order; "
            "it has " +
            std::to_string(s.columns.size()));
      c     = ContactColumns{};
      c.id1 = first;
      c.id2 = first + 1;
      for (int q = 0; q < 3; ++q)
        c.f[q] = first + 2 + q;
      if (n == 8)
        {
          for (int q = 0; q < 3; ++q)
            c.b[q] = first + 5 + q;
          c.branch_sign = -1;
        }
      return c;
    }

    // Adds the contacts of a dump local snapshot to the frame (particles
    // already in).
    void
    add_lammps_contacts(Frame              &fr,
                        const DumpSnapshot &s,
                        const Scene        &scene,
                        const std::string  &path)
    {
      const ContactColumns c = contact_columns(s, path);
      std::unordered_map<std::int64_t, std::size_t> index;
      for (std::size_t i = 0; i < fr.id.size(); ++i)
        index[fr.id[i]] = i;
      std::set<std::pair<std::int64_t, std::int64_t>> seen;
      for (std::size_t k = 0; k < s.rows; ++k)
        {
          const std::string line =
            "line " + std::to_string(s.data_line + long(k)) + ": ";
          const double f[3] = {s.at(k, c.f[0]),
                               s.at(k, c.f[1]),
                               s.at(k, c.f[2])};
          if (f[0] == 0 && f[1] == 0 && f[2] == 0)
            continue; // a neighbour pair, not a contact
          const std::int64_t a = std::llround(s.at(k, c.id1)),
                             b = std::llround(s.at(k, c.id2));
          // pair/local lists a pair once; with newton off a pair across
          // processors may come twice: keep the first.
          if (!seen.insert({std::min(a, b), std::max(a, b)}).second)
            continue;
          const auto ia = index.find(a), ib = index.find(b);
          if (ia == index.end() || ib == index.end())
            throw InputError(
              path,
              "",
              line + "the contact names particle " +
                std::to_string(ia == index.end() ? a : b) +
                ", which is not in the particle snapshot at TIMESTEP " +
                std::to_string(s.timestep));
          const double *xi = &fr.position[3 * ia->second];
          const double *xj = &fr.position[3 * ib->second];
          double        l[3];
          if (c.b[0] >= 0)
            for (int q = 0; q < 3; ++q)
              l[q] = c.branch_sign * s.at(k, c.b[q]);
          else
            branch_vector(scene, xi, xj, l);
          const double dist =
            std::sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
          const double reach = fr.radius[ia->second] + fr.radius[ib->second];
          if (dist > 1.001 * reach)
            throw InputError(
              path,
              "",
              line + "particles " + std::to_string(a) + " and " +
                std::to_string(b) + " are " + std::to_string(dist) +
                " m apart, more than the sum of their radii (" +
                std::to_string(reach) +
                " m): the contact and particle dumps do not match");
          fr.pair.push_back(a);
          fr.pair.push_back(b);
          fr.force.insert(fr.force.end(), f, f + 3);
          fr.branch.insert(fr.branch.end(), l, l + 3);
        }
    }

    Frame
    frame_of(const DumpParticles &p, double time)
    {
      Frame fr;
      fr.time = time;
      fr.id.assign(p.id.begin(), p.id.end());
      fr.motion.assign(p.glued.begin(), p.glued.end());
      fr.radius   = p.radius;
      fr.position = p.position;
      fr.velocity = p.velocity;
      return fr;
    }

  } // namespace

  std::vector<Frame>
  lammps_frames(const Scene                    &scene,
                const std::vector<std::string> &particle_files,
                const std::vector<std::string> &contact_files)
  {
    // Contact snapshots by TIMESTEP (all read first: they are matched to
    // particles).
    struct Held
    {
      DumpSnapshot snap;
      std::string  path;
    };
    std::map<long long, Held> contacts;
    for (const auto &path : contact_files)
      for (auto &s : read_dump_file(path))
        {
          if (!s.local)
            throw InputError(
              path,
              "",
              "line " + std::to_string(s.first_line) +
                ": a particle snapshot (ITEM: ATOMS) in a contact file");
          const long long t = s.timestep;
          if (contacts.count(t))
            throw InputError(path,
                             "",
                             "line " + std::to_string(s.first_line) +
                               ": a second contact snapshot at TIMESTEP " +
                               std::to_string(t));
          contacts[t] = Held{std::move(s), path};
        }
    std::vector<Frame>  frames;
    std::set<long long> timesteps;
    for (const auto &path : particle_files)
      for (const auto &s : read_dump_file(path))
        {
          const DumpParticles p = particles_of(s, path);
          check_box(s, scene, path);
          if (!timesteps.insert(s.timestep).second)
            throw InputError(path,
                             "",
                             "line " + std::to_string(s.first_line) +
                               ": a second particle snapshot at TIMESTEP " +
                               std::to_string(s.timestep));
          if (p.has_mass)
            for (std::size_t i = 0; i < p.size(); ++i)
              {
                const double m =
                  sphere_mass(p.radius[i], scene.particles.density);
                if (std::abs(p.mass[i] - m) > 1e-3 * m)
                  throw InputError(path,
                                   "particles/density",
                                   "line " +
                                     std::to_string(s.data_line + long(i)) +
                                     ": mass " + std::to_string(p.mass[i]) +
                                     " kg, but particles/density gives " +
                                     std::to_string(m) + " kg for its radius");
              }
          const double time = snapshot_time(s, scene, path);
          if (time < scene.averaging.start_time - 1e-12)
            continue;
          Frame fr = frame_of(p, time);
          if (!contact_files.empty())
            {
              const auto it = contacts.find(s.timestep);
              if (it == contacts.end())
                throw InputError(path,
                                 "",
                                 "line " + std::to_string(s.first_line) +
                                   ": no contact snapshot at TIMESTEP " +
                                   std::to_string(s.timestep) +
                                   " in the contact dumps given");
              add_lammps_contacts(fr, it->second.snap, scene, it->second.path);
            }
          frames.push_back(std::move(fr));
        }
    std::sort(frames.begin(), frames.end(), [](const Frame &a, const Frame &b) {
      return a.time < b.time;
    });
    return frames;
  }

  // ---------------------------------------------------------------- MercuryDPM

  namespace
  {

    // Format of MercuryDPM's output (read in its sources, public fork
    // kuwt/MercuryDPM_fork, Kernel/DPMBase.cc and
    // Kernel/Interactions/BaseInteraction.cc):
    //  - DPMBase::outputXBallsData, 3-d (format 14): a line "N t xmin ymin zmin
    //  xmax ymax zmax",
    //    then per particle outputXBallsDataParticle: "x y z vx vy vz radius q0
    //    q1 q2 wx wy wz info".
    //  - DPMBase::writeFstatHeader: per time step three comment lines "# t 0",
    //    "# xmin ymin zmin xmax ymax zmax", "# rmin rmax 0 0 0 0", then per
    //    interaction BaseInteraction::writeToFStat: "t i j cx cy cz delta
    //    delta_t fn ft nx ny nz tx ty tz", once for each non-fixed particle of
    //    the pair (so a pair of mobile particles appears twice, with i and j
    //    swapped and n, t negated); j < 0 is wall -j-1. The force on particle i
    //    is fn n + ft t. Older versions write n, t of walls with the opposite
    //    sign ("an old bug" in its source): the reader orients n by the
    //    geometry (from the partner towards particle i) instead of trusting it.

    struct Reader
    {
      std::ifstream in;
      std::string   path, line;
      long          number = 0;
      explicit Reader(const std::string &p)
        : in(p)
        , path(p)
      {
        if (!in)
          throw InputError(p, "", "cannot read the file");
      }
      bool
      next()
      {
        if (!std::getline(in, line))
          return false;
        ++number;
        return true;
      }
      [[noreturn]] void
      fail(const std::string &m) const
      {
        throw InputError(path, "", "line " + std::to_string(number) + ": " + m);
      }
      std::vector<double>
      numbers() const
      {
        std::istringstream  s(line);
        std::vector<double> v;
        for (std::string w; s >> w;)
          {
            char        *end = nullptr;
            const double x   = std::strtod(w.c_str(), &end);
            if (!end || *end != '\0' || !std::isfinite(x))
              fail("'" + w + "' is not a number");
            v.push_back(x);
          }
        return v;
      }
    };

    std::vector<Frame>
    read_mercury_data(const std::string &path)
    {
      Reader             r(path);
      std::vector<Frame> out;
      while (r.next())
        {
          if (r.line.find_first_not_of(" \t\r") == std::string::npos)
            continue;
          const auto h = r.numbers();
          if (h.size() != 8)
            r.fail(
              "a time-step header 'N t xmin ymin zmin xmax ymax zmax' (3-d) has 8 values, this line " +
              std::to_string(h.size()) +
              (h.size() == 6 ? " (a 2-d file: not supported)" : ""));
          if (h[0] < 0 || h[0] != std::floor(h[0]))
            r.fail("the particle count N must be a whole number >= 0");
          const std::size_t n = std::size_t(h[0]);
          Frame             fr;
          fr.time = h[1];
          for (std::size_t i = 0; i < n; ++i)
            {
              if (!r.next())
                throw InputError(path,
                                 "",
                                 "line " + std::to_string(r.number + 1) +
                                   ": the file ends after " +
                                   std::to_string(i) + " of " +
                                   std::to_string(n) +
                                   " particles of the step at t = " +
                                   std::to_string(fr.time) + " (truncated)");
              const auto v = r.numbers();
              if (v.size() < 7)
                r.fail(
                  std::to_string(v.size()) +
                  " values; a particle line has at least 'x y z vx vy vz radius'");
              if (!(v[6] > 0))
                r.fail("the radius must be > 0");
              fr.id.push_back(std::int64_t(
                i)); // MercuryDPM's particle index, which .fstat uses
              fr.motion.push_back(0);
              fr.position.insert(fr.position.end(), v.begin(), v.begin() + 3);
              fr.velocity.insert(fr.velocity.end(),
                                 v.begin() + 3,
                                 v.begin() + 6);
              fr.radius.push_back(v[6]);
            }
          out.push_back(std::move(fr));
        }
      if (out.empty())
        throw InputError(path, "", "no time step in the file (empty?)");
      return out;
    }

    struct FstatRow
    {
      std::int64_t i, j;
      double       c[3], fn, ft, n[3], t[3];
      long         line;
    };
    struct FstatStep
    {
      double                time;
      std::vector<FstatRow> rows;
      std::string           path;
    };

    std::vector<FstatStep>
    read_mercury_fstat(const std::string &path)
    {
      Reader                 r(path);
      std::vector<FstatStep> out;
      while (r.next())
        {
          if (r.line.find_first_not_of(" \t\r") == std::string::npos)
            continue;
          if (r.line[r.line.find_first_not_of(" \t")] == '#')
            {
              // "# t 0" opens a time step; the other two header lines have 6
              // values.
              const std::string   rest = r.line.substr(r.line.find('#') + 1);
              std::istringstream  s(rest);
              std::vector<double> v;
              for (double x; s >> x;)
                v.push_back(x);
              if (v.size() == 2)
                out.push_back({v[0], {}, path});
              continue;
            }
          const auto v = r.numbers();
          if (v.size() < 16)
            r.fail(
              std::to_string(v.size()) +
              " values; a contact line has 16: t i j cx cy cz delta delta_t fn ft nx ny nz tx ty tz");
          if (out.empty())
            r.fail("a contact line before the first time-step header '# t 0'");
          FstatRow row{std::int64_t(v[1]),
                       std::int64_t(v[2]),
                       {v[3], v[4], v[5]},
                       v[8],
                       v[9],
                       {v[10], v[11], v[12]},
                       {v[13], v[14], v[15]},
                       r.number};
          out.back().rows.push_back(row);
        }
      if (out.empty())
        throw InputError(path,
                         "",
                         "no time step (no '# t 0' header line) in the file");
      return out;
    }

    void
    add_mercury_contacts(Frame &fr, const FstatStep &step, const Scene &scene)
    {
      std::set<std::pair<std::int64_t, std::int64_t>> seen;
      const std::int64_t n = std::int64_t(fr.id.size());
      for (const auto &row : step.rows)
        {
          const std::string where = "line " + std::to_string(row.line) + ": ";
          if (row.i < 0 || row.i >= n || row.j >= n)
            throw InputError(
              step.path,
              "",
              where + "particle index " +
                std::to_string(row.i < 0 || row.i >= n ? row.i : row.j) +
                " is not in the .data step at t = " + std::to_string(fr.time) +
                " (" + std::to_string(n) + " particles)");
          const bool wall = row.j < 0;
          if (!wall &&
              !seen.insert({std::min(row.i, row.j), std::max(row.i, row.j)})
                 .second)
            continue; // the pair's mirror line
          const double *xi = &fr.position[3 * row.i];
          double        l[3];
          if (wall)
            for (int q = 0; q < 3; ++q)
              l[q] = row.c[q] - xi[q];
          else
            branch_vector(scene, xi, &fr.position[3 * row.j], l);
          // n must point from the partner (contact point) towards particle i.
          const double s =
            (l[0] * row.n[0] + l[1] * row.n[1] + l[2] * row.n[2]) > 0 ? -1.0 :
                                                                        1.0;
          double f[3];
          for (int q = 0; q < 3; ++q)
            f[q] = s * (row.fn * row.n[q] + row.ft * row.t[q]);
          fr.pair.push_back(row.i);
          fr.pair.push_back(wall ? -1 : row.j);
          fr.force.insert(fr.force.end(), f, f + 3);
          fr.branch.insert(fr.branch.end(), l, l + 3);
        }
    }

  } // namespace

  std::vector<Frame>
  mercury_frames(const Scene                    &scene,
                 const std::vector<std::string> &data_files,
                 const std::vector<std::string> &fstat_files)
  {
    std::vector<FstatStep> steps;
    for (const auto &path : fstat_files)
      for (auto &s : read_mercury_fstat(path))
        steps.push_back(std::move(s));
    std::vector<Frame> frames;
    for (const auto &path : data_files)
      for (auto &fr : read_mercury_data(path))
        {
          if (fr.time < scene.averaging.start_time - 1e-12)
            continue;
          if (!fstat_files.empty())
            {
              // The same time, as printed by both files (6 significant digits
              // by default).
              const FstatStep *match = nullptr;
              for (const auto &s : steps)
                if (std::abs(s.time - fr.time) <=
                    1e-6 * std::max(1.0, std::abs(fr.time)))
                  match = &s;
              if (!match)
                throw InputError(
                  path,
                  "",
                  "the step at t = " + std::to_string(fr.time) +
                    " has no '# t 0' block in the .fstat files given");
              add_mercury_contacts(fr, *match, scene);
            }
          frames.push_back(std::move(fr));
        }
    std::sort(frames.begin(), frames.end(), [](const Frame &a, const Frame &b) {
      return a.time < b.time;
    });
    return frames;
  }

  FieldsData
  average_files(const Scene &scene, const std::vector<std::string> &inputs)
  {
    std::vector<std::string> lp, lc, md, mf;
    for (const auto &in : inputs)
      switch (classify_input(in))
        {
          case InputKind::lammps_particles:
            lp.push_back(in);
            break;
          case InputKind::lammps_contacts:
            lc.push_back(in);
            break;
          case InputKind::mercury_data:
            md.push_back(in);
            break;
          case InputKind::mercury_fstat:
            mf.push_back(in);
            break;
          case InputKind::run_directory:
            throw InputError(
              in,
              "",
              "a run directory cannot be averaged together with other inputs");
        }
    if (!(lp.empty() || md.empty()) || (lp.empty() && !lc.empty()) ||
        (md.empty() && !mf.empty()))
      throw InputError(
        inputs.front(),
        "",
        "give LAMMPS particle dumps (with their contact dumps) or MercuryDPM .data files "
        "(with their .fstat files), not a mix, and not contacts without particles");
    const bool lammps = !lp.empty();
    const auto frames =
      lammps ? lammps_frames(scene, lp, lc) : mercury_frames(scene, md, mf);
    if (frames.empty())
      throw InputError(inputs.front(),
                       "averaging/start time",
                       "no snapshot at or after " +
                         std::to_string(scene.averaging.start_time) + " s");
    averaging::Averager avg(scene);
    for (std::size_t k = 0; k < frames.size(); ++k)
      averaging::add_frame(avg, frames[k], inputs.front());
    FieldsData  d = avg.finish();
    std::string files;
    for (const auto &in : inputs)
      files += (files.empty() ? "" : " ") + fs::path(in).filename().string();
    d.source +=
      lammps ? "; imported LAMMPS dumps: " : "; imported MercuryDPM files: ";
    d.source += files;
    d.numbers["imported_contacts"] =
      lammps ? double(!lc.empty()) : double(!mf.empty());
    return d;
  }

} // namespace shearband::interop
