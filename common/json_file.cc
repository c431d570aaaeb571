#include "common/json_file.h"

#include <fstream>

#include "common/atomic_file.h"
#include "common/errors.h"

namespace shearband
{

  void
  write_json_file(const std::string &path, const nlohmann::json &document)
  {
    write_file_atomic(path, document.dump(2) + "\n");
  }

  nlohmann::json
  read_json_file(const std::string &path)
  {
    std::ifstream in(path);
    if (!in)
      throw InputError(path, "", "cannot be read");
    try
      {
        return nlohmann::json::parse(in);
      }
    catch (const nlohmann::json::exception &e)
      {
        throw InputError(path, "", std::string("not valid JSON: ") + e.what());
      }
  }

} // namespace shearband
