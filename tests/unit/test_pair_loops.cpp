// The pair loops against brute force: continuity_momentum (Eqs. 3 to 6) and density_gradient
// (the renormalised gradient and lambda) on disordered particles with fluid, inflow buffer and
// ghost particles of a free-slip and a no-slip solid, and in 3D a symmetry plane. The passes
// gather candidates in SIMD blocks and skip the blocks out of a particle's reach; a pair that
// they missed or counted twice would move a sum by about one of its ~100 to 250 terms, far more
// than the float rounding these tests allow.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <random>
#include <vector>

#include "sph/cell_grid.hpp"
#include "sph/delta_sph.hpp"
#include "sph/kernel.hpp"
#include "sph/particles.hpp"

namespace {

using sph::Kind;
using sph::Real;

template <int D> struct Cloud {
  sph::ParticleStore<D> ps;
  sph::CellGrid<D> grid;
  sph::WendlandC2<D> kernel;
  sph::Physics phy;
  bool mirror = D == 3; // symmetry plane y = 0 in 3D
  explicit Cloud(double h) : kernel(h) {}
};

/// Jittered lattice: fluid above z = 0 (inflow buffer for x < 3 dx), ghosts below (solid 0
/// free-slip for x < half the box, solid 1 no-slip beyond), random velocities, densities,
/// pressures (some negative), density gradients and free-surface flags.
template <int D> Cloud<D> make_cloud(double dx, double h_over_dx, bool cull, unsigned seed) {
  Cloud<D> c(h_over_dx * dx);
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1, 1), jit(-0.25, 0.25), uni(0, 1);
  const int nx = 16, ny = D == 3 ? 10 : 1, nz_ghost = 3, nz_fluid = 10;
  for (int k = -nz_ghost; k < nz_fluid; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        std::array<Real, D> x;
        x[0] = Real((i + 0.5 + jit(rng)) * dx);
        if constexpr (D == 3)
          x[1] = Real((j + 0.5 + jit(rng)) * dx); // y > 0: the mirror images lie beyond y = 0
        x[D - 1] = Real((k + 0.5 + jit(rng)) * dx);
        const Kind kind = k < 0 ? Kind::ghost : i < 3 ? Kind::inflow : Kind::fluid;
        const std::uint8_t body = k < 0 && i >= nx / 2 ? 1 : 0;
        const double rho = 1000 + 5 * u(rng);
        const std::size_t n = c.ps.add(x, kind, Real(rho), Real(-1500 + 2500 * uni(rng)),
                                       Real(1000 * std::pow(dx, D)), body);
        for (int d = 0; d < D; ++d)
          c.ps.vel[d][n] = Real(u(rng));
      }
  sph::WorkLayout layout;
  layout.free_surface = true;
  c.ps.set_layout(layout);
  std::array<double, D> lo, hi;
  for (int d = 0; d < D; ++d) {
    lo[d] = -0.1;
    hi[d] = 0.5;
  }
  c.grid.setup(lo, hi, 2 * c.kernel.h);
  c.grid.set_block_culling(cull);
  if (c.mirror)
    c.grid.set_symmetry_plane(0);
  c.grid.sort(c.ps);
  // Work fields are not permuted by the sort: set them after it.
  for (std::size_t i = 0; i < c.ps.size(); ++i) {
    for (int d = 0; d < D; ++d)
      c.ps.grad_rho[d][i] = Real(50 * u(rng));
    c.ps.surface[i] = c.ps.kind[i] == static_cast<std::uint8_t>(Kind::fluid) && uni(rng) < 0.3;
  }
  sph::pair_weights(c.ps, {false, true});
  c.phy.c0 = 20;
  c.phy.h = c.kernel.h;
  c.phy.dx = dx;
  c.phy.g = {0.0, D == 3 ? 0.0 : -9.81, D == 3 ? -9.81 : 0.0};
  c.phy.negative_pressure_treatment = true;
  return c;
}

/// Calls f(j, r_ji, sign of the y components) for every particle and, near a symmetry plane,
/// every mirror image within the support of x_i.
template <int D, class F> void for_each_neighbour(const Cloud<D> &c, std::size_t i, F &&f) {
  const double s2 = double(c.kernel.support2);
  for (int sweep = 0; sweep < (c.mirror ? 2 : 1); ++sweep)
    for (std::size_t j = 0; j < c.ps.size(); ++j) {
      std::array<double, D> r;
      double r2 = 0;
      for (int d = 0; d < D; ++d) {
        const double xj = sweep == 1 && d == 1 ? -double(c.ps.pos[d][j]) : double(c.ps.pos[d][j]);
        r[d] = xj - double(c.ps.pos[d][i]);
        r2 += r[d] * r[d];
      }
      if (r2 < s2)
        f(j, r, r2, sweep == 1 ? -1.0 : 1.0);
    }
}

double kernel_F(double h, int D, double r2) {
  const double a = D == 2 ? 7.0 / (4.0 * M_PI * h * h) : 21.0 / (16.0 * M_PI * h * h * h);
  const double t = 1 - 0.5 * std::sqrt(r2) / h;
  return -5 * a / (h * h) * t * t * t;
}

template <int D>
void check_force_pass(double h_over_dx, bool wall_tension, bool cull, unsigned seed) {
  Cloud<D> c = make_cloud<D>(0.02, h_over_dx, cull, seed);
  c.phy.wall_tension = wall_tension;
  sph::continuity_momentum(c.ps, c.grid, c.kernel, c.phy);
  const auto &ps = c.ps;
  const double h = c.phy.h, eta2 = 0.01 * h * h;
  const double diff_coef = c.phy.delta * c.phy.c0 * h;
  const double visc_coef = c.phy.alpha * c.phy.c0 * h * c.phy.rho0;
  std::size_t checked = 0, clipped = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
      continue;
    const double ri = ps.rho[i], pi = ps.p[i];
    const bool clips = !wall_tension || ps.surface[i];
    double drho = 0, drho_abs = 0;
    std::array<double, D> f{}, f_abs{};
    for_each_neighbour(
        c, i, [&](std::size_t j, const std::array<double, D> &r, double r2, double sy) {
          const double fv = kernel_F(h, D, r2) * ps.mass[j] / ps.rho[j];
          const double wf = ps.fluid_weight[j], wv = ps.visc_weight[j];
          double uj_r = 0, ui_r = 0, gr = 0;
          for (int d = 0; d < D; ++d) {
            const double s = d == 1 ? sy : 1.0;
            uj_r += s * ps.vel[d][j] * r[d];
            ui_r += ps.vel[d][i] * r[d];
            gr += (ps.grad_rho[d][i] + s * ps.grad_rho[d][j]) * r[d];
          }
          // Eq. 4 and the continuity equation, with the ghost's wall velocity 0.
          const double dr =
              (ri * (wf * uj_r - ui_r) - diff_coef * (2 * (ps.rho[j] - ri) - gr) * wf) * fv;
          drho += dr;
          drho_abs += std::abs(dr);
          // Eq. 3, Eq. 6 between a clipping fluid particle and a ghost, Eq. 5.
          double psum = pi + ps.p[j];
          if (clips && wf == 0 && psum < 0) {
            psum = 0;
            ++clipped;
          }
          const double visc = (uj_r - ui_r) / (r2 + eta2) * wv;
          for (int d = 0; d < D; ++d) {
            const double t = (psum - visc_coef * visc) * fv * r[d];
            f[d] += t;
            f_abs[d] += std::abs(t);
          }
        });
    // Float sums of a few hundred terms: rounding stays below 1e-5 of the sum of magnitudes.
    EXPECT_NEAR(ps.drho[i], drho, 1e-5 * drho_abs + 1e-9) << "i = " << i;
    for (int d = 0; d < D; ++d)
      EXPECT_NEAR(ps.acc[d][i], f[d] / ri + c.phy.g[d], 1e-5 * f_abs[d] / ri + 1e-6)
          << "i = " << i << ", d = " << d;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
  EXPECT_GT(clipped, 10u); // Eq. 6 acted
}

template <int D> void check_density_gradient(double h_over_dx, bool cull, unsigned seed) {
  Cloud<D> c = make_cloud<D>(0.02, h_over_dx, cull, seed);
  sph::density_gradient(c.ps, c.grid, c.kernel);
  const auto &ps = c.ps;
  std::size_t checked = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost))
      continue;
    // B = sum_j r_ji (x) grad_i W_ij V_j, G = sum_j (rho_j - rho_i) grad_i W_ij V_j.
    std::array<std::array<double, D>, D> B{};
    std::array<double, D> G{}, G_abs{};
    for_each_neighbour(c, i, [&](std::size_t j, const std::array<double, D> &r, double r2, double) {
      const double fv = kernel_F(c.phy.h, D, r2) * ps.mass[j] / ps.rho[j];
      for (int a = 0; a < D; ++a) {
        for (int b = 0; b < D; ++b)
          B[a][b] -= fv * r[a] * r[b];
        const double t = -(double(ps.rho[j]) - ps.rho[i]) * fv * r[a];
        G[a] += t;
        G_abs[a] += std::abs(t);
      }
    });
    double lam;
    std::array<double, D> grad;
    if constexpr (D == 2) {
      lam = sph::smallest_eigenvalue_sym2(B[0][0], B[0][1], B[1][1]);
      const double det = B[0][0] * B[1][1] - B[0][1] * B[0][1];
      grad = {(B[1][1] * G[0] - B[0][1] * G[1]) / det, (-B[0][1] * G[0] + B[0][0] * G[1]) / det};
    } else {
      lam = sph::smallest_eigenvalue_sym3({B[0][0], B[0][1], B[0][2], B[1][1], B[1][2], B[2][2]});
      const double c00 = B[1][1] * B[2][2] - B[1][2] * B[1][2];
      const double c01 = B[0][2] * B[1][2] - B[0][1] * B[2][2];
      const double c02 = B[0][1] * B[1][2] - B[0][2] * B[1][1];
      const double c11 = B[0][0] * B[2][2] - B[0][2] * B[0][2];
      const double c12 = B[0][2] * B[0][1] - B[0][0] * B[1][2];
      const double c22 = B[0][0] * B[1][1] - B[0][1] * B[0][1];
      const double det = B[0][0] * c00 + B[0][1] * c01 + B[0][2] * c02;
      grad = {(c00 * G[0] + c01 * G[1] + c02 * G[2]) / det,
              (c01 * G[0] + c11 * G[1] + c12 * G[2]) / det,
              (c02 * G[0] + c12 * G[1] + c22 * G[2]) / det};
    }
    EXPECT_NEAR(ps.lambda[i], lam, 1e-4) << "i = " << i;
    if (lam < 0.3)
      continue; // near the free surface B^-1 amplifies rounding; lambda is checked above
    for (int d = 0; d < D; ++d)
      EXPECT_NEAR(ps.grad_rho[d][i], grad[d], 1e-4 * G_abs[d] / lam + 1e-3)
          << "i = " << i << ", d = " << d;
    ++checked;
  }
  EXPECT_GT(checked, 100u);
}

// Both ways of gathering the candidates (CellGrid::block_culling), whichever a scene would get.
TEST(PairLoops, ForcePassMatchesBruteForce2D) {
  for (const bool cull : {false, true}) {
    check_force_pass<2>(1.5, true, cull, 1);
    check_force_pass<2>(2.0, false, cull, 2);
  }
}

TEST(PairLoops, ForcePassMatchesBruteForce3DWithSymmetryPlane) {
  for (const bool cull : {false, true}) {
    check_force_pass<3>(1.5, true, cull, 3);
    check_force_pass<3>(2.0, false, cull, 4);
  }
}

TEST(PairLoops, DensityGradientMatchesBruteForce2D) {
  for (const bool cull : {false, true}) {
    check_density_gradient<2>(1.5, cull, 5);
    check_density_gradient<2>(2.0, cull, 6);
  }
}

TEST(PairLoops, DensityGradientMatchesBruteForce3DWithSymmetryPlane) {
  for (const bool cull : {false, true}) {
    check_density_gradient<3>(1.5, cull, 7);
    check_density_gradient<3>(2.0, cull, 8);
  }
}

TEST(PairLoops, BlockCullingIsChosenFromTheCellOccupancy) {
  EXPECT_TRUE(sph::block_culling_pays(3, 2.0));  // 64 lattice particles per cell of 2h
  EXPECT_FALSE(sph::block_culling_pays(3, 1.5)); // 27
  EXPECT_FALSE(sph::block_culling_pays(2, 2.0)); // 16
}

} // namespace
