// The Wendland C2 kernel: normalisation, compact support, F as the derivative of W, and the
// discrete partition of unity on a lattice.
#include "sph/kernel.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <vector>

namespace {

using sph::Real;
using sph::WendlandC2;

constexpr double pi = std::numbers::pi;

/// Analytic W in double precision, for reference values.
double w_exact(int dim, double h, double q) {
  if (q >= 2)
    return 0;
  const double a = dim == 2 ? 7.0 / (4.0 * pi * h * h) : 21.0 / (16.0 * pi * h * h * h);
  const double t = 1 - 0.5 * q;
  return a * t * t * t * t * (2 * q + 1);
}

/// Integral of W over the plane (2D) or space (3D) by composite Simpson in r.
template <int D> double integral_of_w(double h) {
  const WendlandC2<D> k(h);
  const int n = 4000; // even
  const double rmax = 2 * h, dr = rmax / n;
  double s = 0;
  for (int i = 0; i <= n; ++i) {
    const double r = i * dr;
    const double shell = D == 2 ? 2 * pi * r : 4 * pi * r * r;
    const double w = double(k.W(Real(r * r))) * shell;
    s += w * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
  }
  return s * dr / 3;
}

TEST(Kernel, NormalisationIntegral2D) {
  for (double h : {0.013, 0.02, 0.5, 2.0})
    EXPECT_NEAR(integral_of_w<2>(h), 1.0, 1e-4) << "h = " << h;
}

TEST(Kernel, NormalisationIntegral3D) {
  for (double h : {0.013, 0.02, 0.5, 2.0})
    EXPECT_NEAR(integral_of_w<3>(h), 1.0, 1e-4) << "h = " << h;
}

template <int D> void check_constants(double h) {
  const WendlandC2<D> k(h);
  const double a = D == 2 ? 7.0 / (4.0 * pi * h * h) : 21.0 / (16.0 * pi * h * h * h);
  EXPECT_NEAR(k.a, a, 1e-6 * a);
  EXPECT_NEAR(k.f, -5 * a / (h * h), 1e-6 * 5 * a / (h * h));
  EXPECT_NEAR(k.support, 2 * h, 1e-6 * h);
  EXPECT_NEAR(k.support2, 4 * h * h, 1e-6 * h * h);
  EXPECT_NEAR(k.inv_h, 1 / h, 1e-6 / h);
  // W(0) = a_D, F(0) = -5 a_D / h^2.
  EXPECT_NEAR(k.W(0), a, 1e-6 * a);
  EXPECT_NEAR(k.F(0), -5 * a / (h * h), 1e-6 * 5 * a / (h * h));
  // Analytic values inside the support.
  for (double q : {0.1, 0.5, 1.0, 1.5, 1.9}) {
    const double r = q * h, we = w_exact(D, h, q);
    EXPECT_NEAR(k.W(Real(r * r)), we, 2e-6 * a) << "q = " << q;
  }
}

TEST(Kernel, AnalyticValues) {
  check_constants<2>(0.02);
  check_constants<3>(0.02);
  check_constants<2>(1.3);
  check_constants<3>(1.3);
}

template <int D> void check_support(double h) {
  const WendlandC2<D> k(h);
  // At q = 2 exactly (r^2 = support2) and beyond, W and F vanish.
  EXPECT_EQ(k.W(k.support2), Real(0));
  EXPECT_EQ(k.F(k.support2), Real(0));
  for (double q : {2.0, 2.0001, 2.01, 2.5, 3.0, 10.0, 1e3}) {
    const Real r = Real(q * h);
    EXPECT_EQ(k.W(r * r), Real(0)) << "q = " << q;
    EXPECT_EQ(k.F(r * r), Real(0)) << "q = " << q;
  }
  // Just inside, both are small and have the right sign (W > 0, F < 0), and go to 0 smoothly.
  const Real r_in = Real(1.999 * h);
  EXPECT_GT(k.W(r_in * r_in), Real(0));
  EXPECT_LT(k.W(r_in * r_in), Real(1e-9) * k.a);
  EXPECT_LT(k.F(r_in * r_in), Real(0));
  EXPECT_GT(k.F(r_in * r_in), Real(1e-7) * k.f);
  // Monotone decrease of W and F < 0 over the support.
  Real prev = k.W(0);
  for (int i = 1; i < 200; ++i) {
    const Real r = Real(2 * h * i / 200.0);
    const Real w = k.W(r * r);
    EXPECT_LT(w, prev) << "i = " << i;
    EXPECT_LT(k.F(r * r), Real(0)) << "i = " << i;
    prev = w;
  }
}

TEST(Kernel, CompactSupport) {
  check_support<2>(0.02);
  check_support<3>(0.02);
  check_support<2>(1.0);
  check_support<3>(1.0);
}

// grad_i W_ij = (r_i - r_j) F, i.e. dW/dr = r F. Central differences of the float W.
template <int D> void check_derivative(double h) {
  const WendlandC2<D> k(h);
  const double dr = 1e-3 * h;
  const double scale = std::abs(double(k.f)) * h; // magnitude of r F near its maximum
  for (int i = 1; i < 100; ++i) {
    const double r = 2 * h * i / 100.0 * 0.99;
    const double wp = k.W(Real((r + dr) * (r + dr))), wm = k.W(Real((r - dr) * (r - dr)));
    const double dwdr = (wp - wm) / (2 * dr);
    const double rf = r * double(k.F(Real(r * r)));
    EXPECT_NEAR(rf, dwdr, 2e-3 * scale) << "q = " << r / h;
  }
  // The gradient as a vector, in an oblique direction: grad W . e = dW/dr (e . r_ij / r).
  std::array<double, 3> rij{0.3 * h, -0.7 * h, 0.4 * h};
  double r2 = 0;
  for (int d = 0; d < D; ++d)
    r2 += rij[d] * rij[d];
  for (int d = 0; d < D; ++d) {
    std::array<double, 3> p = rij, m = rij;
    p[d] += dr;
    m[d] -= dr;
    double rp = 0, rm = 0;
    for (int e = 0; e < D; ++e) {
      rp += p[e] * p[e];
      rm += m[e] * m[e];
    }
    const double fd = (double(k.W(Real(rp))) - double(k.W(Real(rm)))) / (2 * dr);
    EXPECT_NEAR(rij[d] * double(k.F(Real(r2))), fd, 2e-3 * scale) << "component " << d;
  }
}

TEST(Kernel, FIsDerivativeOfW) {
  check_derivative<2>(0.02);
  check_derivative<3>(0.02);
  check_derivative<2>(1.5);
  check_derivative<3>(1.5);
}

// On a regular lattice: sum_j W_ij dx^D ~ 1 and sum_j grad_i W_ij dx^D = 0 for an interior
// particle (here the lattice covers the whole support, so every particle is interior).
struct LatticeSums {
  double w = 0;
  std::array<double, 3> grad{};
  double grad_abs = 0; // sum of |grad W| dx^D, the scale of the gradient sum
};

template <int D> LatticeSums lattice_sums(double dx, double h_over_dx, std::array<double, 3> off) {
  const double h = h_over_dx * dx;
  const WendlandC2<D> k(h);
  const int m = static_cast<int>(std::ceil(2 * h_over_dx)) + 2;
  const double vol = std::pow(dx, D);
  LatticeSums s;
  // Particle i at the lattice site `off` (the lattice is shifted so that float positions are
  // not symmetric about the origin, as in a real scene).
  std::array<int, 3> idx{-m, -m, D == 3 ? -m : 0};
  const int zmax = D == 3 ? m : 0;
  for (idx[2] = D == 3 ? -m : 0; idx[2] <= zmax; ++idx[2])
    for (idx[1] = -m; idx[1] <= m; ++idx[1])
      for (idx[0] = -m; idx[0] <= m; ++idx[0]) {
        Real xi[3], xj[3], r2 = 0;
        Real rij[3];
        for (int d = 0; d < D; ++d) {
          xi[d] = Real(off[d]);
          xj[d] = Real(off[d] + idx[d] * dx);
          rij[d] = xi[d] - xj[d];
          r2 += rij[d] * rij[d];
        }
        s.w += double(k.W(r2)) * vol;
        const double f = k.F(r2);
        double g2 = 0;
        for (int d = 0; d < D; ++d) {
          s.grad[d] += double(rij[d]) * f * vol;
          g2 += double(rij[d]) * rij[d] * f * f;
        }
        s.grad_abs += std::sqrt(g2) * vol;
      }
  return s;
}

template <int D> void check_lattice(double dx) {
  double prev_err = 1;
  for (double hr : {1.3, 1.5, 2.0}) {
    const LatticeSums s = lattice_sums<D>(dx, hr, {0.37, 0.21, 0.13});
    // The exact lattice sums are 1.0105 (2D) and 1.0095 (3D) at h/dx = 1.3, 1.0051 / 1.0031 at
    // 1.5 and 1.0012 / 1.0005 at 2.0: within 1 % except the 2D 1.3 case (1.05 %).
    const double tol = (D == 2 && hr == 1.3) ? 0.011 : 0.01;
    EXPECT_NEAR(s.w, 1.0, tol) << D << "D, h/dx = " << hr;
    // The error shrinks as the support holds more particles.
    const double err = std::abs(s.w - 1);
    EXPECT_LT(err, prev_err) << D << "D, h/dx = " << hr;
    prev_err = err;
    EXPECT_GT(s.grad_abs, 0.5 / (hr * dx));
    for (int d = 0; d < D; ++d)
      EXPECT_NEAR(s.grad[d], 0.0, 1e-5 * s.grad_abs)
          << D << "D, h/dx = " << hr << ", component " << d;
  }
}

TEST(Kernel, LatticePartitionOfUnity2D) {
  check_lattice<2>(0.01);
  check_lattice<2>(1.0);
}

TEST(Kernel, LatticePartitionOfUnity3D) {
  check_lattice<3>(0.01);
  check_lattice<3>(1.0);
}

// At a free surface (or a wall without ghosts) the sums are incomplete: with nothing above the
// top layer the sum is clearly below 1 (this is what the ghost layers are for).
TEST(Kernel, LatticeTruncatedSupport) {
  const double dx = 0.01, h = 2 * dx;
  const WendlandC2<2> k(h);
  double s = 0, gy = 0;
  for (int j = -6; j <= 0; ++j) // only the half-plane below and at particle i's row
    for (int i = -6; i <= 6; ++i) {
      const Real rx = Real(-i * dx), ry = Real(-j * dx);
      const Real r2 = rx * rx + ry * ry;
      s += k.W(r2) * dx * dx;
      gy += double(ry) * k.F(r2) * dx * dx;
    }
  EXPECT_GT(s, 0.5);
  EXPECT_LT(s, 0.7);
  // sum grad_i W_ij V_j points into the fluid (down): r_i - r_j >= 0 in z and F < 0. Its
  // opposite is the surface normal used by the free-surface detection.
  EXPECT_LT(gy, 0.0);
}

} // namespace
