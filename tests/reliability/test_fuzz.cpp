// Fuzzing (issue 7): seeded, deterministic random mutations of real inputs fed to the readers.
//   - the case reader: sph::parse_case on every cases/**/*.toml after byte flips, truncations,
//     insertions of TOML tokens, duplicated, deleted and swapped lines, swapped values;
//   - the snapshot reader: sph::read_snapshot / read_snapshot_meta / read_snapshot_size /
//     xdmf_entry on files written by sph::write_snapshot after bit flips, truncations, zeroed or
//     copied ranges and overwritten words;
//   - the mesh loader: geom::read_mesh and geom::check_and_repair on a closed box written as
//     ASCII STL, binary STL, OBJ, ASCII PLY and binary PLY (both byte orders), after the same
//     byte mutations. It found assimp 5.2's PLY parser hanging on a header without end_header
//     and crashing on face indices out of range: libgeom now reads PLY itself and checks what
//     assimp returns (hull_io.cpp).
// The only exceptions allowed are the documented ones (sph::CaseError, sph::SnapshotError,
// geom::MeshError, each naming the file); any other exception is a failure, a crash fails the
// test executable, and an input that is accepted must satisfy what the reader promises (ranges of
// the case, finite positions, valid kinds, face indices in range).
// Budget: SPH_FUZZ_ITERATIONS (per reader; default 20000 cases, 5000 snapshots, 1000 meshes) and
// SPH_FUZZ_SECONDS (per reader; default none) bound the run, SPH_FUZZ_SEED picks the sequence
// (default 20261213). Iteration i uses its own generator seeded from (seed, i), so a failure is
// reproduced by its seed and iteration alone; the current input is kept in the folder printed at
// the start, which is left behind if the process crashes.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "geom/hull.hpp"
#include "helpers.hpp"
#include "sph/case.hpp"
#include "sph/snapshot.hpp"
#include "sph/solid_distance.hpp"

namespace {

namespace fs = std::filesystem;
using Rng = std::mt19937_64;

std::uint64_t env_u64(const char *name, std::uint64_t fallback) {
  const char *v = std::getenv(name);
  if (!v || !*v)
    return fallback;
  char *end = nullptr;
  const unsigned long long x = std::strtoull(v, &end, 10);
  return (end && *end == '\0') ? x : fallback;
}

struct Budget {
  std::uint64_t iterations;
  double seconds;
  std::uint64_t seed;
  std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now();

  explicit Budget(std::uint64_t default_iterations)
      : iterations(env_u64("SPH_FUZZ_ITERATIONS", default_iterations)),
        seconds(static_cast<double>(env_u64("SPH_FUZZ_SECONDS", 0))),
        seed(env_u64("SPH_FUZZ_SEED", 20261213)) {}
  bool more(std::uint64_t i) const {
    if (i >= iterations)
      return false;
    if (seconds <= 0)
      return true;
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() <
           seconds;
  }
  Rng rng(std::uint64_t i) const {
    std::seed_seq s{seed, i, std::uint64_t{0x5eed}};
    return Rng(s);
  }
};

std::size_t below(Rng &r, std::size_t n) { // uniform in [0, n); 0 if n == 0
  return n == 0 ? 0 : std::uniform_int_distribution<std::size_t>(0, n - 1)(r);
}

// ---- case files ------------------------------------------------------------------------------

const std::vector<std::string> toml_tokens{
    "[",
    "]",
    "[[",
    "]]",
    "=",
    "\"",
    "'",
    "\"\"\"",
    "'''",
    "#",
    "\n",
    ",",
    "{",
    "}",
    ".",
    " ",
    "\t",
    "\\",
    "\\u0000",
    "nan",
    "inf",
    "-inf",
    "+nan",
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-0",
    "-1",
    "3",
    "9223372036854775807",
    "-9223372036854775808",
    "18446744073709551616",
    "0x7f",
    "0b101",
    "1_000",
    "true",
    "false",
    "1979-05-27T07:32:00Z",
    "07:32:00",
    "[]",
    "[[]]",
    "{}",
    "\xff",
    "\xc3",
    "\xe2\x82",
    "[scene]",
    "[fluid]",
    "[geometry]",
    "[geometry.tank]",
    "[[geometry.fluid]]",
    "[[geometry.obstacle]]",
    "[numerics]",
    "[output]",
    "[post]",
    "[open_boundary]",
    "[[output.pressure_probe]]",
    "[[output.wave_gauge]]",
    "dimension = 3",
    "dimension = 2",
    "dx = 1e-300",
    "dx = 0",
    "t_end = 1e300",
    "min = [0, 0, 0]",
    "max = [1e300, 1e300, 1e300]",
    "name = \"x\"",
    "position = []",
    "= 1",
    "a.b.c = 1",
};

const std::vector<std::string> interesting_numbers{
    "0",
    "-0.0",
    "1",
    "-1",
    "2",
    "3",
    "1e-300",
    "-1e-300",
    "1e300",
    "4.9e-324",
    "nan",
    "inf",
    "-inf",
    "2147483648",
    "-2147483649",
    "9223372036854775807",
    "1.0000000000000002",
    "0.5",
};

std::vector<std::string> split_lines(const std::string &s) {
  std::vector<std::string> v;
  std::size_t at = 0;
  while (at <= s.size()) {
    const std::size_t nl = s.find('\n', at);
    if (nl == std::string::npos) {
      v.push_back(s.substr(at));
      break;
    }
    v.push_back(s.substr(at, nl - at));
    at = nl + 1;
  }
  return v;
}

std::string join_lines(const std::vector<std::string> &v) {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i)
    s += v[i] + (i + 1 < v.size() ? "\n" : "");
  return s;
}

std::string mutate_case(std::string s, Rng &r) {
  const int n = 1 + static_cast<int>(below(r, 4));
  for (int m = 0; m < n; ++m) {
    switch (below(r, 10)) {
    case 0: // flip a bit
      if (!s.empty())
        s[below(r, s.size())] ^= static_cast<char>(1u << below(r, 8));
      break;
    case 1: { // replace a byte by a syntax character or any byte
      if (s.empty())
        break;
      static const std::string syntax = "[]=\"'#\n.,{}-+e0 \t\\";
      s[below(r, s.size())] =
          below(r, 2) ? syntax[below(r, syntax.size())] : static_cast<char>(below(r, 256));
      break;
    }
    case 2: // truncate
      s.resize(below(r, s.size() + 1));
      break;
    case 3: // insert a token
      s.insert(below(r, s.size() + 1), toml_tokens[below(r, toml_tokens.size())]);
      break;
    case 4: { // duplicate a line (in place or elsewhere)
      auto v = split_lines(s);
      const std::string line = v[below(r, v.size())];
      v.insert(v.begin() + static_cast<std::ptrdiff_t>(below(r, v.size() + 1)), line);
      s = join_lines(v);
      break;
    }
    case 5: { // delete a line
      auto v = split_lines(s);
      v.erase(v.begin() + static_cast<std::ptrdiff_t>(below(r, v.size())));
      s = join_lines(v);
      break;
    }
    case 6: { // swap two lines
      auto v = split_lines(s);
      std::swap(v[below(r, v.size())], v[below(r, v.size())]);
      s = join_lines(v);
      break;
    }
    case 7: { // swap the values of two "key = value" lines
      auto v = split_lines(s);
      std::vector<std::size_t> kv;
      for (std::size_t i = 0; i < v.size(); ++i)
        if (v[i].find('=') != std::string::npos)
          kv.push_back(i);
      if (kv.size() < 2)
        break;
      const std::size_t a = kv[below(r, kv.size())], b = kv[below(r, kv.size())];
      const std::size_t ea = v[a].find('='), eb = v[b].find('=');
      const std::string va = v[a].substr(ea), vb = v[b].substr(eb);
      v[a] = v[a].substr(0, ea) + vb;
      v[b] = v[b].substr(0, eb) + va;
      s = join_lines(v);
      break;
    }
    case 8: { // a number replaced by an awkward one
      std::vector<std::size_t> starts;
      for (std::size_t i = 0; i < s.size(); ++i)
        if ((s[i] >= '0' && s[i] <= '9') &&
            (i == 0 || !std::isalnum(static_cast<unsigned char>(s[i - 1]))))
          starts.push_back(i);
      if (starts.empty())
        break;
      const std::size_t at = starts[below(r, starts.size())];
      std::size_t end = at;
      while (end < s.size() && (std::isalnum(static_cast<unsigned char>(s[end])) || s[end] == '.' ||
                                s[end] == '-' || s[end] == '+'))
        ++end;
      s.replace(at, end - at, interesting_numbers[below(r, interesting_numbers.size())]);
      break;
    }
    default: { // splice: a random range copied to another place
      if (s.empty())
        break;
      const std::size_t a = below(r, s.size()),
                        len = 1 + below(r, std::min<std::size_t>(64, s.size() - a));
      const std::string piece = s.substr(a, len);
      s.insert(below(r, s.size() + 1), piece);
      break;
    }
    }
  }
  return s;
}

/// What parse_case promises about a case it accepts.
::testing::AssertionResult valid_case(const sph::Case &c) {
  auto fail = [](const std::string &what) { return ::testing::AssertionFailure() << what; };
  if (c.dimension != 2 && c.dimension != 3)
    return fail("dimension " + std::to_string(c.dimension));
  if (!(std::isfinite(c.dx) && c.dx > 0))
    return fail("dx " + std::to_string(c.dx));
  if (!(std::isfinite(c.t_end) && c.t_end > 0))
    return fail("t_end");
  if (!(c.h_over_dx >= 1 && c.h_over_dx <= 3))
    return fail("h_over_dx");
  if (!(c.cfl >= 0 && c.cfl <= 3))
    return fail("cfl");
  if (!(std::isfinite(c.density) && c.density > 0))
    return fail("density");
  if (c.name.empty())
    return fail("empty name");
  for (double g : c.gravity)
    if (!std::isfinite(g))
      return fail("gravity");
  auto box_ok = [&](const sph::Vec3d &lo, const sph::Vec3d &hi) {
    for (int d = 0; d < c.dimension; ++d)
      if (!(std::isfinite(lo[d]) && std::isfinite(hi[d]) && lo[d] < hi[d]))
        return false;
    return true;
  };
  auto inside_tank = [&](const sph::Vec3d &lo, const sph::Vec3d &hi) {
    if (!c.tank)
      return true;
    for (int d = 0; d < c.dimension; ++d)
      if (lo[d] < c.tank->min[d] || hi[d] > c.tank->max[d])
        return false;
    return true;
  };
  if (c.tank && !box_ok(c.tank->min, c.tank->max))
    return fail("tank box");
  if (!c.tank && c.fluid.empty())
    return fail("no tank and no fluid");
  for (const auto &b : c.fluid)
    if (!box_ok(b.min, b.max) || !inside_tank(b.min, b.max))
      return fail("fluid block");
  for (const auto &o : c.obstacles)
    if (!box_ok(o.min, o.max) || !inside_tank(o.min, o.max))
      return fail("obstacle");
  if (c.open_boundary && c.tank &&
      !(c.open_boundary->inflow_length + c.open_boundary->outflow_length <
        c.tank->max[0] - c.tank->min[0]))
    return fail("open-boundary buffers overlap");
  return ::testing::AssertionSuccess();
}

std::vector<std::pair<fs::path, std::string>> case_seeds() {
  std::vector<std::pair<fs::path, std::string>> v;
  for (const auto &e : fs::recursive_directory_iterator(rel::source_dir / "cases"))
    if (e.is_regular_file() && e.path().extension() == ".toml")
      v.emplace_back(e.path(), rel::slurp(e.path()));
  std::sort(v.begin(), v.end());
  return v;
}

TEST(Fuzz, CaseReader) {
  const auto seeds = case_seeds();
  ASSERT_GE(seeds.size(), 5u) << "the cases/ folder should hold the scenes' case files";
  for (const auto &[file, text] : seeds) // every seed itself is a valid case
    EXPECT_NO_THROW(sph::parse_case(text, file)) << file;

  const Budget budget(20000);
  rel::TempDir tmp("", rel::fast_temp_base());
  const fs::path current = tmp / "current.toml";
  std::printf("[          ] seed %llu, current input in %s\n",
              static_cast<unsigned long long>(budget.seed), current.c_str());
  std::uint64_t i = 0, accepted = 0, rejected = 0, failures = 0;
  for (; budget.more(i) && failures < 5; ++i) {
    Rng r = budget.rng(i);
    const auto &[file, text] = seeds[below(r, seeds.size())];
    const std::string input = mutate_case(text, r);
    rel::spit(current, input);
    try {
      const sph::Case c = sph::parse_case(input, "fuzz.toml");
      ++accepted;
      const auto ok = valid_case(c);
      if (!ok) {
        ++failures;
        ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed << ", from " << file
                      << "): accepted a case that breaks the schema: " << ok.message()
                      << "\n--- input ---\n"
                      << input;
      }
      try {
        (void)sph::sound_speed(c);
      } catch (const sph::CaseError &) {
      }
    } catch (const sph::CaseError &e) {
      ++rejected;
      const std::string what = e.what();
      if (what.rfind("fuzz.toml", 0) != 0) {
        ++failures;
        ADD_FAILURE() << "iteration " << i
                      << ": the message does not start with the file: " << what;
      }
    } catch (const std::exception &e) {
      ++failures;
      ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed << ", from " << file
                    << "): undocumented exception: " << e.what() << "\n--- input ---\n"
                    << input;
    }
  }
  std::printf("[          ] %llu mutated cases: %llu accepted, %llu rejected with CaseError\n",
              static_cast<unsigned long long>(i), static_cast<unsigned long long>(accepted),
              static_cast<unsigned long long>(rejected));
  EXPECT_GT(rejected, 0u);
}

// ---- snapshots -------------------------------------------------------------------------------

template <int D> sph::ParticleStore<D> small_store(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<sph::Real> u(0, 1);
  sph::ParticleStore<D> ps;
  ps.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (int d = 0; d < D; ++d) {
      ps.pos[d][i] = u(rng);
      ps.vel[d][i] = u(rng) - 0.5f;
    }
    ps.rho[i] = 1000 + u(rng);
    ps.p[i] = 100 * u(rng);
    ps.mass[i] = 0.01f;
    ps.kind[i] = static_cast<std::uint8_t>(i % 2);
    ps.body[i] = 0;
    ps.id[i] = static_cast<std::uint32_t>(i);
  }
  return ps;
}

struct SnapSeed {
  int dimension;
  std::string bytes;
};

std::vector<SnapSeed> snapshot_seeds(const fs::path &dir) {
  std::vector<SnapSeed> v;
  sph::SnapshotMeta m;
  m.time = 0.25;
  m.step = 17;
  m.dx = 0.01;
  m.h = 0.013;
  m.c0 = 20;
  m.case_name = "fuzz";
  m.case_text = "[scene]\nname = \"fuzz\"\ndimension = 2\n";
  const fs::path f = dir / "seed.h5";
  sph::write_snapshot(f, small_store<2>(300, 1), m);
  v.push_back({2, rel::slurp(f)});
  sph::write_snapshot(f, small_store<2>(0, 2), m);
  v.push_back({2, rel::slurp(f)});
  m.case_text = std::string(3000, '#');
  sph::write_snapshot(f, small_store<3>(150, 3), m);
  v.push_back({3, rel::slurp(f)});
  return v;
}

void put_word(std::string &s, std::size_t at, std::uint64_t value, std::size_t bytes) {
  for (std::size_t k = 0; k < bytes && at + k < s.size(); ++k)
    s[at + k] = static_cast<char>((value >> (8 * k)) & 0xff);
}

std::string mutate_snapshot(std::string s, Rng &r) {
  const int n = 1 + static_cast<int>(below(r, 3));
  for (int m = 0; m < n && !s.empty(); ++m) {
    // Half of the mutations hit the first 4 KiB: the superblock and most object headers.
    const std::size_t span = below(r, 2) ? std::min<std::size_t>(4096, s.size()) : s.size();
    switch (below(r, 6)) {
    case 0: // flip 1-8 bits
      for (std::size_t k = 0, f = 1 + below(r, 8); k < f; ++k)
        s[below(r, span)] ^= static_cast<char>(1u << below(r, 8));
      break;
    case 1: // truncate
      s.resize(below(r, s.size()));
      break;
    case 2: { // zero, 0xff or random bytes over a range
      const std::size_t at = below(r, span), len = 1 + below(r, 32);
      const int how = static_cast<int>(below(r, 3));
      for (std::size_t k = at; k < std::min(s.size(), at + len); ++k)
        s[k] = how == 0 ? '\0' : how == 1 ? '\xff' : static_cast<char>(below(r, 256));
      break;
    }
    case 3: { // copy a block elsewhere
      const std::size_t a = below(r, s.size()), b = below(r, span), len = 1 + below(r, 256);
      const std::string piece = s.substr(a, len);
      for (std::size_t k = 0; k < piece.size() && b + k < s.size(); ++k)
        s[b + k] = piece[k];
      break;
    }
    case 4: { // an awkward little-endian word (lengths, addresses, dimensions)
      static const std::uint64_t words[] = {0,
                                            1,
                                            2,
                                            0x7f,
                                            0xff,
                                            0xffff,
                                            0x7fffffff,
                                            0xffffffff,
                                            0x100000000,
                                            0x7fffffffffffffff,
                                            ~std::uint64_t{0}};
      const std::size_t bytes = std::size_t{1} << below(r, 4); // 1, 2, 4 or 8
      std::uint64_t w = words[below(r, std::size(words))];
      if (below(r, 4) == 0)
        w = s.size() + below(r, 64) - 32;
      put_word(s, below(r, span), w, bytes);
      break;
    }
    default: { // a byte incremented or decremented (small changes of sizes and counts)
      const std::size_t at = below(r, span);
      s[at] = static_cast<char>(s[at] + (below(r, 2) ? 1 : -1));
      break;
    }
    }
  }
  return s;
}

template <int D>::testing::AssertionResult read_all(const fs::path &f, const fs::path &xdmf) {
  sph::ParticleStore<D> ps;
  sph::SnapshotMeta m;
  sph::read_snapshot(f, ps, m);
  const std::size_t n = ps.size();
  for (int d = 0; d < D; ++d)
    if (ps.pos[d].size() != n || ps.vel[d].size() != n)
      return ::testing::AssertionFailure() << "field lengths differ";
  if (ps.mass.size() != n || ps.kind.size() != n || ps.body.size() != n || ps.id.size() != n ||
      ps.p.size() != n)
    return ::testing::AssertionFailure() << "field lengths differ";
  for (int d = 0; d < D; ++d)
    for (sph::Real x : ps.pos[d])
      if (!std::isfinite(x))
        return ::testing::AssertionFailure() << "accepted a non-finite position";
  for (auto k : ps.kind)
    if (k > static_cast<std::uint8_t>(sph::Kind::side))
      return ::testing::AssertionFailure() << "accepted kind " << int(k);
  if (m.dimension != D)
    return ::testing::AssertionFailure() << "dimension " << m.dimension;
  if (sph::read_snapshot_size(f) != n)
    return ::testing::AssertionFailure() << "read_snapshot_size differs";
  if (sph::xdmf_entry(f, xdmf).n != n)
    return ::testing::AssertionFailure() << "xdmf_entry differs";
  return ::testing::AssertionSuccess();
}

TEST(Fuzz, SnapshotReader) {
  rel::TempDir tmp("", rel::fast_temp_base());
  const auto seeds = snapshot_seeds(tmp.path());
  const fs::path current = tmp / "current.h5";
  for (const auto &s : seeds) { // every seed itself reads back
    rel::spit(current, s.bytes);
    EXPECT_TRUE(s.dimension == 2 ? read_all<2>(current, tmp / "x.xdmf")
                                 : read_all<3>(current, tmp / "x.xdmf"));
  }
  const Budget budget(5000);
  std::printf("[          ] seed %llu, current input in %s\n",
              static_cast<unsigned long long>(budget.seed), current.c_str());
  std::uint64_t i = 0, accepted = 0, rejected = 0, failures = 0;
  for (; budget.more(i) && failures < 5; ++i) {
    Rng r = budget.rng(i);
    const SnapSeed &seed = seeds[below(r, seeds.size())];
    const std::string input = mutate_snapshot(seed.bytes, r);
    rel::spit(current, input);
    auto undocumented = [&](const std::string &what) {
      ++failures;
      ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed
                    << "): undocumented exception: " << what;
    };
    try {
      try {
        (void)sph::read_snapshot_meta(current);
      } catch (const sph::SnapshotError &) {
      }
      try {
        (void)sph::read_snapshot_size(current);
      } catch (const sph::SnapshotError &) {
      }
      // The reader of the seed's dimension, then the other one (which must refuse it).
      const auto ok = seed.dimension == 2 ? read_all<2>(current, tmp / "x.xdmf")
                                          : read_all<3>(current, tmp / "x.xdmf");
      ++accepted;
      if (!ok) {
        ++failures;
        ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed
                      << "): accepted a broken snapshot: " << ok.message();
      }
    } catch (const sph::SnapshotError &e) {
      ++rejected;
      if (e.file() != current) {
        ++failures;
        ADD_FAILURE() << "iteration " << i << ": the error names " << e.file();
      }
    } catch (const std::exception &e) {
      undocumented(e.what());
    }
    try {
      sph::ParticleStore<3> p3;
      sph::ParticleStore<2> p2;
      sph::SnapshotMeta m;
      if (seed.dimension == 2)
        sph::read_snapshot(current, p3, m);
      else
        sph::read_snapshot(current, p2, m);
      ++failures;
      ADD_FAILURE() << "iteration " << i << ": a " << seed.dimension
                    << "-D snapshot was read as the other dimension";
    } catch (const sph::SnapshotError &) {
    } catch (const std::exception &e) {
      undocumented(e.what());
    }
  }
  std::printf("[          ] %llu mutated snapshots: %llu read (the damage hit data only), %llu "
              "rejected with SnapshotError\n",
              static_cast<unsigned long long>(i), static_cast<unsigned long long>(accepted),
              static_cast<unsigned long long>(rejected));
  EXPECT_GT(rejected, 0u);
}

// The hull's signed distance field (sph/solid_distance.hpp), which sph-run reads from the run
// folder: the same mutations as snapshots.
TEST(Fuzz, SolidDistanceReader) {
  rel::TempDir tmp("", rel::fast_temp_base());
  const fs::path current = tmp / "hull_distance.h5";
  sph::SolidDistance f;
  f.origin = {1.78, 0.02, -0.54};
  f.spacing = 0.04;
  f.n = {17, 6, 9};
  f.body = 2;
  f.exact_within = 0.16;
  for (std::int64_t k = 0; k < f.n[0] * f.n[1] * f.n[2]; ++k)
    f.phi.push_back(float(k % 37) * 0.01f - 0.2f);
  sph::write_solid_distance(current, f);
  const std::string seed = rel::slurp(current);
  ASSERT_EQ(sph::read_solid_distance(current).phi, f.phi);
  const Budget budget(2000);
  std::printf("[          ] seed %llu, current input in %s\n",
              static_cast<unsigned long long>(budget.seed), current.c_str());
  std::uint64_t i = 0, accepted = 0, rejected = 0, failures = 0;
  for (; budget.more(i) && failures < 5; ++i) {
    Rng r = budget.rng(i);
    rel::spit(current, mutate_snapshot(seed, r));
    try {
      const sph::SolidDistance g = sph::read_solid_distance(current);
      ++accepted;
      bool ok = g.spacing > 0 && g.n[0] >= 2 && g.n[1] >= 2 && g.n[2] >= 2 &&
                g.phi.size() == std::size_t(g.n[0] * g.n[1] * g.n[2]);
      for (float v : g.phi)
        ok = ok && std::isfinite(v);
      if (!ok) {
        ++failures;
        ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed
                      << "): accepted a broken distance field";
      }
    } catch (const sph::SnapshotError &e) {
      ++rejected;
      if (e.file() != current) {
        ++failures;
        ADD_FAILURE() << "iteration " << i << ": the error names " << e.file();
      }
    } catch (const std::exception &e) {
      ++failures;
      ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed
                    << "): undocumented exception: " << e.what();
    }
  }
  std::printf("[          ] %llu mutated distance fields: %llu read, %llu rejected with "
              "SnapshotError\n",
              static_cast<unsigned long long>(i), static_cast<unsigned long long>(accepted),
              static_cast<unsigned long long>(rejected));
  EXPECT_GT(rejected, 0u);
}

// ---- meshes ----------------------------------------------------------------------------------

struct MeshSeed {
  std::string ext, bytes;
};

std::vector<MeshSeed> mesh_seeds() {
  // A closed unit box: 8 vertices, 12 outward triangles.
  const double v[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                          {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  const int f[12][3] = {{0, 2, 1}, {0, 3, 2}, {4, 5, 6}, {4, 6, 7}, {0, 1, 5}, {0, 5, 4},
                        {1, 2, 6}, {1, 6, 5}, {2, 3, 7}, {2, 7, 6}, {3, 0, 4}, {3, 4, 7}};
  std::vector<MeshSeed> out;
  std::ostringstream stl, obj, ply;
  stl << "solid box\n";
  for (const auto &t : f) {
    stl << " facet normal 0 0 0\n  outer loop\n";
    for (int k : t)
      stl << "   vertex " << v[k][0] << " " << v[k][1] << " " << v[k][2] << "\n";
    stl << "  endloop\n endfacet\n";
  }
  stl << "endsolid box\n";
  out.push_back({".stl", stl.str()});
  std::string bin(80, ' ');
  auto put32 = [&](std::uint32_t x) { bin.append(reinterpret_cast<const char *>(&x), 4); };
  auto putf = [&](float x) { bin.append(reinterpret_cast<const char *>(&x), 4); };
  put32(12);
  for (const auto &t : f) {
    for (int k = 0; k < 3; ++k)
      putf(0);
    for (int k : t)
      for (int d = 0; d < 3; ++d)
        putf(static_cast<float>(v[k][d]));
    bin.append(2, '\0');
  }
  out.push_back({".stl", bin});
  for (const auto &p : v)
    obj << "v " << p[0] << " " << p[1] << " " << p[2] << "\n";
  for (const auto &t : f)
    obj << "f " << t[0] + 1 << " " << t[1] + 1 << " " << t[2] + 1 << "\n";
  out.push_back({".obj", obj.str()});
  ply << "ply\nformat ascii 1.0\nelement vertex 8\nproperty float x\nproperty float y\n"
         "property float z\nelement face 12\nproperty list uchar int vertex_indices\n"
         "end_header\n";
  for (const auto &p : v)
    ply << p[0] << " " << p[1] << " " << p[2] << "\n";
  for (const auto &t : f)
    ply << "3 " << t[0] << " " << t[1] << " " << t[2] << "\n";
  out.push_back({".ply", ply.str()});
  // Binary PLY, both byte orders: float coordinates, uchar counts, int indices.
  for (const bool big : {false, true}) {
    std::string b = std::string("ply\nformat ") +
                    (big ? "binary_big_endian" : "binary_little_endian") +
                    " 1.0\nelement vertex 8\nproperty float x\nproperty float y\nproperty float z\n"
                    "element face 12\nproperty list uchar int vertex_indices\nend_header\n";
    auto put = [&](const void *x, std::size_t n) {
      std::string w(static_cast<const char *>(x), n);
      if (big)
        std::reverse(w.begin(), w.end());
      b += w;
    };
    for (const auto &p : v)
      for (int d = 0; d < 3; ++d) {
        const float x = static_cast<float>(p[d]);
        put(&x, 4);
      }
    for (const auto &t : f) {
      b += '\3';
      for (int k : t) {
        const std::int32_t x = k;
        put(&x, 4);
      }
    }
    out.push_back({".ply", b});
  }
  return out;
}

TEST(Fuzz, MeshLoader) {
  rel::TempDir tmp("", rel::fast_temp_base());
  const auto seeds = mesh_seeds();
  for (const auto &s : seeds) { // every seed is a closed box of volume 1
    const fs::path f = tmp / ("seed" + s.ext);
    rel::spit(f, s.bytes);
    geom::MeshCheck rep;
    const geom::TriMesh m = geom::check_and_repair(geom::read_mesh(f, 1.0), {}, f.string(), &rep);
    EXPECT_EQ(m.faces.size(), 12u) << s.ext;
    EXPECT_NEAR(rep.volume, 1.0, 1e-9) << s.ext;
  }
  const Budget budget(1000);
  std::printf("[          ] seed %llu, current input in %s\n",
              static_cast<unsigned long long>(budget.seed), tmp.path().c_str());
  std::uint64_t i = 0, accepted = 0, rejected = 0, failures = 0;
  for (; budget.more(i) && failures < 5; ++i) {
    Rng r = budget.rng(i);
    const MeshSeed &seed = seeds[below(r, seeds.size())];
    const bool text = seed.bytes.find('\0') == std::string::npos; // binary STL and PLY hold NULs
    const std::string input =
        text && below(r, 2) ? mutate_case(seed.bytes, r) : mutate_snapshot(seed.bytes, r);
    const fs::path current = tmp / ("current" + seed.ext);
    rel::spit(current, input);
    try {
      geom::MeshCheck rep;
      const geom::TriMesh m =
          geom::check_and_repair(geom::read_mesh(current, 1.0), {}, current.string(), &rep);
      ++accepted;
      for (const auto &t : m.faces)
        for (auto k : t)
          if (k >= m.vertices.size()) {
            ++failures;
            ADD_FAILURE() << "iteration " << i << ": face index " << k << " of "
                          << m.vertices.size() << " vertices";
          }
    } catch (const geom::MeshError &e) {
      ++rejected;
      const std::string what = e.what();
      if (what.rfind(current.string() + ": ", 0) != 0) {
        ++failures;
        ADD_FAILURE() << "iteration " << i
                      << ": the message does not start with the file: " << what;
      }
    } catch (const std::exception &e) {
      ++failures;
      ADD_FAILURE() << "iteration " << i << " (seed " << budget.seed << ", " << seed.ext
                    << "): undocumented exception: " << e.what();
    }
  }
  std::printf("[          ] %llu mutated meshes: %llu accepted, %llu rejected with MeshError\n",
              static_cast<unsigned long long>(i), static_cast<unsigned long long>(accepted),
              static_cast<unsigned long long>(rejected));
  EXPECT_GT(rejected, 0u);
}

} // namespace
