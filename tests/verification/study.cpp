// The verification study of issue 2: every scene at three or more resolutions and, for the dam
// break, both integrators and two h/dx ratios. Writes, per scene, DIR/<scene>/work_precision.csv
// and work_precision.png (error against wall time), plus the Buchner P1 signal plot.
//
//   verification_study [--out DIR] [--scene NAME] [--threads N]
#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

#include "scenes.hpp"

namespace fs = std::filesystem;
using verify::Variant;

static void plot(const fs::path &dir, const std::string &scene) {
  // gnuplot (package gnuplot-nox): error against wall time, one line per variant and error,
  // each point labelled with its resolution. The series go to small files beside the CSV.
  std::map<std::string, std::vector<std::vector<std::string>>> series; // "variant error" -> rows
  for (auto &row : verify::read_rows(dir / "work_precision.csv"))
    if (row.size() >= 9)
      series[row[1] + " " + row[7]].push_back(row);
  if (series.empty())
    return;
  const fs::path gp = dir / "work_precision.gp";
  std::ofstream g(gp);
  g << "set terminal pngcairo size 900,600 noenhanced\n"
    << "set output '" << (dir / "work_precision.png").string() << "'\n"
    << "set logscale xy\nset xlabel 'wall time [s]'\nset ylabel 'error'\nset grid\n"
    << "set title '" << scene << ": error against run time (labels: resolution)'\n"
    << "set key outside right\nplot ";
  int k = 0;
  for (auto &[name, rows] : series) {
    const fs::path dat = dir / ("series_" + std::to_string(k) + ".dat");
    std::ofstream d(dat);
    for (auto &r : rows)
      d << r[6] << " " << r[8] << " " << r[2] << "\n";
    g << (k ? ", " : "") << "'" << dat.string() << "' using 1:2 with linespoints title '" << name
      << "', '' using 1:2:3 with labels offset 1,1 notitle";
    ++k;
  }
  g << "\n";
  g.close();
  if (std::system(("gnuplot '" + gp.string() + "' 2>/dev/null").c_str()) != 0)
    std::fprintf(stderr, "gnuplot failed for %s (install gnuplot-nox)\n", scene.c_str());
}

static void plot_buchner(const fs::path &dir, const fs::path &run_dir, const fs::path &ref) {
  const fs::path gp = dir / "P1_pressure.gp";
  std::ofstream g(gp);
  g << "set datafile separator ','\nset terminal pngcairo size 900,500 noenhanced\n"
    << "set output '" << (dir / "P1_pressure.png").string() << "'\n"
    << "set xlabel 't sqrt(g/H)'\nset ylabel 'p / (rho g H)'\nset grid\nset xrange [0:4.2]\n"
    << "set title 'Buchner dam break, right wall: experiment at P1 (y = 0.16 m), SPH at 5 "
       "heights'\n"
    << "set key top left\n";
  const std::string sim = ", '" + (run_dir / "P1.csv").string() + "' every ::1 using ";
  g << "plot '" << ref.string() << "' using 1:2 every ::1 with points pt 7 title 'experiment P1'"
    << sim << "1:2 with lines lw 3 title 'SPH 0.16 m'" << sim << "1:3 with lines title 'SPH 0.10 m'"
    << sim << "1:4 with lines title 'SPH 0.06 m'" << sim << "1:5 with lines title 'SPH 0.03 m'"
    << sim << "1:6 with lines title 'SPH 0.006 m'\n";
  g.close();
  if (std::system(("gnuplot '" + gp.string() + "' 2>/dev/null").c_str()) != 0)
    std::fprintf(stderr, "gnuplot failed for the P1 plot\n");
}

int main(int argc, char **argv) {
  fs::path out = "verification";
  std::string only;
  bool plot_only = false; // redraw the PNGs from existing work_precision.csv files
  int resolution = 0;     // cylinder_re100_2d: only this D/dx (0: all)
  const char *usage = "usage: verification_study [--out DIR] [--scene NAME] [--threads N] "
                      "[--plot-only 1] [--resolution N]\n";
  for (int i = 1; i < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("%s", usage);
      return 0;
    }
    if (i + 1 >= argc) {
      std::fprintf(stderr, "verification_study: %s needs a value\n%s", a.c_str(), usage);
      return 2;
    }
    if (a == "--out")
      out = argv[i + 1];
    else if (a == "--scene")
      only = argv[i + 1];
    else if (a == "--resolution") // cylinder: only this D/dx (-1: only the p_b variants)
      resolution = std::atoi(argv[i + 1]);
    else if (a == "--plot-only")
      plot_only = std::string(argv[i + 1]) == "1";
    else if (a == "--threads")
      omp_set_num_threads(std::atoi(argv[i + 1]));
    else {
      std::fprintf(stderr, "verification_study: unknown option %s\n%s", a.c_str(), usage);
      return 2;
    }
  }
  const fs::path work = out / "runs";
  auto run = [&](const std::string &scene, auto &&fn) {
    if (!only.empty() && only != scene)
      return;
    const fs::path dir = out / scene;
    fs::create_directories(dir);
    if (!plot_only) {
      fs::remove(dir / "work_precision.csv");
      fn(dir);
    }
    plot(dir, scene);
    std::printf("%s: %s\n", scene.c_str(), (dir / "work_precision.csv").c_str());
  };
  auto report = [](const fs::path &dir, auto &&make) {
    verify::Result r;
    try {
      r = make();
    } catch (const std::exception &e) {
      std::printf("  run failed: %s\n", e.what());
      std::fflush(stdout);
      return;
    }
    verify::append_csv(dir / "work_precision.csv", r);
    std::printf("  %-28s %-16s n=%-4d particles=%-7zu steps=%-6lld wall=%8.1fs  %s=%.4g\n",
                r.scene.c_str(), r.variant.c_str(), r.resolution, r.particles, r.steps, r.wall_s,
                r.errors[0].first.c_str(), r.errors[0].second);
    std::fflush(stdout);
  };
  const Variant rk4{sph::Integrator::rk4, 2.0}, sym{sph::Integrator::symplectic, 2.0},
      rk4_h15{sph::Integrator::rk4, 1.5};
  // Eq. 4's gradient only at each step's start (numerics.density_gradient = "step_start").
  const auto step_start = sph::DensityGradientUpdate::step_start;
  const Variant rk4_gs{sph::Integrator::rk4, 2.0, 0, step_start},
      rk4_h15_gs{sph::Integrator::rk4, 1.5, 0, step_start};

  run("still_water_2d", [&](const fs::path &d) {
    for (const Variant &v : {rk4, rk4_gs})
      for (int n : {40, 60, 80})
        report(d, [&] { return verify::still_water(2, n, v, work); });
  });
  run("still_water_3d", [&](const fs::path &d) {
    for (const Variant &v : {rk4_h15, rk4_h15_gs})
      for (int n : {20, 30, 40})
        report(d, [&] { return verify::still_water(3, n, v, work); });
  });
  run("dam_break_martin_moyce_2d", [&](const fs::path &d) {
    for (const Variant &v : {rk4, sym, rk4_h15, rk4_gs})
      for (int n : {25, 50, 75})
        report(d, [&] { return verify::dam_break_martin_moyce(n, v, work); });
  });
  run("dam_break_buchner_2d", [&](const fs::path &d) {
    // RK4 only, and H/dx up to 150: a finer or symplectic study takes hours on two cores.
    for (int n : {50, 100, 150})
      report(d, [&] { return verify::dam_break_buchner(n, rk4, work); });
    for (int n : {50, 100})
      report(d, [&] { return verify::dam_break_buchner(n, rk4_gs, work); });
    plot_buchner(d, work / "dam_break_buchner_2d_n100_rk4_h2",
                 verify::data_dir() /
                     "validation/dam_break_2d/trixi_Buchner2002_exp_pressure_sensor_P1.csv");
  });
  run("standing_wave_2d", [&](const fs::path &d) {
    for (const Variant &v : {rk4, rk4_gs})
      for (int n : {40, 60, 80})
        report(d, [&] { return verify::standing_wave(n, v, work); });
  });
  run("uniform_stream_2d", [&](const fs::path &d) {
    for (int n : {15, 25, 40})
      report(d, [&] { return verify::uniform_stream(2, n, rk4, work); });
    for (int n : {15, 25, 40})
      report(d, [&] {
        return verify::uniform_stream(2, n, rk4, work,
                                      sph::OpenBoundarySpec::Inflow::characteristic);
      });
  });
  run("uniform_stream_3d", [&](const fs::path &d) {
    for (int n : {10, 15, 20})
      report(d, [&] { return verify::uniform_stream(3, n, rk4, work); });
  });
  run("taylor_green_2d", [&](const fs::path &d) {
    for (int n : {20, 40, 80})
      report(d, [&] { return verify::taylor_green(n, rk4, work); });
  });
  run("cylinder_re100_2d", [&](const fs::path &d) {
    for (int n : {10, 12, 15, 20})
      if (resolution == 0 || resolution == n)
        report(d, [&] { return verify::cylinder(n, rk4, work); });
    // The background pressure as an option, at the coarsest resolution.
    for (double pb : {0.0, 2000.0})
      if (resolution == 0 || resolution == -1)
        report(d, [&] { return verify::cylinder(10, rk4, work, 0, pb); });
  });
  return 0;
}
