// The run driver behind sph-run: reads the initial particles (or a snapshot to resume from),
// advances the solver to t_end, and writes snapshots, the XDMF series and the monitor log.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>

#include "sph/case.hpp"

namespace sph {

struct Progress {
  double t = 0, t_end = 0, dt = 0;
  std::int64_t step = 0;
  std::size_t particles = 0;
  double wall_s = 0;
  double particle_steps_per_s = 0;
  double eta_s = 0;
};

struct RunOptions {
  std::filesystem::path out_dir; // where snapshots and logs go
  std::filesystem::path input;   // particles.h5 from kcs-prep, or a snapshot (resume)
  bool resume = false;           // continue the series from `input`
  // A fresh run into a folder whose earlier series went past its first snapshot is refused
  // (sph-run without --overwrite) instead of removing that series.
  bool keep_earlier_series = false;
  std::function<void(const Progress &)> on_progress; // called about every progress_interval_s
  double progress_interval_s = 1.0;
  std::function<void(const std::string &)> on_notice; // told what the run removed, if anything
  std::int64_t max_steps = -1; // stop after this many steps (benchmarks); -1: run to t_end
};

struct RunResult {
  std::int64_t steps = 0; // steps taken in this run
  double t = 0;           // simulated time reached
  double wall_s = 0;
  std::size_t particles = 0;
  double particle_steps_per_s = 0;
  std::size_t store_bytes = 0;      // memory held by the particle store and grid at the end
  std::uint64_t droplets_reset = 0; // droplets set back to rho0 (Solver::droplets_reset)
};

/// Runs the case (dispatching on its dimension).
RunResult run_case(const Case &c, const RunOptions &opt);

/// One row of DIR/run_log.csv, the series' cost log (one row per snapshot): the wall and CPU time
/// the series had taken to reach that snapshot, summed over the invocations that made it.
struct RunLogRow {
  std::int64_t snapshot = 0;
  double time = 0;
  std::int64_t step = 0;
  std::size_t particles = 0;
  int threads = 0;
  double wall_s = 0, cpu_s = 0;
};
inline constexpr const char *run_log_header = "snapshot,time,step,particles,threads,wall_s,cpu_s";
/// A row of run_log.csv; nullopt for the header or a line that is not a whole row.
std::optional<RunLogRow> parse_run_log_row(const std::string &line);

/// Name of the k-th snapshot file.
std::string snapshot_name(std::int64_t k);
/// k of a snapshot file name (snap_NNNNNN.h5); nullopt for any other name.
std::optional<std::int64_t> snapshot_index(const std::string &filename);

} // namespace sph
