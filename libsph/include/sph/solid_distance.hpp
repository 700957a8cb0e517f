// The signed distance to a solid's surface on a lattice: the wall guard's inside test for a solid
// given as a mesh (the hull). kcs-prep computes it from the mesh (libgeom, CGAL) at the lattice
// sites around the hull and writes DIR/hull_distance.h5; sph-run reads it. Plain data here:
// libsph has no geometry library.
//
// File layout (format "kcs-sph solid distance 1"):
//   /distance  (n_z n_y) x n_x  float32 [m], negative inside the solid; row k n_y + j
//   root attributes: format (string), origin_x, origin_y, origin_z (double: the position of
//                    sample (0, 0, 0)), spacing (double), n_y, n_z (int64), body (int: the
//                    ghost particles' body index),
//                    exact_within (double: |distance| is exact up to this depth; beyond it, a
//                    lower bound of the right sign)
// Written atomically (temporary name, then rename) with a checksum per chunk, like snapshots.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <vector>

namespace sph {

struct SolidDistance {
  std::array<double, 3> origin{};  // position of sample (0, 0, 0) [m]
  double spacing = 0;              // [m]
  std::array<std::int64_t, 3> n{}; // samples along x, y, z
  std::vector<float> phi;          // [m]; sample (i, j, k) at index (k n_y + j) n_x + i
  int body = 0;                    // body index of the solid's ghost particles
  double exact_within = 0;         // [m]

  bool empty() const { return phi.empty(); }

  /// Trilinear value of the distance at x. Within one spacing outside the lattice the nearest
  /// edge value is taken: at a symmetry plane (the half hull's lattice starts half a spacing from
  /// it) that is the interpolation between the edge samples and their mirror images, where the
  /// distance is even; elsewhere the lattice's edges lie 2h + dx from the solid. Returns false
  /// further out (there the point is outside the solid).
  bool value(const std::array<double, 3> &x, double &v) const {
    std::int64_t c[3];
    double f[3];
    for (int d = 0; d < 3; ++d) {
      double s = (x[d] - origin[d]) / spacing;
      if (!(s >= -1 && s <= double(n[d])))
        return false;
      s = std::clamp(s, 0.0, double(n[d] - 1));
      c[d] = std::min<std::int64_t>(std::int64_t(s), n[d] - 2);
      f[d] = s - double(c[d]);
    }
    const std::int64_t sx = 1, sy = n[0], sz = n[0] * n[1];
    const float *p = phi.data() + c[2] * sz + c[1] * sy + c[0];
    const double a00 = p[0] + f[0] * (p[sx] - p[0]);
    const double a10 = p[sy] + f[0] * (p[sx + sy] - p[sy]);
    const double a01 = p[sz] + f[0] * (p[sx + sz] - p[sz]);
    const double a11 = p[sy + sz] + f[0] * (p[sx + sy + sz] - p[sy + sz]);
    const double b0 = a00 + f[1] * (a10 - a00), b1 = a01 + f[1] * (a11 - a01);
    v = b0 + f[2] * (b1 - b0);
    return true;
  }

  /// Gradient of the distance at x (where value() answers): differences of value() between
  /// x -+ half a spacing along each axis, both points kept on the lattice (so one-sided at its
  /// edge, and 0 along an axis where x lies beyond the edge: the even extension).
  std::array<double, 3> gradient(const std::array<double, 3> &x) const {
    std::array<double, 3> g{};
    const double e = 0.5 * spacing;
    for (int d = 0; d < 3; ++d) {
      const double lo = origin[d], hi = origin[d] + double(n[d] - 1) * spacing;
      std::array<double, 3> a = x, b = x;
      a[d] = std::clamp(x[d] - e, lo, hi);
      b[d] = std::clamp(x[d] + e, lo, hi);
      double va, vb;
      if (b[d] - a[d] > 1e-9 * spacing && value(a, va) && value(b, vb))
        g[d] = (vb - va) / (b[d] - a[d]);
    }
    return g;
  }
};

/// The value of the root attribute `format`.
inline constexpr const char *solid_distance_format = "kcs-sph solid distance 1";

/// Writes the field (atomically); throws SnapshotError naming the file.
void write_solid_distance(const std::filesystem::path &file, const SolidDistance &field);
/// Reads and validates the field; throws SnapshotError naming the file and the problem.
SolidDistance read_solid_distance(const std::filesystem::path &file);

} // namespace sph
