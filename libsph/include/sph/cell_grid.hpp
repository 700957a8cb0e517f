// Cell-linked list with particles sorted by cell (counting sort, x fastest), and within a cell
// in Z-order where the pair loops use block culling (else in their previous order).
//
// The cell size is the kernel support 2h. After sorting, the cells adjacent in x are one
// contiguous index range, so a particle's neighbours lie in 3 ranges in 2D and 9 in 3D.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "sph/particles.hpp"

namespace sph {

struct IndexRange {
  std::uint32_t begin, end;
};

/// Block culling pays where a cell (of 2h) holds enough particles to make compact SIMD blocks:
/// in 3D from (2 h/dx)^3 = 48 lattice particles per cell (h >= 1.82 dx). Measured on the AMD EPYC
/// (AVX2) of stops 14 to 20: the 3D dam break at h = 2 dx (64 per cell) runs its force pass 1.4
/// times as fast with it, the KCS tank at h = 1.5 dx (27 per cell) 11 % slower, and the 2D dam
/// break at h = 2 dx (16 per cell) 12 % slower.
inline bool block_culling_pays(int dimension, double h_over_dx) {
  return dimension == 3 && std::pow(2 * h_over_dx, 3) >= 48;
}

template <int D> class CellGrid {
public:
  static constexpr int rows = D == 2 ? 3 : 9;             // neighbour rows per cell
  static constexpr int neighbour_count = D == 2 ? 9 : 27; // neighbour cells per cell

  /// Box [lo, hi] covered by cells of size `cell`; particles outside fall in the edge cells.
  void setup(const std::array<double, D> &lo, const std::array<double, D> &hi, double cell);

  /// Sorts the store by cell (all state fields move together) and rebuilds the cell ranges.
  /// Within a cell: Z-order (order_in_cell, ties in the previous order) with block culling, else
  /// the previous order (a stable sort).
  void sort(ParticleStore<D> &ps);

  std::size_t cell_count() const { return cell_start_.size() - 1; }
  const std::array<int, D> &dims() const { return n_; }
  double cell_size() const { return cell_; }

  /// Particles in cell c: [cell_start[c], cell_start[c+1]).
  IndexRange cell(std::size_t c) const { return {cell_start_[c], cell_start_[c + 1]}; }

  /// The neighbour rows of cell c (x-adjacent cells merged into one range each).
  int neighbour_rows(std::size_t c, IndexRange *out) const;

  /// The neighbour cells of cell c (c included), one range each, in row order.
  int neighbour_cells(std::size_t c, IndexRange *out) const;

  /// Cell of a point (clamped to the grid).
  std::size_t cell_of(const std::array<Real, D> &x) const;
  /// A point's place in the order within its cell: the Z-order index of its sixteenth of the
  /// cell in each direction.
  std::uint32_t order_in_cell(const std::array<Real, D> &x) const;

  /// True when a fluid-like (non-ghost) particle lies in the neighbour rows of cell c; counted
  /// per cell at each sort.
  bool fluid_in_reach(std::size_t c) const;

  /// Neighbour rows around an arbitrary point.
  int neighbour_rows_of_point(const std::array<Real, D> &x, IndexRange *out) const {
    return neighbour_rows(cell_of(x), out);
  }

  bool inside(const std::array<Real, D> &x) const;

  /// A symmetry plane y = y0 (3D half-ship scenes): every pass that gathers over neighbours
  /// also sees the mirror images (y -> 2 y0 - y, v_y -> -v_y) of the particles within the
  /// support of the plane, so that nothing sticks to it and the kernel support stays full.
  void set_symmetry_plane(Real y0) {
    mirror_ = true;
    mirror_y_ = y0;
  }
  bool has_symmetry_plane() const { return mirror_; }
  Real symmetry_plane() const { return mirror_y_; }

  /// Whether the pair loops gather candidates per neighbour cell in SIMD blocks and skip the
  /// blocks out of each particle's reach (see delta_sph.cpp), or run over all candidates of the
  /// neighbour rows. Set from the case at set-up (block_culling_pays).
  void set_block_culling(bool on) { cull_ = on; }
  bool block_culling() const { return cull_; }

  /// Bytes held by the grid (cell tables and the sort's work arrays).
  std::size_t bytes() const {
    return (cell_start_.capacity() + fluid_before_.capacity() + order_.capacity() +
            count_.capacity()) *
               sizeof(std::uint32_t) +
           tmp_.capacity();
  }

private:
  bool cull_ = false;
  bool mirror_ = false;
  Real mirror_y_ = 0;
  /// Calls f(first_cell, end_cell) for each x-row of neighbour cells of c (3 in 2D, 9 in 3D)
  /// until f returns true.
  template <class F> void for_each_row(std::size_t c, F &&f) const;

  std::array<double, D> lo_{}, hi_{};
  double cell_ = 1, inv_cell_ = 1;
  std::array<int, D> n_{};
  std::vector<std::uint32_t> cell_start_;   // size cells+1
  std::vector<std::uint32_t> fluid_before_; // fluid-like particles in cells before c (cells+1)
  std::vector<std::uint32_t> order_;        // permutation, work
  std::vector<std::uint32_t> count_;        // work
  std::vector<std::byte> tmp_;              // permutation buffer
};

} // namespace sph
