// The particle store: add / permute / compact keep every state field together, the work
// layout allocates only the fields a scene switches on, and bytes() follows N.
#include "sph/particles.hpp"

#include <gtest/gtest.h>

#include <numeric>
#include <random>
#include <vector>

namespace {

using sph::Kind;
using sph::ParticleStore;
using sph::Real;
using sph::WorkLayout;

// Every state field is a distinct function of the particle's id.
template <int D> std::array<Real, D> pos_of(std::uint32_t id) {
  std::array<Real, D> x;
  for (int d = 0; d < D; ++d)
    x[d] = Real(id) * Real(0.01) + Real(d) * Real(100);
  return x;
}
Real vel_of(std::uint32_t id, int d) {
  return Real(id) * Real(-0.5) + Real(10 * d);
}
Real rho_of(std::uint32_t id) {
  return Real(990) + Real(id % 17);
}
Real p_of(std::uint32_t id) {
  return Real(id) * Real(3.5) - Real(40);
}
Real mass_of(std::uint32_t id) {
  return Real(0.1) + Real(id) * Real(1e-4);
}
Kind kind_of(std::uint32_t id) {
  return static_cast<Kind>(id % 4);
}
std::uint8_t body_of(std::uint32_t id) {
  return static_cast<std::uint8_t>(id * 13 % 256);
}

template <int D> ParticleStore<D> make_store(std::size_t n) {
  ParticleStore<D> ps;
  for (std::size_t i = 0; i < n; ++i) {
    const auto id = static_cast<std::uint32_t>(i);
    const std::size_t k =
        ps.add(pos_of<D>(id), kind_of(id), rho_of(id), p_of(id), mass_of(id), body_of(id));
    EXPECT_EQ(k, i);
    for (int d = 0; d < D; ++d)
      ps.vel[d][k] = vel_of(id, d);
  }
  return ps;
}

template <int D> void expect_consistent(const ParticleStore<D> &ps) {
  for (int d = 0; d < D; ++d) {
    ASSERT_EQ(ps.pos[d].size(), ps.size());
    ASSERT_EQ(ps.vel[d].size(), ps.size());
  }
  ASSERT_EQ(ps.p.size(), ps.size());
  ASSERT_EQ(ps.mass.size(), ps.size());
  ASSERT_EQ(ps.kind.size(), ps.size());
  ASSERT_EQ(ps.body.size(), ps.size());
  ASSERT_EQ(ps.id.size(), ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const std::uint32_t id = ps.id[i];
    const auto x = pos_of<D>(id);
    for (int d = 0; d < D; ++d) {
      EXPECT_EQ(ps.pos[d][i], x[d]) << "i " << i << " id " << id;
      EXPECT_EQ(ps.vel[d][i], vel_of(id, d)) << "i " << i << " id " << id;
    }
    EXPECT_EQ(ps.rho[i], rho_of(id)) << "id " << id;
    EXPECT_EQ(ps.p[i], p_of(id)) << "id " << id;
    EXPECT_EQ(ps.mass[i], mass_of(id)) << "id " << id;
    EXPECT_EQ(ps.kind_of(i), kind_of(id)) << "id " << id;
    EXPECT_EQ(ps.body[i], body_of(id)) << "id " << id;
  }
}

template <int D> void check_add() {
  ParticleStore<D> ps = make_store<D>(257);
  ASSERT_EQ(ps.size(), 257u);
  for (std::size_t i = 0; i < ps.size(); ++i)
    EXPECT_EQ(ps.id[i], i);
  expect_consistent(ps);
  // add() starts at rest.
  ParticleStore<D> q;
  q.add(pos_of<D>(3), Kind::ghost, 1001, 5, 0.2f, 7);
  for (int d = 0; d < D; ++d)
    EXPECT_EQ(q.vel[d][0], Real(0));
  EXPECT_EQ(q.kind_of(0), Kind::ghost);
  EXPECT_EQ(q.body[0], 7);
  EXPECT_EQ(q.rho[0], Real(1001));
  EXPECT_EQ(q.p[0], Real(5));
  EXPECT_EQ(q.mass[0], Real(0.2f));
  // Work fields follow the size (default layout: no optional fields).
  ps.set_layout(WorkLayout{});
  EXPECT_EQ(ps.drho.size(), ps.size());
  EXPECT_EQ(ps.lambda.size(), ps.size());
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(ps.acc[d].size(), ps.size());
    EXPECT_EQ(ps.grad_rho[d].size(), ps.size());
  }
}

TEST(ParticleStore, AddKeepsFields2D) {
  check_add<2>();
}
TEST(ParticleStore, AddKeepsFields3D) {
  check_add<3>();
}

template <int D> void check_permute() {
  ParticleStore<D> ps = make_store<D>(1000);
  std::vector<std::uint32_t> order(ps.size());
  std::iota(order.begin(), order.end(), 0u);
  std::mt19937 rng(42);
  std::shuffle(order.begin(), order.end(), rng);
  std::vector<std::byte> tmp;
  ps.permute(order, tmp);
  for (std::size_t i = 0; i < ps.size(); ++i)
    EXPECT_EQ(ps.id[i], order[i]); // new index i holds old index order[i]
  expect_consistent(ps);
  // The buffer is big enough for the widest field and reused without growth.
  const std::size_t cap = tmp.size();
  EXPECT_GE(cap, ps.size() * sizeof(Real));
  std::vector<std::uint32_t> inv(order.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    inv[order[i]] = static_cast<std::uint32_t>(i);
  ps.permute(inv, tmp);
  EXPECT_EQ(tmp.size(), cap);
  for (std::size_t i = 0; i < ps.size(); ++i)
    EXPECT_EQ(ps.id[i], i);
  expect_consistent(ps);
}

TEST(ParticleStore, PermuteMovesAllFields2D) {
  check_permute<2>();
}
TEST(ParticleStore, PermuteMovesAllFields3D) {
  check_permute<3>();
}

template <int D> void check_compact() {
  ParticleStore<D> ps = make_store<D>(500);
  WorkLayout l;
  l.stage_start = l.stage_sum = l.free_surface = true;
  ps.set_layout(l);
  std::vector<std::uint8_t> keep(ps.size());
  std::size_t kept = 0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    keep[i] = (i % 3 != 1) && i != 0 && i != 499;
    kept += keep[i];
  }
  ps.compact(keep);
  ASSERT_EQ(ps.size(), kept);
  expect_consistent(ps);
  // Order of the survivors is kept.
  std::size_t w = 0;
  for (std::size_t i = 0; i < keep.size(); ++i)
    if (keep[i]) {
      EXPECT_EQ(ps.id[w++], i);
    }
  // Work fields follow the new size, including the optional ones that are switched on.
  EXPECT_EQ(ps.drho.size(), kept);
  EXPECT_EQ(ps.surface.size(), kept);
  EXPECT_EQ(ps.rho0.size(), kept);
  EXPECT_EQ(ps.rho_sum.size(), kept);
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(ps.acc[d].size(), kept);
    EXPECT_EQ(ps.pos_sum[d].size(), kept);
    EXPECT_EQ(ps.vel0[d].size(), kept);
  }
  // Removing everything and nothing.
  std::vector<std::uint8_t> all(ps.size(), 1);
  ps.compact(all);
  EXPECT_EQ(ps.size(), kept);
  expect_consistent(ps);
  std::vector<std::uint8_t> none(ps.size(), 0);
  ps.compact(none);
  EXPECT_EQ(ps.size(), 0u);
  EXPECT_EQ(ps.drho.size(), 0u);
  for (int d = 0; d < D; ++d)
    EXPECT_EQ(ps.pos[d].size(), 0u);
}

TEST(ParticleStore, CompactKeepsFieldsTogether2D) {
  check_compact<2>();
}
TEST(ParticleStore, CompactKeepsFieldsTogether3D) {
  check_compact<3>();
}

template <int D> void check_layout() {
  ParticleStore<D> ps = make_store<D>(300);
  const std::size_t n = ps.size();

  // Symplectic, no free surface: step-start copies only.
  WorkLayout symp;
  symp.stage_start = true;
  ps.set_layout(symp);
  EXPECT_EQ(ps.rho0.size(), n);
  EXPECT_TRUE(ps.rho_sum.empty());
  EXPECT_TRUE(ps.surface.empty());
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(ps.vel0[d].size(), n);
    EXPECT_EQ(ps.pos0[d].size(), n); // the step start, for the blow-up fall-back
    EXPECT_TRUE(ps.pos_sum[d].empty());
    EXPECT_TRUE(ps.vel_sum[d].empty());
  }
  const std::size_t b_symp = ps.bytes();

  // RK4 + free surface: everything.
  WorkLayout rk;
  rk.stage_start = rk.stage_sum = rk.free_surface = true;
  ps.set_layout(rk);
  EXPECT_EQ(ps.layout().stage_sum, true);
  EXPECT_EQ(ps.rho_sum.size(), n);
  EXPECT_EQ(ps.surface.size(), n);
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(ps.pos_sum[d].size(), n);
    EXPECT_EQ(ps.vel_sum[d].size(), n);
    EXPECT_EQ(ps.pos0[d].size(), n);
  }
  const std::size_t b_rk = ps.bytes();
  // pos_sum, vel_sum (2 D reals), rho_sum (1 real), surface (1 byte).
  EXPECT_GE(b_rk - b_symp, n * ((2 * D + 1) * sizeof(Real) + 1));

  // Switching back releases the memory (bytes() counts capacity).
  ps.set_layout(symp);
  EXPECT_TRUE(ps.surface.empty());
  EXPECT_EQ(ps.surface.capacity(), 0u);
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(ps.pos_sum[d].capacity(), 0u);
  }
  EXPECT_EQ(ps.bytes(), b_symp);

  // The layout survives resize(): new particles get work fields only where switched on.
  ps.resize(2 * n);
  EXPECT_EQ(ps.drho.size(), 2 * n);
  EXPECT_EQ(ps.rho0.size(), 2 * n);
  EXPECT_TRUE(ps.surface.empty());
  EXPECT_TRUE(ps.rho_sum.empty());
}

TEST(ParticleStore, LayoutAllocatesOnlyWhatIsOn2D) {
  check_layout<2>();
}
TEST(ParticleStore, LayoutAllocatesOnlyWhatIsOn3D) {
  check_layout<3>();
}

template <int D> void check_bytes() {
  WorkLayout l;
  l.stage_start = true;
  std::size_t prev = 0;
  for (std::size_t n : {0u, 10u, 100u, 1000u, 10000u}) {
    ParticleStore<D> ps;
    ps.resize(n);
    ps.set_layout(l);
    const std::size_t b = ps.bytes();
    // State: 2 D + 3 reals, 2 bytes, 1 uint32; work at least drho, acc, grad_rho, lambda,
    // weights, vel0, rho0.
    const std::size_t per = (2 * D + 3) * sizeof(Real) + 2 + 4 + (1 + 3 * D + 4) * sizeof(Real);
    EXPECT_GE(b, n * per) << "n = " << n;
    if (n > 0) {
      EXPECT_GT(b, prev) << "n = " << n;
    }
    prev = b;
  }
}

TEST(ParticleStore, BytesGrowWithN2D) {
  check_bytes<2>();
}
TEST(ParticleStore, BytesGrowWithN3D) {
  check_bytes<3>();
}

TEST(ParticleStore, KindNames) {
  EXPECT_EQ(sph::kind_name(Kind::fluid), "fluid");
  EXPECT_EQ(sph::kind_name(Kind::ghost), "ghost");
  EXPECT_EQ(sph::kind_name(Kind::inflow), "inflow");
  EXPECT_EQ(sph::kind_name(Kind::outflow), "outflow");
}

} // namespace
