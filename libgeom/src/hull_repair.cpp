// Mesh checks and safe repairs with CGAL's Polygon_mesh_processing. CGAL stays in this file and
// in hull_scene.cpp.
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/connected_components.h>
#include <CGAL/Polygon_mesh_processing/measure.h>
#include <CGAL/Polygon_mesh_processing/orient_polygon_soup.h>
#include <CGAL/Polygon_mesh_processing/orientation.h>
#include <CGAL/Polygon_mesh_processing/polygon_soup_to_polygon_mesh.h>
#include <CGAL/Polygon_mesh_processing/repair.h>
#include <CGAL/Polygon_mesh_processing/repair_degeneracies.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Polygon_mesh_processing/stitch_borders.h>
#include <CGAL/Polygon_mesh_processing/triangulate_hole.h>
#include <CGAL/Surface_mesh.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <unordered_map>

#include "geom/hull.hpp"

namespace geom {

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Mesh = CGAL::Surface_mesh<K::Point_3>;
namespace PMP = CGAL::Polygon_mesh_processing;
using Face = std::array<std::uint32_t, 3>;

std::string at(const Point3 &p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.6g, %.6g, %.6g)", p[0], p[1], p[2]);
  return buf;
}

std::uint64_t edge_key(std::uint32_t a, std::uint32_t b) {
  return (std::uint64_t(std::min(a, b)) << 32) | std::max(a, b);
}

} // namespace

TriMesh check_and_repair(const TriMesh &in, const RepairOptions &opt, const std::string &file,
                         MeshCheck *report) {
  MeshCheck r;
  r.input_vertices = in.vertices.size();
  r.input_faces = in.faces.size();
  auto fail = [&](const std::string &defect) { throw MeshError(file + ": " + defect); };
  if (in.faces.empty())
    fail("not a mesh: no triangles");
  // A soup from anywhere (not only read_mesh): indices in range, coordinates finite (NaN breaks
  // the ordering of the weld map and CGAL's predicates).
  for (std::size_t f = 0; f < in.faces.size(); ++f)
    for (std::uint32_t k : in.faces[f])
      if (k >= in.vertices.size())
        fail("face " + std::to_string(f) + " refers to vertex " + std::to_string(k) + " of " +
             std::to_string(in.vertices.size()));
  for (std::size_t v = 0; v < in.vertices.size(); ++v)
    for (double x : in.vertices[v])
      if (!std::isfinite(x))
        fail("vertex " + std::to_string(v) + " has a non-finite coordinate");

  // 1. Weld coincident vertices (exact coordinates: STL repeats each vertex per face).
  std::map<Point3, std::uint32_t> index;
  std::vector<Point3> pts;
  std::vector<std::uint32_t> remap(in.vertices.size());
  for (std::size_t i = 0; i < in.vertices.size(); ++i) {
    const auto [it, added] = index.emplace(in.vertices[i], static_cast<std::uint32_t>(pts.size()));
    if (added)
      pts.push_back(in.vertices[i]);
    remap[i] = it->second;
  }
  r.welded_vertices = in.vertices.size() - pts.size();

  // 2. Collapsed faces (a repeated vertex after welding) and duplicate faces are dropped;
  //    zero-area faces with three distinct vertices are counted and removed on the mesh below.
  std::vector<Face> faces;
  std::size_t zero_area = 0;
  {
    std::set<std::array<std::uint32_t, 3>> seen;
    for (const Face &f0 : in.faces) {
      const Face f{remap[f0[0]], remap[f0[1]], remap[f0[2]]};
      if (f[0] == f[1] || f[1] == f[2] || f[0] == f[2]) {
        ++r.degenerate_faces;
        continue;
      }
      Face key = f;
      std::sort(key.begin(), key.end());
      if (!seen.insert(key).second) {
        ++r.duplicate_faces;
        continue;
      }
      const auto P = [&](std::uint32_t v) { return K::Point_3(pts[v][0], pts[v][1], pts[v][2]); };
      if (CGAL::collinear(P(f[0]), P(f[1]), P(f[2])))
        ++zero_area;
      faces.push_back(f);
    }
  }
  if (faces.empty())
    fail("not a mesh: every triangle is degenerate");

  // 3. Non-manifold edges (more than two faces): not repairable.
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> edge_faces;
  edge_faces.reserve(2 * faces.size());
  for (std::size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      edge_faces[edge_key(faces[f][k], faces[f][(k + 1) % 3])].push_back(
          static_cast<std::uint32_t>(f));
  Point3 first_nm{};
  for (const auto &[key, fs] : edge_faces)
    if (fs.size() > 2) {
      if (r.non_manifold_edges++ == 0)
        first_nm = pts[key >> 32];
    }
  if (r.non_manifold_edges)
    fail("non-manifold: " + std::to_string(r.non_manifold_edges) +
         " edges are shared by more than two faces (one at " + at(first_nm) +
         "); a hull must be a single closed surface");

  // 4. Orientation: neighbours across an edge must run it in opposite directions. Faces are
  //    flipped relative to a seed face per component; the smaller set counts as flipped.
  {
    auto runs = [&](const Face &f, std::uint32_t a, std::uint32_t b) {
      for (int k = 0; k < 3; ++k)
        if (f[k] == a && f[(k + 1) % 3] == b)
          return true;
      return false;
    };
    std::vector<int> flip(faces.size(), -1);
    bool orientable = true;
    Point3 first_flip{};
    for (std::size_t s = 0; s < faces.size(); ++s) {
      if (flip[s] >= 0)
        continue;
      std::vector<std::uint32_t> comp{static_cast<std::uint32_t>(s)}, stack{comp};
      flip[s] = 0;
      while (!stack.empty()) {
        const std::uint32_t f = stack.back();
        stack.pop_back();
        for (int k = 0; k < 3; ++k) {
          const std::uint32_t a = faces[f][k], b = faces[f][(k + 1) % 3];
          for (std::uint32_t g : edge_faces[edge_key(a, b)]) {
            if (g == f)
              continue;
            // g is consistent with f when it runs b -> a.
            const int want = flip[f] ^ (runs(faces[g], a, b) ? 1 : 0);
            if (flip[g] < 0) {
              flip[g] = want;
              comp.push_back(g);
              stack.push_back(g);
            } else if (flip[g] != want)
              orientable = false;
          }
        }
      }
      std::size_t n1 = 0;
      for (std::uint32_t f : comp)
        n1 += flip[f] == 1;
      const bool minority = n1 <= comp.size() - n1;
      for (std::uint32_t f : comp)
        if ((flip[f] == 1) == minority && r.flipped_faces++ == 0)
          first_flip = pts[faces[f][0]];
    }
    if (!orientable)
      fail("non-orientable surface: its faces cannot all be oriented consistently");
    if (r.flipped_faces)
      fail("inconsistent orientation: " + std::to_string(r.flipped_faces) +
           " faces are flipped against their neighbours (one at " + at(first_flip) +
           "); export the mesh with consistent normals");
  }

  // 5. The mesh; vertices where several fans of faces meet are split.
  std::vector<K::Point_3> points;
  points.reserve(pts.size());
  for (const Point3 &p : pts)
    points.emplace_back(p[0], p[1], p[2]);
  std::vector<std::vector<std::size_t>> polys;
  polys.reserve(faces.size());
  for (const Face &f : faces)
    polys.push_back({f[0], f[1], f[2]});
  if (!PMP::is_polygon_soup_a_polygon_mesh(polys)) {
    const std::size_t before = points.size();
    PMP::orient_polygon_soup(points, polys);
    r.non_manifold_vertices = points.size() - before;
  }
  Mesh mesh;
  PMP::polygon_soup_to_polygon_mesh(points, polys, mesh);
  if (zero_area) {
    if (!PMP::remove_degenerate_faces(mesh))
      fail("degenerate faces: " + std::to_string(zero_area) +
           " faces of zero area could not be removed");
    mesh.collect_garbage();
    r.degenerate_faces += zero_area;
  }

  // 6. Open edges: stitch coincident borders, cap the deck, fill small holes.
  for (auto h : halfedges(mesh))
    r.border_edges += is_border(h, mesh);
  if (r.border_edges) {
    r.stitched_edges = PMP::stitch_borders(mesh);
    mesh.collect_garbage();
    std::vector<Mesh::Halfedge_index> cycles;
    PMP::extract_boundary_cycles(mesh, std::back_inserter(cycles));
    auto cycle_of = [&](Mesh::Halfedge_index h0) {
      std::vector<Mesh::Halfedge_index> c;
      auto h = h0;
      do {
        c.push_back(h);
        h = mesh.next(h);
      } while (h != h0);
      return c;
    };
    // The deck: the border cycle with the highest lowest point.
    std::ptrdiff_t deck = -1;
    if (opt.cap_deck) {
      double best = -1e300;
      for (std::size_t k = 0; k < cycles.size(); ++k) {
        double lo = 1e300;
        for (auto h : cycle_of(cycles[k]))
          lo = std::min(lo, mesh.point(mesh.target(h)).z());
        if (lo > best) {
          best = lo;
          deck = static_cast<std::ptrdiff_t>(k);
        }
      }
    }
    std::size_t too_big = 0, largest = 0, open_left = 0;
    Point3 big_at{};
    for (std::size_t k = 0; k < cycles.size(); ++k) {
      const auto c = cycle_of(cycles[k]);
      if (static_cast<std::ptrdiff_t>(k) == deck) {
        std::vector<Point3> poly;
        std::vector<Mesh::Vertex_index> vs;
        for (auto h : c) { // border halfedges in order: the cap runs the same way
          const auto &p = mesh.point(mesh.source(h));
          poly.push_back({p.x(), p.y(), p.z()});
          vs.push_back(mesh.source(h));
        }
        const auto tris = triangulate_xy(poly);
        if (tris.empty())
          fail("cannot cap the deck: its open edge seen from above is not a simple polygon");
        for (const auto &t : tris)
          if (mesh.add_face(vs[t[0]], vs[t[1]], vs[t[2]]) == Mesh::null_face())
            fail("cannot cap the deck: the cap does not fit the open edge");
        r.deck_capped = true;
        r.deck_cap_faces = tris.size();
      } else if (c.size() <= opt.max_hole_edges) {
        std::vector<Mesh::Face_index> added;
        PMP::triangulate_hole(mesh, cycles[k], std::back_inserter(added));
        ++r.holes_filled;
        r.hole_fill_faces += added.size();
      } else {
        ++too_big;
        open_left += c.size();
        if (c.size() > largest) {
          largest = c.size();
          const auto &p = mesh.point(mesh.target(c.front()));
          big_at = {p.x(), p.y(), p.z()};
        }
      }
    }
    if (too_big)
      fail("not closed: " + std::to_string(open_left) + " open edges in " +
           std::to_string(too_big) + (too_big == 1 ? " hole" : " holes") +
           " too large to fill (the largest has " + std::to_string(largest) + " edges, at " +
           at(big_at) + "; geometry.hull.max_hole_edges = " + std::to_string(opt.max_hole_edges) +
           (opt.cap_deck ? ")" : "; an open deck is closed with geometry.hull.cap_deck = true)"));
  }
  if (!CGAL::is_closed(mesh))
    fail("not closed after the repairs");

  // 7. Self-intersections: not repairable.
  std::vector<std::pair<Mesh::Face_index, Mesh::Face_index>> pairs;
  PMP::self_intersections(CGAL::faces(mesh), mesh, std::back_inserter(pairs));
  r.self_intersections = pairs.size();
  if (!pairs.empty()) {
    const auto &p = mesh.point(mesh.target(mesh.halfedge(pairs.front().first)));
    fail("self-intersecting: " + std::to_string(pairs.size()) +
         " pairs of faces intersect (one at " + at({p.x(), p.y(), p.z()}) + ")");
  }

  // 8. Outward normals, part by part: each closed part (the hull, a rudder or a bulb exported on
  // its own) is a solid, turned outward if its signed volume is negative. PMP::is_outward_oriented
  // looks only at the part that holds the extreme vertex, so a second part could stay inward;
  // PMP::orient_to_bound_a_volume, which would make a nested part a cavity, crashed (SIGSEGV in
  // volume_connected_components) on a fuzzed box with a vertex moved by 1e-37.
  mesh.collect_garbage(); // the repairs above leave removed elements; faces indexed 0..n-1
  auto fcc = mesh.add_property_map<Mesh::Face_index, std::size_t>("f:cc", 0).first;
  r.components = PMP::connected_components(mesh, fcc);
  std::vector<double> part_volume(r.components, 0.0); // by the divergence theorem
  for (auto f : CGAL::faces(mesh)) {
    std::array<K::Vector_3, 3> p;
    int k = 0;
    for (auto u : vertices_around_face(mesh.halfedge(f), mesh))
      if (k < 3)
        p[k++] = mesh.point(u) - CGAL::ORIGIN;
    part_volume[fcc[f]] += CGAL::scalar_product(p[0], CGAL::cross_product(p[1], p[2])) / 6.0;
  }
  for (std::size_t c = 0; c < r.components; ++c) {
    if (!(part_volume[c] < 0))
      continue;
    std::vector<Mesh::Face_index> part;
    for (auto f : CGAL::faces(mesh))
      if (fcc[f] == c)
        part.push_back(f);
    PMP::reverse_face_orientations(part, mesh);
    ++r.reoriented_components;
  }
  r.reoriented = r.reoriented_components > 0;
  r.volume = PMP::volume(mesh);
  r.area = PMP::area(mesh);
  if (!(r.volume > 0))
    fail("encloses no volume");

  TriMesh out;
  std::vector<std::uint32_t> vid(mesh.number_of_vertices() + mesh.number_of_removed_vertices());
  for (auto v : vertices(mesh)) {
    vid[v.idx()] = static_cast<std::uint32_t>(out.vertices.size());
    const auto &p = mesh.point(v);
    out.vertices.push_back({p.x(), p.y(), p.z()});
  }
  for (auto f : CGAL::faces(mesh)) {
    Face t{};
    int k = 0;
    for (auto v : vertices_around_face(mesh.halfedge(f), mesh))
      if (k < 3)
        t[k++] = vid[v.idx()];
    if (k != 3)
      fail("a face is not a triangle after the repairs");
    out.faces.push_back(t);
  }
  r.vertices = out.vertices.size();
  r.faces = out.faces.size();
  if (report)
    *report = r;
  return out;
}

} // namespace geom
