// Kernel interpolation from one snapshot's particles onto points, columns and grids.
//
// All sums run over the fluid-like particles (fluid and buffer particles, never ghosts), with the
// Wendland C2 kernel of the run (sph::WendlandC2, support 2h) and volumes V_j = m_j / rho_j:
//   fluid indicator     F(x) = sum_j W(x - x_j) V_j   (the Shepard sum of sph::wave_gauge)
//   solid indicator     G(x) = sum_g W(x - x_g) V_g   over ghost particles (optionally one body)
//   velocity            linear moving least squares: u(x) = a_0 of the weighted fit
//                       u_j ~ a_0 + a . (x_j - x) with weights W V_j, exact for linear fields.
// The free surface is where F passes sph::gauge_threshold (0.5), as for sph-run's gauges.
#pragma once

#include <array>
#include <cstddef>
#include <filesystem>
#include <optional>
#include <vector>

#include "sph/cell_grid.hpp"
#include "sph/kernel.hpp"
#include "sph/particles.hpp"
#include "sph/probes.hpp"
#include "sph/snapshot.hpp"

namespace post {

/// A regular grid of node values, x fastest: value(i, j, k) = v[i + n0 (j + n1 k)], node
/// position origin + (i, j, k) * spacing. 2D grids have n[2] == 1.
struct Grid {
  std::array<int, 3> n{1, 1, 1};
  std::array<double, 3> origin{}, spacing{1, 1, 1};
  std::vector<float> v;
  std::size_t size() const { return std::size_t(n[0]) * n[1] * n[2]; }
  float at(int i, int j, int k) const {
    return v[i + std::size_t(n[0]) * (j + std::size_t(n[1]) * k)];
  }
};

template <int D> class SnapshotField {
public:
  using Point = std::array<double, D>;

  /// Takes the particles of a snapshot and sorts them by cell (cell = 2h). With `mirror_y` (3D
  /// half-ship scenes: the symmetry plane y = mirror_y), the particles within 2h of the plane
  /// get mirror images (y and v_y mirrored), as in the solver, so that sums near the plane are
  /// whole; the bounding boxes are those of the particles themselves.
  SnapshotField(sph::ParticleStore<D> ps, sph::SnapshotMeta meta,
                std::optional<double> mirror_y = {});

  /// Reads and checks a snapshot file (throws sph::SnapshotError naming the file).
  static void read(const std::filesystem::path &file, sph::ParticleStore<D> &ps,
                   sph::SnapshotMeta &meta);
  static SnapshotField read(const std::filesystem::path &file);

  const sph::SnapshotMeta &meta() const { return meta_; }
  const sph::ParticleStore<D> &particles() const { return ps_; }
  double dx() const { return meta_.dx; }
  double h() const { return meta_.h; }
  bool has_fluid() const { return fluid_count_ > 0; }

  /// Bounding boxes of the fluid-like particles and of all particles (tank coordinates).
  const Point &fluid_lo() const { return fluid_lo_; }
  const Point &fluid_hi() const { return fluid_hi_; }
  const Point &all_lo() const { return all_lo_; }
  const Point &all_hi() const { return all_hi_; }

  double indicator(const Point &x) const;
  /// Sum over ghost particles; body < 0: every solid, else only that solid index.
  double solid_indicator(const Point &x, int body = -1) const;

  /// Wave gauge of Eq. 7 at a horizontal position (x[, y]): sph::wave_gauge on
  /// sph::wave_gauge_column, the definition of sph-run's monitors (points dx/8 apart from 2h above
  /// the fluid down to the lowest particle, the highest point where F >= 0.5, refined linearly);
  /// near solids, wall_gauge (sph-run's sph::wave_gauge_at_wall). NaN where the column is dry.
  double gauge(const std::array<double, D - 1> &horizontal) const;

  /// Wave gauge next to a wall: the same column, with F / (1 - G) in place of F (G over all
  /// ghosts), which is 1/2 at the free surface against a vertical wall and equals F away from
  /// solids. Points inside the solid (G >= 1/2) are skipped. NaN where the column is dry.
  double wall_gauge(const std::array<double, D - 1> &horizontal) const;

  /// wall_gauge's scan on a path that may lean: `at(z, p)` sets the path's point p at height z
  /// (heights dx/8 apart, from 2h above the fluid down to the lowest particle), or returns false
  /// where the path has no point there. Returns false where the path is dry; else sets `hit` to
  /// the highest point where F / (1 - G) >= 1/2, refined linearly towards the point above it
  /// (Eq. 7). Points inside a solid (G >= 1/2) and missing points break the refinement.
  template <class PathAt> bool surface_on_path(PathAt &&at, Point &hit) const {
    if (!has_fluid())
      return false;
    const double dz = meta_.dx / 8, threshold = sph::gauge_threshold;
    const double z_max = fluid_hi_[D - 1] + 2.0 * meta_.h, z_min = all_lo_[D - 1];
    Point p{}, p_above{};
    double above = 0;
    bool above_valid = false;
    for (double z = z_max; z >= z_min; z -= dz) {
      if (!at(z, p)) {
        above_valid = false;
        continue;
      }
      p[D - 1] = z;
      const double g = solid_indicator(p);
      if (g >= 0.5) { // inside the solid: no free surface here
        above_valid = false;
        continue;
      }
      const double phi = indicator(p) / (1.0 - g);
      if (phi >= threshold) {
        hit = p;
        if (above_valid) {
          const double a = (phi - threshold) / (phi - above);
          for (int d = 0; d < D - 1; ++d)
            hit[d] += a * (p_above[d] - p[d]);
          hit[D - 1] = z + dz * (phi - threshold) / (phi - above);
        }
        return true;
      }
      above = phi;
      p_above = p;
      above_valid = true;
    }
    return false;
  }

  /// F on the nodes of `g` (n, origin and spacing set by the caller; v is filled). Nodes whose
  /// whole neighbourhood of cells is filled with fluid volume (>= 80 %) and holds no ghost are
  /// set to 1 without summation; nodes with no fluid within 2h get 0.
  void indicator_grid(Grid &g) const;

  /// False when no ghost particle lies in the cells around x (then G(x) = 0).
  bool ghosts_near(const Point &x) const;

  /// Velocity by linear MLS at x; false (u untouched) where F < 0.5 or the fit is singular.
  bool velocity(const Point &x, Point &u, double *indicator_out = nullptr) const;

private:
  template <class F> void for_each_near(const Point &x, bool ghosts, F &&f) const;

  sph::ParticleStore<D> ps_;
  sph::SnapshotMeta meta_;
  sph::CellGrid<D> grid_;
  sph::WendlandC2<D> kernel_;
  std::array<double, D> grid_lo_{};
  std::vector<float> volume_;       // V_j = m_j / rho_j (sorted order)
  std::vector<float> cell_volume_;  // fluid-like volume per cell
  std::vector<float> ghost_volume_; // ghost volume per cell
  std::size_t fluid_count_ = 0;
  Point fluid_lo_{}, fluid_hi_{}, all_lo_{}, all_hi_{};
};

extern template class SnapshotField<2>;
extern template class SnapshotField<3>;

} // namespace post
