// The case file: one TOML file per scene, read by all three tools (each uses its part).
// Units are SI throughout. The schema is strict: an unknown key, a wrong type, a missing
// required value or an out-of-range value is a CaseError naming the file, the key and the line.
#pragma once

#include <array>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace sph {

class CaseError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

enum class Integrator { rk4, symplectic };
enum class Slip { no_slip, free_slip };

using Vec3d = std::array<double, 3>; // 2D cases use components 0 (x) and 1 (z, vertical)

/// [geometry.tank]: a rectangular tank whose walls are ghost-particle layers behind its faces.
struct TankSpec {
  Vec3d min{}, max{};   // inner faces of the walls [m]
  bool open_top = true; // no wall on the top face
  Slip slip = Slip::free_slip;
};

/// [[geometry.fluid]]: a block of fluid particles on the lattice.
struct FluidBlockSpec {
  Vec3d min{}, max{}; // [m]
  // Optional surface perturbation of the top face: z_top(x) = max_z + amplitude*cos(k*(x-min_x)),
  // k = 2 pi / wavelength (standing-wave scenes).
  double surface_amplitude = 0.0;  // [m]
  double surface_wavelength = 0.0; // [m], 0: flat
};

/// [[geometry.obstacle]]: a solid box filled with fixed ghost particles.
struct ObstacleSpec {
  std::string name;
  Vec3d min{}, max{}; // [m]
  Slip slip = Slip::no_slip;
};

/// [[output.pressure_probe]]: pressure at a point (a wall sensor), Shepard-interpolated from the
/// fluid with the hydrostatic correction, as for ghost particles.
struct PressureProbeSpec {
  std::string name;
  Vec3d position{}; // [m]
};

/// [[output.wave_gauge]]: free-surface elevation on a vertical line (paper Eq. 7).
struct WaveGaugeSpec {
  std::string name;
  Vec3d position{}; // [m] horizontal position (z ignored)
};

struct Case {
  std::filesystem::path file; // the case file, for messages and relative paths

  // [scene]
  std::string name;
  int dimension = 3; // 2 or 3

  // [fluid]
  double density = 1000.0;           // rho0 [kg/m^3]
  Vec3d gravity{0.0, 0.0, -9.81};    // [m/s^2]; in 2D the vertical is component 1
  double expected_velocity = 0.0;    // U_max of Eq. 2 [m/s]
  double expected_depth = 0.0;       // depth giving P_max = rho0 g H in Eq. 2 [m]
  double sound_speed_factor = 10.0;  // c0 = factor * max(U_max, sqrt(P_max/rho0)), Eq. 2
  std::optional<double> sound_speed; // explicit c0 [m/s], overrides Eq. 2
  double kinematic_viscosity = 0.0;  // laminar viscosity [m^2/s]; 0: off (inviscid + Eq. 5)

  // [geometry]
  double dx = 0.0; // lattice spacing [m]
  std::optional<TankSpec> tank;
  std::vector<FluidBlockSpec> fluid;
  std::vector<ObstacleSpec> obstacles;

  // [numerics]
  double h_over_dx = 2.0; // smoothing length h = h_over_dx * dx
  Integrator integrator = Integrator::rk4;
  double cfl = 0.0;                        // 0: the integrator's default (rk4 1.0, symplectic 0.2)
  double delta = 0.1;                      // density diffusion, Eq. 4
  double alpha = 0.02;                     // artificial viscosity, Eq. 5
  bool negative_pressure_treatment = true; // Eq. 6 (only acts where there are solids)
  double t_end = 0.0;                      // [s]
  int threads = 0;                         // 0: OpenMP default

  // [output]
  double snapshot_interval = 0.0; // [s]; 0: only the first and last state
  double monitor_interval = 0.0;  // [s] probes, gauges, front position; 0: every snapshot
  bool front_position = false;    // largest x of the fluid (dam-break surge front)
  std::vector<PressureProbeSpec> pressure_probes;
  std::vector<WaveGaugeSpec> wave_gauges;

  // The case as text, stored in snapshots so that a run can be traced to its input.
  std::string source_text;
};

/// Reads and validates a case file. Throws CaseError("<file>:<line>:<col>: <key>: <problem>").
Case read_case(const std::filesystem::path &file);

/// Parses case text (for tests); `name` is used in messages as the file name.
Case parse_case(const std::string &text, const std::filesystem::path &name);

/// c0 of Eq. 2 (or the explicit sound_speed).
double sound_speed(const Case &c);

} // namespace sph
