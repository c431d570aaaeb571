#include "common/parameter_table.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "common/errors.h"

namespace shearband
{

  std::string
  exact_text(double v)
  {
    char       buf[64];
    const auto r = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, r.ptr);
  }

  std::string
  approx_text(double v)
  {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g", v);
    return buf;
  }

  std::string
  quoted_value(const std::string &v)
  {
    std::string s = v.size() > 60 ? v.substr(0, 57) + "..." : v;
    for (char &c : s)
      if (c == '\n' || c == '\r')
        c = ' ';
    return "'" + s + "'";
  }

  std::string
  trimmed(const std::string &s)
  {
    const auto b = s.find_first_not_of(" \t\r\n\f\v");
    if (b == std::string::npos)
      return "";
    const auto e = s.find_last_not_of(" \t\r\n\f\v");
    return s.substr(b, e - b + 1);
  }

  std::vector<std::string>
  split_at(const std::string &s, char sep)
  {
    std::vector<std::string> parts(1);
    for (char c : s)
      {
        if (c == sep)
          parts.emplace_back();
        else
          parts.back() += c;
      }
    return parts;
  }

  bool
  parse_real(const std::string &text, double &value)
  {
    const std::string t = trimmed(text);
    if (t.empty())
      return false;
    std::istringstream in(t);
    in >> value;
    return !in.fail() && in.eof() && std::isfinite(value);
  }

  bool
  parse_integer(const std::string &text, long long &value)
  {
    const std::string t = trimmed(text);
    if (t.empty())
      return false;
    std::istringstream in(t);
    in >> value;
    return !in.fail() && in.eof();
  }

  std::vector<std::string>
  list_elements(const std::string &text, char separator)
  {
    std::string tmp = text;
    while (!tmp.empty() && tmp.back() == ' ')
      tmp.pop_back();
    std::vector<std::string> elements;
    while (!tmp.empty())
      {
        const auto  k    = tmp.find(separator);
        std::string name = tmp.substr(0, k);
        tmp = k == std::string::npos ? std::string() : tmp.substr(k + 1);
        const auto b = name.find_first_not_of(' ');
        const auto e = name.find_last_not_of(' ');
        elements.push_back(b == std::string::npos ? "" :
                                                    name.substr(b, e - b + 1));
      }
    return elements;
  }

  std::string
  RealRange::description() const
  {
    const bool has_lo = lo > -inf, has_hi = hi < inf;
    if (!has_lo && !has_hi)
      return "a real number";
    std::string s = "a real number v with ";
    if (has_lo)
      s += exact_text(lo) + (lo_open ? " < " : " <= ");
    s += "v";
    if (has_hi)
      s += (hi_open ? " < " : " <= ") + exact_text(hi);
    return s;
  }

  void
  CheckFailure::operator()(const std::string &path,
                           const std::string &message) const
  {
    throw InputError(where_(path), path, message);
  }

  void
  ParameterTable::add(Parameter parameter)
  {
    const auto slash = parameter.path.find('/');
    if (slash == std::string::npos || slash == 0 ||
        slash + 1 == parameter.path.size() ||
        parameter.path.find('/', slash + 1) != std::string::npos)
      throw std::logic_error("parameter '" + parameter.path +
                             "': a path is SUBSECTION/ENTRY");
    if (find(parameter.path))
      throw std::logic_error("parameter '" + parameter.path +
                             "' is declared twice");
    entries_.push_back(std::move(parameter));
  }

  void
  ParameterTable::add_check(SceneCheck check)
  {
    checks_.push_back(std::move(check));
  }

  const Parameter *
  ParameterTable::find(const std::string &path) const
  {
    for (const auto &p : entries_)
      if (p.path == path)
        return &p;
    return nullptr;
  }

} // namespace shearband
