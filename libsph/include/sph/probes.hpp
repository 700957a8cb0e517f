// On-the-fly probes: wall pressure sensors, wave gauges (paper Eq. 7) and the surge front.
// They read a sorted store (call Solver::refresh first) and never change it.
#pragma once

#include <array>

#include "sph/cell_grid.hpp"
#include "sph/delta_sph.hpp"
#include "sph/kernel.hpp"
#include "sph/particles.hpp"

namespace sph {

/// Threshold of the fluid indicator sum_j W(x - x_j) V_j that marks the free surface. At a flat
/// surface of a lattice the indicator passes 0.5 half a spacing above the top particle layer,
/// which is where the fluid's volume ends. (The paper's Eq. 7 uses 0.4.)
inline constexpr Real gauge_threshold = Real(0.5);

/// Pressure at point x: Shepard interpolation from the fluid with the hydrostatic correction,
/// the same formula as for ghost particles (Adami et al. 2012). 0 where no fluid is near.
template <int D>
double probe_pressure(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                      const WendlandC2<D> &kernel, const Physics &phy,
                      const std::array<Real, D> &x);

/// Free-surface elevation at horizontal position (x[, y]) (Eq. 7): the highest point of a
/// vertical column of points spaced dx/8 where the fluid indicator reaches gauge_threshold,
/// refined by linear interpolation. With a symmetry plane in `grid` (half ship) the mirror images
/// of the particles near it count too. Returns NaN where the column holds no fluid.
template <int D>
double wave_gauge(const ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel,
                  const std::array<Real, D - 1> &horizontal, double z_min, double z_max, double dx);

/// wave_gauge next to a solid (a hull side): the same column with F / (1 - G) in place of F, G the
/// same sum over the ghost particles, which is 1/2 at the free surface against a vertical wall
/// and equals F where no ghost is near; points inside a solid (G >= 1/2) are skipped and break
/// the refinement. sph-post's wall-corrected gauge (post::SnapshotField::wall_gauge).
template <int D>
double wave_gauge_at_wall(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                          const WendlandC2<D> &kernel, const std::array<Real, D - 1> &horizontal,
                          double z_min, double z_max, double dx);

/// The column a wave gauge scans, [z_min, z_max] in the vertical: from 2h above the highest
/// fluid-like particle down to the lowest particle (sph-post's gauges scan the same column).
template <int D> std::array<double, 2> wave_gauge_column(const ParticleStore<D> &ps, double h);

/// Force of the fluid on the solid `body` [N] (per metre in 2D): minus the fluid's acceleration
/// terms of Eq. 3 between the body's ghost particles g and the fluid-like particles i,
///   pressure  F_p = sum_g sum_i V_g V_i (p_i + p_g) grad_i W_ig,
///   viscous   F_v = minus the Eq. 5 and laminar (Morris) terms of the fluid from the ghosts,
/// with the negative-pressure treatment of Eq. 6 as the momentum equation applies it
/// (Eq6Rule: every pair when Physics::wall_tension is false, else free-surface particles), and
/// the mirror images of the fluid across a symmetry plane (the force on the half body that
/// the half ship has; the whole hull's is twice its x and z components). The ghosts' pressure
/// and velocity must be current (Solver::refresh_pressure).
template <int D> struct BodyForce { std::array<double, D> pressure{}, viscous{}, total{}; };
template <int D>
BodyForce<D> body_force(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                        const WendlandC2<D> &kernel, const Physics &phy, std::uint8_t body);

/// Largest x of the fluid particles (dam-break surge front).
template <int D> double front_position(const ParticleStore<D> &ps);

} // namespace sph
