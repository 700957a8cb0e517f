#include "sph/open_boundary.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "sph/kernel.hpp"

namespace sph {

namespace {
constexpr std::uint8_t k_fluid = static_cast<std::uint8_t>(Kind::fluid);
constexpr std::uint8_t k_inflow = static_cast<std::uint8_t>(Kind::inflow);
constexpr std::uint8_t k_outflow = static_cast<std::uint8_t>(Kind::outflow);
constexpr std::uint8_t k_side = static_cast<std::uint8_t>(Kind::side);

double counter(const std::map<std::string, double> &m, const char *key, double fallback) {
  const auto it = m.find(key);
  return it == m.end() ? fallback : it->second;
}
} // namespace

template <int D>
OpenBoundary<D>::OpenBoundary(const Case &c, const ParticleStore<D> &ps,
                              const std::map<std::string, double> &counters)
    : U_(c.open_boundary->velocity), ramp_(c.open_boundary->ramp_time), dx_(c.dx), exit_(c) {
  const OpenBoundarySpec &ob = *c.open_boundary;
  const TankSpec &tank = *c.tank;
  x_in0_ = tank.min[0];
  x_in1_ = x_in0_ + ob.inflow_length;
  x_out1_ = tank.max[0];
  x_out0_ = x_out1_ - ob.outflow_length;

  // Upstream, a particle has left one spacing beyond the inflow face; downstream the outflow
  // removes it at x_out1.
  exit_.lo[0] = x_in0_ - dx_;
  exit_.hi[0] = std::numeric_limits<double>::infinity();

  // The sites of one inflow layer: the transverse positions of the upstream-most inflow layer
  // (the lattice of kcs-prep, or a copy of it after a restart), below the still-water level.
  double x_up = std::numeric_limits<double>::infinity();
  std::uint32_t max_id = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    max_id = std::max(max_id, ps.id[i]);
    if (ps.kind[i] == k_inflow)
      x_up = std::min(x_up, double(ps.pos[0][i]));
  }
  if (!std::isfinite(x_up))
    throw CaseError(c.file.string() +
                    ": open_boundary: the particles have no inflow buffer particle (were they "
                    "made by kcs-prep from this case?)");
  const double g = std::sqrt(c.gravity[0] * c.gravity[0] + c.gravity[1] * c.gravity[1] +
                             c.gravity[2] * c.gravity[2]);
  const double c0 = sound_speed(c);
  rho0_ = c.density;
  rho0_g_ = c.density * g;
  inv_c02_ = 1.0 / (c0 * c0);
  level_ = ob.outflow_level.value_or(ob.water_level); // the pressure outlet's level
  characteristic_ = ob.inflow == OpenBoundarySpec::Inflow::characteristic;
  still_ = ob.water_level;
  depth_ = ob.water_level - tank.min[D - 1];
  g_ = g;
  for (int d = 1; d < D - 1; ++d) // the slab's plan area per unit length (3D: the width)
    plan_width_ *= tank.max[d] - tank.min[d];
  side_ = sph::side_open<D>(c);
  if (side_) { // the buffer is the wall layers' slab; beyond it a side particle is removed
    y_side_ = tank.max[1];
    side_len_ = std::ceil(2 * c.h_over_dx - 1e-9) * c.dx;
    h_ = c.h_over_dx * c.dx;
    exit_.hi[1] = exit_.over_hi[1] = y_side_ + side_len_ + dx_;
    x_lo_ = x_in0_ - dx_;
    z_lo_ = tank.min[D - 1] - dx_;
    const double inv = 1 / (2 * h_); // bins of 2h up to the tank's top (splashes in the top row)
    side_nx_ = long((x_out1_ + 2 * h_ - x_lo_) * inv) + 1;
    side_nz_ = long((tank.max[D - 1] - z_lo_) * inv) + 1;
  }
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind[i] != k_inflow || ps.pos[0][i] > x_up + 0.25 * dx_)
      continue;
    const double z = ps.pos[D - 1][i];
    if (z >= ob.water_level)
      continue;
    Site s;
    for (int d = 1; d < D; ++d)
      s.transverse[d - 1] = ps.pos[d][i];
    const double p = c.density * g * (ob.water_level - z);
    s.p = Real(p);
    s.rho = Real(c.density + p / (c0 * c0));
    s.mass = Real(double(s.rho) * std::pow(c.dx, D));
    layer_.push_back(s);
  }
  // Store order differs between a fresh and a resumed run; the layer's order must not.
  std::sort(layer_.begin(), layer_.end(),
            [](const Site &a, const Site &b) { return a.transverse < b.transverse; });

  next_id_ = static_cast<std::uint32_t>(counter(counters, "next_id", double(max_id) + 1));
  t_applied_ = counter(counters, "t_applied", -1);
  eta_ = counter(counters, "inflow_level", 0);
  tot_.mass_in = counter(counters, "mass_in", 0);
  tot_.mass_out = counter(counters, "mass_out", 0);
  tot_.mass_removed = counter(counters, "mass_removed", 0);
  tot_.mass_lost = counter(counters, "mass_lost", 0);
  tot_.mass_side_in = counter(counters, "mass_side_in", 0);
  tot_.mass_side_out = counter(counters, "mass_side_out", 0);
  tot_.spawned = static_cast<std::uint64_t>(counter(counters, "spawned", 0));
  tot_.removed = static_cast<std::uint64_t>(counter(counters, "removed", 0));
  tot_.lost = static_cast<std::uint64_t>(counter(counters, "lost", 0));
}

template <int D> TankExit<D>::TankExit(const Case &c) {
  const TankSpec &tank = *c.tank;
  const double wall = std::ceil(2 * c.h_over_dx - 1e-9) * c.dx; // the ghost layers
  for (int d = 0; d < D; ++d) {
    lo[d] = tank.min[d] - wall;
    hi[d] = d == D - 1 ? std::numeric_limits<double>::infinity() : tank.max[d] + wall;
  }
  if (D == 3 && tank.symmetry_min_y)
    lo[1] = tank.min[1] - 0.5 * c.dx; // the mirror keeps particles on their side
  over_lo = lo;
  over_hi = hi;
  if (tank.open_top) {
    top = tank.max[D - 1];
    for (int d = 0; d < D - 1; ++d) { // the buffers' ends and a symmetry plane stay
      if (tank_wall<D>(c, d, false))
        over_lo[d] = tank.min[d];
      if (tank_wall<D>(c, d, true))
        over_hi[d] = tank.max[d];
    }
  }
}

template <int D> double OpenBoundary<D>::stream_velocity(double t) const {
  if (ramp_ <= 0 || t >= ramp_)
    return U_;
  if (t <= 0)
    return 0;
  return 0.5 * U_ * (1 - std::cos(std::numbers::pi * t / ramp_));
}

template <int D> double OpenBoundary<D>::stream_acceleration(double t) const {
  if (ramp_ <= 0 || t >= ramp_ || t <= 0)
    return 0;
  return 0.5 * U_ * std::numbers::pi / ramp_ * std::sin(std::numbers::pi * t / ramp_);
}

template <int D> std::map<std::string, double> OpenBoundary<D>::counters() const {
  return {{"next_id", double(next_id_)},       {"t_applied", t_applied_},
          {"mass_in", tot_.mass_in},           {"mass_out", tot_.mass_out},
          {"mass_removed", tot_.mass_removed}, {"mass_lost", tot_.mass_lost},
          {"spawned", double(tot_.spawned)},   {"removed", double(tot_.removed)},
          {"lost", double(tot_.lost)},         {"inflow_level", eta_},
          {"mass_side_in", tot_.mass_side_in}, {"mass_side_out", tot_.mass_side_out}};
}

template <int D> double OpenBoundary<D>::characteristic_velocity(double u) const {
  const double d = std::max(depth_ + eta_, 0.0);
  return (u + 2 * std::sqrt(g_ * depth_) - 2 * std::sqrt(g_ * d)) * d / depth_;
}

template <int D> bool OpenBoundary<D>::apply(ParticleStore<D> &ps, double t) {
  const double dt = t - t_applied_;
  t_applied_ = t;
  const std::size_t n = ps.size();
  // The characteristic inflow's level: the water's volume in the slab [x_in1, x_in1 + L] (each
  // particle weighted by the share of its lattice cell inside), over the slab's plan area.
  if (characteristic_ && dt > 0) {
    const double a = x_in1_, b = 2 * x_in1_ - x_in0_;
    double volume = 0;
    for (std::size_t i = 0; i < n; ++i) { // the buffer's last layer has a share in it too
      if (ps.kind[i] != k_fluid && ps.kind[i] != k_inflow)
        continue;
      volume += cell_share(ps.pos[0][i], a, b, dx_) * double(ps.mass[i]) / double(ps.rho[i]);
    }
    const double eta = volume / ((b - a) * plan_width_) - depth_;
    eta_ += std::min(dt / k_level_time, 1.0) * (eta - eta_);
  }
  const Real u_stream =
      Real(characteristic_ ? characteristic_velocity(stream_velocity(t)) : stream_velocity(t));
  keep_.assign(n, 1);
  bool removed = false;
  auto remove = [&](std::size_t i) { // leaves through a buffer's far face
    keep_[i] = 0;
    removed = true;
    tot_.mass_removed += ps.mass[i];
    ++tot_.removed;
  };
  double x_up = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < n; ++i) {
    std::uint8_t &k = ps.kind[i];
    if (k == static_cast<std::uint8_t>(Kind::ghost))
      continue;
    if (exit_.outside(ps, i)) {
      keep_[i] = 0;
      removed = true;
      tot_.mass_lost += ps.mass[i];
      ++tot_.lost;
      continue;
    }
    const double x = ps.pos[0][i];
    const bool beyond_side = side_ && double(ps.pos[1][i]) > y_side_;
    if (k == k_inflow) {
      if (x >= x_in1_ && beyond_side) { // the inflow's corner beyond an open side
        k = k_side;
      } else if (x >= x_in1_) { // crossed into the computational region: fluid at once
        k = k_fluid;
        tot_.mass_in += ps.mass[i];
      } else {
        ps.vel[0][i] = u_stream;
        for (int d = 1; d < D; ++d)
          ps.vel[d][i] = 0;
        if (characteristic_) // the hydrostatic pressure below the measured level
          ps.rho[i] = Real(rho0_ + buffer_pressure(ps.pos[D - 1][i]) * inv_c02_);
        x_up = std::min(x_up, x);
      }
    } else if (k == k_fluid) {
      if (x >= x_out0_) {
        k = k_outflow;
        tot_.mass_out += ps.mass[i];
        // A pressure outlet: the density (frozen from here on) is that of the hydrostatic
        // pressure below the outflow's level at the particle's depth, which pins the level at
        // the outlet.
        // Keeping the entry density instead leaves the level free to drift (measured: the tank's
        // mass drifted by -0.7 % in 2D and +2.9 % in 3D over five flow-through times).
        ps.rho[i] = hydrostatic_density(level_, ps.pos[D - 1][i]);
      } else if (beyond_side) { // out through the open side (side_state sets its state)
        k = k_side;
        tot_.mass_side_out += ps.mass[i];
      }
    } else if (k == k_outflow) {
      if (x >= x_out1_ || (side_ && double(ps.pos[1][i]) >= y_side_ + side_len_)) {
        remove(i);
      }
    } else if (k == k_side) {
      if (x >= x_out0_) { // on into the outflow, as the fluid beside it
        k = k_outflow;
        ps.rho[i] = hydrostatic_density(level_, ps.pos[D - 1][i]);
      } else if (!beyond_side) { // in through the open side: fluid, and a new one L further out
        k = k_fluid;
        tot_.mass_side_in += ps.mass[i];
        if (double(ps.pos[D - 1][i]) < still_) {
          Spawn sp;
          for (int d = 0; d < D; ++d) {
            sp.x[d] = ps.pos[d][i];
            sp.v[d] = ps.vel[d][i];
          }
          sp.x[1] = Real(double(sp.x[1]) + side_len_);
          spawn_.push_back(sp);
        }
      } else if (double(ps.pos[1][i]) >= y_side_ + side_len_) {
        remove(i);
      }
    }
  }
  if (removed)
    ps.compact(keep_);
  bool spawned = !spawn_.empty();
  for (const Spawn &sp : spawn_) {
    const double p = std::max(0.0, rho0_g_ * (still_ - double(sp.x[D - 1])));
    const Real rho = Real(rho0_ + p * inv_c02_);
    const std::size_t i =
        ps.add(sp.x, Kind::side, rho, Real(p), Real(double(rho) * std::pow(dx_, D)));
    ps.id[i] = next_id_++;
    for (int d = 0; d < D; ++d)
      ps.vel[d][i] = sp.v[d];
    ++tot_.spawned;
  }
  spawn_.clear();

  // New layers one spacing upstream of the upstream-most one, as soon as that one has moved
  // off its site at x_in0 + dx/2: the new layer starts up to half a spacing upstream of the
  // face, so that the buffer always spans the whole zone (a full kernel support for the
  // fluid downstream of it), never a spacing less.
  bool added = false;
  if (!std::isfinite(x_up))
    x_up = x_in0_ + 1.5 * dx_; // no inflow particle left: restart the buffer at its face
  while (x_up - dx_ > x_in0_ - 0.5 * dx_ * (1 - 1e-6)) {
    const Real x_new = Real(x_up - dx_);
    for (const Site &s : layer_) {
      std::array<Real, D> xs;
      xs[0] = x_new;
      for (int d = 1; d < D; ++d)
        xs[d] = s.transverse[d - 1];
      Real rho = s.rho, p = s.p;
      if (characteristic_) {
        p = Real(buffer_pressure(s.transverse[D - 2]));
        rho = Real(rho0_ + double(p) * inv_c02_);
      }
      const std::size_t i = ps.add(xs, Kind::inflow, rho, p, s.mass);
      ps.id[i] = next_id_++;
      ps.vel[0][i] = u_stream;
      ++tot_.spawned;
    }
    added = added || !layer_.empty();
    x_up -= dx_;
  }
  if (side_)
    side_state(ps);
  return removed || added || spawned;
}

template <int D> void OpenBoundary<D>::side_state(ParticleStore<D> &ps) {
  // Bin the fluid within 2h of the line y = W - h by (x, z) cells of 2h (counting sort, serial
  // and in index order, so the sums below add in a fixed order).
  const std::size_t n = ps.size();
  const double y_ref = y_side_ - h_, r = 2 * h_, inv = 1 / r;
  auto near = [&](std::size_t i) {
    return ps.kind[i] == k_fluid && std::abs(double(ps.pos[1][i]) - y_ref) < r;
  };
  const long nx = side_nx_, nz = side_nz_;
  auto cell = [&](double x, double z) {
    const long cx = std::clamp(long(std::floor((x - x_lo_) * inv)), 0L, nx - 1);
    const long cz = std::clamp(long(std::floor((z - z_lo_) * inv)), 0L, nz - 1);
    return cz * nx + cx;
  };
  bin_start_.assign(std::size_t(nx * nz + 1), 0);
  for (std::size_t i = 0; i < n; ++i)
    if (near(i))
      ++bin_start_[std::size_t(cell(ps.pos[0][i], ps.pos[D - 1][i]) + 1)];
  for (std::size_t b = 1; b < bin_start_.size(); ++b)
    bin_start_[b] += bin_start_[b - 1];
  // The binned fluid's fields, scattered in bin order: the bins jx - 1 to jx + 1 of a row jz
  // are then one contiguous range.
  for (auto &f : bin_field_)
    f.resize(bin_start_.back()); // grows only (a vector keeps its capacity)
  Real *const bx = bin_field_[0].data(), *const by = bin_field_[1].data(),
              *const bz = bin_field_[2].data(), *const bv = bin_field_[3].data();
  bin_cursor_.assign(bin_start_.begin(), bin_start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i) {
    if (!near(i))
      continue;
    const std::uint32_t m = bin_cursor_[std::size_t(cell(ps.pos[0][i], ps.pos[D - 1][i]))]++;
    bx[m] = ps.pos[0][i];
    by[m] = Real(y_ref - double(ps.pos[1][i]));
    bz[m] = ps.pos[D - 1][i];
    bv[m] = ps.mass[i] / ps.rho[i];
    for (int d = 0; d < D; ++d)
      bin_field_[4 + d][m] = ps.vel[d][i];
  }
  const WendlandC2<D> W(h_);
  const Real min_sum = 0.1; // below it (no water at the line) a particle keeps its velocity
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    if (ps.kind[i] != k_side)
      continue;
    const Real x = ps.pos[0][i], z = ps.pos[D - 1][i];
    ps.rho[i] = hydrostatic_density(still_, z);
    const long c0 = cell(x, z), cx = c0 % nx, cz = c0 / nx;
    const Real *__restrict u0 = bin_field_[4].data(), *__restrict u1 = bin_field_[5].data(),
                           *__restrict u2 = bin_field_[3 + D].data();
    Real sum = 0, v0 = 0, v1 = 0, v2 = 0;
    for (long jz = std::max(0L, cz - 1); jz <= std::min(nz - 1, cz + 1); ++jz) {
      const std::uint32_t m0 = bin_start_[std::size_t(jz * nx + std::max(0L, cx - 1))];
      const std::uint32_t m1 = bin_start_[std::size_t(jz * nx + std::min(nx - 1, cx + 1) + 1)];
#pragma omp simd reduction(+ : sum, v0, v1, v2)
      for (std::uint32_t m = m0; m < m1; ++m) {
        const Real ex = x - bx[m], ey = by[m], ez = z - bz[m];
        const Real w = W.W(ex * ex + ey * ey + ez * ez) * bv[m];
        sum += w;
        v0 += w * u0[m];
        v1 += w * u1[m];
        if constexpr (D == 3)
          v2 += w * u2[m];
      }
    }
    if (sum >= min_sum) {
      const Real inv = Real(1) / sum;
      ps.vel[0][i] = v0 * inv;
      ps.vel[1][i] = v1 * inv;
      if constexpr (D == 3)
        ps.vel[2][i] = v2 * inv;
    }
  }
}

template struct TankExit<2>;
template struct TankExit<3>;
template class OpenBoundary<2>;
template class OpenBoundary<3>;

} // namespace sph
