// The right-hand side of the weakly-compressible delta-SPH model (paper Section 2), as a short
// list of passes over the particles, each a gather over the neighbour rows of the cell grid:
//
//   equation_of_state        p_i = c0^2 (rho_i - rho0) (+ a background pressure p_b)     Eq. 1/3
//   ghost_pressure           fixed ghost particles: Shepard pressure with the hydrostatic
//                            correction, density from the EOS (Adami et al. 2012)       Sec. 2.2
//   density_gradient         renormalised gradient <grad rho>^L and the renormalisation matrix's
//                            smallest eigenvalue lambda
//   free_surface             Marrone et al. (2010) detection, needed by Eq. 6
//   continuity_momentum      continuity + density diffusion (Eq. 4), pressure with the
//                            negative-pressure treatment (Eq. 6), artificial viscosity (Eq. 5),
//                            and the laminar viscosity of Morris et al. (1997) where the scene
//                            sets one (flow past a body at a Reynolds number)
//
// Every pass writes only particle i's fields, so the result does not depend on the number of
// threads or on their schedule.
#pragma once

#include <array>

#include "sph/cell_grid.hpp"
#include "sph/kernel.hpp"
#include "sph/particles.hpp"

namespace sph {

/// Physical and numerical constants of a scene, fixed at set-up.
struct Physics {
  double rho0 = 1000;                       // reference density [kg/m^3]
  double c0 = 0;                            // artificial sound speed [m/s], Eq. 2
  double h = 0;                             // smoothing length [m]
  double dx = 0;                            // lattice spacing [m]
  double delta = 0.1;                       // density diffusion coefficient, Eq. 4
  double alpha = 0.02;                      // artificial viscosity coefficient, Eq. 5
  double nu = 0;                            // laminar kinematic viscosity [m^2/s] (0: off)
  double p_background = 0;                  // background pressure p_b of the EOS [Pa]
  std::array<double, 3> g{};                // gravity, first D components used
  bool negative_pressure_treatment = false; // Eq. 6 (with wall_tension: needs free_surface)
  bool wall_tension = true;                 // false: Eq. 6's clipping for every fluid-ghost pair
  bool no_slip = false; // some solid is no-slip: ghost velocities are extrapolated
};

/// Which fluid particles Eq. 6 clips against ghost particles (their pressure sum, when < 0):
/// none when Eq. 6 is off; every one when walls carry no tension; else the free-surface
/// particles (the store's surface flags, present only then). Decided once per pass; the momentum
/// equation and the logged solid force (body_force) both use it.
struct Eq6Rule {
  bool every = false, by_flag = false;
  const std::uint8_t *flags = nullptr;
  template <int D>
  Eq6Rule(const Physics &phy, const ParticleStore<D> &ps)
      : every(phy.negative_pressure_treatment && !phy.wall_tension),
        by_flag(phy.negative_pressure_treatment && phy.wall_tension && !ps.surface.empty()),
        flags(ps.surface.data()) {}
  bool clips(std::size_t i) const { return every || (by_flag && flags[i]); }
};

/// Largest speed and acceleration magnitude of the fluid, for the time-step limits.
struct RateBounds {
  double max_speed = 0, max_acc = 0;
};

template <int D> void equation_of_state(ParticleStore<D> &ps, const Physics &phy);

template <int D>
void ghost_pressure(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel,
                    const Physics &phy);

template <int D>
void density_gradient(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel);

/// Free-surface normal of particle i, -sum_j grad_i W_ij V_j (points out of the fluid).
template <int D>
std::array<Real, D> surface_normal(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                                   const WendlandC2<D> &kernel, std::size_t i);

template <int D>
void free_surface(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel);

template <int D>
RateBounds continuity_momentum(ParticleStore<D> &ps, const CellGrid<D> &grid,
                               const WendlandC2<D> &kernel, const Physics &phy);

/// The pair loops' work in continuity_momentum: the candidates the SIMD loop evaluates for the
/// fluid particles (whole blocks in reach, padding included), and the number of candidate
/// blocks it tests for reach. For benchmarks; the pass itself counts nothing.
struct PairWork {
  std::uint64_t lanes = 0, blocks_tested = 0;
};
template <int D>
PairWork force_pass_work(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                         const WendlandC2<D> &kernel);

/// Sets fluid_weight and visc_weight from kind and the solids' slip condition (after sorting).
template <int D> void pair_weights(ParticleStore<D> &ps, const std::vector<bool> &body_no_slip);

/// Smallest eigenvalue of a symmetric DxD matrix given as (xx, xy, yy) or (xx,xy,xz,yy,yz,zz).
double smallest_eigenvalue_sym2(double a, double b, double c);
double smallest_eigenvalue_sym3(const std::array<double, 6> &m);

/// Free-surface thresholds of Marrone et al. (2010) on lambda.
inline constexpr Real lambda_surface = Real(0.2);
inline constexpr Real lambda_interior = Real(0.75);
/// Below this lambda the density gradient is left unrenormalised (B is near singular there).
inline constexpr double lambda_renormalise = 0.05;

/// smallest_eigenvalue_sym3 without acos and cos (the density-gradient pass's): the closed form's
/// cos(acos(r)/3 + 2 pi/3) from a 16-term Chebyshev series in sqrt((1 - r)/2), within 1e-14 of
/// it. Within 1e-6 of a threshold lambda is compared with (lambda_renormalise, lambda_surface,
/// lambda_interior) it returns smallest_eigenvalue_sym3 itself: every decision is the closed
/// form's.
double smallest_eigenvalue_sym3_fast(const std::array<double, 6> &m);

} // namespace sph
