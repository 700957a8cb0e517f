// kcs-prep: fills the numerical tank of a case with particles. Writes DIR/particles.h5 (the
// snapshot format sph-run reads), DIR/particles.xdmf (ParaView), DIR/prep_report.txt and, for a
// case with a [geometry.hull], DIR/hull.vtk (the placed, extruded hull surface) and
// DIR/hull_distance.h5 (its signed distance field, for sph-run's wall guard). They are written
// into a staging folder DIR/.kcs-prep-staging-PID-TOKEN and moved into place once all are whole, so
// a failed or killed kcs-prep leaves an earlier fill as it was.
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>
#include <string>

#include "cli.hpp"
#include "geom/box_scene.hpp"
#include "geom/hull.hpp"
#include "sph/case.hpp"
#include "sph/snapshot.hpp"
#include "sph/staging.hpp"

namespace fs = std::filesystem;

namespace {

double peak_rss_mib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_maxrss) / 1024.0;
}

/// Writes text to a staged file.
void write_text(const fs::path &file, const std::string &text) {
  std::ofstream out(file);
  out << text;
  out.close();
  if (!out)
    throw std::runtime_error(file.string() + ": cannot write");
}

template <int D>
void write_particles(const sph::Case &c, const fs::path &out, const sph::ParticleStore<D> &ps,
                     double h, double c0) {
  sph::SnapshotMeta meta;
  meta.dx = c.dx;
  meta.h = h;
  meta.c0 = c0;
  meta.rho0 = c.density;
  meta.dimension = D;
  meta.case_text = c.source_text;
  meta.case_name = c.name;
  sph::write_snapshot(out / "particles.h5", ps, meta);
  sph::write_xdmf(out / "particles.xdmf", {sph::XdmfEntry{"particles.h5", 0.0, ps.size(), D}});
}

std::string line(const char *f, auto... v) {
  char buf[512];
  std::snprintf(buf, sizeof buf, f, v...);
  return buf;
}

/// A progress bar on stderr, redrawn when the percentage changes.
struct Bar {
  std::string stage;
  int percent = -1;
  void operator()(const char *s, double f) {
    const int p = int(f * 100);
    if (stage == s && p == percent)
      return;
    stage = s;
    percent = p;
    const int w = 30, full = p * w / 100;
    std::fprintf(stderr, "\r  [%.*s%*s] %3d%% %-20s", full, "##############################",
                 w - full, "", p, s);
    if (p >= 100)
      std::fputc('\n', stderr);
    std::fflush(stderr);
  }
};

/// The case's still-level notes (sph::still_level_notes), each on stderr and as a report line.
std::string still_level_lines(const sph::Case &c) {
  std::string text;
  for (const std::string &n : sph::still_level_notes(c)) {
    std::fprintf(stderr, "kcs-prep: %s: note: %s\n", c.file.c_str(), n.c_str());
    text += "note        " + n + "\n";
  }
  return text;
}

template <int D> int prepare_box(const sph::Case &c, const fs::path &out) {
  geom::FillReport rep;
  const sph::ParticleStore<D> ps = geom::fill_box_scene<D>(c, &rep);
  if (rep.fluid == 0) {
    std::fprintf(stderr, "kcs-prep: %s: the scene has no fluid particle at dx = %g m\n",
                 c.file.c_str(), c.dx);
    return 1;
  }
  const sph::StagingDir stage(out, ".kcs-prep-staging-");
  write_particles<D>(c, stage.path(), ps, rep.h, rep.c0);
  const std::string text =
      line("case        %s (%dD), %s\n", c.name.c_str(), D, c.file.c_str()) +
      line("dx         %g m\nh          %g m (h/dx = %g)\nc0         %g m/s\n", c.dx, rep.h,
           c.h_over_dx, rep.c0) +
      line("fluid      %zu particles\n", rep.fluid) +
      (rep.inflow + rep.outflow
           ? line("inflow     %zu particles\noutflow    %zu particles\n", rep.inflow, rep.outflow)
           : std::string()) +
      (rep.side ? line("side       %zu particles (open side)\n", rep.side) : std::string()) +
      line("ghost      %zu particles (%zu layers behind walls)\ntotal      %zu particles\n",
           rep.ghost, rep.ghost_layers, ps.size()) +
      still_level_lines(c);
  write_text(stage / "prep_report.txt", text);
  fs::remove(out / "particles.h5"); // a kill among the renames leaves no fill, not a mixed one
  stage.commit({"prep_report.txt", "particles.xdmf", "particles.h5"});
  std::fputs(text.c_str(), stdout);
  std::printf("output: %s/particles.h5, %s/particles.xdmf (ParaView)\n", out.c_str(), out.c_str());
  return 0;
}

/// The tank's blockage by the hull and the flow past it by Schijf's one-dimensional theory.
std::string blockage_line(const sph::Case &c, const geom::HullSceneReport &r) {
  const sph::TankSpec &tank = *c.tank;
  const double depth = r.water_level - tank.min[2];
  const double section = (tank.max[1] - tank.min[1]) * depth;
  if (!(depth > 0) || !(r.section_max > 0))
    return {};
  const double m = r.section_max / section;
  std::string text =
      line("blockage    largest hull section below z = %g m: %.4g m^2 at x = %.4g m (lattice), "
           "%.2f %% of the tank's %.4g m^2%s\n",
           r.water_level, r.section_max, r.section_max_x, 100 * m, section,
           tank.symmetry_min_y ? " (the half hull in the half tank)" : "");
  if (!c.open_boundary)
    return text;
  if (c.open_boundary->side == sph::OpenBoundarySpec::Side::pressure)
    return text + line("  channel   the y-max face is an open side (open_boundary.side = "
                       "\"pressure\"): water passes it, so the channel's limits do not apply\n");
  const double g = std::hypot(c.gravity[0], c.gravity[1], c.gravity[2]);
  const double froude = c.open_boundary->velocity / std::sqrt(g * depth);
  const geom::SchijfLimits lim = geom::schijf_limits(m);
  const char *regime = froude < lim.lower   ? "subcritical"
                       : froude > lim.upper ? "supercritical"
                                            : "transcritical: no steady flow past the hull in "
                                              "this theory (the water ahead of it rises)";
  return text + line("  channel   U / sqrt(g h) = %.3f; Schijf's limits %.3f and %.3f (%.2f of the "
                     "lower): %s\n",
                     froude, lim.lower, lim.upper, froude / lim.lower, regime);
}

int prepare_hull(const sph::Case &c, const fs::path &out) {
  const auto t0 = std::chrono::steady_clock::now();
  const sph::HullSpec &hs = *c.hull;
  std::fprintf(stderr, "kcs-prep: hull %s\n", hs.file.c_str());
  const geom::Hull hull = geom::prepare_hull(c);
  Bar bar;
  geom::HullSceneReport r;
  const sph::ParticleStore<3> ps =
      geom::fill_hull_scene(c, hull, &r, [&](const char *s, double f) { bar(s, f); });
  if (r.fluid == 0) {
    std::fprintf(stderr, "kcs-prep: %s: the scene has no fluid particle at dx = %g m\n",
                 c.file.c_str(), c.dx);
    return 1;
  }
  const double t_fill =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const sph::TankSpec &tank = *c.tank;
  std::string text = line("case        %s (3D), %s\n", c.name.c_str(), c.file.c_str()) +
                     line("hull        %s (scale %g)\n", hs.file.c_str(), hs.scale);
  for (const std::string &l : hull.check.lines())
    text += "  " + l + "\n";
  // fp_position places the ship axes' origin frame before trim and sinkage; the FP itself moves
  // with them (1 deg about midship: 0.053 m down for the KCS model).
  const geom::Point3 fp = geom::ship_to_tank(hs, {hs.lpp, 0.0, 0.0});
  text += line("attitude    trim %g deg bow down about (%g, %g, %g) (ship axes), sinkage %g m; "
               "turned 180 deg about z (bow to -x, the inflow); geometry.hull.fp_position "
               "(%g, %g, %g) is the FP before trim and sinkage, which put it at "
               "(%.5g, %.5g, %.5g)\n",
               hs.trim_deg, (*hs.pivot)[0], (*hs.pivot)[1], (*hs.pivot)[2], hs.sinkage,
               hs.fp_position[0], hs.fp_position[1], hs.fp_position[2], fp[0], fp[1], fp[2]);
  if (hull.extruded)
    text += line("extrusion   deck removed (%zu faces), %zu deck-edge points (z %.4g to %.4g m) "
                 "extruded to z = %g m\n",
                 hull.extrusion.deck_faces, hull.extrusion.edge_points, hull.extrusion.edge_min_z,
                 hull.extrusion.edge_max_z, hull.extrusion.top);
  text += line("tank        x [%g, %g], y [%g, %g], z [%g, %g] m%s\n", tank.min[0], tank.max[0],
               tank.min[1], tank.max[1], tank.min[2], tank.max[2],
               tank.symmetry_min_y ? "; y-min face: symmetry plane (half ship)" : "") +
          line("dx          %g m\nh           %g m (h/dx = %g)\nc0          %g m/s\n", c.dx,
               r.box.h, c.h_over_dx, r.box.c0) +
          line("fluid       %zu particles\ninflow      %zu particles\noutflow     %zu particles\n",
               r.fluid, r.inflow, r.outflow) +
          (r.side ? line("side        %zu particles (open side, y-max face)\n", r.side)
                  : std::string()) +
          line("ghost       %zu tank-wall particles (%zu layers), %zu hull particles (depth 2h)\n",
               r.ghost_tank, r.box.ghost_layers, r.ghost_hull) +
          line("total       %zu particles\n", ps.size()) +
          line("hull sites  %zu of the %zu lattice sites around the hull needed a distance query\n",
               r.sites_queried, r.sites_block) +
          line("near hull   %zu sites inside removed; closer than dx/2: %zu moved out to dx/2, %zu "
               "made ghosts (solid thinner than dx there), %zu removed (could not be moved); "
               "closest fluid particle %.4g m from the hull (dx/2 = %g m)\n",
               r.removed_inside, r.moved_out, r.thin_ghosts, r.removed_close, r.min_fluid_distance,
               0.5 * c.dx) +
          line("submerged   below z = %g m, whole hull%s:\n", r.water_level,
               r.half_factor == 2 ? " (twice the half in the tank)" : "") +
          line("  volume    mesh %.6g m^3, lattice %.6g m^3 (%+.2f %%)\n", r.volume_mesh,
               r.volume_lattice, 100 * (r.volume_lattice / r.volume_mesh - 1)) +
          line("  wetted    mesh %.6g m^2, lattice %.6g m^2 (%+.2f %%)\n", r.area_mesh,
               r.area_lattice, 100 * (r.area_lattice / r.area_mesh - 1)) +
          line("kernel sum  sum_j W_ij V_j over %zu fluid particles within 2h + dx of the hull, "
               "2h below the surface: min %.4f at (%.4g, %.4g, %.4g), mean %.4f, %zu below %.2f\n",
               r.kernel_checked, r.kernel_min, r.kernel_min_at[0], r.kernel_min_at[1],
               r.kernel_min_at[2], r.kernel_mean, r.kernel_below, r.kernel_threshold);
  text += blockage_line(c, r) + still_level_lines(c);
  const sph::StagingDir stage(out, ".kcs-prep-staging-");
  write_particles<3>(c, stage.path(), ps, r.box.h, r.box.c0);
  sph::write_solid_distance(stage / "hull_distance.h5", r.distance);
  geom::write_vtk(stage / "hull.vtk", hull.mesh, "kcs-prep hull surface (tank axes) of " + c.name);
  const double t_all = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  text += line("time        %.1f s (fill %.1f s, writing %.1f s), peak memory %.0f MiB\n", t_all,
               t_fill, t_all - t_fill, peak_rss_mib());
  write_text(stage / "prep_report.txt", text);
  // The old particles.h5 first and the new one last: sph-run reads it with hull_distance.h5, so
  // a kill among the renames leaves no fill (sph-run refuses: run kcs-prep), not a mixed one.
  fs::remove(out / "particles.h5");
  stage.commit(
      {"prep_report.txt", "hull.vtk", "hull_distance.h5", "particles.xdmf", "particles.h5"});
  std::fputs(text.c_str(), stdout);
  std::printf("output: %s/particles.h5, %s/particles.xdmf (ParaView), %s/hull.vtk, "
              "%s/hull_distance.h5 (the hull's signed distance, for sph-run's wall guard)\n",
              out.c_str(), out.c_str(), out.c_str(), out.c_str());
  return 0;
}

} // namespace

int main(int argc, char **argv) {
  const cli::Spec spec{"kcs-prep", "fills the numerical tank of a case with particles", {}, {}};
  const cli::Args args = cli::parse(argc, argv, spec);
  try {
    const sph::Case c = sph::read_case(args.case_file);
    if (c.hull)
      return prepare_hull(c, args.out);
    return c.dimension == 2 ? prepare_box<2>(c, args.out) : prepare_box<3>(c, args.out);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "kcs-prep: %s\n", e.what());
    return 1;
  }
}
