#include "sph/probes.hpp"

#include <cmath>
#include <limits>

namespace sph {

namespace {
template <int D, class F>
void for_each_near(const ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &k,
                   const std::array<Real, D> &x, F &&f) {
  IndexRange rows[CellGrid<D>::rows];
  const int nr = grid.neighbour_rows_of_point(x, rows);
  for (int r = 0; r < nr; ++r)
    for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
      if (ps.kind[j] == static_cast<std::uint8_t>(Kind::ghost))
        continue;
      std::array<Real, D> d;
      Real r2 = 0;
      for (int c = 0; c < D; ++c) {
        d[c] = x[c] - ps.pos[c][j];
        r2 += d[c] * d[c];
      }
      if (r2 < k.support2)
        f(j, d, k.W(r2));
    }
}
/// Eq. 7's scan down a vertical column: points dz apart from z_max down to z_min, `phi(z)` the
/// indicator there, or NaN at a point to pass over (inside a solid), which breaks the refinement.
/// Returns the highest point where phi >= gauge_threshold, refined linearly towards the point
/// above it; NaN where there is none (a dry column).
template <class Phi> double scan_column(double z_min, double z_max, double dz, Phi &&phi) {
  double above = 0; // phi at the point above
  bool above_valid = false;
  for (double z = z_max; z >= z_min; z -= dz) {
    const double s = phi(z);
    if (std::isnan(s)) {
      above_valid = false;
      continue;
    }
    if (s >= gauge_threshold)
      return above_valid ? z + dz * (s - gauge_threshold) / (s - above) : z;
    above = s;
    above_valid = true;
  }
  return std::numeric_limits<double>::quiet_NaN();
}
/// The fluid and solid indicators F and G of Eq. 7 at the points of a vertical column, with the
/// mirror images across a symmetry plane (half ship) counted as in the solver's sums: those
/// within the support of x are the particles within the support of x's own mirror image.
template <int D> class ColumnIndicators {
public:
  ColumnIndicators(const ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel,
                   const std::array<Real, D - 1> &horizontal)
      : ps_(ps), grid_(grid), kernel_(kernel),
        mirror_(D == 3 && grid.has_symmetry_plane() &&
                double(horizontal[D == 3 ? 1 : 0]) - grid.symmetry_plane() <
                    double(kernel.support)) {
    for (int c = 0; c < D - 1; ++c)
      x_[c] = horizontal[c];
  }
  /// F and G at height z.
  void at(double z) {
    x_[D - 1] = Real(z);
    f = g = 0;
    gather(x_);
    if constexpr (D == 3)
      if (mirror_) {
        std::array<Real, D> xm = x_;
        xm[1] = Real(2.0 * grid_.symmetry_plane() - double(x_[1]));
        gather(xm);
      }
  }
  double f = 0, g = 0;

private:
  void gather(const std::array<Real, D> &p) {
    IndexRange rows[CellGrid<D>::rows];
    const int nr = grid_.neighbour_rows_of_point(p, rows);
    for (int r = 0; r < nr; ++r)
      for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
        Real r2 = 0;
        for (int c = 0; c < D; ++c) {
          const Real d = p[c] - ps_.pos[c][j];
          r2 += d * d;
        }
        if (r2 < kernel_.support2)
          (ps_.kind[j] == static_cast<std::uint8_t>(Kind::ghost) ? g : f) +=
              double(kernel_.W(r2)) * ps_.mass[j] / ps_.rho[j];
      }
  }
  const ParticleStore<D> &ps_;
  const CellGrid<D> &grid_;
  const WendlandC2<D> &kernel_;
  const bool mirror_;
  std::array<Real, D> x_{};
};
} // namespace

template <int D>
double probe_pressure(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                      const WendlandC2<D> &kernel, const Physics &phy,
                      const std::array<Real, D> &x) {
  double sw = 0, sp = 0, sh = 0;
  for_each_near<D>(ps, grid, kernel, x, [&](std::uint32_t j, const std::array<Real, D> &d, Real w) {
    sw += w;
    sp += double(ps.p[j]) * w;
    double gr = 0;
    for (int c = 0; c < D; ++c)
      gr += phy.g[c] * d[c];
    sh += double(ps.rho[j]) * gr * w;
  });
  return sw > 1e-6 * kernel.a ? (sp + sh) / sw : 0.0;
}

template <int D>
BodyForce<D> body_force(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                        const WendlandC2<D> &kernel, const Physics &phy, std::uint8_t body) {
  // Serial, in store order: the log is the same bits at any thread count.
  BodyForce<D> f{};
  const bool mirror = D == 3 && grid.has_symmetry_plane();
  const Real y0 = grid.symmetry_plane();
  const Eq6Rule eq6(phy, ps);
  const double visc_coef = phy.alpha * phy.c0 * phy.h * phy.rho0; // Eq. 5
  const double eta2 = 0.01 * phy.h * phy.h;
  for (std::size_t g = 0; g < ps.size(); ++g) {
    if (ps.kind[g] != static_cast<std::uint8_t>(Kind::ghost) || ps.body[g] != body)
      continue;
    std::array<Real, D> xg;
    for (int c = 0; c < D; ++c)
      xg[c] = ps.pos[c][g];
    IndexRange rows[CellGrid<D>::rows];
    const int nr = grid.neighbour_rows_of_point(xg, rows);
    const double vg = double(ps.mass[g]) / ps.rho[g];
    const bool viscous = ps.visc_weight.size() == ps.size() && ps.visc_weight[g] > 0;
    const int sweeps = mirror && xg[1] - y0 < kernel.support ? 2 : 1;
    for (int sweep = 0; sweep < sweeps; ++sweep)
      for (int r = 0; r < nr; ++r)
        for (std::uint32_t i = rows[r].begin; i < rows[r].end; ++i) {
          if (ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost))
            continue;
          std::array<double, D> d, du; // r_i - r_g, u_g - u_i
          double r2 = 0, du_d = 0;
          for (int c = 0; c < D; ++c) {
            const bool flip = c == 1 && sweep == 1;
            const Real xi = flip ? Real(2) * y0 - ps.pos[c][i] : ps.pos[c][i];
            d[c] = double(xi) - xg[c];
            r2 += d[c] * d[c];
            du[c] = double(ps.vel[c][g]) - (flip ? -1.0 : 1.0) * ps.vel[c][i];
            du_d += du[c] * d[c];
          }
          if (!(r2 < kernel.support2))
            continue;
          double psum = double(ps.p[i]) + ps.p[g];
          if (psum < 0 && eq6.clips(i))
            psum = 0; // Eq. 6, as the momentum equation applies it
          const double vv = vg * ps.mass[i] / ps.rho[i] * kernel.F(Real(r2)); // V_g V_i F
          for (int c = 0; c < D; ++c)
            f.pressure[c] += vv * psum * d[c];
          if (!viscous)
            continue;
          // Minus the fluid's share of Eq. 5 (pi_ig, with r_gi = -d) and of the Morris term.
          const double pi = -du_d / (r2 + eta2);
          const double morris = phy.nu * (double(ps.rho[i]) + ps.rho[g]) * r2 / (r2 + eta2);
          for (int c = 0; c < D; ++c)
            f.viscous[c] += vv * (-visc_coef * pi * d[c] + morris * du[c]);
        }
  }
  for (int c = 0; c < D; ++c)
    f.total[c] = f.pressure[c] + f.viscous[c];
  return f;
}

template <int D>
double wave_gauge(const ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel,
                  const std::array<Real, D - 1> &horizontal, double z_min, double z_max,
                  double dx) {
  ColumnIndicators<D> col(ps, grid, kernel, horizontal);
  return scan_column(z_min, z_max, dx / 8, [&](double z) {
    col.at(z);
    return col.f;
  });
}

template <int D>
double wave_gauge_at_wall(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                          const WendlandC2<D> &kernel, const std::array<Real, D - 1> &horizontal,
                          double z_min, double z_max, double dx) {
  ColumnIndicators<D> col(ps, grid, kernel, horizontal);
  return scan_column(z_min, z_max, dx / 8, [&](double z) {
    col.at(z);
    // Inside the solid (G >= 1/2) there is no free surface: the point is passed over.
    return col.g >= 0.5 ? std::numeric_limits<double>::quiet_NaN() : col.f / (1.0 - col.g);
  });
}

template <int D> std::array<double, 2> wave_gauge_column(const ParticleStore<D> &ps, double h) {
  double lo = std::numeric_limits<double>::max(), hi = std::numeric_limits<double>::lowest();
  double top = hi; // of all particles, where there is no fluid
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double z = ps.pos[D - 1][i];
    lo = std::min(lo, z);
    top = std::max(top, z);
    if (ps.kind[i] != static_cast<std::uint8_t>(Kind::ghost))
      hi = std::max(hi, z);
  }
  if (ps.size() == 0)
    return {0.0, 0.0};
  return {lo, (hi == std::numeric_limits<double>::lowest() ? top : hi) + 2.0 * h};
}

template <int D> double front_position(const ParticleStore<D> &ps) {
  double xmax = std::numeric_limits<double>::lowest();
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.kind[i] == static_cast<std::uint8_t>(Kind::fluid))
      xmax = std::max(xmax, double(ps.pos[0][i]));
  return xmax;
}

#define SPH_INSTANTIATE(D)                                                                         \
  template BodyForce<D> body_force<D>(const ParticleStore<D> &, const CellGrid<D> &,               \
                                      const WendlandC2<D> &, const Physics &, std::uint8_t);       \
  template double probe_pressure<D>(const ParticleStore<D> &, const CellGrid<D> &,                 \
                                    const WendlandC2<D> &, const Physics &,                        \
                                    const std::array<Real, D> &);                                  \
  template double wave_gauge<D>(const ParticleStore<D> &, const CellGrid<D> &,                     \
                                const WendlandC2<D> &, const std::array<Real, D - 1> &, double,    \
                                double, double);                                                   \
  template double wave_gauge_at_wall<D>(const ParticleStore<D> &, const CellGrid<D> &,             \
                                        const WendlandC2<D> &, const std::array<Real, D - 1> &,    \
                                        double, double, double);                                   \
  template std::array<double, 2> wave_gauge_column<D>(const ParticleStore<D> &, double);           \
  template double front_position<D>(const ParticleStore<D> &);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

} // namespace sph
