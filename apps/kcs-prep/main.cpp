// kcs-prep: fills the numerical tank of a case with particles. Writes DIR/particles.h5 (the
// snapshot format sph-run reads), DIR/particles.xdmf (ParaView) and DIR/prep_report.txt.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>

#include "cli.hpp"
#include "geom/box_scene.hpp"
#include "sph/case.hpp"
#include "sph/snapshot.hpp"

namespace fs = std::filesystem;

template <int D> int prepare(const sph::Case &c, const fs::path &out) {
  geom::FillReport rep;
  const sph::ParticleStore<D> ps = geom::fill_box_scene<D>(c, &rep);
  if (rep.fluid == 0) {
    std::fprintf(stderr, "kcs-prep: %s: the scene has no fluid particle at dx = %g m\n",
                 c.file.c_str(), c.dx);
    return 1;
  }
  fs::create_directories(out);
  sph::SnapshotMeta meta;
  meta.dx = c.dx;
  meta.h = rep.h;
  meta.c0 = rep.c0;
  meta.rho0 = c.density;
  meta.dimension = D;
  meta.case_text = c.source_text;
  meta.case_name = c.name;
  sph::write_snapshot(out / "particles.h5", ps, meta);
  sph::write_xdmf(out / "particles.xdmf", {sph::XdmfEntry{"particles.h5", 0.0, ps.size(), D}});
  char buf[1024];
  std::snprintf(buf, sizeof buf,
                "case        %s (%dD), %s\n"
                "dx         %g m\nh          %g m (h/dx = %g)\nc0         %g m/s\n"
                "fluid      %zu particles\nghost      %zu particles (%zu layers behind walls)\n"
                "total      %zu particles\n",
                c.name.c_str(), D, c.file.c_str(), c.dx, rep.h, c.h_over_dx, rep.c0, rep.fluid,
                rep.ghost, rep.ghost_layers, ps.size());
  std::fputs(buf, stdout);
  std::ofstream(out / "prep_report.txt") << buf;
  std::printf("output: %s/particles.h5, %s/particles.xdmf (ParaView)\n", out.c_str(), out.c_str());
  return 0;
}

int main(int argc, char **argv) {
  const cli::Spec spec{"kcs-prep", "fills the numerical tank of a case with particles", {}, {}};
  const cli::Args args = cli::parse(argc, argv, spec);
  try {
    const sph::Case c = sph::read_case(args.case_file);
    return c.dimension == 2 ? prepare<2>(c, args.out) : prepare<3>(c, args.out);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "kcs-prep: %s\n", e.what());
    return 1;
  }
}
