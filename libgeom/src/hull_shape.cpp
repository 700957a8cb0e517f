// Hull attitude, side extrusion, polygon caps and waterline measures: plain C++ on TriMesh.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>
#include <set>

#include "geom/hull.hpp"

namespace geom {

namespace {

Point3 sub(const Point3 &a, const Point3 &b) {
  return {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
}
Point3 cross(const Point3 &a, const Point3 &b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
double norm(const Point3 &a) {
  return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}

/// The part of triangle (a, b, c) with z <= level (Sutherland-Hodgman against one plane).
std::vector<Point3> clip_below(const Point3 &a, const Point3 &b, const Point3 &c, double level) {
  const Point3 t[3] = {a, b, c};
  std::vector<Point3> out;
  for (int i = 0; i < 3; ++i) {
    const Point3 &p = t[i], &q = t[(i + 1) % 3];
    const bool pin = p[2] <= level, qin = q[2] <= level;
    if (pin)
      out.push_back(p);
    if (pin != qin) {
      const double s = (level - p[2]) / (q[2] - p[2]);
      out.push_back({p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]), level});
    }
  }
  return out;
}

/// Calls f(p0, p1, p2) for the fan triangles of the part of each face below the level.
template <class F> void for_each_part_below(const TriMesh &m, double level, F &&f) {
  for (const auto &t : m.faces) {
    const auto poly = clip_below(m.vertices[t[0]], m.vertices[t[1]], m.vertices[t[2]], level);
    for (std::size_t k = 1; k + 1 < poly.size(); ++k)
      f(poly[0], poly[k], poly[k + 1]);
  }
}

double cross_xy(const Point3 &o, const Point3 &a, const Point3 &b) {
  return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0]);
}

std::string fmt(double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

} // namespace

std::vector<std::string> MeshCheck::lines() const {
  auto n = [](std::size_t v) { return std::to_string(v); };
  std::vector<std::string> l;
  l.push_back("read: " + n(input_vertices) + " vertices, " + n(input_faces) + " triangles");
  l.push_back("vertices welded: " + n(welded_vertices) + " coincident copies merged");
  l.push_back("degenerate faces: " + n(degenerate_faces) + " removed");
  l.push_back("duplicate faces: " + n(duplicate_faces) + " removed");
  l.push_back("non-manifold edges: " + n(non_manifold_edges));
  l.push_back("non-manifold vertices: " + n(non_manifold_vertices) +
              (non_manifold_vertices ? " (split)" : ""));
  l.push_back("orientation: " +
              (flipped_faces ? n(flipped_faces) + " faces flipped" : std::string("consistent")));
  if (border_edges == 0)
    l.push_back("open edges: 0 (closed)");
  else
    l.push_back("open edges: " + n(border_edges) + " found; " + n(stitched_edges) +
                " pairs stitched, " + n(holes_filled) + " holes filled (" + n(hole_fill_faces) +
                " faces)" +
                (deck_capped ? ", deck capped (" + n(deck_cap_faces) + " faces)" : std::string()));
  l.push_back("self-intersections: " + n(self_intersections));
  l.push_back(std::string("normals: ") +
              (!reoriented      ? std::string("outward")
               : components > 1 ? n(reoriented_components) + " of " + n(components) +
                                      " parts pointed inward, re-oriented outward"
                                : std::string("pointed inward, re-oriented outward")));
  l.push_back("components: " + n(components));
  l.push_back("closed mesh: " + n(vertices) + " vertices, " + n(faces) + " triangles, volume " +
              fmt(volume) + " m^3, area " + fmt(area) + " m^2");
  return l;
}

Point3 ship_to_tank(const sph::HullSpec &h, const Point3 &s) {
  const double th = h.trim_deg * std::numbers::pi / 180.0;
  const Point3 pv = h.pivot ? *h.pivot : Point3{0.5 * h.lpp, 0.0, 0.0};
  // Trim about the pivot, bow (+x in ship axes) down for th > 0.
  const double ddx = s[0] - pv[0], ddz = s[2] - pv[2];
  const double x = pv[0] + ddx * std::cos(th) + ddz * std::sin(th);
  const double z = pv[2] - ddx * std::sin(th) + ddz * std::cos(th) - h.sinkage;
  // Turn 180 degrees about z and move the FP on the waterline to fp_position.
  return {h.fp_position[0] - (x - h.lpp), h.fp_position[1] - s[1], h.fp_position[2] + z};
}

void place_in_tank(TriMesh &m, const sph::HullSpec &h) {
  for (Point3 &p : m.vertices)
    p = ship_to_tank(h, p);
}

std::vector<std::array<std::uint32_t, 3>> triangulate_xy(const std::vector<Point3> &poly) {
  const std::size_t n = poly.size();
  std::vector<std::array<std::uint32_t, 3>> tris;
  if (n < 3)
    return tris;
  double area2 = 0, scale = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Point3 &a = poly[i], &b = poly[(i + 1) % n];
    area2 += a[0] * b[1] - b[0] * a[1];
    scale = std::max({scale, std::abs(a[0] - poly[0][0]), std::abs(a[1] - poly[0][1])});
  }
  const bool ccw = area2 > 0;
  const double eps = 1e-14 * scale * scale;
  std::vector<std::uint32_t> idx(n);
  for (std::size_t i = 0; i < n; ++i)
    idx[i] = static_cast<std::uint32_t>(ccw ? i : n - 1 - i); // work counter-clockwise
  auto inside = [&](const Point3 &p, const Point3 &a, const Point3 &b, const Point3 &c) {
    return cross_xy(a, b, p) >= -eps && cross_xy(b, c, p) >= -eps && cross_xy(c, a, p) >= -eps;
  };
  std::size_t i = 0, misses = 0;
  while (idx.size() > 3) {
    const std::size_t m = idx.size();
    const std::uint32_t ia = idx[(i + m - 1) % m], ib = idx[i % m], ic = idx[(i + 1) % m];
    const Point3 &a = poly[ia], &b = poly[ib], &c = poly[ic];
    const double cr = cross_xy(a, b, c);
    bool ear = false, drop = false;
    if (std::abs(cr) <= eps) {
      // b lies on the segment ac: drop it without a (zero-area) triangle.
      drop = (b[0] - a[0]) * (c[0] - b[0]) + (b[1] - a[1]) * (c[1] - b[1]) >= 0;
    } else if (cr > 0) {
      ear = true;
      for (std::uint32_t j : idx)
        if (j != ia && j != ib && j != ic && inside(poly[j], a, b, c)) {
          ear = false;
          break;
        }
    }
    if (ear || drop) {
      if (ear)
        tris.push_back(ccw ? std::array<std::uint32_t, 3>{ia, ib, ic}
                           : std::array<std::uint32_t, 3>{ic, ib, ia});
      idx.erase(idx.begin() + static_cast<std::ptrdiff_t>(i % m));
      misses = 0;
      if (i >= idx.size())
        i = 0;
    } else {
      i = (i + 1) % m;
      if (++misses > m)
        return {}; // no ear: not a simple polygon
    }
  }
  const Point3 &a = poly[idx[0]], &b = poly[idx[1]], &c = poly[idx[2]];
  if (std::abs(cross_xy(a, b, c)) > eps)
    tris.push_back(ccw ? std::array<std::uint32_t, 3>{idx[0], idx[1], idx[2]}
                       : std::array<std::uint32_t, 3>{idx[2], idx[1], idx[0]});
  return tris;
}

void extrude_sides(TriMesh &m, double top, const std::string &file, ExtrusionReport *report) {
  const std::size_t nf = m.faces.size();
  std::vector<char> up(nf, 0);
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::size_t> face_of; // directed edge
  std::size_t seed = nf;
  double seed_z = -1e300;
  for (std::size_t f = 0; f < nf; ++f) {
    const auto &t = m.faces[f];
    const Point3 nrm =
        cross(sub(m.vertices[t[1]], m.vertices[t[0]]), sub(m.vertices[t[2]], m.vertices[t[0]]));
    const double len = norm(nrm);
    up[f] = len > 0 && nrm[2] > 0.5 * len;
    const double zc = (m.vertices[t[0]][2] + m.vertices[t[1]][2] + m.vertices[t[2]][2]) / 3;
    if (zc > seed_z) {
      seed_z = zc;
      seed = f;
    }
    for (int k = 0; k < 3; ++k)
      face_of[{t[k], t[(k + 1) % 3]}] = f;
  }
  if (seed == nf || !up[seed])
    throw MeshError(file + ": cannot extrude the sides: no deck (the highest face does not face "
                           "upwards)");
  // The deck: upward faces connected to the highest one.
  std::vector<char> deck(nf, 0);
  std::vector<std::size_t> stack{seed};
  deck[seed] = 1;
  while (!stack.empty()) {
    const std::size_t f = stack.back();
    stack.pop_back();
    const auto &t = m.faces[f];
    for (int k = 0; k < 3; ++k) {
      const auto it = face_of.find({t[(k + 1) % 3], t[k]});
      if (it != face_of.end() && up[it->second] && !deck[it->second]) {
        deck[it->second] = 1;
        stack.push_back(it->second);
      }
    }
  }
  // Its edge: the deck's directed edges whose twin face is not deck.
  std::map<std::uint32_t, std::uint32_t> next;
  for (std::size_t f = 0; f < nf; ++f) {
    if (!deck[f])
      continue;
    const auto &t = m.faces[f];
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = t[k], b = t[(k + 1) % 3];
      const auto it = face_of.find({b, a});
      if (it == face_of.end())
        throw MeshError(file + ": cannot extrude the sides: the mesh is open at the deck");
      if (!deck[it->second] && !next.emplace(a, b).second)
        throw MeshError(file + ": cannot extrude the sides: the deck edge is not one simple loop "
                               "(it passes a vertex twice)");
    }
  }
  std::vector<std::uint32_t> loop;
  if (!next.empty()) {
    std::uint32_t v = next.begin()->first;
    do {
      loop.push_back(v);
      const auto it = next.find(v);
      if (it == next.end() || loop.size() > next.size())
        throw MeshError(file + ": cannot extrude the sides: the deck edge is not one closed loop");
      v = it->second;
    } while (v != loop.front());
  }
  if (loop.size() < 3 || loop.size() != next.size())
    throw MeshError(file + ": cannot extrude the sides: the deck edge is not one simple loop (" +
                    std::to_string(next.size()) + " edges, a loop of " +
                    std::to_string(loop.size()) + ")");
  ExtrusionReport r;
  r.edge_min_z = 1e300;
  r.edge_max_z = -1e300;
  for (std::uint32_t v : loop) {
    r.edge_min_z = std::min(r.edge_min_z, m.vertices[v][2]);
    r.edge_max_z = std::max(r.edge_max_z, m.vertices[v][2]);
  }
  double mesh_top = -1e300;
  for (std::size_t f = 0; f < nf; ++f)
    for (std::uint32_t v : m.faces[f])
      mesh_top = std::max(mesh_top, m.vertices[v][2]);
  if (!(top > mesh_top))
    throw MeshError(file + ": geometry.hull.extrude_to = " + fmt(top) +
                    " m is not above the top of the placed hull, z = " + fmt(mesh_top) + " m");
  // Walls from each deck-edge edge a -> b up to the lid, then the lid (counter-clockwise from
  // above, as the deck was).
  std::vector<std::array<std::uint32_t, 3>> faces;
  faces.reserve(nf + 3 * loop.size());
  for (std::size_t f = 0; f < nf; ++f)
    if (!deck[f])
      faces.push_back(m.faces[f]);
  const auto base = static_cast<std::uint32_t>(m.vertices.size());
  std::vector<Point3> lid;
  for (std::uint32_t v : loop) {
    lid.push_back({m.vertices[v][0], m.vertices[v][1], top});
    m.vertices.push_back(lid.back());
  }
  const std::size_t nl = loop.size();
  for (std::size_t i = 0; i < nl; ++i) {
    const std::uint32_t a = loop[i], b = loop[(i + 1) % nl];
    const std::uint32_t ta = base + static_cast<std::uint32_t>(i),
                        tb = base + static_cast<std::uint32_t>((i + 1) % nl);
    faces.push_back({a, b, tb});
    faces.push_back({a, tb, ta});
  }
  const auto caps = triangulate_xy(lid);
  if (caps.empty())
    throw MeshError(file + ": cannot extrude the sides: the deck edge seen from above is not a "
                           "simple polygon");
  for (const auto &t : caps)
    faces.push_back({base + t[0], base + t[1], base + t[2]});
  for (std::size_t f = 0; f < nf; ++f)
    r.deck_faces += deck[f] != 0;
  r.edge_points = nl;
  r.top = top;
  m.faces = std::move(faces);
  // Drop the vertices only the deck used.
  std::vector<std::uint32_t> used(m.vertices.size(), UINT32_MAX);
  std::vector<Point3> verts;
  for (auto &t : m.faces)
    for (auto &v : t) {
      if (used[v] == UINT32_MAX) {
        used[v] = static_cast<std::uint32_t>(verts.size());
        verts.push_back(m.vertices[v]);
      }
      v = used[v];
    }
  m.vertices = std::move(verts);
  if (report)
    *report = r;
}

SchijfLimits schijf_limits(double blockage) {
  const double m = std::clamp(blockage, 0.0, 1.0), theta = std::asin(1 - m);
  return {std::pow(2 * std::sin(theta / 3), 1.5),
          std::pow(2 * std::sin((std::numbers::pi - theta) / 3), 1.5)};
}

double volume_below(const TriMesh &m, double level) {
  double v = 0;
  for_each_part_below(m, level, [&](const Point3 &a, const Point3 &b, const Point3 &c) {
    const double nz2 = cross(sub(b, a), sub(c, a))[2]; // 2 n_z dA
    v += 0.5 * nz2 * ((a[2] + b[2] + c[2]) / 3 - level);
  });
  return v;
}

double area_below(const TriMesh &m, double level) {
  double s = 0;
  for_each_part_below(m, level, [&](const Point3 &a, const Point3 &b, const Point3 &c) {
    s += 0.5 * norm(cross(sub(b, a), sub(c, a)));
  });
  return s;
}

Hull prepare_hull(const sph::Case &c) {
  if (!c.hull)
    throw MeshError(c.file.string() + ": the case has no [geometry.hull]");
  const sph::HullSpec &hs = *c.hull;
  const std::string name = hs.file.string();
  Hull h;
  const TriMesh soup = read_mesh(hs.file, hs.scale);
  RepairOptions opt;
  opt.max_hole_edges = static_cast<std::size_t>(hs.max_hole_edges);
  opt.cap_deck = hs.cap_deck;
  h.mesh = check_and_repair(soup, opt, name, &h.check);
  place_in_tank(h.mesh, hs);
  if (hs.extrude_to) {
    extrude_sides(h.mesh, *hs.extrude_to, name, &h.extrusion);
    h.extruded = true;
  }
  return h;
}

} // namespace geom
