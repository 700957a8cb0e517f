#include "sph/staging.hpp"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <random>
#include <system_error>

namespace sph {

namespace fs = std::filesystem;

namespace {

constexpr const char *lock_name = ".lock";

// PREFIX<digits>-<hex digits>: the name StagingDir gives its folders.
bool is_staging_name(const std::string &name, const std::string &prefix) {
  if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0)
    return false;
  const std::size_t dash = name.find('-', prefix.size());
  if (dash == std::string::npos || dash == prefix.size() || dash + 1 == name.size())
    return false;
  for (std::size_t i = prefix.size(); i < name.size(); ++i)
    if (i != dash && !(i < dash ? std::isdigit(static_cast<unsigned char>(name[i]))
                                : std::isxdigit(static_cast<unsigned char>(name[i]))))
      return false;
  return true;
}

} // namespace

void remove_dead_staging(const fs::path &parent, const std::string &prefix) {
  // This process's own folders are alive by definition (and where flock is emulated by POSIX
  // locks, as on NFS, a second lock taken by the same process would succeed).
  const std::string own = prefix + std::to_string(::getpid()) + "-";
  std::error_code ec;
  for (const auto &e : fs::directory_iterator(parent, ec)) {
    const std::string name = e.path().filename().string();
    if (!is_staging_name(name, prefix) || name.starts_with(own) || !e.is_directory(ec))
      continue;
    // The owner holds an exclusive flock on DIR/.lock while it lives; the kernel drops it when
    // the process ends, however it ends, and the lock is seen from any PID namespace on the
    // machine. Taking the lock here means the owner is gone (or had not locked yet: it then
    // finds its folder removed and makes another, see StagingDir).
    const int fd = ::open((e.path() / lock_name).c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (fd < 0)
      continue;
    if (::flock(fd, LOCK_EX | LOCK_NB) == 0)
      fs::remove_all(e.path(), ec);
    ::close(fd);
  }
}

StagingDir::StagingDir(const fs::path &parent, const std::string &prefix) : parent_(parent) {
  fs::create_directories(parent_);
  remove_dead_staging(parent_, prefix);
  std::random_device rd;
  for (int attempt = 0;; ++attempt) {
    if (attempt > 100)
      throw fs::filesystem_error("cannot make a staging folder", dir_,
                                 std::make_error_code(std::errc::device_or_resource_busy));
    char token[16];
    std::snprintf(token, sizeof token, "-%08x", static_cast<unsigned>(rd()));
    dir_ = parent_ / (prefix + std::to_string(::getpid()) + token);
    if (!fs::create_directory(dir_)) // the name is taken: draw another
      continue;
    const fs::path lock = dir_ / lock_name;
    lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0 && errno == ENOENT) // removed at once by a clean-up: make another
      continue;
    if (lock_fd_ < 0)
      throw fs::filesystem_error("cannot create the staging lock", lock,
                                 std::error_code(errno, std::generic_category()));
    ::flock(lock_fd_, LOCK_EX); // waits while another process's clean-up holds it
    // A clean-up that took the lock before this process did has removed the folder: the file
    // locked is then no longer DIR/.lock.
    struct stat held, named;
    if (::fstat(lock_fd_, &held) == 0 && ::stat(lock.c_str(), &named) == 0 &&
        held.st_dev == named.st_dev && held.st_ino == named.st_ino)
      return;
    ::close(lock_fd_);
    lock_fd_ = -1;
  }
}

StagingDir::~StagingDir() {
  std::error_code ec;
  fs::remove_all(dir_, ec);
  if (lock_fd_ >= 0)
    ::close(lock_fd_);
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
