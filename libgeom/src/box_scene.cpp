#include "geom/box_scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

namespace geom {

using sph::Case;
using sph::Kind;
using sph::ParticleStore;
using sph::Real;

namespace {

template <int D> bool inside(const sph::Vec3d &lo, const sph::Vec3d &hi, const double *x) {
  for (int d = 0; d < D; ++d)
    if (!(x[d] > lo[d] && x[d] < hi[d]))
      return false;
  return true;
}

/// Top of fluid block b above horizontal position x (with its surface perturbation).
template <int D> double block_top(const sph::FluidBlockSpec &b, const double *x) {
  double top = b.max[D - 1];
  if (b.surface_amplitude > 0 && b.surface_wavelength > 0) {
    const double k = 2 * std::numbers::pi / b.surface_wavelength;
    top += b.surface_amplitude * std::cos(k * (x[0] - b.min[0]));
  }
  return top;
}

/// Distance of x from the axis of a cylinder obstacle (in the x-vertical plane).
template <int D> double cylinder_distance(const sph::ObstacleSpec &o, const double *x) {
  const double ex = x[0] - 0.5 * (o.min[0] + o.max[0]);
  const double ez = x[D - 1] - 0.5 * (o.min[D - 1] + o.max[D - 1]);
  return std::hypot(ex, ez);
}

/// Fluid sites within dx/2 of a curved solid's surface are pushed out to dx/2 along its normal
/// (as next to the hull): a site nearer would sit on top of the wall's first ghost layer.
template <int D>
void push_off_cylinders(const Case &c, double dx, double *x, std::array<Real, D> &xr) {
  for (const sph::ObstacleSpec &o : c.obstacles) {
    if (o.shape != sph::ObstacleShape::cylinder)
      continue;
    if constexpr (D == 3)
      if (!(x[1] > o.min[1] && x[1] < o.max[1]))
        continue;
    const double radius = 0.5 * (o.max[0] - o.min[0]), r = cylinder_distance<D>(o, x);
    if (r >= radius + 0.5 * dx || r < radius || !(r > 0))
      continue;
    const double s = (radius + 0.5 * dx) / r;
    const double cx = 0.5 * (o.min[0] + o.max[0]), cz = 0.5 * (o.min[D - 1] + o.max[D - 1]);
    x[0] = cx + s * (x[0] - cx);
    x[D - 1] = cz + s * (x[D - 1] - cz);
    xr[0] = Real(x[0]);
    xr[D - 1] = Real(x[D - 1]);
  }
}

} // namespace

template <int D> ParticleStore<D> fill_box_scene(const Case &c, FillReport *report) {
  const double dx = c.dx, h = c.h_over_dx * dx, c0 = sph::sound_speed(c);
  const double rho0 = c.density;
  double g = 0;
  for (int d = 0; d < D; ++d)
    g += c.gravity[d] * c.gravity[d];
  g = std::sqrt(g);
  const int layers = static_cast<int>(std::ceil(2 * h / dx - 1e-9));
  const double vol = std::pow(dx, D);
  const bool side_open = sph::side_open<D>(c);

  // Lattice: sites at origin + (k + 1/2) dx, aligned with the tank's inner faces.
  sph::Vec3d lo{}, hi{};
  if (c.tank) {
    lo = c.tank->min;
    hi = c.tank->max;
  } else {
    lo = c.fluid.front().min;
    hi = c.fluid.front().max;
    for (auto &b : c.fluid)
      for (int d = 0; d < D; ++d) {
        lo[d] = std::min(lo[d], b.min[d]);
        hi[d] = std::max(hi[d], b.max[d] + b.surface_amplitude * (d == D - 1));
      }
  }
  std::array<long, D> k0, k1; // site index range, walls included
  for (int d = 0; d < D; ++d) {
    const long n = std::lround(std::ceil((hi[d] - lo[d]) / dx - 1e-9));
    k0[d] = c.tank ? -layers : 0;
    k1[d] = c.tank ? n + layers : n + 1;
  }
  if (c.tank && c.tank->open_top)
    k1[D - 1] -= layers;

  // Hydrostatic pressure below the still level of the fluid block above a point.
  auto hydrostatic = [&](const double *x) {
    double level = -1e300;
    for (auto &b : c.fluid) {
      bool over = true;
      for (int d = 0; d < D - 1; ++d)
        over = over && x[d] >= b.min[d] && x[d] <= b.max[d];
      if (over)
        level = std::max(level, block_top<D>(b, x));
    }
    return level > x[D - 1] ? rho0 * g * (level - x[D - 1]) : 0.0;
  };

  ParticleStore<D> ps;
  FillReport rep;
  rep.ghost_layers = static_cast<std::size_t>(layers);
  rep.c0 = c0;
  rep.h = h;
  std::array<long, D> k = k0;
  while (true) {
    double x[D];
    for (int d = 0; d < D; ++d)
      x[d] = lo[d] + (double(k[d]) + 0.5) * dx;
    std::array<Real, D> xr;
    for (int d = 0; d < D; ++d)
      xr[d] = Real(x[d]);
    const bool in_tank = !c.tank || inside<D>(c.tank->min, c.tank->max, x);
    // Open x faces (uniform-flow tank) and a symmetry plane at y-min have no wall behind them:
    // nothing is placed beyond them (the walls of the other faces stop there too).
    const bool beyond_open_face =
        c.tank && ((c.open_boundary && (x[0] < c.tank->min[0] || x[0] > c.tank->max[0])) ||
                   (D == 3 && c.tank->symmetry_min_y && x[1] < c.tank->min[1]));
    // An open far-field side (open_boundary.side = "pressure"): the wall layers beyond the
    // y-max face are a buffer of the water the fluid blocks hold just inside the face.
    const bool side_zone = side_open && x[1] > c.tank->max[1] && x[0] >= c.tank->min[0] &&
                           x[0] <= c.tank->max[0] && x[D - 1] >= c.tank->min[D - 1];
    double xq[D]; // where the fluid blocks and the hydrostatic pressure are read
    for (int d = 0; d < D; ++d)
      xq[d] = x[d];
    if (side_zone)
      xq[1] = c.tank->max[1] - 0.5 * dx;
    int obstacle = -1;
    bool obstacle_shell = false;
    for (std::size_t o = 0; o < c.obstacles.size() && obstacle < 0; ++o) {
      const sph::ObstacleSpec &ob = c.obstacles[o];
      if (!inside<D>(ob.min, ob.max, x))
        continue;
      // Depth below the solid's surface; only the layers within the kernel support are needed.
      double depth = 1e300;
      if (ob.shape == sph::ObstacleShape::cylinder) {
        const double r = cylinder_distance<D>(ob, x);
        if (r >= 0.5 * (ob.max[0] - ob.min[0]))
          continue; // in the box, outside the circle: fluid
        depth = 0.5 * (ob.max[0] - ob.min[0]) - r;
        if constexpr (D == 3) // the end faces of the cylinder
          depth = std::min({depth, x[1] - ob.min[1], ob.max[1] - x[1]});
      } else {
        for (int d = 0; d < D; ++d)
          depth = std::min({depth, x[d] - ob.min[d], ob.max[d] - x[d]});
      }
      obstacle = static_cast<int>(o);
      obstacle_shell = depth < layers * dx;
      // A cylinder's curved wall gets rings of ghosts (below), not lattice sites.
      if (ob.shape == sph::ObstacleShape::cylinder &&
          0.5 * (ob.max[0] - ob.min[0]) - cylinder_distance<D>(ob, x) < layers * dx)
        obstacle_shell = false;
    }
    // Lattice sites above an open top (the tank height need not be a whole number of dx) are
    // air, not wall.
    const bool above_open_top = c.tank && c.tank->open_top && x[D - 1] > c.tank->max[D - 1];
    if (above_open_top || beyond_open_face) {
      // nothing
    } else if (!in_tank && !side_zone) { // tank wall
      const double p = hydrostatic(x);
      const Real rho = Real(rho0 + p / (c0 * c0));
      ps.add(xr, Kind::ghost, rho, Real(p), Real(rho * vol), 1);
      ++rep.ghost;
    } else if (obstacle >= 0) {
      if (obstacle_shell) {
        const double p = hydrostatic(x);
        const Real rho = Real(rho0 + p / (c0 * c0));
        ps.add(xr, Kind::ghost, rho, Real(p), Real(rho * vol), std::uint8_t(2 + obstacle));
        ++rep.ghost;
      }
    } else {
      bool fluid = false;
      for (auto &b : c.fluid) {
        bool in = true;
        for (int d = 0; d < D - 1; ++d)
          in = in && xq[d] > b.min[d] && xq[d] < b.max[d];
        in = in && xq[D - 1] > b.min[D - 1] && xq[D - 1] < block_top<D>(b, xq);
        fluid = fluid || in;
      }
      if (fluid) {
        push_off_cylinders<D>(c, dx, x, xr);
        const double p = hydrostatic(xq);
        const Real rho = Real(rho0 + p / (c0 * c0));
        Kind kind = side_zone ? Kind::side : Kind::fluid;
        if (c.open_boundary) { // buffers: slabs at the two x faces (paper Section 2.3)
          if (x[0] < c.tank->min[0] + c.open_boundary->inflow_length)
            kind = Kind::inflow;
          else if (x[0] > c.tank->max[0] - c.open_boundary->outflow_length)
            kind = Kind::outflow;
        }
        const std::size_t i = ps.add(xr, kind, rho, Real(p), Real(rho * vol), 0);
        if (kind == Kind::fluid)
          ++rep.fluid;
        else {
          ++(kind == Kind::inflow ? rep.inflow : kind == Kind::outflow ? rep.outflow : rep.side);
          // Buffers start with the stream's velocity at t = 0 (0 when it is ramped up).
          if (c.open_boundary->ramp_time == 0)
            ps.vel[0][i] = Real(c.open_boundary->velocity);
        }
      }
    }
    int d = 0;
    while (d < D && ++k[d] >= k1[d]) {
      k[d] = k0[d];
      ++d;
    }
    if (d == D)
      break;
  }
  // Cylinders: ghost particles on concentric rings inside the surface, ring k at R - (k + 1/2) dx
  // with round(2 pi r_k / dx) equally spaced particles (alternate rings shifted by half a
  // spacing), so that the wall the fluid sees is smooth. Lattice ghosts on a circle leave a
  // staircase whose notches let fluid particles in (measured at D/dx = 15: 2.4 wall-guard
  // reflections per step, particles within dx/4 of the surface all round).
  for (std::size_t o = 0; o < c.obstacles.size(); ++o) {
    const sph::ObstacleSpec &ob = c.obstacles[o];
    if (ob.shape != sph::ObstacleShape::cylinder)
      continue;
    const double R = 0.5 * (ob.max[0] - ob.min[0]);
    const double cx = 0.5 * (ob.min[0] + ob.max[0]), cz = 0.5 * (ob.min[D - 1] + ob.max[D - 1]);
    std::vector<double> ys{0.0};
    if constexpr (D == 3) { // the lattice's y layers inside the cylinder's span
      ys.clear();
      for (long j = k0[1]; j < k1[1]; ++j) {
        const double y = lo[1] + (double(j) + 0.5) * dx;
        if (y > ob.min[1] && y < ob.max[1])
          ys.push_back(y);
      }
    }
    for (double y : ys)
      for (int ring = 0; ring < layers; ++ring) {
        const double r = R - (ring + 0.5) * dx;
        if (!(r > 0.25 * dx))
          break;
        const long n = std::max(1L, std::lround(2 * std::numbers::pi * r / dx));
        const double area = 2 * std::numbers::pi * r * dx / double(n); // the ring's share
        const double v = D == 3 ? area * dx : area;
        for (long m = 0; m < n; ++m) {
          const double th = 2 * std::numbers::pi * (double(m) + 0.5 * (ring % 2)) / double(n);
          double x[D];
          x[0] = cx + r * std::cos(th);
          x[D - 1] = cz + r * std::sin(th);
          if constexpr (D == 3)
            x[1] = y;
          std::array<Real, D> xr;
          for (int d = 0; d < D; ++d)
            xr[d] = Real(x[d]);
          const double p = hydrostatic(x);
          const Real rho = Real(rho0 + p / (c0 * c0));
          ps.add(xr, Kind::ghost, rho, Real(p), Real(rho * v), std::uint8_t(2 + o));
          ++rep.ghost;
        }
      }
  }
  ps.shrink_to_fit();
  if (report)
    *report = rep;
  return ps;
}

template ParticleStore<2> fill_box_scene<2>(const Case &, FillReport *);
template ParticleStore<3> fill_box_scene<3>(const Case &, FillReport *);

} // namespace geom
