// Hull pipeline (issue 3): analytic shapes (box, sphere, Wigley hull) made as meshes here, the
// trim rotation on known points, the safe repairs, and bad meshes through the kcs-prep binary.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>
#include <sstream>
#include <string>

#include <sys/wait.h>

#include "geom/hull.hpp"
#include "sph/case.hpp"
#include "sph/snapshot.hpp"
#include "sph/solid_distance.hpp"

namespace fs = std::filesystem;
using geom::Point3;
using geom::TriMesh;

namespace {

constexpr double pi = std::numbers::pi;

/// A fresh folder under the system temp folder for one test.
fs::path scratch(const std::string &name) {
  const fs::path d = fs::temp_directory_path() / ("geom_tests_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_stl(const fs::path &file, const TriMesh &m) {
  std::ofstream out(file);
  out.precision(17);
  out << "solid test\n";
  for (const auto &f : m.faces) {
    out << "facet normal 0 0 0\nouter loop\n";
    for (auto v : f)
      out << "vertex " << m.vertices[v][0] << ' ' << m.vertices[v][1] << ' ' << m.vertices[v][2]
          << '\n';
    out << "endloop\nendfacet\n";
  }
  out << "endsolid test\n";
}

/// Axis-aligned box, outward faces.
TriMesh box(const Point3 &lo, const Point3 &hi) {
  TriMesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.push_back({i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]});
  m.faces = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
             {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

/// UV sphere with poles on the z axis, outward faces.
TriMesh sphere(const Point3 &c, double r, int nt = 48, int np = 96) {
  TriMesh m;
  m.vertices.push_back({c[0], c[1], c[2] + r});
  for (int i = 1; i < nt; ++i)
    for (int j = 0; j < np; ++j) {
      const double t = pi * i / nt, p = 2 * pi * j / np;
      m.vertices.push_back({c[0] + r * std::sin(t) * std::cos(p),
                            c[1] + r * std::sin(t) * std::sin(p), c[2] + r * std::cos(t)});
    }
  m.vertices.push_back({c[0], c[1], c[2] - r});
  const auto ring = [&](int i, int j) { return std::uint32_t(1 + (i - 1) * np + (j % np)); };
  const std::uint32_t south = std::uint32_t(m.vertices.size() - 1);
  for (int j = 0; j < np; ++j) {
    m.faces.push_back({0, ring(1, j), ring(1, j + 1)});
    for (int i = 1; i + 1 < nt; ++i) {
      m.faces.push_back({ring(i, j), ring(i + 1, j), ring(i + 1, j + 1)});
      m.faces.push_back({ring(i, j), ring(i + 1, j + 1), ring(i, j + 1)});
    }
    m.faces.push_back({ring(nt - 1, j), south, ring(nt - 1, j + 1)});
  }
  return m;
}

/// The Wigley hull y = (B/2)(1 - (2x/L)^2)(1 - (z/T)^2), x in [-L/2, L/2], z in [-T, 0], with
/// vertical sides above the waterline up to a flat deck at z = D; shifted by x0 in x. The
/// waterline z = 0 is a row of nodes.
TriMesh wigley(double L, double B, double T, double D, double x0, int nx = 80, int nzw = 20,
               int nzd = 6) {
  std::vector<double> zs;
  for (int k = 0; k <= nzw; ++k)
    zs.push_back(-T + T * k / nzw);
  for (int k = 1; k <= nzd; ++k)
    zs.push_back(D * k / nzd);
  const int nz = int(zs.size());
  TriMesh m;
  std::vector<std::uint32_t> port(std::size_t((nx + 1) * nz)), stbd(port.size());
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i <= nx; ++i) {
      const double x = -L / 2 + L * i / nx, z = zs[std::size_t(k)];
      const double y =
          0.5 * B * (1 - std::pow(2 * x / L, 2)) * (1 - std::pow(std::min(z, 0.0) / T, 2));
      const std::size_t id = std::size_t(k * (nx + 1) + i);
      port[id] = std::uint32_t(m.vertices.size());
      m.vertices.push_back({x + x0, y, z});
      if (i == 0 || i == nx || k == 0)
        stbd[id] = port[id]; // on the centreplane: shared
      else {
        stbd[id] = std::uint32_t(m.vertices.size());
        m.vertices.push_back({x + x0, -y, z});
      }
    }
  auto flat = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) { // in the centreplane
    return m.vertices[a][1] == 0 && m.vertices[b][1] == 0 && m.vertices[c][1] == 0;
  };
  auto tri = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c) {
    if (a != b && b != c && a != c)
      m.faces.push_back({a, b, c});
  };
  auto quad = [&](std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
    // Collapsed triangles are skipped, and the
    // diagonal is chosen so that no triangle lies in the centreplane (at the stem's foot).
    if (flat(a, b, c) || flat(a, c, d)) {
      tri(a, b, d);
      tri(b, c, d);
    } else {
      tri(a, b, c);
      tri(a, c, d);
    }
  };
  auto P = [&](int i, int k) { return port[std::size_t(k * (nx + 1) + i)]; };
  auto S = [&](int i, int k) { return stbd[std::size_t(k * (nx + 1) + i)]; };
  for (int k = 0; k + 1 < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      quad(P(i, k), P(i + 1, k), P(i + 1, k + 1), P(i, k + 1)); // port: outward +y
      quad(S(i, k), S(i, k + 1), S(i + 1, k + 1), S(i + 1, k)); // starboard: outward -y
    }
  for (int i = 0; i < nx; ++i) // deck
    quad(S(i, nz - 1), P(i, nz - 1), P(i + 1, nz - 1), S(i + 1, nz - 1));
  for (auto &f : m.faces) // the quads above run clockwise seen from outside: turn them outward
    std::swap(f[1], f[2]);
  return m;
}

double closed_volume(const TriMesh &m) {
  return geom::volume_below(m, 1e9);
}

/// A case with a hull in a half tank (symmetry plane y = 0), still water up to z = 0.
std::string hull_case(const std::string &mesh, double lpp, double dx, const Point3 &tank_max,
                      double tank_min_z, double fp_x, const std::string &extra = "") {
  std::ostringstream s;
  s << "[scene]\nname = \"hull_test\"\ndimension = 3\n"
    << "[fluid]\nexpected_velocity = 1.0\nexpected_depth = " << -tank_min_z << "\n"
    << "[geometry]\ndx = " << dx << "\n"
    << "[geometry.tank]\nmin = [0.0, 0.0, " << tank_min_z << "]\nmax = [" << tank_max[0] << ", "
    << tank_max[1] << ", " << tank_max[2] << "]\nsymmetry_min_y = true\n"
    << "[[geometry.fluid]]\nmin = [0.0, 0.0, " << tank_min_z << "]\nmax = [" << tank_max[0] << ", "
    << tank_max[1] << ", 0.0]\n"
    << "[geometry.hull]\nfile = \"" << mesh << "\"\nlpp = " << lpp << "\nfp_position = [" << fp_x
    << ", 0.0, 0.0]\n"
    << extra << "[numerics]\nt_end = 1.0\n";
  return s.str();
}

sph::Case case_in(const fs::path &dir, const std::string &text) {
  std::ofstream(dir / "case.toml") << text;
  return sph::read_case(dir / "case.toml");
}

struct PrepRun {
  int rc;
  std::string log;
};

/// Runs the built kcs-prep on a case; stdout and stderr together.
PrepRun kcs_prep(const fs::path &case_file, const fs::path &out) {
  const fs::path log = case_file.parent_path() / "log.txt";
  const std::string cmd = std::string("OMP_WAIT_POLICY=passive \"") + SPH_BINARY_DIR +
                          "/bin/kcs-prep\" \"" + case_file.string() + "\" --out \"" + out.string() +
                          "\" > \"" + log.string() + "\" 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(log);
  std::stringstream text;
  text << in.rdbuf();
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, text.str()};
}

} // namespace

// ---- attitude -------------------------------------------------------------------------------

TEST(HullAttitude, TrimAboutPivotThenTurnTowardsInflow) {
  sph::HullSpec h;
  h.lpp = 6.0;
  h.pivot = Point3{3.0, 0.0, 0.0};
  h.trim_deg = 1.0;
  h.fp_position = {2.0, 0.0, 0.0};
  const double t = pi / 180, c = std::cos(t), s = std::sin(t);
  struct Case {
    Point3 ship, tank;
  };
  // Tank x = fp_x - (x' - lpp), y = -y, z = z' with (x', z') the point trimmed about the pivot.
  const Case known[] = {
      {{3, 0, 0}, {5, 0, 0}},              // the pivot stays put
      {{6, 0, 0}, {5 - 3 * c, 0, -3 * s}}, // the FP goes down (bow down)
      {{0, 0, 0}, {5 + 3 * c, 0, 3 * s}},  // the AP goes up
      {{3, 0.2, 1}, {5 - s, -0.2, c}},     // above the pivot: moves aft... to -x
      {{4, -0.3, -0.5}, {5 - (c - 0.5 * s), 0.3, -s - 0.5 * c}},
  };
  for (const auto &k : known) {
    const Point3 p = geom::ship_to_tank(h, k.ship);
    for (int d = 0; d < 3; ++d)
      EXPECT_NEAR(p[d], k.tank[d], 1e-12) << "ship point " << k.ship[0] << " " << k.ship[1] << " "
                                          << k.ship[2] << ", component " << d;
  }
  // The bow points to -x (towards the inflow); sinkage moves everything down.
  EXPECT_LT(geom::ship_to_tank(h, {6, 0, 0})[0], geom::ship_to_tank(h, {0, 0, 0})[0]);
  h.sinkage = 0.05;
  EXPECT_NEAR(geom::ship_to_tank(h, {3, 0, 0})[2], -0.05, 1e-12);
  // A rotation: the signed volume of a tetrahedron is kept (no mirror).
  h.trim_deg = 7.0;
  const Point3 q[4] = {{1, 0, 0}, {2, 0, 0}, {1, 1, 0}, {1, 0, 1}};
  auto vol = [](const Point3 *p) {
    const Point3 a{p[1][0] - p[0][0], p[1][1] - p[0][1], p[1][2] - p[0][2]};
    const Point3 b{p[2][0] - p[0][0], p[2][1] - p[0][1], p[2][2] - p[0][2]};
    const Point3 e{p[3][0] - p[0][0], p[3][1] - p[0][1], p[3][2] - p[0][2]};
    return a[0] * (b[1] * e[2] - b[2] * e[1]) - a[1] * (b[0] * e[2] - b[2] * e[0]) +
           a[2] * (b[0] * e[1] - b[1] * e[0]);
  };
  Point3 r[4];
  for (int i = 0; i < 4; ++i)
    r[i] = geom::ship_to_tank(h, q[i]);
  EXPECT_NEAR(vol(r), vol(q), 1e-12);
}

// ---- measures and repairs -------------------------------------------------------------------

TEST(HullMeasure, BoxVolumeAndAreaBelowAPlane) {
  const TriMesh b = box({0, 0, -0.3}, {2, 1, 0.2});
  EXPECT_NEAR(closed_volume(b), 2 * 1 * 0.5, 1e-12);
  EXPECT_NEAR(geom::volume_below(b, 0.0), 2 * 1 * 0.3, 1e-12);
  EXPECT_NEAR(geom::area_below(b, 0.0), 2 * 1 + 2 * (2 + 1) * 0.3, 1e-12);
}

TEST(HullMeasure, WigleyVolumeIsFourNinthsLBT) {
  const double L = 2.0, B = 0.2, T = 0.125;
  geom::MeshCheck check;
  const TriMesh w = geom::check_and_repair(wigley(L, B, T, 0.06, 0.0), {}, "wigley", &check);
  EXPECT_EQ(check.border_edges, 0u);
  EXPECT_EQ(check.flipped_faces, 0u);
  EXPECT_FALSE(check.reoriented);
  const double exact = 4.0 / 9.0 * L * B * T;
  EXPECT_NEAR(geom::volume_below(w, 0.0) / exact, 1.0, 2e-3);
}

TEST(HullRepair, WeldsFillsASmallHoleAndTurnsOutward) {
  TriMesh b = box({0, 0, 0}, {1, 2, 3});
  // Unwelded like an STL file: three own vertices per face.
  TriMesh soup;
  for (const auto &f : b.faces) {
    const auto n = std::uint32_t(soup.vertices.size());
    for (auto v : f)
      soup.vertices.push_back(b.vertices[v]);
    soup.faces.push_back({n + 2, n + 1, n}); // every face inward
  }
  soup.faces.erase(soup.faces.begin() + 3); // a hole of three edges
  geom::MeshCheck r;
  const TriMesh m = geom::check_and_repair(soup, {}, "box.stl", &r);
  EXPECT_EQ(r.welded_vertices, 36u - 8u); // 12 faces x 3 copies of the 8 corners
  EXPECT_EQ(r.border_edges, 3u);
  EXPECT_EQ(r.holes_filled, 1u);
  EXPECT_TRUE(r.reoriented);
  EXPECT_EQ(m.faces.size(), 12u);
  EXPECT_NEAR(r.volume, 6.0, 1e-12);
  EXPECT_NEAR(closed_volume(m), 6.0, 1e-12);
}

// A mesh of two parts, the smaller one pointing inward (exported on its own, say): each part is
// a solid, turned outward on its own. PMP::is_outward_oriented looked only at the part with the
// lowest x, which let the second stay inward, subtracting its volume.
TEST(HullRepair, EveryPartIsTurnedOutward) {
  TriMesh m = box({0, 0, 0}, {1, 1, 1});
  const TriMesh small = box({2, 0, 0}, {2.5, 0.5, 0.5});
  const auto n = std::uint32_t(m.vertices.size());
  m.vertices.insert(m.vertices.end(), small.vertices.begin(), small.vertices.end());
  for (const auto &f : small.faces)
    m.faces.push_back({n + f[2], n + f[1], n + f[0]}); // inward
  geom::MeshCheck r;
  const TriMesh out = geom::check_and_repair(m, {}, "two_parts.stl", &r);
  EXPECT_EQ(r.components, 2u);
  EXPECT_EQ(r.reoriented_components, 1u);
  EXPECT_TRUE(r.reoriented);
  EXPECT_NEAR(r.volume, 1.125, 1e-12);
  EXPECT_NEAR(closed_volume(out), 1.125, 1e-12);
  const auto lines = r.lines();
  EXPECT_NE(std::find(lines.begin(), lines.end(),
                      "normals: 1 of 2 parts pointed inward, re-oriented outward"),
            lines.end());
}

TEST(HullRepair, CapsAnOpenDeck) {
  TriMesh b = box({0, 0, -1}, {4, 1, 0.5});
  b.faces.erase(b.faces.begin() + 2, b.faces.begin() + 4); // the top: a hole of 4 edges
  geom::RepairOptions opt;
  opt.max_hole_edges = 0;
  EXPECT_THROW(geom::check_and_repair(b, opt, "open.stl", nullptr), geom::MeshError);
  opt.cap_deck = true;
  geom::MeshCheck r;
  const TriMesh m = geom::check_and_repair(b, opt, "open.stl", &r);
  EXPECT_TRUE(r.deck_capped);
  EXPECT_EQ(r.deck_cap_faces, 2u);
  EXPECT_NEAR(closed_volume(m), 4 * 1 * 1.5, 1e-12);
}

TEST(HullExtrusion, WigleySidesGoUpVerticallyToTheLid) {
  const double L = 2.0, B = 0.2, T = 0.125, D = 0.06, top = 0.15;
  TriMesh w = geom::check_and_repair(wigley(L, B, T, D, 0.0), {}, "wigley", nullptr);
  const double v0 = closed_volume(w);
  geom::ExtrusionReport r;
  geom::extrude_sides(w, top, "wigley", &r);
  EXPECT_EQ(r.deck_faces, 2u * 80 - 2); // the deck strip (two triangles less at the ends)
  EXPECT_EQ(r.edge_points, 2u * 80);    // both top rows, the end points shared
  // Closed again (the repair finds nothing to do) and as much larger as the deck area times the
  // height: deck area = integral of 2 y(x, 0) dx = B (2 L / 3).
  geom::MeshCheck check;
  const TriMesh m = geom::check_and_repair(w, {}, "extruded", &check);
  EXPECT_EQ(check.border_edges, 0u);
  EXPECT_FALSE(check.reoriented);
  const double deck = B * 2 * L / 3;
  EXPECT_NEAR((closed_volume(m) - v0) / (deck * (top - D)), 1.0, 1e-3);
  double zmax = -1;
  for (const Point3 &p : m.vertices)
    zmax = std::max(zmax, p[2]);
  EXPECT_DOUBLE_EQ(zmax, top);
  EXPECT_THROW(geom::extrude_sides(w, 0.1, "wigley", nullptr), geom::MeshError); // below its top
}

// ---- the tank around a hull -----------------------------------------------------------------

TEST(HullScene, BoxOnTheLatticeGivesExactCounts) {
  // Ship axes: x [0, 0.2], y [-0.1, 0.1], z [-0.12, 0.08]; in the tank x [0.4, 0.6], every face
  // on a plane halfway between lattice sites (dx = 0.02).
  const fs::path dir = scratch("box");
  write_stl(dir / "box.stl", box({0, -0.1, -0.12}, {0.2, 0.1, 0.08}));
  const sph::Case c = case_in(dir, hull_case("box.stl", 0.2, 0.02, {1.0, 0.4, 0.2}, -0.4, 0.4));
  const geom::Hull hull = geom::prepare_hull(c);
  geom::HullSceneReport r;
  const auto ps = geom::fill_hull_scene(c, hull, &r);
  // Sites in the half box: 10 x 5 x 10; below the water 10 x 5 x 6. Ghosts: all but the 2 x 1 x
  // 2 sites deeper than 2h = 0.08 m.
  EXPECT_EQ(r.removed_inside, 300u);
  EXPECT_EQ(r.ghost_hull, 496u);
  EXPECT_EQ(r.moved_out + r.thin_ghosts + r.removed_close, 0u);
  EXPECT_EQ(r.fluid, 50u * 20 * 20 - 300);
  // The mesh went through single-precision STL coordinates.
  EXPECT_NEAR(r.volume_mesh, 0.2 * 0.2 * 0.12, 1e-9);
  EXPECT_NEAR(r.volume_lattice, 0.2 * 0.2 * 0.12, 1e-12);
  EXPECT_NEAR(r.area_mesh, 0.2 * 0.2 + 4 * 0.2 * 0.12, 1e-8);
  // The half box's section below the water, y [0, 0.1] x z [-0.12, 0], in a layer inside it.
  EXPECT_NEAR(r.section_max, 0.1 * 0.12, 1e-8); // the faces within float precision of dx/2
  EXPECT_GT(r.section_max_x, 0.4);
  EXPECT_LT(r.section_max_x, 0.6);
  EXPECT_GE(r.min_fluid_distance, 0.01 * (1 - 1e-6));
  EXPECT_GT(r.kernel_checked, 0u);
  EXPECT_GE(r.kernel_min, 0.98);
  std::size_t hull_ghosts = 0;
  for (std::size_t p = 0; p < ps.size(); ++p)
    hull_ghosts += ps.kind[p] == std::uint8_t(sph::Kind::ghost) && ps.body[p] == 2;
  EXPECT_EQ(hull_ghosts, 496u);
}

TEST(HullScene, TheCentreplaneMustBeTheSymmetryPlane) {
  // A half ship placed 0.05 m off the symmetry plane still straddles it, but its mirror image
  // would be another hull: refused, naming the key.
  const fs::path dir = scratch("offset");
  write_stl(dir / "sphere.stl", sphere({0.2, 0, 0}, 0.2));
  std::string text = hull_case("sphere.stl", 0.4, 0.02, {1.2, 0.5, 0.4}, -0.6, 0.4);
  const std::string fp = "fp_position = [0.4, 0.0, 0.0]";
  ASSERT_NE(text.find(fp), std::string::npos);
  text.replace(text.find(fp), fp.size(), "fp_position = [0.4, 0.05, 0.0]");
  const sph::Case c = case_in(dir, text);
  try {
    geom::fill_hull_scene(c, geom::prepare_hull(c), nullptr);
    ADD_FAILURE() << "no error";
  } catch (const sph::CaseError &e) {
    EXPECT_NE(std::string(e.what()).find("geometry.hull.fp_position: y = 0.05"), std::string::npos)
        << e.what();
  }
}

TEST(HullScene, AFinThinnerThanTheLatticeIsKeptAsGhosts) {
  // A fin on the centreplane 0.5 dx thick (y in [-dx/4, dx/4]): no lattice site lies inside it,
  // so the sites beside it (dx/4 from its face) stay where they are as ghosts, and the fin is
  // represented at all: 10 along x by 6 below the water.
  const double dx = 0.02;
  const fs::path dir = scratch("fin");
  write_stl(dir / "fin.stl", box({0, -0.25 * dx, -0.12}, {0.2, 0.25 * dx, 0.08}));
  const sph::Case c = case_in(dir, hull_case("fin.stl", 0.2, dx, {1.0, 0.4, 0.2}, -0.4, 0.4));
  geom::HullSceneReport r;
  const auto ps = geom::fill_hull_scene(c, geom::prepare_hull(c), &r);
  EXPECT_EQ(r.thin_ghosts, 60u);
  EXPECT_EQ(r.moved_out, 0u);
  EXPECT_EQ(r.fluid + r.removed_inside + r.removed_close + r.thin_ghosts, r.box.fluid);
}

TEST(HullScene, SphereVolumeGhostShellAndKernelSum) {
  // Sphere of radius 0.2 m centred on the waterline: half of it submerged.
  const double R = 0.2, dx = 0.02, h2 = 4 * dx;
  const fs::path dir = scratch("sphere");
  write_stl(dir / "sphere.stl", sphere({0.2, 0, 0}, R));
  const sph::Case c = case_in(dir, hull_case("sphere.stl", 0.4, dx, {1.2, 0.5, 0.4}, -0.6, 0.4));
  const geom::Hull hull = geom::prepare_hull(c);
  EXPECT_NEAR(hull.check.volume / (4.0 / 3 * pi * R * R * R), 1.0, 5e-3);
  geom::HullSceneReport r;
  geom::fill_hull_scene(c, hull, &r);
  const double half_sphere = 2.0 / 3 * pi * R * R * R;
  EXPECT_NEAR(r.volume_mesh / half_sphere, 1.0, 5e-3);
  EXPECT_NEAR(r.volume_lattice / half_sphere, 1.0, 0.02);
  EXPECT_NEAR(r.area_mesh / (2 * pi * R * R), 1.0, 5e-3);
  EXPECT_NEAR(r.area_lattice / (2 * pi * R * R), 1.0, 0.03);
  // Ghosts: the sites of the shell R - 2h < r < R in the half tank (y > 0).
  const double shell = 0.5 * 4.0 / 3 * pi * (std::pow(R, 3) - std::pow(R - h2, 3));
  EXPECT_NEAR(double(r.ghost_hull) * dx * dx * dx / shell, 1.0, 0.03);
  // Every fluid site is accounted for: kept, moved, removed or made a ghost.
  EXPECT_EQ(r.fluid + r.removed_inside + r.removed_close + r.thin_ghosts, r.box.fluid);
  // A sphere 20 dx across is nowhere thinner than the lattice: every site closer than dx/2 is
  // moved out, none is made a ghost outside the surface (stop 35's test took 17 % of them for a
  // thin solid behind an oblique face).
  EXPECT_GT(r.moved_out, 100u);
  EXPECT_EQ(r.thin_ghosts, 0u);
  EXPECT_GE(r.min_fluid_distance, 0.5 * dx * (1 - 1e-3));
  EXPECT_GT(r.kernel_checked, 500u);
  EXPECT_GE(r.kernel_min, 0.98);
  // The distance field for the solver's hull guard: at its samples within 2h of the surface, the
  // distance to the sphere (centre from the placed mesh), less the faceting of the mesh.
  const sph::SolidDistance &f = r.distance;
  ASSERT_FALSE(f.empty());
  EXPECT_EQ(f.body, 2);
  EXPECT_EQ(f.exact_within, h2);
  Point3 lo{1e9, 1e9, 1e9}, hi{-1e9, -1e9, -1e9};
  for (const Point3 &v : hull.mesh.vertices)
    for (int d = 0; d < 3; ++d) {
      lo[d] = std::min(lo[d], v[d]);
      hi[d] = std::max(hi[d], v[d]);
    }
  const Point3 ctr{0.5 * (lo[0] + hi[0]), 0.0, 0.5 * (lo[2] + hi[2])};
  double worst = 0;
  std::size_t near = 0, inside = 0;
  for (std::int64_t k = 0; k < f.n[2]; ++k)
    for (std::int64_t j = 0; j < f.n[1]; ++j)
      for (std::int64_t i = 0; i < f.n[0]; ++i) {
        const Point3 x{f.origin[0] + double(i) * f.spacing, f.origin[1] + double(j) * f.spacing,
                       f.origin[2] + double(k) * f.spacing};
        const double exact = std::hypot(x[0] - ctr[0], x[1] - ctr[1], x[2] - ctr[2]) - R;
        const double phi = f.phi[std::size_t((k * f.n[1] + j) * f.n[0] + i)];
        EXPECT_EQ(phi < 0, exact < 0) << "sign at (" << x[0] << ", " << x[1] << ", " << x[2] << ")";
        if (std::abs(exact) < h2) {
          worst = std::max(worst, std::abs(phi - exact));
          ++near;
          inside += phi < 0;
        }
      }
  std::printf("distance field: %zu samples within 2h (%zu inside), worst |phi - exact| %.3g dx\n",
              near, inside, worst / dx);
  EXPECT_GT(inside, 100u);
  EXPECT_LT(worst, 0.1 * dx);
}

TEST(HullScene, WigleyLatticeVolume) {
  const double L = 2.0, B = 0.2, T = 0.125, dx = 0.01;
  const fs::path dir = scratch("wigley");
  write_stl(dir / "wigley.stl", wigley(L, B, T, 0.06, L / 2));
  const sph::Case c = case_in(
      dir, hull_case("wigley.stl", L, dx, {2.5, 0.3, 0.2}, -0.3, 0.25, "extrude_to = 0.15\n"));
  const geom::Hull hull = geom::prepare_hull(c);
  EXPECT_TRUE(hull.extruded);
  geom::HullSceneReport r;
  geom::fill_hull_scene(c, hull, &r);
  const double exact = 4.0 / 9.0 * L * B * T;
  EXPECT_NEAR(r.volume_mesh / exact, 1.0, 2e-3);
  EXPECT_NEAR(r.volume_lattice / exact, 1.0, 0.02);
  // The half hull's midship section below the water, (B/2) (2T/3) = B T / 3, at the midship
  // (x = 0.25 + L/2) within a spacing; the lattice layers straddle it, so the largest is within
  // 2 % (a layer dx from the midship has (1 - (2 dx / L)^2) of it).
  EXPECT_NEAR(r.section_max / (B * T / 3), 1.0, 0.02);
  EXPECT_NEAR(r.section_max_x, 0.25 + L / 2, dx);
  EXPECT_GE(r.min_fluid_distance, 0.5 * dx * (1 - 1e-3));
  std::printf("wigley: kernel sum min %.4f at (%.4f, %.4f, %.4f), mean %.4f, below %zu; moved %zu, "
              "thin %zu\n",
              r.kernel_min, r.kernel_min_at[0], r.kernel_min_at[1], r.kernel_min_at[2],
              r.kernel_mean, r.kernel_below, r.moved_out, r.thin_ghosts);
  EXPECT_GE(r.kernel_min, 0.98);
}

TEST(Blockage, SchijfLimitsSolveTheCriticalFlowRelation) {
  // Schijf's limits are the roots of 1 - m = (3/2) F^(2/3) - F^2 / 2, one below 1 and one above.
  for (const double m : {0.006, 0.029, 0.058, 0.089, 0.2, 0.5}) {
    const geom::SchijfLimits lim = geom::schijf_limits(m);
    for (const double f : {lim.lower, lim.upper})
      EXPECT_NEAR(1.5 * std::cbrt(f * f) - 0.5 * f * f, 1 - m, 1e-12) << "m = " << m;
    EXPECT_LT(lim.lower, 1.0);
    EXPECT_GT(lim.upper, 1.0);
  }
  // No blockage: both at critical flow; the band widens with the blockage.
  EXPECT_NEAR(geom::schijf_limits(0).lower, 1.0, 1e-12);
  EXPECT_NEAR(geom::schijf_limits(0).upper, 1.0, 1e-12);
  EXPECT_LT(geom::schijf_limits(0.089).lower, geom::schijf_limits(0.029).lower);
  EXPECT_GT(geom::schijf_limits(0.089).upper, geom::schijf_limits(0.029).upper);
}

// ---- kcs-prep on good and bad meshes --------------------------------------------------------

TEST(KcsPrep, WritesParticlesReportAndHullPreview) {
  const fs::path dir = scratch("prep_ok");
  write_stl(dir / "sphere.stl", sphere({0.2, 0, 0}, 0.2, 24, 48));
  std::ofstream(dir / "case.toml")
      << hull_case("sphere.stl", 0.4, 0.04, {1.2, 0.5, 0.4}, -0.6, 0.4, "extrude_to = 0.3\n");
  const PrepRun run = kcs_prep(dir / "case.toml", dir / "out");
  ASSERT_EQ(run.rc, 0) << run.log;
  EXPECT_NE(run.log.find("vertices welded"), std::string::npos) << run.log;
  sph::ParticleStore<3> ps;
  sph::SnapshotMeta meta;
  sph::read_snapshot(dir / "out" / "particles.h5", ps, meta);
  std::size_t fluid = 0;
  for (auto k : ps.kind)
    fluid += k == std::uint8_t(sph::Kind::fluid);
  std::ifstream report(dir / "out" / "prep_report.txt");
  std::stringstream text;
  text << report.rdbuf();
  EXPECT_NE(text.str().find("fluid       " + std::to_string(fluid) + " particles"),
            std::string::npos)
      << text.str();
  EXPECT_TRUE(fs::exists(dir / "out" / "hull.vtk"));
  EXPECT_TRUE(fs::exists(dir / "out" / "particles.xdmf"));
  const sph::SolidDistance f = sph::read_solid_distance(dir / "out" / "hull_distance.h5");
  EXPECT_EQ(f.body, 2);
  EXPECT_EQ(f.spacing, 0.04);
  // sph-run refuses a hull case whose run folder lacks the field, naming the file.
  fs::remove(dir / "out" / "hull_distance.h5");
  const std::string log = (dir / "run_log.txt").string();
  const int status =
      std::system(("OMP_WAIT_POLICY=passive \"" + std::string(SPH_BINARY_DIR) +
                   "/bin/sph-run\" \"" + (dir / "case.toml").string() + "\" --out \"" +
                   (dir / "out").string() + "\" > \"" + log + "\" 2>&1")
                      .c_str());
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0);
  std::stringstream msg;
  msg << std::ifstream(log).rdbuf();
  EXPECT_NE(msg.str().find("hull_distance.h5"), std::string::npos) << msg.str();
  EXPECT_NE(msg.str().find("run kcs-prep again"), std::string::npos) << msg.str();
  EXPECT_FALSE(fs::exists(dir / "out" / "snap_000000.h5"));
}

TEST(KcsPrep, ReportsTheBlockageAndTheFlowRegime) {
  // A sphere of radius 0.2 m centred on the waterline in a half tank 0.5 m wide and 0.6 m deep
  // with a uniform inflow: the quarter disc below the water, pi R^2 / 4 = 0.0314 m^2, blocks
  // 10.5 % of the 0.3 m^2 section. Schijf's lower limit is then 0.61; U / sqrt(g h) is 0.412 at
  // 1 m/s (subcritical) and 1.03 at 2.5 m/s (transcritical).
  for (const double u : {1.0, 2.5}) {
    const fs::path dir = scratch(u < 2 ? "prep_blockage_sub" : "prep_blockage_trans");
    write_stl(dir / "sphere.stl", sphere({0.2, 0, 0}, 0.2, 24, 48));
    std::string text =
        hull_case("sphere.stl", 0.4, 0.04, {1.6, 0.5, 0.4}, -0.6, 0.6,
                  "[open_boundary]\nvelocity = " + std::to_string(u) +
                      "\ninflow_length = 0.16\noutflow_length = 0.16\nwater_level = 0.0\n");
    const std::string sym = "symmetry_min_y = true\n";
    text.insert(text.find(sym) + sym.size(), "open_top = true\nslip = \"free-slip\"\n");
    std::ofstream(dir / "case.toml") << text;
    const PrepRun run = kcs_prep(dir / "case.toml", dir / "out");
    ASSERT_EQ(run.rc, 0) << run.log;
    const std::size_t at = run.log.find("blockage    largest hull section below z = 0 m: ");
    ASSERT_NE(at, std::string::npos) << run.log;
    double section = 0, percent = 0;
    ASSERT_EQ(std::sscanf(run.log.c_str() + at,
                          "blockage    largest hull section below z = 0 m: %lf m^2 at x = %*f m "
                          "(lattice), %lf %%",
                          &section, &percent),
              2)
        << run.log.substr(at, 200);
    EXPECT_NEAR(section / (pi * 0.04 / 4), 1.0, 0.03);
    EXPECT_NEAR(percent, 100 * section / 0.3, 0.01);
    const std::string froude = u < 2 ? "U / sqrt(g h) = 0.412" : "U / sqrt(g h) = 1.030";
    EXPECT_NE(run.log.find(froude), std::string::npos) << run.log;
    EXPECT_NE(run.log.find(u < 2 ? "): subcritical" : "): transcritical"), std::string::npos)
        << run.log;
  }
}

namespace {

/// A bad mesh file must stop kcs-prep with `message`, a non-zero exit and no output.
void expect_refused(const std::string &name, const std::string &file_name,
                    const std::function<void(const fs::path &)> &make, const std::string &message,
                    const std::string &extra = "") {
  const fs::path dir = scratch("bad_" + name);
  make(dir / file_name);
  std::ofstream(dir / "case.toml")
      << hull_case(file_name, 0.4, 0.04, {1.2, 0.5, 0.4}, -0.6, 0.4, extra);
  const PrepRun run = kcs_prep(dir / "case.toml", dir / "out");
  EXPECT_NE(run.rc, 0) << name << ": " << run.log;
  EXPECT_NE(run.log.find(message), std::string::npos) << name << ": " << run.log;
  EXPECT_NE(run.log.find(file_name), std::string::npos) << name << ": the file is not named";
  EXPECT_FALSE(fs::exists(dir / "out" / "particles.h5")) << name;
  EXPECT_FALSE(fs::exists(dir / "out")) << name;
}

} // namespace

TEST(KcsPrep, RefusesAHole) {
  expect_refused(
      "hole", "hole.stl",
      [](const fs::path &f) {
        TriMesh s = sphere({0.2, 0, 0}, 0.2, 24, 48);
        s.faces.erase(s.faces.begin()); // the first polar triangle and the ring below it:
        s.faces.erase(s.faces.begin(), s.faces.begin() + 2);
        write_stl(f, s);
      },
      "not closed: ", "max_hole_edges = 2\n");
}

TEST(KcsPrep, RefusesFlippedFaces) {
  expect_refused(
      "flipped", "flipped.stl",
      [](const fs::path &f) {
        TriMesh b = box({0, -0.1, -0.1}, {0.4, 0.1, 0.1});
        std::swap(b.faces[0][0], b.faces[0][1]);
        std::swap(b.faces[5][0], b.faces[5][1]);
        write_stl(f, b);
      },
      "inconsistent orientation: 2 faces are flipped");
}

TEST(KcsPrep, RefusesANonManifoldEdge) {
  expect_refused(
      "nonmanifold", "fin.stl",
      [](const fs::path &f) {
        TriMesh b = box({0, -0.1, -0.1}, {0.4, 0.1, 0.1});
        b.vertices.push_back({0.2, 0.3, 0.0}); // a fin on the edge of vertices 1 and 3
        b.faces.push_back({1, 3, 8});
        write_stl(f, b);
      },
      "non-manifold: 1 edges are shared by more than two faces");
}

TEST(KcsPrep, RefusesAFileThatIsNotAMesh) {
  expect_refused(
      "notmesh", "notes.stl",
      [](const fs::path &f) { std::ofstream(f) << "these are my notes, not a hull\n1 2 3\n"; },
      "not a mesh");
}

TEST(KcsPrep, RefusesAnEmptyFile) {
  expect_refused(
      "empty", "empty.obj", [](const fs::path &f) { std::ofstream{f}; }, "empty file");
}

// ---- [geometry.hull] in the case file ----------------------------------------------------------

TEST(HullCase, KeysDefaultsAndRules) {
  const std::string text = hull_case("meshes/hull.stl", 6.0, 0.04, {9.0, 1.0, 0.6}, -1.0, 2.0,
                                     "trim_deg = 1.0\nextrude_to = 0.5\n");
  const sph::Case c = sph::parse_case(text, "cases/kcs/scene.toml");
  ASSERT_TRUE(c.hull);
  EXPECT_EQ(c.hull->file, fs::path("cases/kcs/meshes/hull.stl")); // against the case's folder
  EXPECT_EQ(*c.hull->pivot, (Point3{3.0, 0.0, 0.0}));             // midship on the waterline
  EXPECT_DOUBLE_EQ(c.hull->scale, 1.0);
  EXPECT_DOUBLE_EQ(*c.hull->extrude_to, 0.5);
  EXPECT_EQ(c.hull->max_hole_edges, 16);
  EXPECT_FALSE(c.hull->cap_deck);
  auto error = [&](const std::string &t) {
    try {
      sph::parse_case(t, "scene.toml");
    } catch (const sph::CaseError &e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string bad = text;
  bad.replace(bad.find("lpp = 6"), 7, "lp = 6");
  EXPECT_NE(error(bad).find("geometry.hull.lp: unknown key (did you mean 'lpp'?)"),
            std::string::npos)
      << error(bad);
  const std::string two_d = "[scene]\nname = \"t\"\ndimension = 2\n[fluid]\nexpected_depth = 1.0\n"
                            "[geometry]\ndx = 0.1\n[geometry.tank]\nmin = [0.0, 0.0]\n"
                            "max = [1.0, 1.0]\n[[geometry.fluid]]\nmin = [0.0, 0.0]\n"
                            "max = [1.0, 0.5]\n[geometry.hull]\nfile = \"h.stl\"\nlpp = 1.0\n"
                            "fp_position = [0.5, 0.5]\n[numerics]\nt_end = 1.0\n";
  EXPECT_NE(error(two_d).find("geometry.hull: a hull needs a 3D case"), std::string::npos)
      << error(two_d);
}
