#include "post/work_precision.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "post/series.hpp"
#include "sph/snapshot.hpp"

namespace post {

namespace fs = std::filesystem;

namespace {

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

std::vector<std::string> split(const std::string &line) {
  std::vector<std::string> v;
  std::stringstream ss(line);
  std::string f;
  while (std::getline(ss, f, ','))
    v.push_back(f);
  return v;
}

const std::string product_hint = "run sph-post on that run first";

std::string fmt(double v) {
  char b[64];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

/// The sum of (run - ref)^2 at the reference's abscissae where the run has a value, and their
/// count.
/// Over the reference's points that `run` covers: the sum of the squared differences, the
/// reference's own sum of squares (the norm a relative error divides by) and their count.
struct SquaredDifference {
  double sq = 0, ref_sq = 0;
  int n = 0;
};
SquaredDifference squared_difference(const Curve &run, const Curve &ref) {
  SquaredDifference d;
  for (std::size_t k = 0; k < ref.x.size(); ++k) {
    const double z = run.at(ref.x[k]);
    if (!std::isfinite(z))
      continue;
    d.sq += (z - ref.y[k]) * (z - ref.y[k]);
    d.ref_sq += ref.y[k] * ref.y[k];
    ++d.n;
  }
  return d;
}

} // namespace

std::vector<std::string> read_csv_header(const fs::path &file, const std::string &hint) {
  std::ifstream in(file);
  if (!in)
    throw std::runtime_error(file.string() + ": cannot open (" + hint + ")");
  std::string line;
  while (std::getline(in, line))
    if (!line.empty() && line[0] != '#')
      return split(line);
  throw std::runtime_error(file.string() + ": no header line");
}

std::vector<std::vector<double>> read_csv_columns(const fs::path &file,
                                                  const std::vector<std::string> &names,
                                                  const std::string &hint) {
  const std::vector<std::string> header = read_csv_header(file, hint);
  std::vector<std::size_t> col;
  for (const auto &n : names) {
    const auto it = std::find(header.begin(), header.end(), n);
    if (it == header.end())
      throw std::runtime_error(file.string() + ": no column '" + n + "'");
    col.push_back(std::size_t(it - header.begin()));
  }
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) // past the comments and the header
    if (!line.empty() && line[0] != '#')
      break;
  std::vector<std::vector<double>> out(names.size());
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#')
      continue;
    const auto f = split(line);
    if (f.size() != header.size())
      continue;
    std::vector<double> v;
    bool ok = true;
    for (std::size_t c : col) {
      char *end = nullptr;
      const double x = std::strtod(f[c].c_str(), &end);
      ok = ok && end != f[c].c_str() && *end == '\0';
      v.push_back(x);
    }
    if (!ok)
      continue;
    for (std::size_t k = 0; k < v.size(); ++k)
      out[k].push_back(v[k]);
  }
  return out;
}

double Curve::at(double xq) const {
  if (x.empty() || !(xq >= x.front() && xq <= x.back()))
    return nan;
  const auto it = std::lower_bound(x.begin(), x.end(), xq);
  const std::size_t j = std::size_t(it - x.begin());
  if (j == 0 || x[j] == xq)
    return y[j];
  const double w = (xq - x[j - 1]) / (x[j] - x[j - 1]);
  return (1 - w) * y[j - 1] + w * y[j];
}

sph::RunLogRow read_run_cost(const fs::path &file, double until) {
  std::ifstream in(file);
  if (!in)
    throw std::runtime_error(file.string() +
                             ": cannot open (sph-run writes it beside the snapshots)");
  std::optional<sph::RunLogRow> last;
  std::string line;
  while (std::getline(in, line))
    if (const auto row = sph::parse_run_log_row(line);
        row && (until < 0 || row->time <= until + 1e-9))
      last = row;
  if (!last)
    throw std::runtime_error(file.string() + ": no whole row" +
                             (until < 0 ? std::string() : " up to t = " + fmt(until) + " s"));
  return *last;
}

Curve mean_hull_profile(const fs::path &csv, double t0, double t1, double *t_last) {
  const auto c = read_csv_columns(csv, {"time", "x_over_lpp", "z_over_lpp"}, product_hint);
  std::map<double, std::pair<double, int>> acc;
  double last = -std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < c[0].size(); ++i) {
    if (c[0][i] < t0 - 1e-9 || (t1 > 0 && c[0][i] > t1 + 1e-9) || !std::isfinite(c[2][i]))
      continue;
    last = std::max(last, c[0][i]);
    auto &a = acc[c[1][i]];
    a.first += c[2][i];
    ++a.second;
  }
  Curve m;
  for (auto &[x, a] : acc) {
    m.x.push_back(x);
    m.y.push_back(a.first / a.second);
  }
  if (m.x.empty())
    throw std::runtime_error(csv.string() + ": no profile point in the window t = [" + fmt(t0) +
                             ", " + (t1 > 0 ? fmt(t1) : std::string("end")) + "] s");
  if (t_last)
    *t_last = last;
  return m;
}

ProfileExtrema first_crest_trough(const Curve &c) {
  ProfileExtrema e;
  const std::size_t n = c.x.size();
  auto crossing = [&](std::size_t j) { // z = 0 between points j - 1 and j
    const double w = c.y[j - 1] / (c.y[j - 1] - c.y[j]);
    return c.x[j - 1] + w * (c.x[j] - c.x[j - 1]);
  };
  std::size_t i = 0;
  while (i < n && !(c.y[i] > 0))
    ++i;
  if (i == n)
    return e;
  e.crest_x = c.x[i];
  e.crest_z = c.y[i];
  for (;;) {
    for (++i; i < n && c.y[i] > 0; ++i)
      if (c.y[i] > e.crest_z) {
        e.crest_x = c.x[i];
        e.crest_z = c.y[i];
      }
    if (i == n)
      return e;
    // A dip below zero shallower than a tenth of the crest's height (the higher of the humps on
    // either side), with the profile up again after it, is a wiggle of the crest, as the trough
    // rule below passes over one on the way down: the crest goes on past it.
    std::size_t up = i;
    double lowest = 0;
    for (; up < n && !(c.y[up] > 0); ++up)
      lowest = std::min(lowest, c.y[up]);
    if (up == n)
      break;
    double next = 0;
    for (std::size_t k = up; k < n && c.y[k] > 0; ++k)
      next = std::max(next, c.y[k]);
    if (lowest <= -0.1 * std::max(e.crest_z, next))
      break;
    i = up - 1; // the loop above goes on from up
  }
  e.down_x = crossing(i);
  const std::size_t below = i; // the points below z = 0: [below, end)
  std::size_t end = i;
  while (end < n && !(c.y[end] > 0))
    ++end;
  if (end < n)
    e.up_x = crossing(end);
  // The first point that is the lowest within +-window of itself and that the profile rises
  // from by at least a tenth of the crest's height above it before it comes lower again (or
  // before it ends or comes up through zero): a wiggle of the surface on the way down is passed
  // over, a long one too (a shelf 1/8 dx deep on a plateau of the coarse deep tank's profile),
  // and so is a deeper trough further aft (the shoulder's, on the KCS) when the profile rises
  // well between the two. The lowest point of [below, end) always qualifies (the points around
  // it outside that range lie above zero, and nothing after it is lower).
  const double window = 0.05 * (c.x.back() - c.x.front());
  for (std::size_t j = below; j < end; ++j) {
    bool lowest = true;
    for (std::size_t k = j; k-- > 0 && c.x[j] - c.x[k] <= window && lowest;)
      lowest = c.y[k] >= c.y[j];
    for (std::size_t k = j + 1; k < n && c.x[k] - c.x[j] <= window && lowest; ++k)
      lowest = c.y[k] >= c.y[j];
    double rise = 0; // the highest point after j before the profile comes lower than it
    bool lower_again = false;
    for (std::size_t k = j + 1; k < end && lowest && !lower_again; ++k) {
      lower_again = c.y[k] < c.y[j];
      rise = std::max(rise, c.y[k] - c.y[j]);
    }
    if (lowest && (!lower_again || rise >= 0.1 * (e.crest_z - c.y[j]))) {
      e.trough_x = c.x[j];
      e.trough_z = c.y[j];
      break;
    }
  }
  return e;
}

Curve gauge_series(const fs::path &csv, const std::string &gauge, double t0, double t1) {
  const auto c = read_csv_columns(csv, {"time", gauge}, product_hint);
  Curve s;
  for (std::size_t i = 0; i < c[0].size(); ++i)
    if (c[0][i] >= t0 - 1e-9 && (t1 <= 0 || c[0][i] <= t1 + 1e-9) && std::isfinite(c[1][i])) {
      s.x.push_back(c[0][i]);
      s.y.push_back(c[1][i]);
    }
  if (s.x.empty())
    throw std::runtime_error(csv.string() + ": gauge " + gauge + " has no value in the window");
  return s;
}

fs::path compared_snapshot_dir(const fs::path &dir) {
  const fs::path own = snapshot_dir(dir);
  if (!list_snapshots(own).empty())
    return own;
  const fs::path summary = dir / "post" / "series_summary.csv";
  const std::string key = "# snapshots: ";
  std::ifstream in(summary);
  for (std::string line; std::getline(in, line) && !line.empty() && line[0] == '#';)
    if (line.rfind(key, 0) == 0) {
      const fs::path recorded = line.substr(key.size());
      if (!list_snapshots(recorded).empty())
        return recorded;
      throw std::runtime_error(dir.string() + ": no snapshot (snap_NNNNNN.h5) in it or in run/, " +
                               "nor in " + recorded.string() + ", the folder that " +
                               summary.string() + " names");
    }
  throw std::runtime_error(
      dir.string() + ": no snapshot (snap_NNNNNN.h5) in it or in run/" +
      (in.is_open() ? ", and " + summary.string() + " names no other folder" : std::string()));
}

std::vector<fs::path> split_folder_list(const std::string &list) {
  std::vector<std::string> pieces{""}; // every piece, empty ones too
  for (char ch : list)
    if (ch == ',')
      pieces.emplace_back();
    else
      pieces.back() += ch;
  std::vector<fs::path> out;
  for (std::size_t i = 0; i < pieces.size();) {
    if (pieces[i].empty()) {
      ++i;
      continue;
    }
    std::string joined, best;
    std::size_t taken = 0;
    for (std::size_t k = i; k < pieces.size(); ++k) {
      joined += (k > i ? "," : "") + pieces[k];
      std::error_code ec;
      if (fs::is_directory(joined, ec)) {
        best = joined;
        taken = k - i + 1;
      }
    }
    if (taken == 0)
      throw std::runtime_error("--compare: no folder '" + pieces[i] + "'" +
                               (joined != pieces[i] ? " (nor '" + joined + "')" : ""));
    out.emplace_back(best);
    i += taken;
  }
  return out;
}

std::vector<WorkPrecisionRow> kcs_work_precision(const std::vector<fs::path> &runs, double lpp,
                                                 double t0, double t1) {
  if (runs.empty())
    throw std::runtime_error("kcs_work_precision: no run");
  struct Run {
    fs::path dir, snapshots;
    std::string name;
    double dx = 0;
    sph::RunLogRow cost;
    Curve profile, wg1;
    double profile_end = 0; // the latest time in the profile's mean
    fs::path profile_csv() const { return dir / "post" / "hull_wave_profile.csv"; }
    fs::path gauges_csv() const { return dir / "post" / "gauges.csv"; }
  };
  std::vector<Run> rs;
  for (const fs::path &d : runs) {
    Run r;
    r.dir = d;
    r.snapshots = compared_snapshot_dir(d);
    const sph::SnapshotMeta m = sph::read_snapshot_meta(list_snapshots(r.snapshots).front());
    r.name = m.case_name;
    r.dx = m.dx;
    r.profile = mean_hull_profile(r.profile_csv(), t0, t1, &r.profile_end);
    r.wg1 = gauge_series(r.gauges_csv(), "WG1", t0, t1);
    rs.push_back(std::move(r));
  }
  // An open end: the earliest of the runs' last samples, WG1's and the profile's; the runs that
  // go on past it are read again up to it.
  double t_end = t1;
  if (t1 <= 0) {
    t_end = std::numeric_limits<double>::infinity();
    for (const Run &r : rs)
      t_end = std::min({t_end, r.profile_end, r.wg1.x.back()});
    for (Run &r : rs) {
      if (r.profile_end > t_end + 1e-9)
        r.profile = mean_hull_profile(r.profile_csv(), t0, t_end);
      if (r.wg1.x.back() > t_end + 1e-9)
        r.wg1 = gauge_series(r.gauges_csv(), "WG1", t0, t_end);
    }
  }
  for (Run &r : rs) {
    // sph-run writes run_log.csv beside the snapshots; snapshots moved into DIR/run leave it
    // in DIR.
    fs::path log = r.snapshots / "run_log.csv";
    if (!fs::exists(log) && fs::exists(r.dir / "run_log.csv"))
      log = r.dir / "run_log.csv";
    r.cost = read_run_cost(log, r.wg1.x.back()); // to the window's last sample
  }
  std::stable_sort(rs.begin(), rs.end(), [](const Run &a, const Run &b) { return a.dx < b.dx; });
  const Run &ref = rs.front();
  auto mean = [](const std::vector<double> &v) {
    double s = 0;
    for (double x : v)
      s += x;
    return s / double(v.size());
  };
  const double ref_wg1 = mean(ref.wg1.y);

  std::vector<WorkPrecisionRow> rows;
  for (const Run &r : rs) {
    const auto [sq, ref_norm, n] = squared_difference(r.profile, ref.profile);
    const auto [wsq, wref, wn] = squared_difference(r.wg1, ref.wg1);
    const double wg1 = mean(r.wg1.y);
    // The highest point of the mean profile and where it is (the bow crest).
    const auto top = std::max_element(r.profile.y.begin(), r.profile.y.end());
    const ProfileExtrema ex = first_crest_trough(r.profile);
    const std::string figures =
        "reference=" + ref.name + ";t0=" + fmt(t0) + ";t1=" + fmt(t_end) +
        (t1 > 0 ? std::string() : std::string(";t1_asked=end")) + ";cpu_s=" + fmt(r.cost.cpu_s) +
        ";threads=" + std::to_string(r.cost.threads) + ";t_run=" + fmt(r.cost.time) +
        ";wg1_mean_m=" + fmt(wg1) + ";profile_max_z_over_lpp=" + fmt(*top) +
        ";profile_max_at_x_over_lpp=" + fmt(r.profile.x[std::size_t(top - r.profile.y.begin())]) +
        ";first_crest_z_over_lpp=" + fmt(ex.crest_z) +
        ";first_crest_at_x_over_lpp=" + fmt(ex.crest_x) +
        ";first_down_crossing_x_over_lpp=" + fmt(ex.down_x) +
        ";first_trough_z_over_lpp=" + fmt(ex.trough_z) +
        ";first_trough_at_x_over_lpp=" + fmt(ex.trough_x) + ";profile_points=" + std::to_string(n) +
        ";wg1_points=" + std::to_string(wn);
    auto row = [&](const char *name, double e) {
      rows.push_back({ref.name, r.name, lpp / r.dx, r.dx, r.cost.particles, r.cost.step,
                      r.cost.wall_s, name, e, figures});
    };
    row("hull_profile_rms", n ? std::sqrt(sq / n) : nan);
    row("hull_profile_rel_l2", n && ref_norm > 0 ? std::sqrt(sq / ref_norm) : nan);
    row("wg1_mean_rel", std::abs(wg1 - ref_wg1) / std::abs(ref_wg1));
    row("wg1_rms_rel", wn ? std::sqrt(wsq / wn) / std::abs(ref_wg1) : nan);
  }
  return rows;
}

bool write_work_precision(const fs::path &csv, const std::vector<WorkPrecisionRow> &rows) {
  if (!csv.parent_path().empty())
    fs::create_directories(csv.parent_path());
  const fs::path tmp = csv.string() + ".tmp";
  {
    std::ofstream o(tmp, std::ios::trunc);
    o.precision(8);
    o << "scene,variant,resolution,dx,particles,steps,wall_s,error_name,error,figures\n";
    for (const auto &r : rows)
      o << r.scene << "," << r.variant << "," << r.resolution << "," << r.dx << "," << r.particles
        << "," << r.steps << "," << r.wall_s << "," << r.error_name << "," << r.error << ","
        << r.figures << "\n";
    o.close();
    if (!o)
      throw std::runtime_error("cannot write " + tmp.string());
  }
  fs::rename(tmp, csv);

  // Error against wall time, one line per error, each point labelled Lpp/dx; the reference's
  // own rows (error 0) cannot go on log axes and are left out.
  fs::path png = csv;
  png.replace_extension(".png");
  const fs::path gp = csv.string() + ".gp";
  std::map<std::string, std::vector<const WorkPrecisionRow *>> by_error;
  for (const auto &r : rows)
    if (r.error > 0 && std::isfinite(r.error) && r.wall_s > 0)
      by_error[r.error_name].push_back(&r);
  if (by_error.empty())
    return false;
  std::ofstream g(gp);
  g << "set terminal pngcairo size 900,600 noenhanced\nset output '" << png.string() << ".tmp'\n"
    << "set logscale xy\nset xlabel 'wall time [s]'\nset ylabel 'error against the finest run'\n"
    << "set grid\nset key outside right\nset title '" << rows.front().scene
    << ": error against run time (labels: Lpp/dx)'\nplot ";
  int k = 0;
  std::vector<fs::path> dats;
  for (auto &[name, rs] : by_error) {
    const fs::path dat = csv.string() + "." + std::to_string(k) + ".dat";
    dats.push_back(dat);
    std::ofstream d(dat);
    for (const auto *r : rs)
      d << r->wall_s << " " << r->error << " " << std::lround(r->resolution) << "\n";
    g << (k ? ", " : "") << "'" << dat.string() << "' using 1:2 with linespoints lw 2 title '"
      << name << "', '' using 1:2:3 with labels offset 1,1 notitle";
    ++k;
  }
  g << "\n";
  g.close();
  const bool ok = std::system(("gnuplot '" + gp.string() + "' >/dev/null 2>&1").c_str()) == 0 &&
                  fs::exists(png.string() + ".tmp");
  if (ok)
    fs::rename(png.string() + ".tmp", png);
  std::error_code ec;
  fs::remove(gp, ec);
  fs::remove(png.string() + ".tmp", ec);
  for (auto &d : dats)
    fs::remove(d, ec);
  return ok;
}

} // namespace post
