// One writer per output directory. Two shearband processes writing one
// directory overwrite each other's files (with HDF5 file locking off, common on
// cluster file systems, silently), so every command that writes a directory
// holds an exclusive flock on DIR/.shearband.lock for as long as it runs.
// Within one process the lock is counted: `run` calls the stages in-process on
// its own directory.
#pragma once

#include <string>

namespace shearband
{

  class DirectoryLock
  {
  public:
    // Creates DIRECTORY if needed. Throws InputError naming the directory (and
    // the pid that holds it) when another process holds the lock.
    explicit DirectoryLock(const std::string &directory);
    ~DirectoryLock();
    DirectoryLock(const DirectoryLock &) = delete;
    DirectoryLock &
    operator=(const DirectoryLock &) = delete;

  private:
    std::string key_;
  };

} // namespace shearband
