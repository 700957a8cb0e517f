// The particle store: the one owner of every per-particle field.
//
// Fields are structure-of-arrays. "State" fields persist between steps, are written to
// snapshots and are permuted together when particles are sorted by cell, added or removed.
// "Work" fields are recomputed inside a step (rates, gradients, stage copies); they are resized
// with the store but never permuted, because sorting only happens between steps. A work field
// that a scene does not need (for example the Runge-Kutta stage copies under the symplectic
// scheme) is switched off at set-up and holds no memory.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace sph {

using Real = float;

enum class Kind : std::uint8_t {
  fluid = 0,   // ordinary SPH fluid particle
  ghost = 1,   // fixed ghost particle inside a solid (Adami et al. 2012)
  inflow = 2,  // inflow buffer particle (paper Section 2.3)
  outflow = 3, // outflow buffer particle
  side = 4,    // buffer particle of an open far-field side (OpenBoundarySpec::Side::pressure)
};

/// Buffer particles (inflow, outflow, side): their rates are frozen, the open boundary sets them.
constexpr bool is_buffer(std::uint8_t k) {
  return k == static_cast<std::uint8_t>(Kind::inflow) ||
         k == static_cast<std::uint8_t>(Kind::outflow) ||
         k == static_cast<std::uint8_t>(Kind::side);
}

constexpr std::string_view kind_name(Kind k) {
  switch (k) {
  case Kind::fluid: return "fluid";
  case Kind::ghost: return "ghost";
  case Kind::inflow: return "inflow";
  case Kind::outflow: return "outflow";
  case Kind::side: return "side";
  }
  return "unknown";
}

/// Which optional work fields a scene uses; decided at set-up from the case.
struct WorkLayout {
  bool stage_start = false;  // position, velocity and density at the step start (both
                             // integrators; also the state a blow-up falls back to)
  bool stage_sum = false;    // RK4: position at step start and the weighted sums of the rates
  bool free_surface = false; // free-surface flag (Eq. 6)
};

template <int D> class ParticleStore {
public:
  static_assert(D == 2 || D == 3, "SPH is built for 2D and 3D");
  static constexpr int dim = D;

  // ---- state: persistent, in snapshots, moved together --------------------------------------
  std::array<std::vector<Real>, D> pos; // position [m]
  std::array<std::vector<Real>, D> vel; // velocity [m/s]; ghosts: 2 u_w - u~ (Adami), viscous use
  std::vector<Real> rho;                // density [kg/m^3]
  std::vector<Real> p;                  // pressure [Pa] (EOS for fluid, Shepard for ghosts)
  std::vector<Real> mass;               // mass [kg]
  std::vector<std::uint8_t> kind;       // Kind
  std::vector<std::uint8_t> body;       // solid index for ghosts (0 for fluid)
  std::vector<std::uint32_t> id;        // stable particle id

  // ---- work: per step, resized but not permuted ---------------------------------------------
  std::vector<Real> drho;                    // D rho / D t
  std::array<std::vector<Real>, D> acc;      // D u / D t
  std::array<std::vector<Real>, D> grad_rho; // renormalised density gradient <grad rho>^L
  std::vector<Real> lambda;                  // smallest eigenvalue of the renormalisation matrix
  std::vector<std::uint8_t> surface;         // 1: free-surface particle (Omega_Fs of Eq. 6)
  std::vector<Real> fluid_weight;            // 1: fluid or buffer particle, 0: ghost
  std::vector<Real> visc_weight;             // 1: viscous pair with this particle, 0: free slip
  // Integrator stage storage
  std::array<std::vector<Real>, D> vel0, pos0, pos_sum, vel_sum;
  std::vector<Real> rho0, rho_sum;

  std::size_t size() const { return rho.size(); }

  void set_layout(const WorkLayout &l) {
    layout_ = l;
    resize_work(size());
  }
  const WorkLayout &layout() const { return layout_; }

  /// Calls f(vector&) for each state field (one vector per component).
  template <class F> void for_each_state_field(F &&f) {
    for (auto &v : pos)
      f(v);
    for (auto &v : vel)
      f(v);
    f(rho);
    f(p);
    f(mass);
    f(kind);
    f(body);
    f(id);
  }

  void resize(std::size_t n) {
    for_each_state_field([n](auto &v) { v.resize(n); });
    resize_work(n);
  }

  /// Releases spare capacity (after a fill that grew the fields one particle at a time).
  void shrink_to_fit() {
    for_each_state_field([](auto &v) { v.shrink_to_fit(); });
  }

  void reserve(std::size_t n) {
    for_each_state_field([n](auto &v) { v.reserve(n); });
  }

  /// Reserves room for n particles in the state fields and in the work fields the layout uses,
  /// so that adding particles up to n (open boundaries) never reallocates.
  void reserve_all(std::size_t n) {
    reserve(n);
    for_each_work_field([n](auto &v) {
      if (!v.empty())
        v.reserve(n);
    });
  }

  /// Appends one particle; velocity zero, pressure from the caller.
  std::size_t add(const std::array<Real, D> &x, Kind k, Real density, Real pressure, Real m,
                  std::uint8_t body_index = 0) {
    const std::size_t i = size();
    for (int d = 0; d < D; ++d) {
      pos[d].push_back(x[d]);
      vel[d].push_back(0);
    }
    rho.push_back(density);
    p.push_back(pressure);
    mass.push_back(m);
    kind.push_back(static_cast<std::uint8_t>(k));
    body.push_back(body_index);
    id.push_back(static_cast<std::uint32_t>(i));
    return i;
  }

  /// Reorders every state field so that new index i holds old index order[i]; `tmp` is a
  /// caller-owned buffer, kept so that no step allocates.
  void permute(std::span<const std::uint32_t> order, std::vector<std::byte> &tmp) {
    const std::size_t n = order.size();
    for_each_state_field([&](auto &v) {
      using T = typename std::decay_t<decltype(v)>::value_type;
      if (tmp.size() < n * sizeof(T))
        tmp.resize(n * sizeof(T));
      T *t = reinterpret_cast<T *>(tmp.data());
      for (std::size_t i = 0; i < n; ++i)
        t[i] = v[order[i]];
      for (std::size_t i = 0; i < n; ++i)
        v[i] = t[i];
    });
  }

  /// Removes particles for which keep[i] == 0, keeping the order of the rest.
  void compact(std::span<const std::uint8_t> keep) {
    std::size_t n = size(), w = 0;
    for_each_state_field([&](auto &v) {
      w = 0;
      for (std::size_t i = 0; i < n; ++i)
        if (keep[i])
          v[w++] = v[i];
      v.resize(w);
    });
    resize_work(w);
  }

  Kind kind_of(std::size_t i) const { return static_cast<Kind>(kind[i]); }

  /// Bytes held by all fields (capacity), for the memory-per-particle figure.
  std::size_t bytes() const {
    std::size_t b = 0;
    auto add_v = [&b](const auto &v) { b += v.capacity() * sizeof(v[0]); };
    auto &self = const_cast<ParticleStore &>(*this);
    self.for_each_state_field(add_v);
    self.for_each_work_field(add_v);
    return b;
  }

private:
  template <class F> void for_each_work_field(F &&f) {
    f(drho);
    for (auto &v : acc)
      f(v);
    for (auto &v : grad_rho)
      f(v);
    f(lambda);
    f(surface);
    f(fluid_weight);
    f(visc_weight);
    for (auto &v : pos0)
      f(v);
    for (auto &v : vel0)
      f(v);
    for (auto &v : pos_sum)
      f(v);
    for (auto &v : vel_sum)
      f(v);
    f(rho0);
    f(rho_sum);
  }

  void resize_work(std::size_t n) {
    auto sz = [](auto &v, std::size_t m) {
      v.resize(m);
      if (m == 0)
        v.shrink_to_fit();
    };
    sz(drho, n);
    for (auto &v : acc)
      sz(v, n);
    for (auto &v : grad_rho)
      sz(v, n);
    sz(lambda, n);
    sz(fluid_weight, n);
    sz(visc_weight, n);
    const std::size_t nfs = layout_.free_surface ? n : 0;
    sz(surface, nfs);
    const std::size_t n0 = layout_.stage_start ? n : 0;
    for (auto &v : vel0)
      sz(v, n0);
    sz(rho0, n0);
    for (auto &v : pos0)
      sz(v, n0);
    const std::size_t nrk = layout_.stage_sum ? n : 0;
    for (auto &v : pos_sum)
      sz(v, nrk);
    for (auto &v : vel_sum)
      sz(v, nrk);
    sz(rho_sum, nrk);
  }

  WorkLayout layout_{};
};

} // namespace sph
