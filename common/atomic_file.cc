#include "common/atomic_file.h"

#include <cstdio>
#include <fstream>

#include "common/errors.h"

namespace shearband
{

  std::string
  temporary_path(const std::string &path)
  {
    return path + ".tmp";
  }

  void
  commit_temporary(const std::string &path)
  {
    const std::string tmp = temporary_path(path);
    if (std::rename(tmp.c_str(), path.c_str()) != 0)
      {
        std::remove(tmp.c_str());
        throw RunError("cannot rename " + tmp + " to " + path);
      }
  }

  void
  write_file_atomic(const std::string &path, const std::string &content)
  {
    const std::string tmp = temporary_path(path);
    {
      std::ofstream out(tmp, std::ios::binary);
      out << content;
      out.close();
      if (!out)
        {
          std::remove(tmp.c_str());
          throw RunError("cannot write " + tmp);
        }
    }
    commit_temporary(path);
  }

} // namespace shearband
