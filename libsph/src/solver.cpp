#include "sph/solver.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

namespace sph {

namespace {
double default_cfl(Integrator in) {
  // RK4 at CFL 1.5 lets particles cross a wall at violent impacts (measured: dam breaks at
  // a/dx = 100 and H/dx = 50 blow up at the far wall); 1.0 runs them through.
  return in == Integrator::rk4 ? 1.0 : 0.2;
}
} // namespace

template <int D>
Solver<D>::Solver(const Case &c, ParticleStore<D> particles, double t, std::int64_t step,
                  const std::map<std::string, double> &counters)
    : case_(c), integrator_(c.integrator), cfl_(c.cfl > 0 ? c.cfl : default_cfl(c.integrator)),
      kernel_(c.h_over_dx * c.dx), ps_(std::move(particles)), t_(t), step_(step) {
  if (c.dimension != D)
    throw CaseError(c.file.string() + ": scene.dimension is " + std::to_string(c.dimension) +
                    " but the particles are " + std::to_string(D) + "D");
  phy_.rho0 = c.density;
  phy_.c0 = sound_speed(c);
  phy_.h = c.h_over_dx * c.dx;
  phy_.dx = c.dx;
  phy_.delta = c.delta;
  phy_.alpha = c.alpha;
  phy_.nu = c.kinematic_viscosity;
  phy_.p_background = c.background_pressure;
  phy_.g = c.gravity;

  // What the scene needs, decided once from the case and the particles.
  std::size_t n_bodies = 1;
  if (c.tank)
    ++n_bodies;
  n_bodies += c.obstacles.size();
  body_no_slip_.assign(std::max<std::size_t>(n_bodies, 256), false);
  // Body numbering (shared with libgeom): 0 fluid, 1 the tank, 2.. the obstacles in case order.
  if (c.tank)
    body_no_slip_[1] = c.tank->slip == Slip::no_slip;
  for (std::size_t k = 0; k < c.obstacles.size(); ++k)
    body_no_slip_[2 + k] = c.obstacles[k].slip == Slip::no_slip;
  // The hull (libgeom): the body after the obstacles.
  if (c.hull)
    body_no_slip_[2 + c.obstacles.size()] = c.hull->slip == Slip::no_slip;
  for (std::size_t i = 0; i < ps_.size(); ++i)
    if (ps_.kind[i] == static_cast<std::uint8_t>(Kind::ghost)) {
      feat_.ghosts = true;
      if (body_no_slip_[ps_.body[i]])
        feat_.no_slip = true;
    }
  // Eq. 6 acts between fluid and ghost particles. Where the walls carry no tension it clips
  // every such pair; with tension only the free-surface particles' pairs, so only then are the
  // free-surface flags (detection, Marrone et al. 2010) computed.
  phy_.negative_pressure_treatment = feat_.ghosts && c.negative_pressure_treatment;
  phy_.wall_tension = c.wall_tension;
  feat_.free_surface = phy_.negative_pressure_treatment && c.wall_tension;
  feat_.density_diffusion = c.delta > 0;
  feat_.gradient_every_stage = c.density_gradient == DensityGradientUpdate::every_stage;
  feat_.laminar_viscosity = c.kinematic_viscosity > 0;
  phy_.no_slip = feat_.no_slip;

  WorkLayout layout;
  layout.stage_start = true;
  layout.stage_sum = integrator_ == Integrator::rk4;
  layout.free_surface = feat_.free_surface;
  ps_.set_layout(layout);

  // The grid covers the scene's geometry from the case (never the particles' current extent, so
  // that a resumed run gets the same grid and the same bits), with a margin for the ghost layers
  // and room above for splashes. Particles outside fall in the edge cells.
  if (ps_.size() == 0)
    throw CaseError(c.file.string() + ": the scene has no particles");
  std::array<double, D> lo, hi;
  lo.fill(std::numeric_limits<double>::max());
  hi.fill(std::numeric_limits<double>::lowest());
  auto cover = [&](const Vec3d &a, const Vec3d &b) {
    for (int d = 0; d < D; ++d) {
      lo[d] = std::min(lo[d], a[d]);
      hi[d] = std::max(hi[d], b[d]);
    }
  };
  if (c.tank)
    cover(c.tank->min, c.tank->max);
  for (auto &b : c.fluid)
    cover(b.min, b.max);
  for (auto &o : c.obstacles)
    cover(o.min, o.max);
  const double cell = kernel_.support;
  for (int d = 0; d < D; ++d) {
    lo[d] -= 2 * cell;
    hi[d] += 2 * cell;
  }
  hi[D - 1] += 0.5 * (hi[D - 1] - lo[D - 1]);
  grid_.setup(lo, hi, cell);
  grid_.set_block_culling(block_culling_pays(D, c.h_over_dx));
  if (D == 3 && c.tank && c.tank->symmetry_min_y) {
    feat_.symmetry_plane = true;
    grid_.set_symmetry_plane(Real(c.tank->min[1]));
  }

  if (c.tank && c.tank->open_top && !c.open_boundary) {
    feat_.splash_removal = true;
    splash_exit_.emplace(c);
    lost_ = static_cast<std::uint64_t>(counters.count("lost") ? counters.at("lost") : 0.0);
    mass_lost_ = counters.count("mass_lost") ? counters.at("mass_lost") : 0.0;
  }
  if (wall_guard_needed(c)) {
    feat_.wall_guard = true;
    reflected_ =
        static_cast<std::uint64_t>(counters.count("reflected") ? counters.at("reflected") : 0.0);
  }
  droplets_ =
      static_cast<std::uint64_t>(counters.count("droplets") ? counters.at("droplets") : 0.0);
  droplet_neighbours_ = sph::droplet_neighbours(D, c.h_over_dx);
  if (c.open_boundary) {
    feat_.open_boundary = true;
    ob_.emplace(c, ps_, counters);
    // The pool: room for a few buffers' worth of particles more than now, so that the count
    // can swing (the ramp, splashes) without reallocating during the run.
    std::size_t buffers = 0;
    for (auto k : ps_.kind)
      buffers += is_buffer(k);
    ps_.reserve_all(ps_.size() + 2 * buffers + 1024);
    if (ob_->apply(ps_, t_))
      ps_.set_layout(ps_.layout());
  }
}

template <int D> std::map<std::string, double> Solver<D>::counters() const {
  std::map<std::string, double> m;
  if (ob_)
    m = ob_->counters();
  else if (feat_.splash_removal)
    m = {{"lost", double(lost_)}, {"mass_lost", mass_lost_}};
  if (feat_.wall_guard)
    m["reflected"] = double(reflected_);
  if (droplets_ > 0)
    m["droplets"] = double(droplets_);
  return m;
}

template <int D> void Solver<D>::guard_solid(SolidDistance field) {
  if (D != 3)
    throw CaseError(case_.file.string() + ": a solid distance field is for 3D scenes");
  if (field.empty())
    throw CaseError(case_.file.string() + ": the solid distance field is empty");
  solid_ = std::move(field);
  feat_.hull_guard = true;
}

// The wall guard (see wall_guard_needed): fluid particles beyond a wall face of the tank or inside
// an obstacle are mirrored back across the face they crossed, and their velocity into the solid
// is removed. The face crossed is found from the particle's position at the step start (pos0):
// among the faces it was outside of then, the one it is least deep behind now. A particle that
// was already inside at the step start (put there by another solid's guard) leaves by the nearest
// face that does not lie on a tank wall, so that the foot of a plate standing on the floor is
// never chosen (the particle would land under the floor, still inside the plate).
template <int D> void Solver<D>::guard_walls() {
  const Case &c = case_;
  bool wall_lo[D] = {}, wall_hi[D] = {};
  double lo[D] = {}, hi[D] = {};
  if (c.tank)
    for (int d = 0; d < D; ++d) {
      lo[d] = c.tank->min[d];
      hi[d] = c.tank->max[d];
      wall_lo[d] = tank_wall<D>(c, d, false);
      wall_hi[d] = tank_wall<D>(c, d, true);
    }
  const double on_wall = 0.5 * c.dx; // an obstacle face this close to a tank wall lies on it
  const std::size_t n = ps_.size();
  std::uint64_t count = 0;
#pragma omp parallel for schedule(static) reduction(+ : count)
  for (std::size_t i = 0; i < n; ++i) {
    if (ps_.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
      continue;
    bool moved = false;
    // Above an open top the side walls end: a particle there that is beyond a side wall's face
    // went over the wall (a splash, removed and counted elsewhere), not through it.
    const bool above_walls = c.tank && c.tank->open_top && double(ps_.pos[D - 1][i]) > hi[D - 1];
    for (int d = 0; d < D; ++d) {
      if (above_walls && d != D - 1)
        continue;
      const double x = ps_.pos[d][i];
      if (wall_lo[d] && x < lo[d]) {
        ps_.pos[d][i] = Real(2 * lo[d] - x);
        ps_.vel[d][i] = std::max(ps_.vel[d][i], Real(0));
        moved = true;
      } else if (wall_hi[d] && x > hi[d]) {
        ps_.pos[d][i] = Real(2 * hi[d] - x);
        ps_.vel[d][i] = std::min(ps_.vel[d][i], Real(0));
        moved = true;
      }
    }
    for (const ObstacleSpec &o : c.obstacles) {
      double x[D], x0[D];
      bool in = true;
      for (int d = 0; d < D; ++d) {
        x[d] = ps_.pos[d][i];
        x0[d] = ps_.pos0[d][i];
        in = in && x[d] > o.min[d] && x[d] < o.max[d];
      }
      if (!in)
        continue;
      const bool cylinder = o.shape == ObstacleShape::cylinder;
      const double cx = 0.5 * (o.min[0] + o.max[0]), cz = 0.5 * (o.min[D - 1] + o.max[D - 1]);
      const double R = 0.5 * (o.max[0] - o.min[0]);
      const double ex = x[0] - cx, ez = x[D - 1] - cz, r = std::hypot(ex, ez);
      if (cylinder && !(r < R))
        continue;
      // Candidate faces: 2 d (min face of axis d), 2 d + 1 (max face), 2 D (a cylinder's curved
      // face). A cylinder's flat faces are its end faces (axis y, 3D only).
      int best = -1, best_rank = 3;
      double best_depth = 1e300;
      auto consider = [&](int face, double depth, bool crossed, bool lies_on_wall) {
        const int rank = crossed ? 0 : lies_on_wall ? 2 : 1;
        if (rank < best_rank || (rank == best_rank && depth < best_depth)) {
          best = face;
          best_rank = rank;
          best_depth = depth;
        }
      };
      for (int d = 0; d < D; ++d) {
        if (cylinder && (D == 2 || d != 1))
          continue;
        const bool on_lo = c.tank && wall_lo[d] && o.min[d] <= lo[d] + on_wall;
        const bool on_hi = c.tank && wall_hi[d] && o.max[d] >= hi[d] - on_wall;
        consider(2 * d, x[d] - o.min[d], x0[d] <= o.min[d], on_lo);
        consider(2 * d + 1, o.max[d] - x[d], x0[d] >= o.max[d], on_hi);
      }
      if (cylinder)
        consider(2 * D, R - r, std::hypot(x0[0] - cx, x0[D - 1] - cz) >= R, false);
      if (best < 0)
        continue;
      if (best == 2 * D) { // out through the curved face, radially
        if (!(r > 0))
          continue;
        const double s = (2 * R - r) / r, nx = ex / r, nz = ez / r;
        ps_.pos[0][i] = Real(cx + s * ex);
        ps_.pos[D - 1][i] = Real(cz + s * ez);
        const double un = ps_.vel[0][i] * nx + ps_.vel[D - 1][i] * nz;
        if (un < 0) {
          ps_.vel[0][i] -= Real(un * nx);
          ps_.vel[D - 1][i] -= Real(un * nz);
        }
      } else {
        const int d = best / 2;
        const double face = best % 2 ? o.max[d] : o.min[d];
        ps_.pos[d][i] = Real(2 * face - x[d]);
        ps_.vel[d][i] =
            best % 2 ? std::max(ps_.vel[d][i], Real(0)) : std::min(ps_.vel[d][i], Real(0));
      }
      moved = true;
    }
    count += moved;
  }
  reflected_ += count;
}

// The hull's guard (guard_solid): inside where its signed distance is negative; mirrored back
// along the distance gradient (the outward normal of the nearest surface), the velocity into the
// hull removed. It runs before the symmetry plane's reflection, which also takes back a particle
// that the mirror put across the plane.
template <int D> void Solver<D>::guard_hull() {
  if constexpr (D == 3) {
    const SolidDistance &f = *solid_;
    const std::size_t n = ps_.size();
    std::uint64_t count = 0;
#pragma omp parallel for schedule(static) reduction(+ : count)
    for (std::size_t i = 0; i < n; ++i) {
      if (ps_.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
        continue;
      const std::array<double, 3> x{ps_.pos[0][i], ps_.pos[1][i], ps_.pos[2][i]};
      double phi;
      if (!f.value(x, phi) || !(phi < 0))
        continue;
      std::array<double, 3> g = f.gradient(x);
      const double gn = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
      if (!(gn > 1e-6))
        continue;
      double un = 0;
      for (int d = 0; d < 3; ++d) {
        g[d] /= gn;
        ps_.pos[d][i] = Real(x[d] - 2 * phi * g[d]);
        un += ps_.vel[d][i] * g[d];
      }
      if (un < 0)
        for (int d = 0; d < 3; ++d)
          ps_.vel[d][i] -= Real(un * g[d]);
      ++count;
    }
    reflected_ += count;
  }
}

// A closed tank with an open top: fluid thrown over a wall, outside the tank and its walls, is
// removed and counted (open-boundary scenes do this in OpenBoundary::apply). A non-finite particle
// is left for the blow-up check to report.
template <int D> void Solver<D>::remove_splashes() {
  const std::size_t n = ps_.size();
  bool any = false;
  for (std::size_t i = 0; i < n && !any; ++i)
    any = ps_.kind[i] != static_cast<std::uint8_t>(Kind::ghost) && splash_exit_->outside(ps_, i);
  if (!any)
    return;
  keep_.assign(n, 1);
  for (std::size_t i = 0; i < n; ++i)
    if (ps_.kind[i] != static_cast<std::uint8_t>(Kind::ghost) && splash_exit_->outside(ps_, i)) {
      keep_[i] = 0;
      ++lost_;
      mass_lost_ += ps_.mass[i];
    }
  ps_.compact(keep_);
}

template <int D> std::size_t Solver<D>::fluid_count() const {
  return static_cast<std::size_t>(
      std::count(ps_.kind.begin(), ps_.kind.end(), static_cast<std::uint8_t>(Kind::fluid)));
}

template <int D> void Solver<D>::refresh() {
  grid_.sort(ps_);
  pair_weights(ps_, body_no_slip_);
}

template <int D> void Solver<D>::refresh_pressure() {
  equation_of_state(ps_, phy_);
  if (feat_.ghosts)
    ghost_pressure(ps_, grid_, kernel_, phy_);
  // The free-surface flags belong to the particles' order at the step's first stage, which
  // refresh() and the open boundary have changed since: detected again for the current one.
  if (feat_.free_surface) {
    density_gradient(ps_, grid_, kernel_);
    free_surface(ps_, grid_, kernel_);
  }
}

// The right-hand side, in the paper's order.
template <int D> void Solver<D>::evaluate(bool first_stage, double t) {
  // While the stream ramps up, the whole tank is accelerated with it (a uniform body force
  // dU/dt along x), as a towing-tank carriage starts: the uniform stream stays an exact
  // solution and the free surface is not heaped up against the inflow.
  if (ob_)
    phy_.g[0] = case_.gravity[0] + ob_->stream_acceleration(t);
  equation_of_state(ps_, phy_);
  if (feat_.ghosts)
    ghost_pressure(ps_, grid_, kernel_, phy_);
  const bool surface = first_stage && feat_.free_surface;
  // With density_gradient = "step_start" the later stages keep the first stage's <grad rho>^L
  // (the particles keep their order within a step, so each keeps its own).
  if ((feat_.density_diffusion && (first_stage || feat_.gradient_every_stage)) || surface)
    density_gradient(ps_, grid_, kernel_);
  if (surface)
    free_surface(ps_, grid_, kernel_);
  bounds_ = continuity_momentum(ps_, grid_, kernel_, phy_);
  // Buffer particles have frozen rates, but they ramp up with the stream like the rest.
  if (ob_ && phy_.g[0] != case_.gravity[0]) {
    const Real a = Real(phy_.g[0] - case_.gravity[0]);
    const std::size_t n = ps_.size();
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i)
      if (is_buffer(ps_.kind[i]))
        ps_.acc[0][i] = a;
  }
}

template <int D> double Solver<D>::stable_dt() const {
  const double h = phy_.h;
  double dt = cfl_ * h / (phy_.c0 + bounds_.max_speed);
  if (bounds_.max_acc > 0)
    dt = std::min(dt, 0.25 * std::sqrt(h / bounds_.max_acc));
  // Viscous limit: Eq. 5 acts like nu = alpha h c0 / (2 (D + 2)), plus the laminar viscosity.
  const double nu = phy_.alpha * h * phy_.c0 / (2.0 * (D + 2)) + phy_.nu;
  if (nu > 0)
    dt = std::min(dt, 0.125 * h * h / nu);
  return dt;
}

// "blow-up at step S, t = T s: particle id I (kind) at (x, y, z) has ": the start of both checks'
// messages.
template <int D> std::string Solver<D>::blowup_at(std::size_t i) const {
  std::ostringstream os;
  os << "blow-up at step " << step_ << ", t = " << t_ << " s: particle id " << ps_.id[i] << " ("
     << kind_name(ps_.kind_of(i)) << ") at (";
  for (int d = 0; d < D; ++d)
    os << (d ? ", " : "") << ps_.pos[d][i];
  os << ") has ";
  return os.str();
}

template <int D> void Solver<D>::check_finite() const {
  const double limit = phy_.c0;
  if (std::isfinite(bounds_.max_speed) && bounds_.max_speed < limit &&
      std::isfinite(bounds_.max_acc))
    return;
  for (std::size_t i = 0; i < ps_.size(); ++i) {
    double u2 = 0;
    bool finite = std::isfinite(ps_.rho[i]);
    for (int d = 0; d < D; ++d) {
      u2 += double(ps_.vel[d][i]) * ps_.vel[d][i];
      finite = finite && std::isfinite(ps_.pos[d][i]) && std::isfinite(ps_.acc[d][i]);
    }
    if (!finite || !(std::sqrt(u2) < limit)) {
      throw BlowUpError(blowup_at(i) +
                        (finite ? "speed " + std::to_string(std::sqrt(u2)) + " m/s >= c0"
                                : std::string("a non-finite value")));
    }
  }
}

// True when fewer than droplet_neighbours_ fluid-like particles but i (mirror images counted)
// lie within the kernel support of particle i. The cells are those of the step's start. A
// particle moves far less than a cell (2h) in a step, so the 3^D cells around i hold the
// particles within its support, but for one that crossed into a farther cell during the step
// (then it is missed, and i may be taken for a droplet).
template <int D> bool Solver<D>::droplet(std::size_t i) const {
  std::array<Real, D> xi;
  for (int d = 0; d < D; ++d)
    xi[d] = ps_.pos[d][i];
  IndexRange rows[CellGrid<D>::rows];
  const int nr = grid_.neighbour_rows_of_point(xi, rows);
  const bool mirror = D == 3 && grid_.has_symmetry_plane();
  int near = 0;
  for (int sweep = 0; sweep < (mirror ? 2 : 1); ++sweep)
    for (int r = 0; r < nr; ++r)
      for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
        if ((j == i && sweep == 0) || ps_.kind[j] == static_cast<std::uint8_t>(Kind::ghost))
          continue;
        Real r2 = 0;
        for (int d = 0; d < D; ++d) {
          const Real xj = sweep == 1 && d == 1 ? Real(2) * grid_.symmetry_plane() - ps_.pos[d][j]
                                               : ps_.pos[d][j];
          r2 += (xj - xi[d]) * (xj - xi[d]);
        }
        if (r2 < kernel_.support2 && ++near >= droplet_neighbours_)
          return false;
      }
  return true;
}

// Blow-up detection at the end of a step: a non-finite value, |rho/rho0 - 1| above
// numerics.blowup_density or a speed above numerics.blowup_speed c0 in a fluid-like particle. The
// store goes back to the step's start (the last good state, kept by both integrators) and the
// error names the first offending particle in store order.
template <int D> void Solver<D>::check_step(double t_start) {
  const std::size_t n = ps_.size();
  const double vmax = case_.blowup_speed * phy_.c0, dev = case_.blowup_density;
  const Real v2max = Real(vmax * vmax), rlo = Real(phy_.rho0 * (1 - dev)),
             rhi = Real(phy_.rho0 * (1 + dev));
  // 0: sound; 1: only its density is out of the band; 2: a speed or non-finite value.
  auto verdict = [&](std::size_t i) {
    if (ps_.kind[i] == static_cast<std::uint8_t>(Kind::ghost))
      return 0;
    Real u2 = 0;
    bool finite = std::isfinite(ps_.rho[i]);
    for (int d = 0; d < D; ++d) {
      u2 += ps_.vel[d][i] * ps_.vel[d][i];
      finite = finite && std::isfinite(ps_.pos[d][i]);
    }
    if (!(finite && u2 < v2max))
      return 2;
    return ps_.rho[i] > rlo && ps_.rho[i] < rhi ? 0 : 1;
  };
  std::size_t bad = n;
#pragma omp parallel for schedule(static) reduction(min : bad)
  for (std::size_t i = 0; i < n; ++i)
    if (verdict(i) != 0)
      bad = std::min(bad, i);
  if (bad == n)
    return;
  // A droplet, a fluid-like particle with under droplet_neighbours_ fluid-like particles within
  // its support (spray: 1/32 of a full support or less), is not the water blowing up: its density
  // follows mostly the ghosts it leaves (a particle running up past the top of a wall, or leaving
  // a wall, decompresses), and its pressure acts on no water. When that density leaves the band,
  // it is set back to rho0 (a droplet at the ambient pressure) and counted; a speed or
  // non-finite value is still a blow-up, as is a particle with water around it.
  std::size_t first_bad = n;
  for (std::size_t i = bad; i < n && first_bad == n; ++i) {
    const int v = verdict(i);
    if (v == 1 && droplet(i)) {
      ps_.rho[i] = Real(phy_.rho0);
      ++droplets_;
    } else if (v != 0) {
      first_bad = i;
    }
  }
  if (first_bad == n)
    return;
  const std::size_t i = first_bad;
  std::ostringstream os;
  os << blowup_at(i);
  double u2 = 0;
  for (int d = 0; d < D; ++d)
    u2 += double(ps_.vel[d][i]) * ps_.vel[d][i];
  if (!std::isfinite(ps_.rho[i]) || !std::isfinite(u2) || !std::isfinite(ps_.pos[0][i]))
    os << "a non-finite value";
  else if (!(u2 < double(v2max)))
    os << "speed " << std::sqrt(u2) << " m/s >= " << case_.blowup_speed
       << " c0 (numerics.blowup_speed)";
  else
    os << "density " << ps_.rho[i] << " kg/m^3, |rho/rho0 - 1| >= " << dev
       << " (numerics.blowup_density)";
    // Back to the start of the step.
#pragma omp parallel for schedule(static)
  for (std::size_t k = 0; k < n; ++k) {
    for (int d = 0; d < D; ++d) {
      ps_.pos[d][k] = ps_.pos0[d][k];
      ps_.vel[d][k] = ps_.vel0[d][k];
    }
    ps_.rho[k] = ps_.rho0[k];
  }
  t_ = t_start; // not t_ - dt: (t + dt) - dt need not give t back
  --step_;
  throw BlowUpError(os.str());
}

template <int D> double Solver<D>::advance(double dt_max) {
  refresh();
  evaluate(true, t_);
  check_finite();
  double dt = std::min(stable_dt(), dt_max);
  const double t_start = t_;
  if (integrator_ == Integrator::rk4)
    step_rk4(dt);
  else
    step_symplectic(dt);
  dt_ = dt;
  t_ += dt;
  ++step_;
  if (feat_.hull_guard)
    guard_hull();
  if (feat_.symmetry_plane) {
    // A particle that stepped across the symmetry plane is reflected back (its image would
    // have taken its place).
    const Real y0 = grid_.symmetry_plane();
    const std::size_t n = ps_.size();
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i)
      if (ps_.pos[1][i] < y0 && ps_.kind[i] != static_cast<std::uint8_t>(Kind::ghost)) {
        ps_.pos[1][i] = Real(2) * y0 - ps_.pos[1][i];
        ps_.vel[1][i] = -ps_.vel[1][i];
      }
  }
  if (feat_.wall_guard)
    guard_walls();
  check_step(t_start);
  if (ob_ && ob_->apply(ps_, t_))
    ps_.set_layout(ps_.layout()); // particles came or went: resize the work fields
  if (feat_.splash_removal)
    remove_splashes();
  return dt;
}

// Classical 4th-order Runge-Kutta on (r, u, rho); the rates at the step start are in place.
// Ghost positions are multiplied by fluid_weight = 0 and stay fixed.
template <int D> void Solver<D>::step_rk4(double dt) {
  const std::size_t n = ps_.size();
  const Real h2 = Real(0.5 * dt), h1 = Real(dt), h6 = Real(dt / 6.0);
  auto &P = ps_;
  // stage 1: save y0, sum = k1, y = y0 + dt/2 k1
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const Real w = P.fluid_weight[i];
    for (int d = 0; d < D; ++d) {
      P.pos0[d][i] = P.pos[d][i];
      P.vel0[d][i] = P.vel[d][i];
      P.pos_sum[d][i] = P.vel[d][i] * w;
      P.vel_sum[d][i] = P.acc[d][i];
      P.pos[d][i] += h2 * P.vel[d][i] * w;
      P.vel[d][i] += h2 * P.acc[d][i];
    }
    P.rho0[i] = P.rho[i];
    P.rho_sum[i] = P.drho[i];
    P.rho[i] += h2 * P.drho[i];
  }
  for (int stage = 2; stage <= 4; ++stage) {
    evaluate(false, t_ + (stage == 4 ? dt : 0.5 * dt));
    const Real c = stage == 4 ? Real(1) : Real(2); // weight in the sum
    const Real a = stage == 2 ? h2 : h1;           // y = y0 + a k
#pragma omp parallel for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const Real w = P.fluid_weight[i];
      for (int d = 0; d < D; ++d) {
        const Real kx = P.vel[d][i] * w, ku = P.acc[d][i];
        if (stage < 4) {
          P.pos_sum[d][i] += c * kx;
          P.vel_sum[d][i] += c * ku;
          P.pos[d][i] = P.pos0[d][i] + a * kx;
          P.vel[d][i] = P.vel0[d][i] + a * ku;
        } else {
          P.pos[d][i] = P.pos0[d][i] + h6 * (P.pos_sum[d][i] + kx);
          P.vel[d][i] = P.vel0[d][i] + h6 * (P.vel_sum[d][i] + ku);
        }
      }
      if (stage < 4) {
        P.rho_sum[i] += c * P.drho[i];
        P.rho[i] = P.rho0[i] + a * P.drho[i];
      } else {
        P.rho[i] = P.rho0[i] + h6 * (P.rho_sum[i] + P.drho[i]);
      }
    }
  }
}

// Two-stage symplectic (position Verlet) scheme, as in DualSPHysics:
//   predictor  u* = u + dt/2 a,  rho* = rho + dt/2 drho,  r* = r + dt/2 u
//   corrector  u' = u + dt a*,   rho' = rho + dt drho*,   r' = r* + dt/2 u'
template <int D> void Solver<D>::step_symplectic(double dt) {
  const std::size_t n = ps_.size();
  const Real h2 = Real(0.5 * dt), h1 = Real(dt);
  auto &P = ps_;
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const Real w = P.fluid_weight[i];
    for (int d = 0; d < D; ++d) {
      P.pos0[d][i] = P.pos[d][i];
      P.vel0[d][i] = P.vel[d][i];
      P.pos[d][i] += h2 * P.vel[d][i] * w;
      P.vel[d][i] += h2 * P.acc[d][i];
    }
    P.rho0[i] = P.rho[i];
    P.rho[i] += h2 * P.drho[i];
  }
  evaluate(false, t_ + 0.5 * dt);
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const Real w = P.fluid_weight[i];
    for (int d = 0; d < D; ++d) {
      P.vel[d][i] = P.vel0[d][i] + h1 * P.acc[d][i];
      P.pos[d][i] += h2 * P.vel[d][i] * w;
    }
    P.rho[i] = P.rho0[i] + h1 * P.drho[i];
  }
}

template <int D> std::uint64_t Solver<D>::count_pairs() const {
  std::uint64_t total = 0;
  const Real s2 = kernel_.support2;
  const std::ptrdiff_t nc = static_cast<std::ptrdiff_t>(grid_.cell_count());
#pragma omp parallel for schedule(dynamic, 8) reduction(+ : total)
  for (std::ptrdiff_t c = 0; c < nc; ++c) {
    const IndexRange cr = grid_.cell(static_cast<std::size_t>(c));
    IndexRange rows[CellGrid<D>::rows];
    const int nr = grid_.neighbour_rows(static_cast<std::size_t>(c), rows);
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (ps_.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
        continue;
      for (int r = 0; r < nr; ++r)
        for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
          Real r2 = 0;
          for (int d = 0; d < D; ++d) {
            const Real e = ps_.pos[d][j] - ps_.pos[d][i];
            r2 += e * e;
          }
          total += r2 < s2;
        }
    }
  }
  return total;
}

template class Solver<2>;
template class Solver<3>;

} // namespace sph
