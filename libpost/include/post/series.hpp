// Reading a series of sph-run snapshots and summarising each one.
#pragma once

#include <filesystem>
#include <vector>

#include "sph/particles.hpp"
#include "sph/snapshot.hpp"

namespace post {

/// The snapshot files snap_NNNNNN.h5 in a folder, in order.
std::vector<std::filesystem::path> list_snapshots(const std::filesystem::path &dir);
/// A run's snapshot folder: OUT/run when it holds snapshots, else OUT itself.
std::filesystem::path snapshot_dir(const std::filesystem::path &out);

struct SnapshotSummary {
  std::filesystem::path file;
  double time = 0;
  long long step = 0;
  std::size_t fluid = 0, ghost = 0;
  double fluid_mass = 0;        // [kg] (per metre in 2D)
  double max_speed = 0;         // [m/s]
  double max_density_error = 0; // max |rho/rho0 - 1| over the fluid
  double kinetic_energy = 0;    // [J] (per metre in 2D)
};

/// Reads one snapshot (any dimension) and summarises it; throws sph::SnapshotError.
SnapshotSummary summarise(const std::filesystem::path &file);

/// Summarises particles already read from `file`.
template <int D>
SnapshotSummary summarise(const sph::ParticleStore<D> &ps, const sph::SnapshotMeta &meta,
                          const std::filesystem::path &file);

} // namespace post
