// Bad input (issue 7), at the level of the tools: a broken case file makes kcs-prep and sph-run
// exit non-zero with "file:line:column: key: problem" and leaves an existing output folder
// byte for byte as it was; a broken snapshot (empty, truncated, a text file, an HDF5 file without
// the datasets, wrong shapes or types, NaN coordinates) is a SnapshotError naming the file from
// the library, and `sph-run --resume` on it exits non-zero with that message. The case reader's
// own error classes are unit-tested in tests/unit/test_case.cpp; this file does not repeat them.
#include <gtest/gtest.h>

#include <hdf5.h>
#include <sys/resource.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <functional>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "helpers.hpp"
#include "sph/case.hpp"
#include "sph/run.hpp"
#include "sph/snapshot.hpp"

namespace {

namespace fs = std::filesystem;

// A small valid 2D case; the bad variants replace one line of it.
const std::string good_case = R"([scene]
name = "bad_input"
dimension = 2
[fluid]
density = 1000.0
gravity = [0.0, -9.81]
expected_depth = 0.2
[geometry]
dx = 0.02
[geometry.tank]
min = [0.0, 0.0]
max = [0.8, 0.6]
[[geometry.fluid]]
min = [0.0, 0.0]
max = [0.2, 0.2]
[numerics]
h_over_dx = 1.3
t_end = 0.01
[output]
snapshot_interval = 0.005
)";

std::string replace(std::string text, const std::string &from, const std::string &to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the case";
  if (at != std::string::npos)
    text.replace(at, from.size(), to);
  return text;
}

int line_of(const std::string &text, const std::string &needle) {
  const auto at = text.find(needle);
  EXPECT_NE(at, std::string::npos) << "'" << needle << "' not in the case";
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

/// Name and bytes of every file in a folder.
std::map<std::string, std::string> contents(const fs::path &dir) {
  std::map<std::string, std::string> m;
  for (const auto &e : fs::directory_iterator(dir))
    m[e.path().filename().string()] = rel::slurp(e.path());
  return m;
}

/// An output folder from a complete run of the good case, shared by the tests of this file.
class BadInput : public ::testing::Test {
protected:
  static void SetUpTestSuite() {
    dir_ = new rel::TempDir("_suite");
    const fs::path good = dir() / "good.toml";
    rel::spit(good, good_case);
    const auto prep =
        rel::run_tool("kcs-prep", {good.string(), "--out", out().string()}, dir(), "prep_good");
    ASSERT_EQ(prep.code, 0) << prep.err;
    const auto run = rel::run_tool(
        "sph-run", {good.string(), "--out", out().string(), "--threads", "1", "--quiet"}, dir(),
        "run_good");
    ASSERT_EQ(run.code, 0) << run.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static fs::path dir() { return dir_->path(); }
  static fs::path out() { return dir() / "out"; }

  static rel::TempDir *dir_;
};
rel::TempDir *BadInput::dir_ = nullptr;

struct BadCase {
  std::string name;
  std::string text;
  int line;
  std::string key, problem;
};

std::vector<BadCase> bad_cases() {
  std::vector<BadCase> v;
  auto add = [&](const std::string &name, const std::string &from, const std::string &to,
                 const std::string &at, const std::string &key, const std::string &problem) {
    const std::string t = replace(good_case, from, to);
    v.push_back({name, t, line_of(t, at), key, problem});
  };
  add("unknown key", "h_over_dx = 1.3", "h_over_dxx = 1.3", "h_over_dxx", "numerics.h_over_dxx",
      "unknown key (did you mean 'h_over_dx'?)");
  add("wrong type", "t_end = 0.01", "t_end = \"0.01\"", "t_end", "numerics.t_end",
      "expected a number, got a string");
  add("missing required value", "t_end = 0.01\n", "", "[numerics]", "numerics.t_end",
      "missing required key");
  add("negative spacing", "dx = 0.02", "dx = -0.02", "dx =", "geometry.dx",
      "must be > 0, got -0.02");
  add("zero spacing", "dx = 0.02", "dx = 0", "dx =", "geometry.dx", "must be > 0, got 0");
  add("water above the tank", "max = [0.2, 0.2]", "max = [0.2, 0.7]", "max = [0.2, 0.7]",
      "geometry.fluid[0].max", "outside the tank: max.z = 0.7 > tank max.z = 0.6");
  add("fluid block outside the tank", "min = [0.0, 0.0]\nmax = [0.2",
      "min = [-0.1, 0.0]\nmax = [0.2", "min = [-0.1", "geometry.fluid[0].min",
      "outside the tank: min.x = -0.1 < tank min.x = 0");
  const std::string ob = "[open_boundary]\nvelocity = 1.0\ninflow_length = 0.4\n"
                         "outflow_length = 0.4\nwater_level = 0.2\n";
  add("overlapping open-boundary zones", "[output]", ob + "[output]", "outflow_length",
      "open_boundary.outflow_length",
      "the inflow and outflow buffers overlap: inflow_length + outflow_length = 0.8 m >= the "
      "tank length 0.8 m");
  add("open-boundary water level above the tank", "[output]",
      replace(replace(ob, "water_level = 0.2", "water_level = 0.65"), "outflow_length = 0.4",
              "outflow_length = 0.1") +
          "[output]",
      "water_level", "open_boundary.water_level", "must lie inside the tank (0, 0.6], got 0.65");
  add("syntax error", "dx = 0.02", "dx = = 0.02", "dx =", "", "");
  add("empty file", good_case, "", "", "scene", "missing required section");
  return v;
}

TEST_F(BadInput, CaseErrorsStopEveryToolAndOverwriteNothing) {
  const auto before = contents(out());
  ASSERT_TRUE(before.count("particles.h5") && before.count("snap_000002.h5") &&
              before.count("monitors.csv") && before.count("snapshots.xdmf"));
  int k = 0;
  for (const BadCase &b : bad_cases()) {
    SCOPED_TRACE(b.name);
    const fs::path file = dir() / ("bad" + std::to_string(k++) + ".toml");
    rel::spit(file, b.text);
    // The message the library gives, from the file.
    std::string msg;
    try {
      sph::read_case(file);
      ADD_FAILURE() << "no CaseError";
    } catch (const sph::CaseError &e) {
      msg = e.what();
    }
    const std::string where = file.string() + ":" + std::to_string(b.line) + ":";
    EXPECT_EQ(msg.rfind(where, 0), 0u) << msg;
    if (!b.key.empty()) {
      EXPECT_NE(msg.find(": " + b.key + ": " + b.problem), std::string::npos) << msg;
    }
    // Each tool: non-zero exit, that message on stderr, nothing written to the output folder.
    const std::vector<std::pair<const char *, std::vector<std::string>>> calls{
        {"kcs-prep", {file.string(), "--out", out().string()}},
        {"sph-run", {file.string(), "--out", out().string(), "--quiet"}},
        {"sph-run", {file.string(), "--out", out().string(), "--resume", "latest"}},
    };
    for (const auto &[tool, args] : calls) {
      const auto r = rel::run_tool(tool, args, dir(), "bad");
      EXPECT_EQ(r.code, 1) << tool << ": " << r.err;
      EXPECT_NE(r.err.find(msg), std::string::npos) << tool << " printed: " << r.err;
      EXPECT_TRUE(contents(out()) == before) << tool << " changed the output folder";
    }
  }
}

TEST_F(BadInput, MissingOrUnreadableCaseFile) {
  const auto before = contents(out());
  const fs::path none = dir() / "no_such_case.toml";
  for (const char *tool : {"kcs-prep", "sph-run"}) {
    auto r = rel::run_tool(tool, {none.string(), "--out", out().string()}, dir(), "none");
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find(none.string() + ": cannot open case file"), std::string::npos) << r.err;
    r = rel::run_tool(tool, {dir().string(), "--out", out().string()}, dir(), "isdir");
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find(dir().string() + ": cannot read case file: is a directory"),
              std::string::npos)
        << r.err;
  }
  EXPECT_TRUE(contents(out()) == before);
}

TEST_F(BadInput, BadThreadCount) {
  const fs::path good = dir() / "good.toml";
  const auto before = contents(out());
  for (const char *v : {"abc", "0", "-2", "2x", ""}) {
    const auto r = rel::run_tool(
        "sph-run", {good.string(), "--out", out().string(), "--threads", v}, dir(), "threads");
    EXPECT_EQ(r.code, 2) << v << ": " << r.err;
    EXPECT_NE(r.err.find("--threads needs a whole number >= 1, got '" + std::string(v) + "'"),
              std::string::npos)
        << r.err;
  }
  EXPECT_TRUE(contents(out()) == before);
}

// An option given twice is refused (which value would count?), as are options that do not go
// with --compare; each exits 2 before a file is read, and the output folder keeps every byte.
TEST_F(BadInput, OptionsGivenTwiceOrThatDoNotGoTogether) {
  const fs::path good = dir() / "good.toml";
  const std::string o = out().string();
  const auto before = contents(out());
  struct Bad {
    const char *tool;
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Bad> bad{
      {"kcs-prep",
       {"--out", o, "--out", o + "2"},
       "--out given twice ('" + o + "' and '" + o + "2')"},
      {"sph-run",
       {"--out", o, "--threads", "1", "--threads", "2"},
       "--threads given twice ('1' and '2')"},
      {"sph-run", {"--out", o, "--t-end", "0.1", "--t-end", "0.2"}, "--t-end given twice"},
      {"sph-post", {"--out", o, "--window", "0,1", "--window", "0,2"}, "--window given twice"},
      {"sph-post",
       {"--out", o, "--compare", o, "--run", o},
       "--compare and --run do not go together"},
      {"sph-post",
       {"--out", o, "--products", "gauges", "--compare", o},
       "--compare and --products do not go together"},
  };
  for (const auto &b : bad) {
    std::vector<std::string> args{good.string()};
    args.insert(args.end(), b.args.begin(), b.args.end());
    const auto r = rel::run_tool(b.tool, args, dir(), "twice");
    EXPECT_EQ(r.code, 2) << b.tool << ": " << r.err;
    EXPECT_NE(r.err.find(b.message), std::string::npos) << b.tool << ": " << r.err;
  }
  EXPECT_TRUE(contents(out()) == before);
}

/// Runs `f` with writes limited to `bytes` per file (a full disk: the write fails with EFBIG,
/// the signal it raises ignored). The limit and the ignored signal pass to child processes.
template <class F> void with_file_size_limit(rlim_t bytes, F &&f) {
  rlimit was{};
  ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &was), 0);
  rlimit small = was;
  small.rlim_cur = bytes;
  auto *const old_handler = std::signal(SIGXFSZ, SIG_IGN);
  ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
  f();
  ::setrlimit(RLIMIT_FSIZE, &was);
  std::signal(SIGXFSZ, old_handler);
}

// A disk that fills while kcs-prep writes a new fill (particles.h5 of a finer lattice is larger
// than the limit) leaves the earlier fill byte for byte and no staging folder, and exits 1 naming
// the file and the system's reason. So does sph-run when its first snapshot cannot be written
// (HDF5's clean-up at exit used to crash on the file it could not close: exit status 139).
TEST(FullDisk, KcsPrepKeepsTheEarlierFillAndSphRunExitsOne) {
  rel::TempDir tmp;
  const fs::path good = tmp / "good.toml", finer = tmp / "finer.toml", out = tmp / "out";
  rel::spit(good, good_case);
  rel::spit(finer, replace(good_case, "dx = 0.02", "dx = 0.01"));
  ASSERT_EQ(rel::run_tool("kcs-prep", {good.string(), "--out", out.string()}, tmp.path(), "a").code,
            0);
  const auto before = contents(out);
  ASSERT_EQ(before.count("particles.h5"), 1u);
  const rlim_t limit = before.at("particles.h5").size() - 4096;
  rel::Result prep, run;
  with_file_size_limit(limit, [&] {
    prep = rel::run_tool("kcs-prep", {finer.string(), "--out", out.string()}, tmp.path(), "b");
  });
  EXPECT_EQ(prep.code, 1) << prep.err;
  EXPECT_NE(prep.err.find(".kcs-prep-staging-"), std::string::npos) << prep.err;
  EXPECT_NE(prep.err.find("particles.h5': cannot flush file (HDF5: file write failed: File too "
                          "large)"),
            std::string::npos)
      << prep.err;
  EXPECT_TRUE(contents(out) == before) << "the earlier fill was changed or a staging folder left";

  with_file_size_limit(limit, [&] {
    run = rel::run_tool("sph-run", {good.string(), "--out", out.string(), "--quiet"}, tmp.path(),
                        "c");
  });
  EXPECT_EQ(run.code, 1) << run.err;
  EXPECT_NE(run.err.find("snap_000000.h5': cannot flush file"), std::string::npos) << run.err;
  EXPECT_FALSE(fs::exists(out / sph::snapshot_name(0)));
}

// ---- broken snapshots ----------------------------------------------------------------------

/// Edits an HDF5 file in place through the C API (the test's own crafting, not libsph's).
class H5Edit {
public:
  explicit H5Edit(const fs::path &file) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    f_ = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    EXPECT_GE(f_, 0) << file;
  }
  ~H5Edit() {
    if (f_ >= 0)
      H5Fclose(f_);
  }
  void remove(const char *path) { EXPECT_GE(H5Ldelete(f_, path, H5P_DEFAULT), 0) << path; }
  /// Replaces dataset `path` by one of `dims` (rank = dims.size()) of `type`, filled with `fill`.
  void dataset(const char *path, std::vector<hsize_t> dims, hid_t type, double fill = 0.5) {
    if (H5Lexists(f_, path, H5P_DEFAULT) > 0)
      remove(path);
    const hid_t space = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
    const hid_t ds = H5Dcreate2(f_, path, type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
    EXPECT_GE(ds, 0) << path;
    hsize_t n = 1;
    for (hsize_t d : dims)
      n *= d;
    std::vector<double> v(n, fill);
    if (n > 0) {
      EXPECT_GE(H5Dwrite(ds, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), 0);
    }
    H5Dclose(ds);
    H5Sclose(space);
  }
  void group(const char *path) {
    if (H5Lexists(f_, path, H5P_DEFAULT) > 0)
      remove(path);
    H5Gclose(H5Gcreate2(f_, path, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT));
  }
  template <class T> void attribute(const char *name, hid_t file_type, hid_t mem_type, T value) {
    if (H5Aexists(f_, name) > 0)
      H5Adelete(f_, name);
    const hid_t space = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f_, name, file_type, space, H5P_DEFAULT, H5P_DEFAULT);
    EXPECT_GE(H5Awrite(a, mem_type, &value), 0) << name;
    H5Aclose(a);
    H5Sclose(space);
  }
  void remove_attribute(const char *name) { EXPECT_GE(H5Adelete(f_, name), 0) << name; }

private:
  hid_t f_ = -1;
};

struct BadSnapshot {
  std::string name;
  std::function<void(const fs::path &)> make; // from a copy of a good snapshot
  std::vector<std::string> problem;           // parts of the message after the file name
};

std::vector<BadSnapshot> bad_snapshots() {
  using P = const fs::path &;
  return {
      {"empty file", [](P f) { rel::spit(f, ""); }, {"not an HDF5 file"}},
      {"truncated to 1/3", [](P f) { fs::resize_file(f, fs::file_size(f) / 3); }, {}},
      {"truncated to 600 bytes", [](P f) { fs::resize_file(f, 600); }, {}},
      {"a text file", [](P f) { rel::spit(f, "time,max_speed\n0,0\n"); }, {"not an HDF5 file"}},
      {"an HDF5 file with nothing in it",
       [](P f) {
         fs::remove(f);
         H5Fclose(H5Fcreate(f.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT));
       },
       {"missing attribute 'format'"}},
      {"no /particles group",
       [](P f) { H5Edit(f).remove("/particles"); },
       {"missing group '/particles'"}},
      {"no /particles/velocity",
       [](P f) { H5Edit(f).remove("/particles/velocity"); },
       {"missing dataset '/particles/velocity'"}},
      {"no /case", [](P f) { H5Edit(f).remove("/case"); }, {"missing dataset '/case'"}},
      {"no time attribute",
       [](P f) { H5Edit(f).remove_attribute("time"); },
       {"missing attribute 'time'"}},
      {"position is a group",
       [](P f) { H5Edit(f).group("/particles/position"); },
       {"'/particles/position' is not a readable dataset"}},
      {"position N x 3 in a 2D file",
       [](P f) {
         H5Edit(f).dataset("/particles/position", {7, 3}, H5T_IEEE_F32LE);
       },
       {"'/particles/position' has shape 7 x 3, expected N x 2"}},
      {"position of rank 1",
       [](P f) { H5Edit(f).dataset("/particles/position", {7}, H5T_IEEE_F32LE); },
       {"'/particles/position' has shape 7 x 0, expected N x 2"}},
      {"position of rank 3",
       [](P f) {
         H5Edit(f).dataset("/particles/position", {7, 2, 2}, H5T_IEEE_F32LE);
       },
       {"'/particles/position' has rank 3"}},
      {"density one row short",
       [](P f) {
         const std::size_t n = sph::read_snapshot_size(f);
         H5Edit(f).dataset("/particles/density", {n - 1}, H5T_IEEE_F32LE, 1000);
       },
       {"'/particles/density' has", "rows, but '/particles/position' has"}},
      {"velocity of rank 1",
       [](P f) {
         const std::size_t n = sph::read_snapshot_size(f);
         H5Edit(f).dataset("/particles/velocity", {n}, H5T_IEEE_F32LE);
       },
       {"'/particles/velocity' has rank 1, expected rank 2"}},
      {"mass of rank 2",
       [](P f) {
         const std::size_t n = sph::read_snapshot_size(f);
         H5Edit(f).dataset("/particles/mass", {n, 1}, H5T_IEEE_F32LE);
       },
       {"'/particles/mass' has rank 2, expected rank 1"}},
      {"kind of floating-point type",
       [](P f) {
         const std::size_t n = sph::read_snapshot_size(f);
         H5Edit(f).dataset("/particles/kind", {n}, H5T_IEEE_F32LE, 0);
       },
       {"'/particles/kind' has floating-point type, expected integer"}},
      {"an invalid kind",
       [](P f) {
         const std::size_t n = sph::read_snapshot_size(f);
         H5Edit(f).dataset("/particles/kind", {n}, H5T_STD_U8LE, 9);
       },
       {"invalid kind 9 of particle 0"}},
      {"NaN coordinates",
       [](P f) {
         const std::size_t n = sph::read_snapshot_size(f);
         H5Edit(f).dataset("/particles/position", {n, 2}, H5T_IEEE_F32LE,
                           std::numeric_limits<double>::quiet_NaN());
       },
       {"non-finite position of particle 0"}},
      {"dimension 7",
       [](P f) { H5Edit(f).attribute("dimension", H5T_STD_I32LE, H5T_NATIVE_INT, 7); },
       {"invalid dimension 7"}},
      {"time of integer type",
       [](P f) { H5Edit(f).attribute("time", H5T_STD_I32LE, H5T_NATIVE_INT, 1); },
       {"attribute 'time' has integer type, expected floating-point"}},
  };
}

TEST_F(BadInput, BrokenSnapshotsAreSnapshotErrors) {
  int k = 0;
  for (const BadSnapshot &b : bad_snapshots()) {
    SCOPED_TRACE(b.name);
    const fs::path f = dir() / ("lib_bad" + std::to_string(k++) + ".h5");
    fs::copy_file(out() / "snap_000001.h5", f, fs::copy_options::overwrite_existing);
    b.make(f);
    sph::ParticleStore<2> ps;
    ps.resize(3);
    ps.rho = {1, 2, 3};
    sph::SnapshotMeta meta;
    meta.time = 42;
    try {
      sph::read_snapshot(f, ps, meta);
      ADD_FAILURE() << "no SnapshotError";
    } catch (const sph::SnapshotError &e) {
      const std::string what = e.what();
      EXPECT_EQ(what.rfind("snapshot '" + f.string() + "': ", 0), 0u) << what;
      EXPECT_EQ(e.file(), f);
      for (const auto &p : b.problem)
        EXPECT_NE(what.find(p), std::string::npos) << what;
    } catch (const std::exception &e) {
      ADD_FAILURE() << "not a SnapshotError: " << e.what();
    }
    // Strong guarantee: the store and the meta data are as they were.
    EXPECT_EQ(ps.size(), 3u);
    EXPECT_EQ(ps.rho, (std::vector<sph::Real>{1, 2, 3}));
    EXPECT_EQ(meta.time, 42);
  }
}

TEST_F(BadInput, ResumeFromBrokenSnapshotExitsWithTheMessage) {
  const fs::path good = dir() / "good.toml";
  int k = 0;
  for (const BadSnapshot &b : bad_snapshots()) {
    SCOPED_TRACE(b.name);
    const fs::path f = dir() / ("run_bad" + std::to_string(k++) + ".h5");
    fs::copy_file(out() / "snap_000001.h5", f, fs::copy_options::overwrite_existing);
    b.make(f);
    const auto before = contents(out());
    const auto r =
        rel::run_tool("sph-run", {good.string(), "--out", out().string(), "--resume", f.string()},
                      dir(), "resume_bad");
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find("sph-run: snapshot '" + f.string() + "': "), std::string::npos) << r.err;
    for (const auto &p : b.problem)
      EXPECT_NE(r.err.find(p), std::string::npos) << r.err;
    EXPECT_TRUE(contents(out()) == before) << "sph-run changed the output folder";
  }
}

// The latest snapshot damaged after the run (say, a full disk or a copy cut short): resuming
// from it names it and changes nothing; a broken particles.h5 stops a fresh run the same way.
TEST_F(BadInput, DamagedLatestSnapshotOrInitialParticles) {
  const fs::path good = dir() / "good.toml";
  rel::TempDir tmp("_damaged");
  const fs::path o = tmp / "out";
  fs::copy(out(), o);
  fs::resize_file(o / "snap_000002.h5", fs::file_size(o / "snap_000002.h5") / 2);
  auto before = contents(o);
  auto r = rel::run_tool("sph-run", {good.string(), "--out", o.string(), "--resume", "latest"},
                         tmp.path(), "latest");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("snapshot '" + (o / "snap_000002.h5").string() + "'"), std::string::npos)
      << r.err;
  EXPECT_TRUE(contents(o) == before);

  rel::spit(o / "particles.h5", "not particles");
  before = contents(o);
  r = rel::run_tool("sph-run", {good.string(), "--out", o.string()}, tmp.path(), "fresh");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("snapshot '" + (o / "particles.h5").string() + "': not an HDF5 file"),
            std::string::npos)
      << r.err;
  EXPECT_TRUE(contents(o) == before);

  // No snapshot at all to resume from.
  rel::TempDir empty("_empty");
  r = rel::run_tool("sph-run",
                    {good.string(), "--out", empty.path().string(), "--resume", "latest"},
                    tmp.path(), "none");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("no snapshot to resume from in " + empty.path().string()), std::string::npos)
      << r.err;
}

// kcs-prep writes particles.h5 and hull_distance.h5 together. A field from another fill (here
// the hull trimmed 3 deg instead of 1 deg, as a file copied by hand or a folder given by --resume
// would bring it) is refused by sph-run before it writes anything, naming the field's file.
TEST(HullField, DistanceOfAnotherFillIsRefused) {
  rel::TempDir tmp("_hull_field");
  const fs::path scene = rel::source_dir / "cases" / "kcs" / "fr035_coarse_side_w224_h15.toml";
  const fs::path mesh =
      rel::source_dir / ".." / "shared" / "data" / "hulls" / "kcs_model_1to37.89.stl";
  if (!fs::exists(mesh))
    GTEST_SKIP() << "the KCS hull mesh is not at " << mesh << " (README, \"The two commands\")";
  const std::string text =
      replace(rel::slurp(scene), "\"../../../shared/data/hulls/kcs_model_1to37.89.stl\"",
              "\"" + mesh.string() + "\"");
  const fs::path one = tmp / "trim1.toml", three = tmp / "trim3.toml";
  rel::spit(one, text);
  rel::spit(three, replace(text, "trim_deg = 1.0 ", "trim_deg = 3.0 "));
  ASSERT_NE(rel::slurp(three), text);
  const fs::path a = tmp / "a", b = tmp / "b";
  for (const auto &[c, o] : {std::pair{one, a}, std::pair{three, b}})
    ASSERT_EQ(rel::run_tool("kcs-prep", {c.string(), "--out", o.string()}, tmp.path(), "prep").code,
              0);
  fs::copy_file(b / "hull_distance.h5", a / "hull_distance.h5",
                fs::copy_options::overwrite_existing);
  const auto before = contents(a);
  const auto r =
      rel::run_tool("sph-run", {one.string(), "--out", a.string(), "--t-end", "0.002", "--quiet"},
                    tmp.path(), "run");
  EXPECT_EQ(r.code, 1) << r.err;
  EXPECT_NE(r.err.find("snapshot '" + (a / "hull_distance.h5").string() + "': "), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("hull ghost particles of " + (a / "particles.h5").string() +
                       " lie more than dx outside the hull by this field"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("the two files are not of one fill"), std::string::npos) << r.err;
  EXPECT_TRUE(contents(a) == before) << "sph-run wrote into the folder it refused";
}

} // namespace
