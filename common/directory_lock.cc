#include "common/directory_lock.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>

#include "common/errors.h"

namespace shearband
{

  namespace fs = std::filesystem;

  namespace
  {

    struct Held
    {
      int fd    = -1;
      int count = 0;
    };

    std::mutex &
    registry_mutex()
    {
      static std::mutex m;
      return m;
    }
    std::map<std::string, Held> &
    registry()
    {
      static std::map<std::string, Held> held;
      return held;
    }

  } // namespace

  DirectoryLock::DirectoryLock(const std::string &directory)
  {
    std::error_code ec;
    fs::create_directories(directory, ec);
    if (ec)
      throw RunError("cannot create the output directory '" + directory +
                     "': " + ec.message());
    key_ = fs::weakly_canonical(fs::path(directory), ec).string();
    if (ec)
      key_ = fs::absolute(directory).string();
    std::lock_guard<std::mutex> guard(registry_mutex());
    Held                       &h = registry()[key_];
    if (h.count > 0)
      {
        ++h.count;
        return;
      }
    const std::string path = (fs::path(key_) / ".shearband.lock").string();
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0)
      {
        registry().erase(key_);
        throw RunError("cannot open the lock file " + path + ": " +
                       std::strerror(errno));
      }
    if (::flock(fd, LOCK_EX | LOCK_NB) != 0)
      {
        // The holder writes its pid just after it takes the lock: give it a
        // moment.
        char    pid[32] = {0};
        ssize_t n       = 0;
        for (int attempt = 0; attempt < 10 && n <= 0; ++attempt)
          {
            n = ::pread(fd, pid, sizeof pid - 1, 0);
            if (n <= 0)
              ::usleep(20000);
          }
        ::close(fd);
        registry().erase(key_);
        std::string holder =
          n > 0 ? std::string(pid, std::size_t(n)) : std::string();
        while (!holder.empty() &&
               (holder.back() == '\n' || holder.back() == ' '))
          holder.pop_back();
        throw InputError(
          directory,
          "",
          "in use by another shearband process" +
            (holder.empty() ? std::string() : " (pid " + holder + ")") +
            ": one writer per output directory (choose another -o)");
      }
    const std::string pid = std::to_string(::getpid()) + "\n";
    if (::ftruncate(fd, 0) == 0)
      {
        const ssize_t written = ::pwrite(fd, pid.data(), pid.size(), 0);
        (void)written; // the pid is for the message of a refused writer only
      }
    h.fd    = fd;
    h.count = 1;
  }

  DirectoryLock::~DirectoryLock()
  {
    std::lock_guard<std::mutex> guard(registry_mutex());
    auto                        it = registry().find(key_);
    if (it == registry().end())
      return;
    if (--it->second.count > 0)
      return;
    ::flock(it->second.fd, LOCK_UN);
    ::close(it->second.fd);
    registry().erase(it);
  }

} // namespace shearband
