// The solver: set-up from the case (what a scene needs is decided here, once), the right-hand
// side as an ordered list of passes, and the time integrators (RK4 and a 2-stage symplectic).
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sph/case.hpp"
#include "sph/cell_grid.hpp"
#include "sph/delta_sph.hpp"
#include "sph/kernel.hpp"
#include "sph/open_boundary.hpp"
#include "sph/particles.hpp"
#include "sph/solid_distance.hpp"

namespace sph {

/// A run that became unphysical (non-finite value, particle faster than c0).
class BlowUpError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// What the scene switches on, decided from the case and the particles at set-up.
struct SceneFeatures {
  bool ghosts = false;       // solids present: ghost_pressure pass
  bool no_slip = false;      // a no-slip solid: ghost velocity extrapolation
  bool free_surface = false; // detection for Eq. 6 (ghosts, the treatment on, wall tension)
  bool density_diffusion = false;
  bool gradient_every_stage = true; // Eq. 4's <grad rho>^L at every stage, not only the first
  bool laminar_viscosity = false;
  bool open_boundary = false;  // inflow/outflow buffers (Section 2.3)
  bool symmetry_plane = false; // half ship: mirror images across y = tank.min.y
  bool splash_removal = false; // closed, open-topped tank: fluid thrown out of it is removed
  bool wall_guard = false;     // tank walls or obstacles: a fluid particle that stepped into one
                               // is put back (see wall_guard_needed)
  bool hull_guard = false;     // the hull's distance field was given (Solver::guard_solid)
};

/// A scene with tank walls or box/cylinder obstacles runs the wall guard: after each step, a
/// fluid particle found beyond a tank wall's face or inside an obstacle (the ghost pressure did
/// not stop it: a thin, fast jet) is put back at its mirror image across the face it crossed,
/// with its velocity into the solid removed, and counted. A hull (a mesh) is guarded when its
/// distance field is given (Solver::guard_solid; sph-run reads DIR/hull_distance.h5).
inline bool wall_guard_needed(const Case &c) {
  return c.tank || !c.obstacles.empty();
}

/// Fewer fluid-like particles than this within a particle's kernel support make it a droplet
/// (Solver::check_step): 1/32 of the lattice sites (spacing dx) within a full support 2h of a
/// site, the site left out, and at least 1. 3D: 7 at h = 2 dx, 2 at h = 1.5 dx; 2D: 1 (a lone
/// particle).
inline int droplet_neighbours(int dimension, double h_over_dx) {
  const int m = static_cast<int>(2 * h_over_dx);
  const double r2 = 4 * h_over_dx * h_over_dx;
  int sites = 0;
  for (int a = -m; a <= m; ++a)
    for (int b = -m; b <= m; ++b)
      for (int e = (dimension == 3 ? -m : 0); e <= (dimension == 3 ? m : 0); ++e)
        sites += double(a * a + b * b + e * e) < r2 && (a != 0 || b != 0 || e != 0);
  return std::max(1, sites / 32);
}

template <int D> class Solver {
public:
  /// Takes the particles (from kcs-prep or a snapshot) at time t after `step` steps; `counters`
  /// are the running totals saved with the snapshot (see counters()).
  Solver(const Case &c, ParticleStore<D> particles, double t = 0.0, std::int64_t step = 0,
         const std::map<std::string, double> &counters = {});

  /// Running totals that a snapshot must carry for a bit-for-bit restart.
  std::map<std::string, double> counters() const;
  /// Fluid particles thrown out of a closed, open-topped tank and removed (count, mass [kg]).
  std::uint64_t lost() const { return ob_ ? ob_->totals().lost : lost_; }
  double mass_lost() const { return ob_ ? ob_->totals().mass_lost : mass_lost_; }
  /// Fluid particles put back out of a wall or an obstacle by the wall guard (running total).
  std::uint64_t reflected() const { return reflected_; }
  /// Droplets (droplet(): under droplet_neighbours() fluid-like neighbours) whose density left
  /// numerics.blowup_density's band and was set back to rho0 (running total; see check_step).
  std::uint64_t droplets_reset() const { return droplets_; }
  /// The case's sph::droplet_neighbours, set at set-up.
  int droplet_neighbours() const { return droplet_neighbours_; }
  /// Guards a solid given by its signed distance field (the hull; 3D): after each step a fluid
  /// particle found inside it (distance < 0) is mirrored back across the surface along the
  /// field's gradient, with its velocity into the solid removed, and counted in reflected().
  void guard_solid(SolidDistance field);
  /// The open boundaries, or nullptr in a scene without them.
  const OpenBoundary<D> *open_boundary() const { return ob_ ? &*ob_ : nullptr; }

  /// Advances one step of at most dt_max; returns the step taken. Throws BlowUpError when the
  /// step's result fails the blow-up checks; the solver then holds the state before the step.
  double advance(double dt_max);

  double time() const { return t_; }
  std::int64_t step() const { return step_; }
  double last_dt() const { return dt_; }
  const RateBounds &bounds() const { return bounds_; }
  const Physics &physics() const { return phy_; }
  const SceneFeatures &features() const { return feat_; }
  const WendlandC2<D> &kernel() const { return kernel_; }
  const CellGrid<D> &grid() const { return grid_; }
  ParticleStore<D> &particles() { return ps_; }
  const ParticleStore<D> &particles() const { return ps_; }
  std::size_t fluid_count() const;
  /// Neighbour pairs within the support seen by the last continuity_momentum pass (counted on
  /// demand, for the benchmark).
  std::uint64_t count_pairs() const;
  /// Evaluations of the right-hand side per step for the chosen integrator.
  int evaluations_per_step() const { return integrator_ == Integrator::rk4 ? 4 : 2; }

  /// Time-step limits from the current rates: acoustic CFL, force and viscous.
  double stable_dt() const;

  /// Brings the cell grid and the work fields up to date with the current positions (done at the
  /// start of every step; call before probing the state from outside).
  void refresh();
  /// After refresh(): the pressure of the current densities (EOS), the ghosts' Shepard pressure
  /// and no-slip velocity for the current positions and, where Eq. 6 reads them, the free-surface
  /// flags, as the next step's first stage will have them (for body forces and probes; the time
  /// stepping does not depend on it).
  void refresh_pressure();

private:
  void evaluate(bool first_stage, double t); // t: the stage's time
  void check_finite() const;
  void step_rk4(double dt);
  void step_symplectic(double dt);
  void remove_splashes();
  void guard_walls();
  void guard_hull();
  bool droplet(std::size_t i) const;
  void check_step(double t_start); // t_start: the time before the step
  std::string blowup_at(std::size_t i) const;

  Case case_;
  Physics phy_;
  SceneFeatures feat_;
  Integrator integrator_;
  double cfl_;
  WendlandC2<D> kernel_;
  CellGrid<D> grid_;
  ParticleStore<D> ps_;
  std::vector<bool> body_no_slip_;
  RateBounds bounds_;
  std::optional<OpenBoundary<D>> ob_;
  std::optional<TankExit<D>> splash_exit_; // closed, open-topped tank (splash_removal)
  std::uint64_t lost_ = 0;
  double mass_lost_ = 0;
  std::uint64_t reflected_ = 0;
  std::uint64_t droplets_ = 0;
  int droplet_neighbours_ = 1;
  std::optional<SolidDistance> solid_; // guard_solid
  std::vector<std::uint8_t> keep_;
  double t_ = 0, dt_ = 0;
  std::int64_t step_ = 0;
};

} // namespace sph
