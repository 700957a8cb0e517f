#include "sph/staging.hpp"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>

namespace sph {

namespace fs = std::filesystem;

void remove_dead_staging(const fs::path &parent, const std::string &prefix) {
  std::error_code ec;
  for (const auto &e : fs::directory_iterator(parent, ec)) {
    const std::string name = e.path().filename().string();
    if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0)
      continue;
    char *end = nullptr;
    const long pid = std::strtol(name.c_str() + prefix.size(), &end, 10);
    if (pid <= 0 || *end != '\0')
      continue;
    if (::kill(pid_t(pid), 0) != 0 && errno == ESRCH)
      fs::remove_all(e.path(), ec);
  }
}

StagingDir::StagingDir(const fs::path &parent, const std::string &prefix)
    : parent_(parent), dir_(parent / (prefix + std::to_string(::getpid()))) {
  fs::create_directories(parent_);
  remove_dead_staging(parent_, prefix);
  fs::remove_all(dir_);
  fs::create_directories(dir_);
}

StagingDir::~StagingDir() {
  std::error_code ec;
  fs::remove_all(dir_, ec);
}

void StagingDir::commit(const std::vector<fs::path> &files) const {
  for (const fs::path &rel : files) {
    fs::create_directories((parent_ / rel).parent_path());
    fs::rename(dir_ / rel, parent_ / rel);
  }
  // The renames on disk before the tool reports success (a power cut keeps them).
  const int fd = ::open(parent_.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd >= 0) {
    ::fsync(fd);
    ::close(fd);
  }
}

} // namespace sph
