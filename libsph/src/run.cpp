#include "sph/run.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <stdexcept>

#include <omp.h>

#include "sph/open_boundary.hpp"
#include "sph/probes.hpp"
#include "sph/snapshot.hpp"
#include "sph/solver.hpp"

namespace sph {

std::optional<RunLogRow> parse_run_log_row(const std::string &line) {
  long long k = 0, step = 0, n = 0;
  int threads = 0;
  double t = 0, wall = 0, cpu = 0;
  if (std::sscanf(line.c_str(), "%lld,%lf,%lld,%lld,%d,%lf,%lf", &k, &t, &step, &n, &threads, &wall,
                  &cpu) != 7)
    return std::nullopt;
  return RunLogRow{k, t, step, std::size_t(n), threads, wall, cpu};
}

std::string snapshot_name(std::int64_t k) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "snap_%06lld.h5", static_cast<long long>(k));
  return buf;
}

std::optional<std::int64_t> snapshot_index(const std::string &n) {
  if (n.size() != 14 || n.compare(0, 5, "snap_") != 0 || n.compare(11, 3, ".h5") != 0 ||
      !std::all_of(n.begin() + 5, n.begin() + 11, [](char ch) { return ch >= '0' && ch <= '9'; }))
    return std::nullopt;
  return std::stoll(n.substr(5, 6));
}

namespace {

namespace fs = std::filesystem;

/// The solids whose force is logged, as (body index, name): the obstacles and the hull.
std::vector<std::pair<std::uint8_t, std::string>> bodies(const Case &c) {
  std::vector<std::pair<std::uint8_t, std::string>> b;
  for (std::size_t k = 0; k < c.obstacles.size(); ++k)
    b.emplace_back(std::uint8_t(2 + k), c.obstacles[k].name.empty()
                                            ? "obstacle" + std::to_string(k + 1)
                                            : c.obstacles[k].name);
  if (c.hull)
    b.emplace_back(std::uint8_t(2 + c.obstacles.size()), "hull");
  return b;
}

/// Writes a log's header and the rows kept from an earlier run through a temporary name (so that
/// a kill leaves the old file or the new one, never a half), and opens it for appending rows.
std::ofstream rewrite_log(const fs::path &file, const std::string &header,
                          const std::string &kept) {
  const fs::path tmp = tmp_name(file);
  {
    std::ofstream out(tmp, std::ios::trunc);
    out << header << "\n" << kept;
    out.close();
    if (!out)
      throw std::runtime_error("cannot write " + tmp.string());
  }
  fs::rename(tmp, file);
  std::ofstream out(file, std::ios::app);
  out.precision(9);
  return out;
}

/// Appends rows to monitors.csv: time and every probe the case asks for.
template <int D> class Monitors {
public:
  // On resume, `first` is the index of the first row the resumed run writes (row j is at time
  // j * every): the rows before it are kept, so that the log continues seamlessly. A row cut short
  // by a killed run, or one that does not parse, is dropped.
  Monitors(const Case &c, const fs::path &file, std::int64_t first, double every, bool resume)
      : c_(c), file_(file) {
    std::ostringstream head;
    head << "time,max_speed";
    if (c.front_position)
      head << ",front_x";
    for (auto &p : c.pressure_probes)
      head << ",p_" << p.name;
    for (auto &g : c.wave_gauges)
      head << ",eta_" << g.name;
    // The [post] gauges (Table 2, [[post.gauge]]), z_p in the [post] frame, at the tank positions
    // x = x_fp + x_direction x_p, y = y_centreplane + y_p; those outside the tank are left out
    // (sph-post leaves out the Table 2 ones and stops at a listed one).
    for (const PostGaugeSpec &g : post_gauges(c.post)) {
      std::array<Real, D - 1> x;
      x[0] = Real(c.post.x_fp + c.post.x_direction * g.position[0]);
      if constexpr (D == 3)
        x[1] = Real(c.post.y_centreplane + g.position[1]);
      bool inside = true;
      if (c.tank)
        for (int d = 0; d < D - 1; ++d)
          inside &= x[d] >= c.tank->min[d] && x[d] <= c.tank->max[d];
      if (!inside)
        continue;
      post_gauges_.push_back(x);
      head << ",gauge_" << g.name;
    }
    // Force of the fluid on each solid [N; N/m in 2D] (the half hull in a half-ship scene):
    // the total and its viscous part.
    for (auto &b : bodies(c))
      for (const char *part : {"force_", "viscous_"})
        for (int d = 0; d < D; ++d)
          head << "," << part << b.second << "_"
               << "xyz"[d == D - 1 ? 2 : d];
    if (wall_guard_needed(c)) // particles put back out of a wall (see Solver::guard_walls)
      head << ",reflected";
    if (c.open_boundary) { // Section 2.3: mass in the tank and through the buffers [kg]
      head << ",mass_fluid,mass_tank,mass_in,mass_out,mass_removed,mass_lost,lost";
      if (side_open<D>(c))
        head << ",mass_side_in,mass_side_out"; // through the open side, in and out
    } else if (c.tank && c.tank->open_top)     // splashes thrown out of the tank, removed
      head << ",lost,mass_lost";
    const std::string header = head.str();
    std::string kept;
    if (resume && fs::exists(file)) {
      std::ifstream in(file, std::ios::binary);
      const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
      std::size_t at = text.find('\n'); // after the header; rows have as many columns as it
      const auto columns = std::count(text.begin(), text.begin() + std::min(at, text.size()), ',');
      while (at != std::string::npos && at + 1 < text.size()) {
        const std::size_t end = text.find('\n', at + 1);
        if (end == std::string::npos)
          break; // the last row was cut short
        const std::string line = text.substr(at + 1, end - at - 1);
        at = end;
        char *stop = nullptr;
        const double t = std::strtod(line.c_str(), &stop);
        if (line.empty() || stop == line.c_str() || *stop != ',' || !std::isfinite(t) ||
            std::count(line.begin(), line.end(), ',') != columns)
          continue;
        if (std::llround(t / every) < first)
          kept += line + "\n";
      }
    }
    out_ = rewrite_log(file, header, kept);
  }

  void record(Solver<D> &s) {
    s.refresh();
    const auto &ps = s.particles();
    double u2max = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      if (ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost))
        continue;
      double u2 = 0;
      for (int d = 0; d < D; ++d)
        u2 += double(ps.vel[d][i]) * ps.vel[d][i];
      u2max = std::max(u2max, u2);
    }
    out_ << s.time() << "," << std::sqrt(u2max);
    if (c_.front_position)
      out_ << "," << front_position<D>(ps);
    for (auto &p : c_.pressure_probes) {
      std::array<Real, D> x;
      for (int d = 0; d < D; ++d)
        x[d] = Real(p.position[d]);
      out_ << "," << probe_pressure<D>(ps, s.grid(), s.kernel(), s.physics(), x);
    }
    if (!c_.wave_gauges.empty() || !post_gauges_.empty()) {
      // Eq. 7 on the column sph-post's gauges scan too (the same reading at a snapshot's time).
      const std::array<double, 2> z = wave_gauge_column<D>(ps, s.physics().h);
      for (auto &g : c_.wave_gauges) {
        std::array<Real, D - 1> x;
        for (int d = 0; d < D - 1; ++d)
          x[d] = Real(g.position[d]);
        out_ << "," << wave_gauge<D>(ps, s.grid(), s.kernel(), x, z[0], z[1], c_.dx);
      }
      // The [post] gauges read as sph-post reads them near a solid (equal to Eq. 7's plain
      // reading where no ghost particle is near the column).
      for (const auto &x : post_gauges_)
        out_ << ","
             << wave_gauge_at_wall<D>(ps, s.grid(), s.kernel(), x, z[0], z[1], c_.dx) -
                    c_.post.water_level;
    }
    const auto solids = bodies(c_);
    if (!solids.empty())
      s.refresh_pressure();
    for (auto &b : solids) {
      // With Eq. 6 as the next step's first stage applies it (refresh_pressure above).
      const BodyForce<D> f = body_force<D>(ps, s.grid(), s.kernel(), s.physics(), b.first);
      for (int d = 0; d < D; ++d)
        out_ << "," << f.total[d];
      for (int d = 0; d < D; ++d)
        out_ << "," << f.viscous[d];
    }
    if (s.features().wall_guard)
      out_ << "," << s.reflected();
    if (!s.open_boundary() && s.features().splash_removal)
      out_ << "," << s.lost() << "," << s.mass_lost();
    if (const OpenBoundary<D> *ob = s.open_boundary()) {
      // mass_fluid: the fluid particles'. mass_tank: the water between the buffers, each particle
      // weighted by the share of its lattice cell inside [x_in1, x_out0] (ramps of width dx at
      // both ends), so that a layer crossing into a buffer does not make it jump.
      double mass = 0, tank = 0;
      // With an open side (Kind::side beyond y = W) the water is also weighed by its cell's
      // share on the tank's side of that face.
      const double dx = c_.dx, a = ob->inflow_end(), b = ob->outflow_start();
      const bool side = ob->side_open();
      const double w = c_.tank->max[1], w0 = c_.tank->min[1] - 1;
      for (std::size_t i = 0; i < ps.size(); ++i) {
        if (ps.kind[i] == static_cast<std::uint8_t>(Kind::fluid))
          mass += ps.mass[i];
        if (ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost))
          continue;
        double share = cell_share(ps.pos[0][i], a, b, dx);
        if (side)
          share *= cell_share(ps.pos[1][i], w0, w, dx);
        tank += share * ps.mass[i];
      }
      const OpenBoundaryTotals &t = ob->totals();
      out_ << "," << mass << "," << tank << "," << t.mass_in << "," << t.mass_out << ","
           << t.mass_removed << "," << t.mass_lost << "," << t.lost;
      if (side)
        out_ << "," << t.mass_side_in << "," << t.mass_side_out;
    }
    out_ << "\n";
    out_.flush();
  }

private:
  const Case &c_;
  fs::path file_;
  std::vector<std::array<Real, D - 1>> post_gauges_; // tank (x[, y]) of the logged [post] gauges
  std::ofstream out_;
};

/// The run's cost log, run_log.csv: one row per snapshot written, with the wall and CPU time
/// the series has taken to reach it, summed over the invocations that made it (a resumed run
/// continues from the row of the snapshot it resumed from; rows after it, from a run killed
/// later, are dropped). CPU time is the process's, all threads together: on a shared machine it
/// measures the work where the wall time also counts the waiting. Work done after the last
/// snapshot of a killed run is lost and not counted.
class RunLog {
public:
  RunLog(const fs::path &file, double t_resume, bool resume) {
    std::string kept;
    if (resume && fs::exists(file)) {
      std::ifstream in(file);
      std::string line;
      while (std::getline(in, line)) {
        const auto row = parse_run_log_row(line);
        if (!row || row->time > t_resume * (1 + 1e-12) + 1e-12)
          continue;
        kept += line + "\n";
        wall0_ = row->wall_s;
        cpu0_ = row->cpu_s;
      }
    }
    out_ = rewrite_log(file, run_log_header, kept);
  }

  /// `wall_s` and `cpu_s`: this invocation's, since the solver started.
  void record(std::int64_t snapshot, double t, std::int64_t step, std::size_t particles,
              double wall_s, double cpu_s) {
    out_ << snapshot << "," << t << "," << step << "," << particles << "," << omp_get_max_threads()
         << "," << wall0_ + wall_s << "," << cpu0_ + cpu_s << "\n";
    out_.flush();
  }

private:
  std::ofstream out_;
  double wall0_ = 0, cpu0_ = 0; // the series' times at the snapshot resumed from
};

/// DIR/snap_K.h5 for every K >= `first`, highest first: what an earlier run left past where this
/// one starts. The input is never among them; a resume from a snapshot numbered past `first` (the
/// case's snapshot_interval changed since the series was written) is refused.
std::vector<std::pair<std::int64_t, fs::path>> later_snapshots(const RunOptions &opt,
                                                               std::int64_t first) {
  std::vector<std::pair<std::int64_t, fs::path>> later;
  std::error_code ec;
  for (const auto &e : fs::directory_iterator(opt.out_dir, ec)) {
    const auto index = snapshot_index(e.path().filename().string());
    if (!index || *index < first)
      continue;
    const std::int64_t k = *index;
    std::error_code same_ec; // the input exists (it has been read)
    if (fs::equivalent(e.path(), opt.input, same_ec)) {
      // A run stopped at a t_end between two snapshot times wrote its end state as the next
      // number, which the resumed run writes again at its own time.
      if (k == first)
        continue;
      throw SnapshotError(e.path(), "resumed from snapshot " + std::to_string(k) +
                                        ", but at its time the case's output.snapshot_interval "
                                        "numbers the next one " +
                                        std::to_string(first) +
                                        ": the interval changed since the series was written "
                                        "(resume with the interval it was written with)");
    }
    later.emplace_back(k, e.path());
  }
  if (ec)
    throw std::runtime_error(opt.out_dir.string() + ": cannot list the folder: " + ec.message());
  std::sort(later.rbegin(), later.rend());
  return later;
}

/// "N snapshot(s)" and "snap_A.h5 to snap_B.h5" (or the one name) for `later` (highest first, not
/// empty): how the refusal and the removal name an earlier series.
std::string snapshot_count(std::size_t n) {
  return std::to_string(n) + (n == 1 ? " snapshot" : " snapshots");
}
std::string series_range(const std::vector<std::pair<std::int64_t, fs::path>> &later) {
  return (later.size() == 1 ? "" : later.back().second.filename().string() + " to ") +
         later.front().second.filename().string();
}

/// Removes `later` (highest first) and a stale DIR/last_good.h5; says what went through
/// opt.on_notice. True if anything was removed.
bool remove_later_snapshots(const RunOptions &opt,
                            const std::vector<std::pair<std::int64_t, fs::path>> &later,
                            double t0) {
  // last_good.h5 (a blow-up's last state) is stale on a fresh run, and on a resume from an
  // earlier state it belongs to the branch given up; one that cannot be read is left alone.
  const fs::path good = opt.out_dir / "last_good.h5";
  bool stale_good = false;
  std::error_code same_ec;
  if (fs::exists(good) && !fs::equivalent(good, opt.input, same_ec)) {
    if (!opt.resume)
      stale_good = true;
    else
      try {
        stale_good = read_snapshot_meta(good).time > t0 + 1e-9 * std::max(1.0, t0);
      } catch (const SnapshotError &) {
      }
  }
  auto remove = [](const fs::path &f) {
    std::error_code ec;
    if (!fs::remove(f, ec) && ec)
      throw std::runtime_error(f.string() + ": cannot remove this file of an earlier run (" +
                               ec.message() + "): a new series must not mix with it");
  };
  for (const auto &[k, f] : later)
    remove(f);
  if (stale_good)
    remove(good);
  if (later.empty() && !stale_good)
    return false;
  if (!opt.on_notice)
    return true;
  std::string what;
  if (!later.empty())
    what = snapshot_count(later.size()) + " (" + series_range(later) + ")";
  if (stale_good)
    what += what.empty() ? "last_good.h5" : " and last_good.h5";
  opt.on_notice("removed " + what + " of an earlier run from " + opt.out_dir.string() +
                (opt.resume ? ": they lie after the snapshot resumed from"
                            : ": a fresh run starts a new series"));
  return true;
}

/// Removes what killed writes of sph-run left in DIR: `snap_NNNNNN.h5.tmp` and the logs' `.tmp`
/// files are never whole (a write renames its file into place only once it is), and the next
/// write of that name would start them again.
void remove_killed_writes(const RunOptions &opt) {
  std::vector<fs::path> left;
  std::error_code ec;
  for (const auto &e : fs::directory_iterator(opt.out_dir, ec)) {
    const fs::path &f = e.path();
    const fs::path written = f.parent_path() / f.stem(); // the name a write was for, if any
    if (tmp_name(written) != f)
      continue;
    const std::string base = written.filename().string();
    if (snapshot_index(base) || base == "monitors.csv" || base == "run_log.csv" ||
        base == "snapshots.xdmf" || base == "last_good.h5")
      left.push_back(f);
  }
  for (const fs::path &f : left)
    fs::remove(f, ec); // best effort: a leftover that stays is harmless
}

/// A fresh run refused (RunOptions::keep_earlier_series) because DIR holds an earlier series
/// that went past its first snapshot: continuing it or giving it up is the user's choice.
void refuse_over_earlier_series(const RunOptions &opt,
                                const std::vector<std::pair<std::int64_t, fs::path>> &later) {
  if (opt.resume || !opt.keep_earlier_series || later.empty() || later.front().first < 1)
    return; // nothing, or only a t = 0 state (which a fresh run writes again), would be lost
  std::string reach;
  try {
    char t[32];
    std::snprintf(t, sizeof t, "%.6g", read_snapshot_meta(later.front().second).time);
    reach = std::string(", to t = ") + t + " s";
  } catch (const std::exception &) { // a broken one still counts; its time is not said
  }
  const bool one = later.size() == 1;
  throw std::runtime_error(
      opt.out_dir.string() + " holds " + snapshot_count(later.size()) + " of an earlier run (" +
      series_range(later) + reach + "): a fresh run would remove " + (one ? "it" : "them") +
      ". Continue that run with --resume latest, or start a new series with --overwrite (which "
      "removes " +
      (one ? "it" : "them") + "), or give another --out folder");
}

/// The hull's distance field and the fill must be of one kcs-prep run. Every hull ghost lies
/// inside the hull by the field, or at most dx/2 outside where the solid is thinner than the
/// lattice (0.495 dx at most in the KCS fills). A field of another fill (another trim, sinkage
/// or place of the hull) leaves ghosts further out, and the wall guard would then hold the fluid
/// off a wall that is not there.
void check_hull_field(const ParticleStore<3> &ps, const SolidDistance &field, double dx,
                      const fs::path &field_file, const fs::path &input) {
  constexpr const char *not_one_fill =
      ": the two files are not of one fill (kcs-prep writes both; run it again)";
  std::size_t ghosts = 0, outside = 0, off_field = 0;
  double worst = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind[i] != static_cast<std::uint8_t>(Kind::ghost) || ps.body[i] != field.body)
      continue;
    ++ghosts;
    double v = 0;
    if (!field.value({ps.pos[0][i], ps.pos[1][i], ps.pos[2][i]}, v))
      ++off_field;
    else if (v > dx) {
      ++outside;
      worst = std::max(worst, v);
    }
  }
  if (ghosts == 0)
    throw SnapshotError(field_file, "a distance field for body " + std::to_string(field.body) +
                                        ", but " + input.string() +
                                        " holds no ghost particle of that body" + not_one_fill);
  if (outside + off_field == 0)
    return;
  std::string where;
  if (outside > 0) {
    char far[32];
    std::snprintf(far, sizeof far, "%.3g", worst / dx);
    where = std::to_string(outside) + " up to " + far + " dx out";
  }
  if (off_field > 0)
    where += (where.empty() ? "" : ", ") + std::to_string(off_field) + " beyond its lattice";
  throw SnapshotError(field_file, std::to_string(outside + off_field) + " of the " +
                                      std::to_string(ghosts) + " hull ghost particles of " +
                                      input.string() +
                                      " lie more than dx outside the hull by this field (" + where +
                                      ")" + not_one_fill);
}

double process_cpu_s() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

template <int D> RunResult run_dim(const Case &c, const RunOptions &opt) {
  fs::create_directories(opt.out_dir);
  ParticleStore<D> ps;
  SnapshotMeta meta;
  read_snapshot(opt.input, ps, meta);
  const double t0 = opt.resume ? meta.time : 0.0;
  const std::int64_t step0 = opt.resume ? meta.step : 0;
  Solver<D> solver(c, std::move(ps), t0, step0,
                   opt.resume ? meta.counters : std::map<std::string, double>{});
  if constexpr (D == 3)
    if (c.hull) {
      // The hull's wall guard needs its distance field, which kcs-prep writes beside the
      // particles.
      const fs::path f = opt.out_dir / "hull_distance.h5";
      if (!fs::exists(f))
        throw SnapshotError(f, "missing: the hull's signed distance field for the wall guard "
                               "(kcs-prep writes it beside particles.h5; run kcs-prep again)");
      SolidDistance field = read_solid_distance(f);
      if (field.body != int(2 + c.obstacles.size()))
        throw SnapshotError(f, "body index " + std::to_string(field.body) +
                                   ", but the case's hull "
                                   "is body " +
                                   std::to_string(2 + c.obstacles.size()));
      check_hull_field(solver.particles(), field, c.dx, f, opt.input);
      solver.guard_solid(std::move(field));
    }

  SnapshotMeta out_meta;
  out_meta.dx = c.dx;
  out_meta.h = solver.physics().h;
  out_meta.c0 = solver.physics().c0;
  out_meta.rho0 = c.density;
  out_meta.dimension = D;
  out_meta.case_text = c.source_text;
  out_meta.case_name = c.name;

  const double snap_dt = c.snapshot_interval > 0 ? c.snapshot_interval : c.t_end;
  const double mon_dt = c.monitor_interval > 0 ? c.monitor_interval : snap_dt;
  // Output k is at time k * snap_dt; the counters continue from the resume time.
  auto index_after = [](double t, double every) {
    return static_cast<std::int64_t>(std::floor(t / every * (1 + 1e-12) + 1e-9)) + 1;
  };
  std::int64_t next_snap = opt.resume ? index_after(t0, snap_dt) : 0;
  std::int64_t next_mon = opt.resume ? index_after(t0, mon_dt) : 0;

  // The XDMF series: existing snapshots up to the resume time, then new ones. A kept snapshot
  // later than the resume time means the numbering changed (another snapshot_interval).
  std::map<std::int64_t, XdmfEntry> series;
  if (opt.resume)
    for (std::int64_t k = 0; k < next_snap; ++k) {
      const fs::path f = opt.out_dir / snapshot_name(k);
      if (!fs::exists(f))
        continue;
      const SnapshotMeta m = read_snapshot_meta(f);
      if (m.time > t0 + 1e-9 * std::max(1.0, t0))
        throw SnapshotError(f,
                            "at t = " + std::to_string(m.time) +
                                " s, after the snapshot resumed from (t = " + std::to_string(t0) +
                                " s), yet numbered before it: the case's "
                                "output.snapshot_interval changed since the series was written");
      series[k] = XdmfEntry{snapshot_name(k), m.time, read_snapshot_size(f), D};
    }
  auto write_index = [&] {
    std::vector<XdmfEntry> v;
    for (auto &[kk, e] : series)
      v.push_back(e);
    write_xdmf(opt.out_dir / "snapshots.xdmf", v);
  };

  // What an earlier run left past the point this one starts from is not this run's series:
  // snapshots after the resume time (all of them on a fresh run, and its last_good.h5). They go
  // once the input has been read and checked, so that a refused run leaves them as they were;
  // the highest first, so that a kill part-way leaves a series that ends cleanly. The index
  // then lists what is left (none on a fresh run: no index until the first snapshot).
  const auto later = later_snapshots(opt, next_snap);
  refuse_over_earlier_series(opt, later);
  remove_killed_writes(opt);
  if (remove_later_snapshots(opt, later, t0)) {
    if (series.empty())
      fs::remove(opt.out_dir / "snapshots.xdmf");
    else
      write_index();
  }
  Monitors<D> monitors(c, opt.out_dir / "monitors.csv", next_mon, mon_dt, opt.resume);

  RunLog run_log(opt.out_dir / "run_log.csv", t0, opt.resume);
  const auto wall0 = std::chrono::steady_clock::now();
  const double cpu0 = process_cpu_s();
  auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  };

  auto write_snap = [&](std::int64_t k) {
    solver.refresh();
    out_meta.time = solver.time();
    out_meta.step = solver.step();
    out_meta.counters = solver.counters();
    // The cost row first: a run killed between the two resumes from the previous snapshot and
    // drops the row; the other order would leave a snapshot without its row.
    run_log.record(k, solver.time(), solver.step(), solver.particles().size(), wall(),
                   process_cpu_s() - cpu0);
    write_snapshot(opt.out_dir / snapshot_name(k), solver.particles(), out_meta);
    series[k] = XdmfEntry{snapshot_name(k), solver.time(), solver.particles().size(), D};
    write_index();
  };
  double last_report = -1e9;
  RunResult res;
  const double eps = 1e-12 * std::max(1.0, c.t_end);

  // The monitor row goes first: a run killed between the two resumes from the previous
  // snapshot and writes the row again; the other order would lose the row.
  auto outputs_due = [&] {
    if (next_mon * mon_dt <= solver.time() + eps) {
      monitors.record(solver);
      next_mon = index_after(solver.time(), mon_dt);
    }
    if (next_snap * snap_dt <= solver.time() + eps || solver.time() >= c.t_end - eps) {
      write_snap(next_snap);
      next_snap = index_after(solver.time(), snap_dt);
    }
  };
  if (!opt.resume)
    outputs_due();

  while (solver.time() < c.t_end - eps && (opt.max_steps < 0 || res.steps < opt.max_steps)) {
    const double t_event = std::min({next_snap * snap_dt, next_mon * mon_dt, c.t_end});
    try {
      solver.advance(t_event - solver.time());
    } catch (const BlowUpError &e) {
      // The solver is back at the start of the failed step: the last good state, written
      // beside the series (sph-run --resume DIR/last_good.h5 continues from it).
      solver.refresh();
      out_meta.time = solver.time();
      out_meta.step = solver.step();
      out_meta.counters = solver.counters();
      const fs::path good = opt.out_dir / "last_good.h5";
      write_snapshot(good, solver.particles(), out_meta);
      throw BlowUpError(std::string(e.what()) +
                        "; the last good state (t = " + std::to_string(solver.time()) +
                        " s, step " + std::to_string(solver.step()) + ") is in " + good.string());
    }
    ++res.steps;
    outputs_due();
    if (opt.on_progress && wall() - last_report >= opt.progress_interval_s) {
      last_report = wall();
      Progress p;
      p.t = solver.time();
      p.t_end = c.t_end;
      p.dt = solver.last_dt();
      p.step = solver.step();
      p.particles = solver.particles().size();
      p.wall_s = wall();
      p.particle_steps_per_s = p.wall_s > 0 ? double(res.steps) * p.particles / p.wall_s : 0;
      const double rate = (p.t - t0) / std::max(p.wall_s, 1e-9);
      p.eta_s = rate > 0 ? (c.t_end - p.t) / rate : 0;
      opt.on_progress(p);
    }
  }
  res.t = solver.time();
  res.wall_s = wall();
  res.particles = solver.particles().size();
  res.particle_steps_per_s = res.wall_s > 0 ? double(res.steps) * res.particles / res.wall_s : 0;
  res.store_bytes = solver.particles().bytes();
  res.droplets_reset = solver.droplets_reset();
  return res;
}

} // namespace

RunResult run_case(const Case &c, const RunOptions &opt) {
  return c.dimension == 2 ? run_dim<2>(c, opt) : run_dim<3>(c, opt);
}

} // namespace sph
