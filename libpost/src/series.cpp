#include "post/series.hpp"

#include <algorithm>
#include <cmath>
#include <regex>

#include "sph/snapshot.hpp"

namespace post {

namespace fs = std::filesystem;

fs::path snapshot_dir(const fs::path &out) {
  return list_snapshots(out / "run").empty() ? out : out / "run";
}

std::vector<fs::path> list_snapshots(const fs::path &dir) {
  std::vector<fs::path> v;
  if (!fs::is_directory(dir))
    return v;
  const std::regex re("snap_[0-9]{6}\\.h5");
  for (auto &e : fs::directory_iterator(dir))
    if (std::regex_match(e.path().filename().string(), re))
      v.push_back(e.path());
  std::sort(v.begin(), v.end());
  return v;
}

template <int D>
SnapshotSummary summarise(const sph::ParticleStore<D> &ps, const sph::SnapshotMeta &meta,
                          const fs::path &file) {
  SnapshotSummary s;
  s.file = file;
  s.time = meta.time;
  s.step = meta.step;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.kind_of(i) == sph::Kind::ghost) {
      ++s.ghost;
      continue;
    }
    if (ps.kind_of(i) != sph::Kind::fluid)
      continue;
    ++s.fluid;
    double u2 = 0;
    for (int d = 0; d < D; ++d)
      u2 += double(ps.vel[d][i]) * ps.vel[d][i];
    s.fluid_mass += ps.mass[i];
    s.max_speed = std::max(s.max_speed, std::sqrt(u2));
    s.max_density_error = std::max(s.max_density_error, std::abs(ps.rho[i] / meta.rho0 - 1.0));
    s.kinetic_energy += 0.5 * ps.mass[i] * u2;
  }
  return s;
}
template SnapshotSummary summarise<2>(const sph::ParticleStore<2> &, const sph::SnapshotMeta &,
                                      const fs::path &);
template SnapshotSummary summarise<3>(const sph::ParticleStore<3> &, const sph::SnapshotMeta &,
                                      const fs::path &);

namespace {
template <int D> SnapshotSummary summarise_dim(const fs::path &file) {
  sph::ParticleStore<D> ps;
  sph::SnapshotMeta meta;
  sph::read_snapshot(file, ps, meta);
  return summarise<D>(ps, meta, file);
}
} // namespace

SnapshotSummary summarise(const fs::path &file) {
  const sph::SnapshotMeta m = sph::read_snapshot_meta(file);
  return m.dimension == 2 ? summarise_dim<2>(file) : summarise_dim<3>(file);
}

} // namespace post
