// Snapshots: one HDF5 file per output time, plus an XDMF index so ParaView can read a series.
//
// Layout of a snapshot file (format "kcs-sph snapshot 1"):
//   /particles/position  N x D  float32   (row per particle, although the store is SoA)
//   /particles/velocity  N x D  float32
//   /particles/density   N      float32
//   /particles/pressure  N      float32
//   /particles/mass      N      float32
//   /particles/kind      N      uint8     (0 fluid, 1 ghost, 2 inflow, 3 outflow)
//   /particles/body      N      uint8
//   /particles/id        N      uint32
//   /case                scalar string (the case text, may be large)
//   root attributes: time (double), step (int64), dx, h, c0, rho0 (double), dimension (int),
//                    format (string), case_name (string), counters (string, optional: running
//                    totals for a bit-for-bit restart, one "name value" per line)
// Per-particle datasets are chunked, with shuffle + deflate level 1 where deflate is available
// and a Fletcher-32 checksum per chunk; the file uses the HDF5 1.8 format or later, whose
// metadata carries checksums too, so a damaged file is an error, never a silent state.
//
// Writing is crash-safe: the file is written as "<file>.tmp" in the same directory, flushed,
// closed, synced to disk and then renamed onto the final name, so a reader never sees a partial
// file. Reading validates everything and throws SnapshotError naming the file and the problem.
#pragma once

#include "sph/particles.hpp"

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace sph {

/// Thrown by every snapshot / XDMF function; what() reads "snapshot '<file>': <problem>".
class SnapshotError : public std::runtime_error {
public:
  SnapshotError(const std::filesystem::path &file, const std::string &problem);
  const std::filesystem::path &file() const noexcept { return file_; }

private:
  std::filesystem::path file_;
};

/// The scalar data stored with a snapshot.
struct SnapshotMeta {
  double time = 0;
  std::int64_t step = 0;
  double dx = 0, h = 0, c0 = 0;
  int dimension = 0; // written as D (must be 0 or D on write); set from the file on read
  double rho0 = 1000;
  std::string case_text;
  std::string case_name;
  // Running totals a restart needs to continue bit for bit (open-boundary mass and particle
  // counters, the next particle id), by name; root attribute `counters`, one "name value" per
  // line, values written with 17 significant digits. Absent in older files: empty.
  std::map<std::string, double> counters;

  bool operator==(const SnapshotMeta &) const = default;
};

/// The value of the root attribute `format`.
inline constexpr const char *snapshot_format = "kcs-sph snapshot 1";

/// "<file>.tmp": the name every crash-safe write of sph-run (snapshots, XDMF index, logs) writes
/// under before it renames the whole file into place.
std::filesystem::path tmp_name(const std::filesystem::path &file);

/// Writes the state fields of `ps` and `meta` to `file` (atomically, via "<file>.tmp").
template <int D>
void write_snapshot(const std::filesystem::path &file, const ParticleStore<D> &ps,
                    const SnapshotMeta &meta);

/// Reads `file` into `ps` (state fields replaced, store resized, work layout kept) and `meta`.
/// Strong guarantee: on SnapshotError `ps` and `meta` are unchanged.
template <int D>
void read_snapshot(const std::filesystem::path &file, ParticleStore<D> &ps, SnapshotMeta &meta);

/// Reads and validates the attributes and the case text only (to learn the dimension first).
SnapshotMeta read_snapshot_meta(const std::filesystem::path &file);

/// Number of particles in a snapshot (shape of /particles/position), without reading them.
std::size_t read_snapshot_size(const std::filesystem::path &file);

/// One time level of an XDMF series.
struct XdmfEntry {
  std::filesystem::path file; // snapshot; relative to the XDMF file's directory (or absolute)
  double time = 0;
  std::size_t n = 0; // particle count
  int dimension = 0; // 2 or 3
};

/// Builds the entry for an existing snapshot file (reads its attributes and size); the stored
/// name is made relative to the directory of `xdmf_file`.
XdmfEntry xdmf_entry(const std::filesystem::path &snapshot_file,
                     const std::filesystem::path &xdmf_file);

/// Writes an XDMF 3 temporal collection of Polyvertex grids referencing the snapshots' datasets
/// (geometry XY in 2D, XYZ in 3D; attributes velocity, density, pressure, mass, kind, body, id).
/// Written atomically (tmp + rename). Absolute entry paths are made relative where possible.
void write_xdmf(const std::filesystem::path &xdmf_file, const std::vector<XdmfEntry> &entries);

extern template void write_snapshot<2>(const std::filesystem::path &, const ParticleStore<2> &,
                                       const SnapshotMeta &);
extern template void write_snapshot<3>(const std::filesystem::path &, const ParticleStore<3> &,
                                       const SnapshotMeta &);
extern template void read_snapshot<2>(const std::filesystem::path &, ParticleStore<2> &,
                                      SnapshotMeta &);
extern template void read_snapshot<3>(const std::filesystem::path &, ParticleStore<3> &,
                                      SnapshotMeta &);

} // namespace sph
