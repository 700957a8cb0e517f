// Helpers of the reliability tests: temporary folders, running the built tools as child
// processes (exit status and output captured), files as bytes, and bitwise snapshot comparison.
#pragma once

#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <thread>
#include <vector>

#include "sph/particles.hpp"
#include "sph/snapshot.hpp"

extern char **environ;

namespace rel {

namespace fs = std::filesystem;

inline const fs::path source_dir{SPH_SOURCE_DIR};
inline const fs::path binary_dir{SPH_BINARY_DIR};
inline fs::path tool(const char *name) {
  return binary_dir / "bin" / name;
}

/// A memory-backed folder (/dev/shm) where there is one, else the system temporary directory:
/// the fuzz tests write thousands of small files.
inline fs::path fast_temp_base() {
  std::error_code ec;
  const fs::path shm = "/dev/shm";
  if (fs::is_directory(shm, ec) && ::access(shm.c_str(), W_OK) == 0)
    return shm;
  return fs::temp_directory_path();
}

/// A fresh folder under `base` (the system temporary directory), removed at scope exit.
class TempDir {
public:
  explicit TempDir(const std::string &tag = "", const fs::path &base = fs::temp_directory_path()) {
    const auto *info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = "sph_rel_" + std::to_string(::getpid()) + "_";
    name += info ? std::string(info->test_suite_name()) + "_" + info->name() : "x";
    name += tag;
    for (char &ch : name)
      if (ch == '/')
        ch = '_';
    dir_ = base / name;
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  TempDir(const TempDir &) = delete;
  TempDir &operator=(const TempDir &) = delete;
  const fs::path &path() const { return dir_; }
  fs::path operator/(const std::string &s) const { return dir_ / s; }

private:
  fs::path dir_;
};

inline std::string slurp(const fs::path &p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline void spit(const fs::path &p, const std::string &bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

/// A tool started as a child process; stdout and stderr go to files in `log_dir`.
class Child {
public:
  Child(const fs::path &exe, const std::vector<std::string> &args, const fs::path &log_dir,
        const std::string &tag)
      : out_(log_dir / (tag + ".stdout")), err_(log_dir / (tag + ".stderr")) {
    std::vector<std::string> argv_s{exe.string()};
    argv_s.insert(argv_s.end(), args.begin(), args.end());
    std::vector<char *> argv;
    for (auto &s : argv_s)
      argv.push_back(s.data());
    argv.push_back(nullptr);
    // Idle OpenMP threads must not spin on this shared machine.
    std::vector<std::string> env_s;
    for (char **e = environ; *e; ++e)
      if (std::strncmp(*e, "OMP_WAIT_POLICY=", 16) != 0)
        env_s.emplace_back(*e);
    env_s.emplace_back("OMP_WAIT_POLICY=passive");
    std::vector<char *> envp;
    for (auto &s : env_s)
      envp.push_back(s.data());
    envp.push_back(nullptr);

    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_addopen(&fa, 2, err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    const int r = posix_spawn(&pid_, exe.c_str(), &fa, nullptr, argv.data(), envp.data());
    posix_spawn_file_actions_destroy(&fa);
    if (r != 0) {
      ADD_FAILURE() << "cannot start " << exe << ": " << std::strerror(r);
      pid_ = -1;
    }
  }
  ~Child() {
    if (pid_ > 0 && !done_) {
      ::kill(pid_, SIGKILL);
      wait();
    }
  }
  Child(const Child &) = delete;
  Child &operator=(const Child &) = delete;

  pid_t pid() const { return pid_; }
  bool running() {
    if (pid_ <= 0 || done_)
      return false;
    int st = 0;
    const pid_t r = ::waitpid(pid_, &st, WNOHANG);
    if (r == pid_) {
      done_ = true;
      status_ = st;
      return false;
    }
    return true;
  }
  void kill9() {
    if (pid_ > 0 && !done_)
      ::kill(pid_, SIGKILL);
  }
  /// Waits for the exit; the raw wait status.
  int wait() {
    if (pid_ <= 0)
      return -1;
    if (!done_) {
      int st = 0;
      while (::waitpid(pid_, &st, 0) < 0 && errno == EINTR) {
      }
      status_ = st;
      done_ = true;
    }
    return status_;
  }
  /// Exit code (0-255), or 128 + signal number if killed by a signal.
  int exit_code() {
    const int st = wait();
    if (WIFEXITED(st))
      return WEXITSTATUS(st);
    if (WIFSIGNALED(st))
      return 128 + WTERMSIG(st);
    return -1;
  }
  bool killed_by_sigkill() {
    const int st = wait();
    return WIFSIGNALED(st) && WTERMSIG(st) == SIGKILL;
  }
  std::string out() const { return slurp(out_); }
  std::string err() const { return slurp(err_); }

private:
  pid_t pid_ = -1;
  bool done_ = false;
  int status_ = 0;
  fs::path out_, err_;
};

/// Runs a tool to completion; its exit code and output.
struct Result {
  int code = -1;
  std::string out, err;
};
inline Result run_tool(const char *name, const std::vector<std::string> &args,
                       const fs::path &log_dir, const std::string &tag) {
  Child ch(tool(name), args, log_dir, tag);
  Result r;
  r.code = ch.exit_code();
  r.out = ch.out();
  r.err = ch.err();
  return r;
}

template <class T> bool bit_equal(const std::vector<T> &a, const std::vector<T> &b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

/// Every state field (and the stored meta data) of two snapshots, bit for bit.
template <int D>
::testing::AssertionResult same_snapshot(const fs::path &a_file, const fs::path &b_file) {
  sph::ParticleStore<D> a, b;
  sph::SnapshotMeta ma, mb;
  try {
    sph::read_snapshot(a_file, a, ma);
    sph::read_snapshot(b_file, b, mb);
  } catch (const std::exception &e) {
    return ::testing::AssertionFailure() << e.what();
  }
  auto fail = [&](const std::string &what) {
    return ::testing::AssertionFailure()
           << a_file.filename() << " and " << b_file.filename() << " differ in " << what;
  };
  if (!(ma == mb))
    return fail("meta data (time " + std::to_string(ma.time) + " / " + std::to_string(mb.time) +
                ", step " + std::to_string(ma.step) + " / " + std::to_string(mb.step) + ")");
  if (std::memcmp(&ma.time, &mb.time, sizeof ma.time) != 0)
    return fail("the bits of the time");
  if (a.size() != b.size())
    return fail("particle count");
  for (int d = 0; d < D; ++d) {
    if (!bit_equal(a.pos[d], b.pos[d]))
      return fail("position " + std::to_string(d));
    if (!bit_equal(a.vel[d], b.vel[d]))
      return fail("velocity " + std::to_string(d));
  }
  if (!bit_equal(a.rho, b.rho))
    return fail("density");
  if (!bit_equal(a.p, b.p))
    return fail("pressure");
  if (!bit_equal(a.mass, b.mass))
    return fail("mass");
  if (!bit_equal(a.kind, b.kind))
    return fail("kind");
  if (!bit_equal(a.body, b.body))
    return fail("body");
  if (!bit_equal(a.id, b.id))
    return fail("id");
  return ::testing::AssertionSuccess();
}

} // namespace rel
