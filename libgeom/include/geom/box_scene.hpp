// Lattice fill of box-shaped scenes: fluid blocks, tank walls and obstacles made of fixed ghost
// particles, on one lattice of spacing dx.
#pragma once

#include <cstddef>

#include "sph/case.hpp"
#include "sph/particles.hpp"

namespace geom {

struct FillReport {
  std::size_t fluid = 0, ghost = 0, inflow = 0, outflow = 0, side = 0; // side: an open side
  std::size_t ghost_layers = 0; // layers of ghost particles behind each wall
  double c0 = 0, h = 0;
};

/// Builds the initial particles of a box scene: fluid at rest with hydrostatic pressure and the
/// density of the equation of state; ghost layers as deep as the kernel support (2h) behind the
/// tank walls and inside obstacles. Body numbers: 0 fluid, 1 tank, 2 + k obstacle k. With an
/// [open_boundary], the tank has no walls on its x faces and the fluid sites inside the buffer
/// slabs are inflow/outflow particles; with tank.symmetry_min_y, no wall behind the y-min face.
template <int D> sph::ParticleStore<D> fill_box_scene(const sph::Case &c, FillReport *report);

} // namespace geom
