// How a module declares its scene entries and checks them (ASPECT's idea: each
// part declares its own parameters). A Parameter is one entry of a scene file,
// "SUBSECTION/ENTRY", with the values it allows, its documentation (ending in
// its unit in brackets) and how it reads and writes its field of struct Scene.
// A SceneCheck is a rule across entries (R_i < R_s, the time step against the
// contact duration). Each module fills a ParameterTable with its own
// (dem::declare_parameters, ...); the program assembles them in pipeline order
// (app/scene_parameters.h) and common/parameters.h reads files with the result.
//
// No deal.II here: the patterns are plain functions, so a module's table
// compiles in a moment.
#pragma once

#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "common/scene.h"

namespace shearband
{

  // ---------------------------------------------------------------------------
  // Text of values, as the tables and checks write them.

  // The shortest text that reads back as exactly V ("0.0147", "360", "1e-05").
  std::string
  exact_text(double v);
  // A computed value for a message, to 3 significant digits.
  std::string
  approx_text(double v);
  // A value quoted for a message, shortened and kept on one line.
  std::string
  quoted_value(const std::string &v);
  // Leading and trailing whitespace removed.
  std::string
  trimmed(const std::string &s);
  // S cut at every SEP (no trimming; "" gives one empty part).
  std::vector<std::string>
  split_at(const std::string &s, char sep);
  // A real number read the way a scene file means it: the whole text is one
  // number (std::istream >> double), finite.
  bool
  parse_real(const std::string &text, double &value);
  bool
  parse_integer(const std::string &text, long long &value);

  // ---------------------------------------------------------------------------
  // One entry and one check.

  struct Parameter
  {
    Parameter(std::string path_, std::string allowed_, std::string doc_)
      : path(std::move(path_))
      , allowed(std::move(allowed_))
      , doc(std::move(doc_))
    {}

    std::string path;    // "geometry/inner radius"
    std::string allowed; // the values allowed, in words
    std::string doc;     // ends with the unit in brackets
    std::function<bool(const std::string &)>          match;
    std::function<std::string(const Scene &)>         get;
    std::function<void(Scene &, const std::string &)> set; // value matched
  };

  // Where a check reports: fail(PATH, MESSAGE) throws the InputError that names
  // the source of PATH's value (file:line, --set or the file).
  class CheckFailure
  {
  public:
    explicit CheckFailure(std::function<std::string(const std::string &)> where)
      : where_(std::move(where))
    {}
    [[noreturn]] void
    operator()(const std::string &path, const std::string &message) const;

  private:
    std::function<std::string(const std::string &)> where_;
  };

  using SceneCheck = std::function<void(const Scene &, const CheckFailure &)>;

  // The entries and checks of a scene, in declaration order.
  class ParameterTable
  {
  public:
    // PATH must be "SUBSECTION/ENTRY" and new; a programming error otherwise.
    void
    add(Parameter parameter);
    void
    add_check(SceneCheck check);

    const std::vector<Parameter> &
    entries() const
    {
      return entries_;
    }
    const std::vector<SceneCheck> &
    checks() const
    {
      return checks_;
    }
    // nullptr for an unknown path.
    const Parameter *
    find(const std::string &path) const;

  private:
    std::vector<Parameter>  entries_;
    std::vector<SceneCheck> checks_;
  };

  // ---------------------------------------------------------------------------
  // Patterns. A real range may be open or closed at either end ("a radius
  // > 0"), and says so in words.

  struct RealRange
  {
    static constexpr double inf = std::numeric_limits<double>::infinity();
    double                  lo = -inf, hi = inf;
    bool                    lo_open = false, hi_open = false;

    bool
    contains(double v) const
    {
      return (lo_open ? v > lo : v >= lo) && (hi_open ? v < hi : v <= hi);
    }
    std::string
    description() const;
  };
  inline RealRange
  positive()
  {
    return {0, RealRange::inf, true, false};
  }
  inline RealRange
  non_negative()
  {
    return {0, RealRange::inf, false, false};
  }
  inline RealRange
  any_real()
  {
    return {};
  }
  inline RealRange
  closed(double a, double b)
  {
    return {a, b, false, false};
  }
  inline RealRange
  open_closed(double a, double b)
  {
    return {a, b, true, false};
  }

  // The elements of a comma-separated list as deal.II's ParameterHandler
  // splits them (Utilities::split_string_list): trailing blanks dropped, each
  // element stripped of blanks, "" gives no element.
  std::vector<std::string>
  list_elements(const std::string &text, char separator = ',');

  // No upper bound for integer().
  constexpr long long no_limit = std::numeric_limits<long long>::max();

  // ---------------------------------------------------------------------------
  // Entries of the usual kinds. FIELD is an accessor, Scene& -> the field&, as
  // written by SCENE_FIELD(geometry.inner_radius).

#define SCENE_FIELD(field)     \
  [](Scene & scene_) -> auto & \
  {                            \
    return scene_.field;       \
  }

  template <class Field>
  Parameter
  real(std::string path, Field field, RealRange range, std::string doc)
  {
    Parameter p{std::move(path), range.description(), std::move(doc)};
    p.match = [range](const std::string &v) {
      double x;
      return parse_real(v, x) && range.contains(x);
    };
    p.get = [field](const Scene &s) {
      return exact_text(field(const_cast<Scene &>(s)));
    };
    p.set = [field](Scene &s, const std::string &v) {
      double x = 0;
      parse_real(v, x);
      field(s) = x;
    };
    return p;
  }

  template <class Field>
  Parameter
  integer(std::string path,
          Field       field,
          long long   lo,
          long long   hi,
          std::string doc)
  {
    std::string allowed = hi == no_limit ?
                            "an integer n with n >= " + std::to_string(lo) :
                            "an integer n with " + std::to_string(lo) +
                              " <= n <= " + std::to_string(hi);
    Parameter   p{std::move(path), std::move(allowed), std::move(doc)};
    p.match = [lo, hi](const std::string &v) {
      long long x;
      return parse_integer(v, x) && x >= lo && x <= hi;
    };
    p.get = [field](const Scene &s) {
      return std::to_string(field(const_cast<Scene &>(s)));
    };
    p.set = [field](Scene &s, const std::string &v) {
      long long x = 0;
      parse_integer(v, x);
      using T  = std::decay_t<decltype(field(s))>;
      field(s) = static_cast<T>(x);
    };
    return p;
  }

  template <class Field>
  Parameter
  boolean(std::string path, Field field, std::string doc)
  {
    Parameter p{std::move(path), "true or false", std::move(doc)};
    p.match = [](const std::string &v) { return v == "true" || v == "false"; };
    p.get   = [field](const Scene &s) {
      return std::string(field(const_cast<Scene &>(s)) ? "true" : "false");
    };
    p.set = [field](Scene &s, const std::string &v) {
      field(s) = trimmed(v) == "true";
    };
    return p;
  }

  template <class E, class Field>
  Parameter
  selection(std::string                            path,
            Field                                  field,
            std::vector<std::pair<std::string, E>> choices,
            std::string                            doc)
  {
    std::string allowed = "one of ";
    for (std::size_t i = 0; i < choices.size(); ++i)
      allowed += (i ? ", " : "") + choices[i].first;
    Parameter p{std::move(path), std::move(allowed), std::move(doc)};
    p.match = [choices](const std::string &v) {
      for (const auto &c : choices)
        if (c.first == v)
          return true;
      return false;
    };
    p.get = [field, choices](const Scene &s) {
      const E e = field(const_cast<Scene &>(s));
      for (const auto &c : choices)
        if (c.second == e)
          return c.first;
      return std::string("?");
    };
    p.set = [field, choices](Scene &s, const std::string &v) {
      for (const auto &c : choices)
        if (c.first == trimmed(v))
          field(s) = c.second;
    };
    return p;
  }

  // Free text; a FILE entry says "a file name, or empty" (whether it exists is
  // a check of the module that reads it).
  enum class TextKind
  {
    text,
    file
  };
  template <class Field>
  Parameter
  text(std::string path, Field field, std::string doc, TextKind kind)
  {
    Parameter p{std::move(path),
                kind == TextKind::file ? "a file name, or empty" :
                                         "any text, or empty",
                std::move(doc)};
    p.match = [](const std::string &) { return true; };
    p.get   = [field](const Scene &s) { return field(const_cast<Scene &>(s)); };
    p.set = [field](Scene &s, const std::string &v) { field(s) = trimmed(v); };
    return p;
  }

} // namespace shearband
