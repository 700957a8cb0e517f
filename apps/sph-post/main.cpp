// sph-post: reads the snapshot series of a run and writes DIR/post/series_summary.csv and the
// products of the paper's Section 4 that the case's [post] section (or --products) asks for:
// raw particles, free surface, wave gauges, mean wave-height map, velocity slices, hull wave
// profile (libpost; see post/products.hpp). The snapshots are read from DIR/run when it holds
// any, else from DIR (or from --run RUN). With --compare it writes instead the scene's error
// against run time (post/work_precision.hpp): DIR and the runs listed, against the finest.
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <vector>

#include "cli.hpp"
#include "post/products.hpp"
#include "post/series.hpp"
#include "post/work_precision.hpp"
#include "sph/case.hpp"

namespace fs = std::filesystem;

int main(int argc, char **argv) {
  const cli::Spec spec{
      "sph-post",
      "post-processing of an sph-run snapshot series",
      {{"--products LIST", "products to make, replacing the case's [post] switches: all, none or "
                           "a comma list of particles, free_surface, gauges, mean_map, slices, "
                           "hull_profile, breaking, forces"},
       {"--run DIR", "snapshot folder (default: OUT/run if it holds snapshots, else OUT)"},
       {"--window T0,T1", "the window of the mean products in seconds (T1 'end': to the last "
                          "snapshot), replacing [post] mean_map_start and mean_map_end: e.g. "
                          "2.5,3 for a run gone on with sph-run --resume latest --t-end 3"},
       {"--compare LIST", "comma list of output folders of the same scene at other resolutions "
                          "(each post-processed): writes only OUT/post/work_precision.csv and "
                          ".png, the hull wave profile and WG1 of all of them against the finest, "
                          "over [post] mean_map_start to mean_map_end (or --window; an open "
                          "end: to the earliest of the runs' last samples)"}},
      {}};
  const cli::Args args = cli::parse(argc, argv, spec);
  cli::refuse_with(args, spec, "--compare", {"--run", "--products"},
                   "--compare reads each folder's snapshots and writes only the error against run "
                   "time");
  try {
    sph::Case c = sph::read_case(args.case_file);
    const auto window = args.options.find("--window");
    if (window != args.options.end())
      post::apply_window(window->second, c.post);
    post::Products what = post::products_from_case(c.post);
    if (auto it = args.options.find("--products"); it != args.options.end())
      what = post::parse_products(it->second);
    if (auto it = args.options.find("--compare"); it != args.options.end()) {
      std::vector<fs::path> runs{args.out};
      for (const fs::path &dir : post::split_folder_list(it->second))
        runs.push_back(dir);
      if (runs.size() < 2)
        throw std::runtime_error("--compare: no folder given");
      if (window != args.options.end())
        for (const auto &r : runs)
          post::check_window(c.post, post::compared_snapshot_dir(r));
      const auto rows = post::kcs_work_precision(runs, c.post.lpp > 0 ? c.post.lpp : 1.0,
                                                 c.post.mean_map_start, c.post.mean_map_end);
      const fs::path csv = fs::path(args.out) / "post" / "work_precision.csv";
      const bool png = post::write_work_precision(csv, rows);
      std::printf("sph-post: %s%s\n", csv.c_str(),
                  png ? " and work_precision.png" : " (no PNG: gnuplot missing, or no error > 0)");
      for (const auto &r : rows)
        std::printf("  %-24s dx %-6g %9zu particles %6lld steps %9.0f s wall  %-20s %.4g\n",
                    r.variant.c_str(), r.dx, r.particles, static_cast<long long>(r.steps), r.wall_s,
                    r.error_name.c_str(), r.error);
      return 0;
    }
    fs::path run = post::snapshot_dir(args.out);
    if (auto it = args.options.find("--run"); it != args.options.end())
      run = it->second;
    if (window != args.options.end())
      post::check_window(c.post, run);
    const fs::path dir = fs::path(args.out) / "post";
    const auto t0 = std::chrono::steady_clock::now();
    const post::PostReport rep = post::make_products(
        c, run, dir, what, [](const std::string &m) { std::printf("sph-post: %s\n", m.c_str()); });
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("sph-post: case %s, %zu snapshots from %s, %zu files in %s (%.2f s:",
                c.name.c_str(), rep.snapshots, run.c_str(), rep.files.size(), dir.c_str(), wall);
    for (auto &[k, v] : rep.seconds)
      std::printf(" %s %.2f", k.c_str(), v);
    std::printf(")\n");
    return 0;
  } catch (const std::exception &e) {
    std::fprintf(stderr, "sph-post: %s\n", e.what());
    return 1;
  }
}
