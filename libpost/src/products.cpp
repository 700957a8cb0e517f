#include "post/products.hpp"

#include <algorithm>
#include <chrono>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>

#include "post/field.hpp"
#include "post/series.hpp"
#include "post/vtk_io.hpp"
#include "post/work_precision.hpp"
#include "sph/probes.hpp"
#include "sph/snapshot.hpp"
#include "sph/solid_distance.hpp"
#include "sph/staging.hpp"

namespace post {

namespace fs = std::filesystem;

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

/// A file sph-post writes: done() closes it and throws PostError naming it when a write failed
/// (a full disk), so that a short file never replaces a good one in the post folder.
class ProductFile : public std::ofstream {
public:
  explicit ProductFile(const fs::path &file) : std::ofstream(file), file_(file) { check(); }
  void done() {
    close();
    check();
  }

private:
  void check() const {
    if (fail())
      throw PostError(file_.string() + ": cannot write (disk full or no permission?)");
  }
  fs::path file_;
};

const std::vector<std::pair<std::string, bool Products::*>> product_names = {
    {"particles", &Products::particles}, {"free_surface", &Products::free_surface},
    {"gauges", &Products::gauges},       {"mean_map", &Products::mean_map},
    {"slices", &Products::slices},       {"hull_profile", &Products::hull_profile},
    {"breaking", &Products::breaking},   {"forces", &Products::forces}};

/// The product frame of [post] (see products.hpp).
struct Frame {
  int dim = 3;
  double x_fp = 0, y_c = 0, z_w = 0, lpp = 0;
  int sx = 1;
  double xp(double xt) const { return sx * (xt - x_fp); }
  double xt(double xp_) const { return x_fp + sx * xp_; }
  std::string text() const {
    std::ostringstream s;
    s.precision(10);
    s << "x_p = " << (sx > 0 ? "" : "-") << "(x - " << x_fp << ")";
    if (dim == 3)
      s << ", y_p = y - " << y_c << ", z_p = z - " << z_w;
    else
      s << ", z_p = z - " << z_w << " (2D: z is the second coordinate)";
    s << " [m], tank coordinates x, y, z";
    if (lpp > 0)
      s << "; Lpp = " << lpp << " m";
    return s.str();
  }
};

std::string csv_header(const Frame &f, const std::string &what) {
  return "# " + what + "\n# frame: " + f.text() + "\n";
}

std::string number_of(const fs::path &snapshot) { // "000012" of snap_000012.h5
  const std::string s = snapshot.stem().string();
  return s.substr(s.size() - 6);
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

/// Runs gnuplot on a script; false when gnuplot is missing or fails.
bool gnuplot(const fs::path &script) {
  return std::system(("gnuplot '" + script.string() + "' >/dev/null 2>&1").c_str()) == 0;
}

/// Accumulates wall time per stage.
struct Timer {
  std::map<std::string, double> s;
  template <class F> void time(const std::string &name, F &&f) {
    const auto t0 = std::chrono::steady_clock::now();
    f();
    s[name] += seconds_since(t0);
  }
};

struct Ctx {
  const sph::Case &c;
  const sph::PostSpec &p;
  Products what;
  Frame frame;
  fs::path stage, tmp;
  std::function<void(const std::string &)> log;
  std::vector<fs::path> files; // relative to the post folder
  Timer timer;
  bool gnuplot_failed = false;
  // The hull's signed distance (kcs-prep's DIR/hull_distance.h5), when the run has one: the hull
  // wave profile is then read at a fixed distance from the hull's surface.
  std::optional<sph::SolidDistance> hull_distance;
  fs::path run_dir; // the snapshot folder read, absolute (series_summary.csv names it)
  // Files of an earlier run that a product made now has no data for: removed with the move.
  std::vector<fs::path> stale;

  fs::path out(const fs::path &rel) {
    fs::create_directories((stage / rel).parent_path());
    files.push_back(rel);
    return stage / rel;
  }
  void plot(const fs::path &script, const std::vector<fs::path> &pngs) {
    const auto t0 = std::chrono::steady_clock::now();
    const bool ok = gnuplot(script);
    timer.s["plot " + script.stem().string()] += seconds_since(t0);
    if (ok) {
      for (auto &png : pngs)
        if (fs::exists(stage / png))
          files.push_back(png);
    } else if (!gnuplot_failed) {
      gnuplot_failed = true;
      if (log)
        log("warning: gnuplot failed (install gnuplot-nox): PNG plots are not made");
    }
  }
  void say(const std::string &m) {
    if (log)
      log(m);
  }
};

} // namespace

bool in_mean_window(const sph::PostSpec &p, double t) {
  return t >= p.mean_map_start - 1e-12 && (p.mean_map_end <= 0 || t <= p.mean_map_end + 1e-12);
}

namespace {

/// Mean, standard deviation, lowest and highest of the finite values, and their count.
struct Stats {
  double mean = nan, sd = nan, lo = nan, hi = nan;
  int n = 0;
};
template <class Get> Stats stats_of(std::size_t count, Get &&value) {
  Stats st;
  double sum = 0, sq = 0;
  for (std::size_t i = 0; i < count; ++i)
    if (const double v = value(i); std::isfinite(v)) {
      sum += v;
      st.lo = st.n == 0 ? v : std::min(st.lo, v);
      st.hi = st.n == 0 ? v : std::max(st.hi, v);
      ++st.n;
    }
  if (st.n == 0)
    return st;
  st.mean = sum / st.n;
  for (std::size_t i = 0; i < count; ++i)
    if (const double v = value(i); std::isfinite(v))
      sq += (v - st.mean) * (v - st.mean);
  st.sd = std::sqrt(sq / st.n);
  return st;
}

std::string axis_label(const Frame &f, const std::string &v) {
  return f.lpp > 0 ? v + "/Lpp" : v + " [m]";
}
double nd(const Frame &f) {
  return f.lpp > 0 ? 1.0 / f.lpp : 1.0;
}
/// A tick spacing of 1, 2 or 5 times a power of ten giving at most about `n` ticks over `range`.
double tick_step(double range, int n) {
  if (!(range > 0))
    return 1.0;
  const double raw = range / n, p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= raw)
      return m * p;
  return 10.0 * p;
}

template <int D> struct Series {
  Ctx &x;
  std::vector<GaugePoint> gauges;
  // products over the series
  std::vector<std::pair<double, std::string>> pvd_particles, pvd_surface;
  std::vector<std::vector<std::pair<double, std::string>>> pvd_slices;
  std::vector<std::vector<std::string>> slice_dat; // per slice, per snapshot: data file
  std::vector<std::string> slice_png_names;
  std::array<double, 2> slice_extent{}; // the slices' width and height, in the plots' units
  std::vector<double> times;
  std::vector<std::vector<double>> gauge_z; // per snapshot, per gauge
  std::ostringstream summary, hull_csv;
  std::vector<std::array<double, 2>> last_hull; // x_p, z_p
  double last_hull_time = 0;
  // the hull profile's mean over the window [mean_map_start, mean_map_end]: per station
  std::vector<double> hull_x, hull_sum; // x_p of each station, sum of z_p
  std::vector<int> hull_count;
  int hull_snapshots = 0;
  double hull_t0 = 0, hull_t1 = 0;
  // mean map lattice (3D): tank origin (x, y), node counts, spacing; sums and counts
  bool map_ready = false;
  double s = 0; // grid spacing
  std::array<double, 2> map_o{};
  std::array<int, 2> map_n{};
  std::vector<double> map_sum;
  std::vector<int> map_count;
  double map_t0 = 0, map_t1 = 0;
  int map_snapshots = 0;
  // Overturning water (breaking): a CSV row per snapshot; per column of the indicator lattice
  // (indices from the frame origin), the snapshots of the mean-map window in which it overturns.
  std::ostringstream breaking_csv;
  std::map<std::pair<long, long>, int> break_count;
  int break_snapshots = 0;
  double break_t0 = 0, break_t1 = 0, break_area_sum = 0, break_volume_sum = 0;

  explicit Series(Ctx &ctx) : x(ctx) {
    // The rows of the per-snapshot CSVs are formatted here, as they come.
    summary.precision(9);
    hull_csv.precision(8);
    breaking_csv.precision(8);
  }

  // Domain of positions (tank coordinates): the tank if the case has one, else the particles.
  void check_domain(const SnapshotField<D> &f) {
    std::array<double, D> lo = f.all_lo(), hi = f.all_hi();
    if (x.c.tank)
      for (int d = 0; d < D; ++d) {
        lo[d] = x.c.tank->min[d];
        hi[d] = x.c.tank->max[d];
      }
    const std::string file = x.c.file.string();
    if (x.what.gauges) {
      std::vector<GaugePoint> kept;
      std::string dropped;
      for (const GaugePoint &g : gauges) {
        const double xt = x.frame.xt(g.x), yt = g.y + x.frame.y_c;
        const bool in = xt >= lo[0] && xt <= hi[0] && (D == 2 || (yt >= lo[1] && yt <= hi[1]));
        if (!in && g.table2) {
          dropped += " " + g.name;
          continue;
        }
        kept.push_back(g);
        if (!in) {
          std::ostringstream m;
          m << file << ": post gauge '" << g.name << "' at x_p = " << g.x;
          if (D == 3)
            m << ", y_p = " << g.y;
          m << " (tank x = " << xt;
          if (D == 3)
            m << ", y = " << yt;
          m << ") is outside the domain: tank x in [" << lo[0] << ", " << hi[0] << "]";
          if (D == 3)
            m << ", y in [" << lo[1] << ", " << hi[1] << "]";
          throw PostError(m.str());
        }
      }
      if (!dropped.empty())
        x.say("warning: Table 2 gauges outside the domain, left out:" + dropped);
      if (kept.empty())
        throw PostError(file + ": every wave gauge lies outside the domain");
      gauges = std::move(kept);
    }
    if (x.what.slices)
      for (std::size_t k = 0; k < x.p.slice_x.size(); ++k) {
        const double xt = x.frame.xt(x.p.slice_x[k]);
        if (!(xt >= lo[0] && xt <= hi[0])) {
          std::ostringstream m;
          m << file << ": post.slice_x[" << k << "] = " << x.p.slice_x[k] << " (tank x = " << xt
            << ") is outside the domain: tank x in [" << lo[0] << ", " << hi[0] << "]";
          throw PostError(m.str());
        }
      }
  }

  /// Lattice index range [i0, i1] of nodes anchored at `anchor` with spacing s covering [lo, hi].
  static std::pair<long, long> span(double lo, double hi, double anchor, double s) {
    return {long(std::floor((lo - anchor) / s)), long(std::ceil((hi - anchor) / s))};
  }

  void snapshot(const fs::path &file, sph::ParticleStore<D> &&raw, const sph::SnapshotMeta &meta,
                bool first, bool last) {
    const std::string num = number_of(file);
    const Frame &fr = x.frame;
    const int v = D - 1; // vertical
    s = x.p.grid_spacing > 0 ? x.p.grid_spacing : 0.5 * meta.dx;
    times.push_back(meta.time);
    {
      const SnapshotSummary sm = summarise<D>(raw, meta, file);
      summary << file.filename().string() << "," << sm.time << "," << sm.step << "," << sm.fluid
              << "," << sm.ghost << "," << sm.fluid_mass << "," << sm.max_speed << ","
              << sm.max_density_error << "," << sm.kinetic_energy << "\n";
    }
    const auto &ps = raw;
    const std::string time_text = std::to_string(meta.time);
    auto info = [&](const std::string &what) {
      return FileInfo{fr.text(), meta.time,
                      what + " at t = " + time_text + " s (" + file.filename().string() + ")"};
    };

    if (x.what.particles)
      x.timer.time("particles", [&] {
        PointSet pset;
        const std::size_t n = ps.size();
        pset.xyz.resize(3 * n);
        PointSet::Floats vel{"velocity", 3, std::vector<float>(3 * n)};
        PointSet::Floats rho{"density", 1, ps.rho}, p{"pressure", 1, ps.p}, m{"mass", 1, ps.mass};
        const float sx = float(fr.sx), x_fp = float(fr.x_fp), y_c = float(fr.y_c),
                    z_w = float(fr.z_w);
        for (std::size_t i = 0; i < n; ++i) {
          pset.xyz[3 * i] = sx * (ps.pos[0][i] - x_fp);
          pset.xyz[3 * i + 1] = D == 3 ? ps.pos[1][i] - y_c : ps.pos[1][i] - z_w;
          pset.xyz[3 * i + 2] = D == 3 ? ps.pos[D - 1][i] - z_w : 0.0f;
          vel.values[3 * i] = sx * ps.vel[0][i];
          vel.values[3 * i + 1] = ps.vel[1][i];
          vel.values[3 * i + 2] = D == 3 ? ps.vel[D - 1][i] : 0.0f;
        }
        pset.arrays = {std::move(vel), std::move(rho), std::move(p), std::move(m)};
        pset.int_arrays = {{"kind", std::vector<std::uint32_t>(ps.kind.begin(), ps.kind.end())},
                           {"body", std::vector<std::uint32_t>(ps.body.begin(), ps.body.end())},
                           {"id", ps.id}};
        const std::string rel = "particles/particles_" + num + ".vtp";
        write_points_vtp(x.out(rel), pset,
                         info("particles (kind 0 fluid, 1 ghost, 2 inflow, 3 outflow, 4 side)"));
        pvd_particles.emplace_back(meta.time, "particles/particles_" + num + ".vtp");
      });

    // Interpolation from here on, with mirror images across a symmetry plane y = tank min y.
    std::optional<double> mirror;
    if (D == 3 && x.c.tank && x.c.tank->symmetry_min_y)
      mirror = x.c.tank->min[1];
    std::optional<SnapshotField<D>> field;
    x.timer.time("cell grid", [&] { field.emplace(std::move(raw), meta, mirror); });
    SnapshotField<D> &f = *field;
    if (first)
      check_domain(f);
    const bool in_window = in_mean_window(x.p, meta.time);
    const bool map_now = D == 3 && x.what.mean_map && in_window && f.has_fluid();
    if ((x.what.free_surface || map_now || x.what.breaking) && f.has_fluid()) {
      Grid g;
      x.timer.time("indicator grid", [&] {
        // Nodes on the lattice of spacing s anchored at the frame origin, over the fluid's box
        // padded by 2h + s (and the mean map's extent).
        const std::array<double, 3> anchor{fr.x_fp, D == 3 ? fr.y_c : fr.z_w, fr.z_w};
        const double pad = 2.0 * f.h() + s;
        for (int d = 0; d < D; ++d) {
          double lo = f.fluid_lo()[d] - pad, hi = f.fluid_hi()[d] + pad;
          if (map_now && d < 2) {
            if (!map_ready)
              setup_map(f);
            lo = std::min(lo, map_o[d]);
            hi = std::max(hi, map_o[d] + (map_n[d] - 1) * s);
          }
          const auto [i0, i1] = span(lo, hi, anchor[d], s);
          g.origin[d] = anchor[d] + double(i0) * s;
          g.n[d] = int(i1 - i0 + 1);
          g.spacing[d] = s;
        }
        const double nodes = double(g.n[0]) * g.n[1] * g.n[2];
        if (nodes > 2e9)
          throw PostError(file.string() + ": the indicator grid would have " +
                          std::to_string(nodes) + " nodes; raise post.grid_spacing");
        f.indicator_grid(g);
      });
      if (x.what.free_surface)
        x.timer.time("free surface", [&] {
          const std::string rel = "free_surface/free_surface_" + num + ".vtp";
          std::array<double, 3> scale{double(fr.sx), 1, 1}, shift{-fr.sx * fr.x_fp, 0, 0};
          if (D == 3) {
            shift[1] = -fr.y_c;
            shift[2] = -fr.z_w;
          } else {
            shift[1] = -fr.z_w;
          }
          write_contour_vtp(x.out(rel), g, sph::gauge_threshold, scale, shift,
                            info("free surface: fluid indicator sum_j W V_j = 0.5"));
          pvd_surface.emplace_back(meta.time, rel);
        });
      if constexpr (D == 3)
        if (map_now)
          x.timer.time("mean map", [&] { accumulate_map(f, g, meta.time); });
      if (x.what.breaking)
        x.timer.time("breaking", [&] { breaking(f, g, meta.dx, meta.time, in_window); });
    } else if (x.what.breaking) {
      breaking_csv << meta.time << ",0,0,0,nan,nan" << (D == 3 ? ",nan" : "") << "\n";
    }

    if (x.what.gauges)
      x.timer.time("gauges", [&] {
        std::vector<double> z(gauges.size());
#pragma omp parallel for schedule(dynamic, 1)
        for (long k = 0; k < long(gauges.size()); ++k) {
          std::array<double, D - 1> hz;
          hz[0] = fr.xt(gauges[k].x);
          if (D == 3)
            hz[1] = gauges[k].y + fr.y_c;
          z[k] = f.gauge(hz) - fr.z_w;
        }
        gauge_z.push_back(std::move(z));
      });

    if constexpr (D == 3) {
      if (x.what.slices)
        x.timer.time("slices", [&] { make_slices(f, num, meta.time, info); });
      if (x.what.hull_profile)
        x.timer.time("hull profile", [&] { hull_profile(f, meta.time, last, in_window); });
    }
    (void)v;
  }

  void setup_map(const SnapshotField<D> &f) {
    const Frame &fr = x.frame;
    double lo[2], hi[2];
    if (x.p.mean_map_min) {
      const double a = fr.xt((*x.p.mean_map_min)[0]), b = fr.xt((*x.p.mean_map_max)[0]);
      lo[0] = std::min(a, b);
      hi[0] = std::max(a, b);
      lo[1] = (*x.p.mean_map_min)[1] + fr.y_c;
      hi[1] = (*x.p.mean_map_max)[1] + fr.y_c;
    } else {
      for (int d = 0; d < 2; ++d) {
        lo[d] = f.fluid_lo()[d];
        hi[d] = f.fluid_hi()[d];
      }
    }
    const double anchor[2] = {fr.x_fp, fr.y_c};
    for (int d = 0; d < 2; ++d) {
      const long i0 = long(std::ceil((lo[d] - anchor[d]) / s - 1e-9));
      const long i1 = long(std::floor((hi[d] - anchor[d]) / s + 1e-9));
      if (i1 < i0)
        throw PostError(x.c.file.string() + ": post.mean_map: the map extent holds no node");
      map_o[d] = anchor[d] + double(i0) * s;
      map_n[d] = int(i1 - i0 + 1);
    }
    map_sum.assign(std::size_t(map_n[0]) * map_n[1], 0.0);
    map_count.assign(map_sum.size(), 0);
    map_ready = true;
  }

  /// Elevation of each map column from the indicator grid: the highest node where
  /// F / (1 - G) >= 0.5 (the wall-corrected indicator of SnapshotField::wall_gauge; F itself
  /// away from solids, G summed only near ghosts), refined linearly with the node above (Eq. 7
  /// with the grid spacing as the column step). A column that meets a solid (G >= 0.5) above
  /// the surface is covered (under the hull): no value.
  void accumulate_map(const SnapshotField<D> &f, const Grid &g, double t) {
    if (map_snapshots == 0)
      map_t0 = t;
    map_t1 = t;
    ++map_snapshots;
    const int oi = int(std::lround((map_o[0] - g.origin[0]) / s));
    const int oj = int(std::lround((map_o[1] - g.origin[1]) / s));
    const double th = sph::gauge_threshold;
#pragma omp parallel for schedule(dynamic, 1)
    for (int j = 0; j < map_n[1]; ++j)
      for (int i = 0; i < map_n[0]; ++i) {
        const int gi = i + oi, gj = j + oj;
        if (gi < 0 || gj < 0 || gi >= g.n[0] || gj >= g.n[1])
          continue;
        double above = 0;
        for (int k = g.n[2] - 1; k >= 0; --k) {
          const std::array<double, D> pt{g.origin[0] + gi * s, g.origin[1] + gj * s,
                                         g.origin[2] + k * s};
          const double fk = g.at(gi, gj, k);
          const double gk = fk > 0 && f.ghosts_near(pt) ? f.solid_indicator(pt) : 0.0;
          if (gk >= 0.5)
            break; // covered by a solid
          const double vk = fk / (1.0 - gk);
          if (vk < th) {
            above = vk;
          } else {
            double z = g.origin[2] + k * s;
            if (k + 1 < g.n[2])
              z += s * (vk - th) / (vk - above);
            const std::size_t m = i + std::size_t(map_n[0]) * j;
            map_sum[m] += z - x.frame.z_w;
            ++map_count[m];
            break;
          }
        }
      }
  }

  /// Overturning water, the breaking region of Fig. 14. A column of the indicator grid
  /// overturns when, going down from the top, wet nodes (F / (1 - G) >= 0.5, the mean map's
  /// wall-corrected indicator) lie over at least dx of dry nodes over wet ones again: water
  /// standing on air, as a plunging or spilling crest makes before it lands. Scanning stops at
  /// a solid (G >= 0.5 at a node with F < 0.5): a column the hull covers, or water resting on a
  /// solid, never counts.
  /// An isolated spray particle (F = W(0) dx^3 = 0.05 at h = 2 dx) is dry: only water that the
  /// lattice resolves (a blob of several particles) counts.
  void breaking(const SnapshotField<D> &f, const Grid &g, double dx, double t, bool in_window) {
    const Frame &fr = x.frame;
    constexpr int v = D - 1; // the vertical axis of the grid
    const int ni = g.n[0], nj = D == 3 ? g.n[1] : 1, nv = g.n[v];
    const int min_gap = std::max(1, int(std::ceil(dx / s - 1e-9)));
    const double th = sph::gauge_threshold;
    // Columns within 2h of a tank wall or an open-boundary buffer are left out: the grid's
    // padding reaches beyond them, where the indicator is not the water's. The symmetry plane
    // keeps its columns (the mirror images make the sums whole there).
    std::array<double, 2> lo{-1e300, -1e300}, hi{1e300, 1e300};
    if (x.c.tank) {
      const double m = 2.0 * f.h();
      for (int d = 0; d < D - 1; ++d) {
        lo[d] = x.c.tank->min[d] + m;
        hi[d] = x.c.tank->max[d] - m;
      }
      if (x.c.open_boundary) {
        lo[0] += x.c.open_boundary->inflow_length;
        hi[0] -= x.c.open_boundary->outflow_length;
      }
      if (D == 3 && x.c.tank->symmetry_min_y)
        lo[1] = x.c.tank->min[1];
    }
    std::vector<int> upper(std::size_t(ni) * nj, 0); // wet nodes above the air; 0: not overturned
#pragma omp parallel for schedule(dynamic, 1)
    for (int j = 0; j < nj; ++j)
      for (int i = 0; i < ni; ++i) {
        const double xc = g.origin[0] + i * s, yc = D == 3 ? g.origin[1] + j * s : 0.0;
        if (xc < lo[0] || xc > hi[0] || (D == 3 && (yc < lo[1] || yc > hi[1])))
          continue;
        int state = 0, wet = 0, gap = 0; // state 0: above the water, 1: in it, 2: in air below
        for (int k = nv - 1; k >= 0; --k) {
          std::array<double, D> pt;
          pt[0] = g.origin[0] + i * s;
          if (D == 3)
            pt[1] = g.origin[1] + j * s;
          pt[v] = g.origin[v] + k * s;
          const double fk = D == 3 ? g.at(i, j, k) : g.at(i, k, 0);
          // F >= 0.5 is wet whatever G is; the ghosts are summed only where F is below it (a
          // column running from water into a solid meets such a node at the solid's face).
          bool is_wet = fk >= th;
          if (!is_wet) {
            const double gk = fk > 0 && f.ghosts_near(pt) ? f.solid_indicator(pt) : 0.0;
            if (gk >= 0.5)
              break;
            is_wet = fk / (1.0 - gk) >= th;
          }
          if (state == 0) {
            if (is_wet) {
              state = 1;
              wet = 1;
            }
          } else if (state == 1) {
            if (is_wet) {
              ++wet;
            } else {
              state = 2;
              gap = 1;
            }
          } else if (!is_wet) {
            ++gap;
          } else if (gap >= min_gap) {
            upper[i + std::size_t(ni) * j] = wet;
            break;
          } else { // a dry seam thinner than dx: still the same water
            wet += gap + 1;
            state = 1;
          }
        }
      }
    const std::array<double, 3> anchor{fr.x_fp, D == 3 ? fr.y_c : fr.z_w, fr.z_w};
    const long oi = std::lround((g.origin[0] - anchor[0]) / s);
    const long oj = D == 3 ? std::lround((g.origin[1] - anchor[1]) / s) : 0;
    long columns = 0, nodes = 0;
    double xmin = nan, xmax = nan, ymax = nan;
    for (int j = 0; j < nj; ++j)
      for (int i = 0; i < ni; ++i) {
        const int w = upper[i + std::size_t(ni) * j];
        if (w == 0)
          continue;
        ++columns;
        nodes += w;
        const double xp = fr.xp(g.origin[0] + i * s);
        xmin = std::isnan(xmin) ? xp : std::min(xmin, xp);
        xmax = std::isnan(xmax) ? xp : std::max(xmax, xp);
        if (D == 3) {
          const double yp = g.origin[1] + j * s - fr.y_c;
          ymax = std::isnan(ymax) ? yp : std::max(ymax, yp);
        }
        if (in_window)
          ++break_count[{oi + i, oj + j}];
      }
    const double area = double(columns) * std::pow(s, D - 1),
                 volume = double(nodes) * std::pow(s, D);
    if (in_window) {
      if (break_snapshots == 0)
        break_t0 = t;
      break_t1 = t;
      ++break_snapshots;
      break_area_sum += area;
      break_volume_sum += volume;
    }
    breaking_csv << t << "," << columns << "," << area << "," << volume << "," << xmin << ","
                 << xmax;
    if (D == 3)
      breaking_csv << "," << ymax;
    breaking_csv << "\n";
  }

  void finish_breaking() {
    const Frame &fr = x.frame;
    const std::string unit_a = D == 3 ? "m^2" : "m", unit_v = D == 3 ? "m^3" : "m^2";
    {
      ProductFile o(x.out("breaking.csv"));
      o.precision(8);
      o << csv_header(fr,
                      "overturning water (the breaking region): columns of the indicator "
                      "grid (spacing " +
                          std::to_string(s) +
                          " m) in which water stands "
                          "over at least dx of air over water; area [" +
                          unit_a +
                          "] = columns "
                          "x spacing^" +
                          std::to_string(D - 1) + "; volume [" + unit_v +
                          "]: the "
                          "water above the air; x_p and y_p range of those columns, NaN if none")
        << "time,columns,area,volume,x_p_min,x_p_max" << (D == 3 ? ",y_p_max" : "") << "\n"
        << breaking_csv.str();
      o.done();
    }
    if (break_snapshots > 0) {
      std::ostringstream m;
      m << "breaking: over t in [" << break_t0 << ", " << break_t1 << "] s (" << break_snapshots
        << " snapshots) mean overturned area " << break_area_sum / break_snapshots << " " << unit_a
        << ", volume " << break_volume_sum / break_snapshots << " " << unit_v;
      x.say(m.str());
    }
    const fs::path dat = x.tmp / "breaking.dat", gp = x.tmp / "breaking.gp";
    {
      ProductFile d(dat);
      d << breaking_csv.str();
      d.done();
    }
    ProductFile g(gp);
    g << "set terminal pngcairo size 900,500 noenhanced\nset output '"
      << (x.stage / "breaking.png").string() << "'\nset grid\nset datafile separator ','\n"
      << "set xlabel 't [s]'\nset ylabel 'overturned area [" << unit_a << "]'\nset y2label "
      << "'overturned volume [" << unit_v << "]'\nset y2tics\nset ytics nomirror\nset title "
      << "'overturning water (breaking region)'\nplot '" << dat.string()
      << "' using 1:3 with linespoints lw 2 title 'area', '' using 1:4 axes x1y2 with "
         "linespoints lw 2 title 'volume'\n";
    g.done();
    x.plot(gp, {"breaking.png"});
    if (D != 3)
      return;
    if (break_count.empty()) {
      x.stale.push_back("breaking_map.vti");
      x.say("breaking: no overturning water in the window: no breaking_map.vti");
      return;
    }
    // The share of the window's snapshots in which each column overturns, as an image in the
    // product frame (x_p along its first axis).
    long i0 = LONG_MAX, i1 = LONG_MIN, j0 = LONG_MAX, j1 = LONG_MIN;
    for (auto &[ij, n] : break_count) {
      const long xi = fr.sx > 0 ? ij.first : -ij.first;
      i0 = std::min(i0, xi);
      i1 = std::max(i1, xi);
      j0 = std::min(j0, ij.second);
      j1 = std::max(j1, ij.second);
    }
    Image im;
    im.n = {int(i1 - i0 + 1), int(j1 - j0 + 1), 1};
    im.origin = {double(i0) * s, double(j0) * s, 0.0};
    im.spacing = {s, s, s};
    Array share{"overturned_share", 1, std::vector<double>(std::size_t(im.n[0]) * im.n[1], 0.0)};
    for (auto &[ij, n] : break_count) {
      const long xi = fr.sx > 0 ? ij.first : -ij.first;
      share.values[std::size_t(xi - i0) + std::size_t(im.n[0]) * std::size_t(ij.second - j0)] =
          double(n) / break_snapshots;
    }
    im.arrays = {share};
    std::ostringstream what;
    what << "share of the " << break_snapshots << " snapshots, t in [" << break_t0 << ", "
         << break_t1 << "] s, in which the column holds water over air (breaking)";
    write_image_vti(x.out("breaking_map.vti"), im, FileInfo{fr.text(), break_t1, what.str()});
  }

  template <class Info>
  void make_slices(const SnapshotField<D> &f, const std::string &num, double t, Info &&info) {
    const Frame &fr = x.frame;
    if (pvd_slices.empty()) {
      pvd_slices.resize(x.p.slice_x.size());
      slice_dat.resize(x.p.slice_x.size());
    }
    const auto [j0, j1] = span(f.fluid_lo()[1], f.fluid_hi()[1], fr.y_c, s);
    const auto [k0, k1] = span(f.fluid_lo()[2], f.fluid_hi()[2] + 2 * f.h(), fr.z_w, s);
    const int ny = int(j1 - j0 + 1), nz = int(k1 - k0 + 1);
    slice_extent = {(ny - 1) * s * nd(fr), (nz - 1) * s * nd(fr)};
    for (std::size_t q = 0; q < x.p.slice_x.size(); ++q) {
      const double xp = x.p.slice_x[q], xt = fr.xt(xp);
      Image im;
      im.n = {1, ny, nz};
      im.origin = {xp, double(j0) * s, double(k0) * s};
      im.spacing = {s, s, s};
      Array vel{"velocity", 3, std::vector<double>(3 * std::size_t(ny) * nz, nan)};
      Array ind{"indicator", 1, std::vector<double>(std::size_t(ny) * nz, 0.0)};
#pragma omp parallel for schedule(dynamic, 1)
      for (int k = 0; k < nz; ++k)
        for (int j = 0; j < ny; ++j) {
          const std::array<double, 3> pt{xt, fr.y_c + double(j0 + j) * s,
                                         fr.z_w + double(k0 + k) * s};
          std::array<double, 3> u{};
          double F = 0;
          const std::size_t m = j + std::size_t(ny) * k;
          if (f.velocity(pt, u, &F)) {
            vel.values[3 * m] = fr.sx * u[0];
            vel.values[3 * m + 1] = u[1];
            vel.values[3 * m + 2] = u[2];
          }
          ind.values[m] = F;
        }
      char name[64];
      std::snprintf(name, sizeof name, "slice_%d", int(q));
      const std::string rel = std::string("slices/") + name + "_" + num + ".vti";
      im.arrays = {vel, ind};
      std::ostringstream what;
      what << "velocity (MLS, NaN where the fluid indicator < 0.5) on the plane x_p = " << xp
           << " m";
      write_image_vti(x.out(rel), im, info(what.str()));
      pvd_slices[q].emplace_back(t, rel);
      // Data for the PNG, kept beside the .vti for comparisons between runs
      // (cases/kcs/compare_slices.sh): y_p z_p u v w, one block per y line.
      const fs::path dat = x.out(std::string("slices/") + name + "_" + num + ".dat");
      ProductFile o(dat);
      for (int j = 0; j < ny; ++j) {
        for (int k = 0; k < nz; ++k) {
          const std::size_t m = j + std::size_t(ny) * k;
          o << (j0 + j) * s * nd(fr) << " " << (k0 + k) * s * nd(fr);
          for (int c = 0; c < 3; ++c)
            o << " " << vel.values[3 * m + c];
          o << "\n";
        }
        o << "\n";
      }
      slice_dat[q].push_back(dat.string());
      if (q == 0)
        slice_png_names.push_back(num + ":" + std::to_string(t));
      o.done();
    }
  }

  /// The hull's +y side at tank (x, z): the root along y of the hull's signed distance
  /// (trilinear), searched outward from the centreplane. NaN where the centreplane point lies
  /// outside the hull (above it, or beyond its ends).
  static double side_y(const sph::SolidDistance &sd, double xt, double y_c, double z) {
    const double step = 0.25 * sd.spacing;
    std::array<double, 3> q{xt, y_c, z};
    double v0, v1;
    if (!sd.value(q, v0) || v0 >= 0)
      return nan;
    for (double y = y_c + step;; y += step) {
      q[1] = y;
      if (!sd.value(q, v1))
        v1 = std::max(v0, 0.0) + step; // beyond the lattice: outside the hull
      if (v1 >= 0)
        return y - step * v1 / (v1 - v0);
      v0 = v1;
    }
  }

  /// Where the free surface meets the hull at tank x, from the hull's signed distance: the
  /// wall-corrected scan (SnapshotField::surface_on_path) on points dx outside the side at each
  /// height, so that it follows a flared side (a vertical column there runs into the hull above
  /// the water line and reads where it leaves it).
  /// Returns {y of that point - y_c, z}, or NaNs where the side is dry or absent.
  std::array<double, 2> hull_contact(const SnapshotField<D> &f, const sph::SolidDistance &sd,
                                     double xt) const {
    const Frame &fr = x.frame;
    const double dx = f.dx();
    typename SnapshotField<D>::Point hit;
    const bool wet = f.surface_on_path(
        [&](double z, typename SnapshotField<D>::Point &p) {
          const double ys = side_y(sd, xt, fr.y_c, z);
          if (std::isnan(ys))
            return false;
          p[0] = xt;
          p[1] = ys + dx;
          return true;
        },
        hit);
    if (!wet)
      return {nan, nan};
    return {hit[1] - fr.y_c, hit[D - 1]};
  }

  /// The free-surface elevation along the hull's +y side, per x_p station (spacing dx). With
  /// the hull's signed distance beside the snapshots (kcs-prep's hull_distance.h5): where the
  /// free surface meets the hull (hull_contact), read dx outside the side. Without it: the
  /// wall-corrected gauge F / (1 - G) on the vertical column dx outside the outermost ghost
  /// particle of the hull within dx of the station and of the water level (along a flared side
  /// a staircase of steps dx, whose columns run into the hull above the water line).
  void hull_profile(const SnapshotField<D> &f, double t, bool last, bool in_window) {
    const Frame &fr = x.frame;
    const double dx = f.dx();
    double x0 = x.p.hull_x_min.value_or(0.0);
    double x1 = x.p.hull_x_max ? *x.p.hull_x_max : fr.lpp;
    if (!(x1 > x0))
      throw PostError(x.c.file.string() +
                      ": post.hull_profile needs lpp > 0 or hull_x_max > hull_x_min");
    const int ns = int(std::floor((x1 - x0) / dx + 1e-9)) + 1;
    std::vector<double> yp(ns, nan), z(ns, nan); // the reading's y_p and z_p
    if (x.hull_distance) {
#pragma omp parallel for schedule(dynamic, 4)
      for (int st = 0; st < ns; ++st) {
        const auto [y, zc] = hull_contact(f, *x.hull_distance, fr.xt(x0 + st * dx));
        yp[st] = y;
        z[st] = zc - fr.z_w;
      }
    } else {
      std::vector<double> yh(ns, -std::numeric_limits<double>::max()); // outermost ghost - y_c
      const auto &ps = f.particles();
      for (std::size_t i = 0; i < ps.size(); ++i) {
        if (ps.kind[i] != std::uint8_t(sph::Kind::ghost))
          continue;
        if (x.p.hull_body >= 0 && ps.body[i] != x.p.hull_body)
          continue;
        if (std::abs(ps.pos[2][i] - fr.z_w) > dx)
          continue;
        // The ghost counts for the stations within dx of it.
        const double u = (fr.xp(ps.pos[0][i]) - x0) / dx;
        for (long st = long(std::floor(u)); st <= long(std::floor(u)) + 1; ++st)
          if (st >= 0 && st < ns && std::abs(u - double(st)) <= 1.0)
            yh[st] = std::max(yh[st], double(ps.pos[1][i]) - fr.y_c);
      }
#pragma omp parallel for schedule(dynamic, 4)
      for (int st = 0; st < ns; ++st) {
        if (yh[st] < -1e300)
          continue;
        yp[st] = yh[st] + dx;
        const std::array<double, 2> hz{fr.xt(x0 + st * dx), fr.y_c + yp[st]};
        z[st] = f.wall_gauge(hz) - fr.z_w;
      }
    }
    if (last)
      last_hull.clear();
    if (in_window) {
      if (hull_x.empty())
        for (int st = 0; st < ns; ++st)
          hull_x.push_back(x0 + st * dx);
      hull_sum.resize(std::size_t(ns), 0.0);
      hull_count.resize(std::size_t(ns), 0);
      hull_t0 = hull_snapshots == 0 ? t : std::min(hull_t0, t);
      hull_t1 = hull_snapshots == 0 ? t : std::max(hull_t1, t);
      ++hull_snapshots;
    }
    for (int st = 0; st < ns; ++st) {
      if (std::isnan(z[st]))
        continue;
      if (in_window) {
        hull_sum[std::size_t(st)] += z[st];
        ++hull_count[std::size_t(st)];
      }
      const double xp = x0 + st * dx;
      hull_csv << t << "," << xp << "," << xp * nd(fr) << "," << yp[st] << "," << z[st] << ","
               << z[st] * nd(fr) << "\n";
      if (last)
        last_hull.push_back({xp, z[st]});
    }
    if (last)
      last_hull_time = t;
  }

  void finish() {
    const Frame &fr = x.frame;
    {
      ProductFile o(x.out("series_summary.csv"));
      o.precision(9);
      // The folder the snapshots were read from: sph-post --compare finds a run's snapshots
      // and run_log.csv there when its products were made with --run elsewhere.
      o << "# snapshots: " << x.run_dir.string() << "\n"
        << "file,time,step,fluid,ghost,fluid_mass,max_speed,max_density_error,kinetic_energy\n"
        << summary.str();
      o.done();
    }
    if (x.what.particles)
      write_pvd(x.out("particles.pvd"), pvd_particles);
    if (x.what.free_surface)
      write_pvd(x.out("free_surface.pvd"), pvd_surface);
    if (x.what.gauges)
      finish_gauges();
    if (x.what.breaking)
      finish_breaking();
    if constexpr (D == 3) {
      if (x.what.mean_map)
        finish_map();
      if (x.what.slices)
        finish_slices();
      if (x.what.hull_profile) {
        {
          ProductFile o(x.out("hull_wave_profile.csv"));
          o.precision(8);
          o << csv_header(fr,
                          std::string("wave profile along the hull (+y side): ") +
                              (x.hull_distance
                                   ? "where the free surface meets the hull, read dx outside its "
                                     "side at each height (the hull's signed distance, "
                                     "hull_distance.h5); y_p: the reading point's"
                                   : "wall-corrected Eq. 7 gauge dx outside the outermost ghost "
                                     "particle of the hull at the water level"))
            << "time,x_p,x_over_lpp,y_p,z_p,z_over_lpp\n"
            << hull_csv.str();
          o.done();
        }
        const bool mean = finish_hull_mean();
        const fs::path dat = x.tmp / "hull.dat", gp = x.tmp / "hull.gp",
                       mdat = x.tmp / "hull_mean.dat";
        ProductFile d(dat);
        for (auto &[xp, z] : last_hull)
          d << xp * nd(fr) << " " << z * nd(fr) << "\n";
        d.done();
        ProductFile g(gp);
        g << "set terminal pngcairo size 1000,400 noenhanced\nset output '"
          << (x.stage / "hull_wave_profile.png").string() << "'\nset grid\n"
          << "set xlabel '" << axis_label(fr, "x") << " (from the FP)'\nset ylabel '"
          << axis_label(fr, "z") << "'\nset title 'wave profile on the hull'\nplot '"
          << dat.string() << "' using 1:2 with lines lw 2 title 't = " << last_hull_time << " s'";
        if (mean)
          g << ", '" << mdat.string() << "' using 1:2 with lines lw 2 title 'mean over t = ["
            << hull_t0 << ", " << hull_t1 << "] s'";
        g << "\n";
        g.done();
        x.plot(gp, {"hull_wave_profile.png"});
      }
    }
  }

  /// hull_wave_profile_mean.csv: the profile averaged per station over the snapshots of the
  /// window [mean_map_start, mean_map_end], with its first crest and trough (Fig. 6; see
  /// first_crest_trough), also said on the progress line; and the plot's data. False when no
  /// snapshot fell in the window.
  bool finish_hull_mean() {
    const Frame &fr = x.frame;
    if (hull_snapshots == 0) {
      x.say("hull profile: no snapshot in the window [mean_map_start, mean_map_end], no mean");
      return false;
    }
    Curve m; // x_p, z_p [m]
    std::vector<int> counts;
    for (std::size_t st = 0; st < hull_sum.size(); ++st)
      if (hull_count[st] > 0) {
        m.x.push_back(hull_x[st]);
        m.y.push_back(hull_sum[st] / hull_count[st]);
        counts.push_back(hull_count[st]);
      }
    const ProfileExtrema e = first_crest_trough(m);
    const double k = nd(fr);
    const std::string unit = fr.lpp > 0 ? " Lpp" : " m";
    std::ostringstream found;
    found.precision(4);
    found << "first crest " << e.crest_z * k << unit << " at " << axis_label(fr, "x") << " "
          << e.crest_x * k << "; down through z = 0 at " << e.down_x * k << "; first trough "
          << e.trough_z * k << unit << " at " << e.trough_x * k;
    {
      ProductFile o(x.out("hull_wave_profile_mean.csv"));
      o.precision(8);
      std::ostringstream what;
      what << "mean wave profile along the hull over t in [" << hull_t0 << ", " << hull_t1
           << "] s (" << hull_snapshots << " snapshots); snapshots: how many had the station wet";
      o << csv_header(fr, what.str()) << "# " << found.str() << "\n"
        << "x_p,x_over_lpp,z_p,z_over_lpp,snapshots\n";
      for (std::size_t i = 0; i < m.x.size(); ++i)
        o << m.x[i] << "," << m.x[i] * k << "," << m.y[i] << "," << m.y[i] * k << "," << counts[i]
          << "\n";
      o.done();
    }
    ProductFile d(x.tmp / "hull_mean.dat");
    for (std::size_t i = 0; i < m.x.size(); ++i)
      d << m.x[i] * k << " " << m.y[i] * k << "\n";
    d.done();
    std::ostringstream msg;
    msg << "hull profile: mean over t in [" << hull_t0 << ", " << hull_t1 << "] s ("
        << hull_snapshots << " snapshots): " << found.str();
    x.say(msg.str());
    return true;
  }

  // The gauge series the products are made from: sph-run's log of the [post] gauges where it
  // holds them all and agrees with the snapshots (choose_gauge_series), else the snapshots.
  std::vector<double> gauge_t;
  std::vector<std::vector<double>> gauge_rows; // per time, per gauge
  std::string gauge_source;                    // says where they come from, in the CSV headers

  /// sph-run logs the [post] gauges at every monitor_interval (monitors.csv beside the snapshots,
  /// columns gauge_NAME, z_p [m]), the same Eq. 7 reading on the same column as the snapshots'.
  /// That log is used, over the snapshots' time span, when it has a column for every gauge and
  /// its rows at the snapshot times agree with the snapshot readings within dx/1000 (they differ
  /// by round-off, or where a gauge is near a solid and sph-post corrects it for the wall); else
  /// the snapshot readings are used, with a warning that says why.
  void choose_gauge_series() {
    gauge_t = times;
    gauge_rows = gauge_z;
    gauge_source = "the snapshots";
    const fs::path log = x.run_dir / "monitors.csv";
    if (times.empty() || !fs::exists(log))
      return;
    const std::string hint = "sph-run writes it beside the snapshots";
    const std::vector<std::string> header = read_csv_header(log, hint);
    std::vector<std::string> names{"time"};
    std::string missing;
    for (const GaugePoint &g : gauges) {
      names.push_back("gauge_" + g.name);
      if (std::find(header.begin(), header.end(), names.back()) == header.end())
        missing += " " + g.name;
    }
    if (!missing.empty()) {
      x.say("gauges: from the snapshots: " + log.string() + " logs no column for" + missing +
            " (sph-run logs the [post] gauges from this version on)");
      return;
    }
    const auto col = read_csv_columns(log, names, hint);
    const std::vector<double> &t = col[0];
    // sph-run prints times to 9 significant digits: 1e-6 s, and relative 1e-8 beyond 100 s.
    const double tol_t = 1e-6 + 1e-8 * std::abs(times.back()), tol_z = x.c.dx / 1000;
    double worst = 0;
    std::string worst_gauge;
    std::size_t matched = 0;
    for (std::size_t n = 0; n < times.size(); ++n) {
      const auto it = std::lower_bound(t.begin(), t.end(), times[n] - tol_t);
      if (it == t.end() || *it > times[n] + tol_t)
        continue;
      ++matched;
      const std::size_t r = std::size_t(it - t.begin());
      for (std::size_t k = 0; k < gauges.size(); ++k) {
        const double a = col[k + 1][r], b = gauge_z[n][k];
        const double d = std::isnan(a) && std::isnan(b)   ? 0.0
                         : std::isnan(a) || std::isnan(b) ? std::numeric_limits<double>::infinity()
                                                          : std::abs(a - b);
        if (worst_gauge.empty() || d > worst) {
          worst = d;
          worst_gauge = gauges[k].name;
        }
      }
    }
    std::ostringstream m;
    m.precision(3);
    if (matched == 0) {
      m << "warning: gauges from the snapshots: " << log.string()
        << " has no row at a snapshot's time";
      x.say(m.str());
      return;
    }
    if (!(worst <= tol_z)) {
      m << "warning: gauges from the snapshots: " << log.string() << " disagrees with them by "
        << worst << " m at " << worst_gauge << " (more than dx/1000)";
      x.say(m.str());
      return;
    }
    gauge_t.clear();
    gauge_rows.clear();
    for (std::size_t r = 0; r < t.size(); ++r) {
      if (t[r] < times.front() - tol_t || t[r] > times.back() + tol_t ||
          (!gauge_t.empty() && !(t[r] > gauge_t.back())))
        continue;
      gauge_t.push_back(t[r]);
      std::vector<double> z(gauges.size());
      for (std::size_t k = 0; k < gauges.size(); ++k)
        z[k] = col[k + 1][r];
      gauge_rows.push_back(std::move(z));
    }
    m << "sph-run's " << log.string() << " (" << gauge_t.size() << " rows; at the " << matched
      << " snapshot times within " << worst << " m of the snapshot readings)";
    gauge_source = m.str();
    x.say("gauges: from " + gauge_source);
  }

  /// gauges_mean.csv: each gauge's mean, standard deviation, lowest and highest reading over the
  /// samples of the window [mean_map_start, mean_map_end] where it was wet; the means also on
  /// the progress line. Nothing when no sample falls in the window.
  void finish_gauge_means() {
    const Frame &fr = x.frame;
    std::vector<std::size_t> in; // the samples of the window
    for (std::size_t t = 0; t < gauge_t.size(); ++t)
      if (in_mean_window(x.p, gauge_t[t]))
        in.push_back(t);
    if (in.empty() || gauges.empty())
      return;
    ProductFile o(x.out("gauges_mean.csv"));
    o.precision(8);
    std::ostringstream what, line;
    what << "wave gauges over t in [" << gauge_t[in.front()] << ", " << gauge_t[in.back()]
         << "] s (" << in.size() << " samples, from " << gauge_source
         << "): z_p [m] of the free surface, over the samples where the gauge was wet (samples)";
    o << csv_header(fr, what.str()) << "gauge,x_p,y_p,mean,std,min,max,samples\n";
    line.precision(4);
    line << "gauges: mean z_p over t in [" << gauge_t[in.front()] << ", " << gauge_t[in.back()]
         << "] s:";
    for (std::size_t k = 0; k < gauges.size(); ++k) {
      const Stats st = stats_of(in.size(), [&](std::size_t r) { return gauge_rows[in[r]][k]; });
      o << gauges[k].name << "," << gauges[k].x << "," << gauges[k].y << "," << st.mean << ","
        << st.sd << "," << st.lo << "," << st.hi << "," << st.n << "\n";
      line << " " << gauges[k].name << " " << st.mean;
    }
    line << " m";
    x.say(line.str());
    o.done();
  }

  void finish_gauges() {
    const Frame &fr = x.frame;
    choose_gauge_series();
    {
      ProductFile o(x.out("gauges.csv"));
      o.precision(8);
      o << csv_header(fr, "wave gauges, Eq. 7 (sph::wave_gauge: indicator 0.5, points dx/8 "
                          "apart): z_p of the free surface [m], NaN where dry; from " +
                              gauge_source);
      o << "# gauge positions (x_p, y_p) [m]:";
      for (auto &g : gauges)
        o << " " << g.name << " (" << g.x << (fr.dim == 3 ? ", " + std::to_string(g.y) : "") << ")";
      o << "\ntime";
      for (auto &g : gauges)
        o << "," << g.name;
      o << "\n";
      for (std::size_t t = 0; t < gauge_t.size(); ++t) {
        o << gauge_t[t];
        for (double z : gauge_rows[t])
          o << "," << z;
        o << "\n";
      }
      o.done();
    }
    finish_gauge_means();
    // One PNG per group: z/Lpp against time (Figs 9, 10).
    std::map<std::string, std::vector<std::size_t>> groups;
    for (std::size_t k = 0; k < gauges.size(); ++k)
      groups[gauges[k].group.empty() ? "gauges" : gauges[k].group].push_back(k);
    const fs::path dat = x.tmp / "gauges.dat";
    {
      ProductFile d(dat);
      for (std::size_t t = 0; t < gauge_t.size(); ++t) {
        d << gauge_t[t];
        for (double z : gauge_rows[t])
          d << " " << z * nd(fr);
        d << "\n";
      }
      d.done();
    }
    const fs::path gp = x.tmp / "gauges.gp";
    ProductFile g(gp);
    g << "set terminal pngcairo size 900,500 noenhanced\nset grid\nset key outside right\n"
      << "set xlabel 't [s]'\nset ylabel '" << axis_label(fr, "wave height z") << "'\n";
    std::vector<fs::path> pngs;
    for (auto &[name, ks] : groups) {
      const fs::path png = "gauges_" + name + ".png";
      pngs.push_back(png);
      g << "set output '" << (x.stage / png).string() << "'\nset title 'wave gauges " << name
        << "'\nplot ";
      for (std::size_t i = 0; i < ks.size(); ++i)
        g << (i ? ", " : "") << "'" << dat.string() << "' using 1:" << ks[i] + 2
          << " with lines lw 2 title '" << gauges[ks[i]].name << "'";
      g << "\n";
    }
    g.done();
    x.plot(gp, pngs);
  }

  void finish_map() {
    const Frame &fr = x.frame;
    if (map_snapshots == 0)
      throw PostError(x.c.file.string() + ": post.mean_map: no snapshot with fluid in the time "
                                          "window [mean_map_start, mean_map_end]");
    // Product frame: x_p increases along the image's first axis (reversed if x_direction -x).
    Image im;
    im.n = {map_n[0], map_n[1], 1};
    const double xa = fr.xp(map_o[0]), xb = fr.xp(map_o[0] + (map_n[0] - 1) * s);
    im.origin = {std::min(xa, xb), map_o[1] - fr.y_c, 0.0};
    im.spacing = {s, s, s};
    Array mean{"mean_wave_height", 1, std::vector<double>(map_sum.size(), nan)};
    Array wet{"wet_fraction", 1, std::vector<double>(map_sum.size(), 0.0)};
    for (int j = 0; j < map_n[1]; ++j)
      for (int i = 0; i < map_n[0]; ++i) {
        const std::size_t src = i + std::size_t(map_n[0]) * j;
        const int io = fr.sx > 0 ? i : map_n[0] - 1 - i;
        const std::size_t dst = io + std::size_t(map_n[0]) * j;
        if (map_count[src] > 0)
          mean.values[dst] = map_sum[src] / map_count[src];
        wet.values[dst] = double(map_count[src]) / map_snapshots;
      }
    std::ostringstream what;
    what << "mean wave height z_p [m] over " << map_snapshots << " snapshots, t in [" << map_t0
         << ", " << map_t1 << "] s (Eq. 7 on the indicator grid); wet_fraction: share of them "
         << "with water in the column";
    im.arrays = {mean, wet};
    write_image_vti(x.out("mean_wave_height.vti"), im, FileInfo{fr.text(), map_t1, what.str()});
    const fs::path dat = x.tmp / "map.dat", gp = x.tmp / "map.gp";
    {
      // At most about 300 points per axis in the plot (the .vti keeps every node).
      const int si = (map_n[0] + 299) / 300, sj = (map_n[1] + 299) / 300;
      ProductFile d(dat);
      for (int i = 0; i < map_n[0]; i += si) {
        for (int j = 0; j < map_n[1]; j += sj) {
          const double v = mean.values[i + std::size_t(map_n[0]) * j];
          d << (im.origin[0] + i * s) * nd(fr) << " " << (im.origin[1] + j * s) * nd(fr) << " "
            << v * nd(fr) << "\n";
        }
        d << "\n";
      }
      d.done();
    }
    ProductFile g(gp);
    // Contour lines to a table first, then the map as an image under them (much faster than
    // pm3d on a fine map).
    g << "set contour base\nset cntrparam levels 12\nunset surface\nset table '"
      << (x.tmp / "map_contours.dat").string() << "'\nsplot '" << dat.string()
      << "' using 1:2:3 with lines notitle\nunset table\n"
      << "set terminal pngcairo size 1100,550 noenhanced\nset output '"
      << (x.stage / "mean_wave_height.png").string() << "'\n"
      << "set size ratio -1\nset autoscale xfix\nset autoscale yfix\n"
      << "set palette rgb 33,13,10\n"
      << "set xlabel '" << axis_label(fr, "x") << "'\nset ylabel '" << axis_label(fr, "y")
      << "'\nset cblabel '" << axis_label(fr, "mean wave height") << "'\nset title 'mean wave "
      << "height, t in [" << map_t0 << ", " << map_t1 << "] s'\n"
      << "plot '" << dat.string() << "' using 1:2:3 with image notitle, '"
      << (x.tmp / "map_contours.dat").string() << "' using 1:2 with lines lc rgb 'black' notitle\n";
    g.done();
    x.plot(gp, {"mean_wave_height.png"});
  }

  void finish_slices() {
    const Frame &fr = x.frame;
    for (std::size_t q = 0; q < pvd_slices.size(); ++q) {
      write_pvd(x.out("slice_" + std::to_string(q) + ".pvd"), pvd_slices[q]);
      const fs::path gp = x.tmp / ("slice_" + std::to_string(q) + ".gp");
      ProductFile g(gp);
      g << "set terminal pngcairo size 1500,450 noenhanced\nset size ratio -1\n"
        << "set autoscale xfix\nset autoscale yfix\n"
        << "set palette rgb 33,13,10\nset xlabel '" << axis_label(fr, "y") << "'\nset ylabel '"
        << axis_label(fr, "z") << "'\nset xtics " << tick_step(slice_extent[0], 4) << "\nset ytics "
        << tick_step(slice_extent[1], 6) << "\n";
      std::vector<fs::path> pngs;
      for (std::size_t k = 0; k < slice_dat[q].size(); ++k) {
        const std::string &nt = slice_png_names[k];
        const std::string num = nt.substr(0, nt.find(':')), t = nt.substr(nt.find(':') + 1);
        const fs::path png = "slices/slice_" + std::to_string(q) + "_" + num + ".png";
        fs::create_directories((x.stage / png).parent_path());
        pngs.push_back(png);
        g << "set output '" << (x.stage / png).string() << "'\nset multiplot layout 1,3 title "
          << "'velocity on x_p = " << x.p.slice_x[q] << " m, t = " << t << " s'\n";
        const char *comp[3] = {"u", "v", "w"};
        for (int c = 0; c < 3; ++c)
          g << "set title '" << comp[c] << " [m/s]'\nplot '" << slice_dat[q][k]
            << "' using 1:2:" << 3 + c << " with image notitle\n";
        g << "unset multiplot\n";
      }
      g.done();
      x.plot(gp, pngs);
    }
  }
};

template <int D> void run_series(Ctx &x, const std::vector<fs::path> &files, std::size_t &count) {
  Series<D> series(x);
  series.gauges = gauge_list(x.p);
  for (std::size_t k = 0; k < files.size(); ++k) {
    sph::ParticleStore<D> ps;
    sph::SnapshotMeta meta;
    x.timer.time("read", [&] { SnapshotField<D>::read(files[k], ps, meta); });
    series.snapshot(files[k], std::move(ps), meta, k == 0, k + 1 == files.size());
    ++count;
    x.say("  " + files[k].filename().string() + " done");
  }
  x.timer.time("series files", [&] { series.finish(); });
}

} // namespace

Products products_from_case(const sph::PostSpec &p) {
  Products w;
  w.particles = p.particles;
  w.free_surface = p.free_surface;
  w.gauges = p.gauges;
  w.mean_map = p.mean_map;
  w.slices = p.slices;
  w.hull_profile = p.hull_profile;
  w.breaking = p.breaking;
  w.forces = p.forces;
  return w;
}

Products parse_products(const std::string &list) {
  Products w;
  std::stringstream ss(list);
  std::string item;
  while (std::getline(ss, item, ',')) {
    if (item.empty())
      continue;
    if (item == "all") {
      for (auto &[n, m] : product_names)
        w.*m = true;
      continue;
    }
    if (item == "none")
      continue;
    bool found = false;
    for (auto &[n, m] : product_names)
      if (n == item) {
        w.*m = found = true;
      }
    if (!found) {
      std::string names;
      for (auto &[n, m] : product_names)
        names += " " + n;
      throw PostError("unknown product '" + item + "' (products:" + names + ", all, none)");
    }
  }
  return w;
}

void apply_window(const std::string &text, sph::PostSpec &p) {
  const std::string where = "--window '" + text + "'";
  const auto comma = text.find(',');
  if (comma == std::string::npos || text.find(',', comma + 1) != std::string::npos)
    throw PostError(where +
                    ": give the window as T0,T1 in seconds (T1 'end': to the last snapshot)");
  auto seconds = [&](const std::string &s, const char *which) {
    std::size_t used = 0;
    double v = std::numeric_limits<double>::quiet_NaN();
    try {
      v = std::stod(s, &used);
    } catch (const std::exception &) {
      used = 0;
    }
    if (s.empty() || used != s.size() || !std::isfinite(v) || v < 0)
      throw PostError(where + ": " + which + " '" + s + "' is not a time >= 0 in seconds");
    return v;
  };
  const std::string a = text.substr(0, comma), b = text.substr(comma + 1);
  const double t0 = seconds(a, "T0");
  const double t1 = b == "end" ? 0.0 : seconds(b, "T1");
  if (b != "end" && t1 <= t0)
    throw PostError(where + ": T1 must be later than T0");
  p.mean_map_start = t0;
  p.mean_map_end = t1;
}

void check_window(const sph::PostSpec &p, const std::filesystem::path &run_dir) {
  const auto files = list_snapshots(run_dir);
  if (files.empty())
    return;                   // make_products names the empty folder
  double first = 0, last = 0; // list_snapshots gives them in order
  for (std::size_t i = 0; i < files.size(); ++i) {
    last = sph::read_snapshot_meta(files[i]).time;
    if (in_mean_window(p, last))
      return;
    if (i == 0)
      first = last;
  }
  std::ostringstream m;
  m << "the window [" << p.mean_map_start << ", ";
  if (p.mean_map_end > 0)
    m << p.mean_map_end;
  else
    m << "end";
  m << "] s holds no snapshot of " << run_dir.string() << " (its " << files.size()
    << " snapshots span t = " << first << " to " << last << " s)";
  throw PostError(m.str());
}

std::vector<GaugePoint> kcs_table2() {
  std::vector<GaugePoint> g;
  for (const auto &s : sph::kcs_table2_gauges())
    g.push_back({s.name, s.group, s.position[0], s.position[1], true});
  return g;
}

std::vector<GaugePoint> gauge_list(const sph::PostSpec &p) {
  std::vector<GaugePoint> g;
  for (const auto &s : sph::post_gauges(p))
    g.push_back({s.name, s.group, s.position[0], s.position[1], s.table2});
  return g;
}

/// The force of the fluid on each solid over time (the hull's resistance, issue 6), from
/// sph-run's monitors.csv beside the snapshots (its force_BODY_x, _y, _z columns: the total,
/// pressure and viscous): forces.png against time and forces_mean.csv, each column's mean,
/// standard deviation, lowest and highest over the window [mean_map_start, mean_map_end]; the
/// means also on the progress line. Throws naming the file when it is missing or logs no force.
static void forces_product(Ctx &x, const fs::path &monitors, double t_last) {
  const std::string hint = "sph-run writes it beside the snapshots";
  std::vector<std::string> names{"time"};
  for (const auto &h : read_csv_header(monitors, hint))
    if (h.rfind("force_", 0) == 0)
      names.push_back(h);
  if (names.size() == 1)
    throw PostError(monitors.string() + ": no force_ column: the case logs no solid's force "
                                        "(it needs a hull or an obstacle and monitor_interval)");
  const auto col = read_csv_columns(monitors, names, hint);
  const sph::PostSpec &p = x.p;
  std::vector<std::size_t> in;
  // An open window ends at the last snapshot, as for the other means: a run still going, or one
  // killed, has logged rows past it. An explicit end is the user's (the log does not need
  // snapshots).
  const double t_end = p.mean_map_end > 0 ? p.mean_map_end : t_last;
  for (std::size_t r = 0; r < col[0].size(); ++r)
    if (in_mean_window(p, col[0][r]) && col[0][r] <= t_end + 1e-6 + 1e-8 * t_end)
      in.push_back(r);
  const std::string unit = x.c.dimension == 3 ? "N" : "N/m";
  if (!in.empty()) {
    ProductFile o(x.out("forces_mean.csv"));
    o.precision(8);
    std::ostringstream what, line;
    what << "force of the fluid on each solid [" << unit << "] (sph-run's " << monitors.string()
         << ", the total of pressure and viscous terms; components along the tank's axes, not the "
            "frame's) over t in ["
         << col[0][in.front()] << ", " << col[0][in.back()] << "] s (" << in.size() << " rows)";
    o << csv_header(x.frame, what.str()) << "column,mean,std,min,max,samples\n";
    line.precision(4);
    line << "forces: mean over t in [" << col[0][in.front()] << ", " << col[0][in.back()] << "] s:";
    for (std::size_t k = 1; k < names.size(); ++k) {
      const Stats st = stats_of(in.size(), [&](std::size_t r) { return col[k][in[r]]; });
      o << names[k] << "," << st.mean << "," << st.sd << "," << st.lo << "," << st.hi << "," << st.n
        << "\n";
      line << " " << names[k] << " " << st.mean << " (std " << st.sd << ")";
    }
    line << " " << unit;
    x.say(line.str());
    o.done();
  } else {
    x.say("forces: no row of " + monitors.string() + " in the window, no means");
  }
  const fs::path dat = x.tmp / "forces.dat", gp = x.tmp / "forces.gp";
  {
    ProductFile d(dat);
    for (std::size_t r = 0; r < col[0].size(); ++r) {
      for (std::size_t k = 0; k < names.size(); ++k)
        d << (k ? " " : "") << col[k][r];
      d << "\n";
    }
    d.done();
  }
  // One panel per column, so that the resistance (x) is not flattened by the lift (z).
  ProductFile g(gp);
  const std::size_t panels = names.size() - 1;
  g << "set terminal pngcairo size 900," << 60 + 220 * panels << " noenhanced\nset output '"
    << (x.stage / "forces.png").string() << "'\nset grid\nset multiplot layout " << panels
    << ",1 title 'force of the fluid on the solids'\n";
  for (std::size_t k = 1; k < names.size(); ++k)
    g << "set xlabel " << (k + 1 == names.size() ? "'t [s]'" : "''") << "\nset ylabel '" << names[k]
      << " [" << unit << "]'\nplot '" << dat.string() << "' using 1:" << k + 1
      << " with lines lw 2 notitle\n";
  g << "unset multiplot\n";
  g.done();
  x.plot(gp, {"forces.png"});
}

PostReport make_products(const sph::Case &c, const fs::path &run_dir, const fs::path &post_dir,
                         const Products &what,
                         const std::function<void(const std::string &)> &log) {
  const auto files = list_snapshots(run_dir);
  if (files.empty())
    throw PostError(run_dir.string() + ": no snapshot (snap_NNNNNN.h5) in this folder: an empty "
                                       "series (run sph-run first)");
  const sph::PostSpec &p = c.post;
  if (what.gauges && gauge_list(p).empty())
    throw PostError(c.file.string() + ": gauges asked for, but [post] has no gauge: set "
                                      "kcs_table2 = true or add [[post.gauge]] entries");
  if (what.slices && p.slice_x.empty())
    throw PostError(c.file.string() + ": slices asked for, but post.slice_x is empty");
  // Every file is checked before anything is written: a missing, truncated or foreign file
  // stops the run here, naming it.
  // So does a series of more than one lattice (snapshots of two runs in one folder) or one
  // written for another case's lattice: every product assumes the case's dx and h throughout.
  std::optional<sph::SnapshotMeta> first;
  double t_last = 0; // the time of the last snapshot
  auto fmt = [](double v) {
    std::ostringstream o;
    o.precision(9);
    o << v;
    return o.str();
  };
  for (const auto &f : files) {
    const sph::SnapshotMeta m = sph::read_snapshot_meta(f);
    t_last = m.time;
    if (m.dimension != c.dimension)
      throw PostError(f.string() + ": a " + std::to_string(m.dimension) + "D snapshot, but " +
                      c.file.string() + " is a " + std::to_string(c.dimension) + "D case");
    if (!first) {
      first = m;
      if (std::abs(m.dx - c.dx) > 1e-9 * c.dx)
        throw PostError(f.string() + ": written with dx = " + fmt(m.dx) + " m, but " +
                        c.file.string() + " has dx = " + fmt(c.dx) + " m (another case's run?)");
    } else if (m.dx != first->dx || m.h != first->h) {
      throw PostError(f.string() + ": dx = " + fmt(m.dx) + " m, h = " + fmt(m.h) + " m, but " +
                      files.front().string() + " has dx = " + fmt(first->dx) +
                      " m, h = " + fmt(first->h) + " m: snapshots of one run only in a folder");
    }
  }
  if (c.dimension == 2 && (what.mean_map || what.slices || what.hull_profile))
    throw PostError(c.file.string() +
                    ": mean_map, slices and hull_profile are made for 3D scenes only");

  Ctx x{c, p, what, {}, {}, {}, log, {}, {}, false, {}, {}, {}};
  x.run_dir = fs::weakly_canonical(fs::absolute(run_dir));
  // kcs-prep writes the hull's signed distance beside the snapshots, or one folder up from
  // the post folder when the snapshots lie elsewhere (sph-post --run).
  fs::path distance_file = run_dir / "hull_distance.h5";
  if (!fs::exists(distance_file))
    distance_file = post_dir.parent_path() / "hull_distance.h5";
  if (what.hull_profile && fs::exists(distance_file)) {
    x.hull_distance = sph::read_solid_distance(distance_file);
    if (p.hull_body >= 0 && x.hull_distance->body != p.hull_body)
      throw PostError(distance_file.string() + ": the signed distance of body " +
                      std::to_string(x.hull_distance->body) + ", but " + c.file.string() +
                      " has post.hull_body = " + std::to_string(p.hull_body));
  }
  x.frame.dim = c.dimension;
  x.frame.x_fp = p.x_fp;
  x.frame.sx = p.x_direction;
  x.frame.y_c = p.y_centreplane;
  x.frame.z_w = p.water_level;
  x.frame.lpp = p.lpp;
  {
    std::ostringstream m;
    m << "heights z_p from " << (c.dimension == 3 ? "z" : "the second coordinate") << " = "
      << p.water_level << " m (post.water_level"
      << (c.open_boundary ? "; left out, it is open_boundary.water_level" : "") << ")";
    x.say(m.str());
  }
  const sph::StagingDir staging(post_dir, ".staging-");
  x.stage = staging.path();
  x.tmp = staging / ".work";
  fs::create_directories(x.tmp);

  PostReport rep;
  if (what.forces) // first: a missing log stops the run before the snapshots are read
    x.timer.time("forces", [&] { forces_product(x, run_dir / "monitors.csv", t_last); });
  if (c.dimension == 2)
    run_series<2>(x, files, rep.snapshots);
  else
    run_series<3>(x, files, rep.snapshots);

  // All complete: move into place (each rename replaces one file atomically).
  staging.commit(x.files);
  for (const fs::path &rel : x.stale)
    fs::remove(post_dir / rel);
  rep.files = x.files;
  for (auto &[k, v] : x.timer.s)
    rep.seconds.emplace_back(k, v);
  return rep;
}

} // namespace post
