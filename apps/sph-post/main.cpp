// sph-post: reads the snapshot series in DIR and writes DIR/post/series_summary.csv (time, fluid
// count and mass, largest speed and density error, kinetic energy per snapshot). The products of
// the paper's Section 4 (free surface, gauges, maps, slices) are added by libpost as they land.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <fstream>

#include "cli.hpp"
#include "post/series.hpp"
#include "sph/case.hpp"

namespace fs = std::filesystem;

int main(int argc, char **argv) {
  const cli::Spec spec{"sph-post", "post-processing of an sph-run snapshot series", {}, {}};
  const cli::Args args = cli::parse(argc, argv, spec);
  try {
    const sph::Case c = sph::read_case(args.case_file);
    const auto files = post::list_snapshots(args.out);
    if (files.empty()) {
      std::fprintf(stderr,
                   "sph-post: no snapshot (snap_NNNNNN.h5) in %s: run sph-run %s --out %s\n",
                   args.out.c_str(), args.case_file.c_str(), args.out.c_str());
      return 1;
    }
    const fs::path dir = fs::path(args.out) / "post";
    fs::create_directories(dir);
    const fs::path csv = dir / "series_summary.csv", tmp = dir / "series_summary.csv.tmp";
    {
      std::ofstream out(tmp);
      out.precision(9);
      out << "file,time,step,fluid,ghost,fluid_mass,max_speed,max_density_error,kinetic_energy\n";
      for (auto &f : files) {
        const post::SnapshotSummary s = post::summarise(f);
        out << f.filename().string() << "," << s.time << "," << s.step << "," << s.fluid << ","
            << s.ghost << "," << s.fluid_mass << "," << s.max_speed << "," << s.max_density_error
            << "," << s.kinetic_energy << "\n";
      }
    }
    fs::rename(tmp, csv);
    std::printf("sph-post: case %s, %zu snapshots summarised in %s\n", c.name.c_str(), files.size(),
                csv.c_str());
    return 0;
  } catch (const std::exception &e) {
    std::fprintf(stderr, "sph-post: %s\n", e.what());
    return 1;
  }
}
