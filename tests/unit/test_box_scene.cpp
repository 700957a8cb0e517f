// Lattice fill of box scenes: particle counts, ghost layers as deep as the kernel support,
// obstacles, full kernel support near walls, and the hydrostatic initial state.
#include "geom/box_scene.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <string>

#include "sph/case.hpp"
#include "sph/kernel.hpp"

namespace {

using sph::Kind;
using sph::ParticleStore;
using sph::Real;

struct Scene2D {
  double dx = 0.05, h_over_dx = 2.0;
  double tank_x = 1.0, tank_z = 0.6;
  double fluid_x = 0.5, fluid_z = 0.3;
  bool open_top = true;
  std::string obstacle; // extra TOML
};

std::string case_2d(const Scene2D &s) {
  std::ostringstream os;
  os.precision(17);
  os << "[scene]\nname = \"box\"\ndimension = 2\n"
     << "[fluid]\ndensity = 1000.0\ngravity = [0.0, -9.81]\nexpected_depth = " << s.fluid_z << "\n"
     << "[geometry]\ndx = " << s.dx << "\n"
     << "[geometry.tank]\nmin = [0.0, 0.0]\nmax = [" << s.tank_x << ", " << s.tank_z << "]\n"
     << "open_top = " << (s.open_top ? "true" : "false") << "\n"
     << "[[geometry.fluid]]\nmin = [0.0, 0.0]\nmax = [" << s.fluid_x << ", " << s.fluid_z << "]\n"
     << s.obstacle << "[numerics]\nh_over_dx = " << s.h_over_dx << "\nt_end = 1.0\n";
  return os.str();
}

template <int D> std::size_t count_kind(const ParticleStore<D> &ps, Kind k) {
  return static_cast<std::size_t>(
      std::count(ps.kind.begin(), ps.kind.end(), static_cast<std::uint8_t>(k)));
}

TEST(BoxScene, FluidCount2D) {
  const sph::Case c = sph::parse_case(case_2d({}), "test.toml");
  geom::FillReport rep;
  const auto ps = geom::fill_box_scene<2>(c, &rep);
  EXPECT_EQ(rep.fluid, 10u * 6u);
  EXPECT_EQ(count_kind(ps, Kind::fluid), 60u);
  EXPECT_EQ(rep.ghost, count_kind(ps, Kind::ghost));
  EXPECT_EQ(rep.fluid + rep.ghost, ps.size());
  // Open-top tank of 20 x 12 sites with 4 ghost layers (h = 2 dx): (20+8) x (12+4) - 20 x 12.
  EXPECT_EQ(rep.ghost_layers, 4u);
  EXPECT_EQ(rep.ghost, 28u * 16u - 240u);
  EXPECT_NEAR(rep.h, 0.1, 1e-12);
  EXPECT_NEAR(rep.c0, 10 * std::sqrt(9.81 * 0.3), 1e-9);
  // Ids are 0..N-1, fluid body 0, tank body 1; fluid on the lattice inside the block.
  std::set<std::uint32_t> ids(ps.id.begin(), ps.id.end());
  EXPECT_EQ(ids.size(), ps.size());
  EXPECT_EQ(*ids.rbegin(), ps.size() - 1);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], z = ps.pos[1][i];
    EXPECT_EQ(ps.vel[0][i], 0.0f);
    EXPECT_EQ(ps.vel[1][i], 0.0f);
    // Sites at (k + 1/2) dx.
    EXPECT_NEAR(std::remainder(x / 0.05 - 0.5, 1.0), 0.0, 1e-4);
    EXPECT_NEAR(std::remainder(z / 0.05 - 0.5, 1.0), 0.0, 1e-4);
    if (ps.kind_of(i) == Kind::fluid) {
      EXPECT_EQ(ps.body[i], 0);
      EXPECT_GT(x, 0.0);
      EXPECT_LT(x, 0.5);
      EXPECT_GT(z, 0.0);
      EXPECT_LT(z, 0.3);
    } else {
      EXPECT_EQ(ps.kind_of(i), Kind::ghost);
      EXPECT_EQ(ps.body[i], 1);
      EXPECT_TRUE(x < 0 || x > 1.0 || z < 0) << x << ", " << z;
      EXPECT_LT(z, 0.6); // open top: no lid
    }
  }
}

TEST(BoxScene, ClosedTopAddsLid) {
  Scene2D s;
  s.open_top = false;
  geom::FillReport rep;
  const auto ps = geom::fill_box_scene<2>(sph::parse_case(case_2d(s), "test.toml"), &rep);
  EXPECT_EQ(rep.fluid, 60u);
  EXPECT_EQ(rep.ghost, 28u * 20u - 240u);
  std::size_t lid = 0;
  for (std::size_t i = 0; i < ps.size(); ++i)
    lid += ps.pos[1][i] > 0.6f;
  EXPECT_EQ(lid, 28u * 4u);
}

TEST(BoxScene, GhostLayersCoverSupport) {
  for (double hr : {1.3, 1.5, 2.0, 2.2, 3.0}) {
    Scene2D s;
    s.h_over_dx = hr;
    geom::FillReport rep;
    const auto ps = geom::fill_box_scene<2>(sph::parse_case(case_2d(s), "test.toml"), &rep);
    const std::size_t layers = static_cast<std::size_t>(std::ceil(2 * hr - 1e-9));
    EXPECT_EQ(rep.ghost_layers, layers) << "h/dx = " << hr;
    // Distinct ghost x positions left of the wall, z positions below the floor.
    std::set<long> left, below;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      if (ps.kind_of(i) != Kind::ghost)
        continue;
      if (ps.pos[0][i] < 0)
        left.insert(std::lround(ps.pos[0][i] / 0.05 - 0.5));
      if (ps.pos[1][i] < 0)
        below.insert(std::lround(ps.pos[1][i] / 0.05 - 0.5));
    }
    EXPECT_EQ(left.size(), layers) << "h/dx = " << hr;
    EXPECT_EQ(below.size(), layers) << "h/dx = " << hr;
    // The layers reach at least the kernel support 2h behind the wall.
    EXPECT_GE(double(layers) * 0.05, 2 * hr * 0.05 - 1e-12);
    EXPECT_LT(double(layers - 1) * 0.05, 2 * hr * 0.05);
  }
}

TEST(BoxScene, FluidCount3D) {
  const std::string text = R"([scene]
name = "box3"
dimension = 3
[fluid]
gravity = [0.0, 0.0, -9.81]
expected_depth = 0.1
[geometry]
dx = 0.05
[geometry.tank]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.3, 0.3]
[[geometry.fluid]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.3, 0.1]
[numerics]
h_over_dx = 1.3
t_end = 1.0
)";
  geom::FillReport rep;
  const auto ps = geom::fill_box_scene<3>(sph::parse_case(text, "test.toml"), &rep);
  EXPECT_EQ(rep.fluid, 4u * 6u * 2u);
  EXPECT_EQ(count_kind(ps, Kind::fluid), 48u);
  EXPECT_EQ(rep.ghost_layers, 3u);
  EXPECT_EQ(rep.ghost, 14u * 12u * 9u - 8u * 6u * 6u);
  EXPECT_EQ(count_kind(ps, Kind::ghost), rep.ghost);
}

// A scene with an obstacle standing in the fluid (dx = 0.02, h = 2 dx, 4 ghost layers).
Scene2D obstacle_scene() {
  Scene2D s;
  s.dx = 0.02;
  s.fluid_x = 1.0;
  s.fluid_z = 0.4;
  s.obstacle = "[[geometry.obstacle]]\nname = \"block\"\nmin = [0.5, 0.0]\nmax = [0.8, 0.3]\n"
               "[[geometry.obstacle]]\nname = \"small\"\nmin = [0.1, 0.1]\nmax = [0.2, 0.16]\n";
  return s;
}

TEST(BoxScene, ObstaclesHoldNoFluid) {
  const sph::Case c = sph::parse_case(case_2d(obstacle_scene()), "test.toml");
  geom::FillReport rep;
  const auto ps = geom::fill_box_scene<2>(c, &rep);
  ASSERT_EQ(c.obstacles.size(), 2u);
  std::size_t in_block = 0, in_small = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], z = ps.pos[1][i];
    for (std::size_t o = 0; o < c.obstacles.size(); ++o) {
      const auto &ob = c.obstacles[o];
      const bool inside = x > ob.min[0] && x < ob.max[0] && z > ob.min[1] && z < ob.max[1];
      if (!inside)
        continue;
      EXPECT_EQ(ps.kind_of(i), Kind::ghost) << "fluid at " << x << ", " << z;
      EXPECT_EQ(std::size_t(ps.body[i]), 2 + o);
      (o == 0 ? in_block : in_small)++;
    }
  }
  // Block: 15 x 15 sites; only the shell within 4 layers of a face is filled (7 x 7 hollow).
  EXPECT_EQ(in_block, 15u * 15u - 7u * 7u);
  // Small: 5 x 3 sites, all within the shell.
  EXPECT_EQ(in_small, 15u);
  // Fluid: the 50 x 20 block less the obstacles' sites.
  EXPECT_EQ(rep.fluid, 50u * 20u - 15u * 15u - 15u);
}

// Every fluid particle farther than 2h from the free surface sees a complete kernel support of
// fluid and ghost particles: sum_j W_ij V_j >= 0.98.
TEST(BoxScene, GhostsCompleteKernelSupport) {
  for (double hr : {1.3, 2.0}) {
    Scene2D s = obstacle_scene();
    s.h_over_dx = hr;
    const sph::Case c = sph::parse_case(case_2d(s), "test.toml");
    const auto ps = geom::fill_box_scene<2>(c, nullptr);
    const sph::WendlandC2<2> k(hr * s.dx);
    double min_sum = 1e9;
    std::size_t checked = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      if (ps.kind_of(i) != Kind::fluid || ps.pos[1][i] > s.fluid_z - 2 * k.h)
        continue;
      double sum = 0;
      for (std::size_t j = 0; j < ps.size(); ++j) {
        const Real rx = ps.pos[0][i] - ps.pos[0][j], rz = ps.pos[1][i] - ps.pos[1][j];
        sum += k.W(rx * rx + rz * rz) * ps.mass[j] / ps.rho[j];
      }
      EXPECT_GE(sum, 0.98) << "h/dx " << hr << " at " << ps.pos[0][i] << ", " << ps.pos[1][i];
      min_sum = std::min(min_sum, sum);
      ++checked;
    }
    EXPECT_GT(checked, 500u);
    EXPECT_LT(min_sum, 1.02);
  }
}

TEST(BoxScene, HydrostaticInitialState) {
  const sph::Case c = sph::parse_case(case_2d(obstacle_scene()), "test.toml");
  geom::FillReport rep;
  const auto ps = geom::fill_box_scene<2>(c, &rep);
  const double rho0 = 1000, g = 9.81, H = 0.4, c0 = rep.c0, dx = 0.02;
  EXPECT_NEAR(c0, 10 * std::sqrt(g * H), 1e-9);
  const double pmax = rho0 * g * (H + 4 * dx);
  double worst = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], z = ps.pos[1][i];
    // The fluid block spans the whole tank, so every particle below the level (ghosts
    // under the floor included) carries the hydrostatic pressure; ghosts beside the tank
    // walls (outside the block's horizontal extent) carry none.
    const bool over = x >= 0.0 && x <= 1.0;
    const double p = over && z < H ? rho0 * g * (H - z) : 0.0;
    EXPECT_NEAR(ps.p[i], p, 1e-5 * pmax) << kind_name(ps.kind_of(i)) << " at " << x << ", " << z;
    const double rho = rho0 + ps.p[i] / (c0 * c0);
    EXPECT_NEAR(ps.rho[i], rho, 1e-6 * rho0);
    EXPECT_NEAR(ps.mass[i], ps.rho[i] * dx * dx, 1e-6 * ps.mass[i]);
    if (ps.kind_of(i) == Kind::fluid)
      worst = std::max(worst, std::abs(ps.p[i] - p));
  }
  EXPECT_LT(worst, 1e-5 * pmax);
  // The deepest fluid particle is at z = dx / 2.
  double pdeep = 0;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.kind_of(i) == Kind::fluid)
      pdeep = std::max(pdeep, double(ps.p[i]));
  EXPECT_NEAR(pdeep, rho0 * g * (H - dx / 2), 1e-3);
}

TEST(BoxScene, PartialBlockPressureOnlyBelowBlock) {
  const sph::Case c = sph::parse_case(case_2d({}), "test.toml");
  const auto ps = geom::fill_box_scene<2>(c, nullptr);
  const double rho0 = 1000, g = 9.81, H = 0.3;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], z = ps.pos[1][i];
    const double p = x >= 0 && x <= 0.5 && z < H ? rho0 * g * (H - z) : 0.0;
    EXPECT_NEAR(ps.p[i], p, 1e-2) << x << ", " << z;
  }
}

} // namespace

namespace {

// A cylinder obstacle: ghosts inside the circle within the kernel support of its surface, fluid
// outside it, none closer than dx/2 to it, and the ghost ring holding the ring's area.
TEST(BoxScene, CylinderObstacle) {
  Scene2D s;
  s.dx = 0.005;
  s.tank_x = 0.6;
  s.tank_z = 0.4;
  s.fluid_x = 0.6;
  s.fluid_z = 0.4;
  const double cx = 0.3, cz = 0.2, R = 0.05;
  s.obstacle = "[[geometry.obstacle]]\nshape = \"cylinder\"\nmin = [0.25, 0.15]\n"
               "max = [0.35, 0.25]\n";
  const sph::Case c = sph::parse_case(case_2d(s), "cyl.toml");
  const ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  const double support = 2 * c.h_over_dx * c.dx;
  std::size_t ghosts = 0;
  double closest_fluid = 1e9;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double r = std::hypot(ps.pos[0][i] - cx, ps.pos[1][i] - cz);
    if (ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost) && ps.body[i] == 2) {
      ++ghosts;
      EXPECT_LT(r, R);
      EXPECT_GT(r, R - support - 1e-9);
    } else if (ps.kind[i] == static_cast<std::uint8_t>(Kind::fluid)) {
      closest_fluid = std::min(closest_fluid, r - R);
    }
  }
  EXPECT_NEAR(closest_fluid, 0.5 * s.dx, 1e-6);
  const double ring = M_PI * (R * R - (R - support) * (R - support)) / (s.dx * s.dx);
  EXPECT_NEAR(double(ghosts), ring, 0.03 * ring);
}

} // namespace
