// The parameter layer (see parameters.h). The only translation unit of the
// project's common code that includes deal.II, and only its ParameterHandler.
//
// How a scene is read:
//  1. a ParameterHandler is declared from the table below (one row per field
//     of struct Scene; the defaults are those of a default-constructed Scene);
//  2. the scene file is scanned line by line by our own reader (subsection /
//     end / set / include, '#' comments, '\' continuation), which knows the
//     line number and the full path of every entry: it refuses unknown
//     entries and values that do not match the entry's pattern with a
//     one-line InputError, and only then calls ParameterHandler::set();
//  3. the --set overrides go the same way;
//  4. the values are copied into a Scene and checked as a whole.
#include "common/parameters.h"

#include <deal.II/base/parameter_handler.h>
#include <deal.II/base/patterns.h>

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <ostream>
#include <set>
#include <sstream>
#include <utility>

#include "common/contact_law.h"
#include "common/errors.h"

namespace shearband
{
  namespace
  {

    namespace P = dealii::Patterns;
    using dealii::ParameterHandler;
    namespace fs = std::filesystem;

    // ---------------------------------------------------------------------------
    // Small string helpers.

    std::string
    trim(const std::string &s)
    {
      const auto b = s.find_first_not_of(" \t\r\n\f\v");
      if (b == std::string::npos)
        return "";
      const auto e = s.find_last_not_of(" \t\r\n\f\v");
      return s.substr(b, e - b + 1);
    }

    // Leading/trailing whitespace removed, inner runs condensed to one blank
    // (as deal.II does for names).
    std::string
    condense(const std::string &s)
    {
      std::string out;
      bool        blank = false;
      for (char c : trim(s))
        {
          if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v')
            {
              blank = true;
            }
          else
            {
              if (blank && !out.empty())
                out += ' ';
              blank = false;
              out += c;
            }
        }
      return out;
    }

    std::string
    lower(std::string s)
    {
      for (char &c : s)
        c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      return s;
    }

    // The shortest text that reads back as exactly V ("0.0147", "360",
    // "1e-05").
    std::string
    fmt(double v)
    {
      char       buf[64];
      const auto r = std::to_chars(buf, buf + sizeof buf, v);
      return std::string(buf, r.ptr);
    }

    // A computed value for a message, to 3 significant digits.
    std::string
    approx(double v)
    {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.3g", v);
      return buf;
    }

    // A value quoted for a message, shortened and kept on one line.
    std::string
    quote(const std::string &v)
    {
      std::string s = v.size() > 60 ? v.substr(0, 57) + "..." : v;
      for (char &c : s)
        if (c == '\n' || c == '\r')
          c = ' ';
      return "'" + s + "'";
    }

    // Parses a real number the way deal.II's Patterns::Double and get_double do
    // (std::istream >> double, whole string), and refuses inf/nan.
    bool
    parse_real(const std::string &text, double &value)
    {
      const std::string t = trim(text);
      if (t.empty())
        return false;
      std::istringstream in(t);
      in >> value;
      return !in.fail() && in.eof() && std::isfinite(value);
    }

    bool
    parse_int(const std::string &text, long long &value)
    {
      const std::string t = trim(text);
      if (t.empty())
        return false;
      std::istringstream in(t);
      in >> value;
      return !in.fail() && in.eof();
    }

    std::vector<std::string>
    split(const std::string &s, char sep)
    {
      std::vector<std::string> parts;
      std::string              cur;
      for (char c : s)
        {
          if (c == sep)
            {
              parts.push_back(cur);
              cur.clear();
            }
          else
            {
              cur += c;
            }
        }
      parts.push_back(cur);
      return parts;
    }

    std::string
    join(const std::vector<std::string> &parts, const std::string &sep)
    {
      std::string s;
      for (std::size_t i = 0; i < parts.size(); ++i)
        s += (i ? sep : "") + parts[i];
      return s;
    }

    // ---------------------------------------------------------------------------
    // Patterns. deal.II's Patterns::Double and Patterns::Integer have closed
    // bounds only and describe themselves as "... <= MAX_DOUBLE"; these say the
    // range in words and allow open ends ("a radius > 0").

    class RealRange : public P::PatternBase
    {
    public:
      static constexpr double inf = std::numeric_limits<double>::infinity();
      RealRange(double lo, bool lo_open, double hi, bool hi_open)
        : lo_(lo)
        , hi_(hi)
        , lo_open_(lo_open)
        , hi_open_(hi_open)
      {}

      bool
      match(const std::string &s) const override
      {
        double v;
        if (!parse_real(s, v))
          return false;
        if (lo_open_ ? !(v > lo_) : !(v >= lo_))
          return false;
        if (hi_open_ ? !(v < hi_) : !(v <= hi_))
          return false;
        return true;
      }
      std::string
      description(const OutputStyle) const override
      {
        const bool has_lo = lo_ > -inf, has_hi = hi_ < inf;
        if (!has_lo && !has_hi)
          return "a real number";
        std::string s = "a real number v with ";
        if (has_lo)
          s += fmt(lo_) + (lo_open_ ? " < " : " <= ");
        s += "v";
        if (has_hi)
          s += (hi_open_ ? " < " : " <= ") + fmt(hi_);
        return s;
      }
      std::unique_ptr<P::PatternBase>
      clone() const override
      {
        return std::make_unique<RealRange>(*this);
      }

    private:
      double lo_, hi_;
      bool   lo_open_, hi_open_;
    };

    class IntRange : public P::PatternBase
    {
    public:
      static constexpr long long none = std::numeric_limits<long long>::max();
      IntRange(long long lo, long long hi)
        : lo_(lo)
        , hi_(hi)
      {}

      bool
      match(const std::string &s) const override
      {
        long long v;
        return parse_int(s, v) && v >= lo_ && v <= hi_;
      }
      std::string
      description(const OutputStyle) const override
      {
        if (hi_ == none)
          return "an integer n with n >= " + std::to_string(lo_);
        return "an integer n with " + std::to_string(lo_) +
               " <= n <= " + std::to_string(hi_);
      }
      std::unique_ptr<P::PatternBase>
      clone() const override
      {
        return std::make_unique<IntRange>(*this);
      }

    private:
      long long lo_, hi_;
    };

    RealRange
    positive()
    {
      return {0, true, RealRange::inf, false};
    }
    RealRange
    non_negative()
    {
      return {0, false, RealRange::inf, false};
    }
    RealRange
    any_real()
    {
      return {-RealRange::inf, false, RealRange::inf, false};
    }
    RealRange
    closed(double a, double b)
    {
      return {a, false, b, false};
    }
    RealRange
    open_closed(double a, double b)
    {
      return {a, true, b, false};
    }

    // ---------------------------------------------------------------------------
    // The table: one row per parameter.

    struct Param
    {
      std::string                           path; // "geometry/inner radius"
      std::shared_ptr<const P::PatternBase> pattern;
      std::string                           allowed; // the pattern in words
      std::string doc; // ends with the unit in brackets
      std::function<std::string(const Scene &)> get;
      std::function<void(Scene &, const std::string &)>
        set; // value already matched
    };

// Accessors: S(geometry.inner_radius) is a function Scene& -> field&.
#define S(field)          \
  [](Scene & s) -> auto & \
  {                       \
    return s.field;       \
  }

    template <class Acc>
    Param
    real(std::string path, Acc acc, RealRange range, std::string doc)
    {
      Param p;
      p.path    = std::move(path);
      p.allowed = range.description(P::PatternBase::Text);
      p.pattern = std::make_shared<RealRange>(range);
      p.doc     = std::move(doc);
      p.get     = [acc](const Scene &s) {
        return fmt(acc(const_cast<Scene &>(s)));
      };
      p.set = [acc](Scene &s, const std::string &v) {
        double x = 0;
        parse_real(v, x);
        acc(s) = x;
      };
      return p;
    }

    template <class Acc>
    Param
    integer(std::string path,
            Acc         acc,
            long long   lo,
            long long   hi,
            std::string doc)
    {
      Param p;
      p.path = std::move(path);
      IntRange range(lo, hi);
      p.allowed = range.description(P::PatternBase::Text);
      p.pattern = std::make_shared<IntRange>(range);
      p.doc     = std::move(doc);
      p.get     = [acc](const Scene &s) {
        return std::to_string(acc(const_cast<Scene &>(s)));
      };
      p.set = [acc](Scene &s, const std::string &v) {
        long long x = 0;
        parse_int(v, x);
        using T = std::decay_t<decltype(acc(s))>;
        acc(s)  = static_cast<T>(x);
      };
      return p;
    }

    template <class Acc>
    Param
    boolean(std::string path, Acc acc, std::string doc)
    {
      Param p;
      p.path    = std::move(path);
      p.pattern = std::make_shared<P::Bool>();
      p.allowed = "true or false";
      p.doc     = std::move(doc);
      p.get     = [acc](const Scene &s) {
        return std::string(acc(const_cast<Scene &>(s)) ? "true" : "false");
      };
      p.set = [acc](Scene &s, const std::string &v) {
        const std::string t = lower(trim(v));
        acc(s)              = (t == "true" || t == "yes");
      };
      return p;
    }

    template <class E, class Acc>
    Param
    selection(std::string                            path,
              Acc                                    acc,
              std::vector<std::pair<std::string, E>> choices,
              std::string                            doc)
    {
      Param p;
      p.path = std::move(path);
      std::vector<std::string> names;
      for (const auto &c : choices)
        names.push_back(c.first);
      p.pattern = std::make_shared<P::Selection>(join(names, "|"));
      p.allowed = "one of " + join(names, ", ");
      p.doc     = std::move(doc);
      p.get     = [acc, choices](const Scene &s) {
        const E e = acc(const_cast<Scene &>(s));
        for (const auto &c : choices)
          if (c.second == e)
            return c.first;
        return std::string("?");
      };
      p.set = [acc, choices](Scene &s, const std::string &v) {
        for (const auto &c : choices)
          if (c.first == trim(v))
            acc(s) = c.second;
      };
      return p;
    }

    template <class Acc>
    Param
    text(std::string path, Acc acc, std::string doc, bool input_file)
    {
      Param p;
      p.path = std::move(path);
      if (input_file)
        {
          p.pattern = std::make_shared<P::FileName>(P::FileName::input);
          p.allowed = "a file name, or empty";
        }
      else
        {
          p.pattern = std::make_shared<P::Anything>();
          p.allowed = "any text, or empty";
        }
      p.doc = std::move(doc);
      p.get = [acc](const Scene &s) { return acc(const_cast<Scene &>(s)); };
      p.set = [acc](Scene &s, const std::string &v) { acc(s) = trim(v); };
      return p;
    }

    Param
    box_size()
    {
      Param p;
      p.path    = "geometry/box size";
      p.pattern = std::make_shared<P::List>(positive(), 2, 2, ",");
      p.allowed = "two real numbers > 0 separated by a comma, \"Lx, Ly\"";
      p.doc =
        "Periodic lengths Lx, Ly of the box in x and y (geometry/type = box) [m]";
      p.get = [](const Scene &s) {
        return fmt(s.geometry.box_lx) + ", " + fmt(s.geometry.box_ly);
      };
      p.set = [](Scene &s, const std::string &v) {
        const auto parts = split(v, ',');
        parse_real(parts.at(0), s.geometry.box_lx);
        parse_real(parts.at(1), s.geometry.box_ly);
      };
      return p;
    }

    // continuum/fallback order: a comma-separated list of continuation,
    // sequencing, picard (each at most once), the strategies tried in turn when
    // the first solve stalls.
    Param
    fallback_order()
    {
      Param p;
      p.path    = "continuum/fallback order";
      p.pattern = std::make_shared<P::List>(
        P::Selection("continuation|sequencing|picard"), 0, 3, ",");
      p.allowed =
        "a comma-separated list of continuation, sequencing, picard (each at most once), or empty";
      p.doc =
        "Strategies tried in turn when the first solve (continuum/nonlinear solver) stalls: "
        "continuation (in the rate exponent and the strain-rate regularisation), sequencing "
        "(mesh sequencing: solve on the coarse mesh, then Newton on each finer level from the "
        "interpolated solution) and picard (Picard from the linear start, then Newton); empty = "
        "none, a stall is an error [-]";
      p.get = [](const Scene &s) { return s.continuum.fallback_order; };
      p.set = [](Scene &s, const std::string &v) {
        s.continuum.fallback_order = trim(v);
      };
      return p;
    }

    std::vector<Param>
    make_table()
    {
      std::vector<Param> t;
      // ---- geometry
      t.push_back(selection<GeometryType>(
        "geometry/type",
        S(geometry.type),
        {{"split_bottom", GeometryType::split_bottom},
         {"couette", GeometryType::couette},
         {"box", GeometryType::box}},
        "Cell: split_bottom (ring cell with a bottom split at the split radius; the outer "
        "cylinder and the bottom ring outside the split rotate), couette (annular cell, the "
        "outer cylinder rotates, no split), box (periodic in x and y, flat wall at z = 0) [-]"));
      t.push_back(real("geometry/inner radius",
                       S(geometry.inner_radius),
                       positive(),
                       "Radius R_i of the inner cylinder, at rest [m]"));
      t.push_back(real(
        "geometry/split radius",
        S(geometry.split_radius),
        positive(),
        "Radius R_s where the bottom is split (split_bottom): the disk inside is at "
        "rest, the ring outside rotates with the outer cylinder [m]"));
      t.push_back(real("geometry/outer radius",
                       S(geometry.outer_radius),
                       positive(),
                       "Radius R_o of the outer, rotating cylinder [m]"));
      t.push_back(real(
        "geometry/fill height",
        S(geometry.fill_height),
        positive(),
        "Height H of the granular layer; sets the number of particles when "
        "particles/number is 0 [m]"));
      t.push_back(real(
        "geometry/sector angle",
        S(geometry.sector_angle),
        open_closed(0, 360),
        "Opening angle of the simulated sector of the ring, rotationally periodic; "
        "360 = the full ring [degrees]"));
      t.push_back(box_size());
      t.push_back(selection<BottomType>(
        "geometry/bottom",
        S(geometry.bottom),
        {{"split", BottomType::split},
         {"rough", BottomType::rough},
         {"free", BottomType::free}},
        "Bottom: split (split_bottom only: at rest inside the split radius, rotating outside), "
        "rough (at rest, roughened by glued particles), free (traction free) [-]"));
      t.push_back(real(
        "geometry/wall coverage",
        S(geometry.wall_coverage),
        closed(0, 1),
        "Area fraction of the walls covered by glued particles that roughen "
        "them [-]"));
      // ---- particles
      t.push_back(
        integer("particles/number",
                S(particles.number),
                0,
                IntRange::none,
                "Number of mobile particles; 0 = as many as fill geometry/fill "
                "height [-]"));
      t.push_back(real(
        "particles/mean radius",
        S(particles.mean_radius),
        positive(),
        "Mean particle radius a (d = 2a is the length unit of averaging and "
        "skin) [m]"));
      t.push_back(real(
        "particles/radius min",
        S(particles.radius_min),
        positive(),
        "Smallest particle radius; the contact of two such particles must not be "
        "overdamped [m]"));
      t.push_back(real("particles/radius max",
                       S(particles.radius_max),
                       positive(),
                       "Largest particle radius [m]"));
      t.push_back(real("particles/density",
                       S(particles.density),
                       positive(),
                       "Material density rho_p of the particles [kg/m^3]"));
      t.push_back(text(
        "particles/initial file",
        S(particles.initial_file),
        "LAMMPS text dump to start from, plain or gzip, its last snapshot "
        "('ITEM: ATOMS' in any column order with id, x y z (or xu yu zu, xs ys zs), "
        "radius or diameter, optionally vx vy vz), relative to the working "
        "directory; empty = generate the particles and let them settle [path]",
        true));
      t.push_back(real(
        "particles/settle energy fraction",
        S(particles.settle_energy_fraction),
        positive(),
        "Settling ends when the kinetic energy per particle falls below this "
        "fraction of m g d of a mean particle [-]"));
      t.push_back(
        real("particles/settle max time",
             S(particles.settle_max_time),
             positive(),
             "Longest simulated settling time before shearing starts [s]"));
      // ---- contact
      t.push_back(real(
        "contact/normal stiffness",
        S(contact.normal_stiffness),
        positive(),
        "Normal spring stiffness k of the linear spring-dashpot contact [N/m]"));
      t.push_back(real(
        "contact/normal damping",
        S(contact.normal_damping),
        non_negative(),
        "Normal viscous damping gamma_n; must leave the contact of two smallest "
        "particles underdamped [kg/s]"));
      t.push_back(real(
        "contact/friction",
        S(contact.friction),
        non_negative(),
        "Coulomb friction coefficient mu; 0 = frictionless (no tangential springs, "
        "no rotations) [-]"));
      t.push_back(real(
        "contact/tangential stiffness",
        S(contact.tangential_stiffness),
        non_negative(),
        "Tangential spring stiffness k_t (used only with friction > 0); 0 = 2/7 of "
        "contact/normal stiffness [N/m]"));
      t.push_back(real(
        "contact/tangential damping",
        S(contact.tangential_damping),
        non_negative(),
        "Tangential viscous damping gamma_t (used only with friction > 0) [kg/s]"));
      // ---- drive
      t.push_back(real(
        "drive/rotation rate",
        S(drive.rotation_rate),
        any_real(),
        "Rotation frequency f_o of the outer cylinder and the outer bottom ring; "
        "Omega = 2 pi f_o [1/s]"));
      // ---- dem
      t.push_back(real(
        "dem/time step",
        S(dem.time_step),
        non_negative(),
        "Time step; 0 = t_c/50 with t_c the contact duration of two particles of "
        "the mean radius; more than t_c/10 is refused [s]"));
      t.push_back(real("dem/end time",
                       S(dem.end_time),
                       non_negative(),
                       "Simulated shearing time after the preparation [s]"));
      t.push_back(real("dem/gravity",
                       S(dem.gravity),
                       non_negative(),
                       "Gravitational acceleration, along -z [m/s^2]"));
      t.push_back(real(
        "dem/checkpoint interval",
        S(dem.checkpoint_interval),
        non_negative(),
        "Simulated time between checkpoints (the whole state, for --resume); 0 = "
        "only at the end [s]"));
      t.push_back(real(
        "dem/snapshot interval",
        S(dem.snapshot_interval),
        non_negative(),
        "Simulated time between particle snapshots (the input of averaging); 0 = "
        "none [s]"));
      t.push_back(real(
        "dem/vtu interval",
        S(dem.vtu_interval),
        non_negative(),
        "Simulated time between VTU files for visualisation; 0 = none [s]"));
      t.push_back(integer(
        "dem/seed",
        S(dem.seed),
        0,
        IntRange::none,
        "Seed of the random number generator (particle generation) [-]"));
      t.push_back(integer(
        "dem/threads",
        S(dem.threads),
        1,
        4096,
        "Threads of the DEM engine; the command line's --threads overrides "
        "it [-]"));
      t.push_back(
        real("dem/skin",
             S(dem.skin),
             non_negative(),
             "Verlet skin of the neighbour lists; 0 = 0.1 mean diameter [m]"));
      t.push_back(real(
        "dem/overlap limit",
        S(dem.overlap_limit),
        open_closed(0, 1),
        "An overlap above this fraction of the smaller radius stops the run "
        "(time step too large or stiffness too small for the load) [-]"));
      t.push_back(
        integer("dem/sort interval",
                S(dem.sort_interval),
                1,
                IntRange::none,
                "Time steps between re-sorting the particles by cell [steps]"));
      t.push_back(selection<LoadBalance>(
        "dem/load balance",
        S(dem.load_balance),
        {{"fixed", LoadBalance::fixed}, {"adaptive", LoadBalance::adaptive}},
        "How the threads share the particles: fixed (by counted work, set at each list build; runs with "
        "the same thread count are bitwise identical) or adaptive (each list build moves work towards "
        "the threads that ran faster since the last one, for cores of unequal speed, as on shared "
        "virtual machines; runs agree to round-off only) [-]"));
      t.push_back(real("dem/progress interval",
                       S(dem.progress_interval),
                       positive(),
                       "Wall-clock time between progress lines [s]"));
      // ---- averaging
      t.push_back(boolean(
        "averaging/enabled",
        S(averaging.enabled),
        "Whether the DEM run computes the averaged continuum fields [-]"));
      t.push_back(real(
        "averaging/start time",
        S(averaging.start_time),
        non_negative(),
        "Simulated time from which snapshots are averaged (until dem/end time) [s]"));
      t.push_back(selection<AveragingKernel>(
        "averaging/kernel",
        S(averaging.kernel),
        {{"bins", AveragingKernel::bins},
         {"gaussian", AveragingKernel::gaussian}},
        "Averaging kernel: bins (toroidal bins of averaging/dr x averaging/dz) or gaussian "
        "(coarse-graining kernel of averaging/width on a grid of that spacing) [-]"));
      t.push_back(real("averaging/dr",
                       S(averaging.dr),
                       positive(),
                       "Radial bin size or grid spacing (x for the box) [m]"));
      t.push_back(real("averaging/dz",
                       S(averaging.dz),
                       positive(),
                       "Vertical bin size or grid spacing [m]"));
      t.push_back(real(
        "averaging/width",
        S(averaging.width),
        positive(),
        "Width w of the Gaussian kernel (results should plateau for d/4 <= w <= "
        "d) [m]"));
      t.push_back(real(
        "averaging/sample interval",
        S(averaging.sample_interval),
        positive(),
        "Simulated time between the samples that shearband dem adds to the fields while "
        "it runs (from averaging/start time on; no snapshots needed) [s]"));
      t.push_back(real(
        "averaging/block interval",
        S(averaging.block_interval),
        non_negative(),
        "Samples within this much simulated time form one block; standard errors are "
        "the spread of the block means, so make it longer than the correlation time "
        "(0 = every sample its own block) [s]"));
      t.push_back(real(
        "averaging/window interval",
        S(averaging.window_interval),
        non_negative(),
        "When > 0, shearband dem also writes the fields of successive time windows of "
        "this length from the start of the shear (the start-up transient that "
        "calibrates the evolution law) to /windows in fields.h5; 0 = none [s]"));
      // ---- calibration
      t.push_back(real(
        "calibration/wall distance",
        S(calibration.wall_distance),
        non_negative(),
        "Bins closer than this to the inner or outer wall are left out of the "
        "calibration [mean particle diameters]"));
      t.push_back(real(
        "calibration/surface distance",
        S(calibration.surface_distance),
        non_negative(),
        "Bins closer than this below the fill height are left out of the calibration "
        "[mean particle diameters]"));
      t.push_back(real(
        "calibration/min samples",
        S(calibration.min_samples),
        non_negative(),
        "Bins with fewer particle-samples are left out of the calibration [-]"));
      t.push_back(real(
        "calibration/flowing fraction",
        S(calibration.flowing_fraction),
        RealRange(0, true, 1, false),
        "The rate-independent law mu = mu_max(p) is fitted to the flowing bins only (its "
        "yield value): those whose strain rate exceeds this fraction of the band's, the "
        "95th percentile of the selected bins' strain rates [-]"));
      t.push_back(real(
        "calibration/flow stderr floor",
        S(calibration.flow_stderr_floor),
        RealRange(0, true, 1, false),
        "Calibration on the flow (shearband calibrate --flow): the standard error of "
        "omega/Omega in a bin is raised to at least this value, so that bins at rest or "
        "turning rigidly (block errors near 0) do not outweigh the band [-]"));
      t.push_back(integer(
        "calibration/flow max iterations",
        S(calibration.flow_max_iterations),
        1,
        1000,
        "Calibration on the flow: Levenberg-Marquardt iterations per law family (each "
        "one or more finite-element solves) before the fit is reported as failed [-]"));
      // ---- continuum
      t.push_back(integer("continuum/degree",
                          S(continuum.degree),
                          1,
                          8,
                          "Polynomial degree of the finite elements [-]"));
      t.push_back(integer("continuum/refinements",
                          S(continuum.refinements),
                          0,
                          15,
                          "Global refinements of the coarse mesh [-]"));
      t.push_back(integer(
        "continuum/convergence refinements",
        S(continuum.convergence_refinements),
        0,
        8,
        "shearband run: the cost-against-error study solves the best law on 1..this many "
        "refinements with Q1 and Q2 (a degree's sequence stops after a solve of more than "
        "5 s); 0 = no study [-]"));
      t.push_back(selection<PressureModel>(
        "continuum/pressure",
        S(continuum.pressure),
        {{"lithostatic", PressureModel::lithostatic},
         {"dem", PressureModel::dem},
         {"constant", PressureModel::constant}},
        "Pressure field: lithostatic (rho_b g (H - z)), dem (the DEM's p(r, z)) or constant "
        "(continuum/constant pressure) [-]"));
      t.push_back(real("continuum/constant pressure",
                       S(continuum.constant_pressure),
                       positive(),
                       "Pressure when continuum/pressure = constant [Pa]"));
      t.push_back(real(
        "continuum/bulk density",
        S(continuum.bulk_density),
        non_negative(),
        "Bulk density rho_b of the lithostatic pressure; 0 = from the DEM fields, "
        "or volume fraction times particles/density [kg/m^3]"));
      t.push_back(real(
        "continuum/strain rate regularisation",
        S(continuum.regularisation),
        non_negative(),
        "Regularisation gamma_dot_eps of the strain rate, gamma_dot = sqrt((r |grad "
        "omega| / 2)^2 + gamma_dot_eps^2) (the rate-independent limit needs it); 0 = "
        "1e-3 Omega [1/s]"));
      t.push_back(real(
        "continuum/tolerance",
        S(continuum.tolerance),
        open_closed(0, 1e-2),
        "Newton converges when a full step changes omega by less than this times "
        "Omega [-]"));
      t.push_back(integer(
        "continuum/max newton iterations",
        S(continuum.max_newton_iterations),
        1,
        1000,
        "Newton iterations per solve before continuation (in the rate exponent "
        "and the regularisation) and Picard take over [-]"));
      t.push_back(real(
        "continuum/coarse cell size",
        S(continuum.coarse_cell_size),
        non_negative(),
        "Size of the coarse mesh cells before continuum/refinements; 0 = min(H, "
        "R_s - R_i, R_o - R_s) (R_o - R_i for couette) [m]"));
      t.push_back(integer(
        "continuum/adaptive cycles",
        S(continuum.adaptive_cycles),
        0,
        20,
        "Adaptive refinement cycles (Kelly indicator: around the slit and the "
        "band) after the solve on the uniformly refined mesh; 0 = uniform only [-]"));
      t.push_back(
        real("continuum/refine fraction",
             S(continuum.refine_fraction),
             open_closed(0, 1),
             "Fraction of the cells refined in each adaptive cycle [-]"));
      t.push_back(text(
        "continuum/mesh file",
        S(continuum.mesh_file),
        "Gmsh .msh coarse mesh of quadrilaterals in (r, z) for other geometries; the "
        "physical tags of its boundary lines are the boundary ids: 0 = at rest "
        "(omega = 0), 1 = rotating (omega = Omega), 2 = traction free (untagged = 0); "
        "empty = the built-in rectangle of the geometry [path]",
        true));
      t.push_back(text(
        "continuum/pressure file",
        S(continuum.pressure_file),
        "fields.h5 whose /fields/pressure is used when continuum/pressure = dem "
        "(bilinear between bin centres); empty = fields.h5 in the output directory "
        "[path]",
        false));
      t.push_back(selection<NonlinearSolver>(
        "continuum/nonlinear solver",
        S(continuum.nonlinear_solver),
        {{"newton", NonlinearSolver::newton},
         {"kinsol", NonlinearSolver::kinsol}},
        "First solve of the local-law problem: newton (ours: direct solve, Armijo line search "
        "on the dissipation) or kinsol (SUNDIALS KINSOL with its line search on |F|, on the same "
        "residual and Newton matrix; its result is accepted only when our own check passes: the "
        "Newton correction at it is below continuum/tolerance x Omega; otherwise the fallbacks "
        "run) [-]"));
      t.push_back(fallback_order());
      // ---- output
      t.push_back(text(
        "output/directory",
        S(output_directory),
        "Output directory of the run; empty = runs/<scene name>/; the command "
        "line's -o overrides it [path]",
        false));
      t.push_back(text(
        "output/size study sectors",
        S(size_study_sectors),
        "shearband run: also runs the DEM of this scene at these sector angles "
        "(comma-separated, degrees; the same physics with more or fewer particles) "
        "into DIR/size/sector_ANGLE, for the report's DEM cost against the statistical "
        "error of the band; empty = none [degrees]",
        false));
      return t;
    }
#undef S

    const std::vector<Param> &
    table()
    {
      static const std::vector<Param> t = make_table();
      return t;
    }

    const Param *
    find_param(const std::string &path)
    {
      static const std::map<std::string, const Param *> index = [] {
        std::map<std::string, const Param *> m;
        for (const auto &p : table())
          m[p.path] = &p;
        return m;
      }();
      const auto it = index.find(path);
      return it == index.end() ? nullptr : it->second;
    }

    std::pair<std::string, std::string>
    split_path(const std::string &path)
    {
      const auto k = path.rfind('/');
      if (k == std::string::npos)
        return {"", path};
      return {path.substr(0, k), path.substr(k + 1)};
    }

    // The subsection paths in declaration order ("geometry", "particles", ...),
    // including intermediate levels.
    const std::vector<std::string> &
    subsections()
    {
      static const std::vector<std::string> s = [] {
        std::vector<std::string> out;
        for (const auto &p : table())
          {
            const auto  parts = split(p.path, '/');
            std::string prefix;
            for (std::size_t i = 0; i + 1 < parts.size(); ++i)
              {
                prefix += (i ? "/" : "") + parts[i];
                if (std::find(out.begin(), out.end(), prefix) == out.end())
                  out.push_back(prefix);
              }
          }
        return out;
      }();
      return s;
    }

    bool
    is_subsection(const std::string &path)
    {
      const auto &s = subsections();
      return std::find(s.begin(), s.end(), path) != s.end();
    }

    // What is known inside subsection SECTION ("" = top level), for messages.
    std::string
    known_in(const std::string &section)
    {
      std::vector<std::string> subs, entries;
      for (const auto &s : subsections())
        {
          const auto [parent, name] = split_path(s);
          if (parent == section)
            subs.push_back(name);
        }
      for (const auto &p : table())
        {
          const auto [parent, name] = split_path(p.path);
          if (parent == section)
            entries.push_back(name);
        }
      std::string where =
        section.empty() ? "at the top level" : "in '" + section + "'";
      std::string s;
      if (!subs.empty())
        s += "subsections " + where + ": " + join(subs, ", ");
      if (!entries.empty())
        s += (s.empty() ? "entries " + where + ": " : "; entries: ") +
             join(entries, ", ");
      return s;
    }

    std::string
    unknown_message(const std::string &path, bool as_subsection)
    {
      const auto [section, name] = split_path(path);
      if (!section.empty() && !is_subsection(section))
        {
          // Name the outermost unknown subsection.
          const auto  parts = split(section, '/');
          std::string known, prefix;
          for (const auto &part : parts)
            {
              prefix = known.empty() ? part : known + "/" + part;
              if (!is_subsection(prefix))
                break;
              known = prefix;
            }
          return "unknown subsection '" + prefix + "'; " + known_in(known);
        }
      if (as_subsection)
        return "unknown subsection; " + known_in(section);
      if (is_subsection(path))
        return "is a subsection, not an entry; " + known_in(path);
      return "unknown entry; " + known_in(section);
    }

    std::string
    mismatch_message(const Param &p, const std::string &value)
    {
      const auto        b = p.doc.rfind('[');
      const std::string unit =
        b == std::string::npos ? "" : " " + p.doc.substr(b);
      return quote(value) + " is not allowed: expected " + p.allowed + unit;
    }

    // ---------------------------------------------------------------------------
    // The ParameterHandler built from the table.

    void
    declare(ParameterHandler &prm)
    {
      const Scene defaults;
      for (const auto &p : table())
        {
          const auto parts = split(p.path, '/');
          for (std::size_t i = 0; i + 1 < parts.size(); ++i)
            prm.enter_subsection(parts[i]);
          prm.declare_entry(parts.back(), p.get(defaults), *p.pattern, p.doc);
          for (std::size_t i = 0; i + 1 < parts.size(); ++i)
            prm.leave_subsection();
        }
    }

    void
    prm_set(ParameterHandler  &prm,
            const std::string &path,
            const std::string &value)
    {
      const auto parts = split(path, '/');
      for (std::size_t i = 0; i + 1 < parts.size(); ++i)
        prm.enter_subsection(parts[i]);
      prm.set(parts.back(), value);
      for (std::size_t i = 0; i + 1 < parts.size(); ++i)
        prm.leave_subsection();
    }

    std::string
    prm_get(ParameterHandler &prm, const std::string &path)
    {
      const auto parts = split(path, '/');
      for (std::size_t i = 0; i + 1 < parts.size(); ++i)
        prm.enter_subsection(parts[i]);
      std::string v = prm.get(parts.back());
      for (std::size_t i = 0; i + 1 < parts.size(); ++i)
        prm.leave_subsection();
      return v;
    }

    std::string
    print_short(const ParameterHandler &prm)
    {
      std::ostringstream out;
      prm.print_parameters(out,
                           ParameterHandler::OutputStyle(
                             ParameterHandler::ShortPRM |
                             ParameterHandler::KeepDeclarationOrder));
      return out.str();
    }

    // ---------------------------------------------------------------------------
    // Reading.

    struct Reader
    {
      ParameterHandler prm;
      std::map<std::string, std::string>
          origin; // path -> "file:line" or "--set"
      int include_depth = 0;

      Reader()
      {
        declare(prm);
      }

      // Checks PATH and VALUE, then sets it; WHERE names the source in
      // messages.
      void
      assign(const std::string &path,
             const std::string &value,
             const std::string &where)
      {
        const Param *p = find_param(path);
        if (!p)
          throw InputError(where, path, unknown_message(path, false));
        if (!p->pattern->match(value))
          throw InputError(where, path, mismatch_message(*p, value));
        try
          {
            prm_set(prm, path, value);
          }
        catch (const std::exception &)
          {
            // Cannot happen (the pattern matched); keep the message to one line
            // anyway.
            throw InputError(where, path, mismatch_message(*p, value));
          }
        origin[path] = where;
      }

      void
      read_prm(const std::string        &text,
               const std::string        &file,
               std::vector<std::string> &stack);
      void
      read_json(const std::string &text, const std::string &file);
      void
      read_text(const std::string &text, const std::string &file)
      {
        if (lower(fs::path(file).extension().string()) == ".json")
          {
            read_json(text, file);
          }
        else
          {
            std::vector<std::string> stack;
            read_prm(text, file, stack);
          }
      }
    };

    std::string
    read_file(const std::string &file,
              const std::string &where,
              const std::string &entry,
              const std::string &what)
    {
      std::error_code ec;
      if (!fs::exists(file, ec))
        throw InputError(where,
                         entry,
                         what + " " + quote(file) + " does not exist");
      if (fs::is_directory(file, ec))
        throw InputError(where,
                         entry,
                         what + " " + quote(file) +
                           " is a directory, not a file");
      std::ifstream in(file, std::ios::binary);
      if (!in)
        throw InputError(where,
                         entry,
                         what + " " + quote(file) +
                           " cannot be read: " + std::strerror(errno));
      std::ostringstream s;
      s << in.rdbuf();
      if (in.bad())
        throw InputError(where,
                         entry,
                         what + " " + quote(file) + " cannot be read");
      return s.str();
    }

    void
    Reader::read_prm(const std::string        &text,
                     const std::string        &file,
                     std::vector<std::string> &stack)
    {
      const std::size_t base_depth = stack.size();
      std::vector<int>
        opened_at; // line numbers of the subsections opened in this file
      std::istringstream in(text);
      std::string        raw, line;
      int                n = 0, start = 0;
      bool               continued = false;

      auto where   = [&](int ln) { return file + ":" + std::to_string(ln); };
      auto section = [&] { return join(stack, "/"); };
      auto path_of = [&](const std::string &name) {
        return stack.empty() ? name : section() + "/" + name;
      };

      auto handle = [&](const std::string &logical, int ln) {
        std::string l    = logical;
        const auto  hash = l.find('#');
        if (hash != std::string::npos)
          l = l.substr(0, hash);
        l = trim(l);
        if (l.empty())
          return;
        const auto        sp      = l.find_first_of(" \t");
        const std::string keyword = lower(l.substr(0, sp));
        const std::string rest =
          sp == std::string::npos ? "" : trim(l.substr(sp));

        if (keyword == "subsection")
          {
            const std::string name = condense(rest);
            if (name.empty())
              throw InputError(where(ln),
                               section(),
                               "'subsection' needs a name: 'subsection NAME'");
            const std::string path = path_of(name);
            if (!is_subsection(path))
              throw InputError(where(ln), path, unknown_message(path, true));
            stack.push_back(name);
            opened_at.push_back(ln);
          }
        else if (keyword == "end")
          {
            if (!rest.empty())
              throw InputError(where(ln),
                               section(),
                               "unexpected text " + quote(rest) +
                                 " after 'end'");
            if (stack.size() <= base_depth)
              throw InputError(where(ln),
                               section(),
                               "'end' without a matching 'subsection'");
            stack.pop_back();
            opened_at.pop_back();
          }
        else if (keyword == "set")
          {
            const auto eq = rest.find('=');
            if (eq == std::string::npos)
              {
                // Name the entry if the line starts with a known one ("set time
                // step 1e-5").
                std::string       entry = section();
                const std::string words = condense(rest);
                std::size_t       best  = 0;
                for (const auto &p : table())
                  {
                    const auto [parent, name] = split_path(p.path);
                    if (parent == section() && name.size() > best &&
                        words.rfind(name, 0) == 0 &&
                        (words.size() == name.size() ||
                         words[name.size()] == ' '))
                      {
                        entry = p.path;
                        best  = name.size();
                      }
                  }
                throw InputError(where(ln),
                                 entry,
                                 "malformed line " + quote(l) +
                                   ", expected 'set NAME = VALUE'");
              }
            const std::string name = condense(rest.substr(0, eq));
            if (name.empty())
              throw InputError(where(ln),
                               section(),
                               "malformed line, expected 'set NAME = VALUE'");
            assign(path_of(name), trim(rest.substr(eq + 1)), where(ln));
          }
        else if (keyword == "include")
          {
            if (rest.empty())
              throw InputError(where(ln),
                               section(),
                               "'include' needs a file name: 'include FILE'");
            if (include_depth >= 16)
              throw InputError(where(ln),
                               section(),
                               "includes nested more than 16 deep");
            // As in deal.II: relative to the working directory; failing that,
            // to the directory of the including file.
            std::string     target = rest;
            std::error_code ec;
            if (!fs::exists(target, ec) && fs::path(rest).is_relative())
              {
                const fs::path alt = fs::path(file).parent_path() / rest;
                if (fs::exists(alt, ec))
                  target = alt.string();
              }
            const std::string included =
              read_file(target, where(ln), "", "included file");
            ++include_depth;
            read_prm(included, target, stack);
            --include_depth;
          }
        else
          {
            throw InputError(
              where(ln),
              section(),
              "malformed line " + quote(l) +
                ", expected 'subsection NAME', 'end', 'set NAME = VALUE' or "
                "'include FILE'");
          }
      };

      while (std::getline(in, raw))
        {
          ++n;
          std::string t = trim(raw);
          if (!continued)
            {
              line.clear();
              start = n;
            }
          if (!t.empty() && t.back() == '\\')
            {
              line += t.substr(0, t.size() - 1);
              continued = true;
              continue;
            }
          line += t;
          continued = false;
          handle(line, start);
        }
      if (continued)
        handle(line, start);
      if (stack.size() > base_depth)
        throw InputError(where(opened_at.back()),
                         section(),
                         "subsection '" + stack.back() +
                           "' is not closed by 'end'");
    }

    void
    Reader::read_json(const std::string &text, const std::string &file)
    {
      namespace pt = boost::property_tree;
      pt::ptree tree;
      try
        {
          std::istringstream in(text);
          pt::read_json(in, tree);
        }
      catch (const pt::json_parser_error &e)
        {
          throw InputError(file + ":" + std::to_string(e.line()),
                           "",
                           "JSON syntax error: " + e.message());
        }
      // {"sub": {"entry": value}} or deal.II's {"sub": {"entry": {"value":
      // ...}}}.
      std::function<void(const pt::ptree &, const std::string &)> walk =
        [&](const pt::ptree &node, const std::string &section) {
          for (const auto &[key, child] : node)
            {
              const std::string name = condense(key);
              const std::string path =
                section.empty() ? name : section + "/" + name;
              if (name.empty())
                throw InputError(file,
                                 section,
                                 "JSON arrays are not parameters");
              if (child.empty())
                {
                  assign(path, child.data(), file);
                }
              else if (find_param(path))
                {
                  if (!child.count("value"))
                    throw InputError(
                      file,
                      path,
                      "expected a single value, or {\"value\": VALUE}");
                  assign(path, child.get<std::string>("value"), file);
                }
              else
                {
                  if (!is_subsection(path))
                    throw InputError(file, path, unknown_message(path, true));
                  walk(child, path);
                }
            }
        };
      walk(tree, "");
    }

    void
    apply_overrides(Reader &r, const std::vector<std::string> &overrides)
    {
      for (const auto &o : overrides)
        {
          const auto eq = o.find('=');
          if (eq == std::string::npos)
            throw InputError(
              "--set",
              trim(o),
              "expected PATH=VALUE with '/' between subsections, e.g. --set "
              "\"dem/time step=1e-5\"");
          std::vector<std::string> parts = split(o.substr(0, eq), '/');
          for (auto &part : parts)
            part = condense(part);
          const std::string path = join(parts, "/");
          r.assign(path, trim(o.substr(eq + 1)), "--set");
        }
    }

    Scene
    extract(Reader &r)
    {
      Scene scene;
      for (const auto &p : table())
        p.set(scene, prm_get(r.prm, p.path));
      return scene;
    }

    // ---------------------------------------------------------------------------
    // Checks of the scene as a whole. WHERE(path) names the source of a value.

    void
    check(const Scene                                           &s,
          const std::function<std::string(const std::string &)> &where)
    {
      // Each value against its pattern (for scenes built in code).
      for (const auto &p : table())
        {
          const std::string v = p.get(s);
          if (!p.pattern->match(v))
            throw InputError(where(p.path), p.path, mismatch_message(p, v));
        }
      auto fail = [&](const std::string &path, const std::string &msg) {
        throw InputError(where(path), path, msg);
      };
      const auto       &g  = s.geometry;
      const auto       &pa = s.particles;
      const auto       &c  = s.contact;
      const std::string m  = " m";

      if (g.type == GeometryType::split_bottom)
        {
          if (!(g.inner_radius < g.split_radius))
            fail("geometry/inner radius",
                 fmt(g.inner_radius) + m +
                   " is not allowed: the inner radius must be smaller than "
                   "geometry/split radius = " +
                   fmt(g.split_radius) + m);
          if (!(g.split_radius < g.outer_radius))
            fail("geometry/split radius",
                 fmt(g.split_radius) + m +
                   " is not allowed: the split radius must be smaller than "
                   "geometry/outer radius = " +
                   fmt(g.outer_radius) + m);
        }
      else if (g.type == GeometryType::couette)
        {
          if (!(g.inner_radius < g.outer_radius))
            fail("geometry/inner radius",
                 fmt(g.inner_radius) + m +
                   " is not allowed: the inner radius must be smaller than "
                   "geometry/outer radius = " +
                   fmt(g.outer_radius) + m);
          if (g.bottom == BottomType::split)
            fail(
              "geometry/bottom",
              "'split' is not allowed for geometry/type = couette (no split): use rough or free");
        }

      if (!(pa.radius_min <= pa.radius_max))
        fail("particles/radius min",
             fmt(pa.radius_min) + m +
               " is not allowed: it must not exceed particles/radius max = " +
               fmt(pa.radius_max) + m);
      if (!(pa.radius_min <= pa.mean_radius && pa.mean_radius <= pa.radius_max))
        fail("particles/mean radius",
             fmt(pa.mean_radius) + m +
               " is not allowed: it must lie in [particles/radius min, "
               "particles/radius max] = [" +
               fmt(pa.radius_min) + ", " + fmt(pa.radius_max) + "] m");
      if (!(g.fill_height > 2 * pa.radius_max))
        fail("geometry/fill height",
             fmt(g.fill_height) + m +
               " is not allowed: it must exceed 2 particles/radius max = " +
               approx(2 * pa.radius_max) + m);

      // A run that would average nothing is refused before it runs, not found
      // out after it.
      if (s.averaging.enabled && !(s.averaging.start_time < s.dem.end_time))
        fail(
          "averaging/start time",
          fmt(s.averaging.start_time) +
            " s is not allowed: it must be before dem/end time = " +
            fmt(s.dem.end_time) +
            " s, or the run averages nothing (set averaging/enabled = false for a run without fields)");

      // Contact duration of two smallest particles (DESIGN.md §2).
      const double t_c = shortest_contact_duration(c.normal_stiffness,
                                                   c.normal_damping,
                                                   pa.radius_min,
                                                   pa.density);
      if (!std::isfinite(t_c))
        {
          const double m_r = 0.5 * sphere_mass(pa.radius_min, pa.density);
          fail(
            "contact/normal damping",
            fmt(c.normal_damping) +
              " kg/s is not allowed: it overdamps the contact of two "
              "particles of particles/radius min (no contact duration); it must be below "
              "2 sqrt(k m_r) = " +
              approx(2 * std::sqrt(c.normal_stiffness * m_r)) + " kg/s");
        }
      const double t_ref = scene_contact_duration(c.normal_stiffness,
                                                  c.normal_damping,
                                                  pa.mean_radius,
                                                  pa.density);
      if (s.dem.time_step > t_ref / 10)
        {
          char buf[400];
          std::snprintf(
            buf,
            sizeof buf,
            "%s s is not allowed: it exceeds t_c/10 = %.3g s (t_c = %.3g s, the contact "
            "duration of two particles of particles/mean radius); allowed: 0 < time step "
            "<= %.3g s, or 0 for t_c/50 = %.3g s",
            fmt(s.dem.time_step).c_str(),
            t_ref / 10,
            t_ref,
            t_ref / 10,
            t_ref / 50);
          fail("dem/time step", buf);
        }

      // Rotational periodicity with one image on each side: a particle near the
      // inner wall must not reach across the whole sector (it would need two
      // images of one neighbour, or meet its own).
      if (g.type != GeometryType::box && g.sector_angle < 360)
        {
          const double skin   = scene_skin(s);
          const double cutoff = 2 * pa.radius_max + skin;
          const double phi    = std::min(g.sector_angle, 90.0) * M_PI / 180;
          const double across = g.inner_radius * std::sin(phi);
          if (across < cutoff)
            {
              char buf[500];
              std::snprintf(
                buf,
                sizeof buf,
                "%s degrees is not allowed: at geometry/inner radius = %s m the sector is %.3g mm across, "
                "less than the neighbour cut-off 2 particles/radius max + dem/skin = %.3g mm (a particle "
                "would meet two images of one neighbour); allowed: at least %.3g degrees for these radii, "
                "or a larger inner radius",
                fmt(g.sector_angle).c_str(),
                fmt(g.inner_radius).c_str(),
                1e3 * across,
                1e3 * cutoff,
                cutoff < g.inner_radius ?
                  std::asin(cutoff / g.inner_radius) * 180 / M_PI :
                  90.0);
              fail("geometry/sector angle", buf);
            }
        }

      for (const double angle : size_study_angles(s))
        if (!(angle > 0 && angle <= 360) || g.type == GeometryType::box)
          fail(
            "output/size study sectors",
            quote(s.size_study_sectors) +
              " is not allowed: a comma-separated list of sector angles in (0, 360] "
              "degrees, for a ring cell");

      if (!(s.averaging.dr > 0))
        fail("averaging/dr", "must be > 0 [m]");
      if (!(s.averaging.dz > 0))
        fail("averaging/dz", "must be > 0 [m]");

      if (!pa.initial_file.empty())
        {
          std::error_code    ec;
          const std::string &f       = pa.initial_file;
          const char        *problem = nullptr;
          if (!fs::exists(f, ec))
            problem = "does not exist";
          else if (fs::is_directory(f, ec))
            problem = "is a directory";
          else if (!std::ifstream(f))
            problem = "cannot be read";
          if (problem)
            fail(
              "particles/initial file",
              quote(f) + " " + problem +
                " (relative paths are taken from the working "
                "directory); allowed: a readable LAMMPS text dump, or empty to generate the "
                "particles");
        }

      // Each fallback strategy at most once (the pattern checks the names).
      std::vector<std::string> seen;
      if (!trim(s.continuum.fallback_order).empty())
        for (const auto &part : split(s.continuum.fallback_order, ','))
          {
            const std::string name = trim(part);
            if (std::find(seen.begin(), seen.end(), name) != seen.end())
              fail(
                "continuum/fallback order",
                quote(s.continuum.fallback_order) + " is not allowed: '" +
                  name +
                  "' appears twice; each of continuation, sequencing, picard at most once");
            seen.push_back(name);
          }
    }

    Scene
    finish(Reader &r, const std::string &file)
    {
      Scene scene = extract(r);
      scene.file  = file;
      scene.name  = fs::path(file).stem().string();
      scene.text  = print_short(r.prm);
      check(scene, [&](const std::string &path) {
        const auto it = r.origin.find(path);
        return it == r.origin.end() ? file : it->second;
      });
      return scene;
    }

    void
    print_wrapped(std::ostream      &out,
                  const std::string &indent,
                  const std::string &text)
    {
      const std::size_t  width = 78;
      std::istringstream words(text);
      std::string        word, line = indent + "#";
      while (words >> word)
        {
          if (line.size() + 1 + word.size() > width &&
              line.size() > indent.size() + 1)
            {
              out << line << "\n";
              line = indent + "#";
            }
          line += " " + word;
        }
      out << line << "\n";
    }

  } // namespace

  // ---------------------------------------------------------------------------
  // Public API.

  Scene
  read_scene_from_string(const std::string              &text,
                         const std::string              &file,
                         const std::vector<std::string> &overrides)
  {
    Reader r;
    r.read_text(text, file);
    apply_overrides(r, overrides);
    return finish(r, file);
  }

  Scene
  read_scene(const std::string &file, const std::vector<std::string> &overrides)
  {
    const std::string text = read_file(file, file, "", "the scene file");
    return read_scene_from_string(text, file, overrides);
  }

  void
  check_scene(const Scene &scene, const std::string &file)
  {
    const std::string f = file.empty() ? scene.file : file;
    check(scene, [&](const std::string &) { return f; });
  }

  std::vector<double>
  size_study_angles(const Scene &scene)
  {
    std::vector<double> out;
    std::stringstream   in(scene.size_study_sectors);
    std::string         item;
    while (std::getline(in, item, ','))
      {
        const auto b = item.find_first_not_of(" \t"),
                   e = item.find_last_not_of(" \t");
        if (b == std::string::npos)
          continue;
        item             = item.substr(b, e - b + 1);
        char        *end = nullptr;
        const double v   = std::strtod(item.c_str(), &end);
        out.push_back(end && *end == '\0' ? v : NAN);
      }
    return out;
  }

  std::string
  scene_to_prm(const Scene &scene)
  {
    ParameterHandler prm;
    declare(prm);
    for (const auto &p : table())
      prm_set(prm, p.path, p.get(scene));
    return print_short(prm);
  }

  std::vector<std::string>
  parameter_paths()
  {
    std::vector<std::string> paths;
    for (const auto &p : table())
      paths.push_back(p.path);
    return paths;
  }

  std::string
  parameter_value(const Scene &scene, const std::string &path)
  {
    const Param *p = find_param(path);
    if (!p)
      throw InputError("", path, unknown_message(path, false));
    return p->get(scene);
  }

  std::vector<ParameterInfo>
  parameter_info()
  {
    const Scene                defaults;
    std::vector<ParameterInfo> out;
    for (const auto &p : table())
      out.push_back({p.path, p.doc, p.allowed, p.get(defaults)});
    return out;
  }

  void
  print_parameters(std::ostream &out, const Scene *current)
  {
    const Scene defaults;
    out
      << "# shearband scene parameters (deal.II ParameterHandler format).\n"
         "# Each entry: its documentation with the unit in brackets, the values\n"
         "# allowed and its default. SI units throughout. On the command line, set\n"
         "# one with --set \"SUBSECTION/ENTRY=VALUE\", e.g. --set \"dem/time step=1e-5\".\n";
    if (current)
      out << "# Values of "
          << (current->file.empty() ? "the scene" : current->file) << ".\n";
    std::string open;
    for (const auto &p : table())
      {
        const auto [section, name] = split_path(p.path);
        if (section != open)
          {
            if (!open.empty())
              out << "end\n";
            out << "\nsubsection " << section << "\n";
            open = section;
          }
        const std::string def   = p.get(defaults);
        const std::string value = current ? p.get(*current) : def;
        print_wrapped(out, "  ", p.doc);
        print_wrapped(out, "  ", "Allowed: " + p.allowed + ".");
        print_wrapped(out,
                      "  ",
                      "Default: " +
                        (def.empty() ? std::string("(empty)") : def) +
                        (value != def ? " (changed)" : ""));
        out << "  set " << name << " = " << value << "\n\n";
      }
    if (!open.empty())
      out << "end\n";
  }

} // namespace shearband
