#include "common/lammps_dump.h"

#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>

#include "common/errors.h"

namespace shearband::lammps
{

  namespace
  {

    // Lines of a plain or gzip file: zlib's gzread reads uncompressed files as
    // they are.
    class LineReader
    {
    public:
      explicit LineReader(const std::string &path)
        : file_(gzopen(path.c_str(), "rb"))
      {}
      ~LineReader()
      {
        if (file_)
          gzclose(file_);
      }
      bool
      ok() const
      {
        return file_ != nullptr;
      }
      // Next line without its end-of-line; false at the end of the file.
      bool
      next(std::string &line)
      {
        line.clear();
        char buf[4096];
        for (;;)
          {
            if (!gzgets(file_, buf, sizeof buf))
              {
                if (line.empty())
                  return false;
                break;
              }
            line += buf;
            if (!line.empty() && line.back() == '\n')
              break;
          }
        while (!line.empty() && (line.back() == '\n' || line.back() == '\r'))
          line.pop_back();
        ++number_;
        return true;
      }
      long
      number() const
      {
        return number_;
      }

    private:
      gzFile file_;
      long   number_ = 0;
    };

    bool
    starts_with(const std::string &s, const char *prefix)
    {
      return s.rfind(prefix, 0) == 0;
    }

    std::vector<std::string>
    words(const std::string &s)
    {
      std::istringstream       in(s);
      std::vector<std::string> w;
      for (std::string x; in >> x;)
        w.push_back(x);
      return w;
    }

    // Strict number parsing: the whole word must be a finite number.
    bool
    parse_double(const std::string &w, double &v)
    {
      if (w.empty())
        return false;
      char *end = nullptr;
      errno     = 0;
      v         = std::strtod(w.c_str(), &end);
      return end && *end == '\0' && errno != ERANGE && std::isfinite(v);
    }

    class Parser
    {
    public:
      Parser(const std::string &path, const std::string &entry)
        : path_(path)
        , entry_(entry)
        , in_(path)
      {}

      std::vector<DumpSnapshot>
      run()
      {
        if (!in_.ok())
          fail(0, "cannot read the file");
        std::vector<DumpSnapshot> out;
        std::string               line;
        bool                      have = in_.next(line);
        while (have)
          {
            if (line.find_first_not_of(" \t") == std::string::npos)
              { // blank lines between snapshots
                have = in_.next(line);
                continue;
              }
            DumpSnapshot s;
            s.time       = NAN;
            s.first_line = in_.number();
            // dump_modify units yes: the unit style first. Only si is read (no
            // conversions here).
            if (starts_with(line, "ITEM: UNITS"))
              {
                if (!in_.next(line))
                  fail(in_.number() + 1,
                       "the file ends after ITEM: UNITS (truncated snapshot)");
                const auto b = line.find_first_not_of(" \t\r"),
                           e = line.find_last_not_of(" \t\r");
                const std::string style =
                  b == std::string::npos ? "" : line.substr(b, e - b + 1);
                if (style != "si")
                  fail(
                    in_.number(),
                    "units '" + shorten(style) +
                      "': shearband reads dumps in LAMMPS units si (SI: m, s, kg)");
                have = in_.next(line);
                if (!have)
                  fail(in_.number() + 1,
                       "the file ends after ITEM: UNITS (truncated snapshot)");
              }
            if (starts_with(line, "ITEM: TIME") &&
                !starts_with(line, "ITEM: TIMESTEP"))
              {
                s.time = number_line("the time after ITEM: TIME");
                have   = in_.next(line);
                if (!have)
                  fail(in_.number() + 1,
                       "the file ends after ITEM: TIME (truncated snapshot)");
              }
            if (!starts_with(line, "ITEM: TIMESTEP"))
              {
                if (!out.empty() && !starts_with(line, "ITEM:"))
                  fail(
                    in_.number(),
                    "more rows than the " + std::to_string(out.back().rows) +
                      std::string(out.back().local ? " entries" : " atoms") +
                      " the ITEM: NUMBER OF line of the snapshot at TIMESTEP " +
                      std::to_string(out.back().timestep) + " announced");
                fail(in_.number(),
                     "expected 'ITEM: TIMESTEP', found '" + shorten(line) +
                       "' (not a LAMMPS text dump?)");
              }
            s.timestep = (long long)std::llround(
              number_line("the time step after ITEM: TIMESTEP"));
            long long n = -1;
            // The header items up to the ATOMS/ENTRIES line, in any order.
            for (;;)
              {
                if (!in_.next(line))
                  fail(
                    in_.number() + 1,
                    "the file ends inside the header of the snapshot at TIMESTEP " +
                      std::to_string(s.timestep) + " (truncated snapshot)");
                if (starts_with(line, "ITEM: NUMBER OF"))
                  {
                    const double v = number_line("the count after " + line);
                    if (v < 0 || v != std::floor(v))
                      fail(in_.number(),
                           "the count must be a whole number >= 0");
                    n = (long long)v;
                  }
                else if (starts_with(line, "ITEM: BOX BOUNDS"))
                  {
                    s.boundary = line.size() > 16 ? line.substr(16) : "";
                    while (!s.boundary.empty() && s.boundary.front() == ' ')
                      s.boundary.erase(0, 1);
                    for (int d = 0; d < 3; ++d)
                      {
                        if (!in_.next(line))
                          fail(
                            in_.number() + 1,
                            "the file ends inside ITEM: BOX BOUNDS (truncated snapshot)");
                        const auto w = words(line);
                        if (w.size() < 2 || !parse_double(w[0], s.lo[d]) ||
                            !parse_double(w[1], s.hi[d]))
                          fail(
                            in_.number(),
                            "a box bound line needs two numbers 'lo hi', found '" +
                              shorten(line) + "'");
                      }
                    s.has_box = true;
                  }
                else if (starts_with(line, "ITEM: ATOMS") ||
                         starts_with(line, "ITEM: ENTRIES"))
                  {
                    s.local   = starts_with(line, "ITEM: ENTRIES");
                    s.columns = words(line.substr(s.local ? 13 : 11));
                    if (s.columns.empty())
                      fail(in_.number(), "'" + line + "' names no columns");
                    break;
                  }
                else if (starts_with(line, "ITEM:"))
                  {
                    fail(in_.number(),
                         "unexpected '" + shorten(line) +
                           "' in the header of the snapshot at TIMESTEP " +
                           std::to_string(s.timestep));
                  }
                else
                  {
                    fail(in_.number(),
                         "expected an ITEM: line in the header, found '" +
                           shorten(line) + "'");
                  }
              }
            if (n < 0)
              fail(in_.number(),
                   "no ITEM: NUMBER OF ATOMS (or ENTRIES) before this line");
            read_rows(s, std::size_t(n));
            out.push_back(std::move(s));
            have = in_.next(line);
          }
        if (out.empty())
          fail(0, "no snapshot in the file (empty, or not a LAMMPS text dump)");
        return out;
      }

    private:
      void
      read_rows(DumpSnapshot &s, std::size_t n)
      {
        const std::size_t nc   = s.columns.size();
        const char       *what = s.local ? "entry" : "atom";
        s.rows                 = n;
        s.values.resize(n * nc);
        s.data_line = in_.number() + 1;
        std::string line;
        for (std::size_t k = 0; k < n; ++k)
          {
            if (!in_.next(line))
              fail(in_.number() + 1,
                   "the file ends after " + std::to_string(k) + " of " +
                     std::to_string(n) + " " + what +
                     "s of the snapshot at TIMESTEP " +
                     std::to_string(s.timestep) + " (truncated snapshot)");
            if (starts_with(line, "ITEM:"))
              fail(in_.number(),
                   "'" + shorten(line) + "' where " + what + " " +
                     std::to_string(k + 1) + " of " + std::to_string(n) +
                     " was expected (the ITEM: NUMBER OF line says " +
                     std::to_string(n) + ", the snapshot has " +
                     std::to_string(k) + ")");
            const auto w = words(line);
            if (w.size() != nc)
              fail(in_.number(),
                   std::to_string(w.size()) +
                     " values where the ITEM: line names " +
                     std::to_string(nc) + " columns");
            for (std::size_t c = 0; c < nc; ++c)
              if (!parse_double(w[c], s.values[k * nc + c]))
                fail(in_.number(),
                     "column '" + s.columns[c] + "': '" + shorten(w[c]) +
                       "' is not a number");
          }
      }
      double
      number_line(const std::string &what)
      {
        std::string line;
        if (!in_.next(line))
          fail(in_.number() + 1,
               "the file ends before " + what + " (truncated snapshot)");
        const auto w = words(line);
        double     v = 0;
        if (w.size() != 1 || !parse_double(w[0], v))
          fail(in_.number(),
               what + ": '" + shorten(line) + "' is not a number");
        return v;
      }
      static std::string
      shorten(const std::string &s)
      {
        return s.size() > 60 ? s.substr(0, 57) + "..." : s;
      }
      [[noreturn]] void
      fail(long line, const std::string &message) const
      {
        throw InputError(path_,
                         entry_,
                         line > 0 ?
                           "line " + std::to_string(line) + ": " + message :
                           message);
      }
      const std::string &path_;
      const std::string &entry_;
      LineReader         in_;
    };

  } // namespace

  int
  DumpSnapshot::column(const std::string &name) const
  {
    for (std::size_t c = 0; c < columns.size(); ++c)
      if (columns[c] == name)
        return int(c);
    return -1;
  }

  std::vector<DumpSnapshot>
  read_dump_file(const std::string &path, const std::string &entry)
  {
    return Parser(path, entry).run();
  }

  DumpKind
  dump_kind(const std::string &path)
  {
    LineReader  in(path);
    std::string line;
    if (!in.ok() || !in.next(line))
      return DumpKind::not_a_dump;
    if (starts_with(line, "ITEM: UNITS") && !(in.next(line) && in.next(line)))
      return DumpKind::not_a_dump;
    if (!starts_with(line, "ITEM: TIMESTEP") &&
        !starts_with(line, "ITEM: TIME"))
      return DumpKind::not_a_dump;
    for (int k = 0; k < 40 && in.next(line); ++k)
      {
        if (starts_with(line, "ITEM: ATOMS"))
          return DumpKind::atoms;
        if (starts_with(line, "ITEM: ENTRIES"))
          return DumpKind::entries;
      }
    return DumpKind::atoms; // a header without its column line: the parser will
                            // say what is wrong
  }

  DumpParticles
  particles_of(const DumpSnapshot &s,
               const std::string  &path,
               const std::string  &entry)
  {
    const std::string where = "line " + std::to_string(s.first_line) +
                              " (snapshot at TIMESTEP " +
                              std::to_string(s.timestep) + "): ";
    auto fail = [&](const std::string &m) {
      throw InputError(path, entry, where + m);
    };
    if (s.local)
      fail(
        "a dump local snapshot (ITEM: ENTRIES), not particles (ITEM: ATOMS)");
    const int id = s.column("id");
    if (id < 0)
      fail("ITEM: ATOMS has no column 'id'");
    // Positions: plain, unwrapped or scaled (scaled ones need the box).
    int         pos[3];
    bool        scaled  = false;
    const char *axes[3] = {"x", "y", "z"};
    for (int d = 0; d < 3; ++d)
      {
        pos[d] = s.column(axes[d]);
        if (pos[d] < 0)
          pos[d] = s.column(std::string(axes[d]) + "u");
        if (pos[d] < 0 && (pos[d] = s.column(std::string(axes[d]) + "s")) >= 0)
          scaled = true;
        if (pos[d] < 0)
          fail(std::string("ITEM: ATOMS has no column '") + axes[d] +
               "' (nor " + axes[d] + "u, " + axes[d] + "s)");
      }
    if (scaled && !s.has_box)
      fail("scaled coordinates (xs ys zs) need ITEM: BOX BOUNDS");
    const int rad = s.column("radius"), dia = s.column("diameter");
    if (rad < 0 && dia < 0)
      fail("ITEM: ATOMS has no column 'radius' (nor 'diameter')");
    const int v[3] = {s.column("vx"), s.column("vy"), s.column("vz")};
    const int w[3] = {s.column("omegax"),
                      s.column("omegay"),
                      s.column("omegaz")};
    const int type = s.column("type"), mass = s.column("mass");
    const int glued =
      s.column("glued") >= 0 ? s.column("glued") : s.column("v_glued");
    auto all_or_none = [&](const int *c, const char *names) {
      const int k = (c[0] >= 0) + (c[1] >= 0) + (c[2] >= 0);
      if (k != 0 && k != 3)
        fail(std::string("ITEM: ATOMS has only some of the columns ") + names);
      return k == 3;
    };
    DumpParticles p;
    p.has_velocity      = all_or_none(v, "vx vy vz");
    p.has_omega         = all_or_none(w, "omegax omegay omegaz");
    p.has_mass          = mass >= 0;
    const std::size_t n = s.rows;
    p.glued.assign(n, 0);
    p.id.resize(n);
    p.type.assign(n, 1);
    p.radius.resize(n);
    p.mass.assign(n, 0.0);
    p.position.resize(3 * n);
    p.velocity.assign(3 * n, 0.0);
    p.omega.assign(3 * n, 0.0);
    for (std::size_t i = 0; i < n; ++i)
      {
        const long   line = s.data_line + long(i);
        const double idv  = s.at(i, id);
        if (idv != std::floor(idv))
          throw InputError(path,
                           entry,
                           "line " + std::to_string(line) +
                             ": the id must be a whole number");
        p.id[i] = (long long)idv;
        if (type >= 0)
          p.type[i] = int(s.at(i, type));
        for (int d = 0; d < 3; ++d)
          {
            double x = s.at(i, pos[d]);
            if (scaled && s.columns[pos[d]].back() == 's')
              x = s.lo[d] + x * (s.hi[d] - s.lo[d]);
            p.position[3 * i + d] = x;
            if (p.has_velocity)
              p.velocity[3 * i + d] = s.at(i, v[d]);
            if (p.has_omega)
              p.omega[3 * i + d] = s.at(i, w[d]);
          }
        p.radius[i] = rad >= 0 ? s.at(i, rad) : 0.5 * s.at(i, dia);
        if (!(p.radius[i] > 0))
          throw InputError(path,
                           entry,
                           "line " + std::to_string(line) +
                             ": the radius must be > 0");
        if (p.has_mass)
          p.mass[i] = s.at(i, mass);
        if (glued >= 0)
          p.glued[i] = s.at(i, glued) != 0;
      }
    return p;
  }

} // namespace shearband::lammps
