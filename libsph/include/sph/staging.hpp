// A staging folder: a tool writes all its output files into it first and moves them into place
// once every one is whole, so that a tool that fails (a full disk, a bad mesh found late) or is
// killed part-way leaves the previous outputs as they were.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace sph {

/// Removes the folders PARENT/PREFIX<pid>-<token> whose owner no longer holds the lock on their
/// .lock file (a tool killed before it could remove its own). The lock, not the pid, tells: a
/// pid says nothing across PID namespaces (containers sharing a run folder) or after reuse.
void remove_dead_staging(const std::filesystem::path &parent, const std::string &prefix);

/// PARENT/PREFIX<this pid>-<random token>, a new folder (made after the dead ones of that prefix
/// are removed) holding only .lock, which the object keeps locked (flock); the folder goes, with
/// what is left in it, when the object goes.
class StagingDir {
public:
  StagingDir(const std::filesystem::path &parent, const std::string &prefix);
  ~StagingDir();
  StagingDir(const StagingDir &) = delete;
  StagingDir &operator=(const StagingDir &) = delete;

  const std::filesystem::path &path() const { return dir_; }
  std::filesystem::path operator/(const std::filesystem::path &rel) const { return dir_ / rel; }

  /// Moves the staged files (paths relative to the staging folder) to the same paths under the
  /// parent, in the order given; each rename replaces one file atomically.
  void commit(const std::vector<std::filesystem::path> &files) const;

private:
  std::filesystem::path parent_, dir_;
  int lock_fd_ = -1;
};

} // namespace sph
