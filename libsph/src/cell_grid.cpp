#include "sph/cell_grid.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace sph {

template <int D>
void CellGrid<D>::setup(const std::array<double, D> &lo, const std::array<double, D> &hi,
                        double cell) {
  lo_ = lo;
  hi_ = hi;
  cell_ = cell;
  inv_cell_ = 1.0 / cell;
  std::size_t total = 1;
  for (int d = 0; d < D; ++d) {
    n_[d] = std::max(1, static_cast<int>(std::ceil((hi[d] - lo[d]) * inv_cell_)));
    total *= static_cast<std::size_t>(n_[d]);
  }
  if (total > (std::size_t{1} << 31))
    throw std::runtime_error("cell grid too large: " + std::to_string(total) + " cells");
  cell_start_.assign(total + 1, 0);
  count_.assign(total, 0);
}

template <int D> std::size_t CellGrid<D>::cell_of(const std::array<Real, D> &x) const {
  std::size_t c = 0, stride = 1;
  for (int d = 0; d < D; ++d) {
    // Clamp in floating point first: a point far outside must not overflow the int conversion.
    const double kf =
        std::clamp(std::floor((double(x[d]) - lo_[d]) * inv_cell_), 0.0, double(n_[d] - 1));
    const int k = std::isfinite(kf) ? static_cast<int>(kf) : 0;
    c += static_cast<std::size_t>(k) * stride;
    stride *= static_cast<std::size_t>(n_[d]);
  }
  return c;
}

template <int D> std::uint32_t CellGrid<D>::order_in_cell(const std::array<Real, D> &x) const {
  // Morton (Z-order) index of the point's sixteenth of the cell in each direction, x lowest.
  std::uint32_t key = 0;
  for (int d = 0; d < D; ++d) {
    const double f = (double(x[d]) - lo_[d]) * inv_cell_;
    const double s = std::clamp(std::floor(16.0 * (f - std::floor(f))), 0.0, 15.0);
    const std::uint32_t k = std::isfinite(s) ? static_cast<std::uint32_t>(s) : 0u;
    for (int bit = 0; bit < 4; ++bit)
      key |= ((k >> bit) & 1u) << (bit * D + d);
  }
  return key;
}

template <int D> bool CellGrid<D>::inside(const std::array<Real, D> &x) const {
  for (int d = 0; d < D; ++d)
    if (!(x[d] >= lo_[d] && x[d] <= hi_[d]))
      return false;
  return true;
}

template <int D> void CellGrid<D>::sort(ParticleStore<D> &ps) {
  const std::size_t n = ps.size();
  order_.resize(n);
  auto cell_of_particle = [&](std::size_t i) {
    std::array<Real, D> x;
    for (int d = 0; d < D; ++d)
      x[d] = ps.pos[d][i];
    return cell_of(x);
  };
  // Counting sort, stable: the order depends only on positions, never on threads. The cell of
  // a particle is computed twice rather than stored (4 bytes per particle saved).
  std::fill(count_.begin(), count_.end(), 0u);
  for (std::size_t i = 0; i < n; ++i)
    ++count_[cell_of_particle(i)];
  std::uint32_t acc = 0;
  for (std::size_t c = 0; c < count_.size(); ++c) {
    cell_start_[c] = acc;
    acc += count_[c];
    count_[c] = cell_start_[c];
  }
  cell_start_[count_.size()] = acc;
  for (std::size_t i = 0; i < n; ++i)
    order_[count_[cell_of_particle(i)]++] = static_cast<std::uint32_t>(i);
  // With block culling, Z-order within a cell (ties by index): consecutive particles are close
  // in space, so a SIMD block of pair candidates is compact and a pair loop can skip the blocks
  // out of a particle's reach.
  const std::ptrdiff_t nc = cull_ ? static_cast<std::ptrdiff_t>(count_.size()) : 0;
#pragma omp parallel for schedule(dynamic, 64)
  for (std::ptrdiff_t c = 0; c < nc; ++c) {
    const std::uint32_t b = cell_start_[c], e = cell_start_[c + 1];
    if (e - b < 2)
      continue;
    thread_local std::vector<std::uint64_t> keyed;
    keyed.clear();
    for (std::uint32_t k = b; k < e; ++k) {
      const std::uint32_t i = order_[k];
      std::array<Real, D> x;
      for (int d = 0; d < D; ++d)
        x[d] = ps.pos[d][i];
      keyed.push_back(std::uint64_t{order_in_cell(x)} << 32 | i);
    }
    std::sort(keyed.begin(), keyed.end());
    for (std::uint32_t k = b; k < e; ++k)
      order_[k] = static_cast<std::uint32_t>(keyed[k - b]);
  }
  ps.permute(order_, tmp_);
  // Fluid-like particles per cell, as a prefix over cells.
  fluid_before_.resize(count_.size() + 1);
  std::uint32_t fluid = 0;
  for (std::size_t c = 0; c < count_.size(); ++c) {
    fluid_before_[c] = fluid;
    for (std::uint32_t i = cell_start_[c]; i < cell_start_[c + 1]; ++i)
      fluid += ps.kind[i] != static_cast<std::uint8_t>(Kind::ghost);
  }
  fluid_before_[count_.size()] = fluid;
}

template <int D> template <class F> void CellGrid<D>::for_each_row(std::size_t c, F &&f) const {
  std::array<int, D> k;
  std::size_t r = c;
  for (int d = 0; d < D; ++d) {
    k[d] = static_cast<int>(r % static_cast<std::size_t>(n_[d]));
    r /= static_cast<std::size_t>(n_[d]);
  }
  const int x0 = std::max(k[0] - 1, 0), x1 = std::min(k[0] + 1, n_[0] - 1);
  const int z0 = D == 3 ? std::max(k[D - 1] - 1, 0) : 0;
  const int z1 = D == 3 ? std::min(k[D - 1] + 1, n_[D - 1] - 1) : 0;
  for (int z = z0; z <= z1; ++z)
    for (int y = std::max(k[1] - 1, 0); y <= std::min(k[1] + 1, n_[1] - 1); ++y) {
      const std::size_t row = (static_cast<std::size_t>(z) * (D == 3 ? n_[1] : 1) + y) * n_[0];
      if (f(row + x0, row + x1 + 1))
        return;
    }
}

template <int D> bool CellGrid<D>::fluid_in_reach(std::size_t c) const {
  bool found = false;
  for_each_row(c, [&](std::size_t first, std::size_t end) {
    found = fluid_before_[end] > fluid_before_[first];
    return found;
  });
  return found;
}

template <int D> int CellGrid<D>::neighbour_rows(std::size_t c, IndexRange *out) const {
  int m = 0;
  for_each_row(c, [&](std::size_t first, std::size_t end) {
    out[m++] = {cell_start_[first], cell_start_[end]};
    return false;
  });
  return m;
}

template <int D> int CellGrid<D>::neighbour_cells(std::size_t c, IndexRange *out) const {
  int m = 0;
  for_each_row(c, [&](std::size_t first, std::size_t end) {
    for (std::size_t k = first; k < end; ++k)
      out[m++] = {cell_start_[k], cell_start_[k + 1]};
    return false;
  });
  return m;
}

template class CellGrid<2>;
template class CellGrid<3>;

} // namespace sph
