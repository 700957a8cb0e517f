// The delta-SPH passes and the solver: eigenvalues of the renormalisation matrix, the
// renormalised density gradient, free-surface detection, bitwise determinism (repeat, thread
// count, restart from a snapshot, resume through run_case), conservation, the hydrostatic tank
// and the negative-pressure treatment of Eq. 6.
#include "sph/solver.hpp"

#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "geom/box_scene.hpp"
#include "sph/case.hpp"
#include "sph/delta_sph.hpp"
#include "sph/probes.hpp"
#include "sph/run.hpp"
#include "sph/snapshot.hpp"

namespace {

namespace fs = std::filesystem;
using sph::CellGrid;
using sph::Kind;
using sph::ParticleStore;
using sph::Real;
using sph::Solver;
using sph::WendlandC2;

// ---------------------------------------------------------------------------------------------
// Helpers

template <class T> bool bit_equal(const std::vector<T> &a, const std::vector<T> &b) {
  return a.size() == b.size() &&
         (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

template <int D>
void expect_bitwise_same(const ParticleStore<D> &a, const ParticleStore<D> &b,
                         const std::string &what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_TRUE(bit_equal(a.id, b.id)) << what << ": id (order)";
  for (int d = 0; d < D; ++d) {
    EXPECT_TRUE(bit_equal(a.pos[d], b.pos[d])) << what << ": pos " << d;
    EXPECT_TRUE(bit_equal(a.vel[d], b.vel[d])) << what << ": vel " << d;
  }
  EXPECT_TRUE(bit_equal(a.rho, b.rho)) << what << ": rho";
  EXPECT_TRUE(bit_equal(a.p, b.p)) << what << ": p";
  EXPECT_TRUE(bit_equal(a.mass, b.mass)) << what << ": mass";
  EXPECT_TRUE(bit_equal(a.kind, b.kind)) << what << ": kind";
}

/// A 2D scene: tank, one fluid block, numerics.
struct Scene {
  std::string name = "scene";
  double dx = 0.01;
  double tank_x = 0.8, tank_z = 0.6;
  double fx0 = 0, fz0 = 0, fx1 = 0.2, fz1 = 0.4; // fluid block
  std::string gravity = "[0.0, -9.81]";
  std::string fluid_extra = "expected_depth = 0.4\n";
  std::string slip = "no-slip";
  bool open_top = true;
  std::string integrator = "rk4";
  double t_end = 1.0;
  double snapshot_interval = 0;
  std::string numerics_extra;
  std::string obstacle_extra; // [[geometry.obstacle]] tables
};

std::string case_text(const Scene &s) {
  std::ostringstream os;
  os.precision(17);
  os << "[scene]\nname = \"" << s.name << "\"\ndimension = 2\n"
     << "[fluid]\ndensity = 1000.0\ngravity = " << s.gravity << "\n"
     << s.fluid_extra << "[geometry]\ndx = " << s.dx << "\n"
     << "[geometry.tank]\nmin = [0.0, 0.0]\nmax = [" << s.tank_x << ", " << s.tank_z << "]\n"
     << "open_top = " << (s.open_top ? "true" : "false") << "\nslip = \"" << s.slip << "\"\n"
     << "[[geometry.fluid]]\nmin = [" << s.fx0 << ", " << s.fz0 << "]\nmax = [" << s.fx1 << ", "
     << s.fz1 << "]\n"
     << s.obstacle_extra << "[numerics]\nintegrator = \"" << s.integrator
     << "\"\nt_end = " << s.t_end << "\n"
     << s.numerics_extra;
  if (s.snapshot_interval > 0)
    os << "[output]\nsnapshot_interval = " << s.snapshot_interval << "\n";
  return os.str();
}

sph::Case make_case(const Scene &s) {
  return sph::parse_case(case_text(s), "test.toml");
}

/// The dam-break-like scene of the determinism tests: column 0.2 x 0.4 m, dx 0.01, tank 0.8 x 0.6
/// (h = 1.3 dx keeps the neighbour loops short).
Scene dam_scene() {
  Scene s;
  s.numerics_extra = "h_over_dx = 1.3\n";
  return s;
}

Solver<2> make_solver(const sph::Case &c) {
  return Solver<2>(c, geom::fill_box_scene<2>(c, nullptr));
}

template <int D> void run_steps(Solver<D> &s, int n, double dt_max = 1e9) {
  for (int k = 0; k < n; ++k)
    s.advance(dt_max);
}

/// Restores the OpenMP thread count at scope exit.
struct ThreadGuard {
  int saved = omp_get_max_threads();
  ~ThreadGuard() { omp_set_num_threads(saved); }
};

/// Runs the enclosed solver work on one thread. The results do not depend on the thread count
/// (Determinism.ThreadCounts* checks that bitwise), and on a shared, loaded machine a team of
/// spinning OpenMP threads can be descheduled at every barrier, which makes a two-thread run
/// up to tens of times slower than a one-thread run.
struct OneThread : ThreadGuard {
  OneThread() { omp_set_num_threads(1); }
};

class TempDir {
public:
  TempDir() {
    const auto *info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::temp_directory_path() /
           ("sph_solver_" + std::to_string(::getpid()) + "_" + info->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }
  const fs::path &path() const { return dir_; }

private:
  fs::path dir_;
};

// ---------------------------------------------------------------------------------------------
// (a) Smallest eigenvalue of symmetric matrices

TEST(Eigenvalue, Sym2KnownMatrices) {
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(2, 1, 2), 1.0, 1e-14);
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(4, 0, 1), 1.0, 1e-14);
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(1, 0, 4), 1.0, 1e-14);
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(3, 0, 3), 3.0, 1e-14);
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(1, 2, 1), -1.0, 1e-14);
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(0, 0, 0), 0.0, 1e-14);
  // [[5, 2], [2, 2]]: eigenvalues 1 and 6.
  EXPECT_NEAR(sph::smallest_eigenvalue_sym2(5, 2, 2), 1.0, 1e-14);
  // Rotated diag(0.3, 1.7).
  for (double th : {0.0, 0.3, 1.0, 2.5}) {
    const double c = std::cos(th), s = std::sin(th), l1 = 0.3, l2 = 1.7;
    const double a = c * c * l1 + s * s * l2, b = c * s * (l1 - l2), d = s * s * l1 + c * c * l2;
    EXPECT_NEAR(sph::smallest_eigenvalue_sym2(a, b, d), 0.3, 1e-13) << th;
  }
}

/// Q diag(l) Q^T for the rotation about axis u by angle th; returns (xx, xy, xz, yy, yz, zz).
std::array<double, 6> rotated(std::array<double, 3> l, std::array<double, 3> u, double th) {
  const double n = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]);
  for (auto &v : u)
    v /= n;
  const double c = std::cos(th), s = std::sin(th), t = 1 - c;
  const double q[3][3] = {
      {c + u[0] * u[0] * t, u[0] * u[1] * t - u[2] * s, u[0] * u[2] * t + u[1] * s},
      {u[1] * u[0] * t + u[2] * s, c + u[1] * u[1] * t, u[1] * u[2] * t - u[0] * s},
      {u[2] * u[0] * t - u[1] * s, u[2] * u[1] * t + u[0] * s, c + u[2] * u[2] * t}};
  double m[3][3] = {};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        m[i][j] += q[i][k] * l[k] * q[j][k];
  return {m[0][0], m[0][1], m[0][2], m[1][1], m[1][2], m[2][2]};
}

TEST(Eigenvalue, Sym3KnownMatrices) {
  // Diagonal (the off-diagonal shortcut).
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({3, 0, 0, 1, 0, 2}), 1.0, 1e-14);
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({0.5, 0, 0, 0.5, 0, 0.5}), 0.5, 1e-14);
  // Tridiagonal [[2,-1,0],[-1,2,-1],[0,-1,2]]: 2 - sqrt 2, 2, 2 + sqrt 2.
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({2, -1, 0, 2, -1, 2}), 2 - std::sqrt(2.0), 1e-12);
  // [[1,1,1],[1,1,1],[1,1,1]]: 0, 0, 3.
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({1, 1, 1, 1, 1, 1}), 0.0, 1e-12);
  // [[2,1,1],[1,2,1],[1,1,2]]: 1, 1, 4 (repeated smallest).
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({2, 1, 1, 2, 1, 2}), 1.0, 1e-12);
  // Indefinite: [[0,2,0],[2,0,0],[0,0,1]]: -2, 1, 2.
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({0, 2, 0, 0, 0, 1}), -2.0, 1e-12);
  // Rotated spectra, including nearly degenerate ones as seen in the renormalisation matrix.
  const std::array<std::array<double, 3>, 5> spectra = {
      {{0.2, 1.0, 1.1}, {1.0, 1.0, 1.0}, {0.999, 1.0, 1.001}, {0.5, 0.5, 1.0}, {1.0, 0.7, 0.7}}};
  for (const auto &l : spectra)
    for (double th : {0.1, 0.7, 2.0}) {
      // The trigonometric method loses about half the digits when the smallest eigenvalue is
      // repeated (acos near -1): ~5e-9 here, far below what the lambda thresholds need.
      const bool repeated = l[0] == l[1] || l[1] == l[2] || l[0] == l[2];
      const double tol = repeated ? 1e-7 : 1e-10;
      const auto m = rotated(l, {1.0, 2.0, -0.5}, th);
      EXPECT_NEAR(sph::smallest_eigenvalue_sym3(m), *std::min_element(l.begin(), l.end()), tol)
          << l[0] << " " << l[1] << " " << l[2] << " th " << th;
    }
  // Consistency with the 2D formula for a block-diagonal matrix.
  EXPECT_NEAR(sph::smallest_eigenvalue_sym3({5, 2, 0, 2, 0, 7}),
              sph::smallest_eigenvalue_sym2(5, 2, 2), 1e-12);
}

// The density-gradient pass's eigenvalue (no acos, cos) against the closed form: within 1e-10 on
// well separated spectra, 1e-7 where two eigenvalues meet (both methods lose digits there), and
// equal to the last bit within 1e-6 of each threshold lambda is compared with.
TEST(Eigenvalue, Sym3FastAgreesWithClosedForm) {
  std::mt19937 rng(2026);
  std::uniform_real_distribution<double> eig(-0.5, 2.0), ang(0.0, 6.283), ax(-1.0, 1.0);
  double worst = 0;
  for (int k = 0; k < 20000; ++k) {
    std::array<double, 3> l = {eig(rng), eig(rng), eig(rng)};
    const auto m = rotated(l, {ax(rng), ax(rng), ax(rng) + 1e-3}, ang(rng));
    std::sort(l.begin(), l.end());
    const double gap = std::min(l[1] - l[0], l[2] - l[1]);
    const double fast = sph::smallest_eigenvalue_sym3_fast(m);
    const double exact = sph::smallest_eigenvalue_sym3(m);
    ASSERT_NEAR(fast, exact, gap > 1e-3 ? 1e-10 : 1e-7) << l[0] << " " << l[1] << " " << l[2];
    if (gap > 1e-3)
      worst = std::max(worst, std::abs(fast - exact));
  }
  EXPECT_LT(worst, 1e-11);
  for (const double t :
       {sph::lambda_renormalise, double(sph::lambda_surface), double(sph::lambda_interior)})
    for (const double off : {-9e-7, -1e-9, 0.0, 1e-9, 9e-7})
      for (double th : {0.1, 0.7, 2.0}) {
        const auto m = rotated({t + off, 1.0, 1.2}, {1.0, 2.0, -0.5}, th);
        EXPECT_EQ(sph::smallest_eigenvalue_sym3_fast(m), sph::smallest_eigenvalue_sym3(m))
            << t << " " << off << " " << th;
      }
  for (const auto &m : {std::array<double, 6>{3, 0, 0, 1, 0, 2},
                        {2, -1, 0, 2, -1, 2},
                        {1, 1, 1, 1, 1, 1},
                        {2, 1, 1, 2, 1, 2},
                        {0, 2, 0, 0, 0, 1}})
    EXPECT_NEAR(sph::smallest_eigenvalue_sym3_fast(m), sph::smallest_eigenvalue_sym3(m), 1e-12);
}

// ---------------------------------------------------------------------------------------------
// (b) Renormalised density gradient and lambda on a lattice block (no solids: all faces free)

template <int D> struct LatticeBlock {
  ParticleStore<D> ps;
  CellGrid<D> grid;
  WendlandC2<D> kernel;
  int n;
  double dx;

  LatticeBlock(int n_, double dx_, double h_over_dx, std::array<double, 3> grad_coef)
      : kernel(h_over_dx * dx_), n(n_), dx(dx_) {
    const double rho0 = 1000;
    std::array<int, 3> k{0, 0, 0};
    const int nz = D == 3 ? n : 1;
    for (k[2] = 0; k[2] < nz; ++k[2])
      for (k[1] = 0; k[1] < n; ++k[1])
        for (k[0] = 0; k[0] < n; ++k[0]) {
          std::array<Real, D> x;
          double lin = 1;
          for (int d = 0; d < D; ++d) {
            x[d] = Real((k[d] + 0.5) * dx);
            lin += grad_coef[d] * double(x[d]);
          }
          const Real rho = Real(rho0 * lin);
          ps.add(x, Kind::fluid, rho, 0, Real(double(rho) * std::pow(dx, D)));
        }
    sph::WorkLayout l;
    l.free_surface = true;
    ps.set_layout(l);
    std::array<double, D> lo, hi;
    lo.fill(-2 * kernel.support);
    hi.fill(n * dx + 2 * kernel.support);
    grid.setup(lo, hi, kernel.support);
    grid.sort(ps);
  }
  /// Distance of particle i from the block's faces (and from the top face only).
  double depth(std::size_t i) const {
    double d = 1e9;
    for (int a = 0; a < D; ++a)
      d = std::min({d, double(ps.pos[a][i]), n * dx - double(ps.pos[a][i])});
    return d;
  }
  double below_top(std::size_t i) const { return n * dx - double(ps.pos[D - 1][i]); }
  double side_depth(std::size_t i) const {
    double d = 1e9;
    for (int a = 0; a < D - 1; ++a)
      d = std::min({d, double(ps.pos[a][i]), n * dx - double(ps.pos[a][i])});
    return d;
  }
};

template <int D> void check_density_gradient(int n, double h_over_dx, std::array<double, 3> gc) {
  const double dx = 0.01, rho0 = 1000;
  LatticeBlock<D> b(n, dx, h_over_dx, gc);
  sph::density_gradient(b.ps, b.grid, b.kernel);
  const double support = b.kernel.support;
  double gnorm = 0;
  for (int d = 0; d < D; ++d)
    gnorm += rho0 * gc[d] * rho0 * gc[d];
  gnorm = std::sqrt(gnorm);
  std::size_t interior = 0, top = 0;
  double worst_rel = 0, min_lam = 1e9, max_lam = -1e9, max_top_lam = -1e9;
  for (std::size_t i = 0; i < b.ps.size(); ++i) {
    if (b.depth(i) > support) {
      ++interior;
      for (int d = 0; d < D; ++d) {
        const double err = std::abs(double(b.ps.grad_rho[d][i]) - rho0 * gc[d]) / gnorm;
        worst_rel = std::max(worst_rel, err);
      }
      min_lam = std::min(min_lam, double(b.ps.lambda[i]));
      max_lam = std::max(max_lam, double(b.ps.lambda[i]));
    }
    if (b.below_top(i) < dx && b.side_depth(i) > support) {
      ++top;
      max_top_lam = std::max(max_top_lam, double(b.ps.lambda[i]));
      // The normal -sum grad W V points out of the fluid, here up.
      const auto nrm = sph::surface_normal(b.ps, b.grid, b.kernel, i);
      EXPECT_GT(nrm[D - 1], 0.0f);
      for (int d = 0; d < D - 1; ++d)
        EXPECT_LT(std::abs(nrm[d]), 1e-3f * nrm[D - 1]);
    }
  }
  ASSERT_GT(interior, 10u);
  ASSERT_GT(top, 3u);
  EXPECT_LT(worst_rel, 1e-3) << D << "D, h/dx " << h_over_dx;
  // Lattice values: 0.974 (2D) / 0.979 (3D) at h/dx = 1.3, 0.997 / 1.0006 at 1.5, 0.999 at 2.
  EXPECT_GT(min_lam, 0.97) << D << "D, h/dx " << h_over_dx;
  EXPECT_LT(max_lam, 1.01) << D << "D, h/dx " << h_over_dx;
  EXPECT_LT(max_top_lam, 0.75) << D << "D, h/dx " << h_over_dx;
}

TEST(DensityGradient, LinearField2D) {
  check_density_gradient<2>(30, 2.0, {0.01, 0, 0});
  check_density_gradient<2>(30, 1.3, {0.01, 0, 0});
  check_density_gradient<2>(30, 1.5, {0.01, -0.02, 0});
}

TEST(DensityGradient, LinearField3D) {
  check_density_gradient<3>(14, 1.5, {0.01, 0, 0});
  check_density_gradient<3>(14, 1.3, {0.01, 0.02, -0.005});
}

// B^-1 G is exact for a linear field on any particle distribution: jitter the lattice so that
// the renormalisation matrix has off-diagonal terms.
template <int D> void check_jittered_gradient(int n, double h_over_dx, std::array<double, 3> gc) {
  const double dx = 0.01, rho0 = 1000;
  LatticeBlock<D> b(n, dx, h_over_dx, gc);
  std::mt19937 rng(7 + D);
  std::uniform_real_distribution<double> jitter(-0.3 * dx, 0.3 * dx);
  for (std::size_t i = 0; i < b.ps.size(); ++i) {
    double lin = 1;
    for (int d = 0; d < D; ++d) {
      b.ps.pos[d][i] = Real(b.ps.pos[d][i] + jitter(rng));
      lin += gc[d] * double(b.ps.pos[d][i]);
    }
    b.ps.rho[i] = Real(rho0 * lin);
    b.ps.mass[i] = Real(double(b.ps.rho[i]) * std::pow(dx, D) * (1 + 0.2 * jitter(rng) / dx));
  }
  b.grid.sort(b.ps);
  sph::density_gradient(b.ps, b.grid, b.kernel);
  double gnorm = 0;
  for (int d = 0; d < D; ++d)
    gnorm += rho0 * gc[d] * rho0 * gc[d];
  gnorm = std::sqrt(gnorm);
  double worst = 0, max_lambda_dev = 0;
  std::size_t checked = 0;
  for (std::size_t i = 0; i < b.ps.size(); ++i) {
    if (b.depth(i) < 1.5 * b.kernel.support)
      continue;
    ++checked;
    for (int d = 0; d < D; ++d)
      worst = std::max(worst, std::abs(double(b.ps.grad_rho[d][i]) - rho0 * gc[d]) / gnorm);
    max_lambda_dev = std::max(max_lambda_dev, std::abs(1.0 - double(b.ps.lambda[i])));
  }
  ASSERT_GT(checked, 10u);
  EXPECT_LT(worst, 2e-3) << D << "D, h/dx " << h_over_dx;
  // The jitter makes B clearly differ from the identity, so the test exercises B^-1.
  EXPECT_GT(max_lambda_dev, 0.02);
}

TEST(DensityGradient, LinearFieldJittered) {
  check_jittered_gradient<2>(30, 1.5, {0.01, -0.02, 0});
  check_jittered_gradient<3>(14, 1.5, {0.01, 0.02, -0.005});
}

// Ghosts do not get a gradient; a constant field has none.
TEST(DensityGradient, ConstantFieldAndGhosts) {
  LatticeBlock<2> b(20, 0.01, 2.0, {0, 0, 0});
  for (std::size_t i = 0; i < b.ps.size(); i += 7)
    b.ps.kind[i] = static_cast<std::uint8_t>(Kind::ghost);
  sph::density_gradient(b.ps, b.grid, b.kernel);
  for (std::size_t i = 0; i < b.ps.size(); ++i) {
    EXPECT_EQ(b.ps.grad_rho[0][i], 0.0f);
    EXPECT_EQ(b.ps.grad_rho[1][i], 0.0f);
    if (b.ps.kind_of(i) == Kind::ghost) {
      EXPECT_EQ(b.ps.lambda[i], 1.0f);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// (c) Free-surface detection on a resting block in a tank

Scene resting_scene() {
  Scene s;
  s.dx = 0.02;
  s.fx1 = 0.8;
  s.fz1 = 0.3;
  s.fluid_extra = "expected_depth = 0.3\n";
  s.slip = "free-slip";
  return s;
}

TEST(FreeSurface, TopLayerOfRestingBlock) {
  const Scene s = resting_scene();
  const sph::Case c = make_case(s);
  ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  sph::WorkLayout l;
  l.free_surface = true;
  ps.set_layout(l);
  const WendlandC2<2> k(c.h_over_dx * c.dx);
  CellGrid<2> grid;
  grid.setup({-0.2, -0.2}, {1.0, 0.8}, k.support);
  grid.sort(ps);
  sph::density_gradient(ps, grid, k);
  sph::free_surface(ps, grid, k);
  const double top = s.fz1 - s.dx / 2;
  std::size_t top_count = 0, second_count = 0, deep_count = 0, low_lambda_deep = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], z = ps.pos[1][i];
    if (ps.kind_of(i) != Kind::fluid) {
      EXPECT_EQ(ps.surface[i], 0) << "ghost flagged at " << x << ", " << z;
      continue;
    }
    const double layers_down = (top - z) / s.dx;
    if (layers_down < 0.25) {
      // The whole top layer, the corners at the walls included.
      EXPECT_EQ(ps.surface[i], 1) << "top layer not flagged at x = " << x;
      EXPECT_LT(ps.lambda[i], sph::lambda_interior);
      EXPECT_GT(sph::surface_normal(ps, grid, k, i)[1], 0.0f);
      ++top_count;
    } else if (layers_down < 1.25) {
      // One layer down: lambda is ambiguous (~0.7) but the particle above fills the scan cone.
      EXPECT_EQ(ps.surface[i], 0) << "second layer flagged at x = " << x;
      ++second_count;
    } else if (layers_down > 2.75) {
      EXPECT_EQ(ps.surface[i], 0) << "flagged " << layers_down << " layers down at " << x << ", "
                                  << z << " (lambda " << ps.lambda[i] << ")";
      ++deep_count;
      // Near the walls and the floor, the ghosts complete the support: lambda stays interior.
      low_lambda_deep += ps.lambda[i] < sph::lambda_interior;
    } else {
      EXPECT_EQ(ps.surface[i], 0) << "flagged two layers down at " << x;
    }
  }
  EXPECT_EQ(top_count, 40u);
  EXPECT_EQ(second_count, 40u);
  EXPECT_EQ(deep_count, 40u * 12u);
  EXPECT_EQ(low_lambda_deep, 0u);
}

// The solver switches the detection on for a scene with solids and Eq. 6, and its flags after a
// step mark the top layer.
// The force logged on a solid is the reaction of what the fluid felt: with Eq. 6 for every pair
// (walls without tension) a field of tension gives the walls no pressure force at all, while
// with tension they feel it; a field of compression is the same either way.
TEST(BodyForce, Eq6ClipsTheWallsTensionAsTheMomentumEquationDoes) {
  const OneThread one_thread;
  const sph::Case c = make_case(resting_scene());
  Solver<2> solver = make_solver(c);
  solver.advance(1e9); // sorts the particles and builds the cell grid
  ParticleStore<2> ps = solver.particles();
  std::uint8_t floor = 255;
  for (std::size_t i = 0; i < ps.size() && floor == 255; ++i)
    if (ps.kind_of(i) == Kind::ghost && ps.pos[1][i] < 0 && ps.pos[0][i] > 0.3 &&
        ps.pos[0][i] < 0.5)
      floor = ps.body[i];
  ASSERT_NE(floor, 255);
  sph::Physics tension = solver.physics(), no_tension = tension;
  tension.wall_tension = true;
  tension.negative_pressure_treatment = false;
  no_tension.wall_tension = false;
  auto force = [&](const sph::Physics &phy) {
    return sph::body_force<2>(ps, solver.grid(), solver.kernel(), phy, floor).pressure;
  };
  for (auto &p : ps.p)
    p = -500.0f; // tension everywhere
  const auto pulled = force(tension), clipped = force(no_tension);
  EXPECT_GT(pulled[1], 1.0); // the water pulls the floor up
  EXPECT_EQ(clipped[0], 0.0);
  EXPECT_EQ(clipped[1], 0.0);
  // Eq. 6 off, the walls' tension setting is moot: nothing is clipped.
  sph::Physics off = no_tension;
  off.negative_pressure_treatment = false;
  EXPECT_EQ(force(off), pulled);
  for (auto &p : ps.p)
    p = 500.0f; // compression everywhere
  const auto pushed = force(tension), pushed_clipped = force(no_tension);
  EXPECT_LT(pushed[1], -1.0); // and pushes it down
  EXPECT_EQ(pushed[0], pushed_clipped[0]);
  EXPECT_EQ(pushed[1], pushed_clipped[1]);
}

TEST(FreeSurface, SolverUsesDetection) {
  const OneThread one_thread;
  Scene s = resting_scene();
  const sph::Case c = make_case(s);
  Solver<2> solver = make_solver(c);
  EXPECT_TRUE(solver.features().ghosts);
  EXPECT_TRUE(solver.features().free_surface);
  EXPECT_TRUE(solver.physics().negative_pressure_treatment);
  solver.advance(1e9);
  const auto &ps = solver.particles();
  ASSERT_EQ(ps.surface.size(), ps.size());
  std::size_t top = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], z = ps.pos[1][i];
    if (ps.kind_of(i) == Kind::fluid && z > s.fz1 - s.dx && x > 0.1 && x < 0.7) {
      EXPECT_EQ(ps.surface[i], 1) << x << ", " << z;
      ++top;
    }
    if (z < s.fz1 - 3.5 * s.dx) {
      EXPECT_EQ(ps.surface[i], 0) << x << ", " << z;
    }
  }
  EXPECT_GT(top, 20u);

  // Without Eq. 6 the field is not even allocated.
  s.numerics_extra = "negative_pressure_treatment = false\n";
  const sph::Case c2 = make_case(s);
  Solver<2> plain = make_solver(c2);
  EXPECT_FALSE(plain.features().free_surface);
  EXPECT_TRUE(plain.particles().surface.empty());
  EXPECT_FALSE(plain.physics().negative_pressure_treatment);
  // Nor where the walls carry no tension: Eq. 6 then clips every fluid-ghost pair, no flag read.
  s.numerics_extra = "wall_tension = false\n";
  Solver<2> no_tension = make_solver(make_case(s));
  EXPECT_TRUE(no_tension.physics().negative_pressure_treatment);
  EXPECT_FALSE(no_tension.features().free_surface);
  no_tension.advance(1e9);
  EXPECT_TRUE(no_tension.particles().surface.empty());
}

// The logged force on a solid reads the free-surface flags after sph-run's refresh() has sorted
// the particles again: refresh_pressure() detects them for that order, the flags a detection of
// the same state gives.
TEST(FreeSurface, FlagsFollowTheParticlesToTheLoggedForce) {
  const OneThread one_thread;
  const sph::Case c = make_case(dam_scene());
  Solver<2> solver = make_solver(c);
  ASSERT_TRUE(solver.features().free_surface);
  run_steps(solver, 60);
  const std::vector<std::uint8_t> before(solver.particles().surface.begin(),
                                         solver.particles().surface.end());
  std::vector<std::uint32_t> id_before(solver.particles().id.begin(), solver.particles().id.end());
  solver.refresh();
  // The collapse moves particles between cells within a step: the order has changed.
  EXPECT_NE(id_before,
            std::vector<std::uint32_t>(solver.particles().id.begin(), solver.particles().id.end()));
  solver.refresh_pressure();
  ParticleStore<2> fresh = solver.particles();
  sph::density_gradient(fresh, solver.grid(), solver.kernel());
  sph::free_surface(fresh, solver.grid(), solver.kernel());
  std::size_t flagged = 0;
  for (std::size_t i = 0; i < fresh.size(); ++i)
    flagged += fresh.surface[i];
  EXPECT_GT(flagged, 20u);
  EXPECT_EQ(solver.particles().surface, fresh.surface);
  // The flags of the step's first stage, left in place, belong to other particles now.
  EXPECT_NE(before, fresh.surface);
}

// ---------------------------------------------------------------------------------------------
// (d) Determinism: repeat runs and thread counts give bitwise identical states

ParticleStore<2> dam_run(int threads, int steps) {
  ThreadGuard guard;
  if (threads > 0)
    omp_set_num_threads(threads);
  const sph::Case c = make_case(dam_scene());
  Solver<2> s = make_solver(c);
  run_steps(s, steps);
  EXPECT_EQ(s.step(), steps);
  return s.particles();
}

TEST(Determinism, Repeat2D) {
  const ParticleStore<2> a = dam_run(1, 200);
  // The run is not trivial: the column has collapsed noticeably.
  double front = 0;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (a.kind_of(i) == Kind::fluid)
      front = std::max(front, double(a.pos[0][i]));
  std::printf("[ info ] dam front after 200 steps: x = %.4f m\n", front);
  EXPECT_GT(front, 0.3);
  expect_bitwise_same(a, dam_run(1, 200), "repeat");
}

// Thread counts: 5 steps from the start, and a developed flow (200 steps on one thread)
// continued for 5 steps with one and with two threads. Only short stretches run on two threads:
// on a loaded machine every OpenMP barrier of a two-thread team can cost a scheduler time slice.
TEST(Determinism, ThreadCounts2D) {
  expect_bitwise_same(dam_run(1, 5), dam_run(2, 5), "from the start, 1 vs 2 threads");
  const sph::Case c = make_case(dam_scene());
  Solver<2> developed = make_solver(c);
  {
    const OneThread one_thread;
    run_steps(developed, 200);
  }
  auto continue_with = [&](int threads) {
    ThreadGuard guard;
    omp_set_num_threads(threads);
    Solver<2> s = developed; // a copy of the whole solver state
    run_steps(s, 5);
    EXPECT_EQ(s.step(), 205);
    return s.particles();
  };
  const ParticleStore<2> one = continue_with(1);
  expect_bitwise_same(one, continue_with(2), "developed flow, 1 vs 2 threads");
  expect_bitwise_same(one, continue_with(1), "developed flow, repeat");
}

TEST(Determinism, ThreadCounts3D) {
  const std::string text = R"([scene]
name = "dam3"
dimension = 3
[fluid]
gravity = [0.0, 0.0, -9.81]
expected_depth = 0.12
[geometry]
dx = 0.02
[geometry.tank]
min = [0.0, 0.0, 0.0]
max = [0.24, 0.08, 0.2]
slip = "no-slip"
[[geometry.fluid]]
min = [0.0, 0.0, 0.0]
max = [0.08, 0.08, 0.12]
[numerics]
h_over_dx = 1.3
integrator = "symplectic"
t_end = 1.0
)";
  const sph::Case c = sph::parse_case(text, "test.toml");
  auto run = [&](int threads) {
    ThreadGuard guard;
    omp_set_num_threads(threads);
    Solver<3> s(c, geom::fill_box_scene<3>(c, nullptr));
    run_steps(s, 5);
    return s.particles();
  };
  const ParticleStore<3> a = run(1);
  expect_bitwise_same(a, run(2), "3D, 2 threads");
}

// ---------------------------------------------------------------------------------------------
// (e) Conservation

std::vector<Real> by_id(const ParticleStore<2> &ps, const std::vector<Real> &f) {
  std::vector<Real> out(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i)
    out[ps.id[i]] = f[i];
  return out;
}

TEST(Conservation, MassAndParticleCount) {
  const OneThread one_thread;
  const sph::Case c = make_case(dam_scene());
  Solver<2> s = make_solver(c);
  const std::size_t n0 = s.particles().size(), nf0 = s.fluid_count();
  const std::vector<Real> m0 = by_id(s.particles(), s.particles().mass);
  double total0 = 0;
  for (Real m : m0)
    total0 += m;
  run_steps(s, 30);
  EXPECT_EQ(s.particles().size(), n0);
  EXPECT_EQ(s.fluid_count(), nf0);
  const std::vector<Real> m1 = by_id(s.particles(), s.particles().mass);
  EXPECT_TRUE(bit_equal(m0, m1));
  double total1 = 0;
  for (Real m : m1)
    total1 += m;
  EXPECT_EQ(total0, total1);
}

/// A gravity-free blob at rest density with a swirling, expanding velocity field.
Scene blob_scene(double fx0, double fz0) {
  Scene s;
  s.dx = 0.01;
  s.tank_x = 0.6;
  s.tank_z = 0.6;
  s.fx0 = fx0;
  s.fz0 = fz0;
  s.fx1 = fx0 + 0.2;
  s.fz1 = fz0 + 0.2;
  s.gravity = "[0.0, 0.0]";
  s.fluid_extra = "expected_velocity = 1.0\n";
  s.open_top = false;
  s.integrator = "symplectic";
  return s;
}

void stir(ParticleStore<2> &ps, double cx, double cz, double u_drift) {
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind_of(i) != Kind::fluid)
      continue;
    const double x = ps.pos[0][i] - cx, z = ps.pos[1][i] - cz;
    ps.vel[0][i] = Real(u_drift - 2.0 * z + 0.5 * x + 0.3 * std::sin(40 * z));
    ps.vel[1][i] = Real(2.0 * x + 0.5 * z + 0.2 * std::cos(30 * x));
  }
}

struct Momentum {
  double px = 0, pz = 0, abs = 0; // fluid momentum, and sum of m |u|
};

Momentum fluid_momentum(const ParticleStore<2> &ps) {
  Momentum m;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.kind_of(i) == Kind::fluid) {
      m.px += double(ps.mass[i]) * ps.vel[0][i];
      m.pz += double(ps.mass[i]) * ps.vel[1][i];
      m.abs += double(ps.mass[i]) * std::hypot(double(ps.vel[0][i]), double(ps.vel[1][i]));
    }
  return m;
}

TEST(Conservation, MomentumOfFreeBlob) {
  const OneThread one_thread;
  const sph::Case c = make_case(blob_scene(0.2, 0.2));
  ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  stir(ps, 0.3, 0.3, 0.1);
  Solver<2> s(c, std::move(ps));
  s.refresh();
  const Momentum m0 = fluid_momentum(s.particles());
  ASSERT_GT(m0.abs, 1.0);
  // One step: the symplectic corrector sets u = u0 + dt a*, so the momentum change equals
  // sum m a* dt, and the pair forces between fluid particles cancel (no ghost is within reach).
  std::vector<Real> u0x = by_id(s.particles(), s.particles().vel[0]);
  std::vector<Real> u0z = by_id(s.particles(), s.particles().vel[1]);
  const double dt = s.advance(1e9);
  const auto &p = s.particles();
  double dpx = 0, dpz = 0, fx = 0, fz = 0, fabs_sum = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (p.kind_of(i) != Kind::fluid)
      continue;
    const double m = p.mass[i];
    dpx += m * (double(p.vel[0][i]) - u0x[p.id[i]]);
    dpz += m * (double(p.vel[1][i]) - u0z[p.id[i]]);
    fx += m * p.acc[0][i] * dt;
    fz += m * p.acc[1][i] * dt;
    fabs_sum += m * std::hypot(double(p.acc[0][i]), double(p.acc[1][i])) * dt;
  }
  ASSERT_GT(fabs_sum, 0.0);
  const double roundoff = 1e-6 * m0.abs; // float round-off of u0 + dt a per particle
  EXPECT_NEAR(dpx, fx, roundoff);
  EXPECT_NEAR(dpz, fz, roundoff);
  // Internal forces cancel: the net force is round-off compared with the sum of |forces|.
  EXPECT_LT(std::abs(fx), 1e-4 * fabs_sum);
  EXPECT_LT(std::abs(fz), 1e-4 * fabs_sum);
  // Over many steps the total momentum stays put (the blob does not reach the walls).
  run_steps(s, 40);
  const Momentum m1 = fluid_momentum(s.particles());
  EXPECT_NEAR(m1.px, m0.px, 1e-4 * m0.abs);
  EXPECT_NEAR(m1.pz, m0.pz, 1e-4 * m0.abs);
  EXPECT_GT(s.time(), 0.0);
}

// A blob thrown against the left wall: the wall pushes back (x-momentum grows towards +x),
// and the per-step momentum change still equals sum m a dt.
TEST(Conservation, WallPushesBack) {
  const OneThread one_thread;
  const sph::Case c = make_case(blob_scene(0.0, 0.2));
  ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.kind_of(i) == Kind::fluid)
      ps.vel[0][i] = -0.5f;
  Solver<2> s(c, std::move(ps));
  s.refresh();
  const Momentum m0 = fluid_momentum(s.particles());
  EXPECT_LT(m0.px, 0.0);
  double sum_fx = 0;
  for (int k = 0; k < 30; ++k) {
    std::vector<Real> u0x = by_id(s.particles(), s.particles().vel[0]);
    const double dt = s.advance(1e9);
    const auto &p = s.particles();
    double dpx = 0, fx = 0;
    for (std::size_t i = 0; i < p.size(); ++i)
      if (p.kind_of(i) == Kind::fluid) {
        dpx += double(p.mass[i]) * (double(p.vel[0][i]) - u0x[p.id[i]]);
        fx += double(p.mass[i]) * p.acc[0][i] * dt;
      }
    EXPECT_NEAR(dpx, fx, 1e-6 * m0.abs + 1e-4 * std::abs(fx)) << "step " << k;
    sum_fx += fx;
  }
  EXPECT_GT(sum_fx, 0.0);
  const Momentum m1 = fluid_momentum(s.particles());
  EXPECT_GT(m1.px, m0.px + 0.05 * std::abs(m0.px));
  EXPECT_NEAR(m1.px - m0.px, sum_fx, 1e-6 * m0.abs * 30 + 1e-3 * sum_fx);
}

// ---------------------------------------------------------------------------------------------
// (f) Restart from a snapshot, and resume through run_case

TEST(Restart, SnapshotRoundTripContinuesBitwise) {
  const OneThread one_thread;
  TempDir tmp;
  const sph::Case c = make_case(dam_scene());
  Solver<2> a = make_solver(c);
  run_steps(a, 40);
  const fs::path file = tmp.path() / "mid.h5";
  sph::SnapshotMeta meta;
  meta.time = a.time();
  meta.step = a.step();
  meta.dx = c.dx;
  meta.h = a.physics().h;
  meta.c0 = a.physics().c0;
  meta.rho0 = c.density;
  meta.case_text = c.source_text;
  meta.case_name = c.name;
  sph::write_snapshot(file, a.particles(), meta);

  ParticleStore<2> back;
  sph::SnapshotMeta mback;
  sph::read_snapshot(file, back, mback);
  EXPECT_EQ(mback.step, 40);
  EXPECT_EQ(mback.time, a.time());
  Solver<2> b(c, std::move(back), mback.time, mback.step);
  EXPECT_EQ(b.time(), a.time());
  expect_bitwise_same(a.particles(), b.particles(), "after read");
  for (int k = 0; k < 40; ++k) {
    const double dta = a.advance(2e-3), dtb = b.advance(2e-3);
    ASSERT_EQ(dta, dtb) << "step " << k;
  }
  EXPECT_EQ(a.step(), 80);
  EXPECT_EQ(b.step(), 80);
  EXPECT_EQ(a.time(), b.time());
  expect_bitwise_same(a.particles(), b.particles(), "restarted");
}

// The same without a tank: a falling, spreading blob. The cell grid must come from the case, not
// from the particles' current extent, or a restarted solver would get another grid.
TEST(Restart, TanklessSceneContinuesBitwise) {
  const OneThread one_thread;
  const sph::Case c = sph::parse_case(R"([scene]
name = "blob"
dimension = 2
[fluid]
gravity = [0.0, -9.81]
expected_velocity = 1.0
[geometry]
dx = 0.01
[[geometry.fluid]]
min = [0.0, 0.0]
max = [0.2, 0.2]
[numerics]
h_over_dx = 1.3
t_end = 1.0
)",
                                      "test.toml");
  ParticleStore<2> init = geom::fill_box_scene<2>(c, nullptr);
  stir(init, 0.1, 0.1, 0.3);
  Solver<2> a(c, std::move(init));
  run_steps(a, 60);
  TempDir tmp;
  const fs::path file = tmp.path() / "mid.h5";
  sph::SnapshotMeta meta;
  meta.time = a.time();
  meta.step = a.step();
  sph::write_snapshot(file, a.particles(), meta);
  ParticleStore<2> back;
  sph::SnapshotMeta mback;
  sph::read_snapshot(file, back, mback);
  Solver<2> b(c, std::move(back), mback.time, mback.step);
  for (int k = 0; k < 40; ++k)
    ASSERT_EQ(a.advance(1e9), b.advance(1e9)) << "step " << k;
  expect_bitwise_same(a.particles(), b.particles(), "tankless restart");
}

TEST(Restart, RunCaseResumeMatchesOneGo) {
  const OneThread one_thread;
  TempDir tmp;
  Scene s = dam_scene();
  s.t_end = 0.06;
  s.snapshot_interval = 0.03;
  const sph::Case full = make_case(s);
  s.t_end = 0.03;
  const sph::Case half = make_case(s);

  // Initial particles as kcs-prep would write them.
  const fs::path init = tmp.path() / "particles.h5";
  {
    geom::FillReport rep;
    const ParticleStore<2> ps = geom::fill_box_scene<2>(full, &rep);
    sph::SnapshotMeta m;
    m.dx = full.dx;
    m.h = rep.h;
    m.c0 = rep.c0;
    m.rho0 = full.density;
    m.case_text = full.source_text;
    m.case_name = full.name;
    sph::write_snapshot(init, ps, m);
  }

  sph::RunOptions one;
  one.out_dir = tmp.path() / "one";
  one.input = init;
  const sph::RunResult r1 = sph::run_case(full, one);
  EXPECT_GE(r1.t, 0.06 - 1e-12);

  sph::RunOptions first;
  first.out_dir = tmp.path() / "two";
  first.input = init;
  const sph::RunResult r2a = sph::run_case(half, first);
  EXPECT_NEAR(r2a.t, 0.03, 1e-12);
  sph::RunOptions second;
  second.out_dir = first.out_dir;
  second.input = first.out_dir / sph::snapshot_name(1);
  second.resume = true;
  const sph::RunResult r2b = sph::run_case(full, second);
  EXPECT_EQ(r2a.steps + r2b.steps, r1.steps);

  for (int k : {1, 2}) {
    ParticleStore<2> pa, pb;
    sph::SnapshotMeta ma, mb;
    sph::read_snapshot(one.out_dir / sph::snapshot_name(k), pa, ma);
    sph::read_snapshot(first.out_dir / sph::snapshot_name(k), pb, mb);
    EXPECT_EQ(ma.time, mb.time) << "snapshot " << k;
    EXPECT_EQ(ma.step, mb.step) << "snapshot " << k;
    expect_bitwise_same(pa, pb, "snapshot " + std::to_string(k));
  }
}

// ---------------------------------------------------------------------------------------------
// (g) Hydrostatic tank

TEST(Hydrostatic, StillWaterTank2D) {
  const OneThread one_thread;
  Scene s;
  s.name = "still_water_coarse";
  s.dx = 0.02;
  s.tank_x = 0.8;
  s.tank_z = 0.6;
  s.fx1 = 0.8;
  s.fz1 = 0.4;
  s.fluid_extra = "expected_velocity = 0.0\nexpected_depth = 0.4\n";
  s.slip = "free-slip";
  s.numerics_extra = "h_over_dx = 2.0\n";
  s.t_end = 0.5;
  const sph::Case c = make_case(s);
  Solver<2> solver = make_solver(c);
  while (solver.time() < c.t_end - 1e-12)
    solver.advance(c.t_end - solver.time());
  EXPECT_NEAR(solver.time(), 0.5, 1e-12);
  solver.refresh();
  const auto &ps = solver.particles();
  const double g = 9.81, H = 0.4, rho0 = 1000;
  double num = 0, den = 0, umax = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind_of(i) != Kind::fluid)
      continue;
    const double pe = rho0 * g * (H - ps.pos[1][i]);
    num += (ps.p[i] - pe) * (ps.p[i] - pe);
    den += pe * pe;
    umax = std::max(umax, std::hypot(double(ps.vel[0][i]), double(ps.vel[1][i])));
  }
  const double l2 = std::sqrt(num / den);
  std::printf("[ info ] hydrostatic tank at t = 0.5 s: pressure L2 error %.4f, max speed %.4f "
              "m/s (limit %.4f)\n",
              l2, umax, 0.05 * std::sqrt(g * H));
  EXPECT_LT(l2, 0.03) << "relative L2 error of the pressure";
  EXPECT_LT(umax, 0.05 * std::sqrt(g * H)) << "max speed";
  EXPECT_EQ(solver.fluid_count(), 40u * 20u);
}

// Adami et al. (2012) ghost pressure on the hydrostatic initial state: the Shepard sum with the
// hydrostatic correction reproduces rho0 g (H - z) behind the walls, and the brute-force value of
// the formula to float round-off.
template <int D> void check_ghost_pressure(const sph::Case &c, double H) {
  ParticleStore<D> ps = geom::fill_box_scene<D>(c, nullptr);
  ps.set_layout(sph::WorkLayout{});
  const WendlandC2<D> k(c.h_over_dx * c.dx);
  CellGrid<D> grid;
  std::array<double, D> lo, hi;
  lo.fill(-0.2);
  hi.fill(0.6);
  grid.setup(lo, hi, k.support);
  grid.sort(ps);
  sph::pair_weights(ps, std::vector<bool>(256, false));
  sph::Physics phy;
  phy.rho0 = c.density;
  phy.c0 = sph::sound_speed(c);
  phy.h = k.h;
  phy.dx = c.dx;
  phy.g = c.gravity;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.kind_of(i) == Kind::ghost)
      ps.p[i] = -12345; // the pass must overwrite it
  sph::ghost_pressure(ps, grid, k, phy);
  const double g = std::abs(c.gravity[D - 1]), pscale = c.density * g * H;
  std::size_t checked = 0, empty = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind_of(i) != Kind::ghost)
      continue;
    double sw = 0, sp = 0;
    for (std::size_t j = 0; j < ps.size(); ++j) {
      if (ps.kind_of(j) != Kind::fluid)
        continue;
      Real r2 = 0;
      double corr = 0;
      for (int d = 0; d < D; ++d) {
        const Real e = ps.pos[d][i] - ps.pos[d][j];
        r2 += e * e;
        corr += c.gravity[d] * double(ps.rho[j]) * e;
      }
      const double w = k.W(r2);
      sw += w;
      sp += (ps.p[j] + corr) * w;
    }
    if (sw < 1e-6 * k.a) {
      EXPECT_EQ(ps.p[i], 0.0f) << "ghost without fluid neighbours";
      ++empty;
      continue;
    }
    EXPECT_NEAR(ps.p[i], sp / sw, 1e-5 * pscale);
    EXPECT_NEAR(ps.rho[i], phy.rho0 + ps.p[i] / (phy.c0 * phy.c0), 1e-6 * phy.rho0);
    const double z = ps.pos[D - 1][i];
    if (z < H - 2 * k.support) {
      // rho_f = rho0 (1 + O(1 %)) in the correction: a few Pa.
      EXPECT_NEAR(ps.p[i], c.density * g * (H - z), 3e-3 * pscale) << "ghost at z = " << z;
      ++checked;
    }
  }
  EXPECT_GT(checked, 50u);
  EXPECT_GT(empty, 0u); // the outer layers of the wall corners see no fluid
}

TEST(GhostPressure, HydrostaticExtrapolation2D) {
  const OneThread one_thread;
  check_ghost_pressure<2>(make_case(resting_scene()), 0.3);
}

TEST(GhostPressure, HydrostaticExtrapolation3D) {
  const OneThread one_thread;
  const std::string text = R"([scene]
name = "tank3"
dimension = 3
[fluid]
gravity = [0.0, 0.0, -9.81]
expected_depth = 0.2
[geometry]
dx = 0.02
[geometry.tank]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.12, 0.3]
[[geometry.fluid]]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.12, 0.2]
[numerics]
h_over_dx = 1.3
t_end = 1.0
)";
  check_ghost_pressure<3>(sph::parse_case(text, "test.toml"), 0.2);
}

// No-slip ghosts carry 2 u_w - u~ = -u~ (fixed walls); free-slip ghosts keep their velocity.
TEST(GhostPressure, NoSlipGhostVelocity) {
  for (bool no_slip : {true, false}) {
    const sph::Case c = make_case(resting_scene());
    ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
    ps.set_layout(sph::WorkLayout{});
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (ps.kind_of(i) == Kind::fluid) {
        ps.vel[0][i] = 0.3f;
        ps.vel[1][i] = -0.2f;
      }
    const WendlandC2<2> k(c.h_over_dx * c.dx);
    CellGrid<2> grid;
    grid.setup({-0.2, -0.2}, {1.0, 0.8}, k.support);
    grid.sort(ps);
    std::vector<bool> body_no_slip(256, false);
    body_no_slip[1] = no_slip;
    sph::pair_weights(ps, body_no_slip);
    sph::Physics phy;
    phy.c0 = sph::sound_speed(c);
    phy.h = k.h;
    phy.g = c.gravity;
    phy.no_slip = no_slip;
    sph::ghost_pressure(ps, grid, k, phy);
    std::size_t moved = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      if (ps.kind_of(i) != Kind::ghost)
        continue;
      EXPECT_EQ(ps.visc_weight[i], no_slip ? 1.0f : 0.0f);
      EXPECT_EQ(ps.fluid_weight[i], 0.0f);
      if (ps.vel[0][i] == 0.0f && ps.vel[1][i] == 0.0f)
        continue;
      ++moved;
      EXPECT_NEAR(ps.vel[0][i], -0.3f, 1e-6f);
      EXPECT_NEAR(ps.vel[1][i], 0.2f, 1e-6f);
    }
    if (no_slip)
      EXPECT_GT(moved, 100u);
    else
      EXPECT_EQ(moved, 0u);
  }
}

// A lone particle has no neighbours but itself, so it falls freely: both integrators are exact
// for a constant acceleration, up to float round-off.
TEST(Integrators, FreeFallIsExact) {
  const OneThread one_thread;
  for (const char *integrator : {"rk4", "symplectic"}) {
    const std::string text = std::string(R"([scene]
name = "drop"
dimension = 2
[fluid]
gravity = [0.0, -9.81]
expected_depth = 1.0
[geometry]
dx = 0.01
[[geometry.fluid]]
min = [0.0, 0.0]
max = [0.01, 0.01]
[numerics]
integrator = ")") + integrator +
                             "\"\nt_end = 1.0\n";
    const sph::Case c = sph::parse_case(text, "test.toml");
    ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
    ASSERT_EQ(ps.size(), 1u);
    const double x0 = ps.pos[0][0], z0 = ps.pos[1][0], rho = ps.rho[0];
    ps.vel[0][0] = 0.2f;
    ps.vel[1][0] = 0.5f;
    Solver<2> s(c, std::move(ps));
    EXPECT_FALSE(s.features().ghosts);
    while (s.time() < 0.05)
      s.advance(1e9);
    const double t = s.time();
    const auto &p = s.particles();
    // Round-off of float positions and velocities accumulated over up to ~400 steps.
    EXPECT_NEAR(p.pos[0][0], x0 + 0.2 * t, 2e-5) << integrator;
    EXPECT_NEAR(p.pos[1][0], z0 + 0.5 * t - 0.5 * 9.81 * t * t, 2e-5) << integrator;
    EXPECT_NEAR(p.vel[0][0], 0.2, 1e-5) << integrator;
    EXPECT_NEAR(p.vel[1][0], 0.5 - 9.81 * t, 1e-4) << integrator;
    EXPECT_EQ(p.rho[0], Real(rho)) << integrator;
    EXPECT_NEAR(p.acc[1][0], -9.81, 1e-6) << integrator;
  }
}

// ---------------------------------------------------------------------------------------------
// (h) Negative-pressure treatment (Eq. 6) between free-surface fluid and ghosts

struct WallConfig {
  ParticleStore<2> ps;
  CellGrid<2> grid;
  WendlandC2<2> kernel{0.013};
  sph::Physics phy;
  std::size_t i = 0, k = 0; // the surface particle and its fluid neighbour (i if none), sorted

  // A wall of ghosts below z = 0; fluid particle i just above it; optional fluid neighbour.
  WallConfig(Real p_fluid, Real p_ghost, bool with_neighbour) {
    const double dx = 0.01, rho0 = 1000, m = rho0 * dx * dx;
    for (int row = 0; row < 3; ++row)
      for (int col = -5; col <= 5; ++col)
        ps.add({Real((col + 0.1) * dx), Real(-(row + 0.5) * dx)}, Kind::ghost, Real(rho0), p_ghost,
               Real(m), 1);
    ps.add({Real(0.1 * dx), Real(0.5 * dx)}, Kind::fluid, Real(rho0), p_fluid, Real(m));
    if (with_neighbour)
      ps.add({Real(1.1 * dx), Real(0.5 * dx)}, Kind::fluid, Real(rho0), p_fluid, Real(m));
    sph::WorkLayout l;
    l.free_surface = true;
    ps.set_layout(l);
    grid.setup({-0.1, -0.1}, {0.1, 0.1}, kernel.support);
    grid.sort(ps);
    sph::pair_weights(ps, std::vector<bool>(256, false));
    for (std::size_t j = 0; j < ps.size(); ++j) {
      if (ps.kind_of(j) != Kind::fluid)
        continue;
      if (ps.pos[0][j] < Real(0.5 * dx))
        i = j;
      else
        k = j;
    }
    if (!with_neighbour)
      k = i;
    phy.rho0 = rho0;
    phy.c0 = 10;
    phy.h = kernel.h;
    phy.dx = dx;
    phy.delta = 0;
    phy.alpha = 0;
  }
  std::array<Real, 2> acc(bool treatment, bool surface_i, std::size_t who) {
    phy.negative_pressure_treatment = treatment;
    std::fill(ps.surface.begin(), ps.surface.end(), std::uint8_t(0));
    ps.surface[i] = surface_i;
    ps.surface[k] = surface_i;
    sph::continuity_momentum(ps, grid, kernel, phy);
    return {ps.acc[0][who], ps.acc[1][who]};
  }
};

TEST(NegativePressure, GhostsDoNotAttractSurfaceParticle) {
  WallConfig w(-500, -500, false);
  ASSERT_EQ(w.ps.kind_of(w.i), Kind::fluid);
  // Off: p_i + p_j < 0 pulls the particle towards the wall (down).
  const auto off = w.acc(false, true, w.i);
  EXPECT_LT(off[1], 0.0f);
  // On, at the free surface: the ghost pairs are cut, nothing pulls it down.
  const auto on = w.acc(true, true, w.i);
  EXPECT_GE(on[1], 0.0f);
  EXPECT_EQ(on[1], 0.0f); // the only neighbours are ghosts
  EXPECT_EQ(on[0], 0.0f);
  // On, but not a free-surface particle: Eq. 6 does not apply.
  const auto interior = w.acc(true, false, w.i);
  EXPECT_EQ(interior[1], off[1]);
}

TEST(NegativePressure, RepulsionUnchanged) {
  // p_i + p_j > 0: the wall pushes the particle away (up), with or without the treatment.
  WallConfig w(300, 500, false);
  const auto off = w.acc(false, true, w.i);
  const auto on = w.acc(true, true, w.i);
  EXPECT_GT(off[1], 0.0f);
  EXPECT_EQ(on[0], off[0]);
  EXPECT_EQ(on[1], off[1]);
  // Mixed signs with a negative sum still attract without the treatment and not with it.
  WallConfig m(-800, 300, false);
  EXPECT_LT(m.acc(false, true, m.i)[1], 0.0f);
  EXPECT_EQ(m.acc(true, true, m.i)[1], 0.0f);
}

TEST(NegativePressure, FluidPairsKeepTension) {
  // Two surface particles side by side with negative pressure: they still attract each other
  // (Eq. 6 only acts on fluid-ghost pairs), while the wall no longer pulls them down.
  WallConfig w(-500, -500, true);
  ASSERT_NE(w.i, w.k);
  const auto off = w.acc(false, true, w.i);
  const auto on = w.acc(true, true, w.i);
  EXPECT_GT(off[0], 0.0f); // towards k (+x)
  EXPECT_GT(on[0], 0.0f);
  EXPECT_LT(off[1], 0.0f);
  EXPECT_EQ(on[1], 0.0f);
  const auto on_k = w.acc(true, true, w.k);
  EXPECT_LT(on_k[0], 0.0f); // towards i (-x)
  EXPECT_EQ(on_k[1], 0.0f);
  // Action and reaction between the two fluid particles (equal masses and densities).
  EXPECT_NEAR(on[0], -on_k[0], 1e-5f * std::abs(on[0]));
}

} // namespace

// ---------------------------------------------------------------------------------------------
// The laminar viscosity term (Morris et al. 1997): on a lattice, nu * Laplacian of the velocity.
// A linear shear u_x = b z has none; a parabola u_x = a z^2 has nu * 2a everywhere inside.

template <int D> void check_morris(double b, double a, double expected_acc, double tol) {
  LatticeBlock<D> blk(D == 2 ? 30 : 14, 0.01, 2.0, {0, 0, 0});
  for (std::size_t i = 0; i < blk.ps.size(); ++i) {
    const double z = blk.ps.pos[D - 1][i];
    blk.ps.vel[0][i] = Real(b * z + a * z * z);
  }
  sph::pair_weights(blk.ps, std::vector<bool>(4, false));
  sph::Physics phy;
  phy.c0 = 10;
  phy.h = blk.kernel.h;
  phy.dx = blk.dx;
  phy.delta = 0;
  phy.alpha = 0;
  phy.nu = 1e-3;
  sph::continuity_momentum(blk.ps, blk.grid, blk.kernel, phy);
  double worst = 0;
  std::size_t checked = 0;
  for (std::size_t i = 0; i < blk.ps.size(); ++i) {
    if (blk.depth(i) < blk.kernel.support)
      continue;
    ++checked;
    worst = std::max(worst, std::abs(double(blk.ps.acc[0][i]) - expected_acc));
    for (int d = 1; d < D; ++d)
      EXPECT_NEAR(blk.ps.acc[d][i], 0.0, 1e-9);
  }
  ASSERT_GT(checked, 10u);
  EXPECT_LE(worst, tol) << D << "D, b = " << b << ", a = " << a;
}

TEST(LaminarViscosity, LinearShearHasNoViscousForce) {
  check_morris<2>(2.0, 0, 0.0, 1e-6);
  check_morris<3>(2.0, 0, 0.0, 1e-6);
}

TEST(LaminarViscosity, ParabolaGivesTwiceNuA) {
  // nu * 2a = 1e-3 * 2 * 50 = 0.1 m/s^2. Measured 1.5 % (2D) and 1.1 % (3D) low: the
  // regulariser eta^2 = 0.01 h^2 weakens the nearest neighbours' share (by 4 % at r = dx = h/2).
  check_morris<2>(0, 50.0, 0.1, 2e-3);
  check_morris<3>(0, 50.0, 0.1, 2e-3);
}

// The wall guard: a fluid particle that a step carried beyond a wall's face, or into an
// obstacle, is mirrored back with its velocity into the solid removed, and counted.
TEST(WallGuard, PutsBackAndCounts) {
  OneThread one;
  Scene s;
  s.obstacle_extra = "[[geometry.obstacle]]\nmin = [0.5, 0.0]\nmax = [0.52, 0.3]\n";
  const sph::Case c = make_case(s);
  ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  // Two fluid particles heading for the solids: one through the left wall, one into the plate.
  const std::array<Real, 2> a{Real(0.001), Real(0.3)}, b{Real(0.499), Real(0.1)};
  const std::size_t ia = ps.add(a, Kind::fluid, 1000, 0, Real(0.1));
  const std::size_t ib = ps.add(b, Kind::fluid, 1000, 0, Real(0.1));
  ps.vel[0][ia] = Real(-5);
  ps.vel[0][ib] = Real(5);
  const auto id_a = ps.id[ia], id_b = ps.id[ib];
  Solver<2> solver(c, std::move(ps));
  EXPECT_TRUE(solver.features().wall_guard);
  for (int k = 0; k < 20 && solver.reflected() < 2; ++k)
    solver.advance(1e-3);
  const auto &q = solver.particles();
  for (std::size_t i = 0; i < q.size(); ++i) {
    if (q.id[i] == id_a) {
      EXPECT_GE(q.pos[0][i], 0.0);
    }
    if (q.id[i] == id_b) {
      EXPECT_LE(q.pos[0][i], 0.5);
    }
  }
  EXPECT_GE(solver.reflected(), 2u);
  EXPECT_EQ(solver.counters().at("reflected"), double(solver.reflected()));
}

// A plate standing on the floor: a particle sliding along the floor into its foot is put back
// across the face it crossed (the plate's upstream face), not across the nearest face (the
// plate's bottom, which lies on the floor: the particle would stay between the plate's faces).
TEST(WallGuard, PlateOnTheFloorPutsBackAcrossTheFaceCrossed) {
  OneThread one;
  Scene s;
  s.obstacle_extra = "[[geometry.obstacle]]\nmin = [0.5, 0.0]\nmax = [0.52, 0.3]\n";
  const sph::Case c = make_case(s);
  ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  const std::array<Real, 2> a{Real(0.4999), Real(0.0003)};
  const std::size_t ia = ps.add(a, Kind::fluid, 1000, 0, Real(0.1));
  ps.vel[0][ia] = Real(5);
  const auto id = ps.id[ia];
  Solver<2> solver(c, std::move(ps));
  for (int k = 0; k < 20 && solver.reflected() < 1; ++k)
    solver.advance(1e-3);
  ASSERT_GE(solver.reflected(), 1u);
  const auto &q = solver.particles();
  for (std::size_t i = 0; i < q.size(); ++i)
    if (q.id[i] == id) {
      EXPECT_LE(q.pos[0][i], 0.5) << "z = " << q.pos[1][i];
      EXPECT_GE(q.pos[1][i], 0.0);
      EXPECT_LE(q.vel[0][i], 0.0f);
    }
}

// Trilinear interpolation reproduces a linear field and its gradient exactly, and says "outside"
// off the lattice.
TEST(SolidDistance, TrilinearIsExactForALinearField) {
  sph::SolidDistance f;
  f.origin = {0.1, -0.2, 0.3};
  f.spacing = 0.05;
  f.n = {5, 4, 6};
  f.phi.resize(5 * 4 * 6);
  auto lin = [](double x, double y, double z) { return 0.3 * x - 0.5 * y + 0.8 * z - 0.2; };
  for (int k = 0; k < 6; ++k)
    for (int j = 0; j < 4; ++j)
      for (int i = 0; i < 5; ++i)
        f.phi[(k * 4 + j) * 5 + i] = float(lin(0.1 + 0.05 * i, -0.2 + 0.05 * j, 0.3 + 0.05 * k));
  double v;
  for (const std::array<double, 3> x :
       {std::array<double, 3>{0.13, -0.11, 0.42}, std::array<double, 3>{0.29, -0.06, 0.54},
        std::array<double, 3>{0.1, -0.2, 0.3}, std::array<double, 3>{0.3, -0.05, 0.55}}) {
    if (!f.value(x, v)) { // the last point lies on the lattice's far corner: rounding may say out
      EXPECT_EQ(x[0], 0.3);
      continue;
    }
    EXPECT_NEAR(v, lin(x[0], x[1], x[2]), 1e-6);
    const auto g = f.gradient(x);
    EXPECT_NEAR(g[0], 0.3, 1e-4);
    EXPECT_NEAR(g[1], -0.5, 1e-4);
    EXPECT_NEAR(g[2], 0.8, 1e-4);
  }
  // Within one spacing outside, the edge value (the even extension at a symmetry plane); beyond,
  // outside.
  ASSERT_TRUE(f.value({0.2, -0.22, 0.4}, v));
  EXPECT_NEAR(v, lin(0.2, -0.2, 0.4), 1e-6);
  EXPECT_FALSE(f.value({0.04, 0.0, 0.4}, v));
  EXPECT_FALSE(f.value({0.2, 0.01, 0.4}, v)); // y beyond -0.2 + 4 * 0.05
}

// The hull's guard, on a sphere given by its distance field: a fluid particle that stepped into
// it is mirrored back out along the normal, with its inward velocity removed, and counted.
TEST(WallGuard, SolidDistanceFieldPutsBackOutOfASphere) {
  OneThread one;
  const std::string text = R"([scene]
name = "sphere"
dimension = 3
[fluid]
gravity = [0.0, 0.0, 0.0]
expected_depth = 0.12
expected_velocity = 1.0
[geometry]
dx = 0.02
[geometry.tank]
min = [0.0, 0.0, 0.0]
max = [0.4, 0.4, 0.4]
[[geometry.fluid]]
min = [0.0, 0.0, 0.0]
max = [0.1, 0.1, 0.1]
[numerics]
integrator = "symplectic"
t_end = 1.0
)";
  const sph::Case c = sph::parse_case(text, "test.toml");
  ParticleStore<3> ps = geom::fill_box_scene<3>(c, nullptr);
  // A sphere of radius 0.05 about (0.25, 0.25, 0.25), sampled at 0.01 m.
  const double R = 0.05, ctr = 0.25;
  sph::SolidDistance f;
  f.origin = {0.15, 0.15, 0.15};
  f.spacing = 0.01;
  f.n = {21, 21, 21};
  f.body = 2;
  f.exact_within = 1;
  for (int k = 0; k < 21; ++k)
    for (int j = 0; j < 21; ++j)
      for (int i = 0; i < 21; ++i)
        f.phi.push_back(float(
            std::hypot(0.15 + 0.01 * i - ctr, 0.15 + 0.01 * j - ctr, 0.15 + 0.01 * k - ctr) - R));
  // Just inside the surface, at 30 degrees from the x axis in the x-z plane, moving inwards.
  const double th = M_PI / 6, r0 = R - 0.004;
  const std::size_t ia =
      ps.add({Real(ctr - r0 * std::cos(th)), Real(ctr), Real(ctr - r0 * std::sin(th))}, Kind::fluid,
             1000, 0, Real(0.008));
  ps.vel[0][ia] = Real(2 * std::cos(th));
  ps.vel[2][ia] = Real(2 * std::sin(th));
  ps.vel[1][ia] = Real(0.5);
  const auto id = ps.id[ia];
  Solver<3> solver(c, std::move(ps));
  solver.guard_solid(f);
  solver.advance(1e-4);
  EXPECT_EQ(solver.reflected(), 1u);
  const auto &q = solver.particles();
  for (std::size_t i = 0; i < q.size(); ++i)
    if (q.id[i] == id) {
      const double dx = q.pos[0][i] - ctr, dy = q.pos[1][i] - ctr, dz = q.pos[2][i] - ctr;
      const double r = std::sqrt(dx * dx + dy * dy + dz * dz);
      EXPECT_GT(r, R);
      EXPECT_NEAR(r, R + 0.004, 0.002); // mirrored: as far outside as it was inside (+ the step)
      const double un = (q.vel[0][i] * dx + q.vel[1][i] * dy + q.vel[2][i] * dz) / r;
      // No velocity into the sphere left, up to the sampled field's normal against the exact
      // radial one (measured -8.4e-6 m/s of the 2 m/s that went in; bound 1e-3).
      EXPECT_GE(un, -1e-3);
      EXPECT_NEAR(q.vel[1][i], 0.5, 0.05); // the tangential part kept
    }
}

// Blow-up detection after a step: a particle faster than blowup_speed c0 stops the run with a
// message naming it, and the solver falls back to the state before the step.
TEST(BlowUp, NamesTheParticleAndKeepsTheStateBeforeTheStep) {
  OneThread one;
  for (const char *integrator : {"rk4", "symplectic"}) {
    Scene s = dam_scene();
    s.integrator = integrator;
    s.numerics_extra += "blowup_speed = 0.5\n";
    const sph::Case c = make_case(s);
    Solver<2> solver(c, geom::fill_box_scene<2>(c, nullptr));
    run_steps(solver, 3);
    ParticleStore<2> &ps = const_cast<ParticleStore<2> &>(solver.particles());
    std::size_t i = 0;
    while (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
      ++i;
    ps.vel[0][i] = Real(0.6 * solver.physics().c0);
    const auto id = ps.id[i];
    solver.refresh(); // the order advance() will see
    const ParticleStore<2> before = solver.particles();
    const double t = solver.time();
    const auto step = solver.step();
    try {
      solver.advance(1e9);
      ADD_FAILURE() << integrator << ": no BlowUpError";
    } catch (const sph::BlowUpError &e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("particle id " + std::to_string(id)), std::string::npos) << msg;
      EXPECT_NE(msg.find("numerics.blowup_speed"), std::string::npos) << msg;
    }
    EXPECT_EQ(solver.time(), t);
    EXPECT_EQ(solver.step(), step);
    const ParticleStore<2> &after = solver.particles();
    ASSERT_EQ(after.size(), before.size());
    // The fluid's state is the one before the step; the ghosts' velocity and density are derived
    // fields (the ghost pressure pass sets them at every evaluation).
    for (int d = 0; d < 2; ++d)
      EXPECT_TRUE(bit_equal(after.pos[d], before.pos[d])) << integrator;
    std::size_t differ = 0;
    for (std::size_t k = 0; k < after.size(); ++k)
      if (after.kind[k] != static_cast<std::uint8_t>(Kind::ghost))
        differ += after.vel[0][k] != before.vel[0][k] || after.vel[1][k] != before.vel[1][k] ||
                  after.rho[k] != before.rho[k];
    EXPECT_EQ(differ, 0u) << integrator;
  }
}

/// The next step throws a BlowUpError that names numerics.blowup_density, and no droplet was
/// set back.
template <int D> void expect_density_blowup(Solver<D> &solver) {
  try {
    solver.advance(1e9);
    ADD_FAILURE() << "no BlowUpError";
  } catch (const sph::BlowUpError &e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("numerics.blowup_density"), std::string::npos) << msg;
  }
  EXPECT_EQ(solver.droplets_reset(), 0u);
}

// A lone droplet (no water within its support) whose density left the band is set back to rho0
// and counted; the same density in a particle in the water is a blow-up.
TEST(BlowUp, LoneDropletIsSetBackWaterIsABlowUp) {
  OneThread one;
  for (const bool lone : {true, false}) {
    const sph::Case c = make_case(dam_scene());
    Solver<2> solver(c, geom::fill_box_scene<2>(c, nullptr));
    run_steps(solver, 3);
    ParticleStore<2> &ps = const_cast<ParticleStore<2> &>(solver.particles());
    std::size_t i = 0;
    while (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
      ++i;
    const auto id = ps.id[i];
    if (lone) { // above the column, 0.1 m from the walls and the water (support 0.026 m)
      ps.pos[0][i] = Real(0.5);
      ps.pos[1][i] = Real(0.5);
    }
    ps.rho[i] = Real(0.4 * c.density);
    if (lone) {
      solver.advance(1e9);
      std::size_t k = 0;
      while (solver.particles().id[k] != id)
        ++k;
      EXPECT_EQ(solver.particles().rho[k], Real(c.density));
      EXPECT_EQ(solver.droplets_reset(), 1u);
      EXPECT_EQ(solver.counters().at("droplets"), 1.0);
      // A restart carries the count on.
      Solver<2> resumed(c, solver.particles(), solver.time(), solver.step(), solver.counters());
      EXPECT_EQ(resumed.droplets_reset(), 1u);
    } else {
      expect_density_blowup(solver);
    }
  }
}

// A droplet is a particle with under Solver::droplet_neighbours() fluid particles within its
// support: 1/32 of a full support's lattice sites (3D at h = 2 dx: 7). A cluster of that size
// above the water, stretched to 0.4 rho0, is set back; one particle more and it is water, and
// the same density is a blow-up.
TEST(BlowUp, SprayDropletIsSetBackIn3D) {
  OneThread one;
  const std::string text = R"([scene]
name = "spray3d"
dimension = 3
[fluid]
density = 1000.0
gravity = [0.0, 0.0, -9.81]
expected_depth = 0.06
[geometry]
dx = 0.01
[geometry.tank]
min = [0.0, 0.0, 0.0]
max = [0.24, 0.12, 0.3]
open_top = true
slip = "free-slip"
[[geometry.fluid]]
min = [0.0, 0.0, 0.0]
max = [0.12, 0.12, 0.06]
[numerics]
h_over_dx = 2.0
t_end = 1.0
)";
  const sph::Case c = sph::parse_case(text, "test.toml");
  const sph::Case c2 = make_case(dam_scene());
  EXPECT_EQ(Solver<2>(c2, geom::fill_box_scene<2>(c2, nullptr)).droplet_neighbours(), 1);
  for (const int extra : {0, 1}) {
    Solver<3> solver(c, geom::fill_box_scene<3>(c, nullptr));
    ASSERT_EQ(solver.droplet_neighbours(), 7);
    run_steps(solver, 2);
    ParticleStore<3> &ps = solver.particles();
    // A cluster of 7 + extra fluid particles 0.1 m above the water, 0.06 m from the walls (the
    // support is 0.04 m), dx/2 apart along x: each sees 6 + extra others within its support.
    const int n = 7 + extra;
    std::vector<std::uint32_t> ids;
    for (std::size_t i = 0; i < ps.size() && int(ids.size()) < n; ++i) {
      if (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
        continue;
      const int k = int(ids.size());
      ps.pos[0][i] = Real(0.15 + 0.005 * k);
      ps.pos[1][i] = Real(0.06);
      ps.pos[2][i] = Real(0.2);
      for (int d = 0; d < 3; ++d)
        ps.vel[d][i] = 0;
      ps.rho[i] = Real(0.4 * c.density);
      ids.push_back(ps.id[i]);
    }
    if (extra == 0) {
      solver.advance(1e9);
      const auto &q = solver.particles();
      for (std::size_t i = 0; i < q.size(); ++i)
        if (std::find(ids.begin(), ids.end(), q.id[i]) != ids.end()) {
          EXPECT_EQ(q.rho[i], Real(c.density));
        }
      EXPECT_EQ(solver.droplets_reset(), 7u);
    } else {
      expect_density_blowup(solver);
    }
  }
}

// run_case writes the last good state beside the series when a step blows up, and a run resumed
// from it continues.
TEST(BlowUp, RunCaseWritesTheLastGoodState) {
  const OneThread one_thread;
  TempDir tmp;
  Scene s = dam_scene();
  s.t_end = 0.05;
  // The column at rest has gH/c0^2 = 0.0099 at its floor; the first pressure waves exceed 0.0101.
  s.numerics_extra += "blowup_density = 0.0101\n";
  const sph::Case c = make_case(s);
  const fs::path init = tmp.path() / "particles.h5";
  {
    geom::FillReport rep;
    const ParticleStore<2> ps = geom::fill_box_scene<2>(c, &rep);
    sph::SnapshotMeta m;
    m.dx = c.dx;
    m.h = rep.h;
    m.c0 = rep.c0;
    m.rho0 = c.density;
    m.case_text = c.source_text;
    m.case_name = c.name;
    sph::write_snapshot(init, ps, m);
  }
  sph::RunOptions opt;
  opt.out_dir = tmp.path() / "run";
  opt.input = init;
  std::string msg;
  try {
    sph::run_case(c, opt);
  } catch (const sph::BlowUpError &e) {
    msg = e.what();
  }
  ASSERT_FALSE(msg.empty()) << "the run did not stop";
  EXPECT_NE(msg.find("numerics.blowup_density"), std::string::npos) << msg;
  EXPECT_NE(msg.find("last_good.h5"), std::string::npos) << msg;
  ParticleStore<2> good;
  sph::SnapshotMeta meta;
  sph::read_snapshot<2>(opt.out_dir / "last_good.h5", good, meta);
  EXPECT_GT(meta.step, 0);
  EXPECT_LT(meta.time, 0.05);
  double worst = 0;
  for (std::size_t i = 0; i < good.size(); ++i)
    if (good.kind[i] == static_cast<std::uint8_t>(Kind::fluid))
      worst = std::max(worst, std::abs(good.rho[i] / 1000.0 - 1));
  EXPECT_LT(worst, 0.0101); // the state written passes the check
}
