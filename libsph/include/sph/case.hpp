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
enum class DensityGradientUpdate { every_stage, step_start };
enum class Slip { no_slip, free_slip };

using Vec3d = std::array<double, 3>; // 2D cases use components 0 (x) and 1 (z, vertical)

/// [geometry.tank]: a rectangular tank whose walls are ghost-particle layers behind its faces.
struct TankSpec {
  Vec3d min{}, max{};   // inner faces of the walls [m]
  bool open_top = true; // no wall on the top face
  Slip slip = Slip::free_slip;
  // 3D half-ship scenes: the y-min face is a symmetry plane (the centreplane), not a wall. No
  // ghost particles are made behind it; the solver mirrors the particles near it.
  bool symmetry_min_y = false;
};

/// [open_boundary]: the uniform-flow tank of the paper's Section 2.3, flow along +x. The inflow
/// buffer is the slab [tank.min.x, tank.min.x + inflow_length], the outflow buffer
/// [tank.max.x - outflow_length, tank.max.x]; the tank has no wall on its two x faces. Lattice
/// sites of the fluid blocks inside a buffer are buffer particles (Kind::inflow / Kind::outflow).
struct OpenBoundarySpec {
  double velocity = 0.0;       // U [m/s] along +x
  double ramp_time = 0.0;      // [s]: U(t) rises smoothly from 0 to U over this time; 0: impulsive
  double inflow_length = 0.0;  // [m], at least the kernel support 2h
  double outflow_length = 0.0; // [m], at least the kernel support 2h
  double water_level = 0.0;    // still-water level [m] (z; y in 2D): new inflow layers below it
  // The outflow's level [m] (default water_level): its pressure outlet sets the hydrostatic
  // pressure below it. Lower than water_level for a free outfall (a stream that leaves
  // supercritical, as behind a sluice gate), so that the upstream level is not backed up.
  std::optional<double> outflow_level;
  // What the inflow holds. fixed: the stream velocity U(t) and the still-water level (a long
  // wave that reaches it from downstream is reflected). characteristic: the incoming
  // shallow-water Riemann invariant u + 2 sqrt(g d) of the undisturbed stream, so that such a
  // wave leaves upstream; the buffer's velocity and hydrostatic level follow the level measured
  // just downstream of it (as ahead of a ship in a towing tank, where the water is free).
  enum class Inflow { fixed, characteristic } inflow = Inflow::fixed;
  // The tank's y-max face (3D). wall: a free-slip wall. pressure: an open far-field side, a
  // buffer 2h thick beyond it that holds the hydrostatic pressure below the still level, moves
  // with the fluid's velocity just inside the face and lets water leave and enter through it
  // (Kind::side), as the water beside a ship in open water is free to move sideways. A cut
  // tank then does not choke: the blockage's rise ahead of the bow can leave sideways.
  enum class Side { wall, pressure } side = Side::wall;
};

/// [[geometry.fluid]]: a block of fluid particles on the lattice.
struct FluidBlockSpec {
  Vec3d min{}, max{}; // [m]
  // Optional surface perturbation of the top face: z_top(x) = max_z + amplitude*cos(k*(x-min_x)),
  // k = 2 pi / wavelength (standing-wave scenes).
  double surface_amplitude = 0.0;  // [m]
  double surface_wavelength = 0.0; // [m], 0: flat
};

enum class ObstacleShape { box, cylinder };

/// [[geometry.obstacle]]: a solid filled with fixed ghost particles, given by its bounding box.
/// shape "box": the box itself. shape "cylinder": the circular cylinder inscribed in the box,
/// its axis along y (3D; the transverse direction), its circle in the x-z plane (x-y in 2D), so
/// the box's x and vertical extents are equal (the diameter).
struct ObstacleSpec {
  std::string name;
  Vec3d min{}, max{}; // [m]
  ObstacleShape shape = ObstacleShape::box;
  Slip slip = Slip::no_slip;
};

/// [geometry.hull]: a ship hull from a mesh file (STL, OBJ, PLY, ...), filled by kcs-prep (libgeom)
/// with fixed ghost particles. Ship axes of the file (after `scale`): x from the aft perpendicular
/// (x = 0) to the forward perpendicular (x = lpp), z up, z = 0 the design waterline. In the tank
/// the bow faces the inflow at min x: the hull is turned 180 degrees about z (a rotation, so the
/// mesh orientation is kept) after trim and sinkage.
struct HullSpec {
  std::filesystem::path file; // mesh file, relative paths against the case file's folder
  double scale = 1.0;         // mesh units -> m
  double lpp = 0.0;           // length between perpendiculars [m] (after scale)
  double trim_deg = 0.0;      // trim [deg] about the pivot, positive bow down
  std::optional<Vec3d> pivot; // ship axes [m] (y unused); default (lpp/2, 0, 0)
  double sinkage = 0.0;       // [m], positive down
  Vec3d
      fp_position{}; // tank position of the FP on the design waterline before trim and sinkage [m]
  std::optional<double> extrude_to; // tank z [m] of the top of the vertical side extrusion
  bool cap_deck = false;            // close an open deck (the highest open border)
  int max_hole_edges = 16;          // holes of at most this many border edges are filled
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

/// [[post.gauge]]: a wave gauge of sph-post (Eq. 7), at a horizontal position in the [post] frame.
struct PostGaugeSpec {
  std::string name;
  Vec3d position{};    // [m] (x[, y]) in the [post] frame: x from the FP, y from the centreplane
  std::string group;   // gauges of one group share a plot; "" -> "gauges"
  bool table2 = false; // from the built-in Table 2 list (post.kcs_table2): where it falls outside
                       // the domain it is left out with a warning; a listed one is an error
};

/// [post]: what sph-post makes, and the frame of its products. The product frame is
///   x_p = x_direction (x - x_fp),  y_p = y - y_centreplane,  z_p = z - water_level
/// (tank coordinates x, y, z; in 2D only x_p and z_p). KCS scenes: the bow faces the inflow at
/// tank min x, so x_fp is the tank x of the FP and x_direction "+x" (x from the FP to the stern).
struct PostSpec {
  // Products (sph-post --products overrides these switches)
  bool particles = false;    // raw particles of each snapshot, .vtp with all fields
  bool free_surface = false; // iso-surface (2D: contour) of the fluid indicator, .vtp + .pvd
  bool gauges = false;       // wave gauges, CSV + PNG per group (Figs 9, 10)
  bool mean_map = false;     // mean wave-height map, .vti + PNG (Fig. 11), 3D only
  bool slices = false;       // velocity slices at slice_x, .vti + .pvd + PNG (Figs 5, 12), 3D only
  bool hull_profile = false; // wave profile along the hull, CSV + PNG (Fig. 6), 3D only
  bool breaking = false;     // overturning water per snapshot, CSV + PNG, 3D map .vti (Fig. 14)
  bool forces = false; // each solid's force over time from sph-run's monitors.csv, PNG + means
  // Frame
  double x_fp = 0.0;          // tank x of the forward perpendicular [m]
  int x_direction = 1;        // +1 ("+x") or -1 ("-x"): tank direction of x_p (FP towards stern)
  double y_centreplane = 0.0; // tank y of the centreplane [m]
  double water_level = 0.0;   // tank z of the still-water level [m] (y in 2D)
  double lpp = 0.0;           // length between perpendiculars [m]; 0: plots in metres
  // Interpolation grid of the free surface and the mean map [m]; 0: dx/2 (at most dx/2)
  double grid_spacing = 0.0;
  // Gauges: the 15 of Table 2 (KCS, x from the FP, y from the centreplane) and/or a list
  bool kcs_table2 = false;
  std::vector<PostGaugeSpec> gauges_list;
  // Mean map: time window [s] (end 0: the last snapshot) and optional x_p-y_p extent [m]
  double mean_map_start = 0.0, mean_map_end = 0.0;
  std::optional<Vec3d> mean_map_min, mean_map_max;
  // Velocity slices: planes at these x_p [m]
  std::vector<double> slice_x;
  // Hull profile: x_p range [m] (default [0, lpp]) and the solid index of the hull's ghost
  // particles in the snapshots (-1: any solid)
  std::optional<double> hull_x_min, hull_x_max;
  int hull_body = -1;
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
  // Background pressure p_b [Pa] added to the equation of state, p = c0^2 (rho - rho0) + p_b, for
  // scenes without a free surface (a closed tank): it keeps the pressure positive in a wake so
  // that the particles do not clump (tensile instability). 0 with a free surface (p = 0 there).
  double background_pressure = 0.0;

  // [geometry]
  double dx = 0.0; // lattice spacing [m]
  std::optional<TankSpec> tank;
  std::vector<FluidBlockSpec> fluid;
  std::vector<ObstacleSpec> obstacles;
  std::optional<HullSpec> hull; // body 2 + obstacles.size()

  // [open_boundary]
  std::optional<OpenBoundarySpec> open_boundary;

  // [numerics]
  double h_over_dx = 2.0; // smoothing length h = h_over_dx * dx
  Integrator integrator = Integrator::rk4;
  double cfl = 0.0;                        // 0: the integrator's default (rk4 1.0, symplectic 0.2)
  double delta = 0.1;                      // density diffusion, Eq. 4
  double alpha = 0.02;                     // artificial viscosity, Eq. 5
  bool negative_pressure_treatment = true; // Eq. 6 (only acts where there are solids)
  // false: Eq. 6's rule for every fluid particle, not only at the free surface: the pressure sum
  // of a fluid and a ghost particle is never negative, so a wall never pulls the fluid and the
  // flow may leave it (behind a transom stern). true: walls carry tension below the surface.
  bool wall_tension = true;
  // When Eq. 4's renormalised gradient <grad rho>^L is computed: at every stage of the
  // integrator (the default), or only at the step's start, its value kept for the later stages
  // (3 of RK4's 4 gradient passes left out; README, "The solver").
  DensityGradientUpdate density_gradient = DensityGradientUpdate::every_stage;
  // Blow-up detection after every step: a fluid-like particle faster than blowup_speed c0, or
  // with |rho/rho0 - 1| above blowup_density, stops the run (and any non-finite value).
  double blowup_speed = 1.0;
  double blowup_density = 0.5;
  double t_end = 0.0; // [s]
  int threads = 0;    // 0: OpenMP default

  // [output]
  double snapshot_interval = 0.0; // [s]; 0: only the first and last state
  double monitor_interval = 0.0;  // [s] probes, gauges, front position; 0: every snapshot
  bool front_position = false;    // largest x of the fluid (dam-break surge front)
  std::vector<PressureProbeSpec> pressure_probes;
  std::vector<WaveGaugeSpec> wave_gauges;

  // [post]
  PostSpec post;

  // The case as text, stored in snapshots so that a run can be traced to its input.
  std::string source_text;
};

/// Reads and validates a case file. Throws CaseError("<file>:<line>:<col>: <key>: <problem>").
Case read_case(const std::filesystem::path &file);

/// Parses case text (for tests); `name` is used in messages as the file name.
Case parse_case(const std::string &text, const std::filesystem::path &name);

/// Where a case with open boundaries has more than one still-water level, one line each (empty
/// when they agree): the highest fluid block's top against open_boundary.water_level (a scene may
/// start raised on purpose), and an explicit post.water_level against it (left out, it takes
/// open_boundary.water_level). kcs-prep reports them.
std::vector<std::string> still_level_notes(const Case &c);

/// The 15 wave gauges of the paper's Table 2 (KCS; x from the FP towards the stern, y from the
/// centreplane [m], in the [post] frame), grouped by x station ("x0.000", ...).
std::vector<PostGaugeSpec> kcs_table2_gauges();
/// The gauges of [post]: Table 2 (if kcs_table2) followed by the [[post.gauge]] list. sph-run logs
/// them at monitor_interval (monitors.csv, gauge_NAME: z_p [m]) and sph-post plots them.
std::vector<PostGaugeSpec> post_gauges(const PostSpec &p);

/// c0 of Eq. 2 (or the explicit sound_speed).
double sound_speed(const Case &c);

/// True where the case opens the tank's y-max face (open_boundary.side = "pressure", 3D).
template <int D> bool side_open(const Case &c) {
  return D == 3 && c.tank && c.open_boundary &&
         c.open_boundary->side == OpenBoundarySpec::Side::pressure;
}

/// Whether the tank has a wall at the min face (max_face false) or the max face of axis d of a
/// D-dimensional scene: not along x where the open boundaries run, not at a symmetry plane, not
/// at an open top, not at an open side (side_open). False without a tank.
template <int D> bool tank_wall(const Case &c, int d, bool max_face) {
  if (!c.tank)
    return false;
  if (d == 0 && c.open_boundary.has_value())
    return false;
  if (max_face)
    return !(d == D - 1 && c.tank->open_top) && !(d == 1 && side_open<D>(c));
  return !(D == 3 && d == 1 && c.tank->symmetry_min_y);
}

} // namespace sph
