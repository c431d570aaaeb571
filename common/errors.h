// Error types shared by every stage. The app maps them to exit statuses:
// InputError -> 2 (bad input: one line naming the file, the entry and what is
// allowed), NotImplemented -> 3 (a stage that is not built yet), RunError -> 1
// (a run that stopped).
#pragma once

#include <stdexcept>
#include <string>

namespace shearband
{

  // Bad input. what() is the single line printed to the user, e.g.
  // "inputs/a.prm: entry 'dem/time step': 1e-3 s exceeds t_c/10 = 7.4e-5 s".
  class InputError : public std::runtime_error
  {
  public:
    InputError(const std::string &file,
               const std::string &entry,
               const std::string &message)
      : std::runtime_error(compose(file, entry, message))
      , file_(file)
      , entry_(entry)
    {}
    const std::string &
    file() const
    {
      return file_;
    }
    const std::string &
    entry() const
    {
      return entry_;
    }

  private:
    static std::string
    compose(const std::string &file,
            const std::string &entry,
            const std::string &message)
    {
      std::string s = file.empty() ? std::string("input") : file;
      if (!entry.empty())
        s += ": entry '" + entry + "'";
      return s + ": " + message;
    }
    std::string file_, entry_;
  };

  class NotImplemented : public std::runtime_error
  {
  public:
    explicit NotImplemented(const std::string &what)
      : std::runtime_error(what)
    {}
  };

  // A run that had to stop (overlap, particle outside the domain, NaN, I/O
  // failure).
  class RunError : public std::runtime_error
  {
  public:
    explicit RunError(const std::string &what)
      : std::runtime_error(what)
    {}
  };

} // namespace shearband
