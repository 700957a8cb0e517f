// sph-post's products on particle fields with a known answer (issue 4): particles fill
// z <= eta(x) = A cos(k x) at spacing dx, in columns whose top particle lies dx/2 below eta (so
// that each column's volume ends at eta); gauges, the iso-surface, the mean map and the hull
// profile must recover eta within dx/4; a linear velocity field must come back from the slices
// to round-off. Every VTK file is read back with VTK's readers (post::read_vtk).
#include <gtest/gtest.h>

#include <fcntl.h>
#include <sys/file.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <sstream>

#include "geom/box_scene.hpp"
#include "post/field.hpp"
#include "post/products.hpp"
#include "post/vtk_io.hpp"
#include "post/work_precision.hpp"
#include "sph/case.hpp"
#include "sph/run.hpp"
#include "sph/snapshot.hpp"
#include "sph/solid_distance.hpp"

namespace {

namespace fs = std::filesystem;
using sph::Real;

constexpr double dx = 0.02, A = 0.04, Lx = 0.8, Ly = 0.3, H = 0.2;
const double k_wave = 2 * std::numbers::pi / Lx;
double eta(double x, double c = 1.0) {
  return c * A * std::cos(k_wave * x);
}
// A linear velocity field (3D).
std::array<double, 3> u_lin(double x, double y, double z) {
  return {0.1 + 0.5 * x - 0.2 * y + 0.3 * z, -0.05 + 0.4 * x + 0.1 * z, 0.2 - 0.3 * y + 0.6 * z};
}

/// The breaking product (overturning water): a block of water 0.4 m long (x in [0.2, 0.6]),
/// 0.2 m wide (y in [0.05, 0.25]) and 5 dx thick, whose volume's underside lies at z_b, added
/// to the wavy layer (crests at z = A = 2 dx).
template <int D> void add_block(sph::ParticleStore<D> &ps, double z_b) {
  const Real m = Real(1000 * std::pow(dx, D));
  const int nj = D == 3 ? 10 : 1;
  for (int i = 0; i < 20; ++i)
    for (int j = 0; j < nj; ++j)
      for (int k = 0; k < 5; ++k) {
        std::array<Real, D> p;
        p[0] = Real(0.2 + (i + 0.5) * dx);
        if (D == 3)
          p[1] = Real(0.05 + (j + 0.5) * dx);
        p[D - 1] = Real(z_b + (k + 0.5) * dx);
        ps.add(p, sph::Kind::fluid, 1000, 0, m);
      }
}

class PostTest : public ::testing::Test {
protected:
  void SetUp() override {
    const auto *info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ =
        fs::temp_directory_path() / ("sph_post_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "run");
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  /// Fluid filling z <= c eta(x) over [0, Lx] x [0, Ly] x [-H, .]; `wall`: a ghost block
  /// (5 layers) at y < 0 from z = -H to z = 0.1 (a vertical hull side at y = 0).
  template <int D> sph::ParticleStore<D> wavy(double c, bool wall = false) {
    return fill<D>(c, wall, false);
  }
  /// `regular`: the plain lattice z = -H + (j + 1/2) dx, every site with z <= eta kept (each
  /// column's volume then ends within dx/2 of eta).
  template <int D> sph::ParticleStore<D> fill(double c, bool wall, bool regular) {
    sph::ParticleStore<D> ps;
    const Real rho = 1000, m = Real(rho * std::pow(dx, D));
    const int nx = int(std::lround(Lx / dx)), ny = D == 3 ? int(std::lround(Ly / dx)) : 1;
    for (int i = 0; i < nx; ++i)
      for (int j = 0; j < ny; ++j) {
        const double x = (i + 0.5) * dx, y = (j + 0.5) * dx, top = eta(x, c);
        std::vector<double> zs;
        if (regular)
          for (double z = -H + 0.5 * dx; z <= top; z += dx)
            zs.push_back(z);
        else
          for (double z = top - 0.5 * dx; z > -H; z -= dx)
            zs.push_back(z);
        for (double z : zs) {
          std::array<Real, D> p;
          p[0] = Real(x);
          if (D == 3)
            p[1] = Real(y);
          p[D - 1] = Real(z);
          const std::size_t n = ps.add(p, sph::Kind::fluid, rho, 0, m);
          if (D == 3) {
            const auto u = u_lin(p[0], p[1], p[2]);
            for (int d = 0; d < 3; ++d)
              ps.vel[d][n] = Real(u[d]);
          }
        }
      }
    if (wall && D == 3)
      for (int i = 0; i < nx; ++i)
        for (int j = 0; j < 5; ++j)
          for (double z = -H + 0.5 * dx; z < 0.1; z += dx) {
            std::array<Real, D> p;
            p[0] = Real((i + 0.5) * dx);
            p[1] = Real(-(j + 0.5) * dx);
            p[D - 1] = Real(z);
            ps.add(p, sph::Kind::ghost, rho, 0, m, 1);
          }
    return ps;
  }

  /// The breaking test's series: the wavy layer alone (t = 0), the block 4 dx above its crests
  /// (t = 0.5) and the block resting on a flat layer (t = 1).
  template <int D> void write_breaking_series() {
    write<D>(0, 0.0, wavy<D>(1.0));
    auto over = wavy<D>(1.0);
    add_block<D>(over, A + 4 * dx);
    write<D>(1, 0.5, over);
    auto resting = wavy<D>(0.0);
    add_block<D>(resting, 0.0);
    write<D>(2, 1.0, resting);
  }

  template <int D> void write(int n, double t, const sph::ParticleStore<D> &ps) {
    sph::SnapshotMeta meta;
    meta.time = t;
    meta.step = n;
    meta.dx = dx;
    meta.h = 2 * dx;
    meta.c0 = 20;
    meta.rho0 = 1000;
    meta.case_name = "wavy";
    char name[32];
    std::snprintf(name, sizeof name, "snap_%06d.h5", n);
    sph::write_snapshot(dir_ / "run" / name, ps, meta);
  }

  sph::Case make_case(int D, const std::string &post) {
    std::ostringstream s;
    s << "[scene]\nname = 'wavy'\ndimension = " << D << "\n[geometry]\ndx = " << dx << "\n"
      << "[[geometry.fluid]]\nmin = " << (D == 3 ? "[0, 0, -0.2]" : "[0, -0.2]")
      << "\nmax = " << (D == 3 ? "[0.8, 0.3, 0]" : "[0.8, 0]") << "\n[numerics]\nt_end = 1\n"
      << "[post]\n"
      << post;
    return sph::parse_case(s.str(), dir_ / "case.toml");
  }

  /// [[post.gauge]] entries G0, G1, ... at (x, 0.15) for each x.
  static std::string gauges_at(const std::vector<double> &xs) {
    std::string s;
    for (std::size_t g = 0; g < xs.size(); ++g)
      s += "[[post.gauge]]\nname = 'G" + std::to_string(g) + "'\nposition = [" +
           std::to_string(xs[g]) + ", 0.15]\n";
    return s;
  }

  post::PostReport run(const sph::Case &c, const std::string &products) {
    return post::make_products(c, dir_ / "run", dir_ / "post", post::parse_products(products));
  }

  /// Rows of a CSV (lines starting with '#' skipped), first row the header.
  std::vector<std::vector<std::string>> csv(const fs::path &f) {
    std::ifstream in(f);
    std::vector<std::vector<std::string>> rows;
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == '#')
        continue;
      std::vector<std::string> r;
      std::stringstream ss(line);
      std::string cell;
      while (std::getline(ss, cell, ','))
        r.push_back(cell);
      rows.push_back(r);
    }
    return rows;
  }

  fs::path dir_;
};

TEST_F(PostTest, GaugesRecoverTheElevation3D) {
  write<3>(0, 0.0, wavy<3>(1.0));
  write<3>(1, 0.5, wavy<3>(-0.5));
  const std::vector<double> xs{0.2, 0.3, 0.4, 0.5, 0.6}; // x_p, 2h and more from the block's ends
  run(make_case(3, "gauges = true\n" + gauges_at(xs)), "gauges");
  const auto rows = csv(dir_ / "post" / "gauges.csv");
  ASSERT_EQ(rows.size(), 3u);
  ASSERT_EQ(rows[0][1], "G0");
  const double c[2] = {1.0, -0.5};
  double worst = 0;
  for (int t = 0; t < 2; ++t)
    for (int g = 0; g < 5; ++g)
      worst = std::max(worst, std::abs(std::stod(rows[t + 1][g + 1]) - eta(xs[g], c[t])));
  std::printf("3D gauges: largest |z - eta| = %.3g dx\n", worst / dx);
  for (int t = 0; t < 2; ++t)
    for (int g = 0; g < 5; ++g)
      EXPECT_NEAR(std::stod(rows[t + 1][g + 1]), eta(xs[g], c[t]), dx / 4)
          << "gauge " << g << " at t index " << t;
}

// A run killed by Ctrl-C leaves its staging folder behind; the next run removes it, but not
// the staging folder of a run still going (its lock held), even where its pid is of no process
// here (a run in another container on the same folder).
TEST_F(PostTest, StagingOfAKilledRunIsRemoved) {
  write<3>(0, 0.0, wavy<3>(1.0));
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0)
    ::_exit(0);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child); // now a process that no longer exists
  const std::string pid = std::to_string(child);
  const fs::path dead = dir_ / "post" / (".staging-" + pid + "-0000dead");
  const fs::path alive = dir_ / "post" / (".staging-" + pid + "-0000a11e");
  for (const fs::path &d : {dead, alive}) {
    fs::create_directories(d / ".work");
    std::ofstream(d / "gauges.csv") << "half a file\n";
    std::ofstream(d / ".lock");
  }
  const int lock = ::open((alive / ".lock").c_str(), O_RDWR); // the run still going
  ASSERT_GE(lock, 0);
  ASSERT_EQ(::flock(lock, LOCK_EX), 0);
  post::make_products(make_case(3, ""), dir_ / "run", dir_ / "post", post::parse_products("none"));
  ::close(lock);
  EXPECT_FALSE(fs::exists(dead));
  EXPECT_TRUE(fs::exists(alive / "gauges.csv"));
  EXPECT_TRUE(fs::exists(dir_ / "post" / "series_summary.csv"));
}

TEST_F(PostTest, SeriesSummaryNamesTheSnapshotFolder) {
  // Products made away from the snapshots (sph-post --out ELSEWHERE --run DIR/run): the series
  // summary names the folder read, and sph-post --compare ELSEWHERE finds the snapshots by it.
  write<3>(0, 0.0, wavy<3>(1.0));
  post::make_products(make_case(3, ""), dir_ / "run", dir_ / "elsewhere" / "post",
                      post::parse_products("none"));
  std::ifstream in(dir_ / "elsewhere" / "post" / "series_summary.csv");
  std::string first;
  std::getline(in, first);
  const fs::path run = fs::weakly_canonical(dir_ / "run");
  EXPECT_EQ(first, "# snapshots: " + run.string());
  EXPECT_EQ(post::compared_snapshot_dir(dir_ / "elsewhere"), run);
  const auto rows = csv(dir_ / "elsewhere" / "post" / "series_summary.csv");
  ASSERT_EQ(rows.size(), 2u); // the header and the one snapshot
  EXPECT_EQ(rows[1][0], "snap_000000.h5");
}

TEST_F(PostTest, GaugeMeansOverTheWindow) {
  // eta_n = c_n A cos(kx); the window [0.5, 1.5] s holds c = 0.5, -0.5, 0.25: mean 1/12, standard
  // deviation sqrt(((5/12)^2 + (7/12)^2 + (2/12)^2) / 3) = 0.4249, times eta(x).
  const double cs[] = {1.0, 0.5, -0.5, 0.25, -1.0};
  for (int n = 0; n < 5; ++n)
    write<3>(n, 0.5 * n, wavy<3>(cs[n]));
  const std::vector<double> xs{0.1, 0.3, 0.45}; // eta = 0.71 A, -0.71 A, -0.92 A
  run(make_case(3, "gauges = true\nmean_map_start = 0.5\nmean_map_end = 1.5\n" + gauges_at(xs)),
      "gauges");
  const auto rows = csv(dir_ / "post" / "gauges_mean.csv");
  ASSERT_EQ(rows.size(), 4u);
  ASSERT_EQ(rows[0], (std::vector<std::string>{"gauge", "x_p", "y_p", "mean", "std", "min", "max",
                                               "samples"}));
  const double mean_c = 1.0 / 12, std_c = std::sqrt((25.0 + 49.0 + 4.0) / 144.0 / 3.0);
  for (int g = 0; g < 3; ++g) {
    const auto &r = rows[g + 1];
    EXPECT_EQ(r[0], "G" + std::to_string(g));
    EXPECT_EQ(r[7], "3");
    const double e = eta(xs[g]);
    EXPECT_NEAR(std::stod(r[3]), mean_c * e, dx / 4) << r[0];
    EXPECT_NEAR(std::stod(r[4]), std_c * std::abs(e), dx / 4) << r[0];
    EXPECT_NEAR(std::stod(r[5]), std::min(-0.5 * e, 0.5 * e), dx / 4) << r[0];
    EXPECT_NEAR(std::stod(r[6]), std::max(-0.5 * e, 0.5 * e), dx / 4) << r[0];
  }
}

TEST_F(PostTest, ForcesFromTheRunsMonitors) {
  // sph-run's monitors.csv beside the snapshots: force_hull_x = 1, 2, 3, 4, 5 N at t = 0, 0.5,
  // ..., 2 s and force_hull_z = 10 t; the window [0.5, 1.5] s holds x = 2, 3, 4 (mean 3, std
  // sqrt(2/3)) and z = 5, 10, 15. A row cut short by a kill is left out; other columns are not
  // forces.
  write<3>(0, 0.0, wavy<3>(1.0));
  {
    std::ofstream m(dir_ / "run" / "monitors.csv");
    m << "time,max_speed,force_hull_x,force_hull_y,force_hull_z,reflected\n";
    for (int r = 0; r < 5; ++r)
      m << 0.5 * r << ",1," << r + 1 << ",0," << 5.0 * r << ",0\n";
    m << "2.5,1,99";
  }
  run(make_case(3, "forces = true\nmean_map_start = 0.5\nmean_map_end = 1.5\n"), "forces");
  const auto rows = csv(dir_ / "post" / "forces_mean.csv");
  ASSERT_EQ(rows.size(), 4u);
  ASSERT_EQ(rows[0], (std::vector<std::string>{"column", "mean", "std", "min", "max", "samples"}));
  EXPECT_EQ(rows[1][0], "force_hull_x");
  EXPECT_DOUBLE_EQ(std::stod(rows[1][1]), 3.0);
  EXPECT_NEAR(std::stod(rows[1][2]), std::sqrt(2.0 / 3.0), 1e-7);
  EXPECT_DOUBLE_EQ(std::stod(rows[1][3]), 2.0);
  EXPECT_DOUBLE_EQ(std::stod(rows[1][4]), 4.0);
  EXPECT_EQ(rows[1][5], "3");
  EXPECT_EQ(rows[3][0], "force_hull_z");
  EXPECT_DOUBLE_EQ(std::stod(rows[3][1]), 10.0);
  EXPECT_TRUE(fs::exists(dir_ / "post" / "forces.png"));
  // An open window ends at the last snapshot (t = 1 s), not at the log's last row: x = 2, 3.
  write<3>(2, 1.0, wavy<3>(1.0));
  run(make_case(3, "forces = true\nmean_map_start = 0.5\n"), "forces");
  const auto open = csv(dir_ / "post" / "forces_mean.csv");
  ASSERT_EQ(open.size(), 4u);
  EXPECT_DOUBLE_EQ(std::stod(open[1][1]), 2.5);
  EXPECT_EQ(open[1][5], "2");
  // Without the log: an error naming it, and what is there stays.
  fs::remove(dir_ / "run" / "monitors.csv");
  try {
    run(make_case(3, "forces = true\n"), "forces");
    FAIL() << "no error for a missing monitors.csv";
  } catch (const std::exception &e) {
    EXPECT_NE(std::string(e.what()).find("monitors.csv"), std::string::npos) << e.what();
  }
  EXPECT_EQ(csv(dir_ / "post" / "forces_mean.csv").size(), 4u);
  // A log without a force column: an error that says so.
  std::ofstream(dir_ / "run" / "monitors.csv") << "time,max_speed\n0,0\n";
  try {
    run(make_case(3, "forces = true\n"), "forces");
    FAIL() << "no error for a log without forces";
  } catch (const std::exception &e) {
    EXPECT_NE(std::string(e.what()).find("no force_ column"), std::string::npos) << e.what();
  }
}

TEST_F(PostTest, RegularLatticeGaugesAndIsoSurface3D) {
  write<3>(0, 0.0, fill<3>(1.0, false, true));
  std::string post = "gauges = true\nfree_surface = true\n";
  for (int g = 0; g < 21; ++g)
    post += "[[post.gauge]]\nname = 'G" + std::to_string(g) + "'\nposition = [" +
            std::to_string(0.2 + 0.02 * g) + ", 0.15]\n";
  run(make_case(3, post), "gauges,free_surface");
  const auto rows = csv(dir_ / "post" / "gauges.csv");
  double worst = 0;
  for (int g = 0; g < 21; ++g)
    worst = std::max(worst, std::abs(std::stod(rows[1][g + 1]) - eta(0.2 + 0.02 * g)));
  const post::VtkContent v = post::read_vtk(dir_ / "post/free_surface/free_surface_000000.vtp");
  double worst_iso = 0;
  for (const auto &p : v.coords)
    if (p[0] > 0.1 && p[0] < 0.7 && p[1] > 0.1 && p[1] < 0.2 && p[2] > -H / 2)
      worst_iso = std::max(worst_iso, std::abs(p[2] - eta(p[0])));
  std::printf("regular lattice: gauges %.3g dx, iso-surface %.3g dx\n", worst / dx, worst_iso / dx);
  EXPECT_LT(worst, dx / 4);
  EXPECT_LT(worst_iso, dx / 4);
}

TEST_F(PostTest, GaugesAndContourIn2D) {
  write<2>(0, 0.0, wavy<2>(1.0));
  std::string post = "gauges = true\nfree_surface = true\n";
  for (int g = 0; g < 5; ++g)
    post += "[[post.gauge]]\nname = 'G" + std::to_string(g) + "'\nposition = [" +
            std::to_string(0.2 + 0.1 * g) + "]\n";
  run(make_case(2, post), "gauges,free_surface");
  const auto rows = csv(dir_ / "post" / "gauges.csv");
  ASSERT_EQ(rows.size(), 2u);
  for (int g = 0; g < 5; ++g)
    EXPECT_NEAR(std::stod(rows[1][g + 1]), eta(0.2 + 0.1 * g), dx / 4);
  // The contour line: a polyline (x, z, 0); its points away from the ends follow eta.
  const post::VtkContent v = post::read_vtk(dir_ / "post/free_surface/free_surface_000000.vtp");
  ASSERT_GT(v.points, 50u);
  EXPECT_GT(v.cells, 0u);
  EXPECT_NE(v.strings.at("frame").find("x_p"), std::string::npos);
  int checked = 0;
  double worst = 0, worst_gauge = 0;
  for (int g = 0; g < 5; ++g)
    worst_gauge = std::max(worst_gauge, std::abs(std::stod(rows[1][g + 1]) - eta(0.2 + 0.1 * g)));
  for (const auto &p : v.coords) {
    EXPECT_EQ(p[2], 0.0);
    if (p[0] > 0.1 && p[0] < 0.7 && p[1] > -H / 2) {
      EXPECT_NEAR(p[1], eta(p[0]), dx / 4) << "at x = " << p[0];
      worst = std::max(worst, std::abs(p[1] - eta(p[0])));
      ++checked;
    }
  }
  std::printf("2D gauges: largest |z - eta| = %.3g dx; contour (%d points): %.3g dx\n",
              worst_gauge / dx, checked, worst / dx);
  EXPECT_GT(checked, 40);
}

TEST_F(PostTest, IsoSurfaceFollowsTheWave3D) {
  write<3>(3, 0.25, wavy<3>(1.0));
  run(make_case(3, "free_surface = true\n"), "free_surface");
  const post::VtkContent v = post::read_vtk(dir_ / "post/free_surface/free_surface_000003.vtp");
  EXPECT_GT(v.cells, 1000u); // triangles
  EXPECT_DOUBLE_EQ(v.numbers.at("TimeValue"), 0.25);
  int checked = 0;
  double worst = 0;
  for (const auto &p : v.coords)
    if (p[0] > 0.1 && p[0] < 0.7 && p[1] > 0.1 && p[1] < 0.2 && p[2] > -H / 2) {
      worst = std::max(worst, std::abs(p[2] - eta(p[0])));
      ++checked;
    }
  EXPECT_GT(checked, 500);
  EXPECT_LT(worst, dx / 4);
  std::printf("3D iso-surface (%d points): largest |z - eta| = %.3g dx\n", checked, worst / dx);
  // The collection lists the snapshot with its time.
  std::ifstream pvd(dir_ / "post/free_surface.pvd");
  std::stringstream text;
  text << pvd.rdbuf();
  EXPECT_NE(text.str().find("timestep=\"0.25\""), std::string::npos);
  EXPECT_NE(text.str().find("free_surface/free_surface_000003.vtp"), std::string::npos);
}

TEST_F(PostTest, MeanMapEqualsTheAnalyticMean) {
  // eta_n = c_n A cos(kx); the window [0.5, 1.5] holds c = 0.5, -0.5, 0.25 (mean 1/12).
  const double cs[] = {1.0, 0.5, -0.5, 0.25, -1.0};
  for (int n = 0; n < 5; ++n)
    write<3>(n, 0.5 * n, wavy<3>(cs[n], true)); // t = 0, 0.5, 1, 1.5, 2; a wall at y = 0
  run(make_case(3, "mean_map = true\nmean_map_start = 0.5\nmean_map_end = 1.5\nlpp = 0.8\n"),
      "mean_map");
  const post::VtkContent v = post::read_vtk(dir_ / "post/mean_wave_height.vti");
  const double mean_c = (0.5 - 0.5 + 0.25) / 3;
  const auto &mean = v.arrays.at("mean_wave_height").values;
  const auto &wet = v.arrays.at("wet_fraction").values;
  ASSERT_EQ(mean.size(), std::size_t(v.dims[0]) * v.dims[1]);
  EXPECT_EQ(v.dims[2], 1);
  EXPECT_DOUBLE_EQ(v.spacing[0], dx / 2);
  int checked = 0;
  double worst = 0;
  for (int j = 0; j < v.dims[1]; ++j)
    for (int i = 0; i < v.dims[0]; ++i) {
      const double x = v.origin[0] + i * v.spacing[0], y = v.origin[1] + j * v.spacing[1];
      if (x < 0.1 || x > 0.7 || y < 0.5 * dx || y > 0.2)
        continue; // from dx/2 off the wall at y = 0 to 2h from the open side at y = 0.3
      const std::size_t m = i + std::size_t(v.dims[0]) * j;
      EXPECT_EQ(wet[m], 1.0);
      worst = std::max(worst, std::abs(mean[m] - eta(x, mean_c)));
      ++checked;
    }
  EXPECT_GT(checked, 500);
  EXPECT_LT(worst, dx / 4);
  std::printf("mean map (%d nodes): largest |mean - analytic| = %.3g dx\n", checked, worst / dx);
  EXPECT_TRUE(fs::exists(dir_ / "post/mean_wave_height.png"));
}

TEST_F(PostTest, SliceReproducesALinearVelocityField) {
  write<3>(0, 0.0, wavy<3>(1.0));
  write<3>(1, 0.1, wavy<3>(1.0));
  run(make_case(3, "slices = true\nslice_x = [0.15, 0.65]\n"), "slices");
  for (int q = 0; q < 2; ++q) {
    const double xs = q == 0 ? 0.15 : 0.65;
    const post::VtkContent v =
        post::read_vtk(dir_ / "post/slices" / ("slice_" + std::to_string(q) + "_000001.vti"));
    EXPECT_EQ(v.dims[0], 1);
    EXPECT_DOUBLE_EQ(v.origin[0], xs);
    const auto &vel = v.arrays.at("velocity");
    ASSERT_EQ(vel.components, 3);
    int checked = 0;
    double worst = 0;
    for (int k = 0; k < v.dims[2]; ++k)
      for (int j = 0; j < v.dims[1]; ++j) {
        const double y = v.origin[1] + j * v.spacing[1], z = v.origin[2] + k * v.spacing[2];
        if (y < 0.08 || y > 0.22 || z < -H + 0.08 || z > eta(xs) - 0.08)
          continue; // 2h and more from the block's faces and the free surface
        const std::size_t m = j + std::size_t(v.dims[1]) * k;
        const auto u = u_lin(xs, y, z);
        for (int c = 0; c < 3; ++c)
          worst = std::max(worst, std::abs(vel.values[3 * m + c] - u[c]));
        ++checked;
      }
    EXPECT_GT(checked, 20);
    EXPECT_LT(worst, 2e-6) << "slice " << q; // float round-off on |u| ~ 0.5 m/s
    std::printf("slice %d (%d nodes): largest |u - u_linear| = %.3g m/s\n", q, checked, worst);
    // Above the surface: NaN (no fluid).
    const std::size_t top = std::size_t(v.dims[1]) * (v.dims[2] - 1) + v.dims[1] / 2;
    EXPECT_TRUE(std::isnan(vel.values[3 * top]));
    EXPECT_LT(v.arrays.at("indicator").values[top], 0.5);
  }
  EXPECT_TRUE(fs::exists(dir_ / "post/slice_1.pvd"));
}

TEST_F(PostTest, ParticlesKeepEveryField) {
  auto ps = wavy<3>(1.0);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ps.rho[i] = Real(1000 + 0.001 * i);
    ps.p[i] = Real(i % 97);
  }
  write<3>(7, 1.5, ps);
  run(make_case(3, "particles = true\nx_fp = 0.8\nx_direction = '-x'\nwater_level = -0.1\n"),
      "particles");
  const post::VtkContent v = post::read_vtk(dir_ / "post/particles/particles_000007.vtp");
  ASSERT_EQ(v.points, ps.size());
  EXPECT_EQ(v.cells, ps.size());
  for (const char *a : {"velocity", "density", "pressure", "mass", "kind", "body", "id"})
    EXPECT_TRUE(v.arrays.count(a)) << a;
  const auto &id = v.arrays.at("id").values;
  std::size_t checked = 0;
  for (std::size_t r = 0; r < v.points; r += 37) {
    const std::size_t i = std::size_t(id[r]); // the stored id is the original index here
    ASSERT_LT(i, ps.size());
    EXPECT_FLOAT_EQ(float(v.arrays.at("density").values[r]), ps.rho[i]);
    EXPECT_FLOAT_EQ(float(v.arrays.at("pressure").values[r]), ps.p[i]);
    // Product frame: x_p = -(x - 0.8), y_p = y, z_p = z + 0.1; u_p = -u.
    EXPECT_NEAR(v.coords[r][0], 0.8 - ps.pos[0][i], 1e-6);
    EXPECT_NEAR(v.coords[r][1], ps.pos[1][i], 1e-6);
    EXPECT_NEAR(v.coords[r][2], ps.pos[2][i] + 0.1, 1e-6);
    EXPECT_FLOAT_EQ(float(v.arrays.at("velocity").values[3 * r]), -ps.vel[0][i]);
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  EXPECT_NE(v.strings.at("frame").find("x_p = -(x - 0.8)"), std::string::npos);
}

TEST_F(PostTest, HullProfileAtAWall) {
  write<3>(0, 0.0, wavy<3>(1.0, true));
  run(make_case(3, "hull_profile = true\nlpp = 0.8\nhull_x_min = 0.2\nhull_x_max = 0.6\n"
                   "gauges = true\n[[post.gauge]]\nname = 'at_wall'\nposition = [0.35, 0.01]\n"
                   "[[post.gauge]]\nname = 'off_wall'\nposition = [0.45, 0.05]\n"),
      "hull_profile,gauges");
  // Gauges dx/2 and 2.5 dx off the wall: the wall-corrected column.
  const auto g = csv(dir_ / "post/gauges.csv");
  EXPECT_NEAR(std::stod(g[1][1]), eta(0.35), dx / 4);
  EXPECT_NEAR(std::stod(g[1][2]), eta(0.45), dx / 4);
  std::printf("gauges next to a wall: %.3g dx, %.3g dx\n",
              std::abs(std::stod(g[1][1]) - eta(0.35)) / dx,
              std::abs(std::stod(g[1][2]) - eta(0.45)) / dx);
  const auto rows = csv(dir_ / "post/hull_wave_profile.csv");
  ASSERT_EQ(rows[0][4], "z_p");
  ASSERT_EQ(rows.size(), 1u + 21u); // stations 0.2, 0.22, ..., 0.6
  double worst = 0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    const double x = std::stod(rows[r][1]);
    EXPECT_NEAR(std::stod(rows[r][4]), eta(x), dx / 4) << "at x = " << x;
    worst = std::max(worst, std::abs(std::stod(rows[r][4]) - eta(x)));
    EXPECT_NEAR(std::stod(rows[r][5]), std::stod(rows[r][4]) / 0.8, 1e-6);
  }
  std::printf("hull profile: largest |z - eta| = %.3g dx\n", worst / dx);
}

TEST_F(PostTest, HullProfileMeanAndItsFirstCrestAndTrough) {
  // eta_n = c_n A cos(kx) at a wall; the window [0.5, 1.5] s holds c = -0.5, -1, -0.75 (mean
  // -0.75): on the stations x = 0.1 to 0.7 the mean profile starts below the still level, rises
  // through z = 0 at x = 0.2 to its crest 0.75 A at 0.4 and falls through z = 0 at 0.6 to its
  // lowest, the last station (0.7). Snapshots at t = 0 and 2 s (c = 1) lie outside the window.
  const double cs[] = {1.0, -0.5, -1.0, -0.75, 1.0};
  for (int n = 0; n < 5; ++n)
    write<3>(n, 0.5 * n, wavy<3>(cs[n], true));
  run(make_case(3, "hull_profile = true\nlpp = 0.8\nhull_x_min = 0.1\nhull_x_max = 0.7\n"
                   "mean_map_start = 0.5\nmean_map_end = 1.5\n"),
      "hull_profile");
  const auto rows = csv(dir_ / "post/hull_wave_profile_mean.csv");
  ASSERT_EQ(rows[0],
            (std::vector<std::string>{"x_p", "x_over_lpp", "z_p", "z_over_lpp", "snapshots"}));
  ASSERT_EQ(rows.size(), 1u + 31u); // stations 0.1, 0.12, ..., 0.7
  post::Curve mean;
  double worst = 0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    const double x = std::stod(rows[r][0]), z = std::stod(rows[r][2]);
    EXPECT_EQ(rows[r][4], "3") << "at x = " << x;
    EXPECT_NEAR(z, eta(x, -0.75), dx / 4) << "at x = " << x;
    worst = std::max(worst, std::abs(z - eta(x, -0.75)));
    mean.x.push_back(std::stod(rows[r][1]));
    mean.y.push_back(std::stod(rows[r][3]));
  }
  std::printf("mean hull profile: largest |z - eta| = %.3g dx\n", worst / dx);
  // In x/Lpp and z/Lpp (Lpp = 0.8 m): the crest at 0.5 and the crossing at 0.75 within a
  // station (dx / Lpp = 0.025), the crest's height within dx/4.
  const post::ProfileExtrema e = post::first_crest_trough(mean);
  EXPECT_NEAR(e.crest_x, 0.4 / 0.8, dx / 0.8);
  EXPECT_NEAR(e.crest_z, 0.75 * A / 0.8, dx / 4 / 0.8);
  EXPECT_NEAR(e.down_x, 0.6 / 0.8, dx / 0.8);
  EXPECT_NEAR(e.trough_x, 0.7 / 0.8, 1e-9);
  EXPECT_TRUE(std::isnan(e.up_x));
  // The file's header states them.
  std::ifstream in(dir_ / "post/hull_wave_profile_mean.csv");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("over t in [0.5, 1.5] s (3 snapshots)"), std::string::npos) << text;
  EXPECT_NE(text.find("# first crest "), std::string::npos) << text;
  EXPECT_TRUE(fs::exists(dir_ / "post/hull_wave_profile.png"));
}

TEST_F(PostTest, HullProfileFollowsAFlaredSide) {
  // A side slanting in plan and flared, y_s(x, z) = 0.06 + 0.1 (x - 0.2) + 0.5 z (it leans out
  // by 0.5 m per metre of height, more than the KCS bow): ghosts fill the lattice sites behind it,
  // fluid those in front up to eta. With the hull's signed distance beside the snapshots
  // (kcs-prep's hull_distance.h5) the profile must find eta where the surface meets the side,
  // read dx outside it at each height, within dx/4 (at a flare of 1, 45 degrees, the overhang
  // biases the troughs up to 0.42 dx).
  constexpr double flare = 0.5;
  auto ys = [](double x, double z) { return 0.06 + 0.1 * (x - 0.2) + flare * z; };
  sph::ParticleStore<3> ps;
  const Real rho = 1000, m = Real(rho * dx * dx * dx);
  for (int i = 0; i < int(std::lround(Lx / dx)); ++i)
    for (int j = -20; j < int(std::lround(Ly / dx)); ++j) {
      const double x = (i + 0.5) * dx, y = (j + 0.5) * dx;
      for (double z = eta(x) - 0.5 * dx; z > -H; z -= dx)
        if (y >= ys(x, z))
          ps.add({Real(x), Real(y), Real(z)}, sph::Kind::fluid, rho, 0, m, 0);
      for (double z = -H + 0.5 * dx; z < 0.1; z += dx)
        if (y < ys(x, z) && y > ys(x, z) - 5 * dx)
          ps.add({Real(x), Real(y), Real(z)}, sph::Kind::ghost, rho, 0, m, 1);
    }
  write<3>(0, 0.0, ps);
  sph::SolidDistance sd;
  sd.origin = {0.0, -0.3, -0.2};
  sd.spacing = dx;
  sd.n = {41, 31, 16};
  sd.body = 1;
  sd.exact_within = 1;
  const double norm = std::sqrt(1 + 0.01 + flare * flare);
  for (std::int64_t k = 0; k < sd.n[2]; ++k)
    for (std::int64_t j = 0; j < sd.n[1]; ++j)
      for (std::int64_t i = 0; i < sd.n[0]; ++i) {
        const double x = sd.origin[0] + double(i) * dx, y = sd.origin[1] + double(j) * dx,
                     z = sd.origin[2] + double(k) * dx;
        sd.phi.push_back(float((y - ys(x, z)) / norm));
      }
  sph::write_solid_distance(dir_ / "run" / "hull_distance.h5", sd);
  const std::string spec = "hull_profile = true\nlpp = 0.8\nhull_x_min = 0.2\nhull_x_max = 0.6\n";
  run(make_case(3, spec + "hull_body = 1\n"), "hull_profile");
  const auto rows = csv(dir_ / "post/hull_wave_profile.csv");
  ASSERT_EQ(rows[0][3], "y_p");
  ASSERT_EQ(rows.size(), 1u + 21u);
  double worst = 0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    const double x = std::stod(rows[r][1]), z = std::stod(rows[r][4]);
    EXPECT_NEAR(z, eta(x), dx / 4) << "at x = " << x;
    // The reading point: dx outside the side at the height found.
    EXPECT_NEAR(std::stod(rows[r][3]), ys(x, z) + dx, 0.02 * dx) << "at x = " << x;
    worst = std::max(worst, std::abs(z - eta(x)));
  }
  std::printf("hull profile along a flared side: largest |z - eta| = %.3g dx\n", worst / dx);
  // Without the signed distance: the vertical column dx outside the ghosts' staircase at the
  // water line, printed for comparison (a wave that does not change along y is its best case;
  // at the KCS bow the two differ by up to 0.035 Lpp, see the README).
  fs::remove(dir_ / "run" / "hull_distance.h5");
  run(make_case(3, spec + "hull_body = 1\n"), "hull_profile");
  const auto ghost_rows = csv(dir_ / "post/hull_wave_profile.csv");
  double worst_ghost = 0;
  for (std::size_t r = 1; r < ghost_rows.size(); ++r)
    worst_ghost = std::max(
        worst_ghost, std::abs(std::stod(ghost_rows[r][4]) - eta(std::stod(ghost_rows[r][1]))));
  std::printf("... from the ghosts' staircase at the water line: %.3g dx\n", worst_ghost / dx);
  // The distance of another body than post.hull_body is an error naming the file.
  sph::write_solid_distance(dir_ / "run" / "hull_distance.h5", sd);
  try {
    run(make_case(3, spec + "hull_body = 2\n"), "hull_profile");
    FAIL() << "no error for the signed distance of another body";
  } catch (const post::PostError &e) {
    EXPECT_NE(std::string(e.what()).find("hull_distance.h5"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("hull_body = 2"), std::string::npos) << e.what();
  }
  // A truncated distance file is an error naming it, and the products already there stay.
  const auto before = fs::file_size(dir_ / "post/hull_wave_profile.csv");
  fs::resize_file(dir_ / "run" / "hull_distance.h5",
                  fs::file_size(dir_ / "run" / "hull_distance.h5") / 2);
  try {
    run(make_case(3, spec + "hull_body = 1\n"), "hull_profile");
    FAIL() << "no error for a truncated signed distance";
  } catch (const std::exception &e) {
    EXPECT_NE(std::string(e.what()).find("hull_distance.h5"), std::string::npos) << e.what();
  }
  EXPECT_EQ(fs::file_size(dir_ / "post/hull_wave_profile.csv"), before);
}

TEST_F(PostTest, SymmetryPlaneGetsMirrorImages) {
  // Half-ship scenes: no ghosts behind the centreplane y = 0; sph-post mirrors the particles
  // near it, as the solver does, so gauges and the map next to the plane stay exact.
  write<3>(0, 0.0, wavy<3>(1.0));
  std::ostringstream s;
  s << "[scene]\nname = 'half'\ndimension = 3\n[geometry]\ndx = " << dx << "\n"
    << "[geometry.tank]\nmin = [0, 0, -0.2]\nmax = [0.8, 0.3, 0.1]\nsymmetry_min_y = true\n"
    << "[[geometry.fluid]]\nmin = [0, 0, -0.2]\nmax = [0.8, 0.3, 0]\n[numerics]\nt_end = 1\n"
    << "[post]\ngauges = true\nmean_map = true\n[[post.gauge]]\nname = 'plane'\n"
    << "position = [0.3, 0.0]\n[[post.gauge]]\nname = 'near'\nposition = [0.5, 0.01]\n";
  const sph::Case c = sph::parse_case(s.str(), dir_ / "case.toml");
  run(c, "gauges,mean_map");
  const auto rows = csv(dir_ / "post/gauges.csv");
  EXPECT_NEAR(std::stod(rows[1][1]), eta(0.3), dx / 4);
  EXPECT_NEAR(std::stod(rows[1][2]), eta(0.5), dx / 4);
  const post::VtkContent v = post::read_vtk(dir_ / "post/mean_wave_height.vti");
  // The map covers the particles' extent (y_p from dx/2), not the mirror side.
  EXPECT_NEAR(v.origin[1], 0.5 * dx, 1e-9);
  double worst = 0;
  for (int j = 0; j < 8; ++j) // y_p from 0 to 2h - dx/2
    for (int i = 0; i < v.dims[0]; ++i) {
      const double x = v.origin[0] + i * v.spacing[0];
      if (x < 0.1 || x > 0.7)
        continue;
      const double z = v.arrays.at("mean_wave_height").values[i + std::size_t(v.dims[0]) * j];
      worst = std::max(worst, std::abs(z - eta(x)));
    }
  std::printf("symmetry plane: gauges %.3g, %.3g dx; map within 2h of the plane %.3g dx\n",
              std::abs(std::stod(rows[1][1]) - eta(0.3)) / dx,
              std::abs(std::stod(rows[1][2]) - eta(0.5)) / dx, worst / dx);
  EXPECT_LT(worst, dx / 4);
}

TEST_F(PostTest, KcsTable2) {
  const auto g = post::kcs_table2();
  ASSERT_EQ(g.size(), 15u);
  EXPECT_EQ(g[0].name, "WG1");
  EXPECT_DOUBLE_EQ(g[0].y, 0.188);
  EXPECT_DOUBLE_EQ(g[8].x, 0.850);
  EXPECT_DOUBLE_EQ(g[8].y, 1.214);
  EXPECT_DOUBLE_EQ(g[14].x, 2.732);
  EXPECT_DOUBLE_EQ(g[14].y, 1.275);
  EXPECT_EQ(g[3].group, g[5].group);
  EXPECT_NE(g[2].group, g[3].group);
}

TEST_F(PostTest, Table2GaugesOutsideTheDomainAreLeftOut) {
  write<3>(0, 0.0, wavy<3>(1.0));
  // FP at tank x = 0.1, particles in y [0.01, 0.29]: of Table 2 only WG1 (0, 0.188) lies
  // inside; the listed gauge is kept.
  run(make_case(3, "gauges = true\nkcs_table2 = true\nx_fp = 0.1\n[[post.gauge]]\n"
                   "name = 'mine'\nposition = [0.3, 0.15]\n"),
      "gauges");
  const auto rows = csv(dir_ / "post/gauges.csv");
  ASSERT_EQ(rows[0].size(), 3u);
  EXPECT_EQ(rows[0][1], "WG1");
  EXPECT_EQ(rows[0][2], "mine");
  EXPECT_NEAR(std::stod(rows[1][2]), eta(0.4), dx / 4);
}

// ---- bad input: a clear error naming the file or gauge; nothing already written changes ----

void expect_throw_mentioning(const std::function<void()> &f, const std::string &what) {
  try {
    f();
    ADD_FAILURE() << "no error; expected one mentioning " << what;
  } catch (const std::exception &e) {
    EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
  }
}

TEST_F(PostTest, BadInputIsNamedAndNothingIsOverwritten) {
  const sph::Case c = make_case(3, "gauges = true\n[[post.gauge]]\nname = 'far'\n"
                                   "position = [0.4, 2.5]\n");
  fs::create_directories(dir_ / "post");
  std::ofstream(dir_ / "post/gauges.csv") << "old\n";
  const auto unchanged = [&] {
    std::ifstream in(dir_ / "post/gauges.csv");
    std::string s;
    std::getline(in, s);
    EXPECT_EQ(s, "old");
    for (auto &e : fs::directory_iterator(dir_ / "post"))
      EXPECT_EQ(e.path().filename().string().find(".staging"), std::string::npos);
  };
  // Empty series.
  expect_throw_mentioning([&] { run(c, "gauges"); }, (dir_ / "run").string());
  unchanged();
  // A gauge outside the domain.
  write<3>(0, 0.0, wavy<3>(1.0));
  expect_throw_mentioning([&] { run(c, "gauges"); }, "gauge 'far'");
  unchanged();
  // A truncated file, then a foreign HDF5 file (valid HDF5, another format), then not HDF5.
  const sph::Case ok = make_case(3, "gauges = true\n[[post.gauge]]\nname = 'g'\n"
                                    "position = [0.4, 0.1]\n");
  write<3>(1, 1.0, wavy<3>(1.0));
  const fs::path f1 = dir_ / "run/snap_000001.h5";
  std::string bytes;
  {
    std::ifstream in(f1, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    bytes = s.str();
  }
  std::ofstream(f1, std::ios::binary | std::ios::trunc) << bytes.substr(0, bytes.size() / 2);
  expect_throw_mentioning([&] { run(ok, "gauges"); }, f1.string());
  unchanged();
  std::string foreign = bytes;
  const auto at = foreign.find("kcs-sph snapshot 1");
  ASSERT_NE(at, std::string::npos);
  foreign.replace(at, 7, "xyz-abc");
  std::ofstream(f1, std::ios::binary | std::ios::trunc) << foreign;
  expect_throw_mentioning([&] { run(ok, "gauges"); }, f1.string());
  unchanged();
  std::ofstream(f1, std::ios::binary | std::ios::trunc) << "not HDF5 at all\n";
  expect_throw_mentioning([&] { run(ok, "gauges"); }, f1.string());
  unchanged();
  std::ofstream(f1, std::ios::binary | std::ios::trunc) << bytes;
  // A full disk: every product file cut short (a file size limit of 64 bytes, the signal it
  // raises ignored). The run fails naming a file of the staging folder; nothing is replaced.
  {
    rlimit was{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &was), 0);
    rlimit small = was;
    small.rlim_cur = 64;
    auto *const old_handler = std::signal(SIGXFSZ, SIG_IGN);
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
    std::string error;
    try {
      run(ok, "gauges");
    } catch (const post::PostError &e) {
      error = e.what();
    }
    ::setrlimit(RLIMIT_FSIZE, &was);
    std::signal(SIGXFSZ, old_handler);
    EXPECT_NE(error.find("cannot write"), std::string::npos) << error;
    EXPECT_NE(error.find(".staging"), std::string::npos) << error;
    unchanged();
  }
  // Restored, the same run succeeds and replaces the file.
  run(ok, "gauges");
  EXPECT_EQ(csv(dir_ / "post/gauges.csv").size(), 3u);
  // A case of another lattice, then a snapshot of another run (twice the dx) in the folder.
  sph::Case coarser = ok;
  coarser.dx = 2 * dx;
  expect_throw_mentioning([&] { run(coarser, "gauges"); }, "snap_000000.h5: written with dx");
  {
    sph::SnapshotMeta meta;
    meta.time = 2;
    meta.dx = 2 * dx;
    meta.h = 4 * dx;
    meta.c0 = 20;
    meta.rho0 = 1000;
    meta.case_name = "wavy";
    sph::write_snapshot(dir_ / "run/snap_000002.h5", wavy<3>(1.0), meta);
  }
  expect_throw_mentioning([&] { run(ok, "gauges"); }, "snap_000002.h5: dx = ");
  EXPECT_EQ(csv(dir_ / "post/gauges.csv").size(), 3u);
  expect_throw_mentioning([] { post::parse_products("gauges,slicez"); }, "slicez");
}

TEST_F(PostTest, CaseKeysAreChecked) {
  expect_throw_mentioning([&] { make_case(3, "grid_spacing = 0.02\n"); }, "post.grid_spacing");
  expect_throw_mentioning([&] { make_case(3, "gauges = true\n"); }, "post.gauges");
  expect_throw_mentioning([&] { make_case(3, "slices = true\n"); }, "post.slices");
  expect_throw_mentioning([&] { make_case(3, "x_direction = 'x'\n"); }, "post.x_direction");
  expect_throw_mentioning([&] { make_case(3, "kcs_tabel2 = true\n"); }, "did you mean");
  const sph::Case c = make_case(3, "kcs_table2 = true\ngauges = true\nx_fp = 1.5\nlpp = 6.0702\n"
                                   "slice_x = [0.5]\n[[post.gauge]]\nname = 'mine'\n"
                                   "position = [0.1, 0.2]\ngroup = 'extra'\n");
  EXPECT_TRUE(c.post.gauges);
  EXPECT_EQ(post::gauge_list(c.post).size(), 16u);
  EXPECT_EQ(c.post.slice_x.size(), 1u);
  EXPECT_DOUBLE_EQ(c.post.x_fp, 1.5);
  EXPECT_TRUE(make_case(3, "breaking = true\n").post.breaking);
}

// Three snapshots: the wavy layer alone (nothing overturns), the block 4 dx above its crests
// (water over air over water), and the block resting on a flat layer (one body of water).
TEST_F(PostTest, BreakingFindsWaterStandingOverAir) {
  for (int D : {2, 3}) {
    fs::remove_all(dir_ / "run");
    fs::remove_all(dir_ / "post");
    fs::create_directories(dir_ / "run");
    if (D == 3)
      write_breaking_series<3>();
    else
      write_breaking_series<2>();
    run(make_case(D, "breaking = true\nmean_map_start = 0.25\n"), "breaking");
    const auto rows = csv(dir_ / "post" / "breaking.csv");
    ASSERT_EQ(rows.size(), 4u) << D << "D";
    ASSERT_EQ(rows[0][2], "area");
    const double area = D == 3 ? 0.4 * 0.2 : 0.4, volume = area * 5 * dx;
    EXPECT_EQ(rows[1][1], "0") << D << "D: the wavy layer alone overturns nowhere";
    EXPECT_EQ(rows[3][1], "0") << D << "D: the block resting on the water is not breaking";
    const double a = std::stod(rows[2][2]), v = std::stod(rows[2][3]);
    const double x0 = std::stod(rows[2][4]), x1 = std::stod(rows[2][5]);
    std::printf("%dD breaking: area %.4g (block %.4g), volume %.4g (%.4g), x_p %.3f to %.3f\n", D,
                a, area, v, volume, x0, x1);
    // The indicator's 0.5 level lies near the block's volume faces (within dx/2, the kernel's
    // smoothing of its edges and corners), sampled on nodes dx/2 apart.
    EXPECT_NEAR(x0, 0.2, 0.75 * dx) << D << "D";
    EXPECT_NEAR(x1, 0.6, 0.75 * dx) << D << "D";
    EXPECT_NEAR(a, area, 0.15 * area) << D << "D";
    EXPECT_NEAR(v, volume, 0.25 * volume) << D << "D";
    if (D == 3) {
      EXPECT_NEAR(std::stod(rows[2][6]), 0.25, 0.75 * dx);
      // The map: the share of the window's two snapshots in which each column overturns.
      const post::VtkContent m = post::read_vtk(dir_ / "post/breaking_map.vti");
      EXPECT_NE(m.strings.at("frame").find("x_p"), std::string::npos);
      // Run again over a window in which nothing overturns (the resting block alone): the map
      // of the earlier window is not left beside the new breaking.csv.
      const auto rep = run(make_case(D, "breaking = true\nmean_map_start = 0.75\n"), "breaking");
      EXPECT_FALSE(fs::exists(dir_ / "post/breaking_map.vti"));
      EXPECT_EQ(csv(dir_ / "post" / "breaking.csv").size(), 4u);
      for (const auto &f : rep.files)
        EXPECT_NE(f, fs::path("breaking_map.vti"));
    }
  }
}

} // namespace

namespace {

// Speed (issue 4: all products for one snapshot of 1 M particles in at most 10 s on the 2-core
// machine). Long, so it runs only with SPH_POST_BENCH=1:
//   SPH_POST_BENCH=1 OMP_WAIT_POLICY=passive build/bin/post_tests --gtest_filter='PostSpeed.*'
TEST(PostSpeed, AllProductsOfAMillionParticles) {
  if (!std::getenv("SPH_POST_BENCH"))
    GTEST_SKIP() << "set SPH_POST_BENCH=1 to run";
  const fs::path dir = fs::temp_directory_path() / ("sph_post_speed_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir / "run");
  // Tank 2.0 x 0.8 x 0.6 m at dx = 0.01 (960 000 fluid particles, surface z = 0.03 cos(pi x)),
  // a vertical hull side of 5 ghost layers at y < 0 (48 000 ghosts).
  const double d = 0.01, lx = 2.0, ly = 0.8, depth = 0.6;
  sph::ParticleStore<3> ps;
  const Real m = Real(1000 * d * d * d);
  ps.reserve(1010000);
  for (int i = 0; i < int(lx / d + 0.5); ++i)
    for (int j = 0; j < int(ly / d + 0.5); ++j) {
      const double x = (i + 0.5) * d, y = (j + 0.5) * d;
      for (double z = 0.03 * std::cos(std::numbers::pi * x) - 0.5 * d; z > -depth; z -= d) {
        const std::size_t n = ps.add({Real(x), Real(y), Real(z)}, sph::Kind::fluid, 1000, 0, m);
        ps.vel[0][n] = Real(1 + 0.1 * z);
        ps.vel[1][n] = Real(0.05 * x);
        ps.vel[2][n] = Real(0.01 * y);
      }
    }
  for (int i = 0; i < int(lx / d + 0.5); ++i)
    for (int j = 0; j < 5; ++j)
      for (double z = -depth + 0.5 * d; z < 0.15; z += d)
        ps.add({Real((i + 0.5) * d), Real(-(j + 0.5) * d), Real(z)}, sph::Kind::ghost, 1000, 0, m,
               1);
  sph::SnapshotMeta meta;
  meta.dx = d;
  meta.h = 2 * d;
  meta.c0 = 30;
  meta.case_name = "speed";
  sph::write_snapshot(dir / "run/snap_000000.h5", ps, meta);
  std::ostringstream s;
  s << "[scene]\nname = 'speed'\ndimension = 3\n[geometry]\ndx = 0.01\n[[geometry.fluid]]\n"
    << "min = [0, 0, -0.6]\nmax = [2, 0.8, 0]\n[numerics]\nt_end = 1\n[post]\nlpp = 2.0\n"
    << "gauges = true\nslices = true\nslice_x = [0.5, 1.0]\n";
  for (int g = 0; g < 15; ++g)
    s << "[[post.gauge]]\nname = 'G" << g << "'\nposition = [" << 0.1 + 0.12 * g << ", "
      << 0.1 + 0.04 * g << "]\ngroup = 'g" << g / 3 << "'\n";
  const sph::Case c = sph::parse_case(s.str(), dir / "case.toml");
  const auto t0 = std::chrono::steady_clock::now();
  const post::PostReport rep =
      post::make_products(c, dir / "run", dir / "post", post::parse_products("all"));
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%zu particles, all products: %.2f s;", ps.size(), wall);
  for (auto &[k, v] : rep.seconds)
    std::printf(" %s %.2f", k.c_str(), v);
  std::printf("\n");
  EXPECT_LT(wall, 10.0);
  if (std::getenv("SPH_POST_KEEP"))
    std::printf("products kept in %s\n", (dir / "post").c_str());
  else
    fs::remove_all(dir);
}

TEST_F(PostTest, GaugeSeriesFromTheRunsMonitors) {
  // A 2D dam break (column 0.2 x 0.4 m, dx 0.01) run by sph-run's driver for 0.3 s, snapshots
  // every 0.1 s, monitors every 0.02 s. The [post] frame is turned round (x_fp = 0.6, x_direction
  // -x) and lifted (water_level = 0.1): G0 at x_p = 0.5 is tank x = 0.1, in the column, where an
  // [[output.wave_gauge]] also stands; G1 at x_p = 0.2 is tank x = 0.4, dry until the surge comes.
  const std::string text = R"([scene]
name = "gauge_log"
dimension = 2
[fluid]
gravity = [0.0, -9.81]
expected_depth = 0.4
[geometry]
dx = 0.01
[geometry.tank]
min = [0.0, 0.0]
max = [0.8, 0.6]
[[geometry.fluid]]
min = [0.0, 0.0]
max = [0.2, 0.4]
[numerics]
h_over_dx = 1.3
t_end = 0.3
[output]
snapshot_interval = 0.1
monitor_interval = 0.02
[[output.wave_gauge]]
name = "tank_G0"
position = [0.1]
[post]
gauges = true
x_fp = 0.6
x_direction = "-x"
water_level = 0.1
[[post.gauge]]
name = "G0"
position = [0.5]
[[post.gauge]]
name = "G1"
position = [0.2]
)";
  const sph::Case c = sph::parse_case(text, dir_ / "case.toml");
  {
    geom::FillReport rep;
    const sph::ParticleStore<2> ps = geom::fill_box_scene<2>(c, &rep);
    sph::SnapshotMeta m;
    m.dx = c.dx;
    m.h = rep.h;
    m.c0 = rep.c0;
    m.rho0 = c.density;
    m.case_text = c.source_text;
    m.case_name = c.name;
    sph::write_snapshot(dir_ / "particles.h5", ps, m);
  }
  sph::RunOptions opt;
  opt.out_dir = dir_ / "run";
  opt.input = dir_ / "particles.h5";
  sph::run_case(c, opt);

  // sph-run's log: the [post] gauge G0 is the tank gauge at the same point less water_level, to
  // the last printed digit (no ghost near: the wall-corrected reading is the plain one).
  const auto mon = post::read_csv_columns(dir_ / "run" / "monitors.csv",
                                          {"time", "eta_tank_G0", "gauge_G0", "gauge_G1"}, "");
  ASSERT_EQ(mon[0].size(), 16u); // t = 0, 0.02, ..., 0.3
  for (std::size_t r = 0; r < mon[0].size(); ++r)
    EXPECT_NEAR(mon[2][r], mon[1][r] - 0.1, 1e-8) << "t = " << mon[0][r];

  std::vector<std::string> said;
  const auto products = post::parse_products("gauges");
  post::make_products(c, dir_ / "run", dir_ / "post", products,
                      [&](const std::string &m) { said.push_back(m); });
  const auto dense = csv(dir_ / "post" / "gauges.csv");
  ASSERT_EQ(dense.size(), 1u + 16u) << "the monitors' 16 rows";
  // Physics: at t = 0 the column stands 0.4 m high (z_p 0.3) at G0 and G1 is dry; the column
  // falls, and the surge reaches tank x = 0.4 within 0.3 s.
  EXPECT_NEAR(std::stod(dense[1][1]), 0.3, 0.01 / 4);
  EXPECT_EQ(dense[1][2], "nan");
  EXPECT_LT(std::stod(dense[16][1]), 0.3 - 0.05);
  EXPECT_GT(std::stod(dense[16][2]), -0.1);
  std::size_t wet = 1;
  while (wet < dense.size() && dense[wet][2] == "nan")
    ++wet;
  std::printf("dam break, monitored gauges at t = 0.3 s: G0 %s m, G1 %s m (z_p); G1 wet from "
              "t = %s s\n",
              dense[16][1].c_str(), dense[16][2].c_str(),
              wet < dense.size() ? dense[wet][0].c_str() : "-");
  bool from_log = false;
  for (const auto &m : said)
    from_log |= m.find("gauges: from sph-run's") != std::string::npos;
  EXPECT_TRUE(from_log);

  // Without the log the snapshots give the series (4 rows): the log agrees with them at their
  // times within dx/1000 (the rule sph-post applies) and here within 1e-9 m.
  fs::rename(dir_ / "run" / "monitors.csv", dir_ / "monitors.csv");
  post::make_products(c, dir_ / "run", dir_ / "post", products);
  const auto sparse = csv(dir_ / "post" / "gauges.csv");
  ASSERT_EQ(sparse.size(), 1u + 4u);
  for (std::size_t n = 1; n < sparse.size(); ++n)
    for (int k : {1, 2}) {
      const std::size_t r = 1 + 5 * (n - 1); // t = 0.1 (n - 1)
      ASSERT_EQ(sparse[n][0], dense[r][0]);
      if (sparse[n][k] == "nan")
        EXPECT_EQ(dense[r][k], "nan");
      else
        EXPECT_NEAR(std::stod(dense[r][k]), std::stod(sparse[n][k]), 1e-9)
            << "t = " << sparse[n][0] << ", gauge " << k;
    }

  // A log that disagrees at a snapshot's time (G0 moved by dx/100 at t = 0.1 s), or lacks a
  // gauge's column: the snapshots, with a warning that names the gauge.
  {
    const auto head = post::read_csv_header(dir_ / "monitors.csv", "");
    const auto g0 = std::find(head.begin(), head.end(), "gauge_G0");
    ASSERT_NE(g0, head.end());
    const std::size_t col = std::size_t(g0 - head.begin());
    std::ifstream in(dir_ / "monitors.csv");
    std::ofstream out(dir_ / "run" / "monitors.csv");
    std::string line;
    std::getline(in, line);
    out << line << "\n";
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      for (std::string cell; std::getline(ss, cell, ',');)
        f.push_back(cell);
      if (std::abs(std::stod(f[0]) - 0.1) < 1e-9) {
        std::ostringstream v;
        v.precision(9);
        v << std::stod(f[col]) + 1e-4;
        f[col] = v.str();
      }
      for (std::size_t k = 0; k < f.size(); ++k)
        out << (k ? "," : "") << f[k];
      out << "\n";
    }
  }
  said.clear();
  post::make_products(c, dir_ / "run", dir_ / "post", products,
                      [&](const std::string &m) { said.push_back(m); });
  EXPECT_EQ(csv(dir_ / "post" / "gauges.csv").size(), 1u + 4u);
  bool warned = false;
  for (const auto &m : said)
    warned |= m.find("disagrees") != std::string::npos && m.find("G0") != std::string::npos;
  EXPECT_TRUE(warned);
  std::ofstream(dir_ / "run" / "monitors.csv") << "time,max_speed,gauge_G0\n0,0,0.3\n";
  said.clear();
  post::make_products(c, dir_ / "run", dir_ / "post", products,
                      [&](const std::string &m) { said.push_back(m); });
  EXPECT_EQ(csv(dir_ / "post" / "gauges.csv").size(), 1u + 4u);
  warned = false;
  for (const auto &m : said)
    warned |= m.find("no column for G1") != std::string::npos;
  EXPECT_TRUE(warned);
}

TEST_F(PostTest, WindowOptionReplacesTheCasesWindow) {
  // sph-post --window T0,T1 (post::apply_window): GaugeMeansOverTheWindow's series, eta_n = c_n A
  // cos(kx) at t = 0, 0.5, ..., 2 s, averaged over the window given instead of the case's
  // [0, 0.5] s. Text that is not a window, and a window that holds no snapshot, are errors that
  // quote it, and the case's window stays as it was.
  const double cs[] = {1.0, 0.5, -0.5, 0.25, -1.0};
  for (int n = 0; n < 5; ++n)
    write<3>(n, 0.5 * n, wavy<3>(cs[n]));
  const std::vector<double> xs{0.1};
  const double e = eta(xs[0]);
  sph::Case c =
      make_case(3, "gauges = true\nmean_map_start = 0.0\nmean_map_end = 0.5\n" + gauges_at(xs));
  post::apply_window("1.5,end", c.post); // c = 0.25, -1: mean -0.375
  EXPECT_DOUBLE_EQ(c.post.mean_map_start, 1.5);
  EXPECT_DOUBLE_EQ(c.post.mean_map_end, 0.0);
  EXPECT_NO_THROW(post::check_window(c.post, dir_ / "run"));
  run(c, "gauges");
  auto rows = csv(dir_ / "post" / "gauges_mean.csv");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1][7], "2");
  EXPECT_NEAR(std::stod(rows[1][3]), -0.375 * e, dx / 4);
  post::apply_window("0.5,1.5", c.post); // c = 0.5, -0.5, 0.25: mean 1/12
  EXPECT_DOUBLE_EQ(c.post.mean_map_start, 0.5);
  EXPECT_DOUBLE_EQ(c.post.mean_map_end, 1.5);
  run(c, "gauges");
  rows = csv(dir_ / "post" / "gauges_mean.csv");
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[1][7], "3");
  EXPECT_NEAR(std::stod(rows[1][3]), e / 12, dx / 4);
  for (const std::string bad :
       {"2", "2,1", "1,1", "a,3", "-1,2", "1,2,3", "1,nan", ",2", "1,2x", "1,inf", ""}) {
    expect_throw_mentioning([&] { post::apply_window(bad, c.post); }, "--window '" + bad + "'");
    EXPECT_DOUBLE_EQ(c.post.mean_map_start, 0.5) << bad;
    EXPECT_DOUBLE_EQ(c.post.mean_map_end, 1.5) << bad;
  }
  post::apply_window("2.1,3", c.post);
  expect_throw_mentioning([&] { post::check_window(c.post, dir_ / "run"); },
                          (dir_ / "run").string());
  expect_throw_mentioning([&] { post::check_window(c.post, dir_ / "run"); },
                          "5 snapshots span t = 0 to 2 s");
}

} // namespace
