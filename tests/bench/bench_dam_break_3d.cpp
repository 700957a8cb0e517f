// Benchmark of the 3D dam break against an obstacle (cases/dam_break_3d_obstacle/case.toml,
// dx = 0.0085 m, about 130 k fluid particles plus the ghost walls), for 1 and 2 OpenMP threads:
//
//   BM_ForcePass      sph::continuity_momentum alone, on the state after one Solver::advance
//                     (grid, pair weights and density gradient set): force-pass pairs/s.
//   BM_ForcePassGather/threads:T/culling:C  the same with the gathering scheme forced (C = 0: the
//                     row-filtered pack; 1: the blocks in reach), to see where culling pays.
//   BM_Step           full Solver::advance steps: time per step, particle-steps/s, pairs/s.
//   BM_Pass/<name>    the other passes of a step alone, for the time breakdown.
//   BM_DamBreak/t:0.04  one run from the lattice fill (geom::fill_box_scene) to t = 0.04 s.
//   BM_DamBreak/t:1.6   the whole case (t_end = 1.6 s, hours on a desktop CPU); registered only
//                     with SPH_BENCH_FULL=1 in the environment or --sph_full on the command line.
//
// Pairs are the fluid-particle pairs i-j within the kernel support (self pair included), as
// Solver::count_pairs() counts them, once per evaluation of continuity_momentum; they are counted
// outside the timed region. Memory per particle is per particle of the store (fluid + ghost):
// ParticleStore::bytes() plus the cell grid, and the process peak RSS (getrusage) as a check.
//
// Environment: SPH_BENCH_CASE overrides the case file; SPH_BENCH_FULL=1 adds the t = 1.6 s run.
#include <benchmark/benchmark.h>
#include <omp.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "geom/box_scene.hpp"
#include "sph/case.hpp"
#include "sph/cell_grid.hpp"
#include "sph/delta_sph.hpp"
#include "sph/particles.hpp"
#include "sph/solver.hpp"

namespace {

constexpr int D = 3;
using Solver = sph::Solver<D>;
using benchmark::Counter;

std::filesystem::path case_path() {
  if (const char *e = std::getenv("SPH_BENCH_CASE"); e && *e)
    return e;
  return std::filesystem::path(SPH_SOURCE_DIR) / "cases" / "dam_break_3d_obstacle" / "case.toml";
}

const sph::Case &the_case() {
  static const sph::Case c = sph::read_case(case_path());
  return c;
}

struct Scene {
  std::unique_ptr<Solver> solver;
  geom::FillReport fill;
};

/// Lattice fill of the case and a solver at t = 0; `gradient` overrides the case's
/// numerics.density_gradient when given.
Scene make_scene(std::optional<sph::DensityGradientUpdate> gradient = {}) {
  Scene s;
  sph::Case c = the_case();
  if (gradient)
    c.density_gradient = *gradient;
  sph::ParticleStore<D> ps = geom::fill_box_scene<D>(c, &s.fill);
  s.solver = std::make_unique<Solver>(c, std::move(ps));
  return s;
}

/// Bytes held by the cell grid (its own count of its tables and sort buffers).
template <int D> double grid_bytes(const sph::CellGrid<D> &grid, std::size_t) {
  return double(grid.bytes());
}

double peak_rss_bytes() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) * 1024.0; // Linux: kilobytes
}

/// Candidates of the fluid particles (the lengths of their neighbour rows), for the ratio of
/// pairs within the support to the pairs the cell-list gather looks at.
std::uint64_t count_candidates(const Solver &s) {
  const auto &grid = s.grid();
  const auto &kind = s.particles().kind;
  std::uint64_t total = 0;
  for (std::size_t c = 0; c < grid.cell_count(); ++c) {
    const sph::IndexRange cr = grid.cell(c);
    std::uint64_t fluid = 0;
    for (std::uint32_t i = cr.begin; i < cr.end; ++i)
      fluid += kind[i] == static_cast<std::uint8_t>(sph::Kind::fluid);
    if (fluid == 0)
      continue;
    sph::IndexRange rows[sph::CellGrid<D>::rows];
    const int nr = grid.neighbour_rows(c, rows);
    std::uint64_t len = 0;
    for (int r = 0; r < nr; ++r)
      len += rows[r].end - rows[r].begin;
    total += fluid * len;
  }
  return total;
}

/// Ghost particles with no fluid particle within the kernel support: ghost_pressure does a full
/// neighbour gather for them and finds nothing.
std::size_t count_idle_ghosts(const Solver &s) {
  const auto &grid = s.grid();
  const auto &ps = s.particles();
  const sph::Real s2 = s.kernel().support2;
  std::size_t idle = 0;
  for (std::size_t c = 0; c < grid.cell_count(); ++c) {
    const sph::IndexRange cr = grid.cell(c);
    if (cr.begin == cr.end)
      continue;
    sph::IndexRange rows[sph::CellGrid<D>::rows];
    const int nr = grid.neighbour_rows(c, rows);
    for (std::uint32_t i = cr.begin; i < cr.end; ++i) {
      if (ps.kind[i] != static_cast<std::uint8_t>(sph::Kind::ghost))
        continue;
      bool near = false;
      for (int r = 0; r < nr && !near; ++r)
        for (std::uint32_t j = rows[r].begin; j < rows[r].end && !near; ++j) {
          if (ps.kind[j] == static_cast<std::uint8_t>(sph::Kind::ghost))
            continue;
          sph::Real r2 = 0;
          for (int d = 0; d < D; ++d) {
            const sph::Real e = ps.pos[d][j] - ps.pos[d][i];
            r2 += e * e;
          }
          near = r2 < s2;
        }
      idle += !near;
    }
  }
  return idle;
}

void set_threads(benchmark::State &state) {
  omp_set_num_threads(static_cast<int>(state.range(0)));
}

/// Particle counts and memory per particle.
void memory_counters(benchmark::State &state, const Scene &s) {
  const Solver &solver = *s.solver;
  const double n = double(solver.particles().size());
  state.counters["fluid"] = double(s.fill.fluid);
  state.counters["ghost"] = double(s.fill.ghost);
  state.counters["mem_B/particle"] =
      (double(solver.particles().bytes()) + grid_bytes(solver.grid(), solver.particles().size())) /
      n;
  state.counters["peakRSS_B/particle"] = peak_rss_bytes() / n;
}

/// Large enough that the step is the stable one.
constexpr double no_limit = 1e30;

void BM_ForcePass(benchmark::State &state) {
  set_threads(state);
  Scene s = make_scene();
  Solver &solver = *s.solver;
  solver.advance(no_limit); // sets the grid, the pair weights, the density gradient, the surface
  const std::uint64_t pairs = solver.count_pairs();
  const std::uint64_t candidates = count_candidates(solver);
  const sph::PairWork work =
      sph::force_pass_work(solver.particles(), solver.grid(), solver.kernel());
  auto &ps = solver.particles();
  for (auto _ : state) {
    sph::RateBounds rb =
        sph::continuity_momentum(ps, solver.grid(), solver.kernel(), solver.physics());
    benchmark::DoNotOptimize(rb);
    benchmark::ClobberMemory();
  }
  const double it = double(state.iterations());
  state.counters["pairs/s"] = Counter(double(pairs) * it, Counter::kIsRate);
  state.counters["fluid/s"] = Counter(double(solver.fluid_count()) * it, Counter::kIsRate);
  state.counters["pairs/fluid"] = double(pairs) / double(solver.fluid_count());
  // Pairs within the support over the candidates of the 27 cells, and over the SIMD lanes the
  // pair loop evaluates (the blocks in reach).
  state.counters["in_support"] = double(pairs) / double(candidates);
  state.counters["lanes/pair"] = double(work.lanes) / double(pairs);
  state.counters["blocks_tested/fluid"] = double(work.blocks_tested) / double(solver.fluid_count());
  memory_counters(state, s);
}
BENCHMARK(BM_ForcePass)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

/// The force pass with the gathering scheme forced (culling 0: the row-filtered pack, 1: the
/// blocks in reach), whatever sph::block_culling_pays chooses for the case: measures where the
/// culling pays on this machine (its SIMD width sets the block size). The particles are
/// re-sorted by a copy of the solver's grid with the scheme set (Z-order within a cell or not).
void BM_ForcePassGather(benchmark::State &state) {
  set_threads(state);
  Scene s = make_scene();
  Solver &solver = *s.solver;
  solver.advance(no_limit);
  const std::uint64_t pairs = solver.count_pairs(); // the same cells either way
  sph::CellGrid<D> grid = solver.grid();
  grid.set_block_culling(state.range(1) != 0);
  auto &ps = solver.particles();
  grid.sort(ps);
  const sph::PairWork work = sph::force_pass_work(ps, grid, solver.kernel());
  for (auto _ : state) {
    sph::RateBounds rb = sph::continuity_momentum(ps, grid, solver.kernel(), solver.physics());
    benchmark::DoNotOptimize(rb);
    benchmark::ClobberMemory();
  }
  const double it = double(state.iterations());
  state.counters["pairs/s"] = Counter(double(pairs) * it, Counter::kIsRate);
  state.counters["lanes/pair"] = double(work.lanes) / double(pairs);
  state.counters["chosen"] = sph::block_culling_pays(D, the_case().h_over_dx) ? 1 : 0;
}
BENCHMARK(BM_ForcePassGather)
    ->ArgNames({"threads", "culling"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

void step(benchmark::State &state, std::optional<sph::DensityGradientUpdate> gradient) {
  set_threads(state);
  Scene s = make_scene(gradient);
  Solver &solver = *s.solver;
  solver.advance(no_limit); // first touch of the work fields, outside the timing
  const int evals = solver.evaluations_per_step();
  std::uint64_t pairs = 0;
  double sim_time = 0;
  try {
    for (auto _ : state) {
      state.PauseTiming();
      solver.refresh(); // the step's own refresh then finds the order unchanged
      pairs += solver.count_pairs() * std::uint64_t(evals);
      state.ResumeTiming();
      sim_time += solver.advance(no_limit);
    }
  } catch (const std::exception &e) {
    state.SkipWithError(e.what());
    return;
  }
  const double it = double(state.iterations());
  const double n = double(solver.particles().size());
  state.counters["particle_steps/s"] = Counter(n * it, Counter::kIsRate);
  state.counters["fluid_steps/s"] = Counter(double(solver.fluid_count()) * it, Counter::kIsRate);
  state.counters["pairs/s"] = Counter(double(pairs), Counter::kIsRate);
  state.counters["dt"] = sim_time / it;
  memory_counters(state, s);
}
void BM_Step(benchmark::State &state) {
  step(state, std::nullopt);
}
BENCHMARK(BM_Step)->ArgName("threads")->Arg(1)->Arg(2)->Iterations(4)->UseRealTime()->Unit(
    benchmark::kMillisecond);
// The same step with numerics.density_gradient = "step_start": Eq. 4's gradient pass only in
// RK4's first stage.
void BM_StepGradientAtStepStart(benchmark::State &state) {
  step(state, sph::DensityGradientUpdate::step_start);
}
BENCHMARK(BM_StepGradientAtStepStart)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->Iterations(4)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// The other passes of a step, alone, on the state after one step (as for BM_ForcePass).
enum class Pass { refresh, eos, ghost_pressure, density_gradient, free_surface };

void BM_Pass(benchmark::State &state, Pass pass) {
  set_threads(state);
  Scene s = make_scene();
  Solver &solver = *s.solver;
  solver.advance(no_limit);
  auto &ps = solver.particles();
  const auto &grid = solver.grid();
  const auto &kernel = solver.kernel();
  const auto &phy = solver.physics();
  if (pass == Pass::ghost_pressure) {
    const std::size_t ghosts = s.fill.ghost;
    state.counters["idle_ghosts"] = double(count_idle_ghosts(solver)) / double(ghosts);
  }
  // A case whose walls carry no tension runs no detection and has no flags: the pass alone
  // gets the field here, for its cost in a case that needs it.
  if (pass == Pass::free_surface)
    ps.surface.resize(ps.size());
  for (auto _ : state) {
    switch (pass) {
    case Pass::refresh: solver.refresh(); break;
    case Pass::eos: sph::equation_of_state(ps, phy); break;
    case Pass::ghost_pressure: sph::ghost_pressure(ps, grid, kernel, phy); break;
    case Pass::density_gradient: sph::density_gradient(ps, grid, kernel); break;
    case Pass::free_surface: sph::free_surface(ps, grid, kernel); break;
    }
    benchmark::ClobberMemory();
  }
  state.counters["particles/s"] =
      Counter(double(ps.size()) * double(state.iterations()), Counter::kIsRate);
}
#define SPH_PASS(name)                                                                             \
  BENCHMARK_CAPTURE(BM_Pass, name, Pass::name)                                                     \
      ->ArgName("threads")                                                                         \
      ->Arg(1)                                                                                     \
      ->Arg(2)                                                                                     \
      ->UseRealTime()                                                                              \
      ->Unit(benchmark::kMillisecond)
SPH_PASS(refresh);
SPH_PASS(eos);
SPH_PASS(ghost_pressure);
SPH_PASS(density_gradient);
SPH_PASS(free_surface);
#undef SPH_PASS

/// A run from the lattice fill to t_end; the pairs are counted every `sample` steps (outside the
/// timing) and stand for the steps up to the next count.
void BM_DamBreak(benchmark::State &state, double t_end, int sample) {
  set_threads(state);
  using clock = std::chrono::steady_clock;
  std::int64_t steps = 0;
  double pairs = 0, particle_steps = 0, wall = 0, paused = 0;
  std::size_t n = 0, fluid = 0;
  std::unique_ptr<Scene> kept;
  for (auto _ : state) {
    const auto t0 = clock::now();
    auto elapsed = [&] {
      return std::chrono::duration<double>(clock::now() - t0).count() - paused;
    };
    auto s = std::make_unique<Scene>(make_scene());
    Solver &solver = *s->solver;
    n = solver.particles().size();
    fluid = solver.fluid_count();
    const int evals = solver.evaluations_per_step();
    const double eps = 1e-12 * std::max(1.0, t_end);
    double last_report = 0, pairs_per_step = 0;
    try {
      while (solver.time() < t_end - eps) {
        if (steps % sample == 0) {
          state.PauseTiming();
          const auto p0 = clock::now();
          solver.refresh();
          pairs_per_step = double(solver.count_pairs()) * evals;
          paused += std::chrono::duration<double>(clock::now() - p0).count();
          state.ResumeTiming();
        }
        solver.advance(t_end - solver.time());
        ++steps;
        pairs += pairs_per_step;
        particle_steps += double(solver.particles().size());
        const double w = elapsed();
        if (w - last_report > 60) { // the long run: progress on stderr every minute
          last_report = w;
          const double eta = w / solver.time() * (t_end - solver.time());
          std::fprintf(stderr, "  t = %.4f s, step %lld, dt = %.3g s, wall %.0f s, eta %.0f s\n",
                       solver.time(), static_cast<long long>(steps), solver.last_dt(), w, eta);
        }
      }
    } catch (const std::exception &e) {
      state.SkipWithError(e.what());
      return;
    }
    wall = elapsed();    // without the pair counts, as the benchmark's own time
    kept = std::move(s); // freed outside the timing
  }
  state.counters["steps"] = double(steps);
  state.counters["wall_s"] = wall;
  state.counters["particles"] = double(n);
  state.counters["particle_steps/s"] = Counter(particle_steps, Counter::kIsRate);
  state.counters["fluid_steps/s"] = Counter(double(fluid) * double(steps), Counter::kIsRate);
  state.counters["pairs/s"] = Counter(pairs, Counter::kIsRate);
  if (kept)
    memory_counters(state, *kept);
}

std::string fmt_short(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// Registers the run to t_end for 1 and 2 threads (by name: BENCHMARK_CAPTURE would take
/// "t:0.04" as tokens, which clang-format respaces to "t : 0.04").
void register_dam_break(double t_end, int sample) {
  benchmark::RegisterBenchmark(
      ("BM_DamBreak/t:" + fmt_short(t_end)).c_str(),
      [t_end, sample](benchmark::State &st) { BM_DamBreak(st, t_end, sample); })
      ->ArgName("threads")
      ->Arg(1)
      ->Arg(2)
      ->Iterations(1)
      ->UseRealTime()
      ->Unit(benchmark::kSecond);
}

bool env_flag(const char *name) {
  const char *v = std::getenv(name);
  return v && *v && std::string_view(v) != "0";
}

} // namespace

int main(int argc, char **argv) {
  // --sph_full (ours) is taken out before Google Benchmark sees the arguments.
  bool full = env_flag("SPH_BENCH_FULL");
  std::vector<char *> args;
  for (int i = 0; i < argc; ++i) {
    if (i > 0 && std::string_view(argv[i]) == "--sph_full")
      full = true;
    else
      args.push_back(argv[i]);
  }
  int n = static_cast<int>(args.size());
  args.push_back(nullptr);
  benchmark::Initialize(&n, args.data());
  if (benchmark::ReportUnrecognizedArguments(n, args.data()))
    return 1;

  try {
    const sph::Case &c = the_case();
    geom::FillReport rep;
    const std::size_t total = geom::fill_box_scene<D>(c, &rep).size();
    benchmark::AddCustomContext("case", case_path().string());
    benchmark::AddCustomContext("particles", std::to_string(total) + " (fluid " +
                                                 std::to_string(rep.fluid) + ", ghost " +
                                                 std::to_string(rep.ghost) + ")");
    benchmark::AddCustomContext("dx, h, c0", std::to_string(c.dx) + " m, " + std::to_string(rep.h) +
                                                 " m, " + std::to_string(rep.c0) + " m/s");
    benchmark::AddCustomContext("omp_get_max_threads", std::to_string(omp_get_max_threads()));
    register_dam_break(0.04, 4);
    if (full)
      register_dam_break(c.t_end, 40);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "bench_dam_break_3d: %s\n", e.what());
    return 1;
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
