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
  // Eq. 4's gradient at every stage (the default) or only at the step's start ("_gradstep").
  sph::DensityGradientUpdate gradient = sph::DensityGradientUpdate::every_stage;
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
/// 3. Buchner dam break, H/dx = n: the first-impact plateau up the wall against De Courcy et
/// al.'s delta-SPH (6 to 60 mm, relative; 0.16 m, absolute), then at P1 against the experiment.
Result dam_break_buchner(int n, const Variant &v, const std::filesystem::path &work);
/// 4. Standing wave, d/dx = n: period error against linear theory and the damping rate.
Result standing_wave(int n, const Variant &v, const std::filesystem::path &work);

/// 5. Uniform stream through an empty tank with open boundaries (issue 5), depth/dx = n: the
///    mismatch of the time-averaged mass fluxes through inflow and outflow, the drift of the fluid
///    mass, the free surface's largest deviation from the still level (in dx) after the ramp, and
///    1 - the smallest kernel sum one support downstream of the inflow.
/// `inflow`: what the inflow holds (open_boundary.inflow); the characteristic variant's name ends
/// in "_characteristic".
Result uniform_stream(int dim, int n, const Variant &v, const std::filesystem::path &work,
                      sph::OpenBoundarySpec::Inflow inflow = sph::OpenBoundarySpec::Inflow::fixed);

/// 6. Flow past a circular cylinder at Re = 100 in a uniform-flow tank without a free surface
///    (issue 5), D/dx = n: the mean drag coefficient and the Strouhal number against the
///    literature range (errors: the relative distance outside it, 0 inside). t_end > 0 overrides
///    the case's simulated time (CI's reduced form).
///    background_pressure >= 0 overrides the case's p_b (a variant named "..._pbN").
Result cylinder(int n, const Variant &v, const std::filesystem::path &work, double t_end = 0,
                double background_pressure = -1);

/// 7. Taylor-Green vortex in a closed box with free-slip walls (an exact Navier-Stokes solution
///    there), L/dx = n: the decay rate of the kinetic energy against 4 nu k^2 (the laminar
///    viscosity term).
Result taylor_green(int n, const Variant &v, const std::filesystem::path &work);

/// Force coefficients of the cylinder from a monitors.csv, over rows with time >= t_from: the
/// shedding frequency from the lift spectrum, and means over the whole periods that end at the
/// last row.
struct CylinderForces {
  double frequency = 0, strouhal = 0, cd_mean = 0, cd_viscous = 0, cl_rms = 0, periods = 0,
         window_s = 0;
};
CylinderForces cylinder_forces(const std::filesystem::path &monitors, double rho, double U,
                               double D, double t_from);

/// Appends result rows (one per error) to a work_precision.csv, writing the header if new.
void append_csv(const std::filesystem::path &csv, const Result &r);

/// Reads the data rows of a CSV (header and '#' lines skipped), each split at commas.
std::vector<std::vector<std::string>> read_rows(const std::filesystem::path &file);

/// Reads a CSV with a header line into named columns (lines starting with '#' skipped).
std::vector<std::pair<std::string, std::vector<std::string>>>
read_csv(const std::filesystem::path &file);

} // namespace verify
