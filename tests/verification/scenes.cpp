#include "scenes.hpp"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <functional>
#include <numbers>
#include <sstream>
#include <stdexcept>

#include "geom/box_scene.hpp"
#include "post/series.hpp"
#include "sph/kernel.hpp"
#include "sph/run.hpp"
#include "sph/snapshot.hpp"

namespace verify {

namespace fs = std::filesystem;

#ifndef SPH_SOURCE_DIR
#define SPH_SOURCE_DIR "."
#endif

fs::path source_dir() {
  return SPH_SOURCE_DIR;
}
fs::path data_dir() {
  return source_dir() / ".." / "shared" / "data";
}

std::string Variant::name() const {
  std::ostringstream os;
  os << (integrator == sph::Integrator::rk4 ? "rk4" : "symplectic") << "_h" << h_over_dx;
  if (gradient == sph::DensityGradientUpdate::step_start)
    os << "_gradstep";
  return os.str();
}

std::vector<std::vector<std::string>> read_rows(const fs::path &file) {
  std::ifstream in(file);
  std::vector<std::vector<std::string>> rows;
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#')
      continue;
    if (header) {
      header = false;
      continue;
    }
    std::vector<std::string> cells;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, ','))
      cells.push_back(cell);
    rows.push_back(std::move(cells));
  }
  return rows;
}

std::vector<std::pair<std::string, std::vector<std::string>>> read_csv(const fs::path &file) {
  std::ifstream in(file);
  if (!in)
    throw std::runtime_error("cannot read " + file.string());
  std::vector<std::pair<std::string, std::vector<std::string>>> cols;
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#')
      continue;
    std::stringstream ss(line);
    std::string cell;
    std::size_t k = 0;
    while (std::getline(ss, cell, ',')) {
      if (header)
        cols.push_back({cell, {}});
      else if (k < cols.size())
        cols[k].second.push_back(cell);
      ++k;
    }
    header = false;
  }
  return cols;
}

namespace {

std::vector<double> column(const std::vector<std::pair<std::string, std::vector<std::string>>> &t,
                           const std::string &name) {
  for (auto &[n, v] : t)
    if (n == name) {
      std::vector<double> out;
      for (auto &s : v)
        out.push_back(std::stod(s));
      return out;
    }
  throw std::runtime_error("no column " + name);
}

/// Linear interpolation of (x, y) at xq (x increasing).
double interp(const std::vector<double> &x, const std::vector<double> &y, double xq) {
  if (xq <= x.front())
    return y.front();
  if (xq >= x.back())
    return y.back();
  const auto it = std::upper_bound(x.begin(), x.end(), xq);
  const std::size_t k = static_cast<std::size_t>(it - x.begin());
  const double w = (xq - x[k - 1]) / (x[k] - x[k - 1]);
  return y[k - 1] + w * (y[k] - y[k - 1]);
}

struct Ran {
  sph::Case c;
  fs::path dir;
  sph::RunResult run;
  double wall_s = 0;
};

/// Loads cases/<name>/case.toml, applies resolution and variant, fills it, runs it in `dir`.
Ran run_scene(const std::string &name, double dx, const Variant &v, const fs::path &work,
              const std::string &tag, const std::function<void(sph::Case &)> &adjust = {},
              const std::function<void(sph::ParticleStore<2> &)> &initial_2d = {},
              const std::string &suffix = "") {
  Ran r;
  r.c = sph::read_case(source_dir() / "cases" / name / "case.toml");
  r.c.dx = dx;
  r.c.h_over_dx = v.h_over_dx;
  r.c.integrator = v.integrator;
  r.c.density_gradient = v.gradient;
  r.c.cfl = 0;
  if (adjust)
    adjust(r.c);
  r.dir = work / (name + "_" + tag + "_" + v.name() + suffix);
  fs::remove_all(r.dir);
  fs::create_directories(r.dir);
  if (v.threads > 0)
    omp_set_num_threads(v.threads);
  const auto t0 = std::chrono::steady_clock::now();
  sph::SnapshotMeta meta;
  meta.dx = r.c.dx;
  meta.h = r.c.h_over_dx * r.c.dx;
  meta.c0 = sph::sound_speed(r.c);
  meta.rho0 = r.c.density;
  meta.dimension = r.c.dimension;
  meta.case_name = r.c.name;
  if (r.c.dimension == 2) {
    sph::ParticleStore<2> ps = geom::fill_box_scene<2>(r.c, nullptr);
    if (initial_2d)
      initial_2d(ps);
    sph::write_snapshot(r.dir / "particles.h5", ps, meta);
  } else
    sph::write_snapshot(r.dir / "particles.h5", geom::fill_box_scene<3>(r.c, nullptr), meta);
  sph::RunOptions opt;
  opt.out_dir = r.dir;
  opt.input = r.dir / "particles.h5";
  r.run = sph::run_case(r.c, opt);
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

std::string tag(int n) {
  std::string t = "n";
  t += std::to_string(n);
  return t;
}

Result base(const std::string &scene, const Ran &r, int n, const Variant &v) {
  Result res;
  res.scene = scene;
  res.variant = v.name();
  res.dx = r.c.dx;
  res.resolution = n;
  res.particles = r.run.particles;
  res.steps = r.run.steps;
  res.wall_s = r.wall_s;
  return res;
}

template <int D> double pressure_l2(const fs::path &snap, double rho0, double g, double level) {
  sph::ParticleStore<D> ps;
  sph::SnapshotMeta m;
  sph::read_snapshot(snap, ps, m);
  double num = 0, den = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind_of(i) != sph::Kind::fluid)
      continue;
    const double ref = rho0 * g * (level - ps.pos[D - 1][i]);
    num += (ps.p[i] - ref) * (ps.p[i] - ref);
    den += ref * ref;
  }
  return std::sqrt(num / den);
}

/// Smallest kernel sum sum_j W_ij V_j (fluid, buffer and ghost particles j) over the fluid
/// particles in the slab one support downstream of the inflow, x_in1 <= x < x_in1 + 2h, below the
/// free surface's reach (z < level - 2h): a gap behind the inflow shows as a low sum.
template <int D> double min_kernel_sum_behind_inflow(const fs::path &snap, const sph::Case &c) {
  sph::ParticleStore<D> ps;
  sph::SnapshotMeta m;
  sph::read_snapshot(snap, ps, m);
  const sph::WendlandC2<D> w(m.h);
  const double x0 = c.tank->min[0] + c.open_boundary->inflow_length, x1 = x0 + 2 * m.h;
  const double zmax = c.open_boundary->water_level - 2 * m.h;
  double lowest = 1e300;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind_of(i) != sph::Kind::fluid || ps.pos[0][i] < x0 || ps.pos[0][i] >= x1 ||
        ps.pos[D - 1][i] >= zmax)
      continue;
    double sum = 0;
    for (std::size_t j = 0; j < ps.size(); ++j) {
      double r2 = 0;
      for (int d = 0; d < D; ++d) {
        const double e = double(ps.pos[d][i]) - ps.pos[d][j];
        r2 += e * e;
      }
      if (r2 < w.support2)
        sum += w.W(sph::Real(r2)) * ps.mass[j] / ps.rho[j];
    }
    lowest = std::min(lowest, sum);
  }
  return lowest;
}

} // namespace

Result uniform_stream(int dim, int n, const Variant &v, const fs::path &work,
                      sph::OpenBoundarySpec::Inflow inflow) {
  const std::string name = dim == 2 ? "uniform_stream_2d" : "uniform_stream_3d";
  const sph::Case c0 = sph::read_case(source_dir() / "cases" / name / "case.toml");
  const double depth = c0.open_boundary->water_level - c0.tank->min[dim - 1];
  const double dx = depth / n;
  const bool characteristic = inflow == sph::OpenBoundarySpec::Inflow::characteristic;
  Ran r = run_scene(
      name, dx, v, work, tag(n) + (characteristic ? "_characteristic" : ""), [&](sph::Case &c) {
        c.open_boundary->inflow = inflow;
        // The buffers stay one kernel support (2h) deep at every resolution.
        const double support = 2 * c.h_over_dx * c.dx;
        c.open_boundary->inflow_length = std::max(c.open_boundary->inflow_length, support);
        c.open_boundary->outflow_length = std::max(c.open_boundary->outflow_length, support);
      });
  Result res = base(name, r, n, v);
  if (characteristic)
    res.variant += "_characteristic";
  const auto mon = read_csv(r.dir / "monitors.csv");
  const auto t = column(mon, "time"), mass = column(mon, "mass_tank"),
             m_in = column(mon, "mass_in"), m_out = column(mon, "mass_out"),
             lost = column(mon, "lost");
  const double ramp = r.c.open_boundary->ramp_time, level = r.c.open_boundary->water_level;
  // After the ramp: time-averaged fluxes through the inflow and the outflow (the totals' slopes
  // between the end of the ramp and the end), the tank's fluid mass against its initial value,
  // and the free surface at the gauges against the still level.
  std::size_t k0 = 0;
  while (k0 + 1 < t.size() && t[k0] < ramp - 1e-9)
    ++k0;
  const std::size_t k1 = t.size() - 1;
  const double flux_in = (m_in[k1] - m_in[k0]) / (t[k1] - t[k0]);
  const double flux_out = (m_out[k1] - m_out[k0]) / (t[k1] - t[k0]);
  // The water between the buffers, each particle weighted by the share of its cell inside (the
  // fluid particles' own mass moves in whole layers as the buffers convert them, and a lattice
  // sampled at the monitor interval can show a steady offset of up to one layer). The drift is
  // the time-averaged mass against the initial one; the largest instantaneous one beside it.
  double mass_dev = 0, mass_swing = 0, eta_dev = 0, mass_mean = 0;
  for (std::size_t k = k0; k <= k1; ++k) {
    mass_swing = std::max(mass_swing, std::abs(mass[k] - mass[0]) / mass[0]);
    mass_mean += mass[k] / double(k1 - k0 + 1);
  }
  mass_dev = std::abs(mass_mean - mass[0]) / mass[0];
  for (auto &[col, vals] : mon)
    if (col.rfind("eta_", 0) == 0)
      for (std::size_t k = k0; k <= k1; ++k)
        eta_dev = std::max(eta_dev, std::abs(std::stod(vals[k]) - level) / dx);
  double ksum = 1e300;
  for (const auto &snap : post::list_snapshots(r.dir)) {
    sph::SnapshotMeta m = sph::read_snapshot_meta(snap);
    if (m.time < ramp - 1e-9)
      continue;
    ksum = std::min(ksum, dim == 2 ? min_kernel_sum_behind_inflow<2>(snap, r.c)
                                   : min_kernel_sum_behind_inflow<3>(snap, r.c));
  }
  res.errors = {{"flux_mismatch", std::abs(flux_in - flux_out) / flux_in},
                {"mass_drift", mass_dev},
                {"surface_dev_over_dx", eta_dev},
                {"one_minus_min_kernel_sum", 1 - ksum}};
  res.figures = {{"t_end", t[k1]},
                 {"flux_in_kg_per_s", flux_in},
                 {"flux_out_kg_per_s", flux_out},
                 {"min_kernel_sum", ksum},
                 {"lost_particles", lost[k1]},
                 {"flow_throughs", (t[k1] - ramp) * r.c.open_boundary->velocity /
                                       (r.c.tank->max[0] - r.c.tank->min[0])},
                 {"mass_swing_max", mass_swing},
                 {"layer_mass_fraction",
                  dx / (r.c.tank->max[0] - r.c.tank->min[0] - r.c.open_boundary->inflow_length -
                        r.c.open_boundary->outflow_length)}};
  return res;
}

CylinderForces cylinder_forces(const fs::path &monitors, double rho, double U, double D,
                               double t_from) {
  const auto mon = read_csv(monitors);
  const auto t = column(mon, "time"), fx = column(mon, "force_cylinder_x"),
             fz = column(mon, "force_cylinder_z"), vx = column(mon, "viscous_cylinder_x");
  const double q = 0.5 * rho * U * U * D; // dynamic pressure times D (per metre of span)
  std::vector<double> T, Cd, Cl, Cv;
  for (std::size_t k = 0; k < t.size(); ++k)
    if (t[k] >= t_from - 1e-9) {
      T.push_back(t[k]);
      Cd.push_back(fx[k] / q);
      Cl.push_back(fz[k] / q);
      Cv.push_back(vx[k] / q);
    }
  CylinderForces f;
  if (T.size() < 16)
    throw std::runtime_error(monitors.string() + ": too few monitor rows after t = " +
                             std::to_string(t_from) + " s for the force analysis");
  // Shedding frequency: the peak of the Hann-windowed spectrum of the lift coefficient, searched
  // on a fine frequency grid (the particle noise in C_l makes zero crossings unreliable).
  const std::size_t n = T.size();
  const double span = T.back() - T.front();
  double cl_mean = 0;
  for (double c : Cl)
    cl_mean += c / double(n);
  auto power = [&](double freq) {
    double re = 0, im = 0;
    for (std::size_t k = 0; k < n; ++k) {
      const double w = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * (T[k] - T.front()) / span);
      const double a = 2 * std::numbers::pi * freq * T[k];
      re += w * (Cl[k] - cl_mean) * std::cos(a);
      im += w * (Cl[k] - cl_mean) * std::sin(a);
    }
    return re * re + im * im;
  };
  // Search 0.05 < St < 0.5, in steps of a fiftieth of the spectral resolution 1/span.
  const double f_lo = 0.05 * U / D, f_hi = 0.5 * U / D, df = 0.02 / span;
  double best = -1;
  for (double fr = f_lo; fr <= f_hi; fr += df) {
    const double pw = power(fr);
    if (pw > best) {
      best = pw;
      f.frequency = fr;
    }
  }
  f.strouhal = f.frequency * D / U;
  // Means over the whole shedding periods that end at the last row.
  const double period = 1 / f.frequency;
  const double periods = std::floor(span / period);
  f.periods = periods;
  const double t0 = T.back() - periods * period;
  double sd = 0, sv = 0, sl2 = 0, cl_max = 0;
  int m = 0;
  for (std::size_t k = 0; k < n; ++k)
    if (T[k] >= t0 - 1e-9) {
      sd += Cd[k];
      sv += Cv[k];
      sl2 += Cl[k] * Cl[k];
      cl_max = std::max(cl_max, std::abs(Cl[k]));
      ++m;
    }
  f.cd_mean = sd / m;
  f.cd_viscous = sv / m;
  f.cl_rms = std::sqrt(sl2 / m);
  f.window_s = T.back() - t0;
  return f;
}

/// Relative distance of x from the interval [lo, hi] (0 inside).
double outside_range(double x, double lo, double hi) {
  return x < lo ? (lo - x) / lo : x > hi ? (x - hi) / hi : 0.0;
}

Result cylinder(int n, const Variant &v, const fs::path &work, double t_end,
                double background_pressure) {
  const std::string name = "cylinder_re100_2d";
  const sph::Case c0 = sph::read_case(source_dir() / "cases" / name / "case.toml");
  const sph::ObstacleSpec &cyl = c0.obstacles.at(0);
  const double D = cyl.max[0] - cyl.min[0], U = c0.open_boundary->velocity;
  Ran r = run_scene(
      name, D / n, v, work, tag(n),
      [&](sph::Case &c) {
        const double support = 2 * c.h_over_dx * c.dx;
        c.open_boundary->inflow_length = std::max(c.open_boundary->inflow_length, support);
        c.open_boundary->outflow_length = std::max(c.open_boundary->outflow_length, support);
        if (t_end > 0)
          c.t_end = t_end;
        if (background_pressure >= 0)
          c.background_pressure = background_pressure;
      },
      {}, background_pressure >= 0 ? "_pb" + std::to_string(std::lround(background_pressure)) : "");
  Result res = base(name, r, n, v);
  if (background_pressure >= 0)
    res.variant += "_pb" + std::to_string(std::lround(background_pressure));
  // The force analysis starts once the wake has developed: half the run (at least 10 D/U after
  // the ramp).
  const double ramp = r.c.open_boundary->ramp_time;
  const double t_from = std::max(ramp + 10 * D / U, 0.5 * r.c.t_end);
  const CylinderForces f = cylinder_forces(r.dir / "monitors.csv", r.c.density, U, D, t_from);
  const auto mon = read_csv(r.dir / "monitors.csv");
  const auto lost = column(mon, "lost");
  // The literature range of the issue (unbounded stream, Re = 100).
  res.errors = {{"cd_outside_1.33_1.38", outside_range(f.cd_mean, 1.33, 1.38)},
                {"st_outside_0.164_0.175", outside_range(f.strouhal, 0.164, 0.175)}};
  res.figures = {{"cd_mean", f.cd_mean},
                 {"cd_viscous", f.cd_viscous},
                 {"cl_rms", f.cl_rms},
                 {"strouhal", f.strouhal},
                 {"periods", f.periods},
                 {"window_s", f.window_s},
                 {"t_end", r.run.t},
                 {"lost_particles", lost.back()},
                 {"blockage_D_over_H", D / (r.c.tank->max[1] - r.c.tank->min[1])}};
  return res;
}

Result taylor_green(int n, const Variant &v, const fs::path &work) {
  const std::string name = "taylor_green_2d";
  const sph::Case c0 = sph::read_case(source_dir() / "cases" / name / "case.toml");
  const double L = c0.tank->max[0] - c0.tank->min[0], U = c0.expected_velocity;
  const double nu = c0.kinematic_viscosity, k = std::numbers::pi / L;
  const double rho0 = c0.density, c02 = std::pow(sph::sound_speed(c0), 2);
  Ran r = run_scene(name, L / n, v, work, tag(n), {}, [&](sph::ParticleStore<2> &ps) {
    // u = U sin(kx) cos(kz), w = -U cos(kx) sin(kz), p = (rho U^2 / 4)(cos 2kx + cos 2kz)
    for (std::size_t i = 0; i < ps.size(); ++i) {
      if (ps.kind[i] != static_cast<std::uint8_t>(sph::Kind::fluid))
        continue;
      const double x = ps.pos[0][i] - c0.tank->min[0], z = ps.pos[1][i] - c0.tank->min[1];
      ps.vel[0][i] = sph::Real(U * std::sin(k * x) * std::cos(k * z));
      ps.vel[1][i] = sph::Real(-U * std::cos(k * x) * std::sin(k * z));
      const double p = 0.25 * rho0 * U * U * (std::cos(2 * k * x) + std::cos(2 * k * z));
      ps.rho[i] = sph::Real(rho0 + p / c02);
      ps.mass[i] = sph::Real(double(ps.rho[i]) * std::pow(L / n, 2));
    }
  });
  Result res = base(name, r, n, v);
  // Kinetic energy of the fluid in every snapshot; it decays as exp(-4 nu k^2 t) (the amplitude
  // as exp(-2 nu k^2 t)). The rate is the least-squares slope of log E against t.
  std::vector<double> T, lnE;
  for (const auto &snap : post::list_snapshots(r.dir)) {
    sph::ParticleStore<2> ps;
    sph::SnapshotMeta meta;
    sph::read_snapshot<2>(snap, ps, meta);
    double e = 0;
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (ps.kind[i] == static_cast<std::uint8_t>(sph::Kind::fluid))
        e += 0.5 * ps.mass[i] *
             (std::pow(double(ps.vel[0][i]), 2) + std::pow(double(ps.vel[1][i]), 2));
    T.push_back(meta.time);
    lnE.push_back(std::log(e));
  }
  const double m = double(T.size());
  double st = 0, se = 0, stt = 0, ste = 0;
  for (std::size_t j = 0; j < T.size(); ++j) {
    st += T[j];
    se += lnE[j];
    stt += T[j] * T[j];
    ste += T[j] * lnE[j];
  }
  const double slope = (m * ste - st * se) / (m * stt - st * st);
  const double exact = -4 * nu * k * k;
  double worst = 0; // largest deviation of E from the exact decay, relative
  for (std::size_t j = 0; j < T.size(); ++j)
    worst = std::max(worst, std::abs(std::exp(lnE[j] - lnE[0] - exact * T[j]) - 1));
  res.errors = {{"decay_rate_rel", std::abs(slope / exact - 1)}, {"energy_max_rel", worst}};
  res.figures = {
      {"decay_rate", -slope}, {"decay_rate_exact", -exact}, {"t_end", T.back()}, {"snapshots", m}};
  return res;
}

Result still_water(int dim, int n, const Variant &v, const fs::path &work) {
  const std::string name = dim == 2 ? "still_water_2d" : "still_water_3d";
  const double H = 1.0;
  Ran r = run_scene(name, H / n, v, work, tag(n));
  Result res = base(name, r, n, v);
  const auto snaps = post::list_snapshots(r.dir);
  const double g = std::abs(r.c.gravity[dim - 1]);
  const double err = dim == 2 ? pressure_l2<2>(snaps.back(), r.c.density, g, H)
                              : pressure_l2<3>(snaps.back(), r.c.density, g, H);
  const auto mon = read_csv(r.dir / "monitors.csv");
  const auto speed = column(mon, "max_speed");
  const double umax = *std::max_element(speed.begin(), speed.end()) / std::sqrt(g * H);
  res.errors = {{"pressure_rel_l2", err}, {"max_speed_over_sqrt_gH", umax}};
  res.figures = {{"t_sqrt_g_over_H", r.run.t * std::sqrt(g / H)}};
  return res;
}

Result dam_break_martin_moyce(int n, const Variant &v, const fs::path &work) {
  const double a = 0.1, g = 9.81;
  Ran r = run_scene("dam_break_martin_moyce_2d", a / n, v, work, tag(n));
  Result res = base("dam_break_martin_moyce_2d", r, n, v);
  const auto mon = read_csv(r.dir / "monitors.csv");
  auto t = column(mon, "time"), x = column(mon, "front_x");
  // The front is the leading edge of the fluid: the last particle's centre plus dx/2.
  std::vector<double> T, Z;
  for (std::size_t k = 0; k < t.size(); ++k) {
    T.push_back(t[k] * std::sqrt(2 * g / a));
    Z.push_back((x[k] + 0.5 * r.c.dx) / a);
  }
  const auto ref = read_csv(data_dir() / "validation/dam_break_2d/MartinMoyce1952_front_pysph.csv");
  const auto Tr = column(ref, "T"), Zr = column(ref, "Z");
  double sum = 0, worst = 0;
  int cnt = 0;
  for (std::size_t k = 0; k < Tr.size(); ++k) {
    if (Tr[k] > T.back())
      continue;
    const double e = std::abs(interp(T, Z, Tr[k]) - Zr[k]) / Zr[k];
    sum += e;
    worst = std::max(worst, e);
    ++cnt;
  }
  res.errors = {{"front_mean_rel", sum / cnt}, {"front_max_rel", worst}};
  res.figures = {{"points", double(cnt)}};
  return res;
}

Result dam_break_buchner(int n, const Variant &v, const fs::path &work) {
  const double H = 0.6, g = 9.81, rho = 1000;
  Ran r = run_scene("dam_break_buchner_2d", H / n, v, work, tag(n));
  Result res = base("dam_break_buchner_2d", r, n, v);
  const auto mon = read_csv(r.dir / "monitors.csv");
  // Time and the wall probes in the paper's units: t sqrt(g/H), p / (rho g H).
  std::vector<double> T = column(mon, "time");
  for (auto &x : T)
    x *= std::sqrt(g / H);
  auto wall_probe = [&](const char *name) {
    auto q = column(mon, name);
    for (auto &x : q)
      x /= rho * g * H;
    return q;
  };
  const auto P = wall_probe("p_P1"), P100 = wall_probe("p_y100mm"), P60 = wall_probe("p_y60mm"),
             P30 = wall_probe("p_y30mm"), P6 = wall_probe("p_y6mm");
  // The signals, for the plot: P1 (0.16 m), then lower down the wall.
  {
    std::ofstream out(r.dir / "P1.csv");
    out << "T,p_over_rho_g_H,y100mm,y60mm,y30mm,y6mm\n";
    for (std::size_t k = 0; k < T.size(); ++k)
      out << T[k] << "," << P[k] << "," << P100[k] << "," << P60[k] << "," << P30[k] << "," << P6[k]
          << "\n";
  }
  const auto ref =
      read_csv(data_dir() / "validation/dam_break_2d/trixi_Buchner2002_exp_pressure_sensor_P1.csv");
  const auto Tr = column(ref, "time"), Pr = column(ref, "P1");
  // First impact plateau: mean over 2.7 <= T <= 3.1 (experiment about 0.66 there).
  auto mean_over = [](const std::vector<double> &x, const std::vector<double> &y, double a,
                      double b) {
    double s = 0;
    const int m = 200;
    for (int k = 0; k < m; ++k)
      s += interp(x, y, a + (b - a) * (k + 0.5) / m);
    return s / m;
  };
  const double sim = mean_over(T, P, 2.7, 3.1), exp = mean_over(Tr, Pr, 2.7, 3.1);
  // Mean absolute difference over the simulated part of the data range, in rho g H.
  double l1 = 0;
  int cnt = 0;
  for (std::size_t k = 0; k < Tr.size(); ++k)
    if (Tr[k] <= T.back()) {
      l1 += std::abs(interp(T, P, Tr[k]) - Pr[k]);
      ++cnt;
    }
  // The pressure up the wall against a converged numerical solution: De Courcy et al. (2024,
  // CMAME 420, 116700), delta-SPH at H/dx = 400, sensors at 6, 30, 60 and 160 mm on this wall.
  // Their plateau means over 2.7 <= T <= 3.1, taken from their curves as digitised in
  // TrixiParticles' validation folder (decourcy_pressure_sensor_P1..P4.csv), in rho g H:
  // P1 itself (0.16 m) is their fourth sensor: 0.120 there.
  struct WallPoint {
    const char *figure;
    const std::vector<double> &p;
    double reference;
  };
  const WallPoint wall[] = {
      {"plateau_y6mm", P6, 1.488}, {"plateau_y30mm", P30, 1.359}, {"plateau_y60mm", P60, 1.106}};
  double wall_rel = 0;
  for (const auto &w : wall) {
    const double m = mean_over(T, w.p, 2.7, 3.1);
    res.figures.push_back({w.figure, m});
    wall_rel = std::max(wall_rel, std::abs(m - w.reference) / w.reference);
  }
  const double top_abs = std::abs(sim - 0.120); // small at 0.16 m: the difference in rho g H
  // When the surge front reaches the wall: the first time the 30 mm sensor reads 0.5 rho g H
  // (De Courcy et al.: t sqrt(g/H) = 2.414). It measures the dam-break front's speed over the
  // 2.02 m run, against a converged solution rather than an experiment.
  double arrival = -1;
  for (std::size_t k = 0; k < T.size() && arrival < 0; ++k)
    if (P30[k] >= 0.5)
      arrival = T[k];
  const double arrival_rel = arrival < 0 ? 1.0 : std::abs(arrival - 2.414) / 2.414;
  res.figures.push_back({"front_arrival_t_sqrt_g_over_H", arrival});
  res.errors = {{"wall_6_to_60mm_vs_delta_sph_max_rel", wall_rel},
                {"wall_160mm_vs_delta_sph_abs", top_abs},
                {"front_arrival_vs_delta_sph_rel", arrival_rel},
                {"plateau_rel", std::abs(sim - exp) / exp},
                {"p1_mean_abs_over_rho_g_H", l1 / cnt}};
  res.figures.insert(res.figures.begin(), {{"plateau_sim", sim}, {"plateau_exp", exp}});
  return res;
}

Result standing_wave(int n, const Variant &v, const fs::path &work) {
  const double d = 1.0, L = 2.0, g = 9.81;
  Ran r = run_scene("standing_wave_2d", d / n, v, work, tag(n));
  Result res = base("standing_wave_2d", r, n, v);
  const double k = std::numbers::pi / L;
  const double T_lin = 2 * std::numbers::pi / std::sqrt(g * k * std::tanh(k * d));
  const auto mon = read_csv(r.dir / "monitors.csv");
  auto t = column(mon, "time"), eta = column(mon, "eta_left");
  // Zero crossings of eta about its mean level (linear interpolation) give half periods. The
  // mean, not d: the gauge's still level sits a fraction of dx off d, differently at each dx.
  double level = 0;
  int nlevel = 0;
  for (double e : eta)
    if (std::isfinite(e)) {
      level += e;
      ++nlevel;
    }
  level /= std::max(nlevel, 1);
  std::vector<double> zc;
  for (std::size_t i = 1; i < t.size(); ++i) {
    const double a = eta[i - 1] - level, b = eta[i] - level;
    if (std::isfinite(a) && std::isfinite(b) && a * b < 0 && a != b)
      zc.push_back(t[i - 1] + (t[i] - t[i - 1]) * a / (a - b));
  }
  // Half period: least-squares slope of the crossing times against their index, so that every
  // crossing counts and the first (least certain) one does not set the result alone.
  double T_sim = NAN;
  if (zc.size() >= 3) {
    const double m = double(zc.size());
    double sk = 0, st = 0, skk = 0, skt = 0;
    for (std::size_t k = 0; k < zc.size(); ++k) {
      sk += double(k);
      st += zc[k];
      skk += double(k) * double(k);
      skt += double(k) * zc[k];
    }
    T_sim = 2 * (m * skt - sk * st) / (m * skk - sk * sk);
  }
  // Damping: log of successive extreme amplitudes against time.
  std::vector<double> ta, la;
  for (std::size_t c = 0; c + 1 < zc.size(); ++c) {
    double amax = 0, tm = 0;
    for (std::size_t i = 0; i < t.size(); ++i)
      if (t[i] > zc[c] && t[i] < zc[c + 1] && std::abs(eta[i] - level) > amax) {
        amax = std::abs(eta[i] - level);
        tm = t[i];
      }
    if (amax > 0) {
      ta.push_back(tm);
      la.push_back(std::log(amax));
    }
  }
  double gamma = NAN;
  if (ta.size() >= 2) {
    double st = 0, sl = 0, stt = 0, stl = 0;
    const double m = double(ta.size());
    for (std::size_t i = 0; i < ta.size(); ++i) {
      st += ta[i];
      sl += la[i];
      stt += ta[i] * ta[i];
      stl += ta[i] * la[i];
    }
    gamma = -(m * stl - st * sl) / (m * stt - st * st);
  }
  res.errors = {{"period_rel", std::abs(T_sim - T_lin) / T_lin}};
  res.figures = {{"period_sim_s", T_sim},
                 {"period_linear_s", T_lin},
                 {"damping_rate_per_s", gamma},
                 {"crossings", double(zc.size())}};
  return res;
}

void append_csv(const fs::path &csv, const Result &r) {
  const bool fresh = !fs::exists(csv);
  std::ofstream out(csv, std::ios::app);
  out.precision(6);
  if (fresh)
    out << "scene,variant,resolution,dx,particles,steps,wall_s,error_name,error,figures\n";
  std::string figs;
  for (auto &[k, v] : r.figures) {
    if (!figs.empty())
      figs += ';';
    figs.append(k).append("=").append(std::to_string(v));
  }
  for (auto &[name, err] : r.errors)
    out << r.scene << "," << r.variant << "," << r.resolution << "," << r.dx << "," << r.particles
        << "," << r.steps << "," << r.wall_s << "," << name << "," << err << "," << figs << "\n";
}

} // namespace verify
