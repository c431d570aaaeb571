#include "common/code_version.h"

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <vector>

#include "shearband_code_version.h"

namespace shearband
{

  std::string
  code_git()
  {
    return SHEARBAND_GIT_DESCRIBE;
  }

  std::string
  code_digest()
  {
    static std::once_flag once;
    static std::string    digest;
    std::call_once(once, [] {
      std::ifstream in("/proc/self/exe", std::ios::binary);
      if (!in)
        {
          digest = "unknown";
          return;
        }
      std::uint64_t     h = 1469598103934665603ull;
      std::vector<char> buffer(1 << 20);
      while (in)
        {
          in.read(buffer.data(), std::streamsize(buffer.size()));
          for (std::streamsize k = 0; k < in.gcount(); ++k)
            h = (h ^ std::uint8_t(buffer[std::size_t(k)])) * 1099511628211ull;
        }
      char text[17];
      std::snprintf(text,
                    sizeof text,
                    "%016llx",
                    static_cast<unsigned long long>(h));
      digest = text;
    });
    return digest;
  }

  std::string
  code_identity()
  {
    return std::string("shearband ") + SHEARBAND_PROJECT_VERSION + ", git " +
           code_git() + ", binary " + code_digest();
  }

} // namespace shearband
