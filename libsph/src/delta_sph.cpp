#include "sph/delta_sph.hpp"

// GCC 12's AVX-512 sqrt (avx512fintrin.h, _mm512_sqrt_ps through std::experimental::sqrt) passes
// _mm512_undefined_ps() as the masked-off source and then warns that it "may be used
// uninitialized" where the kernel is inlined into the pair loops (GCC PR 105593, fixed in GCC 13).
// The value is never read (the mask is all ones); the warning is switched off for this file only.
#if defined(__GNUC__) && !defined(__clang__) && __GNUC__ < 13
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>
#if defined(__AVX512F__)
#include <immintrin.h>
#endif
#include <limits>
#include <numbers>
#include <type_traits>
#include <vector>

namespace sph {

namespace {

/// Runs body(cell_range, rows, n_rows) for every non-empty cell, in parallel over cells.
template <int D, class Body> void for_each_cell(const CellGrid<D> &grid, Body &&body) {
  const std::ptrdiff_t nc = static_cast<std::ptrdiff_t>(grid.cell_count());
#pragma omp parallel for schedule(dynamic, 8)
  for (std::ptrdiff_t c = 0; c < nc; ++c) {
    const IndexRange cr = grid.cell(static_cast<std::size_t>(c));
    if (cr.begin == cr.end)
      continue;
    IndexRange rows[CellGrid<D>::rows];
    const int nr = grid.neighbour_rows(static_cast<std::size_t>(c), rows);
    if constexpr (std::is_invocable_v<Body, IndexRange, const IndexRange *, int, std::size_t>)
      body(cr, rows, nr, static_cast<std::size_t>(c));
    else
      body(cr, rows, nr);
  }
}

inline bool is_fluid_like(std::uint8_t k) {
  return k != static_cast<std::uint8_t>(Kind::ghost);
}

/// Pointers to the fields a pair loop reads, for filling a CandidatePack.
template <int D> struct Sources {
  const Real *X[D], *U[D], *G[D];
  const Real *rho, *p, *mass, *wf, *wv;
  std::size_t n;       // particles
  bool mirror = false; // a symmetry plane y = mirror_y (3D): pack mirror images too
  Real mirror_y = 0;
  Sources(const ParticleStore<D> &ps, const CellGrid<D> &grid)
      : rho(ps.rho.data()), p(ps.p.data()), mass(ps.mass.data()), wf(ps.fluid_weight.data()),
        wv(ps.visc_weight.data()), n(ps.size()), mirror(D == 3 && grid.has_symmetry_plane()),
        mirror_y(grid.symmetry_plane()) {
    for (int d = 0; d < D; ++d) {
      X[d] = ps.pos[d].data();
      U[d] = ps.vel[d].data();
      G[d] = ps.grad_rho[d].data();
    }
  }
};

// Fields a pass copies into its pack.
enum PackField : unsigned { pk_vel = 1, pk_grad = 2, pk_p = 4, pk_weights = 8 };

/// One register of floats (8 with AVX2, 16 with AVX-512): the pair loops' SIMD block.
using SimdReal = stdx::native_simd<Real>;

/// Loads the SIMD block of `a` that starts at j.
inline SimdReal load_block(const Real *a, std::ptrdiff_t j) {
  return SimdReal(a + j, stdx::element_aligned);
}

/// For each byte of bits, the positions of its set bits in increasing order (then zeros).
inline constexpr auto set_bit_offsets = [] {
  std::array<std::array<std::uint8_t, 8>, 256> t{};
  for (unsigned v = 0; v < 256; ++v) {
    int m = 0;
    for (std::uint8_t k = 0; k < 8; ++k)
      if ((v >> k) & 1u)
        t[v][m++] = k;
  }
  return t;
}();

/// Per-thread contiguous copy of a cell's pair candidates, padded to whole SIMD blocks with
/// far-away dummies (zero volume and weights), so that a pair loop is branch-free SIMD with no
/// remainder. Two ways to fill it:
/// - fill(): the particles of the neighbour rows (for the ghost pass only the fluid-like ones)
///   within the support of the box around the cell's particles; with AVX-512 16 at a time;
/// - fill_blocks(): whole groups of consecutive particles of each neighbour cell, one SIMD block
///   each, with their bounding boxes. The cells are in Z-order, so a group is compact, and
///   reach() lists the blocks within a particle's support: the loop skips the rest (in the 3D
///   dam break at h = 2 dx, 1.7 SIMD lanes per pair within the support, against 3.6 for fill()).
/// The vectors only grow, so after the first steps no step allocates.
template <int D> struct CandidatePack {
  static constexpr std::size_t lanes = SimdReal::size();
  std::array<std::vector<Real>, D> x, u, g, bmin, bmax;
  std::vector<Real> rho, p, vol, wf, wv;
  std::vector<std::uint32_t> active;  // first candidate of each block a particle runs over
  std::vector<std::uint8_t> in_reach; // work of reach()
  std::uint32_t all_blocks = 0;       // the pack's blocks (without culling)
  std::size_t n = 0;

  std::size_t size() const { return n; }
  void reserve_for(std::size_t m) {
    if (rho.size() >= m)
      return;
    const std::size_t cap = std::max<std::size_t>(m, 2 * rho.size());
    for (int d = 0; d < D; ++d) {
      x[d].resize(cap);
      u[d].resize(cap);
      g[d].resize(cap);
      bmin[d].resize(cap / lanes + 1);
      bmax[d].resize(cap / lanes + 1);
    }
    for (auto *v : {&rho, &p, &vol, &wf, &wv})
      v->resize(cap);
    active.resize(cap / lanes + 16);
    in_reach.resize(cap / lanes + 16);
  }

  /// The blocks with a candidate within the support (r^2 < support2) of the point xi, as first
  /// indices in `active`; returns their count. Blocks out of reach would add exact zeros.
  std::uint32_t reach(const Real *xi, Real support2) {
    const std::ptrdiff_t nb = static_cast<std::ptrdiff_t>(n / lanes);
    const Real x0 = xi[0], x1 = xi[1], x2 = xi[D - 1];
    const Real *__restrict l0 = bmin[0].data(), *__restrict l1 = bmin[1].data(),
                           *__restrict l2 = bmin[D - 1].data();
    const Real *__restrict h0 = bmax[0].data(), *__restrict h1 = bmax[1].data(),
                           *__restrict h2 = bmax[D - 1].data();
    std::uint8_t *__restrict in = in_reach.data();
#pragma omp simd
    for (std::ptrdiff_t b = 0; b < nb; ++b) {
      const Real e0 = std::max(std::max(l0[b] - x0, x0 - h0[b]), Real(0));
      const Real e1 = std::max(std::max(l1[b] - x1, x1 - h1[b]), Real(0));
      Real e2 = e0 * e0 + e1 * e1;
      if constexpr (D == 3) {
        const Real e = std::max(std::max(l2[b] - x2, x2 - h2[b]), Real(0));
        e2 += e * e;
      }
      in[b] = e2 < support2 ? 1 : 0;
    }
    for (std::ptrdiff_t b = nb; b < (nb + 7) / 8 * 8; ++b)
      in[b] = 0;
    // Compaction, 8 blocks at a time: the 8 flags as one byte of bits, and a table of the
    // offsets of its set bits.
    std::uint32_t m = 0;
    for (std::ptrdiff_t b = 0; b < nb; b += 8) {
      std::uint64_t flags;
      std::memcpy(&flags, in + b, 8);
      const unsigned bits = static_cast<unsigned>((flags * 0x0102040810204080ull) >> 56);
      const std::uint8_t *off = set_bit_offsets[bits].data();
      for (int k = 0; k < 8; ++k)
        active[m + k] = static_cast<std::uint32_t>((b + off[k]) * std::ptrdiff_t(lanes));
      m += static_cast<std::uint32_t>(std::popcount(bits));
    }
    return m;
  }

  /// Fills the pack from the rows with their particles that lie within `support2` of the box
  /// [lo, hi] (with kind != nullptr: only the fluid-like ones); returns the padded size.
  template <unsigned Fields>
  std::ptrdiff_t fill(const Sources<D> &src, const IndexRange *rows, int nr, const Real *lo,
                      const Real *hi, Real support2, const std::uint8_t *kind = nullptr) {
    n = 0;
    // Near a symmetry plane, a second sweep packs the mirror images: y -> 2 y0 - y, and the y
    // components of velocity and density gradient change sign.
    const bool near_plane = src.mirror && lo[1] - src.mirror_y < std::sqrt(support2);
    for (int sweep = 0; sweep < (near_plane ? 2 : 1); ++sweep)
      for (int r = 0; r < nr; ++r) {
        reserve_for(n + (rows[r].end - rows[r].begin) + lanes);
        const Real sign = sweep == 0 ? Real(1) : Real(-1);
        const Real shift = sweep == 0 ? Real(0) : Real(2) * src.mirror_y;
#if defined(__AVX512F__)
        if constexpr (lanes == 16) {
          fill_row_avx512<Fields>(src, rows[r], lo, hi, support2, kind, sign, shift);
          continue;
        }
#endif
        for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
          Real dist2 = 0;
          for (int d = 0; d < D; ++d) {
            const Real xj = d == 1 ? shift + sign * src.X[d][j] : src.X[d][j];
            const Real e = std::max({lo[d] - xj, xj - hi[d], Real(0)});
            dist2 += e * e;
          }
          if (!(dist2 < support2) || (kind != nullptr && !is_fluid_like(kind[j])))
            continue;
          put<Fields>(n++, src, j, sign, shift);
        }
      }
    const std::size_t m = (n + lanes - 1) / lanes * lanes;
    reserve_for(m);
    for (; n < m; ++n)
      put_dummy(n);
    return static_cast<std::ptrdiff_t>(n);
  }

#if defined(__AVX512F__)
  /// fill()'s loop over one row, 16 candidates at a time: the same test (but for the rounding of
  /// the box distance, which the scalar loop may fuse) and the same values in the same order, the
  /// kept lanes compressed into the pack (a register compress, then one store: Zen 4's compress
  /// to memory is slow). Needs room for n + row length + 16.
  template <unsigned Fields>
  void fill_row_avx512(const Sources<D> &src, IndexRange row, const Real *lo, const Real *hi,
                       Real support2, const std::uint8_t *kind, Real sign, Real shift) {
    const __m512 zero = _mm512_setzero_ps(), vsign = _mm512_set1_ps(sign),
                 vshift = _mm512_set1_ps(shift), vs2 = _mm512_set1_ps(support2);
    for (std::uint32_t j = row.begin; j < row.end; j += 16) {
      const std::uint32_t left = row.end - j;
      const __mmask16 valid = left >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << left) - 1);
      __m512 xs[D], dist2 = zero;
      for (int d = 0; d < D; ++d) {
        xs[d] = _mm512_maskz_loadu_ps(valid, src.X[d] + j);
        if (d == 1)
          xs[d] = _mm512_add_ps(vshift, _mm512_mul_ps(vsign, xs[d]));
        const __m512 e = _mm512_max_ps(_mm512_max_ps(_mm512_sub_ps(_mm512_set1_ps(lo[d]), xs[d]),
                                                     _mm512_sub_ps(xs[d], _mm512_set1_ps(hi[d]))),
                                       zero);
        dist2 = _mm512_add_ps(dist2, _mm512_mul_ps(e, e));
      }
      __mmask16 keep = _mm512_mask_cmp_ps_mask(valid, dist2, vs2, _CMP_LT_OQ);
      if (kind != nullptr && keep != 0) {
        alignas(16) std::uint8_t kb[16] = {};
        std::memcpy(kb, kind + j, std::min<std::uint32_t>(left, 16));
        const __m512i k32 = _mm512_cvtepu8_epi32(_mm_load_si128(reinterpret_cast<__m128i *>(kb)));
        keep &= _mm512_cmpneq_epi32_mask(k32, _mm512_set1_epi32(int(Kind::ghost)));
      }
      if (keep == 0)
        continue;
      auto put16 = [&](std::vector<Real> &dst, __m512 v) {
        _mm512_storeu_ps(dst.data() + n, _mm512_maskz_compress_ps(keep, v));
      };
      // The fields of the kept lanes only: a ghost's p, rho and velocity may be written by
      // another thread meanwhile (ghost_pressure), and its lanes are dropped anyway.
      auto load = [&](const Real *a) { return _mm512_maskz_loadu_ps(keep, a + j); };
      for (int d = 0; d < D; ++d) {
        put16(x[d], xs[d]);
        const __m512 sd = d == 1 ? vsign : _mm512_set1_ps(1);
        if constexpr ((Fields & pk_vel) != 0)
          put16(u[d], _mm512_mul_ps(sd, load(src.U[d])));
        if constexpr ((Fields & pk_grad) != 0)
          put16(g[d], _mm512_mul_ps(sd, load(src.G[d])));
      }
      const __m512 rj = _mm512_mask_loadu_ps(_mm512_set1_ps(1), keep, src.rho + j);
      put16(rho, rj);
      put16(vol, _mm512_div_ps(load(src.mass), rj));
      if constexpr ((Fields & pk_p) != 0)
        put16(p, load(src.p));
      if constexpr ((Fields & pk_weights) != 0) {
        put16(wf, load(src.wf));
        put16(wv, load(src.wv));
      }
      n += static_cast<std::size_t>(std::popcount(static_cast<unsigned>(keep)));
    }
  }
#endif

  bool cull = false; // from the grid (CellGrid::block_culling), at each prepare()

  /// Fills the pack for the cell (cull: fill_blocks(), else fill() with every candidate kept).
  template <unsigned Fields>
  void prepare(const Sources<D> &src, const CellGrid<D> &grid, std::size_t cell,
               const IndexRange *rows, int nr, const Real *lo, const Real *hi, Real support2) {
    cull = grid.block_culling();
    if (cull) {
      IndexRange cells[CellGrid<D>::neighbour_count];
      const int nc = grid.neighbour_cells(cell, cells);
      fill_blocks<Fields>(src, cells, nc, lo, hi, support2);
    } else {
      fill<Fields>(src, rows, nr, lo, hi, support2);
      all_blocks = static_cast<std::uint32_t>(n / lanes);
      for (std::uint32_t b = 0; b < all_blocks; ++b)
        active[b] = b * static_cast<std::uint32_t>(lanes);
    }
  }

  /// The blocks a particle at xi runs over, as first indices in `active`; returns their count.
  std::uint32_t blocks_for(const Real *xi, Real support2) {
    return cull ? reach(xi, support2) : all_blocks;
  }

  /// Candidate k := particle j, or its mirror image (sign -1: y -> shift - y, and the y
  /// components of velocity and density gradient flip).
  template <unsigned Fields>
  void put(std::size_t k, const Sources<D> &src, std::uint32_t j, Real sign, Real shift) {
    for (int d = 0; d < D; ++d) {
      const Real sd = d == 1 ? sign : Real(1);
      x[d][k] = d == 1 ? shift + sign * src.X[d][j] : src.X[d][j];
      if constexpr ((Fields & pk_vel) != 0)
        u[d][k] = sd * src.U[d][j];
      if constexpr ((Fields & pk_grad) != 0)
        g[d][k] = sd * src.G[d][j];
    }
    rho[k] = src.rho[j];
    vol[k] = src.mass[j] / src.rho[j];
    if constexpr ((Fields & pk_p) != 0)
      p[k] = src.p[j];
    if constexpr ((Fields & pk_weights) != 0) {
      wf[k] = src.wf[j];
      wv[k] = src.wv[j];
    }
  }

  /// A far-away candidate with zero volume and weights: it adds exact zeros.
  void put_dummy(std::size_t k) {
    for (int d = 0; d < D; ++d) {
      x[d][k] = Real(1e18); // r^2 ~ 1e36 stays finite and outside the support
      u[d][k] = g[d][k] = 0;
    }
    rho[k] = 1;
    p[k] = vol[k] = wf[k] = wv[k] = 0;
  }

  /// Fills the pack block by block: the particles of each neighbour cell in groups of `lanes`
  /// consecutive ones (Z-order within the cell, so a group is compact in space), a group kept
  /// whole when its box lies within `support2` of the box [lo, hi], a cell's last group padded
  /// with dummies. Each block's box is kept for reach(). Returns the padded size.
  template <unsigned Fields>
  std::ptrdiff_t fill_blocks(const Sources<D> &src, const IndexRange *cells, int nc, const Real *lo,
                             const Real *hi, Real support2) {
    n = 0;
    const bool near_plane = src.mirror && lo[1] - src.mirror_y < std::sqrt(support2);
    for (int sweep = 0; sweep < (near_plane ? 2 : 1); ++sweep) {
      // The mirror images: y -> 2 y0 - y, and the y components of velocity and gradient flip.
      const Real sign = sweep == 0 ? Real(1) : Real(-1);
      const Real shift = sweep == 0 ? Real(0) : Real(2) * src.mirror_y;
      auto coord = [&](int d, std::uint32_t j) {
        return d == 1 ? shift + sign * src.X[d][j] : src.X[d][j];
      };
      for (int c = 0; c < nc; ++c)
        for (std::uint32_t g0 = cells[c].begin; g0 < cells[c].end; g0 += lanes) {
          const std::uint32_t g1 = std::min<std::uint32_t>(g0 + lanes, cells[c].end);
          Real gl[D], gh[D], dist2 = 0;
          for (int d = 0; d < D; ++d) {
            gl[d] = gh[d] = coord(d, g0);
            for (std::uint32_t j = g0 + 1; j < g1; ++j) {
              gl[d] = std::min(gl[d], coord(d, j));
              gh[d] = std::max(gh[d], coord(d, j));
            }
            const Real e = std::max({gl[d] - hi[d], lo[d] - gh[d], Real(0)});
            dist2 += e * e;
          }
          if (!(dist2 < support2))
            continue;
          reserve_for(n + 2 * lanes);
          const std::size_t b = n / lanes;
          if (sweep == 0 && g0 + lanes <= src.n) {
            // A whole SIMD block at once (the lanes past the cell's end are overwritten next).
            for (int d = 0; d < D; ++d) {
              bmin[d][b] = gl[d];
              bmax[d][b] = gh[d];
              load_block(src.X[d], g0).copy_to(&x[d][n], stdx::element_aligned);
              if constexpr ((Fields & pk_vel) != 0)
                load_block(src.U[d], g0).copy_to(&u[d][n], stdx::element_aligned);
              if constexpr ((Fields & pk_grad) != 0)
                load_block(src.G[d], g0).copy_to(&g[d][n], stdx::element_aligned);
            }
            const SimdReal rj = load_block(src.rho, g0);
            rj.copy_to(&rho[n], stdx::element_aligned);
            (load_block(src.mass, g0) / rj).copy_to(&vol[n], stdx::element_aligned);
            if constexpr ((Fields & pk_p) != 0)
              load_block(src.p, g0).copy_to(&p[n], stdx::element_aligned);
            if constexpr ((Fields & pk_weights) != 0) {
              load_block(src.wf, g0).copy_to(&wf[n], stdx::element_aligned);
              load_block(src.wv, g0).copy_to(&wv[n], stdx::element_aligned);
            }
            for (std::size_t k = n + (g1 - g0); k < n + lanes; ++k)
              put_dummy(k);
            n += lanes;
            continue;
          }
          for (int d = 0; d < D; ++d) {
            bmin[d][b] = gl[d];
            bmax[d][b] = gh[d];
          }
          for (std::uint32_t j = g0; j < g1; ++j)
            put<Fields>(n++, src, j, sign, shift);
          for (; n % lanes != 0; ++n)
            put_dummy(n);
        }
    }
    reserve_for(n + lanes);
    return static_cast<std::ptrdiff_t>(n);
  }
};

/// Box around the particles of a cell range for which sel(i) holds; false if there is none.
template <int D, class Sel>
bool particle_box(const ParticleStore<D> &ps, IndexRange cr, Sel &&sel, Real *lo, Real *hi) {
  bool any = false;
  for (int d = 0; d < D; ++d) {
    lo[d] = std::numeric_limits<Real>::max();
    hi[d] = std::numeric_limits<Real>::lowest();
  }
  for (std::uint32_t i = cr.begin; i < cr.end; ++i)
    if (sel(i)) {
      any = true;
      for (int d = 0; d < D; ++d) {
        lo[d] = std::min(lo[d], ps.pos[d][i]);
        hi[d] = std::max(hi[d], ps.pos[d][i]);
      }
    }
  return any;
}

} // namespace

double smallest_eigenvalue_sym2(double a, double b, double c) {
  const double m = 0.5 * (a + c), d = std::sqrt(0.25 * (a - c) * (a - c) + b * b);
  return m - d;
}

double smallest_eigenvalue_sym3(const std::array<double, 6> &m) {
  // Closed form for symmetric 3x3 (trigonometric method). m = xx, xy, xz, yy, yz, zz.
  const double a = m[0], b = m[3], c = m[5], d = m[1], e = m[4], f = m[2];
  const double p1 = d * d + e * e + f * f;
  if (p1 < 1e-30 * (a * a + b * b + c * c + 1e-300))
    return std::min({a, b, c});
  const double q = (a + b + c) / 3.0;
  const double p2 = (a - q) * (a - q) + (b - q) * (b - q) + (c - q) * (c - q) + 2.0 * p1;
  const double p = std::sqrt(p2 / 6.0);
  const double ba = (a - q) / p, bb = (b - q) / p, bc = (c - q) / p, bd = d / p, be = e / p,
               bf = f / p;
  const double detb =
      ba * (bb * bc - be * be) - bd * (bd * bc - be * bf) + bf * (bd * be - bb * bf);
  const double r = std::clamp(0.5 * detb, -1.0, 1.0);
  const double phi = std::acos(r) / 3.0;
  return q + 2.0 * p * std::cos(phi + 2.0 * std::numbers::pi / 3.0);
}

namespace {

/// g(t) = cos(2 asin(t)/3 + 2 pi/3) on t in [0, 1]: the closed form's cos(acos(r)/3 + 2 pi/3)
/// with r = 1 - 2 t^2. g is analytic in t (the square-root branch of acos at r = 1 is t itself),
/// so its Chebyshev interpolant at 16 nodes is within 1e-14 of it. Built once, at load time.
struct EigenCosFit {
  static constexpr int n = 16;
  std::array<double, n> c{};
  EigenCosFit() {
    const double pi = std::numbers::pi;
    std::array<double, n> f{};
    for (int k = 0; k < n; ++k) {
      const double s = std::cos(pi * (k + 0.5) / n); // node in [-1, 1]; t = (s + 1)/2
      f[k] = std::cos(2.0 * std::asin(0.5 * (s + 1.0)) / 3.0 + 2.0 * pi / 3.0);
    }
    for (int j = 0; j < n; ++j) {
      double sum = 0;
      for (int k = 0; k < n; ++k)
        sum += f[k] * std::cos(pi * j * (k + 0.5) / n);
      c[j] = (j == 0 ? 1.0 : 2.0) * sum / n;
    }
  }
  /// Clenshaw's sum of the series at t.
  double operator()(double t) const {
    const double s = 2.0 * t - 1.0, s2 = 2.0 * s;
    double b1 = 0, b2 = 0;
    for (int j = n - 1; j >= 1; --j) {
      const double b0 = c[j] + s2 * b1 - b2;
      b2 = b1;
      b1 = b0;
    }
    return c[0] + s * b1 - b2;
  }
};
const EigenCosFit eigen_cos_fit;

/// The smallest eigenvalue of [[a, d, f], [d, b, e], [f, e, c]] by the closed form of
/// smallest_eigenvalue_sym3 with the series for its cosine: branch-free, so that a loop over
/// particles vectorises.
[[gnu::always_inline]] inline double eigen3_fast(double a, double b, double c, double d, double e,
                                                 double f) {
  const double p1 = d * d + e * e + f * f;
  const double q = (a + b + c) / 3.0;
  const double aq = a - q, bq = b - q, cq = c - q;
  const double p2 = aq * aq + bq * bq + cq * cq + 2.0 * p1;
  const double p = std::sqrt(p2 / 6.0), inv_p = 1.0 / p;
  // det((B - q I)/p), the closed form's detb.
  const double detb = (aq * (bq * cq - e * e) - d * (d * cq - e * f) + f * (d * e - bq * f)) *
                      (inv_p * inv_p * inv_p);
  const double r = std::min(std::max(0.5 * detb, -1.0), 1.0);
  const double lam = q + 2.0 * p * eigen_cos_fit(std::sqrt(0.5 * (1.0 - r)));
  // Diagonal: the closed form's shortcut.
  const bool diagonal = p1 < 1e-30 * (a * a + b * b + c * c + 1e-300);
  return diagonal ? std::min(std::min(a, b), c) : lam;
}

/// Within 1e-6 of a threshold lambda is compared with: there the closed form decides.
inline bool near_lambda_threshold(double lam) {
  return std::abs(lam - lambda_renormalise) < 1e-6 ||
         std::abs(lam - double(lambda_surface)) < 1e-6 ||
         std::abs(lam - double(lambda_interior)) < 1e-6;
}

} // namespace

double smallest_eigenvalue_sym3_fast(const std::array<double, 6> &m) {
  const double lam = eigen3_fast(m[0], m[3], m[5], m[1], m[4], m[2]);
  return near_lambda_threshold(lam) ? smallest_eigenvalue_sym3(m) : lam;
}

template <int D> void equation_of_state(ParticleStore<D> &ps, const Physics &phy) {
  const Real c2 = Real(phy.c0 * phy.c0), rho0 = Real(phy.rho0), pb = Real(phy.p_background);
  const std::size_t n = ps.size();
  const std::uint8_t *kind = ps.kind.data();
  const Real *rho = ps.rho.data();
  Real *p = ps.p.data();
#pragma omp parallel for simd schedule(static)
  for (std::size_t i = 0; i < n; ++i)
    p[i] = kind[i] != static_cast<std::uint8_t>(Kind::ghost) ? c2 * (rho[i] - rho0) + pb : p[i];
}

template <int D> void pair_weights(ParticleStore<D> &ps, const std::vector<bool> &body_no_slip) {
  const std::size_t n = ps.size();
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    const bool fluid = is_fluid_like(ps.kind[i]);
    ps.fluid_weight[i] = fluid ? Real(1) : Real(0);
    const bool viscous = fluid || (ps.body[i] < body_no_slip.size() && body_no_slip[ps.body[i]]);
    ps.visc_weight[i] = viscous ? Real(1) : Real(0);
  }
}

// Adami et al. (2012): p_g = (sum_f p_f W_gf + g . sum_f rho_f (r_g - r_f) W_gf) / sum_f W_gf,
// rho_g from the EOS, and for no-slip solids the velocity 2 u_w - u~_g (u_w = 0, fixed ghosts).
namespace {
/// ghost_pressure for free-slip solids only (NoSlip false: no velocity packed or summed) or with
/// some no-slip solid.
template <int D, bool NoSlip>
void ghost_pressure_pass(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel,
                         const Physics &phy) {
  const Sources<D> src(ps, grid);
  Real *p = ps.p.data();
  const Real gx = Real(phy.g[0]), gy = Real(phy.g[1]), gz = Real(D == 3 ? phy.g[2] : 0.0);
  const Real rho0 = Real(phy.rho0), inv_c2 = Real(1.0 / (phy.c0 * phy.c0));
  const Real pb = Real(phy.p_background);
  const Real s2 = kernel.support2, a = kernel.a;
  const Real *vw = ps.visc_weight.data();

  for_each_cell(grid, [&](IndexRange cr, const IndexRange *rows, int nr, std::size_t cell) {
    auto is_ghost = [&](std::uint32_t i) {
      return ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost);
    };
    auto set_ghost = [&](std::uint32_t i, Real pg, Real ux, Real uy, Real uz) {
      p[i] = pg;
      ps.rho[i] = rho0 + (pg - pb) * inv_c2;
      if (NoSlip && vw[i] > Real(0)) {
        ps.vel[0][i] = ux;
        ps.vel[1][i] = uy;
        if constexpr (D == 3)
          ps.vel[2][i] = uz;
      }
    };
    Real lo[D], hi[D];
    if (!particle_box(ps, cr, is_ghost, lo, hi))
      return;
    // Ghosts deep inside a solid have no fluid in reach (the grid counts fluid per cell).
    if (!grid.fluid_in_reach(cell)) {
      for (std::uint32_t i = cr.begin; i < cr.end; ++i)
        if (is_ghost(i))
          set_ghost(i, pb, 0, 0, 0);
      return;
    }
    // Only fluid-like particles enter the Shepard sums: the pack holds only them.
    thread_local CandidatePack<D> pack;
    constexpr unsigned fields = NoSlip ? pk_vel | pk_p : pk_p;
    const std::ptrdiff_t np = pack.template fill<fields>(src, rows, nr, lo, hi, s2, ps.kind.data());
    // The kernel and loop constants as locals, so that the vectoriser sees them as invariant.
    const WendlandC2<D> k = kernel;
    const Real *__restrict pj = pack.p.data(), *__restrict rhoj = pack.rho.data();
    const Real *__restrict x0 = pack.x[0].data(), *__restrict x1 = pack.x[1].data(),
                           *__restrict x2 = pack.x[D - 1].data();
    const Real *__restrict u0 = pack.u[0].data(), *__restrict u1 = pack.u[1].data(),
                           *__restrict u2 = pack.u[D - 1].data();
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (!is_ghost(i))
        continue;
      const Real xi = src.X[0][i], yi = src.X[1][i], zi = D == 3 ? src.X[D - 1][i] : Real(0);
      Real sw = 0, sp = 0, srx = 0, sry = 0, srz = 0, sux = 0, suy = 0, suz = 0;
#pragma omp simd reduction(+ : sw, sp, srx, sry, srz, sux, suy, suz)
      for (std::ptrdiff_t j = 0; j < np; ++j) {
        const Real rx = xi - x0[j], ry = yi - x1[j];
        Real r2 = rx * rx + ry * ry, rz = 0;
        if constexpr (D == 3) {
          rz = zi - x2[j];
          r2 += rz * rz;
        }
        const Real w = k.W(r2);
        sw += w;
        sp += pj[j] * w;
        const Real rw = rhoj[j] * w;
        srx += rw * rx;
        sry += rw * ry;
        if constexpr (D == 3)
          srz += rw * rz;
        if constexpr (NoSlip) {
          sux += u0[j] * w;
          suy += u1[j] * w;
          if constexpr (D == 3)
            suz += u2[j] * w;
        }
      }
      if (sw > Real(1e-6) * a) {
        const Real inv = Real(1) / sw;
        set_ghost(i, (sp + gx * srx + gy * sry + gz * srz) * inv, -sux * inv, -suy * inv,
                  -suz * inv);
      } else {
        set_ghost(i, pb, 0, 0, 0);
      }
    }
  });
}
} // namespace

template <int D>
void ghost_pressure(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel,
                    const Physics &phy) {
  if (phy.no_slip)
    ghost_pressure_pass<D, true>(ps, grid, kernel, phy);
  else
    ghost_pressure_pass<D, false>(ps, grid, kernel, phy);
}

namespace {

/// Per-thread sums of one cell's particles for the density-gradient pass (B's six entries and
/// G's three), solved together after the cell's pair loops. The vectors only grow.
struct RenormalisationSums {
  std::array<std::vector<Real>, 9> s;
  Real *v[9] = {};
  std::vector<double> lam;
  std::vector<std::uint32_t> idx;
  std::size_t n = 0;
  void start(std::size_t cap) {
    if (idx.size() < cap) {
      for (auto &x : s)
        x.resize(cap);
      lam.resize(cap);
      idx.resize(cap);
    }
    for (int c = 0; c < 9; ++c)
      v[c] = s[c].data();
    n = 0;
  }
  void put(std::uint32_t i, const std::array<Real, 9> &x) {
    for (int c = 0; c < 9; ++c)
      v[c][n] = x[c];
    idx[n++] = i;
  }
};

} // namespace

// Renormalisation matrix B_i = sum_j (r_j - r_i) (x) grad_i W_ij V_j (symmetric for a radial
// kernel), raw gradient G_i = sum_j (rho_j - rho_i) grad_i W_ij V_j, and <grad rho>^L = B^-1 G.
// lambda_i is B's smallest eigenvalue (Marrone et al. 2010), the normal -sum grad_i W_ij V_j.
template <int D>
void density_gradient(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel) {
  const Sources<D> src(ps, grid);
  const Real *rho = ps.rho.data();
  const Real s2 = kernel.support2;

  for_each_cell(grid, [&](IndexRange cr, const IndexRange *rows, int nr, std::size_t cell) {
    auto fluid_like = [&](std::uint32_t i) { return is_fluid_like(ps.kind[i]); };
    for (std::uint32_t i = cr.begin; i < cr.end; ++i)
      if (!fluid_like(i)) {
        for (int d = 0; d < D; ++d)
          ps.grad_rho[d][i] = 0;
        ps.lambda[i] = 1;
      }
    Real lo[D], hi[D];
    if (!particle_box(ps, cr, fluid_like, lo, hi))
      return;
    thread_local CandidatePack<D> pack;
    pack.template prepare<0>(src, grid, cell, rows, nr, lo, hi, s2);
    thread_local RenormalisationSums fin;
    fin.start(cr.end - cr.begin);
    // The kernel and loop constants as locals, so that the vectoriser sees them as invariant.
    const WendlandC2<D> k = kernel;
    const Real *__restrict rhoj = pack.rho.data(), *__restrict volj = pack.vol.data();
    const Real *__restrict x0 = pack.x[0].data(), *__restrict x1 = pack.x[1].data(),
                           *__restrict x2 = pack.x[D - 1].data();
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (!fluid_like(i))
        continue;
      const Real xi = src.X[0][i], yi = src.X[1][i], zi = D == 3 ? src.X[D - 1][i] : Real(0);
      const Real ri = rho[i];
      const Real xa[3] = {xi, yi, zi};
      const std::uint32_t na = pack.blocks_for(xa, s2);
      const std::uint32_t *__restrict act = pack.active.data();
      using V = SimdReal;
      V vxx = 0, vxy = 0, vxz = 0, vyy = 0, vyz = 0, vzz = 0, vgx = 0, vgy = 0, vgz = 0;
      for (std::uint32_t b = 0; b < na; ++b) {
        const std::ptrdiff_t j = act[b];
        const V rx = load_block(x0, j) - xi, ry = load_block(x1, j) - yi; // r_ji = r_j - r_i
        V r2 = rx * rx + ry * ry, rz = 0;
        if constexpr (D == 3) {
          rz = load_block(x2, j) - zi;
          r2 += rz * rz;
        }
        // grad_i W_ij V_j = -r_ji F V_j: the sums below carry the sign at the end.
        const V fv = k.F(r2) * load_block(volj, j); // F V_j
        const V frx = fv * rx, fry = fv * ry;
        vxx += frx * rx;
        vxy += frx * ry;
        vyy += fry * ry;
        const V dr = load_block(rhoj, j) - ri;
        vgx += dr * frx;
        vgy += dr * fry;
        if constexpr (D == 3) {
          const V frz = fv * rz;
          vxz += frx * rz;
          vyz += fry * rz;
          vzz += frz * rz;
          vgz += dr * frz;
        }
      }
      const Real bxx = -stdx::reduce(vxx), bxy = -stdx::reduce(vxy), byy = -stdx::reduce(vyy);
      const Real gx = -stdx::reduce(vgx), gy = -stdx::reduce(vgy);
      Real bxz = 0, byz = 0, bzz = 0, gz = 0;
      if constexpr (D == 3) {
        bxz = -stdx::reduce(vxz);
        byz = -stdx::reduce(vyz);
        bzz = -stdx::reduce(vzz);
        gz = -stdx::reduce(vgz);
      }
      if constexpr (D == 2) {
        const double lam = smallest_eigenvalue_sym2(bxx, bxy, byy);
        const double det = double(bxx) * byy - double(bxy) * bxy;
        if (lam > lambda_renormalise && std::abs(det) > 1e-12) {
          ps.grad_rho[0][i] = Real((byy * gx - bxy * gy) / det);
          ps.grad_rho[1][i] = Real((-bxy * gx + bxx * gy) / det);
        } else {
          ps.grad_rho[0][i] = gx;
          ps.grad_rho[1][i] = gy;
        }
        ps.lambda[i] = Real(lam);
      } else {
        // The 3D matrices are solved after the cell's pair loops, lambda in one vector loop.
        fin.put(i, {bxx, bxy, bxz, byy, byz, bzz, gx, gy, gz});
      }
    }
    if constexpr (D == 3) {
      const std::size_t m = fin.n;
      Real *const *v = fin.v;
      double *__restrict lam = fin.lam.data();
#pragma omp simd
      for (std::size_t k = 0; k < m; ++k)
        lam[k] = eigen3_fast(v[0][k], v[3][k], v[5][k], v[1][k], v[4][k], v[2][k]);
      for (std::size_t k = 0; k < m; ++k) {
        const std::uint32_t i = fin.idx[k];
        const Real bxx = v[0][k], bxy = v[1][k], bxz = v[2][k], byy = v[3][k], byz = v[4][k],
                   bzz = v[5][k], gx = v[6][k], gy = v[7][k], gz = v[8][k];
        if (near_lambda_threshold(lam[k]))
          lam[k] = smallest_eigenvalue_sym3({bxx, bxy, bxz, byy, byz, bzz});
        // Inverse through the adjugate.
        const double c00 = double(byy) * bzz - double(byz) * byz;
        const double c01 = double(bxz) * byz - double(bxy) * bzz;
        const double c02 = double(bxy) * byz - double(bxz) * byy;
        const double det = bxx * c00 + bxy * c01 + bxz * c02;
        if (lam[k] > lambda_renormalise && std::abs(det) > 1e-12) {
          const double c11 = double(bxx) * bzz - double(bxz) * bxz;
          const double c12 = double(bxz) * bxy - double(bxx) * byz;
          const double c22 = double(bxx) * byy - double(bxy) * bxy;
          const double inv = 1.0 / det;
          ps.grad_rho[0][i] = Real((c00 * gx + c01 * gy + c02 * gz) * inv);
          ps.grad_rho[1][i] = Real((c01 * gx + c11 * gy + c12 * gz) * inv);
          ps.grad_rho[2][i] = Real((c02 * gx + c12 * gy + c22 * gz) * inv);
        } else {
          ps.grad_rho[0][i] = gx;
          ps.grad_rho[1][i] = gy;
          ps.grad_rho[2][i] = gz;
        }
        ps.lambda[i] = Real(lam[k]);
      }
    }
  });
}

// The normal -sum_j grad_i W_ij V_j over all neighbours (fluid and ghost); it points out of the
// fluid. Computed on demand for the few candidates of the scan-region test, not stored.
template <int D>
std::array<Real, D> surface_normal(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                                   const WendlandC2<D> &kernel, std::size_t i) {
  IndexRange rows[CellGrid<D>::rows];
  std::array<Real, D> xi;
  for (int d = 0; d < D; ++d)
    xi[d] = ps.pos[d][i];
  const int nr = grid.neighbour_rows_of_point(xi, rows);
  const Real *__restrict x0 = ps.pos[0].data(), *__restrict x1 = ps.pos[1].data(),
                         *__restrict x2 = ps.pos[D - 1].data();
  const Real *__restrict mass = ps.mass.data(), *__restrict rho = ps.rho.data();
  const Real xa = xi[0], ya = xi[1], za = xi[D - 1];
  Real nx = 0, ny = 0, nz = 0;
  for (int r = 0; r < nr; ++r) {
    const std::ptrdiff_t b = rows[r].begin, e = rows[r].end;
#pragma omp simd reduction(+ : nx, ny, nz)
    for (std::ptrdiff_t j = b; j < e; ++j) {
      const Real rx = x0[j] - xa, ry = x1[j] - ya;
      Real r2 = rx * rx + ry * ry, rz = 0;
      if constexpr (D == 3) {
        rz = x2[j] - za;
        r2 += rz * rz;
      }
      const Real fv = kernel.F(r2) * mass[j] / rho[j];
      nx += fv * rx;
      ny += fv * ry;
      if constexpr (D == 3)
        nz += fv * rz;
    }
  }
  if (D == 3 && grid.has_symmetry_plane() && ya - grid.symmetry_plane() < kernel.support) {
    const Real y2 = Real(2) * grid.symmetry_plane();
    for (int r = 0; r < nr; ++r)
      for (std::uint32_t j = rows[r].begin; j < rows[r].end; ++j) {
        const Real rx = x0[j] - xa, ry = (y2 - x1[j]) - ya, rz = x2[j] - za;
        const Real fv = kernel.F(rx * rx + ry * ry + rz * rz) * mass[j] / rho[j];
        nx += fv * rx;
        ny += fv * ry;
        nz += fv * rz;
      }
  }
  std::array<Real, D> n;
  n[0] = nx;
  n[1] = ny;
  if constexpr (D == 3)
    n[2] = nz;
  return n;
}

// Marrone et al. (2010): lambda < 0.2 is free surface, lambda > 0.75 interior; in between the
// particle is on the surface when its scan region is empty: the cone of half-angle 45 degrees
// about the normal within sqrt(2) h, and the ball of radius h centred at r_i + h n beyond it.
// Ghost particles count in lambda and the normal but do not occupy the scan region.
template <int D>
void free_surface(ParticleStore<D> &ps, const CellGrid<D> &grid, const WendlandC2<D> &kernel) {
  if (ps.surface.size() != ps.size())
    throw std::logic_error("free_surface: the particle store has no surface field (its layout "
                           "leaves it out where Eq. 6 reads no flag)");
  const Real h = kernel.h, h2 = h * h, near2 = Real(2) * h2, s2 = kernel.support2;
  const Real cos45 = Real(std::numbers::sqrt2 / 2);
  for_each_cell(grid, [&](IndexRange cr, const IndexRange *rows, int nr) {
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid)) {
        ps.surface[i] = 0;
        continue;
      }
      const Real lam = ps.lambda[i];
      if (lam < lambda_surface || lam > lambda_interior) {
        ps.surface[i] = lam < lambda_surface;
        continue;
      }
      const std::array<Real, D> nrm = surface_normal(ps, grid, kernel, i);
      Real n[D], xi[D], nn = 0;
      for (int d = 0; d < D; ++d) {
        n[d] = nrm[d];
        xi[d] = ps.pos[d][i];
        nn += n[d] * n[d];
      }
      if (!(nn > Real(0))) {
        ps.surface[i] = 0;
        continue;
      }
      const Real inv = Real(1) / std::sqrt(nn);
      Real t[D];
      for (int d = 0; d < D; ++d) {
        n[d] *= inv;
        t[d] = xi[d] + h * n[d];
      }
      bool occupied = false;
      const bool mirrored =
          D == 3 && grid.has_symmetry_plane() && xi[1] - grid.symmetry_plane() < kernel.support;
      for (int sweep = 0; sweep < (mirrored ? 2 : 1) && !occupied; ++sweep)
        for (int r = 0; r < nr && !occupied; ++r)
          for (std::uint32_t j = rows[r].begin; j < rows[r].end && !occupied; ++j) {
            // Only fluid occupies the scan region: a solid above the waterline is not water.
            if ((j == i && sweep == 0) || !is_fluid_like(ps.kind[j]))
              continue;
            Real rji[D], r2 = 0, dn = 0, dt2 = 0;
            for (int d = 0; d < D; ++d) {
              const Real xj = d == 1 && sweep == 1 ? Real(2) * grid.symmetry_plane() - ps.pos[d][j]
                                                   : ps.pos[d][j];
              rji[d] = xj - xi[d];
              r2 += rji[d] * rji[d];
              dn += rji[d] * n[d];
              const Real e = xj - t[d];
              dt2 += e * e;
            }
            if (r2 >= s2)
              continue;
            if (r2 < near2)
              occupied = dn > cos45 * std::sqrt(r2);
            else
              occupied = dt2 < h2;
          }
      ps.surface[i] = !occupied;
    }
  });
}

// Laminar: with the viscous term of Morris et al. (1997),
//   a_i += sum_j m_j (mu_i + mu_j) / (rho_i rho_j) (r_ij . grad_i W_ij) / (r_ij^2 + eta^2) u_ij,
// mu = rho nu, between fluid particles and with no-slip ghosts (their velocity 2 u_w - u~).
// A template argument, so that inviscid scenes run the loop without it.
template <int D, bool Laminar>
RateBounds continuity_momentum_pass(ParticleStore<D> &ps, const CellGrid<D> &grid,
                                    const WendlandC2<D> &kernel, const Physics &phy) {
  const Sources<D> src(ps, grid);
  const Real *const *X = src.X, *const *U = src.U, *const *G = src.G;
  const Real *rho = src.rho, *p = src.p;
  const Real s2 = kernel.support2, h = kernel.h;
  const Real diff_coef = Real(phy.delta * phy.c0 * phy.h);            // delta c0 h, Eq. 4
  const Real visc_coef = Real(phy.alpha * phy.c0 * phy.h * phy.rho0); // alpha c0 h rho0, Eq. 5
  const Real eta2 = Real(0.01) * h * h;
  const Real nu = Real(phy.nu);
  const Real gx = Real(phy.g[0]), gy = Real(phy.g[1]), gz = Real(D == 3 ? phy.g[2] : 0.0);
  const Eq6Rule eq6(phy, ps);

  for_each_cell(grid, [&](IndexRange cr, const IndexRange *rows, int nr, std::size_t cell) {
    for (std::uint32_t i = cr.begin; i < cr.end; ++i)
      if (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid)) {
        // Ghosts are fixed; buffer particles have frozen rates (Section 2.3).
        ps.drho[i] = 0;
        for (int d = 0; d < D; ++d)
          ps.acc[d][i] = 0;
      }
    auto is_fluid = [&](std::uint32_t i) {
      return ps.kind[i] == static_cast<std::uint8_t>(Kind::fluid);
    };
    Real lo[D], hi[D];
    if (!particle_box(ps, cr, is_fluid, lo, hi))
      return;
    thread_local CandidatePack<D> pack;
    pack.template prepare<pk_vel | pk_grad | pk_p | pk_weights>(src, grid, cell, rows, nr, lo, hi,
                                                                s2);

    // The kernel and loop constants as locals, so that the vectoriser sees them as invariant.
    const WendlandC2<D> k = kernel;
    const Real eta2_l = eta2;
    const Real *__restrict rhoj = pack.rho.data(), *__restrict pj = pack.p.data();
    const Real *__restrict volj = pack.vol.data();
    const Real *__restrict wfj_ = pack.wf.data(), *__restrict wvj = pack.wv.data();
    const Real *__restrict x0 = pack.x[0].data(), *__restrict x1 = pack.x[1].data(),
                           *__restrict x2 = pack.x[D - 1].data();
    const Real *__restrict u0 = pack.u[0].data(), *__restrict u1 = pack.u[1].data(),
                           *__restrict u2 = pack.u[D - 1].data();
    const Real *__restrict g0 = pack.g[0].data(), *__restrict g1 = pack.g[1].data(),
                           *__restrict g2 = pack.g[D - 1].data();
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (ps.kind[i] != static_cast<std::uint8_t>(Kind::fluid))
        continue;
      const Real xi = X[0][i], yi = X[1][i], zi = D == 3 ? X[D - 1][i] : Real(0);
      const Real uxi = U[0][i], uyi = U[1][i], uzi = D == 3 ? U[D - 1][i] : Real(0);
      const Real gxi = G[0][i], gyi = G[1][i], gzi = D == 3 ? G[D - 1][i] : Real(0);
      const Real ri = rho[i], pi_ = p[i];
      const Real xa[3] = {xi, yi, zi};
      const std::uint32_t na = pack.blocks_for(xa, s2);
      const std::uint32_t *__restrict act = pack.active.data();
      using V = SimdReal;
      // Sums: the density rate (continuity and diffusion), the pressure and artificial
      // viscosity force, and the Morris viscous force.
      V drho = 0, fx = 0, fy = 0, fz = 0, lx = 0, ly = 0, lz = 0;
      // Eq. 6 acts between a free-surface fluid particle and a ghost particle (every fluid
      // particle when walls carry no tension): a ghost has wf_j = 0, a fluid particle 1, so the
      // bound 0.5 selects the ghost pairs and -1 none. One instance of the loop for both (two,
      // chosen per particle, ran a third slower, measured on the AVX-512 machine at stop 21).
      const Real clip_below = eq6.clips(i) ? Real(0.5) : Real(-1);
      for (std::uint32_t b = 0; b < na; ++b) {
        const std::ptrdiff_t j = act[b];
        const V rx = load_block(x0, j) - xi, ry = load_block(x1, j) - yi; // r_ji
        V r2 = rx * rx + ry * ry, rz = 0;
        if constexpr (D == 3) {
          rz = load_block(x2, j) - zi;
          r2 += rz * rz;
        }
        const V fv = k.F(r2) * load_block(volj, j); // F V_j
        const V wfj = load_block(wfj_, j);
        const V ux = load_block(u0, j), uy = load_block(u1, j);
        V uj_r = ux * rx + uy * ry, ui_r = uxi * rx + uyi * ry;
        // Density diffusion pi_ij (Eq. 4): (g_i + g_j) . r_ji.
        V gr = (gxi + load_block(g0, j)) * rx + (gyi + load_block(g1, j)) * ry;
        V uz = 0;
        if constexpr (D == 3) {
          uz = load_block(u2, j);
          uj_r += uz * rz;
          ui_r += uzi * rz;
          gr += (gzi + load_block(g2, j)) * rz;
        }
        // Continuity, -rho_i (u_j - u_i) . grad_i W V_j with the ghost's wall velocity 0,
        // and the density diffusion of Eq. 4 between fluid particles.
        const V rj = load_block(rhoj, j);
        drho += (ri * (wfj * uj_r - ui_r) - diff_coef * (Real(2) * (rj - ri) - gr) * wfj) * fv;
        // Pressure, Eq. 3; between a free-surface particle and a ghost, Eq. 6 drops a
        // negative pressure sum.
        V psum = pi_ + load_block(pj, j);
        stdx::where(psum < Real(0) && wfj < clip_below, psum) = Real(0);
        // Artificial viscosity Pi_ij (Eq. 5) with the ghost's no-slip velocity.
        const V wv = load_block(wvj, j);
        const V visc = (uj_r - ui_r) / (r2 + eta2_l) * wv;
        const V kf = (psum - visc_coef * visc) * fv;
        fx += kf * rx;
        fy += kf * ry;
        if constexpr (D == 3)
          fz += kf * rz;
        if constexpr (Laminar) {
          // F V_j (rho_i + rho_j) r^2 / (r^2 + eta^2), times u_j - u_i below.
          const V kl = fv * (ri + rj) * r2 / (r2 + eta2_l) * wv;
          lx += kl * (ux - uxi);
          ly += kl * (uy - uyi);
          if constexpr (D == 3)
            lz += kl * (uz - uzi);
        }
      }
      const Real inv_rho = Real(1) / ri;
      ps.drho[i] = stdx::reduce(drho);
      ps.acc[0][i] = (stdx::reduce(fx) - nu * stdx::reduce(lx)) * inv_rho + gx;
      ps.acc[1][i] = (stdx::reduce(fy) - nu * stdx::reduce(ly)) * inv_rho + gy;
      if constexpr (D == 3)
        ps.acc[2][i] = (stdx::reduce(fz) - nu * stdx::reduce(lz)) * inv_rho + gz;
    }
  });

  RateBounds rb;
  double ms = 0, ma = 0;
  const std::size_t n = ps.size();
#pragma omp parallel for reduction(max : ms, ma) schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    if (ps.kind[i] == static_cast<std::uint8_t>(Kind::ghost))
      continue;
    double u2 = 0, a2 = 0;
    for (int d = 0; d < D; ++d) {
      u2 += double(ps.vel[d][i]) * ps.vel[d][i];
      a2 += double(ps.acc[d][i]) * ps.acc[d][i];
    }
    ms = std::max(ms, u2);
    ma = std::max(ma, a2);
  }
  rb.max_speed = std::sqrt(ms);
  rb.max_acc = std::sqrt(ma);
  return rb;
}

template <int D>
RateBounds continuity_momentum(ParticleStore<D> &ps, const CellGrid<D> &grid,
                               const WendlandC2<D> &kernel, const Physics &phy) {
  return phy.nu > 0 ? continuity_momentum_pass<D, true>(ps, grid, kernel, phy)
                    : continuity_momentum_pass<D, false>(ps, grid, kernel, phy);
}

template <int D>
PairWork force_pass_work(const ParticleStore<D> &ps, const CellGrid<D> &grid,
                         const WendlandC2<D> &kernel) {
  const Sources<D> src(ps, grid);
  PairWork w;
  CandidatePack<D> pack;
  for (std::size_t c = 0; c < grid.cell_count(); ++c) {
    const IndexRange cr = grid.cell(c);
    auto is_fluid = [&](std::uint32_t i) {
      return ps.kind[i] == static_cast<std::uint8_t>(Kind::fluid);
    };
    Real lo[D], hi[D];
    if (cr.begin == cr.end || !particle_box(ps, cr, is_fluid, lo, hi))
      continue;
    IndexRange rows[CellGrid<D>::rows];
    const int nr = grid.neighbour_rows(c, rows);
    pack.template prepare<0>(src, grid, c, rows, nr, lo, hi, kernel.support2);
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (!is_fluid(i))
        continue;
      const Real xa[3] = {ps.pos[0][i], ps.pos[1][i], ps.pos[D - 1][i]};
      w.lanes += std::uint64_t{pack.blocks_for(xa, kernel.support2)} * CandidatePack<D>::lanes;
      w.blocks_tested += pack.size() / CandidatePack<D>::lanes;
    }
  }
  return w;
}

#define SPH_INSTANTIATE(D)                                                                         \
  template void equation_of_state<D>(ParticleStore<D> &, const Physics &);                         \
  template void pair_weights<D>(ParticleStore<D> &, const std::vector<bool> &);                    \
  template void ghost_pressure<D>(ParticleStore<D> &, const CellGrid<D> &, const WendlandC2<D> &,  \
                                  const Physics &);                                                \
  template void density_gradient<D>(ParticleStore<D> &, const CellGrid<D> &,                       \
                                    const WendlandC2<D> &);                                        \
  template std::array<Real, D> surface_normal<D>(const ParticleStore<D> &, const CellGrid<D> &,    \
                                                 const WendlandC2<D> &, std::size_t);              \
  template void free_surface<D>(ParticleStore<D> &, const CellGrid<D> &, const WendlandC2<D> &);   \
  template RateBounds continuity_momentum<D>(ParticleStore<D> &, const CellGrid<D> &,              \
                                             const WendlandC2<D> &, const Physics &);              \
  template PairWork force_pass_work<D>(const ParticleStore<D> &, const CellGrid<D> &,              \
                                       const WendlandC2<D> &);
SPH_INSTANTIATE(2)
SPH_INSTANTIATE(3)
#undef SPH_INSTANTIATE

} // namespace sph
