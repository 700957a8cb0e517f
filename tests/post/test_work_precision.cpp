// The KCS error against run time (post/work_precision.hpp) on products with a known answer: a
// "fine" and a "coarse" run folder whose hull wave profiles differ by a constant 0.002 Lpp (both
// linear in x, so that interpolation between the grids is exact) and whose WG1 differs by 10 %,
// with rows outside the time window that must be left out.
#include <gtest/gtest.h>

#include <unistd.h>

#include <array>
#include <cmath>
#include <fstream>
#include <string>

#include "post/work_precision.hpp"
#include "sph/particles.hpp"
#include "sph/snapshot.hpp"

namespace {

namespace fs = std::filesystem;

class WorkPrecision : public ::testing::Test {
protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("sph_wp_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  /// A run folder: one snapshot (for the case name and dx), run_log.csv, and the two products.
  /// Profile z/Lpp = 0.01 + 0.02 x/Lpp + offset at x/Lpp = 0, spacing, ..., 1; WG1 = wg1 m. In
  /// the window's rows only; at t = 0.5 s (outside it) both are 1.0.
  fs::path make_run(const std::string &name, double dx, double spacing, double offset, double wg1,
                    double wall) {
    const fs::path d = dir_ / name;
    fs::create_directories(d / "post");
    sph::ParticleStore<3> ps;
    ps.add({0.0f, 0.0f, 0.0f}, sph::Kind::fluid, 1000.0f, 0.0f, 1.0f);
    sph::SnapshotMeta m;
    m.dx = dx;
    m.h = 2 * dx;
    m.c0 = 30;
    m.case_name = name;
    sph::write_snapshot(d / "snap_000000.h5", ps, m);
    std::ofstream(d / "run_log.csv") << "snapshot,time,step,particles,threads,wall_s,cpu_s\n"
                                     << "0,0,0,1000,2,0,0\n"
                                     << "1,2,500,1200,2," << wall << "," << 1.9 * wall << "\n"
                                     << "2,2.1,5"; // a row cut short by a kill: left out
    std::ofstream p(d / "post" / "hull_wave_profile.csv");
    p << "# wave profile\n# frame\ntime,x_p,x_over_lpp,y_p,z_p,z_over_lpp\n";
    for (double t : {0.5, 1.5, 2.0})
      for (int k = 0; k * spacing <= 1.0 + 1e-9; ++k) {
        const double x = k * spacing;
        const double z = t < 1 ? 1.0 : 0.01 + 0.02 * x + offset;
        p << t << "," << 6 * x << "," << x << ",0.1," << 6 * z << "," << z << "\n";
      }
    p << "2.0,6,1,0.1,nan,nan\n"; // a dry point: left out
    std::ofstream g(d / "post" / "gauges.csv");
    g << "# wave gauges\ntime,WG1,WG2\n";
    for (double t : {0.5, 1.5, 1.6, 1.7, 1.8, 1.9, 2.0})
      g << t << "," << (t < 1 ? 1.0 : wg1) << ",0.5\n";
    return d;
  }

  fs::path dir_;
};

TEST_F(WorkPrecision, AgainstTheFinestRun) {
  const fs::path coarse = make_run("kcs_coarse", 0.04, 0.02, 0.002, 0.072, 100);
  const fs::path fine = make_run("kcs_fine", 0.02, 0.01, 0.0, 0.08, 1000);
  // The coarse run is listed first: the reference is the one of smallest dx all the same.
  const auto rows = post::kcs_work_precision({coarse, fine}, 6.0, 1.0, 0.0);
  ASSERT_EQ(rows.size(), 8u);
  for (const auto &r : rows) {
    EXPECT_EQ(r.scene, "kcs_fine");
    EXPECT_NE(r.figures.find("reference=kcs_fine"), std::string::npos) << r.figures;
    if (r.variant == "kcs_fine") {
      EXPECT_DOUBLE_EQ(r.error, 0.0) << r.error_name;
      EXPECT_DOUBLE_EQ(r.wall_s, 1000.0);
      EXPECT_NEAR(r.resolution, 300.0, 1e-9);
    } else {
      EXPECT_EQ(r.variant, "kcs_coarse");
      EXPECT_EQ(r.particles, 1200u); // the last whole row of run_log.csv
      EXPECT_EQ(r.steps, 500);
      EXPECT_DOUBLE_EQ(r.wall_s, 100.0);
      EXPECT_NE(r.figures.find("cpu_s=190"), std::string::npos) << r.figures;
      // The profile rises along the hull and stays above zero: its first crest is its last
      // point, and it has no trough.
      EXPECT_NE(r.figures.find("first_crest_at_x_over_lpp=1;"), std::string::npos) << r.figures;
      EXPECT_NE(r.figures.find("first_trough_at_x_over_lpp=nan"), std::string::npos) << r.figures;
      EXPECT_NEAR(r.resolution, 150.0, 1e-9);
    }
  }
  auto error = [&](const std::string &variant, const std::string &name) {
    for (const auto &r : rows)
      if (r.variant == variant && r.error_name == name)
        return r.error;
    return -1.0;
  };
  EXPECT_NEAR(error("kcs_coarse", "hull_profile_rms"), 0.002, 1e-12);
  // ||0.002|| / ||0.01 + 0.02 x|| over the fine grid's 101 points.
  double norm = 0;
  for (int k = 0; k <= 100; ++k)
    norm += std::pow(0.01 + 0.02 * k * 0.01, 2);
  EXPECT_NEAR(error("kcs_coarse", "hull_profile_rel_l2"), std::sqrt(101 * 0.002 * 0.002 / norm),
              1e-12);
  EXPECT_NEAR(error("kcs_coarse", "wg1_mean_rel"), 0.1, 1e-12);
  EXPECT_NEAR(error("kcs_coarse", "wg1_rms_rel"), 0.1, 1e-12);
  {
    // A run whose profile covers the forward half only (x/Lpp <= 0.5): its relative error
    // divides by the reference's norm over the same 51 points, not over all 101.
    const fs::path half = make_run("kcs_half", 0.03, 0.02, 0.002, 0.072, 50);
    std::ofstream p(half / "post" / "hull_wave_profile.csv", std::ios::trunc);
    p << "# wave profile\n# frame\ntime,x_p,x_over_lpp,y_p,z_p,z_over_lpp\n";
    for (double t : {1.5, 2.0})
      for (int k = 0; k <= 25; ++k) {
        const double x = k * 0.02, z = 0.01 + 0.02 * x + 0.002;
        p << t << "," << 6 * x << "," << x << ",0.1," << 6 * z << "," << z << "\n";
      }
    p.close();
    double norm_half = 0;
    for (int k = 0; k <= 50; ++k)
      norm_half += std::pow(0.01 + 0.02 * k * 0.01, 2);
    bool found = false;
    for (const auto &r : post::kcs_work_precision({coarse, fine, half}, 6.0, 1.0, 0.0))
      if (r.variant == "kcs_half" && r.error_name == "hull_profile_rel_l2") {
        found = true;
        EXPECT_NEAR(r.error, std::sqrt(51 * 0.002 * 0.002 / norm_half), 1e-12);
        EXPECT_NE(r.figures.find("profile_points=51;"), std::string::npos) << r.figures;
      }
    EXPECT_TRUE(found);
  }

  // The CSV has the verification scenes' header and one line per row.
  const fs::path csv = dir_ / "out" / "work_precision.csv";
  post::write_work_precision(csv, rows);
  std::ifstream in(csv);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "scene,variant,resolution,dx,particles,steps,wall_s,error_name,error,figures");
  int n = 0;
  while (std::getline(in, line))
    ++n;
  EXPECT_EQ(n, 8);
  EXPECT_FALSE(fs::exists(csv.string() + ".tmp"));
}

TEST_F(WorkPrecision, ARunGoneOnIsChargedToTheWindowsEnd) {
  // The coarse run went on to t = 3 s (sph-run --resume latest --t-end 3) after its products
  // were made to t = 2 s: its cost is the t = 2 s row, not the last one.
  const fs::path coarse = make_run("kcs_coarse", 0.04, 0.02, 0.002, 0.072, 100);
  const fs::path fine = make_run("kcs_fine", 0.02, 0.01, 0.0, 0.08, 1000);
  std::ofstream(coarse / "run_log.csv") << "snapshot,time,step,particles,threads,wall_s,cpu_s\n"
                                        << "0,0,0,1000,2,0,0\n"
                                        << "1,2,500,1200,2,100,190\n"
                                        << "2,3,800,1300,2,160,300\n";
  const auto rows = post::kcs_work_precision({coarse, fine}, 6.0, 1.0, 0.0);
  ASSERT_EQ(rows.size(), 8u);
  for (const auto &r : rows)
    if (r.variant == "kcs_coarse") {
      EXPECT_EQ(r.steps, 500);
      EXPECT_EQ(r.particles, 1200u);
      EXPECT_DOUBLE_EQ(r.wall_s, 100.0);
      EXPECT_NE(r.figures.find("t_run=2;"), std::string::npos) << r.figures;
    }
  EXPECT_EQ(post::read_run_cost(coarse / "run_log.csv").step, 800); // no window: the last row
  EXPECT_EQ(post::read_run_cost(coarse / "run_log.csv", 2.5).step, 500);
  EXPECT_EQ(post::read_run_cost(coarse / "run_log.csv", 1.0).step, 0);
}

// The piecewise-linear profile through `knots` (x ascending from 0 to 1) sampled every 0.005.
post::Curve sampled_every_0005(const std::vector<std::array<double, 2>> &knots) {
  post::Curve through; // Curve::at interpolates linearly between its points
  for (const auto &[x, z] : knots) {
    through.x.push_back(x);
    through.y.push_back(z);
  }
  post::Curve c;
  for (int k = 0; k <= 200; ++k) {
    c.x.push_back(0.005 * k);
    c.y.push_back(through.at(c.x.back()));
  }
  return c;
}

// The first crest and trough of a profile (Fig. 6's reading) on z = 0.02 cos(2 pi (x - 0.1) / 0.5)
// sampled every 0.005: crest 0.02 at x = 0.1, z = 0 at 0.225, trough -0.02 at 0.35, z = 0 again
// at 0.475 (the sampled crossings within the chord's error, 1e-4 here).
TEST(ProfileExtrema, FirstCrestAndTroughOfACosine) {
  const double pi = 3.14159265358979323846;
  post::Curve c;
  for (int k = 0; k <= 120; ++k) {
    c.x.push_back(0.005 * k);
    c.y.push_back(0.02 * std::cos(2 * pi * (0.005 * k - 0.1) / 0.5));
  }
  auto check = [](const post::ProfileExtrema &e) {
    EXPECT_NEAR(e.crest_x, 0.1, 1e-12);
    EXPECT_NEAR(e.crest_z, 0.02, 1e-12);
    EXPECT_NEAR(e.down_x, 0.225, 1e-4);
    EXPECT_NEAR(e.trough_x, 0.35, 1e-12);
    EXPECT_NEAR(e.trough_z, -0.02, 1e-12);
    EXPECT_NEAR(e.up_x, 0.475, 1e-4);
  };
  check(post::first_crest_trough(c));
  // A stem below the still level ahead of it (as the coarse KCS profile's first station) is
  // passed over: the crest is still the one at 0.1, not the up-crossing's first point.
  post::Curve stem = c;
  stem.x.insert(stem.x.begin(), {-0.02, -0.01});
  stem.y.insert(stem.y.begin(), {-0.03, -0.01});
  check(post::first_crest_trough(stem));
  // A profile that never comes back up after the trough: no up-crossing.
  post::Curve cut;
  for (std::size_t k = 0; k < c.x.size() && c.x[k] <= 0.4; ++k) {
    cut.x.push_back(c.x[k]);
    cut.y.push_back(c.y[k]);
  }
  const auto e = post::first_crest_trough(cut);
  EXPECT_NEAR(e.trough_x, 0.35, 1e-12);
  EXPECT_TRUE(std::isnan(e.up_x));
  // A dip below zero of depth `dip` between a low stem (0.005) and the bow hump (0.021 at 0.15),
  // then the trough -0.015 at 0.35.
  auto stem_dip_hump = [](double dip) {
    return post::first_crest_trough(sampled_every_0005({{0.0, 0.005},
                                                        {0.03, 0.005},
                                                        {0.05, -dip},
                                                        {0.07, 0.0},
                                                        {0.15, 0.021},
                                                        {0.25, 0.0},
                                                        {0.35, -0.015},
                                                        {0.5, 0.0},
                                                        {1.0, 0.004}}));
  };
  // 0.0005, a fortieth of the hump: the crest is the hump, the trough the real one after it,
  // not the dip.
  const auto pd = stem_dip_hump(0.0005);
  EXPECT_NEAR(pd.crest_x, 0.15, 1e-9);
  EXPECT_NEAR(pd.crest_z, 0.021, 1e-9);
  EXPECT_NEAR(pd.down_x, 0.25, 1e-6);
  EXPECT_NEAR(pd.trough_x, 0.35, 1e-9);
  // 0.0025, more than a tenth of the hump: a trough; the stem's crest and its dip are read.
  const auto dd = stem_dip_hump(0.0025);
  EXPECT_NEAR(dd.crest_z, 0.005, 1e-9);
  EXPECT_NEAR(dd.trough_x, 0.05, 1e-9);
  // A profile shaped as the coarse KCS one (piecewise linear through these knots, sampled
  // every 0.005): a stem below zero, two humps (0.0207 at 0.026, 0.020 at 0.1), z = 0 at 0.217,
  // a wiggle on the way down (0.31), the first trough -0.0156 at 0.409, and a deeper one at 0.78
  // before the profile comes up through zero at 0.93.
  const std::vector<std::array<double, 2>> knots{
      {0.0, -0.017},   {0.01, 0.014},   {0.026, 0.0207},  {0.04, 0.013},    {0.1, 0.020},
      {0.217, 0.0},    {0.31, -0.0080}, {0.316, -0.0079}, {0.409, -0.0156}, {0.55, -0.005},
      {0.78, -0.0158}, {0.93, 0.0},     {1.0, 0.006}};
  const post::Curve kcs = sampled_every_0005(knots);
  const auto k = post::first_crest_trough(kcs);
  EXPECT_NEAR(k.crest_x, 0.025, 0.0051); // the sample nearest the knot at 0.026
  EXPECT_NEAR(k.down_x, 0.217, 0.001);   // the chord between the samples 0.215 and 0.22
  EXPECT_NEAR(k.trough_x, 0.41, 1e-9);   // the sample nearest 0.409
  EXPECT_LT(k.trough_z, -0.015);
  EXPECT_NEAR(k.up_x, 0.93, 0.005);
  // The coarse deep tank's profile (stop 28, fr035_coarse_side_w224_d344, knots read off its
  // mean): on the way down a shelf at 0.31 that is the lowest point within 0.05 of itself but
  // rises by only 0.0008 (1/8 dx) before the profile comes lower; the trough is at 0.415, not
  // on the shelf (nor at the stern's -0.0095, which is higher).
  const std::vector<std::array<double, 2>> deep_knots{
      {0.0, -0.0174},   {0.005, 0.0136}, {0.066, 0.0208},  {0.196, 0.0},    {0.31, -0.0093},
      {0.325, -0.0085}, {0.36, -0.0090}, {0.415, -0.0205}, {0.49, -0.0092}, {0.60, -0.0040},
      {0.82, -0.0095},  {0.935, 0.0},    {1.0, 0.006}};
  post::Curve deep = sampled_every_0005(deep_knots);
  const auto d = post::first_crest_trough(deep);
  EXPECT_NEAR(d.crest_x, 0.065, 1e-9);
  EXPECT_NEAR(d.down_x, 0.196, 0.001);
  EXPECT_NEAR(d.trough_x, 0.415, 1e-9);
  EXPECT_NEAR(d.trough_z, -0.0205, 1e-9);
  // The same shelf 0.004 deep (a fifth of the crest's 0.0208 + 0.0093 over it): a trough.
  for (std::size_t k = 0; k < deep.x.size(); ++k)
    if (deep.x[k] > 0.31 + 1e-9 && deep.x[k] < 0.36 - 1e-9)
      deep.y[k] = -0.0093 + 0.004 * std::sin(3.14159265358979 * (deep.x[k] - 0.31) / 0.05);
  EXPECT_NEAR(post::first_crest_trough(deep).trough_x, 0.31, 1e-9);
  // Above zero throughout: a crest, no trough; below zero throughout: nothing.
  post::Curve up{{0.0, 0.1, 0.2}, {0.01, 0.03, 0.02}};
  const auto u = post::first_crest_trough(up);
  EXPECT_DOUBLE_EQ(u.crest_x, 0.1);
  EXPECT_TRUE(std::isnan(u.down_x) && std::isnan(u.trough_x) && std::isnan(u.trough_z));
  post::Curve down{{0.0, 0.1}, {-0.01, -0.02}};
  EXPECT_TRUE(std::isnan(post::first_crest_trough(down).crest_x));
}

TEST_F(WorkPrecision, MissingProductNamesTheFile) {
  const fs::path fine = make_run("kcs_fine", 0.02, 0.01, 0.0, 0.08, 1000);
  const fs::path coarse = make_run("kcs_coarse", 0.04, 0.02, 0.002, 0.072, 100);
  fs::remove(coarse / "post" / "gauges.csv");
  try {
    post::kcs_work_precision({fine, coarse}, 6.0, 1.0, 0.0);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error &e) {
    EXPECT_NE(std::string(e.what()).find((coarse / "post" / "gauges.csv").string()),
              std::string::npos)
        << e.what();
  }
  fs::remove(fine / "run_log.csv");
  EXPECT_THROW(post::read_run_cost(fine / "run_log.csv"), std::runtime_error);
  // A window with no data is an error, not a silent zero.
  EXPECT_THROW(post::mean_hull_profile(fine / "post" / "hull_wave_profile.csv", 3.0, 4.0),
               std::runtime_error);
}

TEST_F(WorkPrecision, AnOpenEndIsTheRunsCommonEnd) {
  // The coarse run's products go on to t = 3 s with other values (WG1 5 m, the profile at
  // 1 Lpp): an open window end cuts both runs at the fine run's last sample, t = 2 s, so that
  // the errors are those over [1, 2] s and the coarse run is charged its t = 2 s row.
  const fs::path coarse = make_run("kcs_coarse", 0.04, 0.02, 0.002, 0.072, 100);
  const fs::path fine = make_run("kcs_fine", 0.02, 0.01, 0.0, 0.08, 1000);
  {
    std::ofstream p(coarse / "post" / "hull_wave_profile.csv", std::ios::app);
    for (double t : {2.5, 3.0})
      for (int k = 0; k <= 50; ++k)
        p << t << "," << 6 * 0.02 * k << "," << 0.02 * k << ",0.1,6,1\n";
    std::ofstream(coarse / "post" / "gauges.csv", std::ios::app) << "2.5,5,0.5\n3,5,0.5\n";
    std::ofstream(coarse / "run_log.csv") << "snapshot,time,step,particles,threads,wall_s,cpu_s\n"
                                          << "0,0,0,1000,2,0,0\n"
                                          << "1,2,500,1200,2,100,190\n"
                                          << "2,3,800,1300,2,160,300\n";
  }
  for (const auto &order :
       {std::vector<fs::path>{coarse, fine}, std::vector<fs::path>{fine, coarse}}) {
    const auto rows = post::kcs_work_precision(order, 6.0, 1.0, 0.0);
    ASSERT_EQ(rows.size(), 8u);
    for (const auto &r : rows) {
      EXPECT_NE(r.figures.find(";t1=2;t1_asked=end;"), std::string::npos) << r.figures;
      if (r.variant != "kcs_coarse")
        continue;
      EXPECT_EQ(r.steps, 500);
      EXPECT_DOUBLE_EQ(r.wall_s, 100.0);
      if (r.error_name == "hull_profile_rms") {
        EXPECT_NEAR(r.error, 0.002, 1e-12);
      }
      if (r.error_name == "wg1_mean_rel" || r.error_name == "wg1_rms_rel") {
        EXPECT_NEAR(r.error, 0.1, 1e-12) << r.error_name;
      }
    }
  }
  double last = 0; // the latest time averaged, with the window open and closed
  post::mean_hull_profile(coarse / "post" / "hull_wave_profile.csv", 1.0, 0.0, &last);
  EXPECT_DOUBLE_EQ(last, 3.0);
  post::mean_hull_profile(coarse / "post" / "hull_wave_profile.csv", 1.0, 2.6, &last);
  EXPECT_DOUBLE_EQ(last, 2.5);
  // A closed end past both runs' ends keeps what each has: the coarse run's later rows count.
  for (const auto &r : post::kcs_work_precision({coarse, fine}, 6.0, 1.0, 3.0))
    if (r.variant == "kcs_coarse" && r.error_name == "wg1_mean_rel") {
      EXPECT_GT(r.error, 1.0);
      EXPECT_EQ(r.steps, 800);
    }
}

TEST_F(WorkPrecision, ProductsMadeAwayFromTheSnapshots) {
  // sph-post --out FINE_POST --run SNAPS: the snapshots and run_log.csv stay in SNAPS, the
  // products go to FINE_POST/post, whose series_summary.csv names SNAPS.
  const fs::path coarse = make_run("kcs_coarse", 0.04, 0.02, 0.002, 0.072, 100);
  const fs::path fine = make_run("kcs_fine", 0.02, 0.01, 0.0, 0.08, 1000);
  const fs::path snaps = dir_ / "snaps, fine"; // a comma in the name, as --compare may be given
  const fs::path products = dir_ / "fine_post";
  fs::create_directories(snaps);
  fs::rename(fine / "snap_000000.h5", snaps / "snap_000000.h5");
  fs::rename(fine / "run_log.csv", snaps / "run_log.csv");
  fs::rename(fine, products);
  std::ofstream(products / "post" / "series_summary.csv")
      << "# snapshots: " << snaps.string() << "\nfile,time\nsnap_000000.h5,0\n";
  EXPECT_EQ(post::compared_snapshot_dir(products), snaps);
  const auto rows = post::kcs_work_precision({coarse, products}, 6.0, 1.0, 0.0);
  ASSERT_EQ(rows.size(), 8u);
  for (const auto &r : rows)
    if (r.variant == "kcs_fine") {
      EXPECT_DOUBLE_EQ(r.wall_s, 1000.0); // SNAPS/run_log.csv
      EXPECT_NEAR(r.resolution, 300.0, 1e-9);
    }
  // Snapshots moved into DIR/run with their run_log.csv: both are read there.
  fs::create_directories(coarse / "run");
  fs::rename(coarse / "snap_000000.h5", coarse / "run" / "snap_000000.h5");
  std::ofstream(coarse / "run" / "run_log.csv")
      << "snapshot,time,step,particles,threads,wall_s,cpu_s\n1,2,700,1200,2,70,140\n";
  for (const auto &r : post::kcs_work_precision({coarse, products}, 6.0, 1.0, 0.0))
    if (r.variant == "kcs_coarse") {
      EXPECT_EQ(r.steps, 700);
    }
  // The recorded folder emptied: the error names DIR and the recorded folder.
  fs::remove(snaps / "snap_000000.h5");
  try {
    post::compared_snapshot_dir(products);
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error &e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(products.string()), std::string::npos) << m;
    EXPECT_NE(m.find(snaps.string()), std::string::npos) << m;
  }
}

TEST_F(WorkPrecision, FolderListKeepsNamesWithCommas) {
  for (const char *d : {"a", "b,c", "d"})
    fs::create_directories(dir_ / d);
  const std::string a = (dir_ / "a").string(), bc = (dir_ / "b,c").string(),
                    dd = (dir_ / "d").string();
  const auto v = post::split_folder_list(a + "," + bc + ",," + dd + ",");
  ASSERT_EQ(v.size(), 3u);
  EXPECT_EQ(v[0], dir_ / "a");
  EXPECT_EQ(v[1], dir_ / "b,c");
  EXPECT_EQ(v[2], dir_ / "d");
  try {
    post::split_folder_list(a + "," + (dir_ / "e").string() + ",f");
    ADD_FAILURE() << "no error";
  } catch (const std::runtime_error &e) {
    // The piece and, as a name with commas, the rest of the list.
    const std::string m = e.what();
    EXPECT_NE(m.find("'" + (dir_ / "e").string() + "'"), std::string::npos) << m;
    EXPECT_NE(m.find("'" + (dir_ / "e").string() + ",f'"), std::string::npos) << m;
  }
  EXPECT_TRUE(post::split_folder_list(",").empty());
}

} // namespace
