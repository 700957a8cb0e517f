// Error against run time for the KCS scenes (issue 6): runs of one scene at several resolutions,
// each post-processed by sph-post, compared with the finest of them. The errors are those of the
// paper's Section 4 products that converge: the hull wave profile (Fig. 6) and gauge WG1
// (Figs 9, 10), both over a time window after the bow wave has set up; the cost is the run's
// wall and CPU time from sph-run's run_log.csv. The rows have the columns of the verification
// scenes' work_precision.csv.
#pragma once

#include <cstdint>
#include <filesystem>
#include <limits>
#include <string>
#include <vector>

#include "sph/run.hpp"

namespace post {

/// The header of a CSV with '#' comment lines (its first other line), split at the commas.
/// Throws std::runtime_error naming the file when it cannot be opened (hint: what writes it).
std::vector<std::string> read_csv_header(const std::filesystem::path &file,
                                         const std::string &hint);
/// The columns asked for, by name, of such a CSV, over its rows that parse whole as numbers
/// ("nan" allowed; a row cut short is left out). Throws naming the file and a missing column.
std::vector<std::vector<double>> read_csv_columns(const std::filesystem::path &file,
                                                  const std::vector<std::string> &names,
                                                  const std::string &hint);

/// The last whole row of RUN/run_log.csv at or before t = until (until < 0: the last row): what
/// the series cost to reach that snapshot. A run gone on past the products' window (sph-run
/// --resume latest --t-end) is charged only what it took to get to the window's end.
/// Throws std::runtime_error naming the file when it is missing or has no such row.
sph::RunLogRow read_run_cost(const std::filesystem::path &run_log_csv, double until = -1);

/// A profile or series as (abscissa, value) pairs, ascending in the abscissa.
struct Curve {
  std::vector<double> x, y;
  /// Linear interpolation; NaN outside [x.front(), x.back()].
  double at(double xq) const;
};

/// The hull wave profile z/Lpp against x/Lpp, averaged over the rows of hull_wave_profile.csv
/// with t0 <= time <= t1 (t1 <= 0: to the last row; NaN values, where the hull side is dry, left
/// out). t_last, if given, gets the latest time averaged.
Curve mean_hull_profile(const std::filesystem::path &csv, double t0, double t1,
                        double *t_last = nullptr);

/// The first crest and the first trough of a hull wave profile (Fig. 6), on its points in
/// ascending x: the first crest is the highest point from the first point above z = 0 up to the
/// profile's next down-crossing of z = 0 (a stem that starts below the still level is passed
/// over, and so is a dip below zero shallower than a tenth of the crest's height that the profile
/// comes up from again); the first trough is the first point after that crossing, and before the
/// next up-crossing, that is the lowest within 5 % of the profile's length on either side of it and
/// that the profile rises from by at least a tenth of the crest's height above it before it
/// comes lower again (so that neither a wiggle on the way down, short or long, nor a deeper
/// trough further aft is taken for it).
/// Crossings are interpolated linearly between points. NaN for what a profile lacks: no point
/// above zero (all NaN), no down-crossing after the crest (no trough), no up-crossing after the
/// trough (up_x).
struct ProfileExtrema {
  double crest_x = std::numeric_limits<double>::quiet_NaN();
  double crest_z = std::numeric_limits<double>::quiet_NaN();
  double down_x = std::numeric_limits<double>::quiet_NaN(); // the crest's down-crossing of z = 0
  double trough_x = std::numeric_limits<double>::quiet_NaN();
  double trough_z = std::numeric_limits<double>::quiet_NaN();
  double up_x = std::numeric_limits<double>::quiet_NaN(); // the trough's up-crossing of z = 0
};
ProfileExtrema first_crest_trough(const Curve &profile);

/// One gauge's column of gauges.csv (time, z_p [m]) for t0 <= time <= t1; NaN rows left out.
Curve gauge_series(const std::filesystem::path &csv, const std::string &gauge, double t0,
                   double t1);

struct WorkPrecisionRow {
  std::string scene, variant;
  double resolution = 0; // Lpp / dx
  double dx = 0;
  std::size_t particles = 0;
  std::int64_t steps = 0;
  double wall_s = 0;
  std::string error_name;
  double error = 0;
  std::string figures; // name=value;...
};

/// The snapshot folder of a compared run's output folder DIR: DIR/run or DIR where either holds
/// snapshots, else the folder that sph-post read them from when it made DIR/post (the
/// "# snapshots: PATH" line of DIR/post/series_summary.csv: products made with --run RUN).
/// Throws std::runtime_error naming DIR (and the recorded folder) when none holds a snapshot.
std::filesystem::path compared_snapshot_dir(const std::filesystem::path &dir);

/// --compare's comma list as folders. A folder whose name holds commas is kept whole: from each
/// piece on, the longest run of pieces that, joined by commas again, names an existing folder is
/// taken. Empty pieces between folders are skipped. Throws std::runtime_error naming the piece
/// from which no existing folder can be formed (and the rest of the list joined from it).
std::vector<std::filesystem::path> split_folder_list(const std::string &list);

/// Compares the runs (output folders of sph-run + sph-post: DIR/post/hull_wave_profile.csv and
/// gauges.csv; snapshots and run_log.csv where compared_snapshot_dir finds them, run_log.csv
/// else in DIR) with the one of smallest dx, over t0 <= t <= t1. t1 <= 0: to the common end,
/// the earliest of the runs' last samples of WG1 and the profile, so that every run is compared
/// over the same window (a run gone on further is cut there and charged to it). Errors, per run:
///   hull_profile_rms: RMS over the reference's profile points of the difference in z/Lpp
///     (the points the run's profile covers);
///   hull_profile_rel_l2: the same difference's L2 norm over the reference's on those points;
///   wg1_mean_rel: |mean WG1 - the reference's| / |the reference's mean| over the window;
///   wg1_rms_rel: RMS of the WG1 series' difference at the reference's times, over |its mean|.
/// Throws std::runtime_error naming the file for a missing or unreadable product.
std::vector<WorkPrecisionRow> kcs_work_precision(const std::vector<std::filesystem::path> &runs,
                                                 double lpp, double t0, double t1);

/// Writes the rows (the verification scenes' header) and, where gnuplot is installed, a PNG of
/// each error against the wall time beside it (same name, .png); returns false if no PNG was
/// made. Writes through a temporary name, so an existing file is replaced only when whole.
bool write_work_precision(const std::filesystem::path &csv,
                          const std::vector<WorkPrecisionRow> &rows);

} // namespace post
