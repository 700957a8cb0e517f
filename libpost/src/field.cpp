#include "post/field.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sph/probes.hpp"

namespace post {

namespace {
constexpr std::uint8_t ghost = static_cast<std::uint8_t>(sph::Kind::ghost);
constexpr double nan = std::numeric_limits<double>::quiet_NaN();
} // namespace

template <int D>
SnapshotField<D>::SnapshotField(sph::ParticleStore<D> ps, sph::SnapshotMeta meta,
                                std::optional<double> mirror_y)
    : ps_(std::move(ps)), meta_(std::move(meta)), kernel_(meta_.h) {
  std::size_t n = ps_.size();
  const double big = std::numeric_limits<double>::max();
  fluid_lo_.fill(big);
  all_lo_.fill(big);
  fluid_hi_.fill(-big);
  all_hi_.fill(-big);
  for (std::size_t i = 0; i < n; ++i) {
    const bool fluid = ps_.kind[i] != ghost;
    fluid_count_ += fluid;
    for (int d = 0; d < D; ++d) {
      const double x = ps_.pos[d][i];
      all_lo_[d] = std::min(all_lo_[d], x);
      all_hi_[d] = std::max(all_hi_[d], x);
      if (fluid) {
        fluid_lo_[d] = std::min(fluid_lo_[d], x);
        fluid_hi_[d] = std::max(fluid_hi_[d], x);
      }
    }
  }
  if (n == 0) {
    all_lo_.fill(0);
    all_hi_.fill(0);
  }
  if (fluid_count_ == 0) {
    fluid_lo_ = all_lo_;
    fluid_hi_ = all_hi_;
  }
  if (D == 3 && mirror_y) {
    const double y0 = *mirror_y, reach = 2.0 * meta_.h;
    for (std::size_t i = 0; i < n; ++i)
      if (ps_.pos[1][i] - y0 < reach) {
        std::array<sph::Real, D> x;
        for (int d = 0; d < D; ++d)
          x[d] = ps_.pos[d][i];
        x[1] = sph::Real(2.0 * y0 - ps_.pos[1][i]);
        const std::size_t k =
            ps_.add(x, ps_.kind_of(i), ps_.rho[i], ps_.p[i], ps_.mass[i], ps_.body[i]);
        for (int d = 0; d < D; ++d)
          ps_.vel[d][k] = ps_.vel[d][i];
        ps_.vel[1][k] = -ps_.vel[1][i];
        ps_.id[k] = ps_.id[i];
      }
    n = ps_.size();
  }
  // Cells of size 2h over all particles with a margin of one support, so that every point
  // within 2h of a particle lies inside the grid.
  const double cell = 2.0 * meta_.h, margin = 1.01 * cell;
  std::array<double, D> lo = all_lo_, hi = all_hi_;
  for (std::size_t i = 0; i < n; ++i) // the mirror images too
    for (int d = 0; d < D; ++d) {
      lo[d] = std::min(lo[d], double(ps_.pos[d][i]));
      hi[d] = std::max(hi[d], double(ps_.pos[d][i]));
    }
  for (int d = 0; d < D; ++d) {
    lo[d] -= margin;
    hi[d] += margin;
  }
  grid_lo_ = lo;
  grid_.setup(lo, hi, cell);
  grid_.sort(ps_);
  volume_.resize(n);
  for (std::size_t i = 0; i < n; ++i)
    volume_[i] = ps_.mass[i] / ps_.rho[i];
  cell_volume_.assign(grid_.cell_count(), 0.0f);
  ghost_volume_.assign(grid_.cell_count(), 0.0f);
  for (std::size_t c = 0; c < grid_.cell_count(); ++c) {
    const sph::IndexRange r = grid_.cell(c);
    double v = 0, vg = 0;
    for (std::uint32_t j = r.begin; j < r.end; ++j)
      (ps_.kind[j] != ghost ? v : vg) += volume_[j];
    cell_volume_[c] = float(v);
    ghost_volume_[c] = float(vg);
  }
}

template <int D> SnapshotField<D> SnapshotField<D>::read(const std::filesystem::path &file) {
  sph::ParticleStore<D> ps;
  sph::SnapshotMeta meta;
  read(file, ps, meta);
  return SnapshotField(std::move(ps), std::move(meta));
}

template <int D>
void SnapshotField<D>::read(const std::filesystem::path &file, sph::ParticleStore<D> &ps,
                            sph::SnapshotMeta &meta) {
  sph::read_snapshot(file, ps, meta);
  if (!(meta.h > 0) || !(meta.dx > 0))
    throw sph::SnapshotError(file, "attributes h and dx must be > 0");
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (!(ps.rho[i] > 0))
      throw sph::SnapshotError(file, "particle " + std::to_string(ps.id[i]) +
                                         " has a density <= 0: not a valid state");
}

template <int D>
template <class F>
void SnapshotField<D>::for_each_near(const Point &x, bool ghosts, F &&f) const {
  std::array<sph::Real, D> xf;
  for (int d = 0; d < D; ++d)
    xf[d] = sph::Real(x[d]);
  sph::IndexRange rows[sph::CellGrid<D>::rows];
  const int nr = grid_.neighbour_rows_of_point(xf, rows);
  const double s2 = kernel_.support2;
  for (int r = 0; r < nr; ++r)
    for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
      if ((ps_.kind[j] == ghost) != ghosts)
        continue;
      std::array<double, D> dj;
      double r2 = 0;
      for (int d = 0; d < D; ++d) {
        dj[d] = double(ps_.pos[d][j]) - x[d];
        r2 += dj[d] * dj[d];
      }
      if (r2 < s2)
        f(j, dj, double(kernel_.W(sph::Real(r2))) * volume_[j]);
    }
}

template <int D> double SnapshotField<D>::indicator(const Point &x) const {
  double s = 0;
  for_each_near(x, false, [&](std::uint32_t, const Point &, double wv) { s += wv; });
  return s;
}

template <int D> double SnapshotField<D>::solid_indicator(const Point &x, int body) const {
  double s = 0;
  for_each_near(x, true, [&](std::uint32_t j, const Point &, double wv) {
    if (body < 0 || ps_.body[j] == body)
      s += wv;
  });
  return s;
}

template <int D> bool SnapshotField<D>::ghosts_near(const Point &x) const {
  const auto &nc = grid_.dims();
  std::array<int, 3> k{0, 0, 0};
  for (int d = 0; d < D; ++d)
    k[d] = std::clamp(int(std::floor((x[d] - grid_lo_[d]) / grid_.cell_size())), 0, nc[d] - 1);
  for (int dz = (D == 3 ? -1 : 0); dz <= (D == 3 ? 1 : 0); ++dz)
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const std::array<int, 3> q{k[0] + dx, k[1] + dy, D == 3 ? k[2] + dz : 0};
        bool inside = true;
        for (int d = 0; d < D; ++d)
          inside &= q[d] >= 0 && q[d] < nc[d];
        if (inside &&
            ghost_volume_[q[0] + std::size_t(nc[0]) *
                                     (q[1] + (D == 3 ? std::size_t(nc[1]) * q[2] : 0))] > 0.0f)
          return true;
      }
  return false;
}

template <int D> double SnapshotField<D>::gauge(const std::array<double, D - 1> &horizontal) const {
  if (!has_fluid())
    return nan;
  std::array<sph::Real, D - 1> hz;
  for (int d = 0; d < D - 1; ++d)
    hz[d] = sph::Real(horizontal[d]);
  const double z = sph::wave_gauge<D>(ps_, grid_, kernel_, hz, all_lo_[D - 1],
                                      fluid_hi_[D - 1] + 2.0 * meta_.h, meta_.dx);
  // Near a solid the plain indicator is about 1/2 below the surface too: there, the
  // wall-corrected column (same points, threshold and refinement).
  Point x;
  for (int d = 0; d < D - 1; ++d)
    x[d] = horizontal[d];
  x[D - 1] = std::isnan(z) ? all_lo_[D - 1] : z;
  bool near = ghosts_near(x);
  x[D - 1] += 2.0 * meta_.h;
  near = near || ghosts_near(x);
  return near ? wall_gauge(horizontal) : z;
}

template <int D>
double SnapshotField<D>::wall_gauge(const std::array<double, D - 1> &horizontal) const {
  Point hit;
  const bool wet = surface_on_path(
      [&](double, Point &p) {
        for (int d = 0; d < D - 1; ++d)
          p[d] = horizontal[d];
        return true;
      },
      hit);
  return wet ? hit[D - 1] : nan;
}

template <int D> void SnapshotField<D>::indicator_grid(Grid &g) const {
  g.v.assign(g.size(), 0.0f);
  const auto &nc = grid_.dims();
  const double cs = grid_.cell_size();
  // Node index range [first, last] of each cell along each axis.
  std::array<std::vector<int>, D> first, last;
  for (int d = 0; d < D; ++d) {
    first[d].assign(nc[d], 0);
    last[d].assign(nc[d], -1);
    for (int i = 0; i < g.n[d]; ++i) {
      const double kf = std::floor((g.origin[d] + i * g.spacing[d] - grid_lo_[d]) / cs);
      if (kf < 0 || kf >= nc[d])
        continue;
      const int k = int(kf);
      if (last[d][k] < first[d][k])
        first[d][k] = i;
      last[d][k] = i;
    }
  }
  const double full = 0.8 * std::pow(cs, D);
  const auto a = kernel_.a, inv_h = kernel_.inv_h, s2 = kernel_.support2;
  const double support = 2.0 * meta_.h;
  const long cells = long(grid_.cell_count());
#pragma omp parallel
  {
    std::vector<float> px[D], pv;
#pragma omp for schedule(dynamic, 8)
    for (long c = 0; c < cells; ++c) {
      std::array<int, D> k;
      std::size_t r = std::size_t(c);
      bool empty = false;
      for (int d = 0; d < D; ++d) {
        k[d] = int(r % std::size_t(nc[d]));
        r /= std::size_t(nc[d]);
        empty |= last[d][k[d]] < first[d][k[d]];
      }
      if (empty || !grid_.fluid_in_reach(std::size_t(c)))
        continue;
      const int i0 = first[0][k[0]], i1 = last[0][k[0]];
      const int j0 = first[1][k[1]], j1 = last[1][k[1]];
      const int l0 = D == 3 ? first[D - 1][k[D - 1]] : 0, l1 = D == 3 ? last[D - 1][k[D - 1]] : 0;
      // Interior: this cell and all its neighbours hold at least 80 % fluid volume and no ghost.
      bool interior = true;
      for (int dz = (D == 3 ? -1 : 0); dz <= (D == 3 ? 1 : 0) && interior; ++dz)
        for (int dy = -1; dy <= 1 && interior; ++dy)
          for (int dx = -1; dx <= 1 && interior; ++dx) {
            std::array<int, 3> q{k[0] + dx, k[1] + dy, D == 3 ? k[D - 1] + dz : 0};
            bool inside = true;
            for (int d = 0; d < D; ++d)
              inside &= q[d] >= 0 && q[d] < nc[d];
            if (!inside) {
              interior = false;
              break;
            }
            const std::size_t cq =
                q[0] + std::size_t(nc[0]) * (q[1] + (D == 3 ? std::size_t(nc[1]) * q[2] : 0));
            interior = cell_volume_[cq] >= full && ghost_volume_[cq] == 0.0f;
          }
      if (interior) {
        for (int l = l0; l <= l1; ++l)
          for (int j = j0; j <= j1; ++j)
            for (int i = i0; i <= i1; ++i)
              g.v[i + std::size_t(g.n[0]) * (j + std::size_t(g.n[1]) * l)] = 1.0f;
        continue;
      }
      // Pack the fluid-like particles within 2h of the cell's nodes.
      std::array<double, D> blo, bhi;
      const int lo_idx[3] = {i0, j0, l0}, hi_idx[3] = {i1, j1, l1};
      for (int d = 0; d < D; ++d) {
        blo[d] = g.origin[d] + lo_idx[d] * g.spacing[d];
        bhi[d] = g.origin[d] + hi_idx[d] * g.spacing[d];
      }
      for (int d = 0; d < D; ++d)
        px[d].clear();
      pv.clear();
      sph::IndexRange rows[sph::CellGrid<D>::rows];
      const int nr = grid_.neighbour_rows(std::size_t(c), rows);
      for (int rr = 0; rr < nr; ++rr)
        for (std::uint32_t jp = rows[rr].begin; jp < rows[rr].end; ++jp) {
          if (ps_.kind[jp] == ghost)
            continue;
          double d2 = 0;
          for (int d = 0; d < D; ++d) {
            const double x = ps_.pos[d][jp];
            const double e = x < blo[d] ? blo[d] - x : (x > bhi[d] ? x - bhi[d] : 0.0);
            d2 += e * e;
          }
          if (d2 >= support * support)
            continue;
          for (int d = 0; d < D; ++d)
            px[d].push_back(ps_.pos[d][jp]);
          pv.push_back(volume_[jp]);
        }
      const int m = int(pv.size());
      const float *X = px[0].data(), *Y = px[1].data(), *Z = D == 3 ? px[D - 1].data() : nullptr;
      const float *V = pv.data();
      for (int l = l0; l <= l1; ++l)
        for (int j = j0; j <= j1; ++j)
          for (int i = i0; i <= i1; ++i) {
            const float x = float(g.origin[0] + i * g.spacing[0]);
            const float y = float(g.origin[1] + j * g.spacing[1]);
            const float z = D == 3 ? float(g.origin[2] + l * g.spacing[2]) : 0.0f;
            // sum_q W(x - x_q) V_q, branch-free (vectorised)
            float s = 0;
#pragma omp simd reduction(+ : s)
            for (int q = 0; q < m; ++q) {
              const float ex = X[q] - x, ey = Y[q] - y, ez = D == 3 ? Z[q] - z : 0.0f;
              const float r2 = ex * ex + ey * ey + ez * ez;
              const float qq = std::sqrt(r2) * inv_h;
              const float t = 1.0f - 0.5f * qq;
              const float w = r2 < s2 ? a * t * t * t * t * (2.0f * qq + 1.0f) : 0.0f;
              s += w * V[q];
            }
            g.v[i + std::size_t(g.n[0]) * (j + std::size_t(g.n[1]) * l)] = s;
          }
    }
  }
}

template <int D>
bool SnapshotField<D>::velocity(const Point &x, Point &u, double *indicator_out) const {
  constexpr int M = D + 1;
  double A[M][M] = {}, B[D][M] = {};
  const double inv_h = 1.0 / meta_.h;
  double F = 0;
  for_each_near(x, false, [&](std::uint32_t j, const Point &dj, double wv) {
    double p[M];
    p[0] = 1;
    for (int d = 0; d < D; ++d)
      p[d + 1] = dj[d] * inv_h;
    for (int r = 0; r < M; ++r)
      for (int c = 0; c < M; ++c)
        A[r][c] += wv * p[r] * p[c];
    for (int d = 0; d < D; ++d)
      for (int r = 0; r < M; ++r)
        B[d][r] += wv * double(ps_.vel[d][j]) * p[r];
    F += wv;
  });
  if (indicator_out)
    *indicator_out = F;
  if (!(F >= sph::gauge_threshold))
    return false;
  // Gaussian elimination with partial pivoting on [A | B^T].
  double R[M][M + D];
  for (int r = 0; r < M; ++r) {
    for (int c = 0; c < M; ++c)
      R[r][c] = A[r][c];
    for (int d = 0; d < D; ++d)
      R[r][M + d] = B[d][r];
  }
  for (int c = 0; c < M; ++c) {
    int piv = c;
    for (int r = c + 1; r < M; ++r)
      if (std::abs(R[r][c]) > std::abs(R[piv][c]))
        piv = r;
    if (std::abs(R[piv][c]) < 1e-8 * F)
      return false;
    if (piv != c)
      for (int k = 0; k < M + D; ++k)
        std::swap(R[c][k], R[piv][k]);
    for (int r = 0; r < M; ++r) {
      if (r == c)
        continue;
      const double f = R[r][c] / R[c][c];
      for (int k = c; k < M + D; ++k)
        R[r][k] -= f * R[c][k];
    }
  }
  for (int d = 0; d < D; ++d)
    u[d] = R[0][M + d] / R[0][0];
  return true;
}

template class SnapshotField<2>;
template class SnapshotField<3>;

} // namespace post
