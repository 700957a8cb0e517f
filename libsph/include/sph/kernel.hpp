// Wendland C2 kernel with support radius 2h (the paper's Section 2.1).
//   W(q) = a_D (1 - q/2)^4 (2q + 1),  q = r/h <= 2,  a_2 = 7/(4 pi h^2),  a_3 = 21/(16 pi h^3)
//   grad_i W_ij = (r_i - r_j) F(q),   F(q) = -5 a_D / h^2 (1 - q/2)^3
// Writing the gradient as (r_i - r_j) F keeps the pair loops free of a division by r.
// W and F take a float or a SIMD block of floats (std::experimental::simd), so that the scalar
// and the SIMD pair loops evaluate the same formula.
#pragma once

#include <algorithm>
#include <cmath>
#include <experimental/simd>
#include <numbers>

#include "sph/particles.hpp"

namespace sph {

namespace stdx = std::experimental;

template <int D> struct WendlandC2 {
  Real h, inv_h, support, support2, a, f;

  explicit WendlandC2(double h_) {
    const double pi = std::numbers::pi;
    const double ad = D == 2 ? 7.0 / (4.0 * pi * h_ * h_) : 21.0 / (16.0 * pi * h_ * h_ * h_);
    h = Real(h_);
    inv_h = Real(1.0 / h_);
    support = Real(2.0 * h_);
    support2 = Real(4.0 * h_ * h_);
    a = Real(ad);
    f = Real(-5.0 * ad / (h_ * h_));
  }

  // Outside the support (q >= 2) 1 - q/2 is clamped to 0: one max, where a select on
  // r^2 < (2h)^2 took a compare, a mask inversion and a blend in the SIMD loops.

  /// W as a function of r^2 (zero outside the support).
  template <class T> T W_of(T r2) const {
    using std::max;
    using std::sqrt;
    const T q = sqrt(r2) * inv_h;
    const T t = max(Real(1) - Real(0.5) * q, T(0));
    return a * t * t * t * t * (Real(2) * q + Real(1));
  }
  /// F of grad_i W_ij = (r_i - r_j) F, as a function of r^2 (zero outside the support).
  template <class T> T F_of(T r2) const {
    using std::max;
    using std::sqrt;
    const T q = sqrt(r2) * inv_h;
    const T t = max(Real(1) - Real(0.5) * q, T(0));
    return f * t * t * t;
  }
  Real W(Real r2) const { return W_of(r2); }
  Real F(Real r2) const { return F_of(r2); }
  template <class A> stdx::simd<Real, A> W(stdx::simd<Real, A> r2) const { return W_of(r2); }
  template <class A> stdx::simd<Real, A> F(stdx::simd<Real, A> r2) const { return F_of(r2); }
};

} // namespace sph
