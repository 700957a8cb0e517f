// The numerical tank around a hull: signed distances of the lattice sites near the hull (CGAL
// AABB tree, inside/outside by ray parity), fluid removed from inside the hull and moved out to
// dx/2 from it, fixed ghost particles inside to the depth of the kernel support, and the checks
// (lattice volume and area, kernel sum near the hull). CGAL stays in this file and in
// hull_repair.cpp.
#include <CGAL/AABB_face_graph_triangle_primitive.h>
#include <CGAL/AABB_traits.h>
#include <CGAL/AABB_tree.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/compute_normal.h>
#include <CGAL/Side_of_triangle_mesh.h>
#include <CGAL/Surface_mesh.h>

#include <omp.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <limits>
#include <optional>

#include "geom/hull.hpp"
#include "sph/kernel.hpp"

namespace geom {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<K::Point_3>;
using Side = CGAL::Side_of_triangle_mesh<Mesh, K>;
using Tree = Side::AABB_tree;
namespace PMP = CGAL::Polygon_mesh_processing;

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

/// Signed distance to the hull surface (negative inside) with the closest point and its face.
struct Distance {
  double s;
  K::Point_3 closest;
  Mesh::Face_index face;
};

struct HullQuery {
  Mesh mesh;
  Tree tree;
  std::optional<Side> side;

  explicit HullQuery(const TriMesh &m) {
    std::vector<Mesh::Vertex_index> v;
    v.reserve(m.vertices.size());
    for (const Point3 &p : m.vertices)
      v.push_back(mesh.add_vertex(K::Point_3(p[0], p[1], p[2])));
    for (const auto &f : m.faces)
      if (mesh.add_face(v[f[0]], v[f[1]], v[f[2]]) == Mesh::null_face())
        throw MeshError("the placed hull surface is not a manifold mesh");
    tree.insert(faces(mesh).first, faces(mesh).second, mesh);
    tree.build();
    tree.accelerate_distance_queries();
    side.emplace(tree);
  }

  Distance at(const K::Point_3 &p) const {
    const auto [cp, f] = tree.closest_point_and_primitive(p);
    const double d = std::sqrt(CGAL::squared_distance(p, cp));
    const bool in = (*side)(p) == CGAL::ON_BOUNDED_SIDE;
    return {in ? -d : d, cp, f};
  }
};

double gravity_norm(const sph::Case &c) {
  return std::hypot(c.gravity[0], c.gravity[1], c.gravity[2]);
}

} // namespace

sph::ParticleStore<3> fill_hull_scene(const sph::Case &c, const Hull &hull, HullSceneReport *report,
                                      const Progress &progress) {
  auto say = [&](const char *stage, double f) {
    if (progress)
      progress(stage, f);
  };
  if (!c.tank)
    throw sph::CaseError(c.file.string() + ": geometry.hull: needs a [geometry.tank]");
  const sph::TankSpec &tank = *c.tank;
  const double dx = c.dx, hh = c.h_over_dx * dx, support = 2 * hh, half = 0.5 * dx;
  const double rho0 = c.density, g = gravity_norm(c), c0 = sph::sound_speed(c);
  const double vol = dx * dx * dx;
  const std::uint8_t hull_body = static_cast<std::uint8_t>(2 + c.obstacles.size());
  HullSceneReport rep;
  rep.water_level = -1e300;
  if (c.open_boundary)
    rep.water_level = c.open_boundary->water_level;
  else
    for (const auto &b : c.fluid)
      rep.water_level = std::max(rep.water_level, b.max[2]);
  const double level = rep.water_level;
  rep.half_factor = tank.symmetry_min_y ? 2.0 : 1.0;

  // Where the hull is: it must sit inside the tank, clear of the bottom and the buffers.
  Point3 bmin{1e300, 1e300, 1e300}, bmax{-1e300, -1e300, -1e300};
  for (const Point3 &p : hull.mesh.vertices)
    for (int d = 0; d < 3; ++d) {
      bmin[d] = std::min(bmin[d], p[d]);
      bmax[d] = std::max(bmax[d], p[d]);
    }
  const std::string where = c.file.string() + ": geometry.hull: the placed hull ";
  const double x_lo = tank.min[0] + (c.open_boundary ? c.open_boundary->inflow_length : 0.0);
  const double x_hi = tank.max[0] - (c.open_boundary ? c.open_boundary->outflow_length : 0.0);
  if (bmin[0] < x_lo + support || bmax[0] > x_hi - support)
    throw sph::CaseError(where + "spans x = [" + fmt(bmin[0]) + ", " + fmt(bmax[0]) +
                         "] m, which must lie at least 2h = " + fmt(support) +
                         " m inside the tank and clear of the buffers, x = [" + fmt(x_lo) + ", " +
                         fmt(x_hi) + "] m");
  if (bmin[2] < tank.min[2] + support)
    throw sph::CaseError(where + "reaches down to z = " + fmt(bmin[2]) +
                         " m, closer than 2h to the tank bottom z = " + fmt(tank.min[2]) + " m");
  if (bmax[1] > tank.max[1] - support || (!tank.symmetry_min_y && bmin[1] < tank.min[1] + support))
    throw sph::CaseError(where + "spans y = [" + fmt(bmin[1]) + ", " + fmt(bmax[1]) +
                         "] m, which must lie at least 2h inside the tank's side walls");
  if (tank.symmetry_min_y && !(bmin[1] < tank.min[1] && bmax[1] > tank.min[1]))
    throw sph::CaseError(where + "does not straddle the symmetry plane y = " + fmt(tank.min[1]) +
                         " m");
  // The half ship: its centreplane is the symmetry plane, else the mirror image is another hull.
  if (tank.symmetry_min_y && c.hull &&
      std::abs(c.hull->fp_position[1] - tank.min[1]) > 1e-9 * std::max(1.0, c.hull->lpp))
    throw sph::CaseError(c.file.string() +
                         ": geometry.hull.fp_position: y = " + fmt(c.hull->fp_position[1]) +
                         " m puts the centreplane off the symmetry plane y = " + fmt(tank.min[1]) +
                         " m (geometry.tank.symmetry_min_y)");

  say("tank", 0);
  sph::ParticleStore<3> ps = fill_box_scene<3>(c, &rep.box);
  say("tank", 1);

  // The lattice of fill_box_scene: sites at tank.min + (k + 1/2) dx. The block of sites around
  // the hull (within 2h + dx of its bounding box, inside the tank).
  const HullQuery q = [&] {
    try {
      return HullQuery(hull.mesh);
    } catch (const MeshError &e) {
      throw MeshError((c.hull ? c.hull->file.string() : c.file.string()) + ": " + e.what());
    }
  }();
  std::array<long, 3> a{}, b{};
  for (int d = 0; d < 3; ++d) {
    const long n = std::lround(std::ceil((tank.max[d] - tank.min[d]) / dx - 1e-9));
    a[d] = std::clamp(long(std::floor((bmin[d] - support - dx - tank.min[d]) / dx)), 0L, n);
    b[d] = std::clamp(long(std::ceil((bmax[d] + support + dx - tank.min[d]) / dx)), 0L, n);
  }
  const long nx = b[0] - a[0], ny = b[1] - a[1], nz = b[2] - a[2];
  auto site = [&](long i, long j, long k) {
    return Point3{tank.min[0] + (double(a[0] + i) + 0.5) * dx,
                  tank.min[1] + (double(a[1] + j) + 0.5) * dx,
                  tank.min[2] + (double(a[2] + k) + 0.5) * dx};
  };
  auto cell = [&](long i, long j, long k) { return std::size_t((k * ny + j) * nx + i); };
  std::vector<float> sd(std::size_t(nx * ny * nz));

  // Signed distance of every site, row by row along x. A site at distance d > 2h vouches for
  // the next floor((d - 2h)/dx) sites of its row: same side, distance still > 2h (no query).
  std::atomic<long> rows_done{0};
  std::size_t queried = 0;
#pragma omp parallel for schedule(dynamic, 4) reduction(+ : queried)
  for (long r = 0; r < ny * nz; ++r) {
    const long j = r % ny, k = r / ny;
    long i = 0;
    while (i < nx) {
      const Point3 p = site(i, j, k);
      const Distance dist = q.at(K::Point_3(p[0], p[1], p[2]));
      ++queried;
      sd[cell(i, j, k)] = float(dist.s);
      const double d = std::abs(dist.s);
      long skip = d > support ? long((d - support) / dx) : 0;
      for (long s = 1; s <= skip && i + s < nx; ++s)
        sd[cell(i + s, j, k)] = float(std::copysign(d - double(s) * dx, dist.s));
      i += skip + 1;
    }
    const long done = ++rows_done;
    if (omp_get_thread_num() == 0)
      say("hull sites", double(done) / double(ny * nz));
  }
  say("hull sites", 1);
  rep.sites_queried = queried;
  rep.sites_block = sd.size();

  auto hydrostatic = [&](const Point3 &x) {
    double top = -1e300;
    for (const auto &blk : c.fluid)
      if (x[0] >= blk.min[0] && x[0] <= blk.max[0] && x[1] >= blk.min[1] && x[1] <= blk.max[1])
        top = std::max(top, blk.max[2]);
    if (c.open_boundary)
      top = std::max(top, c.open_boundary->water_level);
    return top > x[2] ? rho0 * g * (top - x[2]) : 0.0;
  };
  // The site block index of a particle at a lattice site (-1: outside the block).
  auto site_of = [&](std::size_t p) -> long {
    long id[3];
    for (int d = 0; d < 3; ++d) {
      const double x = ps.pos[d][p];
      id[d] = long(std::floor((x - tank.min[d]) / dx)) - a[d];
      const double centre = tank.min[d] + (double(id[d] + a[d]) + 0.5) * dx;
      if (id[d] < 0 ||
          id[d] >= (d == 0   ? nx
                    : d == 1 ? ny
                             : nz) ||
          std::abs(x - centre) > 1e-3 * dx)
        return -1;
    }
    return long(cell(id[0], id[1], id[2]));
  };

  // Fluid and buffer particles inside the hull go; fluid closer than dx/2 is moved out to dx/2
  // along the direction from its closest hull point.
  const std::size_t n0 = ps.size();
  std::vector<std::uint8_t> keep(n0, 1);
  std::vector<std::size_t> band;
  double min_dist = std::numeric_limits<double>::infinity();
  for (std::size_t p = 0; p < n0; ++p) {
    if (ps.kind[p] == std::uint8_t(sph::Kind::ghost))
      continue;
    const Point3 x{ps.pos[0][p], ps.pos[1][p], ps.pos[2][p]};
    if (x[0] < bmin[0] - support || x[0] > bmax[0] + support || x[1] > bmax[1] + support ||
        x[2] < bmin[2] - support || x[2] > bmax[2] + support)
      continue;
    const long s_id = site_of(p);
    const double s =
        s_id >= 0 ? double(sd[std::size_t(s_id)]) : q.at(K::Point_3(x[0], x[1], x[2])).s;
    if (s < 0) {
      keep[p] = 0;
      ++rep.removed_inside;
    } else if (s < half * (1 - 1e-6)) {
      if (ps.kind[p] == std::uint8_t(sph::Kind::fluid))
        band.push_back(p);
      else {
        keep[p] = 0;
        ++rep.removed_inside;
      }
    } else
      min_dist = std::min(min_dist, s);
  }
  say("moving fluid out", 0.5);
  std::vector<double> moved_dist(band.size(), -1);
#pragma omp parallel for schedule(dynamic, 64)
  for (std::size_t m = 0; m < band.size(); ++m) {
    const std::size_t p = band[m];
    K::Point_3 x(ps.pos[0][p], ps.pos[1][p], ps.pos[2][p]);
    {
      // A solid part thinner than the lattice (a skeg, the stem, a thin fin at the symmetry
      // plane) has no lattice site half a spacing inside its surface behind the site: the site
      // stays where it is as a ghost, so that the solid is represented at all.
      const Distance d0 = q.at(x);
      const double dd = std::abs(d0.s);
      const K::Vector_3 n =
          dd > 1e-9 * dx ? (x - d0.closest) / dd : PMP::compute_face_normal(d0.face, q.mesh);
      // The site of the point half a spacing behind the surface; where that is the particle's
      // own site (behind an oblique face the point often lies in its own cell, and a thick solid
      // was taken for a thin one: 17 % of a sphere's near-surface sites until stop 36), the next
      // site into the solid along the normal's largest component. For a plane that site lies
      // at least dx/sqrt(3) - dx/2 > 0 deep.
      const K::Point_3 behind = d0.closest - n * half;
      const double c[3] = {behind.x(), behind.y(), behind.z()}, nn[3] = {n.x(), n.y(), n.z()};
      long id[3], own[3];
      for (int d = 0; d < 3; ++d) {
        id[d] = long(std::floor((c[d] - tank.min[d]) / dx)) - a[d];
        own[d] = long(std::floor((ps.pos[d][p] - tank.min[d]) / dx)) - a[d];
      }
      if (id[0] == own[0] && id[1] == own[1] && id[2] == own[2]) {
        int dm = 0;
        for (int d = 1; d < 3; ++d)
          if (std::abs(nn[d]) > std::abs(nn[dm]))
            dm = d;
        id[dm] += nn[dm] > 0 ? -1 : 1;
      }
      bool in_block = true;
      for (int d = 0; d < 3; ++d)
        in_block = in_block && id[d] >= 0 && id[d] < (d == 0 ? nx : d == 1 ? ny : nz);
      const bool solid_site = in_block && sd[cell(id[0], id[1], id[2])] < 0;
      if (!solid_site) {
        moved_dist[m] = -2;
        continue;
      }
    }
    for (int iter = 0; iter < 4; ++iter) {
      const Distance dist = q.at(x);
      if (dist.s >= half * (1 - 1e-4)) {
        moved_dist[m] = dist.s;
        break;
      }
      const double d = std::abs(dist.s);
      K::Vector_3 n = d > 1e-9 * dx ? (dist.s > 0 ? x - dist.closest : dist.closest - x) / d
                                    : PMP::compute_face_normal(dist.face, q.mesh);
      x = dist.closest + n * (half * (1 + 1e-3));
    }
    if (moved_dist[m] >= 0) {
      const Point3 y{x.x(), x.y(), x.z()};
      const double pr = hydrostatic(y);
      const double rho = rho0 + pr / (c0 * c0);
      for (int d = 0; d < 3; ++d)
        ps.pos[d][p] = sph::Real(y[d]);
      ps.p[p] = sph::Real(pr);
      ps.rho[p] = sph::Real(rho);
      ps.mass[p] = sph::Real(rho * vol);
    }
  }
  for (std::size_t m = 0; m < band.size(); ++m) {
    if (moved_dist[m] >= 0) {
      ++rep.moved_out;
      min_dist = std::min(min_dist, moved_dist[m]);
    } else if (moved_dist[m] == -2) {
      ps.kind[band[m]] = std::uint8_t(sph::Kind::ghost);
      ps.body[band[m]] = hull_body;
      ++rep.thin_ghosts;
    } else {
      keep[band[m]] = 0;
      ++rep.removed_close;
    }
  }
  ps.compact(keep);
  rep.min_fluid_distance = min_dist;

  say("moving fluid out", 1);
  // Fixed ghost particles at the sites inside the hull within the kernel support of its surface;
  // the lattice volume and wetted area below the water level.
  say("hull ghosts", 0.5);
  std::size_t inside_wet = 0, skin_wet = 0;
  // The hull's section below the water level in each x layer of sites: dx^2 per site, a site
  // within dx/2 of the surface weighted by its share inside (1/2 - s/dx).
  std::vector<double> section(std::size_t(nx), 0.0);
  for (long k = 0; k < nz; ++k)
    for (long j = 0; j < ny; ++j)
      for (long i = 0; i < nx; ++i) {
        const double s = sd[cell(i, j, k)];
        const Point3 x = site(i, j, k);
        const bool wet = x[2] < level;
        if (wet)
          section[std::size_t(i)] += std::clamp(0.5 - s / dx, 0.0, 1.0) * dx * dx;
        // Wetted area: the sites of the slab |s| < dx/2 about the surface, dx^2 each (a slab
        // centred on the surface has no first-order curvature bias).
        if (std::abs(s) < half && wet)
          ++skin_wet;
        if (s >= 0)
          continue;
        if (wet)
          ++inside_wet;
        const bool in_tank = x[0] > tank.min[0] && x[0] < tank.max[0] && x[1] > tank.min[1] &&
                             x[1] < tank.max[1] && x[2] > tank.min[2] && x[2] < tank.max[2];
        if (s < -support || !in_tank)
          continue;
        const double pr = hydrostatic(x);
        const double rho = rho0 + pr / (c0 * c0);
        ps.add({sph::Real(x[0]), sph::Real(x[1]), sph::Real(x[2])}, sph::Kind::ghost,
               sph::Real(rho), sph::Real(pr), sph::Real(rho * vol), hull_body);
      }
  say("hull ghosts", 1);
  // Particle ids: 0..n-1 in store order, as fill_box_scene gives them.
  for (std::size_t p = 0; p < ps.size(); ++p)
    ps.id[p] = static_cast<std::uint32_t>(p);
  ps.shrink_to_fit();
  rep.volume_lattice = rep.half_factor * double(inside_wet) * vol;
  for (long i = 0; i < nx; ++i)
    if (section[std::size_t(i)] > rep.section_max) {
      rep.section_max = section[std::size_t(i)];
      rep.section_max_x = site(i, 0, 0)[0];
    }
  rep.area_lattice = rep.half_factor * double(skin_wet) * dx * dx;
  rep.volume_mesh = volume_below(hull.mesh, level);
  rep.area_mesh = area_below(hull.mesh, level);
  for (std::size_t p = 0; p < ps.size(); ++p) {
    switch (sph::Kind(ps.kind[p])) {
    case sph::Kind::fluid: ++rep.fluid; break;
    case sph::Kind::inflow: ++rep.inflow; break;
    case sph::Kind::outflow: ++rep.outflow; break;
    case sph::Kind::side: ++rep.side; break;
    case sph::Kind::ghost: ++(ps.body[p] == hull_body ? rep.ghost_hull : rep.ghost_tank); break;
    }
  }

  // Kernel sum sum_j W_ij V_j for the fluid near the hull and away from the free surface, over
  // fluid, buffer and ghost particles and their mirror images across a symmetry plane.
  say("kernel check", 0.5);
  {
    const sph::WendlandC2<3> W(hh);
    Point3 lo, hi;
    for (int d = 0; d < 3; ++d) {
      lo[d] = tank.min[d] + double(a[d]) * dx - support;
      hi[d] = tank.min[d] + double(b[d]) * dx + support;
    }
    std::array<long, 3> nc;
    for (int d = 0; d < 3; ++d)
      nc[d] = std::max(1L, long(std::ceil((hi[d] - lo[d]) / support)));
    struct Src {
      float x, y, z, v;
    };
    std::vector<Src> src;
    std::vector<std::size_t> cand;
    for (std::size_t p = 0; p < ps.size(); ++p) {
      const Point3 x{ps.pos[0][p], ps.pos[1][p], ps.pos[2][p]};
      if (x[0] < lo[0] || x[0] >= hi[0] || x[1] < lo[1] || x[1] >= hi[1] || x[2] < lo[2] ||
          x[2] >= hi[2])
        continue;
      const float v = ps.mass[p] / ps.rho[p];
      src.push_back({float(x[0]), float(x[1]), float(x[2]), v});
      if (tank.symmetry_min_y && x[1] - tank.min[1] < support)
        src.push_back({float(x[0]), float(2 * tank.min[1] - x[1]), float(x[2]), v});
      if (ps.kind[p] != std::uint8_t(sph::Kind::fluid) || x[2] > level - support)
        continue;
      const long s_id = [&] {
        long id[3];
        for (int d = 0; d < 3; ++d) {
          id[d] = long(std::floor((x[d] - tank.min[d]) / dx)) - a[d];
          if (id[d] < 0 || id[d] >= (d == 0 ? nx : d == 1 ? ny : nz))
            return -1L;
        }
        return long(cell(id[0], id[1], id[2]));
      }();
      if (s_id >= 0 && sd[std::size_t(s_id)] < support + dx)
        cand.push_back(p);
    }
    auto cell_of = [&](float x, float y, float z) {
      const long i = std::clamp(long((x - lo[0]) / support), 0L, nc[0] - 1);
      const long j = std::clamp(long((y - lo[1]) / support), 0L, nc[1] - 1);
      const long k = std::clamp(long((z - lo[2]) / support), 0L, nc[2] - 1);
      return std::size_t((k * nc[1] + j) * nc[0] + i);
    };
    const std::size_t ncell = std::size_t(nc[0] * nc[1] * nc[2]);
    std::vector<std::size_t> start(ncell + 1, 0);
    for (const Src &s : src)
      ++start[cell_of(s.x, s.y, s.z) + 1];
    for (std::size_t i = 0; i < ncell; ++i)
      start[i + 1] += start[i];
    std::vector<Src> sorted(src.size());
    {
      std::vector<std::size_t> fill(start.begin(), start.end() - 1);
      for (const Src &s : src)
        sorted[fill[cell_of(s.x, s.y, s.z)]++] = s;
    }
    std::vector<double> sum(cand.size(), 0);
#pragma omp parallel for schedule(dynamic, 256)
    for (std::size_t m = 0; m < cand.size(); ++m) {
      const std::size_t p = cand[m];
      const float x = ps.pos[0][p], y = ps.pos[1][p], z = ps.pos[2][p];
      const long ci = std::clamp(long((x - lo[0]) / support), 0L, nc[0] - 1);
      const long cj = std::clamp(long((y - lo[1]) / support), 0L, nc[1] - 1);
      const long ck = std::clamp(long((z - lo[2]) / support), 0L, nc[2] - 1);
      double acc = 0;
      for (long k = std::max(0L, ck - 1); k <= std::min(nc[2] - 1, ck + 1); ++k)
        for (long j = std::max(0L, cj - 1); j <= std::min(nc[1] - 1, cj + 1); ++j)
          for (long i = std::max(0L, ci - 1); i <= std::min(nc[0] - 1, ci + 1); ++i) {
            const std::size_t cc = std::size_t((k * nc[1] + j) * nc[0] + i);
            for (std::size_t e = start[cc]; e < start[cc + 1]; ++e) {
              const Src &s = sorted[e];
              const float rx = x - s.x, ry = y - s.y, rz = z - s.z;
              acc += double(W.W(rx * rx + ry * ry + rz * rz)) * s.v;
            }
          }
      sum[m] = acc;
    }
    rep.kernel_checked = cand.size();
    rep.kernel_min = cand.empty() ? 0 : 1e300;
    double total = 0;
    for (std::size_t m = 0; m < cand.size(); ++m) {
      total += sum[m];
      rep.kernel_below += sum[m] < rep.kernel_threshold;
      if (sum[m] < rep.kernel_min) {
        rep.kernel_min = sum[m];
        rep.kernel_min_at = {ps.pos[0][cand[m]], ps.pos[1][cand[m]], ps.pos[2][cand[m]]};
      }
    }
    rep.kernel_mean = cand.empty() ? 0 : total / double(cand.size());
  }
  say("kernel check", 1);
  rep.distance.origin = site(0, 0, 0);
  rep.distance.spacing = dx;
  rep.distance.n = {nx, ny, nz};
  rep.distance.body = hull_body;
  rep.distance.exact_within = support;
  rep.distance.phi = std::move(sd);
  if (report)
    *report = std::move(rep);
  return ps;
}

} // namespace geom
