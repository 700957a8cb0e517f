// sph-run: the delta-SPH solver. Reads CASE.toml and DIR/particles.h5 (from kcs-prep), writes
// DIR/snap_*.h5, DIR/snapshots.xdmf and DIR/monitors.csv.
#include <omp.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <string>

#include "cli.hpp"
#include "sph/case.hpp"
#include "sph/run.hpp"
#include "sph/solver.hpp"

namespace fs = std::filesystem;

int main(int argc, char **argv) {
  const cli::Spec spec{
      "sph-run",
      "weakly-compressible delta-SPH solver (Xu, Sun et al. 2024, Section 2)",
      {{"--resume SNAPSHOT", "continue from this snapshot ('latest': the last one in DIR)"},
       {"--threads N", "OpenMP threads (default: case numerics.threads, else all cores)"},
       {"--t-end T", "run to T seconds instead of the case's numerics.t_end (with --resume: on)"}},
      {{"--quiet", "no progress line"},
       {"--overwrite", "start a new series in DIR, removing the snapshots of an earlier run there "
                       "(without it a fresh run into such a folder is refused)"}}};
  const cli::Args args = cli::parse(argc, argv, spec);
  cli::refuse_with(args, spec, "--overwrite", {"--resume"},
                   "a resumed run keeps the series up to the snapshot it starts from");
  try {
    sph::Case c = sph::read_case(args.case_file);
    if (args.options.count("--t-end")) {
      const std::string &v = args.options.at("--t-end");
      char *end = nullptr;
      const double t = std::strtod(v.c_str(), &end);
      if (v.empty() || *end != '\0' || !(t > 0) || !std::isfinite(t)) {
        std::fprintf(stderr, "sph-run: --t-end needs a time in seconds > 0, got '%s'\n", v.c_str());
        return 2;
      }
      c.t_end = t;
    }
    int threads = c.threads;
    if (args.options.count("--threads")) {
      const std::string &v = args.options.at("--threads");
      char *end = nullptr;
      const long n = std::strtol(v.c_str(), &end, 10);
      if (v.empty() || *end != '\0' || n < 1 || n > 4096) {
        std::fprintf(stderr, "sph-run: --threads needs a whole number >= 1, got '%s'\n", v.c_str());
        return 2;
      }
      threads = static_cast<int>(n);
    }
    if (threads > 0)
      omp_set_num_threads(threads);

    sph::RunOptions opt;
    opt.out_dir = args.out;
    opt.input = fs::path(args.out) / "particles.h5";
    opt.keep_earlier_series = args.flags.count("--overwrite") == 0;
    if (args.options.count("--resume")) {
      std::string r = args.options.at("--resume");
      opt.resume = true;
      if (r == "latest") {
        fs::path best;
        std::int64_t best_k = -1;
        if (fs::is_directory(args.out))
          for (auto &e : fs::directory_iterator(args.out))
            if (const auto k = sph::snapshot_index(e.path().filename().string());
                k && *k > best_k) {
              best_k = *k;
              best = e.path();
            }
        if (best.empty()) {
          std::fprintf(stderr, "sph-run: no snapshot to resume from in %s\n", args.out.c_str());
          return 1;
        }
        opt.input = best;
      } else {
        opt.input = r;
      }
    }
    if (!fs::exists(opt.input)) {
      std::fprintf(stderr, "sph-run: %s not found (run kcs-prep %s --out %s first)\n",
                   opt.input.c_str(), args.case_file.c_str(), args.out.c_str());
      return 1;
    }
    std::printf("sph-run %s: case %s (%dD), input %s, %d threads\n", SPH_VERSION, c.name.c_str(),
                c.dimension, opt.input.c_str(), omp_get_max_threads());
    std::fflush(stdout); // the snapshot a run continues from is on record even if it is killed
    const bool quiet = args.flags.count("--quiet") > 0;
    if (!quiet)
      opt.on_progress = [](const sph::Progress &p) {
        std::fprintf(stderr,
                     "\r  t = %9.5f / %.4g s  step %8lld  dt %.3e s  %.3g particle-steps/s  "
                     "ETA %s   ",
                     p.t, p.t_end, static_cast<long long>(p.step), p.dt, p.particle_steps_per_s,
                     cli::duration(p.eta_s).c_str());
      };
    opt.on_notice = [](const std::string &m) {
      std::printf("%s\n", m.c_str());
      std::fflush(stdout);
    };
    const sph::RunResult r = sph::run_case(c, opt);
    if (!quiet)
      std::fprintf(stderr, "\n");
    std::printf("done: t = %.6g s, %lld steps, %zu particles, wall %s, %.3g particle-steps/s\n",
                r.t, static_cast<long long>(r.steps), r.particles, cli::duration(r.wall_s).c_str(),
                r.particle_steps_per_s);
    if (r.droplets_reset > 0)
      std::printf("droplets: %llu times a particle with under %d fluid particles within its "
                  "support left the density band (numerics.blowup_density) and was set back to "
                  "rho0\n",
                  static_cast<unsigned long long>(r.droplets_reset),
                  sph::droplet_neighbours(c.dimension, c.h_over_dx));
    std::printf("output: %s/snapshots.xdmf (ParaView), %s/monitors.csv\n", args.out.c_str(),
                args.out.c_str());
    return 0;
  } catch (const sph::BlowUpError &e) {
    std::fprintf(stderr, "\nsph-run: %s\n", e.what());
    return 3;
  } catch (const std::exception &e) {
    std::fprintf(stderr, "\nsph-run: %s\n", e.what());
    return 1;
  }
}
