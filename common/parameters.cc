// The scene file layer (see parameters.h).
//
// How a scene is read:
//  1. every entry of the table starts at its default (a default-constructed
//     Scene);
//  2. the scene file is scanned line by line by our own reader (subsection /
//     end / set / include, '#' comments, '\' continuation), which knows the
//     line number and the full path of every entry: it refuses unknown
//     entries and values that do not match the entry's pattern with a
//     one-line InputError, and keeps each value as written;
//  3. the --set overrides go the same way;
//  4. the values are copied into a Scene and checked as a whole.
#include "common/parameters.h"

#include <boost/property_tree/json_parser.hpp>
#include <boost/property_tree/ptree.hpp>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <ostream>
#include <sstream>
#include <utility>

#include "common/errors.h"

namespace shearband
{
  namespace
  {

    namespace fs = std::filesystem;

    // Leading/trailing whitespace removed, inner runs condensed to one blank
    // (as deal.II does for names).
    std::string
    condense(const std::string &s)
    {
      std::string out;
      bool        blank = false;
      for (char c : trimmed(s))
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

    std::string
    join(const std::vector<std::string> &parts, const std::string &sep)
    {
      std::string s;
      for (std::size_t i = 0; i < parts.size(); ++i)
        s += (i ? sep : "") + parts[i];
      return s;
    }

    std::pair<std::string, std::string>
    split_path(const std::string &path)
    {
      const auto k = path.rfind('/');
      if (k == std::string::npos)
        return {"", path};
      return {path.substr(0, k), path.substr(k + 1)};
    }

    // The subsections in declaration order ("geometry", "particles", ...).
    std::vector<std::string>
    subsections(const ParameterTable &table)
    {
      std::vector<std::string> out;
      for (const auto &p : table.entries())
        {
          const std::string section = split_path(p.path).first;
          if (std::find(out.begin(), out.end(), section) == out.end())
            out.push_back(section);
        }
      return out;
    }

    bool
    is_subsection(const ParameterTable &table, const std::string &path)
    {
      const auto s = subsections(table);
      return std::find(s.begin(), s.end(), path) != s.end();
    }

    // What is known inside subsection SECTION ("" = top level), for messages.
    std::string
    known_in(const ParameterTable &table, const std::string &section)
    {
      std::vector<std::string> subs, entries;
      for (const auto &s : subsections(table))
        {
          const auto [parent, name] = split_path(s);
          if (parent == section)
            subs.push_back(name);
        }
      for (const auto &p : table.entries())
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
    unknown_message(const ParameterTable &table,
                    const std::string    &path,
                    bool                  as_subsection)
    {
      const auto [section, name] = split_path(path);
      if (!section.empty() && !is_subsection(table, section))
        {
          // Name the outermost unknown subsection.
          const auto  parts = split_at(section, '/');
          std::string known, prefix;
          for (const auto &part : parts)
            {
              prefix = known.empty() ? part : known + "/" + part;
              if (!is_subsection(table, prefix))
                break;
              known = prefix;
            }
          return "unknown subsection '" + prefix + "'; " +
                 known_in(table, known);
        }
      if (as_subsection)
        return "unknown subsection; " + known_in(table, section);
      if (is_subsection(table, path))
        return "is a subsection, not an entry; " + known_in(table, path);
      return "unknown entry; " + known_in(table, section);
    }

    std::string
    mismatch_message(const Parameter &p, const std::string &value)
    {
      const auto        b = p.doc.rfind('[');
      const std::string unit =
        b == std::string::npos ? "" : " " + p.doc.substr(b);
      return quoted_value(value) + " is not allowed: expected " + p.allowed +
             unit;
    }


    // ---------------------------------------------------------------------------
    // Reading.

    struct Reader
    {
      const ParameterTable              &table;
      std::map<std::string, std::string> values; // path -> value as written
      std::map<std::string, std::string> origin; // path -> "file:line", "--set"
      int                                include_depth = 0;

      explicit Reader(const ParameterTable &t)
        : table(t)
      {
        const Scene defaults;
        for (const auto &p : table.entries())
          values[p.path] = p.get(defaults);
      }

      // Checks PATH and VALUE, then sets it; WHERE names the source in
      // messages.
      void
      assign(const std::string &path,
             const std::string &value,
             const std::string &where)
      {
        const Parameter *p = table.find(path);
        if (!p)
          throw InputError(where, path, unknown_message(table, path, false));
        if (!p->match(value))
          throw InputError(where, path, mismatch_message(*p, value));
        values[path] = value;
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
                         what + " " + quoted_value(file) + " does not exist");
      if (fs::is_directory(file, ec))
        throw InputError(where,
                         entry,
                         what + " " + quoted_value(file) +
                           " is a directory, not a file");
      std::ifstream in(file, std::ios::binary);
      if (!in)
        throw InputError(where,
                         entry,
                         what + " " + quoted_value(file) +
                           " cannot be read: " + std::strerror(errno));
      std::ostringstream s;
      s << in.rdbuf();
      if (in.bad())
        throw InputError(where,
                         entry,
                         what + " " + quoted_value(file) + " cannot be read");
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
        l = trimmed(l);
        if (l.empty())
          return;
        const auto        sp      = l.find_first_of(" \t");
        const std::string keyword = lower(l.substr(0, sp));
        const std::string rest =
          sp == std::string::npos ? "" : trimmed(l.substr(sp));

        if (keyword == "subsection")
          {
            const std::string name = condense(rest);
            if (name.empty())
              throw InputError(where(ln),
                               section(),
                               "'subsection' needs a name: 'subsection NAME'");
            const std::string path = path_of(name);
            if (!is_subsection(table, path))
              throw InputError(where(ln),
                               path,
                               unknown_message(table, path, true));
            stack.push_back(name);
            opened_at.push_back(ln);
          }
        else if (keyword == "end")
          {
            if (!rest.empty())
              throw InputError(where(ln),
                               section(),
                               "unexpected text " + quoted_value(rest) +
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
                for (const auto &p : table.entries())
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
                                 "malformed line " + quoted_value(l) +
                                   ", expected 'set NAME = VALUE'");
              }
            const std::string name = condense(rest.substr(0, eq));
            if (name.empty())
              throw InputError(where(ln),
                               section(),
                               "malformed line, expected 'set NAME = VALUE'");
            assign(path_of(name), trimmed(rest.substr(eq + 1)), where(ln));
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
              "malformed line " + quoted_value(l) +
                ", expected 'subsection NAME', 'end', 'set NAME = VALUE' or "
                "'include FILE'");
          }
      };

      while (std::getline(in, raw))
        {
          ++n;
          std::string t = trimmed(raw);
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
              else if (table.find(path))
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
                  if (!is_subsection(table, path))
                    throw InputError(file,
                                     path,
                                     unknown_message(table, path, true));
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
              trimmed(o),
              "expected PATH=VALUE with '/' between subsections, e.g. --set "
              "\"dem/time step=1e-5\"");
          std::vector<std::string> parts = split_at(o.substr(0, eq), '/');
          for (auto &part : parts)
            part = condense(part);
          const std::string path = join(parts, "/");
          r.assign(path, trimmed(o.substr(eq + 1)), "--set");
        }
    }

    Scene
    extract(Reader &r)
    {
      Scene scene;
      for (const auto &p : r.table.entries())
        p.set(scene, r.values.at(p.path));
      return scene;
    }


    // PATH -> VALUE as deal.II's ParameterHandler writes them (ShortPRM,
    // declaration order): one block per subsection, the '=' aligned within it.
    std::string
    short_prm(const ParameterTable                     &table,
              const std::map<std::string, std::string> &values)
    {
      std::ostringstream out;
      for (const auto &section : subsections(table))
        {
          std::size_t width = 0;
          for (const auto &p : table.entries())
            if (split_path(p.path).first == section)
              width = std::max(width, split_path(p.path).second.size());
          out << "subsection " << section << "\n";
          for (const auto &p : table.entries())
            {
              const auto [parent, name] = split_path(p.path);
              if (parent == section)
                out << "  set " << name << std::string(width - name.size(), ' ')
                    << " = " << values.at(p.path) << "\n";
            }
          out << "end\n";
        }
      return out.str();
    }

    // ---------------------------------------------------------------------------
    // Checks of the scene as a whole. WHERE(path) names the source of a value.

    void
    check(const ParameterTable                                  &table,
          const Scene                                           &s,
          const std::function<std::string(const std::string &)> &where)
    {
      // Each value against its pattern (for scenes built in code).
      for (const auto &p : table.entries())
        {
          const std::string v = p.get(s);
          if (!p.match(v))
            throw InputError(where(p.path), p.path, mismatch_message(p, v));
        }
      const CheckFailure fail(where);
      for (const auto &c : table.checks())
        c(s, fail);
    }

    Scene
    finish(Reader &r, const std::string &file)
    {
      Scene scene = extract(r);
      scene.file  = file;
      scene.name  = fs::path(file).stem().string();
      scene.text  = short_prm(r.table, r.values);
      check(r.table, scene, [&](const std::string &path) {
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
  read_scene_from_string(const ParameterTable           &table,
                         const std::string              &text,
                         const std::string              &file,
                         const std::vector<std::string> &overrides)
  {
    Reader r(table);
    r.read_text(text, file);
    apply_overrides(r, overrides);
    return finish(r, file);
  }

  Scene
  read_scene(const ParameterTable           &table,
             const std::string              &file,
             const std::vector<std::string> &overrides)
  {
    const std::string text = read_file(file, file, "", "the scene file");
    return read_scene_from_string(table, text, file, overrides);
  }

  void
  check_scene(const ParameterTable &table,
              const Scene          &scene,
              const std::string    &file)
  {
    const std::string f = file.empty() ? scene.file : file;
    check(table, scene, [&](const std::string &) { return f; });
  }

  std::string
  scene_to_prm(const ParameterTable &table, const Scene &scene)
  {
    std::map<std::string, std::string> values;
    for (const auto &p : table.entries())
      values[p.path] = p.get(scene);
    return short_prm(table, values);
  }

  std::vector<std::string>
  parameter_paths(const ParameterTable &table)
  {
    std::vector<std::string> paths;
    for (const auto &p : table.entries())
      paths.push_back(p.path);
    return paths;
  }

  std::string
  parameter_value(const ParameterTable &table,
                  const Scene          &scene,
                  const std::string    &path)
  {
    const Parameter *p = table.find(path);
    if (!p)
      throw InputError("", path, unknown_message(table, path, false));
    return p->get(scene);
  }

  std::vector<ParameterInfo>
  parameter_info(const ParameterTable &table)
  {
    const Scene                defaults;
    std::vector<ParameterInfo> out;
    for (const auto &p : table.entries())
      out.push_back({p.path, p.doc, p.allowed, p.get(defaults)});
    return out;
  }

  void
  print_parameters(const ParameterTable &table,
                   std::ostream         &out,
                   const Scene          *current)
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
    for (const auto &p : table.entries())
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
