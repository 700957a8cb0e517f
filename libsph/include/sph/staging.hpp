// A staging folder: a tool writes all its output files into it first and moves them into place
// once every one is whole, so that a tool that fails (a full disk, a bad mesh found late) or is
// killed part-way leaves the previous outputs as they were.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace sph {

/// Removes the folders PARENT/PREFIX<pid> whose process no longer exists (a tool killed before it
/// could remove its own).
void remove_dead_staging(const std::filesystem::path &parent, const std::string &prefix);

/// PARENT/PREFIX<this pid>, created empty (after the dead ones of that prefix are removed) and
/// removed with what is left in it when the object goes.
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
};

} // namespace sph
