// Hull meshes for kcs-prep: import (assimp), checks and safe repairs (CGAL), the rigid attitude of
// the paper's Section 3.2 (trim about a pivot, sinkage, bow towards the inflow), the vertical
// extrusion of the sides above the deck, and the lattice fill of the numerical tank around the
// hull (fluid outside, fixed ghost particles inside to the depth of the kernel support).
//
// This header holds no CGAL or assimp type: both stay inside libgeom's hull_*.cpp files.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "geom/box_scene.hpp"
#include "sph/case.hpp"
#include "sph/particles.hpp"
#include "sph/solid_distance.hpp"

namespace geom {

using Point3 = std::array<double, 3>;

/// An indexed triangle mesh (plain arrays; the CGAL meshes live only inside the .cpp files).
struct TriMesh {
  std::vector<Point3> vertices;
  std::vector<std::array<std::uint32_t, 3>> faces;
};

/// A mesh that cannot be read or repaired; what() reads "<file>: <defect>".
class MeshError : public std::runtime_error {
public:
  using std::runtime_error::runtime_error;
};

/// Reads any mesh assimp reads (STL ascii/binary, OBJ, PLY, ...), triangulated, coordinates
/// multiplied by `scale`. Vertices are not welded here (STL repeats them per face).
TriMesh read_mesh(const std::filesystem::path &file, double scale);

/// What the checks found and what the repairs did, with counts.
struct MeshCheck {
  std::size_t input_vertices = 0, input_faces = 0;
  std::size_t welded_vertices = 0;       // coincident vertex copies merged
  std::size_t degenerate_faces = 0;      // collapsed or zero-area faces removed
  std::size_t duplicate_faces = 0;       // faces repeating the three vertices of another
  std::size_t non_manifold_edges = 0;    // edges of more than two faces
  std::size_t non_manifold_vertices = 0; // vertices whose faces form several fans (split)
  std::size_t flipped_faces = 0;         // faces oriented against their neighbours
  std::size_t border_edges = 0;          // open edges found (before stitching and filling)
  std::size_t stitched_edges = 0;        // border edge pairs stitched together
  std::size_t holes_filled = 0, hole_fill_faces = 0;
  bool deck_capped = false;
  std::size_t deck_cap_faces = 0;
  std::size_t self_intersections = 0;    // pairs of intersecting faces
  bool reoriented = false;               // some part's faces turned to point outward
  std::size_t reoriented_components = 0; // the parts turned
  std::size_t components = 0;
  std::size_t vertices = 0, faces = 0; // after the repairs
  double volume = 0, area = 0;         // of the closed mesh [m^3], [m^2]
  /// The report in plain words, one line per check.
  std::vector<std::string> lines() const;
};

struct RepairOptions {
  std::size_t max_hole_edges = 16; // holes with at most this many border edges are filled
  bool cap_deck = false;           // close the highest open border (an open deck) flat in xy
};

/// Checks a triangle soup and makes the safe repairs (weld, remove degenerate faces, stitch,
/// fill small holes, cap the deck, turn outward). Throws MeshError("<file>: <defect>") for an
/// empty mesh, non-manifold edges, inconsistently oriented (flipped) faces, a non-orientable
/// surface, holes larger than max_hole_edges and self-intersections.
TriMesh check_and_repair(const TriMesh &soup, const RepairOptions &options, const std::string &file,
                         MeshCheck *report);

// ---- attitude, extrusion, measures (hull_shape.cpp: plain C++) -------------------------------

/// Ship axes -> tank axes, with HullSpec's conventions: trim by trim_deg about the pivot in the
/// x-z plane (positive bow down: the FP side goes down), sinkage (down), then the hull is turned
/// 180 degrees about z (x -> -x, y -> -y: a rotation, so the bow faces the inflow at min x) and
/// the FP on the design waterline, (lpp, 0, 0), is moved to fp_position.
Point3 ship_to_tank(const sph::HullSpec &hull, const Point3 &ship);

/// Applies ship_to_tank to every vertex (a rigid motion: the orientation is kept).
void place_in_tank(TriMesh &mesh, const sph::HullSpec &hull);

struct ExtrusionReport {
  std::size_t deck_faces = 0;  // faces of the deck removed
  std::size_t edge_points = 0; // vertices on the deck edge, each extruded upwards
  double edge_min_z = 0, edge_max_z = 0;
  double top = 0; // z of the lid
};

/// Extrudes the hull sides vertically above the deck: the deck (the connected upward-facing
/// faces, normal z > 0.5, around the highest face) is removed, each deck-edge vertex gets a copy
/// at z = top joined to it by vertical walls, and a flat lid closes the top. The mesh must be
/// closed and outward. Throws MeshError when top is not above the deck edge or the deck edge is
/// not one simple loop.
void extrude_sides(TriMesh &mesh, double top, const std::string &file, ExtrusionReport *report);

/// Ear-clipping triangulation of a simple polygon in its xy projection; the triangles keep the
/// winding of the input order. Returns an empty list when the polygon is not simple.
std::vector<std::array<std::uint32_t, 3>> triangulate_xy(const std::vector<Point3> &polygon);

/// Volume of a closed outward mesh below z = level: the divergence theorem with F = (0, 0, z -
/// level), V = integral over the surface below the level of (z - level) n_z dA.
double volume_below(const TriMesh &mesh, double level);
/// Area of the surface below z = level (the wetted area at that waterline).
double area_below(const TriMesh &mesh, double level);

/// The blockage of a channel of section A by a body of section S (m = S / A) in Schijf's
/// one-dimensional theory: no steady flow past the body for depth Froude numbers U / sqrt(g h)
/// between the two limits, the roots of 1 - m = (3/2) F^(2/3) - F^2 / 2 (a lower one below 1,
/// an upper one above): F = (2 sin(theta / 3))^(3/2) with theta = asin(1 - m) and pi - asin(1 - m).
struct SchijfLimits {
  double lower = 1, upper = 1;
};
SchijfLimits schijf_limits(double blockage);

/// Writes a legacy ASCII VTK POLYDATA file (ParaView), atomically (temporary name, rename).
void write_vtk(const std::filesystem::path &file, const TriMesh &mesh, const std::string &title);

/// The hull of a case, ready for the fill: read, checked and repaired, placed in the tank and
/// extruded (when extrude_to is set). Throws MeshError naming the file and the defect.
struct Hull {
  TriMesh mesh; // tank axes, closed, outward
  MeshCheck check;
  bool extruded = false;
  ExtrusionReport extrusion;
};
Hull prepare_hull(const sph::Case &c);

// ---- the tank around the hull (hull_scene.cpp: CGAL AABB tree) -------------------------------

struct HullSceneReport {
  FillReport box; // the tank, its walls and buffers (fill_box_scene)
  std::size_t fluid = 0, inflow = 0, outflow = 0, side = 0, ghost_tank = 0, ghost_hull = 0;
  std::size_t removed_inside = 0; // fluid/buffer sites inside the hull
  std::size_t moved_out = 0;      // fluid sites closer than dx/2, moved out to dx/2
  std::size_t removed_close = 0;  // ... that could not be moved (concave corners), removed
  std::size_t thin_ghosts = 0;    // ... next to a solid part thinner than dx: made ghosts
  std::size_t sites_queried = 0;  // lattice sites that needed a distance query
  std::size_t sites_block = 0;    // ... of the block of sites around the hull
  double water_level = 0;
  double half_factor = 1; // 2 for a half ship on a symmetry plane: full-hull figures
  // Whole hull below the water level: from the mesh, and from the lattice (sites inside times
  // dx^3; sites within dx/2 of the surface times dx^2 for the area), times half_factor.
  double volume_mesh = 0, area_mesh = 0, volume_lattice = 0, area_lattice = 0;
  // The largest section of the hull in the tank below the water level (the half hull's in a
  // half tank), from the lattice sites (a site within dx/2 of the surface by its share inside),
  // and the x of its layer: the blockage of the tank's section.
  double section_max = 0, section_max_x = 0;
  double min_fluid_distance = 0; // smallest distance of a fluid particle to the hull [m]
  // Kernel sum sum_j W_ij V_j over fluid, buffer and ghost particles (with the mirror images
  // across a symmetry plane) for the fluid particles within 2h + dx of the hull and more than 2h
  // below the water level.
  std::size_t kernel_checked = 0, kernel_below = 0; // below kernel_threshold
  double kernel_threshold = 0.98, kernel_min = 0, kernel_mean = 0;
  Point3 kernel_min_at{};
  // The signed distance of the block's lattice sites (exact within 2h of the surface): the hull's
  // wall guard in the solver (kcs-prep writes it as DIR/hull_distance.h5).
  sph::SolidDistance distance;
};

/// (stage, fraction done in [0, 1])
using Progress = std::function<void(const char *stage, double fraction)>;

/// The particles of a case with a hull: fill_box_scene's tank, walls, fluid and buffers, less
/// the sites inside the hull or closer than dx/2 to it (those outside are moved out to dx/2),
/// plus fixed ghost particles (body 2 + number of obstacles) at the lattice sites inside the hull
/// within the kernel support 2h of its surface, with hydrostatic pressure and EOS density.
sph::ParticleStore<3> fill_hull_scene(const sph::Case &c, const Hull &hull, HullSceneReport *report,
                                      const Progress &progress = {});

} // namespace geom
