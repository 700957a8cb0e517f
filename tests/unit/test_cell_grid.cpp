// The cell-linked list: neighbour search against brute force (including particles outside the
// grid box, which are clamped into the edge cells), deterministic sorting (by cell; within a
// cell stable, or in Z-order with ties kept in order), and consistent permutation of every state
// field.
#include "sph/cell_grid.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstring>
#include <random>
#include <set>
#include <vector>

namespace {

using sph::CellGrid;
using sph::IndexRange;
using sph::Kind;
using sph::ParticleStore;
using sph::Real;

// Field values as functions of the particle id, so that every field can be checked after a
// permutation.
Real vel_of(std::uint32_t id, int d) {
  return Real(0.5) * Real(id) + Real(d);
}
Real rho_of(std::uint32_t id) {
  return Real(1000) + Real(id) * Real(0.25);
}
Real p_of(std::uint32_t id) {
  return Real(-3) * Real(id);
}
Real mass_of(std::uint32_t id) {
  return Real(1e-3) * Real(id + 1);
}
std::uint8_t kind_of(std::uint32_t id) {
  return static_cast<std::uint8_t>(id % 4);
}
std::uint8_t body_of(std::uint32_t id) {
  return static_cast<std::uint8_t>((id * 7) % 251);
}

/// n random particles in [lo, hi] plus `outside` particles up to 1.5 box sizes beyond it.
template <int D>
ParticleStore<D> random_particles(std::size_t n, std::size_t outside, double lo, double hi,
                                  unsigned seed, std::vector<std::array<Real, D>> *pos_by_id) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> in(lo, hi),
      out(lo - 1.5 * (hi - lo), hi + 1.5 * (hi - lo));
  ParticleStore<D> ps;
  pos_by_id->clear();
  for (std::size_t i = 0; i < n + outside; ++i) {
    std::array<Real, D> x;
    for (int d = 0; d < D; ++d)
      x[d] = Real(i < n ? in(rng) : out(rng));
    if (i >= n) { // surely outside: push a random component beyond the box
      const int d = static_cast<int>(i % D);
      const double depth = 0.01 + 0.5 * (hi - lo) * (i % 5) / 4.0;
      x[d] = Real(i % 2 ? hi + depth : lo - depth);
    }
    // A few exact duplicates and cell-boundary positions.
    if (i % 97 == 5 && i > 0)
      x = (*pos_by_id)[i - 1];
    const auto id = static_cast<std::uint32_t>(i);
    ps.add(x, static_cast<Kind>(kind_of(id)), rho_of(id), p_of(id), mass_of(id), body_of(id));
    for (int d = 0; d < D; ++d)
      ps.vel[d][i] = vel_of(id, d);
    pos_by_id->push_back(x);
  }
  return ps;
}

template <int D> Real dist2(const ParticleStore<D> &ps, std::size_t i, std::size_t j) {
  Real r2 = 0;
  for (int d = 0; d < D; ++d) {
    const Real e = ps.pos[d][i] - ps.pos[d][j];
    r2 += e * e;
  }
  return r2;
}

template <int D>
void check_fields(const ParticleStore<D> &ps, const std::vector<std::array<Real, D>> &pos_by_id) {
  const std::size_t n = pos_by_id.size();
  ASSERT_EQ(ps.size(), n);
  std::vector<char> seen(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t id = ps.id[i];
    ASSERT_LT(id, n);
    EXPECT_FALSE(seen[id]) << "id " << id << " twice";
    seen[id] = 1;
    for (int d = 0; d < D; ++d) {
      EXPECT_EQ(ps.pos[d][i], pos_by_id[id][d]) << "id " << id;
      EXPECT_EQ(ps.vel[d][i], vel_of(id, d)) << "id " << id;
    }
    EXPECT_EQ(ps.rho[i], rho_of(id));
    EXPECT_EQ(ps.p[i], p_of(id));
    EXPECT_EQ(ps.mass[i], mass_of(id));
    EXPECT_EQ(ps.kind[i], kind_of(id));
    EXPECT_EQ(ps.body[i], body_of(id));
  }
}

template <int D>
void check_neighbours(std::size_t n, std::size_t outside, unsigned seed, bool zorder) {
  const double h = 0.05, support = 2 * h;
  std::vector<std::array<Real, D>> pos_by_id;
  ParticleStore<D> ps = random_particles<D>(n, outside, 0.0, 1.0, seed, &pos_by_id);
  CellGrid<D> grid;
  std::array<double, D> lo, hi;
  lo.fill(0.0);
  hi.fill(1.0);
  grid.setup(lo, hi, support);
  grid.set_block_culling(zorder);
  for (int d = 0; d < D; ++d)
    EXPECT_EQ(grid.dims()[d], 10);
  grid.sort(ps);
  check_fields<D>(ps, pos_by_id);

  // Cell ranges partition the particles, in increasing cell order, and hold what cell_of says.
  std::size_t covered = 0;
  for (std::size_t c = 0; c < grid.cell_count(); ++c) {
    const IndexRange r = grid.cell(c);
    ASSERT_LE(r.begin, r.end);
    EXPECT_EQ(r.begin, covered);
    covered = r.end;
    for (std::uint32_t i = r.begin; i < r.end; ++i) {
      std::array<Real, D> x;
      for (int d = 0; d < D; ++d)
        x[d] = ps.pos[d][i];
      EXPECT_EQ(grid.cell_of(x), c);
      // Within a cell: Z-order of the sixteenths with block culling, ties in the original (id)
      // order; without, the original order.
      if (i > r.begin && !zorder) {
        EXPECT_LT(ps.id[i - 1], ps.id[i]);
      } else if (i > r.begin) {
        std::array<Real, D> xp;
        for (int d = 0; d < D; ++d)
          xp[d] = ps.pos[d][i - 1];
        const std::uint32_t kp = grid.order_in_cell(xp), k = grid.order_in_cell(x);
        EXPECT_TRUE(kp < k || (kp == k && ps.id[i - 1] < ps.id[i]))
            << "cell " << c << ", keys " << kp << ", " << k;
      }
    }
  }
  EXPECT_EQ(covered, ps.size());

  // Neighbours within the support through the rows == brute force.
  const Real s2 = Real(support * support);
  std::size_t pairs = 0, outside_checked = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    std::set<std::uint32_t> brute, found;
    for (std::size_t j = 0; j < ps.size(); ++j)
      if (dist2<D>(ps, i, j) < s2)
        brute.insert(static_cast<std::uint32_t>(j));
    std::array<Real, D> x;
    for (int d = 0; d < D; ++d)
      x[d] = ps.pos[d][i];
    IndexRange rows[CellGrid<D>::rows];
    const int nr = grid.neighbour_rows(grid.cell_of(x), rows);
    ASSERT_LE(nr, CellGrid<D>::rows);
    // The neighbour cells, one range each, tile the rows in order.
    IndexRange cells[CellGrid<D>::neighbour_count];
    const int nc = grid.neighbour_cells(grid.cell_of(x), cells);
    ASSERT_LE(nc, CellGrid<D>::neighbour_count);
    ASSERT_EQ(nc, nr * (nc / nr));
    for (int r = 0, c = 0; r < nr; ++r) {
      EXPECT_EQ(cells[c].begin, rows[r].begin);
      for (const int c_end = c + nc / nr; c + 1 < c_end; ++c)
        EXPECT_EQ(cells[c].end, cells[c + 1].begin);
      EXPECT_EQ(cells[c].end, rows[r].end);
      ++c;
    }
    for (int r = 0; r < nr; ++r)
      for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
        EXPECT_TRUE(found.insert(j).second) << "j = " << j << " in two rows";
        if (dist2<D>(ps, i, j) >= s2)
          found.erase(j);
      }
    EXPECT_EQ(found, brute) << "particle id " << ps.id[i];
    pairs += brute.size();
    outside_checked += !grid.inside(x);
  }
  EXPECT_GT(pairs, ps.size() * 2); // the test is not vacuous
  EXPECT_EQ(outside_checked, outside);
}

TEST(CellGrid, NeighboursMatchBruteForce2D) {
  check_neighbours<2>(1500, 60, 1, false);
  check_neighbours<2>(1500, 60, 1, true);
}
TEST(CellGrid, NeighboursMatchBruteForce3D) {
  check_neighbours<3>(2500, 60, 2, false);
  check_neighbours<3>(2500, 60, 2, true);
}

// A box that is not a multiple of the cell size, and a one-cell-thick grid.
TEST(CellGrid, OddBoxSizes) {
  std::vector<std::array<Real, 3>> pos_by_id;
  ParticleStore<3> ps = random_particles<3>(400, 20, 0.0, 0.33, 3, &pos_by_id);
  CellGrid<3> grid;
  grid.setup({0.0, 0.0, 0.0}, {0.33, 0.33, 0.05}, 0.1);
  EXPECT_EQ(grid.dims()[0], 4);
  EXPECT_EQ(grid.dims()[2], 1);
  grid.sort(ps);
  check_fields<3>(ps, pos_by_id);
  const Real s2 = Real(0.01);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    std::array<Real, 3> x{ps.pos[0][i], ps.pos[1][i], ps.pos[2][i]};
    IndexRange rows[CellGrid<3>::rows];
    const int nr = grid.neighbour_rows_of_point(x, rows);
    std::size_t via_rows = 0, brute = 0;
    for (int r = 0; r < nr; ++r)
      for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j)
        via_rows += dist2<3>(ps, i, j) < s2;
    for (std::size_t j = 0; j < ps.size(); ++j)
      brute += dist2<3>(ps, i, j) < s2;
    EXPECT_EQ(via_rows, brute) << "i = " << i;
  }
}

template <int D> void check_sort_deterministic(bool zorder) {
  std::vector<std::array<Real, D>> pos_by_id;
  ParticleStore<D> a = random_particles<D>(3000, 50, -0.5, 0.7, 11, &pos_by_id);
  ParticleStore<D> b = a;
  CellGrid<D> ga, gb;
  std::array<double, D> lo, hi;
  lo.fill(-0.5);
  hi.fill(0.7);
  ga.setup(lo, hi, 0.06);
  gb.setup(lo, hi, 0.06);
  ga.set_block_culling(zorder);
  gb.set_block_culling(zorder);
  ga.sort(a);
  gb.sort(b);
  EXPECT_EQ(a.id, b.id);
  // Sorting a sorted store is the identity (stable), on the same or another grid object.
  const std::vector<std::uint32_t> once = a.id;
  ga.sort(a);
  EXPECT_EQ(a.id, once);
  gb.sort(a);
  EXPECT_EQ(a.id, once);
  for (int d = 0; d < D; ++d)
    EXPECT_EQ(0, std::memcmp(a.pos[d].data(), b.pos[d].data(), a.size() * sizeof(Real)));
  check_fields<D>(a, pos_by_id);
  // The grid state also matches.
  for (std::size_t c = 0; c < ga.cell_count(); ++c) {
    EXPECT_EQ(ga.cell(c).begin, gb.cell(c).begin);
    EXPECT_EQ(ga.cell(c).end, gb.cell(c).end);
  }
  // Sorting from a shuffled start gives the same cells and, within a cell, id order (reversed,
  // as the start was); with block culling, the same Z-order, particles with the same key in
  // their order of the start.
  ParticleStore<D> s = a;
  std::vector<std::uint32_t> perm(s.size());
  for (std::size_t i = 0; i < perm.size(); ++i)
    perm[i] = static_cast<std::uint32_t>(perm.size() - 1 - i);
  std::vector<std::byte> tmp;
  s.permute(perm, tmp);
  gb.sort(s);
  for (std::size_t c = 0; c < ga.cell_count(); ++c) {
    ASSERT_EQ(ga.cell(c).begin, gb.cell(c).begin);
    ASSERT_EQ(ga.cell(c).end, gb.cell(c).end);
    auto keyed = [](const ParticleStore<D> &ps, const CellGrid<D> &g, IndexRange r, bool desc) {
      std::vector<std::pair<std::uint32_t, std::int64_t>> v;
      for (std::uint32_t i = r.begin; i < r.end; ++i) {
        std::array<Real, D> x;
        for (int d = 0; d < D; ++d)
          x[d] = ps.pos[d][i];
        v.emplace_back(g.order_in_cell(x), desc ? -std::int64_t(ps.id[i]) : ps.id[i]);
      }
      return v;
    };
    std::vector<std::uint32_t> ia(a.id.begin() + ga.cell(c).begin, a.id.begin() + ga.cell(c).end);
    std::vector<std::uint32_t> is(s.id.begin() + gb.cell(c).begin, s.id.begin() + gb.cell(c).end);
    if (!zorder) {
      std::reverse(is.begin(), is.end());
      EXPECT_EQ(ia, is) << "cell " << c;
      continue;
    }
    const auto ka = keyed(a, ga, ga.cell(c), false), ks = keyed(s, gb, gb.cell(c), true);
    EXPECT_TRUE(std::is_sorted(ka.begin(), ka.end())) << "cell " << c;
    EXPECT_TRUE(std::is_sorted(ks.begin(), ks.end())) << "cell " << c;
    std::sort(ia.begin(), ia.end());
    std::sort(is.begin(), is.end());
    EXPECT_EQ(ia, is) << "cell " << c;
  }
}

TEST(CellGrid, SortStableAndDeterministic2D) {
  check_sort_deterministic<2>(false);
  check_sort_deterministic<2>(true);
}
TEST(CellGrid, SortStableAndDeterministic3D) {
  check_sort_deterministic<3>(false);
  check_sort_deterministic<3>(true);
}

// Points far outside the grid (a blown-up particle) are clamped to the nearest edge cell too.
TEST(CellGrid, ClampsFarAwayPoints) {
  CellGrid<2> grid;
  grid.setup({0.0, 0.0}, {1.0, 0.5}, 0.1);
  for (float x : {5.0f, 1e8f, 1e9f, 1e10f, 1e30f})
    EXPECT_EQ(grid.cell_of({x, 0.25f}), 29u) << "x = " << x;
  for (float x : {-5.0f, -1e9f, -1e30f})
    EXPECT_EQ(grid.cell_of({x, 0.25f}), 20u) << "x = " << x;
  EXPECT_EQ(grid.cell_of({0.5f, 1e12f}), 45u);
  EXPECT_EQ(grid.cell_of({0.5f, -1e12f}), 5u);
}

TEST(CellGrid, ClampingAndInside) {
  CellGrid<2> grid;
  grid.setup({0.0, 0.0}, {1.0, 0.5}, 0.1);
  EXPECT_EQ(grid.dims()[0], 10);
  EXPECT_EQ(grid.dims()[1], 5);
  EXPECT_EQ(grid.cell_count(), 50u);
  EXPECT_EQ(grid.cell_of({-5.0f, -5.0f}), 0u);
  EXPECT_EQ(grid.cell_of({5.0f, -5.0f}), 9u);
  EXPECT_EQ(grid.cell_of({-5.0f, 5.0f}), 40u);
  EXPECT_EQ(grid.cell_of({5.0f, 5.0f}), 49u);
  EXPECT_EQ(grid.cell_of({0.15f, 0.25f}), 21u);
  EXPECT_TRUE(grid.inside({0.0f, 0.0f}));
  EXPECT_TRUE(grid.inside({1.0f, 0.5f}));
  EXPECT_FALSE(grid.inside({1.01f, 0.2f}));
  EXPECT_FALSE(grid.inside({0.2f, -0.01f}));
  // Rows of a corner cell: 2 rows (y = 0, 1), each spanning x cells 0..1.
  ParticleStore<2> ps;
  for (int j = 0; j < 5; ++j)
    for (int i = 0; i < 10; ++i)
      ps.add({Real(0.05 + 0.1 * i), Real(0.05 + 0.1 * j)}, Kind::fluid, 1000, 0, 1);
  grid.sort(ps);
  IndexRange rows[CellGrid<2>::rows];
  ASSERT_EQ(grid.neighbour_rows(0, rows), 2);
  EXPECT_EQ(rows[0].begin, 0u);
  EXPECT_EQ(rows[0].end, 2u);
  EXPECT_EQ(rows[1].begin, 10u);
  EXPECT_EQ(rows[1].end, 12u);
  ASSERT_EQ(grid.neighbour_rows(25, rows), 3);
  EXPECT_EQ(rows[0].end - rows[0].begin, 3u);
  EXPECT_EQ(rows[0].begin, 14u);
  EXPECT_EQ(rows[1].begin, 24u);
  EXPECT_EQ(rows[2].begin, 34u);
  EXPECT_EQ(rows[2].end, 37u);
}

} // namespace
