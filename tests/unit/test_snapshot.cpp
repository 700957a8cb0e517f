// Snapshots: HDF5 round trip, validation on read, crash-safe writing, XDMF index.
#include "sph/snapshot.hpp"
#include "sph/solid_distance.hpp"
#include "sph/staging.hpp"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;
using sph::ParticleStore;
using sph::Real;
using sph::SnapshotError;
using sph::SnapshotMeta;

class SnapshotTest : public ::testing::Test {
protected:
  void SetUp() override {
    const auto *info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("sph_snapshot_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  fs::path dir_;
};

template <int D> ParticleStore<D> random_store(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<Real> u(-10, 10);
  std::uniform_int_distribution<int> k(0, 3), b(0, 255);
  ParticleStore<D> ps;
  ps.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int d = 0; d < D; ++d) {
      ps.pos[d][i] = u(rng);
      ps.vel[d][i] = u(rng);
    }
    ps.rho[i] = 1000 + u(rng);
    ps.p[i] = 1e4f * u(rng);
    ps.mass[i] = 0.01f + u(rng) * 1e-4f;
    ps.kind[i] = static_cast<std::uint8_t>(k(rng));
    ps.body[i] = static_cast<std::uint8_t>(b(rng));
    ps.id[i] = static_cast<std::uint32_t>(rng());
  }
  if (n >= 4) { // awkward but legal bit patterns must survive too
    ps.vel[0][0] = -0.0f;
    ps.vel[0][1] = std::numeric_limits<Real>::denorm_min();
    ps.vel[0][2] = std::numeric_limits<Real>::quiet_NaN();
    ps.p[3] = std::numeric_limits<Real>::infinity();
    ps.pos[0][3] = std::numeric_limits<Real>::max();
  }
  return ps;
}

SnapshotMeta some_meta() {
  SnapshotMeta m;
  m.time = 1.0 / 3.0;
  m.step = (std::int64_t{1} << 40) + 7;
  m.dx = 0.0125;
  m.h = 1.3 * 0.0125;
  m.c0 = 42.5;
  m.rho0 = 998.2;
  m.case_name = "kcs_calm_water";
  std::string text = "[case]\nname = \"kcs\" # \xc3\xa9t\xc3\xa9\n";
  for (int i = 0; i < 2000; ++i)
    text += "line " + std::to_string(i) + " = " + "\"x\"\n";
  m.case_text = text;
  return m;
}

template <class T> bool bit_equal(const std::vector<T> &a, const std::vector<T> &b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

template <int D> void expect_same_state(const ParticleStore<D> &a, const ParticleStore<D> &b) {
  ASSERT_EQ(a.size(), b.size());
  for (int d = 0; d < D; ++d) {
    EXPECT_TRUE(bit_equal(a.pos[d], b.pos[d])) << "pos " << d;
    EXPECT_TRUE(bit_equal(a.vel[d], b.vel[d])) << "vel " << d;
  }
  EXPECT_TRUE(bit_equal(a.rho, b.rho));
  EXPECT_TRUE(bit_equal(a.p, b.p));
  EXPECT_TRUE(bit_equal(a.mass, b.mass));
  EXPECT_TRUE(bit_equal(a.kind, b.kind));
  EXPECT_TRUE(bit_equal(a.body, b.body));
  EXPECT_TRUE(bit_equal(a.id, b.id));
}

template <int D> void round_trip(const fs::path &file, std::size_t n) {
  const ParticleStore<D> ps = random_store<D>(n, 1234 + D);
  SnapshotMeta meta = some_meta();
  sph::write_snapshot(file, ps, meta);
  ASSERT_TRUE(fs::exists(file));
  EXPECT_FALSE(fs::exists(fs::path(file.string() + ".tmp")));

  ParticleStore<D> back;
  sph::WorkLayout layout;
  layout.free_surface = true;
  back.set_layout(layout);
  back.resize(3);
  SnapshotMeta mback;
  sph::read_snapshot(file, back, mback);
  expect_same_state(ps, back);
  meta.dimension = D;
  EXPECT_EQ(mback, meta);
  EXPECT_EQ(std::bit_cast<std::uint64_t>(mback.time), std::bit_cast<std::uint64_t>(meta.time));
  // work fields follow the new size under the kept layout
  EXPECT_EQ(back.drho.size(), n);
  EXPECT_EQ(back.surface.size(), n);
  EXPECT_TRUE(back.layout().free_surface);

  const SnapshotMeta only = sph::read_snapshot_meta(file);
  EXPECT_EQ(only, meta);
  EXPECT_EQ(sph::read_snapshot_size(file), n);
}

void expect_error_mentions(const std::function<void()> &f, const std::vector<std::string> &parts) {
  try {
    f();
    ADD_FAILURE() << "no SnapshotError thrown";
  } catch (const SnapshotError &e) {
    const std::string what = e.what();
    for (const auto &p : parts)
      EXPECT_NE(what.find(p), std::string::npos) << what;
  } catch (const std::exception &e) {
    ADD_FAILURE() << "wrong exception type: " << e.what();
  }
}

std::string slurp(const fs::path &p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::size_t count(const std::string &s, const std::string &sub) {
  std::size_t c = 0;
  for (auto pos = s.find(sub); pos != std::string::npos; pos = s.find(sub, pos + sub.size()))
    ++c;
  return c;
}

TEST_F(SnapshotTest, RoundTrip2D) {
  round_trip<2>(dir_ / "snap2.h5", 5000);
}

TEST_F(SnapshotTest, RoundTrip3D) {
  round_trip<3>(dir_ / "snap3.h5", 70001);
}

TEST_F(SnapshotTest, RoundTripEmpty) {
  round_trip<3>(dir_ / "empty.h5", 0);
}

// The same state writes the same bytes, a second apart too (HDF5 keeps no time stamps in the
// object headers): snapshots of two runs compare with cmp.
TEST_F(SnapshotTest, SameStateSameBytes) {
  const auto ps = random_store<3>(3000, 7);
  sph::write_snapshot(dir_ / "a.h5", ps, some_meta());
  ::sleep(1);
  sph::write_snapshot(dir_ / "b.h5", ps, some_meta());
  const std::string a = slurp(dir_ / "a.h5"), b = slurp(dir_ / "b.h5");
  EXPECT_GT(a.size(), 3000u * 3 * sizeof(Real));
  EXPECT_TRUE(a == b) << "the files differ";
}

TEST_F(SnapshotTest, OverwriteLeavesNoTmp) {
  const fs::path file = dir_ / "snap.h5";
  sph::write_snapshot(file, random_store<2>(100, 1), some_meta());
  const auto ps = random_store<2>(50, 2);
  sph::write_snapshot(file, ps, some_meta());
  EXPECT_FALSE(fs::exists(dir_ / "snap.h5.tmp"));
  ParticleStore<2> back;
  SnapshotMeta m;
  sph::read_snapshot(file, back, m);
  expect_same_state(ps, back);
  for (const auto &e : fs::directory_iterator(dir_))
    EXPECT_EQ(e.path().filename(), "snap.h5") << "stray file " << e.path();
}

TEST_F(SnapshotTest, WriteFailureThrowsAndLeavesNoTmp) {
  const fs::path file = dir_ / "no_such_dir" / "snap.h5";
  expect_error_mentions([&] { sph::write_snapshot(file, random_store<2>(10, 3), some_meta()); },
                        {file.string()});
  EXPECT_FALSE(fs::exists(dir_ / "no_such_dir"));

  // inconsistent store: nothing written at all
  auto bad = random_store<3>(10, 4);
  bad.rho.pop_back();
  const fs::path f2 = dir_ / "bad.h5";
  expect_error_mentions([&] { sph::write_snapshot(f2, bad, some_meta()); }, {"bad.h5"});
  EXPECT_FALSE(fs::exists(f2));
  EXPECT_FALSE(fs::exists(dir_ / "bad.h5.tmp"));
}

TEST_F(SnapshotTest, TruncatedFileThrows) {
  const fs::path file = dir_ / "truncated.h5";
  sph::write_snapshot(file, random_store<3>(20000, 5), some_meta());
  fs::resize_file(file, fs::file_size(file) / 2);
  ParticleStore<3> ps;
  SnapshotMeta m;
  expect_error_mentions([&] { sph::read_snapshot(file, ps, m); }, {file.string()});
  expect_error_mentions([&] { sph::read_snapshot_meta(file); }, {file.string()});
}

TEST_F(SnapshotTest, ForeignAndMissingFilesThrow) {
  const fs::path text = dir_ / "notes.h5";
  std::ofstream(text) << "this is not an HDF5 file\n";
  ParticleStore<2> ps;
  SnapshotMeta m;
  expect_error_mentions([&] { sph::read_snapshot(text, ps, m); },
                        {text.string(), "not an HDF5 file"});
  const fs::path none = dir_ / "absent.h5";
  expect_error_mentions([&] { sph::read_snapshot(none, ps, m); }, {none.string(), "no such"});
}

TEST_F(SnapshotTest, MissingDatasetIsNamed) {
  // Delete the link "density" through HDF5 (the file format carries checksums, so patching
  // bytes would only make it unreadable), giving a valid HDF5 file without /particles/density.
  const fs::path file = dir_ / "nodensity.h5";
  SnapshotMeta meta = some_meta();
  meta.case_text = "short";
  sph::write_snapshot(file, random_store<2>(64, 6), meta);
  {
    const hid_t f = H5Fopen(file.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    ASSERT_GE(H5Ldelete(f, "/particles/density", H5P_DEFAULT), 0);
    H5Fclose(f);
  }

  EXPECT_NO_THROW(sph::read_snapshot_meta(file)); // still a valid file
  ParticleStore<2> ps = random_store<2>(3, 7);
  const ParticleStore<2> before = ps;
  SnapshotMeta m;
  expect_error_mentions([&] { sph::read_snapshot(file, ps, m); },
                        {file.string(), "density", "missing"});
  expect_same_state(before, ps); // strong guarantee
}

TEST_F(SnapshotTest, WrongFormatStringThrows) {
  const fs::path file = dir_ / "format.h5";
  sph::write_snapshot(file, random_store<2>(8, 8), some_meta());
  std::string bytes = slurp(file);
  ASSERT_EQ(count(bytes, sph::snapshot_format), 1u);
  bytes.replace(bytes.find(sph::snapshot_format), 7, "xyz-sph");
  std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
  expect_error_mentions([&] { sph::read_snapshot_meta(file); }, {file.string(), "format"});
}

TEST_F(SnapshotTest, NonFinitePositionThrows) {
  const fs::path file = dir_ / "nan.h5";
  auto ps = random_store<3>(10, 9);
  ps.pos[1][7] = std::numeric_limits<Real>::quiet_NaN();
  sph::write_snapshot(file, ps, some_meta());
  ParticleStore<3> back;
  SnapshotMeta m;
  expect_error_mentions([&] { sph::read_snapshot(file, back, m); },
                        {file.string(), "non-finite position", "7"});
}

TEST_F(SnapshotTest, DimensionMismatchThrows) {
  const fs::path file = dir_ / "two.h5";
  sph::write_snapshot(file, random_store<2>(10, 10), some_meta());
  EXPECT_EQ(sph::read_snapshot_meta(file).dimension, 2);
  ParticleStore<3> ps;
  SnapshotMeta m;
  expect_error_mentions([&] { sph::read_snapshot(file, ps, m); }, {file.string(), "2-D", "3-D"});

  SnapshotMeta wrong = some_meta();
  wrong.dimension = 3;
  expect_error_mentions([&] { sph::write_snapshot(dir_ / "w.h5", random_store<2>(4, 1), wrong); },
                        {"w.h5", "dimension"});
}

TEST_F(SnapshotTest, XdmfSeries) {
  const fs::path xdmf = dir_ / "series.xdmf";
  std::vector<sph::XdmfEntry> entries;
  for (int k = 0; k < 3; ++k) {
    const fs::path f = dir_ / ("snap_" + std::to_string(k) + ".h5");
    SnapshotMeta m = some_meta();
    m.time = 0.5 * k;
    sph::write_snapshot(f, random_store<3>(100 + k, k), m);
    entries.push_back(sph::xdmf_entry(f, xdmf));
  }
  EXPECT_EQ(entries[1].file, fs::path("snap_1.h5"));
  EXPECT_EQ(entries[1].n, 101u);
  EXPECT_EQ(entries[1].dimension, 3);
  EXPECT_EQ(entries[2].time, 1.0);
  entries.push_back({"2d.h5", 2.5, 7, 2});
  sph::write_xdmf(xdmf, entries);
  EXPECT_FALSE(fs::exists(dir_ / "series.xdmf.tmp"));

  const std::string x = slurp(xdmf);
  EXPECT_NE(x.find("<Xdmf Version=\"3.0\""), std::string::npos);
  EXPECT_EQ(count(x, "CollectionType=\"Temporal\""), 1u);
  EXPECT_EQ(count(x, "GridType=\"Uniform\""), 4u);
  EXPECT_EQ(count(x, "TopologyType=\"Polyvertex\""), 4u);
  EXPECT_EQ(count(x, "GeometryType=\"XYZ\""), 3u);
  EXPECT_EQ(count(x, "GeometryType=\"XY\""), 1u);
  EXPECT_EQ(count(x, "<Time Value=\""), 4u);
  EXPECT_NE(x.find("<Time Value=\"2.5\"/>"), std::string::npos);
  EXPECT_NE(x.find("NumberOfElements=\"102\""), std::string::npos);
  EXPECT_NE(x.find("Dimensions=\"101 3\""), std::string::npos);
  EXPECT_NE(x.find("Dimensions=\"7 2\""), std::string::npos);
  EXPECT_EQ(count(x, ":/particles/position<"), 4u);
  for (const char *ds : {"velocity", "density", "pressure", "kind", "id"})
    EXPECT_EQ(count(x, std::string(":/particles/") + ds + "<"), 4u) << ds;
  EXPECT_NE(x.find(">snap_0.h5:/particles/position<"), std::string::npos);
  EXPECT_NE(x.find(">snap_2.h5:/particles/id<"), std::string::npos);
  EXPECT_NE(x.find(">2d.h5:/particles/velocity<"), std::string::npos);
  EXPECT_NE(x.find("Name=\"velocity\" AttributeType=\"Vector\""), std::string::npos);
  EXPECT_NE(x.find("Name=\"density\" AttributeType=\"Scalar\""), std::string::npos);
  EXPECT_NE(x.find("NumberType=\"UInt\" Precision=\"4\""), std::string::npos);
  EXPECT_NE(x.find("NumberType=\"UChar\" Precision=\"1\""), std::string::npos);

  expect_error_mentions(
      [&] {
        sph::write_xdmf(xdmf, {{"bad.h5", 0, 1, 4}});
      },
      {xdmf.string(), "dimension"});
  EXPECT_EQ(slurp(xdmf), x); // the old index is untouched
}

} // namespace

// The solid distance field (sph/solid_distance.hpp): written and read back exactly; a damaged or
// foreign file is an error naming the file.
TEST(SolidDistanceFile, RoundTripAndErrors) {
  const fs::path dir = fs::temp_directory_path() / "kcs_sph_solid_distance_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  sph::SolidDistance f;
  f.origin = {0.5, -0.25, 0.125};
  f.spacing = 0.04;
  f.n = {3, 2, 4};
  f.body = 3;
  f.exact_within = 0.104;
  for (int k = 0; k < 24; ++k)
    f.phi.push_back(float(k) * 0.01f - 0.1f);
  const fs::path file = dir / "hull_distance.h5";
  sph::write_solid_distance(file, f);
  EXPECT_FALSE(fs::exists(dir / "hull_distance.h5.tmp"));
  const sph::SolidDistance g = sph::read_solid_distance(file);
  EXPECT_EQ(g.origin, f.origin);
  EXPECT_EQ(g.spacing, f.spacing);
  EXPECT_EQ(g.n, f.n);
  EXPECT_EQ(g.body, f.body);
  EXPECT_EQ(g.exact_within, f.exact_within);
  EXPECT_EQ(g.phi, f.phi);
  // A snapshot is not a distance field; a truncated file is an error.
  sph::ParticleStore<2> ps;
  ps.add({0, 0}, sph::Kind::fluid, 1000, 0, 1);
  sph::SnapshotMeta m;
  sph::write_snapshot(dir / "snap.h5", ps, m);
  for (const fs::path &bad : {dir / "snap.h5", dir / "missing.h5"})
    try {
      sph::read_solid_distance(bad);
      ADD_FAILURE() << bad;
    } catch (const sph::SnapshotError &e) {
      EXPECT_NE(std::string(e.what()).find(bad.string()), std::string::npos) << e.what();
    }
  const auto size = fs::file_size(file);
  fs::resize_file(file, size / 2);
  EXPECT_THROW(sph::read_solid_distance(file), sph::SnapshotError);
  fs::remove_all(dir);
}

// The staging folder of kcs-prep and sph-post (sph/staging.hpp): nothing reaches the parent
// folder before commit(); what is left uncommitted goes with the object; a folder whose owner
// has gone goes when the next one is made, one whose owner lives stays, whatever its pid says
// here (a tool in another PID namespace, a container sharing the run folder); folders of other
// names stay.
TEST(StagingDir, CommitsOrLeavesTheParentAsItWas) {
  const fs::path dir = fs::temp_directory_path() / ("sph_staging_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  auto write = [](const fs::path &f, const std::string &text) {
    fs::create_directories(f.parent_path());
    std::ofstream(f) << text;
  };
  write(dir / "a.txt", "earlier");
  // The pid beyond any pid_max: no process of that pid here.
  const fs::path dead = dir / ".t-2147483647-0000dead";          // nobody holds its lock
  const fs::path dead_unlocked = dir / ".t-2147483647-00000001"; // killed before its .lock
  const fs::path elsewhere = dir / ".t-2147483647-0000a11e";     // its owner lives elsewhere
  const fs::path other = dir / ".t-notes";                       // not a staging folder
  for (const fs::path &d : {dead, dead_unlocked, elsewhere, other})
    fs::create_directories(d);
  write(dead / ".lock", "");
  write(elsewhere / ".lock", "");
  // The owner elsewhere: a child process holding the lock, as a tool does while it runs.
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const std::string elsewhere_lock = (elsewhere / ".lock").string();
  const pid_t owner = ::fork();
  ASSERT_GE(owner, 0);
  if (owner == 0) {
    const int fd = ::open(elsewhere_lock.c_str(), O_RDWR);
    const char ok = (fd >= 0 && ::flock(fd, LOCK_EX) == 0) ? '1' : '0';
    (void)!::write(ready[1], &ok, 1);
    ::pause();
    ::_exit(0);
  }
  char ok = 0;
  ASSERT_EQ(::read(ready[0], &ok, 1), 1);
  ::close(ready[0]);
  ::close(ready[1]);
  ASSERT_EQ(ok, '1') << "the child could not lock " << elsewhere;
  const std::string mine = ".t-" + std::to_string(::getpid()) + "-";
  auto staged_here = [&] {
    int n = 0;
    for (const auto &e : fs::directory_iterator(dir))
      n += e.path().filename().string().starts_with(mine);
    return n;
  };
  {
    const sph::StagingDir s(dir, ".t-");
    EXPECT_TRUE(s.path().filename().string().starts_with(mine)) << s.path();
    EXPECT_TRUE(fs::exists(s / ".lock"));
    EXPECT_FALSE(fs::exists(dead)) << "a dead process's staging folder is left";
    EXPECT_FALSE(fs::exists(dead_unlocked)) << "a dead process's staging folder is left";
    EXPECT_TRUE(fs::exists(elsewhere / ".lock")) << "a live process's staging folder was removed";
    EXPECT_TRUE(fs::exists(other)) << "a folder not of StagingDir's names was removed";
    {
      // A second tool at the same time: its own folder, and the first one's stays.
      const sph::StagingDir t(dir, ".t-");
      EXPECT_NE(t.path(), s.path());
      EXPECT_TRUE(fs::exists(s.path()));
    }
    write(s / "a.txt", "new");
    write(s / "sub/b.txt", "new b");
  } // a failure before commit: nothing moved
  EXPECT_EQ(slurp(dir / "a.txt"), "earlier");
  EXPECT_FALSE(fs::exists(dir / "sub"));
  EXPECT_EQ(staged_here(), 0);
  // The owner elsewhere killed: its folder goes with the next one made.
  ::kill(owner, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(owner, &status, 0), owner);
  {
    const sph::StagingDir s(dir, ".t-");
    EXPECT_FALSE(fs::exists(elsewhere)) << "a killed process's staging folder is left";
    write(s / "a.txt", "new");
    write(s / "sub/b.txt", "new b");
    s.commit({"a.txt", "sub/b.txt"});
  }
  EXPECT_EQ(slurp(dir / "a.txt"), "new");
  EXPECT_EQ(slurp(dir / "sub/b.txt"), "new b");
  EXPECT_EQ(staged_here(), 0);
  EXPECT_TRUE(fs::exists(other));
  fs::remove_all(dir);
}

// Tools making and cleaning staging folders in one parent at once: none loses its folder to
// another's clean-up, and the folders of those killed part-way go with the next one made.
TEST(StagingDir, ToolsAtOnceKeepTheirFoldersAndTheKilledOnesGo) {
  const fs::path dir =
      fs::temp_directory_path() / ("sph_staging_race_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  constexpr int tools = 4, rounds = 300;
  std::vector<pid_t> kids;
  for (int k = 0; k < tools + 2; ++k) {
    const pid_t kid = ::fork();
    ASSERT_GE(kid, 0);
    if (kid == 0) {
      // The last two stop (SIGSTOP) holding a folder each, and are killed below.
      int lost = 0;
      for (int r = 0; r < (k < tools ? rounds : 1); ++r) {
        const sph::StagingDir s(dir, ".t-");
        std::ofstream(s / "f") << r;
        if (k >= tools)
          ::raise(SIGSTOP);
        lost += !fs::exists(s / ".lock") || !fs::exists(s / "f");
      }
      ::_exit(lost == 0 ? 0 : 1);
    }
    kids.push_back(kid);
  }
  for (int k = 0; k < tools + 2; ++k) {
    int status = 0;
    if (k >= tools) {
      ASSERT_EQ(::waitpid(kids[k], &status, WUNTRACED), kids[k]);
      ASSERT_TRUE(WIFSTOPPED(status));
      ::kill(kids[k], SIGKILL);
      ASSERT_EQ(::waitpid(kids[k], &status, 0), kids[k]);
      continue;
    }
    ASSERT_EQ(::waitpid(kids[k], &status, 0), kids[k]);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << "tool " << k << " lost its staging folder to another's clean-up";
  }
  auto staging_folders = [&] {
    int n = 0;
    for (const auto &e : fs::directory_iterator(dir))
      n += e.path().filename().string().starts_with(".t-");
    return n;
  };
  EXPECT_GE(staging_folders(), 1) << "the killed tools' folders are already gone";
  { const sph::StagingDir s(dir, ".t-"); }
  EXPECT_EQ(staging_folders(), 0) << "a killed tool's staging folder is left";
  fs::remove_all(dir);
}
