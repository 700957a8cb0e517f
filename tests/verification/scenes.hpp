// Verification scenes of issue 2: each runs a case from cases/ at a chosen resolution and
// variant, compares with its reference, and returns the error with the cost of getting it.
#pragma once

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include "sph/case.hpp"

namespace verify {

struct Variant {
  sph::Integrator integrator = sph::Integrator::rk4;
  double h_over_dx = 2.0;
  int threads = 0; // 0: all
  std::string name() const;
};

struct Result {
  std::string scene, variant;
  double dx = 0;
  int resolution = 0; // H/dx, a/dx, ...
  std::size_t particles = 0;
  long long steps = 0;
  double wall_s = 0;
  std::vector<std::pair<std::string, double>> errors;  // name -> value (first is the main one)
  std::vector<std::pair<std::string, double>> figures; // other measured numbers
};

/// Folder of the project sources and of the shared reference data.
std::filesystem::path source_dir();
std::filesystem::path data_dir();

/// 1. Still water, 2D or 3D, H/dx = n: relative L2 pressure error at t sqrt(g/H) = 20 and the
///    largest speed over the run in units of sqrt(gH).
Result still_water(int dim, int n, const Variant &v, const std::filesystem::path &work);
/// 2. Martin & Moyce dam break, a/dx = n: mean relative error of the surge front.
Result dam_break_martin_moyce(int n, const Variant &v, const std::filesystem::path &work);
/// 3. Buchner dam break, H/dx = n: P1 first-impact plateau error.
Result dam_break_buchner(int n, const Variant &v, const std::filesystem::path &work);
/// 4. Standing wave, d/dx = n: period error against linear theory and the damping rate.
Result standing_wave(int n, const Variant &v, const std::filesystem::path &work);

/// 5. Uniform stream through an empty tank with open boundaries (issue 5), depth/dx = n: the
///    mismatch of the time-averaged mass fluxes through inflow and outflow, the drift of the fluid
///    mass, the free surface's largest deviation from the still level (in dx) after the ramp, and
///    1 - the smallest kernel sum one support downstream of the inflow.
Result uniform_stream(int dim, int n, const Variant &v, const std::filesystem::path &work);

/// Appends result rows (one per error) to a work_precision.csv, writing the header if new.
void append_csv(const std::filesystem::path &csv, const Result &r);

/// Reads the data rows of a CSV (header and '#' lines skipped), each split at commas.
std::vector<std::vector<std::string>> read_rows(const std::filesystem::path &file);

/// Reads a CSV with a header line into named columns (lines starting with '#' skipped).
std::vector<std::pair<std::string, std::vector<std::string>>>
read_csv(const std::filesystem::path &file);

} // namespace verify
