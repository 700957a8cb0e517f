// Eq. 7 wave gauges of libsph (sph-run's monitors): still water with its surface at z = 0 beside a
// vertical wall of ghost particles. Away from the wall the plain gauge and the wall-corrected one
// are the same reading; next to the wall only the wall-corrected one finds the surface.
#include <gtest/gtest.h>

#include <cmath>

#include "sph/cell_grid.hpp"
#include "sph/kernel.hpp"
#include "sph/probes.hpp"

namespace {

using sph::Real;

constexpr double dx = 0.02, h = 2 * dx, depth = 0.2;

/// Fluid on the lattice x in [0, 0.4], y in [0, 0.3], z in [-depth, 0] (top particles dx/2 below
/// z = 0, so that the columns' volume ends at 0), and a ghost wall of 5 layers at y < 0 from the
/// bottom to z = 0.1 (a hull side standing out of the water).
sph::ParticleStore<3> water_beside_a_wall(bool wall = true) {
  sph::ParticleStore<3> ps;
  const Real rho = 1000, m = Real(rho * dx * dx * dx);
  for (int i = 0; i < 20; ++i)
    for (int k = 0; k < 10; ++k) {
      const Real x = Real((i + 0.5) * dx), z = Real(-(k + 0.5) * dx);
      for (int j = 0; j < 15; ++j)
        ps.add({x, Real((j + 0.5) * dx), z}, sph::Kind::fluid, rho, 0, m);
    }
  for (int i = 0; i < 20 && wall; ++i)
    for (int j = 0; j < 5; ++j)
      for (double z = -depth + 0.5 * dx; z < 0.1; z += dx)
        ps.add({Real((i + 0.5) * dx), Real(-(j + 0.5) * dx), Real(z)}, sph::Kind::ghost, rho, 0, m,
               2);
  return ps;
}

TEST(WaveGauge, WallCorrectedGaugeFindsTheSurfaceAtAWall) {
  sph::ParticleStore<3> ps = water_beside_a_wall();
  sph::CellGrid<3> grid;
  grid.setup({-0.2, -0.2, -0.4}, {0.6, 0.5, 0.3}, 2 * h);
  grid.sort(ps);
  const sph::WendlandC2<3> kernel(h);
  const std::array<double, 2> col = sph::wave_gauge_column<3>(ps, h);
  EXPECT_NEAR(col[0], -depth + 0.5 * dx, 1e-7);             // the lowest particle
  EXPECT_NEAR(col[1], -0.5 * dx + 2 * h, 1e-7);             // 2h above the highest fluid
  const std::array<Real, 2> far{Real(0.2), Real(0.2)};      // 5 dx from the wall, 2.5 dx from y_max
  const std::array<Real, 2> at_wall{Real(0.2), Real(0.01)}; // dx/2 from the wall
  const double plain_far = sph::wave_gauge<3>(ps, grid, kernel, far, col[0], col[1], dx);
  const double wall_far = sph::wave_gauge_at_wall<3>(ps, grid, kernel, far, col[0], col[1], dx);
  // No ghost within 2h of the column: the same reading, bit for bit.
  EXPECT_EQ(plain_far, wall_far);
  EXPECT_NEAR(wall_far, 0.0, dx / 4);
  const double plain_wall = sph::wave_gauge<3>(ps, grid, kernel, at_wall, col[0], col[1], dx);
  const double wall = sph::wave_gauge_at_wall<3>(ps, grid, kernel, at_wall, col[0], col[1], dx);
  std::printf("gauge dx/2 from a wall: plain %.3g dx, wall-corrected %.3g dx from the surface\n",
              plain_wall / dx, wall / dx);
  EXPECT_NEAR(wall, 0.0, dx / 4);
  // The plain indicator is about 1/2 below the surface there: the plain gauge misses it (the
  // scene tells the two apart).
  EXPECT_TRUE(std::isnan(plain_wall) || std::abs(plain_wall) > dx / 2) << plain_wall;
  // A dry column (beyond the water, x > 0.4 + 2h) reads NaN.
  const std::array<Real, 2> dry{Real(0.55), Real(0.2)};
  EXPECT_TRUE(std::isnan(sph::wave_gauge_at_wall<3>(ps, grid, kernel, dry, col[0], col[1], dx)));
}

TEST(WaveGauge, SymmetryPlaneCountsTheMirrorImages) {
  // The same water without the wall, y = 0 a symmetry plane (a half ship's centreplane): next to
  // it the mirror images fill the support, and the gauge finds the surface; without the plane
  // the column's support is half empty and the reading falls below it.
  sph::ParticleStore<3> ps = water_beside_a_wall(false);
  sph::CellGrid<3> grid;
  grid.setup({0.0, 0.0, -0.4}, {0.6, 0.5, 0.3}, 2 * h);
  grid.sort(ps);
  const sph::WendlandC2<3> kernel(h);
  const std::array<double, 2> col = sph::wave_gauge_column<3>(ps, h);
  const std::array<Real, 2> at_plane{Real(0.2), Real(0.01)};
  const double half = sph::wave_gauge_at_wall<3>(ps, grid, kernel, at_plane, col[0], col[1], dx);
  const double plain_half = sph::wave_gauge<3>(ps, grid, kernel, at_plane, col[0], col[1], dx);
  // 2h + dx from the plane, out of the mirror images' reach.
  const std::array<Real, 2> beyond{Real(0.2), Real(2 * h + dx)};
  const double beyond_without = sph::wave_gauge<3>(ps, grid, kernel, beyond, col[0], col[1], dx);
  grid.set_symmetry_plane(0);
  const double whole = sph::wave_gauge_at_wall<3>(ps, grid, kernel, at_plane, col[0], col[1], dx);
  // The plain gauge ([[output.wave_gauge]]) counts them too; no ghost here, so it reads as the
  // wall-corrected one, bit for bit.
  const double plain_whole = sph::wave_gauge<3>(ps, grid, kernel, at_plane, col[0], col[1], dx);
  std::printf("gauge dx/2 from a symmetry plane: %.3g dx with the mirror images, %.3g dx without\n",
              whole / dx, half / dx);
  EXPECT_NEAR(whole, 0.0, dx / 4);
  EXPECT_TRUE(std::isnan(half) || std::abs(half) > dx / 2) << half;
  EXPECT_EQ(plain_whole, whole);
  EXPECT_EQ(plain_half, half);
  // Beyond their reach the plane changes nothing.
  const double beyond_with = sph::wave_gauge<3>(ps, grid, kernel, beyond, col[0], col[1], dx);
  EXPECT_EQ(beyond_with, beyond_without);
  EXPECT_NEAR(beyond_with, 0.0, dx / 4);
}

} // namespace
