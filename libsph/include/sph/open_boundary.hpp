// Open boundaries of the uniform-flow tank (paper Section 2.3), flow along +x.
//
//   inflow zone  [x_in0, x_in1]:  particles move at the prescribed stream velocity U(t) (ramped
//                 from rest), carry the hydrostatic pressure and the EOS density, and have frozen
//                 rates; one that crosses x_in1 becomes fluid at once. A new layer is placed one
//                 spacing upstream of the upstream-most one as soon as that has left its site at
//                 x_in0 + dx/2 (so the buffer is never thinner than the zone: the fluid behind
//                 it always has a full kernel support), below the still-water level.
//   outflow zone [x_out0, x_out1]: fluid that crosses x_out0 becomes an outflow particle and keeps
//                 the velocity it entered with, with the density of the hydrostatic pressure
//                 below the outflow's level at its depth (a pressure outlet); rates frozen (but
//                 for the ramp's uniform acceleration dU/dt, which every moving particle gets
//                 while U ramps up); it is removed once it passes x_out1.
//   inflow = "characteristic" (OpenBoundarySpec::Inflow): the buffer holds the incoming
//                 shallow-water Riemann invariant u + 2 sqrt(g d) of the undisturbed stream
//                 (depth H, velocity U(t)) instead of U and the still level. The level eta is
//                 measured in the slab of one inflow length downstream of x_in1 (the water's
//                 volume m/rho over the slab's plan area, minus H; filtered over k_level_time);
//                 the buffer then moves at u_c (H + eta) / H, u_c = U + 2 sqrt(g H) -
//                 2 sqrt(g (H + eta)), which carries the flux of the state (u_c, H + eta) through
//                 the buffer's fixed depth, and carries the hydrostatic pressure below the level
//                 still + eta. A long wave from downstream (a ship's blockage wave) then leaves
//                 upstream instead of being reflected.
//   side = "pressure" (OpenBoundarySpec::Side, 3D): the tank's y-max face y = W is open, a far
//                 field. Its buffer, the slab [W, W + L] (L: the wall layers, >= 2h) between the
//                 two x buffers, holds side particles (Kind::side) with the hydrostatic density
//                 below the still level, rates frozen, each moving at the fluid's velocity
//                 Shepard-interpolated at (x, W - h, z) (zero normal gradient; one velocity per
//                 column, so that the buffer moves as a block). Fluid beyond W becomes side; a side
//                 particle that crosses back becomes fluid and leaves a new side particle L
//                 further out, below the still level (Tafuni et al. 2018), so the buffer stays
//                 full; one beyond W + L is removed. The inflow buffer spans the slab too (its
//                 particles beyond W become side particles at x_in1), and side particles that
//                 reach x_out0 become outflow particles.
//   elsewhere:   a fluid-like particle outside the tank (a splash over a side wall, through the
//                 floor or out of the inflow's upstream face) is removed and counted.
//
// The store keeps enough capacity for the run (the pool), so particles come and go without
// reallocating. All bookkeeping is serial and in index order, so runs are deterministic; the
// running totals go into the snapshots (SnapshotMeta::counters) so that a restart continues
// bit for bit.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <map>
#include <string>
#include <vector>

#include "sph/case.hpp"
#include "sph/particles.hpp"

namespace sph {

/// The box outside which a fluid-like particle has left the tank: the tank with its wall layers
/// (2h thick), no limit upwards (gravity brings a splash back), half a spacing beyond a
/// symmetry plane. Above an open top the side walls end, so there the box of a walled side is
/// the wall's inner face: a particle above the top and beyond it has gone over the wall (a
/// splash onto the wall's top or out of the tank). Shared by the open boundaries and the splash
/// removal of closed tanks.
template <int D> struct TankExit {
  std::array<double, D> lo{}, hi{};
  double top = std::numeric_limits<double>::infinity(); // an open top's height, else infinity
  std::array<double, D> over_lo{}, over_hi{};           // the lateral box above it
  explicit TankExit(const Case &c);
  /// True for a finite particle outside the box (a non-finite one is left for the blow-up check).
  bool outside(const ParticleStore<D> &ps, std::size_t i) const {
    const bool above = double(ps.pos[D - 1][i]) > top;
    bool out = false, finite = true;
    for (int d = 0; d < D; ++d) {
      const double x = ps.pos[d][i];
      finite = finite && std::isfinite(x);
      out = out || x < (above ? over_lo[d] : lo[d]) || x > (above ? over_hi[d] : hi[d]);
    }
    return out && finite;
  }
};

/// The share of a particle's lattice cell [x - dx/2, x + dx/2] that lies inside [a, b] along x
/// (b - a >= dx): a layer crossing a face moves its mass over gradually instead of at once. The
/// tank's mass between the buffers and the characteristic inflow's level weigh by it.
inline double cell_share(double x, double a, double b, double dx) {
  return std::clamp((x - a) / dx + 0.5, 0.0, 1.0) * std::clamp((b - x) / dx + 0.5, 0.0, 1.0);
}

/// Running totals of the open boundaries [kg] and particle counts.
struct OpenBoundaryTotals {
  double mass_in = 0;                         // inflow -> fluid (through x_in1)
  double mass_out = 0;                        // fluid -> outflow (through x_out0)
  double mass_removed = 0;                    // outflow particles leaving at x_out1
  double mass_lost = 0;                       // fluid-like particles leaving through any other face
  double mass_side_in = 0, mass_side_out = 0; // an open side: side -> fluid, fluid -> side
  std::uint64_t spawned = 0, removed = 0, lost = 0;
};

template <int D> class OpenBoundary {
public:
  /// `counters` restores the running totals of a resumed run (empty for a fresh start).
  OpenBoundary(const Case &c, const ParticleStore<D> &ps,
               const std::map<std::string, double> &counters);

  /// The prescribed stream velocity: U (1 - cos(pi t / T)) / 2 for t < T, then U.
  double stream_velocity(double t) const;
  /// Its time derivative dU/dt (0 after the ramp).
  double stream_acceleration(double t) const;

  /// Brings the particles to time t (after a step): buffer velocities, conversions between
  /// kinds, new inflow layers, removals. Idempotent for a repeated t. Returns true if particles
  /// were added or removed (the caller resizes the work fields).
  bool apply(ParticleStore<D> &ps, double t);

  const OpenBoundaryTotals &totals() const { return tot_; }
  /// Totals and state for the snapshot (restored by the constructor).
  std::map<std::string, double> counters() const;

  double inflow_end() const { return x_in1_; }
  /// The filtered level above the still water measured downstream of the inflow [m] (0 for a
  /// fixed inflow).
  double inflow_level() const { return eta_; }
  /// The filter's time constant of the measured level [s].
  static constexpr double k_level_time = 0.1;
  double outflow_start() const { return x_out0_; }
  /// True where the tank's y-max face is an open side (OpenBoundarySpec::Side::pressure).
  bool side_open() const { return side_; }

private:
  struct Site {
    std::array<Real, D - 1> transverse; // y (3D) and z, or z (2D)
    Real rho, p, mass;
  };
  double U_, ramp_, dx_;
  double x_in0_, x_in1_, x_out0_, x_out1_;
  double rho0_ = 0, rho0_g_ = 0, inv_c02_ = 0, level_ = 0; // hydrostatic state of the buffers
  bool characteristic_ = false;
  double still_ = 0, depth_ = 0, g_ = 0, plan_width_ = 1; // still level, its depth H, g, width
  double eta_ = 0;                                        // the filtered inflow level [m]
  TankExit<D> exit_;                                      // outside it a particle has left the tank
  std::vector<Site> layer_;                               // the sites of one inflow layer
  double t_applied_ = -1;
  std::uint32_t next_id_ = 0;
  OpenBoundaryTotals tot_;
  std::vector<std::uint8_t> keep_; // scratch, kept between steps
  // The open side (side_): its face W, buffer depth L, the smoothing length, and the scratch of
  // its velocity interpolation (the fluid within 2h of the line y = W - h, binned in (x, z)).
  bool side_ = false;
  double y_side_ = 0, side_len_ = 0, h_ = 0, x_lo_ = 0, z_lo_ = 0;
  long side_nx_ = 1, side_nz_ = 1; // its bins along x and z
  struct Spawn {
    std::array<Real, D> x, v;
  };
  std::vector<Spawn> spawn_;
  std::vector<std::uint32_t> bin_start_, bin_cursor_;
  // The binned fluid's fields in bin order (x, y_ref - y, z, V = m/rho, u), contiguous so that
  // the interpolation's loop over three adjacent bins vectorises.
  std::array<std::vector<Real>, D + 4> bin_field_;
  /// Sets the side particles' velocity and hydrostatic density (see the top).
  void side_state(ParticleStore<D> &ps);
  /// The characteristic inflow's buffer velocity for the stream velocity u (see the top).
  double characteristic_velocity(double u) const;
  /// The density of the hydrostatic pressure at height z below `level` (0 above it).
  Real hydrostatic_density(double level, double z) const {
    return Real(rho0_ + std::max(0.0, rho0_g_ * (level - z)) * inv_c02_);
  }
  /// The hydrostatic pressure at height z below the characteristic inflow's level.
  double buffer_pressure(double z) const { return std::max(0.0, rho0_g_ * (still_ + eta_ - z)); }
};

} // namespace sph
