// Open boundaries (issue 5, paper Section 2.3): the ramp, the buffers' bookkeeping, mass
// conservation through them, removal of particles that leave the tank, and a restart that
// continues bit for bit with particles coming and going.
#include "sph/open_boundary.hpp"

#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "geom/box_scene.hpp"
#include "sph/case.hpp"
#include "sph/run.hpp"
#include "sph/snapshot.hpp"
#include "sph/solver.hpp"

namespace {

namespace fs = std::filesystem;
using sph::Kind;
using sph::ParticleStore;

struct TempDir {
  fs::path dir;
  TempDir() {
    dir = fs::temp_directory_path() /
          ("sph_ob_" + std::to_string(::getpid()) + "_" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir);
    fs::create_directories(dir);
  }
  ~TempDir() { fs::remove_all(dir); }
};

struct OneThread {
  int before = omp_get_max_threads();
  OneThread() { omp_set_num_threads(1); }
  ~OneThread() { omp_set_num_threads(before); }
};

// A 1 m long, 0.3 m deep stream at 1 m/s, dx = 0.025 m.
sph::Case stream_case(double t_end, double ramp = 0.2, double snapshot_interval = 0.0) {
  std::ostringstream os;
  os << "[scene]\nname = \"ob_stream\"\ndimension = 2\n"
     << "[fluid]\ngravity = [0.0, -9.81]\nexpected_velocity = 1.0\nexpected_depth = 0.3\n"
     << "[geometry]\ndx = 0.025\n"
     << "[geometry.tank]\nmin = [0.0, 0.0]\nmax = [1.0, 0.6]\nslip = \"free-slip\"\n"
     << "[[geometry.fluid]]\nmin = [0.0, 0.0]\nmax = [1.0, 0.3]\n"
     << "[open_boundary]\nvelocity = 1.0\nramp_time = " << ramp
     << "\ninflow_length = 0.1\noutflow_length = 0.1\nwater_level = 0.3\n"
     << "[numerics]\nt_end = " << t_end << "\n"
     << "[output]\nsnapshot_interval = " << snapshot_interval << "\nmonitor_interval = 0.02\n";
  return sph::parse_case(os.str(), "ob_stream.toml");
}

double fluid_mass(const ParticleStore<2> &ps) {
  double m = 0;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.kind_of(i) == Kind::fluid)
      m += ps.mass[i];
  return m;
}

TEST(OpenBoundary, RampIsSmoothAndReachesTheStream) {
  const sph::Case c = stream_case(1.0, 0.5);
  const ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  const sph::OpenBoundary<2> ob(c, ps, {});
  EXPECT_EQ(ob.stream_velocity(0.0), 0.0);
  EXPECT_DOUBLE_EQ(ob.stream_velocity(0.25), 0.5);
  EXPECT_EQ(ob.stream_velocity(0.5), 1.0);
  EXPECT_EQ(ob.stream_velocity(2.0), 1.0);
  EXPECT_EQ(ob.stream_acceleration(0.6), 0.0);
  // dU/dt integrates to U (midpoint rule over the ramp) and starts and ends at 0.
  double u = 0;
  const int n = 1000;
  for (int k = 0; k < n; ++k)
    u += ob.stream_acceleration((k + 0.5) * 0.5 / n) * 0.5 / n;
  EXPECT_NEAR(u, 1.0, 1e-6);
  EXPECT_NEAR(ob.stream_acceleration(1e-9), 0.0, 1e-6);
}

TEST(OpenBoundary, SceneWithoutOpenBoundaryRunsNone) {
  sph::Case c = stream_case(0.1);
  c.open_boundary.reset();
  sph::Solver<2> s(c, geom::fill_box_scene<2>(c, nullptr));
  EXPECT_FALSE(s.features().open_boundary);
  EXPECT_EQ(s.open_boundary(), nullptr);
  EXPECT_EQ(s.counters().count("mass_in"), 0u);
  EXPECT_TRUE(s.features().splash_removal); // an open-topped closed tank removes splashes
}

TEST(OpenBoundary, BuffersMarkedByTheFill) {
  const sph::Case c = stream_case(0.1);
  geom::FillReport rep;
  const ParticleStore<2> ps = geom::fill_box_scene<2>(c, &rep);
  // 4 layers of 12 sites in each 0.1 m buffer; no wall on the x faces.
  EXPECT_EQ(rep.inflow, 48u);
  EXPECT_EQ(rep.outflow, 48u);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    EXPECT_GE(ps.pos[0][i], 0.0f);
    EXPECT_LE(ps.pos[0][i], 1.0f);
    if (ps.kind_of(i) == Kind::inflow) {
      EXPECT_LT(ps.pos[0][i], 0.1f);
    }
    if (ps.kind_of(i) == Kind::outflow) {
      EXPECT_GT(ps.pos[0][i], 0.9f);
    }
  }
}

TEST(OpenBoundary, MassBalancesThroughTheBuffers) {
  const sph::Case c = stream_case(0.6);
  sph::Solver<2> s(c, geom::fill_box_scene<2>(c, nullptr));
  const double m0 = fluid_mass(s.particles());
  const std::size_t cap = s.particles().rho.capacity();
  int changes = 0;
  std::size_t last_n = s.particles().size();
  while (s.time() < 0.6) {
    s.advance(0.6 - s.time());
    changes += s.particles().size() != last_n;
    last_n = s.particles().size();
  }
  const sph::OpenBoundaryTotals &t = s.open_boundary()->totals();
  EXPECT_GT(t.spawned, 0u);
  EXPECT_GT(t.removed, 0u);
  EXPECT_GT(changes, 0);
  EXPECT_GT(t.mass_in, 0.0);
  // Inside = initial + in - out - lost, to float round-off of the sums.
  EXPECT_NEAR(fluid_mass(s.particles()), m0 + t.mass_in - t.mass_out - t.mass_lost, 1e-9 * m0);
  EXPECT_EQ(t.lost, 0u);
  // The pool: particles came and went without the store reallocating.
  EXPECT_EQ(s.particles().rho.capacity(), cap);
  // The inflow buffer always spans its whole zone: its particles lie within [x_in0 - dx/2, x_in1).
  double lo = 1e9, hi = -1e9;
  for (std::size_t i = 0; i < s.particles().size(); ++i)
    if (s.particles().kind_of(i) == Kind::inflow) {
      lo = std::min(lo, double(s.particles().pos[0][i]));
      hi = std::max(hi, double(s.particles().pos[0][i]));
    }
  EXPECT_GE(lo, -0.0125 - 1e-6);
  EXPECT_LT(lo, 0.0125 + 1e-6);
  EXPECT_GE(hi, 0.1 - 0.025);
  EXPECT_LT(hi, 0.1);
}

TEST(OpenBoundary, ParticleOverTheWallIsRemovedAndCounted) {
  const sph::Case c = stream_case(0.1);
  ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
  // A splash: one fluid particle flying outside the tank beyond the floor's walls.
  const std::size_t i = ps.add({0.5f, -0.3f}, Kind::fluid, 1000.0f, 0.0f, 0.625f);
  ps.id[i] = 999999;
  sph::Solver<2> s(c, std::move(ps));
  const sph::OpenBoundaryTotals &t = s.open_boundary()->totals();
  EXPECT_EQ(t.lost, 1u);
  EXPECT_FLOAT_EQ(float(t.mass_lost), 0.625f);
  for (std::size_t k = 0; k < s.particles().size(); ++k)
    EXPECT_NE(s.particles().id[k], 999999u);
}

// The pressure outlet: fluid entering the outflow zone takes the density of the hydrostatic
// pressure below the outflow's level at its depth, the still-water level by default, or
// open_boundary.outflow_level (a free outfall) where the case sets one.
TEST(OpenBoundary, OutletDensityBelowTheOutflowLevel) {
  for (const double level : {-1.0, 0.1}) { // -1: not set (the still-water level, 0.3 m)
    sph::Case c = stream_case(0.1);
    if (level > 0)
      c.open_boundary->outflow_level = level;
    const double z_level = level > 0 ? level : 0.3;
    ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
    sph::OpenBoundary<2> ob(c, ps, {});
    std::uint32_t id = 900000;
    for (const float z : {0.05f, 0.2f}) {
      const std::size_t i = ps.add({0.95f, z}, Kind::fluid, 1010.0f, 0.0f, 0.625f);
      ps.id[i] = id++;
    }
    ob.apply(ps, 0.0);
    const double c0 = sph::sound_speed(c);
    int found = 0;
    for (std::size_t i = 0; i < ps.size(); ++i) {
      if (ps.id[i] < 900000u)
        continue;
      ++found;
      EXPECT_EQ(ps.kind_of(i), Kind::outflow);
      const double z = ps.pos[1][i];
      const double p = std::max(0.0, 1000.0 * 9.81 * (z_level - z));
      EXPECT_NEAR(ps.rho[i], 1000.0 + p / (c0 * c0), 1e-4) << "level " << z_level << ", z " << z;
    }
    EXPECT_EQ(found, 2);
  }
}

// The characteristic inflow (open_boundary.inflow = "characteristic"): the level is the fluid's
// volume in the slab of one inflow length behind the inflow over its plan area, minus the still
// depth; the buffer then moves at u_c (H + eta) / H with u_c = U + 2 sqrt(g H) - 2 sqrt(g (H +
// eta)) and carries the hydrostatic pressure below the still level + eta. At rest the level
// reads 0 and the buffer moves at U, as the fixed inflow's.
TEST(OpenBoundary, CharacteristicInflowFollowsTheLevelBehindIt) {
  const double H = 0.3, U = 1.0, g = 9.81;
  for (const double eta : {0.0, 0.03, -0.02}) {
    for (const bool characteristic : {false, true}) {
      sph::Case c = stream_case(1.0);
      if (characteristic)
        c.open_boundary->inflow = sph::OpenBoundarySpec::Inflow::characteristic;
      ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
      sph::OpenBoundary<2> ob(c, ps, {});
      // Raise the level in the slab [0.1, 0.2] m by eta: the same mass in the volume of a
      // column H + eta deep (the lattice's cells lie wholly inside or outside the slab).
      int in_slab = 0;
      for (std::size_t i = 0; i < ps.size(); ++i)
        if (ps.kind_of(i) == Kind::fluid && ps.pos[0][i] > 0.1f && ps.pos[0][i] < 0.2f) {
          ps.rho[i] = float(ps.rho[i] * H / (H + eta));
          ++in_slab;
        }
      ASSERT_EQ(in_slab, 4 * 12);
      ob.apply(ps, 0.5); // after the ramp; a first call takes the level in full
      const double c0 = sph::sound_speed(c);
      const double level = characteristic ? eta : 0.0;
      const double u_c = U + 2 * std::sqrt(g * H) - 2 * std::sqrt(g * (H + eta));
      const double u_b = characteristic ? u_c * (H + eta) / H : U;
      EXPECT_NEAR(ob.inflow_level(), level, 2e-5) << "eta " << eta;
      int buffer = 0;
      for (std::size_t i = 0; i < ps.size(); ++i) {
        if (ps.kind_of(i) != Kind::inflow)
          continue;
        ++buffer;
        EXPECT_NEAR(ps.vel[0][i], u_b, 1e-5) << "eta " << eta;
        const double p = std::max(0.0, 1000.0 * 9.81 * (H + level - ps.pos[1][i]));
        EXPECT_NEAR(ps.rho[i], 1000.0 + p / (c0 * c0), 1e-4) << "eta " << eta;
      }
      EXPECT_GT(buffer, 0);
      // A wave of elevation leaving upstream carries a velocity deficit (linear theory:
      // u - U = -eta (sqrt(g H) - U) / H - 3/4 sqrt(g H) (eta / H)^2 to second order in eta / H,
      // 0.1 and -0.067 here).
      if (characteristic && eta != 0) {
        const double c_wave = std::sqrt(g * H), linear = -eta * (c_wave - U) / H;
        EXPECT_LT((u_b - U) * eta, 0.0);
        EXPECT_NEAR(u_b - U, linear - 0.75 * c_wave * (eta / H) * (eta / H),
                    0.05 * std::abs(linear))
            << "eta " << eta;
      }
    }
  }
}

// The level is read from every water particle's share in the slab, the buffer's last layer
// included: carried part of a spacing downstream (as by the stream between two conversions), the
// still water still reads level 0.
TEST(OpenBoundary, CharacteristicInflowLevelIsZeroForShiftedStillWater) {
  for (const double shift : {0.3, 0.5, 0.8}) {
    sph::Case c = stream_case(1.0);
    c.open_boundary->inflow = sph::OpenBoundarySpec::Inflow::characteristic;
    ParticleStore<2> ps = geom::fill_box_scene<2>(c, nullptr);
    sph::OpenBoundary<2> ob(c, ps, {});
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (ps.kind_of(i) != Kind::ghost)
        ps.pos[0][i] += float(shift * c.dx);
    ob.apply(ps, 0.5);
    EXPECT_NEAR(ob.inflow_level(), 0.0, 2e-5) << "shifted by " << shift << " dx";
  }
}

// Above an open top the side walls end: a particle beyond a side wall's inner face there has
// gone over the wall (onto its top or out of the tank) and has left; in the wall layers below the
// top it is the wall guard's (Solver::guard_walls); beyond the open x faces the buffers' ends and
// beyond the symmetry plane half a spacing hold above the top as below it.
TEST(TankExit, OverTheTopOfASideWallIsOutside) {
  std::ostringstream os;
  os << "[scene]\nname = \"exit3d\"\ndimension = 3\n"
     << "[fluid]\ngravity = [0.0, 0.0, -9.81]\nexpected_velocity = 1.0\nexpected_depth = 0.3\n"
     << "[geometry]\ndx = 0.025\n"
     << "[geometry.tank]\nmin = [0.0, 0.0, -0.3]\nmax = [1.0, 0.5, 0.2]\nopen_top = true\n"
     << "symmetry_min_y = true\nslip = \"free-slip\"\n"
     << "[[geometry.fluid]]\nmin = [0.0, 0.0, -0.3]\nmax = [1.0, 0.5, 0.0]\n"
     << "[open_boundary]\nvelocity = 1.0\nramp_time = 0.2\ninflow_length = 0.1\n"
     << "outflow_length = 0.1\nwater_level = 0.0\n"
     << "[numerics]\nt_end = 0.1\n";
  const sph::Case c = sph::parse_case(os.str(), "exit3d.toml");
  const sph::TankExit<3> exit(c);
  ParticleStore<3> ps;
  auto out = [&](float x, float y, float z) {
    const std::size_t i = ps.add({x, y, z}, Kind::fluid, 1000.0f, 0.0f, 1.0f);
    return exit.outside(ps, i);
  };
  EXPECT_FALSE(out(0.5f, 0.48f, 0.25f));   // above the top, inside the walls
  EXPECT_TRUE(out(0.5f, 0.52f, 0.25f));    // above the top, over the side wall
  EXPECT_FALSE(out(0.5f, 0.52f, 0.1f));    // in the side wall's layers below the top
  EXPECT_TRUE(out(0.5f, 0.62f, 0.1f));     // beyond the side wall's layers (0.1 m)
  EXPECT_FALSE(out(-0.05f, 0.2f, 0.25f));  // above the top, upstream of the open x face
  EXPECT_FALSE(out(0.5f, -0.005f, 0.25f)); // above the top, within dx/2 of the symmetry plane
  EXPECT_TRUE(out(0.5f, -0.02f, 0.25f));   // beyond it
}

template <int D = 2> void expect_same_snapshot(const fs::path &a, const fs::path &b) {
  ParticleStore<D> pa, pb;
  sph::SnapshotMeta ma, mb;
  sph::read_snapshot(a, pa, ma);
  sph::read_snapshot(b, pb, mb);
  EXPECT_EQ(ma.time, mb.time);
  EXPECT_EQ(ma.step, mb.step);
  EXPECT_EQ(ma.counters, mb.counters);
  ASSERT_EQ(pa.size(), pb.size());
  for (int d = 0; d < D; ++d) {
    EXPECT_EQ(pa.pos[d], pb.pos[d]);
    EXPECT_EQ(pa.vel[d], pb.vel[d]);
  }
  EXPECT_EQ(pa.rho, pb.rho);
  EXPECT_EQ(pa.p, pb.p);
  EXPECT_EQ(pa.mass, pb.mass);
  EXPECT_EQ(pa.kind, pb.kind);
  EXPECT_EQ(pa.id, pb.id);
}

// Runs `full` from its fill in one go into dir/one, and as `half` then `full` resumed from
// half's last snapshot into dir/two; returns the steps of the one run and of the two halves.
template <int D>
std::pair<std::int64_t, std::int64_t>
run_whole_and_resumed(const sph::Case &full, const sph::Case &half, const fs::path &dir) {
  const fs::path init = dir / "particles.h5";
  sph::SnapshotMeta m;
  m.dx = full.dx;
  m.h = full.h_over_dx * full.dx;
  m.c0 = sph::sound_speed(full);
  m.case_text = full.source_text;
  sph::write_snapshot(init, geom::fill_box_scene<D>(full, nullptr), m);
  sph::RunOptions one;
  one.out_dir = dir / "one";
  one.input = init;
  const sph::RunResult r1 = sph::run_case(full, one);
  sph::RunOptions first;
  first.out_dir = dir / "two";
  first.input = init;
  const sph::RunResult r2a = sph::run_case(half, first);
  sph::RunOptions second;
  second.out_dir = first.out_dir;
  second.input = first.out_dir / sph::snapshot_name(1);
  second.resume = true;
  const sph::RunResult r2b = sph::run_case(full, second);
  return {r1.steps, r2a.steps + r2b.steps};
}

// For both inflow conditions (the characteristic one keeps its filtered level in the snapshot).
TEST(OpenBoundary, ResumeContinuesBitForBit) {
  const OneThread one_thread;
  for (const auto inflow :
       {sph::OpenBoundarySpec::Inflow::fixed, sph::OpenBoundarySpec::Inflow::characteristic}) {
    SCOPED_TRACE(inflow == sph::OpenBoundarySpec::Inflow::fixed ? "fixed" : "characteristic");
    TempDir tmp;
    sph::Case full = stream_case(0.4, 0.2, 0.2);
    sph::Case half = stream_case(0.2, 0.2, 0.2);
    full.open_boundary->inflow = half.open_boundary->inflow = inflow;
    const auto [whole, halves] = run_whole_and_resumed<2>(full, half, tmp.dir);
    EXPECT_EQ(halves, whole);
    const fs::path one_dir = tmp.dir / "one", two_dir = tmp.dir / "two";
    // Particles came and went in both halves.
    sph::SnapshotMeta m = sph::read_snapshot_meta(one_dir / sph::snapshot_name(2));
    EXPECT_GT(m.counters.at("spawned"), 0.0);
    EXPECT_GT(m.counters.at("removed"), 0.0);
    for (int k : {1, 2})
      expect_same_snapshot(one_dir / sph::snapshot_name(k), two_dir / sph::snapshot_name(k));
    // The mass log continues seamlessly too.
    auto slurp = [](const fs::path &f) {
      std::ifstream in(f);
      std::stringstream ss;
      ss << in.rdbuf();
      return ss.str();
    };
    EXPECT_EQ(slurp(one_dir / "monitors.csv"), slurp(two_dir / "monitors.csv"));
    if (inflow == sph::OpenBoundarySpec::Inflow::characteristic) {
      EXPECT_NE(m.counters.at("inflow_level"), 0.0);
    }
  }
}

// An open far-field side (open_boundary.side = "pressure", 3D): a 0.9 m long, 0.21 m wide
// stream 0.3 m deep at 0.5 m/s, dx = 0.03 m, its y-max face open; `raise` lifts the water in
// the tank above the still level the buffers hold.
sph::Case side_case(double t_end, double raise = 0.0, const char *side = "pressure",
                    double snapshot_interval = 0.0) {
  std::ostringstream os;
  os << "[scene]\nname = \"ob_side\"\ndimension = 3\n"
     << "[fluid]\ngravity = [0.0, 0.0, -9.81]\nexpected_velocity = 0.5\nexpected_depth = 0.3\n"
     << "[geometry]\ndx = 0.03\n"
     << "[geometry.tank]\nmin = [0.0, 0.0, -0.3]\nmax = [0.9, 0.21, 0.2]\nopen_top = true\n"
     << "symmetry_min_y = true\nslip = \"free-slip\"\n"
     << "[[geometry.fluid]]\nmin = [0.0, 0.0, -0.3]\nmax = [0.9, 0.21, " << raise << "]\n"
     << "[open_boundary]\nvelocity = 0.5\nramp_time = 0.2\ninflow_length = 0.12\n"
     << "outflow_length = 0.12\nwater_level = 0.0\nside = \"" << side << "\"\n"
     << "[numerics]\nt_end = " << t_end << "\n"
     << "[output]\nmonitor_interval = 0.02\nsnapshot_interval = " << snapshot_interval << "\n";
  return sph::parse_case(os.str(), "ob_side.toml");
}

TEST(OpenSide, CaseRulesAndTheFill) {
  const sph::Case c = side_case(0.1);
  EXPECT_FALSE(sph::tank_wall<3>(c, 1, true)); // the y-max face has no wall
  EXPECT_TRUE(sph::tank_wall<3>(c, 2, false)); // the floor keeps its
  geom::FillReport rep;
  const ParticleStore<3> ps = geom::fill_box_scene<3>(c, &rep);
  // The buffer beyond y = 0.21 m is the wall layers' slab (4 of dx at h = 2 dx), between the x
  // buffers; the inflow and outflow buffers span it too. Nothing else lies beyond the face
  // above the floor.
  const double W = 0.21, L = 0.12, x_in1 = 0.12, x_out0 = 0.78;
  std::size_t side = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const double x = ps.pos[0][i], y = ps.pos[1][i], z = ps.pos[2][i];
    if (y < W || z < -0.3)
      continue;
    EXPECT_LT(y, W + L);
    const Kind k = ps.kind_of(i);
    EXPECT_EQ(k, x < x_in1 ? Kind::inflow : x > x_out0 ? Kind::outflow : Kind::side) << x;
    side += k == Kind::side;
  }
  EXPECT_EQ(side, rep.side);
  EXPECT_EQ(rep.side, std::size_t(22 * 4 * 10)); // x 0.12 to 0.78 m, 4 layers, 0.3 m deep
  // The case errors: only a 3D tank has the face, and the characteristic inflow measures its
  // level over the tank's width.
  std::ostringstream two_d;
  two_d << "[scene]\nname = \"s2\"\ndimension = 2\n[fluid]\ngravity = [0.0, -9.81]\n"
        << "expected_velocity = 1.0\nexpected_depth = 0.3\n[geometry]\ndx = 0.025\n"
        << "[geometry.tank]\nmin = [0.0, 0.0]\nmax = [1.0, 0.6]\nslip = \"free-slip\"\n"
        << "[[geometry.fluid]]\nmin = [0.0, 0.0]\nmax = [1.0, 0.3]\n"
        << "[open_boundary]\nvelocity = 1.0\ninflow_length = 0.1\noutflow_length = 0.1\n"
        << "water_level = 0.3\nside = \"pressure\"\n[numerics]\nt_end = 0.1\n";
  EXPECT_THROW(sph::parse_case(two_d.str(), "s2.toml"), sph::CaseError);
  try {
    std::ostringstream os;
    os << "[scene]\nname = \"s3\"\ndimension = 3\n[fluid]\ngravity = [0.0, 0.0, -9.81]\n"
       << "expected_velocity = 0.5\nexpected_depth = 0.3\n[geometry]\ndx = 0.03\n"
       << "[geometry.tank]\nmin = [0.0, 0.0, -0.3]\nmax = [0.9, 0.21, 0.2]\n"
       << "slip = \"free-slip\"\n[[geometry.fluid]]\nmin = [0.0, 0.0, -0.3]\n"
       << "max = [0.9, 0.21, 0.0]\n[open_boundary]\nvelocity = 0.5\ninflow_length = 0.12\n"
       << "outflow_length = 0.12\nwater_level = 0.0\nside = \"pressure\"\n"
       << "inflow = \"characteristic\"\n[numerics]\nt_end = 0.1\n";
    sph::parse_case(os.str(), "s3.toml");
    ADD_FAILURE() << "side = \"pressure\" with a characteristic inflow was accepted";
  } catch (const sph::CaseError &e) {
    EXPECT_NE(std::string(e.what()).find("open_boundary.side"), std::string::npos) << e.what();
  }
}

// The bookkeeping across the face: fluid beyond it becomes side; a side particle back inside
// becomes fluid and leaves a new one L further out; one beyond W + L is removed; the side
// particles take the fluid's velocity just inside and the hydrostatic density of the still level.
TEST(OpenSide, ParticlesCrossTheFaceBothWays) {
  const sph::Case c = side_case(0.1);
  ParticleStore<3> ps = geom::fill_box_scene<3>(c, nullptr);
  const double W = 0.21, L = 0.12, rho0 = 1000, g = 9.81, c0 = sph::sound_speed(c);
  const sph::Real u[3] = {0.3f, 0.1f, -0.05f};
  for (std::size_t i = 0; i < ps.size(); ++i) // the particle that crosses in keeps its own
    if (ps.kind_of(i) != Kind::ghost)
      for (int d = 0; d < 3; ++d)
        ps.vel[d][i] = u[d];
  auto find = [&](Kind k, double y_lo, double y_hi, double z) {
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (ps.kind_of(i) == k && ps.pos[1][i] > y_lo && ps.pos[1][i] < y_hi &&
          std::abs(ps.pos[0][i] - 0.45f) < 0.02f && std::abs(ps.pos[2][i] - z) < 0.02f)
        return i;
    return ps.size();
  };
  const std::size_t out = find(Kind::fluid, W - 0.03, W, -0.15);    // last fluid layer
  const std::size_t in = find(Kind::side, W, W + 0.03, -0.105);     // first side layer
  const std::size_t gone = find(Kind::side, W + 0.09, W + L, -0.2); // last side layer
  ASSERT_LT(out, ps.size());
  ASSERT_LT(in, ps.size());
  ASSERT_LT(gone, ps.size());
  const std::uint32_t id_out = ps.id[out] = 900001, id_in = ps.id[in] = 900002;
  ps.id[gone] = 900003;
  ps.pos[1][out] = sph::Real(W + 0.005);
  ps.pos[1][in] = sph::Real(W - 0.005);
  ps.pos[1][gone] = sph::Real(W + L + 0.001);
  const double m_out = ps.mass[out], m_in = ps.mass[in], m_gone = ps.mass[gone];
  const float x_in = ps.pos[0][in], z_in = ps.pos[2][in];
  const std::size_t n0 = ps.size();
  sph::OpenBoundary<3> ob(c, ps, {});
  ASSERT_TRUE(ob.side_open());
  EXPECT_TRUE(ob.apply(ps, 0.01));
  EXPECT_EQ(ps.size(), n0); // one removed, one added
  const sph::OpenBoundaryTotals &t = ob.totals();
  EXPECT_DOUBLE_EQ(t.mass_side_out, m_out);
  EXPECT_DOUBLE_EQ(t.mass_side_in, m_in);
  EXPECT_DOUBLE_EQ(t.mass_removed, m_gone);
  EXPECT_EQ(t.removed, 1u);
  EXPECT_EQ(t.spawned, 1u);
  EXPECT_EQ(t.lost, 0u);
  bool saw_new = false;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    EXPECT_NE(ps.id[i], 900003u);
    if (ps.id[i] == id_out) {
      EXPECT_EQ(ps.kind_of(i), Kind::side);
    }
    if (ps.id[i] == id_in) {
      EXPECT_EQ(ps.kind_of(i), Kind::fluid);
    }
    if (ps.kind_of(i) == Kind::side && ps.pos[0][i] == x_in && ps.pos[2][i] == z_in &&
        std::abs(ps.pos[1][i] - (W - 0.005 + L)) < 1e-6) {
      saw_new = true;
      EXPECT_NEAR(ps.rho[i], rho0 + rho0 * g * (-z_in) / (c0 * c0), 1e-3);
    }
    if (ps.kind_of(i) != Kind::side)
      continue;
    // Shepard interpolation of a uniform velocity is that velocity (to float round-off).
    for (int d = 0; d < 3; ++d)
      EXPECT_NEAR(ps.vel[d][i], u[d], 1e-5) << i;
    const double p = std::max(0.0, rho0 * g * (0.0 - double(ps.pos[2][i])));
    EXPECT_NEAR(ps.rho[i], rho0 + p / (c0 * c0), 1e-3);
  }
  EXPECT_TRUE(saw_new);
}

// Water raised 0.03 m above the still level that the buffers hold: through the open side the
// tank drains towards the still level; behind a wall only the outlet can take it.
TEST(OpenSide, RaisedWaterLeavesThroughTheSide) {
  const OneThread one_thread;
  double drained[2] = {}, side_net = 0;
  int k = 0;
  for (const char *side : {"pressure", "wall"}) {
    SCOPED_TRACE(side);
    const sph::Case c = side_case(0.6, 0.03, side);
    sph::Solver<3> s(c, geom::fill_box_scene<3>(c, nullptr));
    double m0 = 0;
    for (std::size_t i = 0; i < s.particles().size(); ++i)
      if (s.particles().kind_of(i) == Kind::fluid)
        m0 += s.particles().mass[i];
    while (s.time() < 0.6)
      s.advance(0.6 - s.time());
    const sph::OpenBoundaryTotals &t = s.open_boundary()->totals();
    double m = 0;
    for (std::size_t i = 0; i < s.particles().size(); ++i)
      if (s.particles().kind_of(i) == Kind::fluid)
        m += s.particles().mass[i];
    EXPECT_EQ(t.lost, 0u);
    // Inside = initial + in - out, through both kinds of faces.
    EXPECT_NEAR(m, m0 + t.mass_in - t.mass_out + t.mass_side_in - t.mass_side_out - t.mass_lost,
                1e-6 * m0);
    const double excess = 1000.0 * 0.03 * (0.78 - 0.12) * 0.21; // the raised water in the tank
    drained[k++] = (m0 - m) / excess;
    if (k == 1)
      side_net = (t.mass_side_out - t.mass_side_in) / excess;
  }
  // Measured (stop 23; the bounds were set after it): 1.04 of the excess drained with the open
  // side, 0.46 of it through the side; 0.69 behind the wall, all through the outlet of this
  // short tank.
  EXPECT_GT(drained[0], 0.85);
  EXPECT_GT(drained[0], drained[1] + 0.2);
  EXPECT_GT(side_net, 0.3);
}

// A restart continues bit for bit while water leaves and enters through the open side.
TEST(OpenSide, ResumeContinuesBitForBit) {
  const OneThread one_thread;
  TempDir tmp;
  const sph::Case full = side_case(0.2, 0.03, "pressure", 0.1);
  const sph::Case half = side_case(0.1, 0.03, "pressure", 0.1);
  const auto [whole, halves] = run_whole_and_resumed<3>(full, half, tmp.dir);
  EXPECT_EQ(halves, whole);
  const fs::path one_dir = tmp.dir / "one", two_dir = tmp.dir / "two";
  const sph::SnapshotMeta m = sph::read_snapshot_meta(one_dir / sph::snapshot_name(2));
  EXPECT_GT(m.counters.at("mass_side_out"), 0.0);
  EXPECT_GT(m.counters.at("spawned"), 0.0);
  for (int k : {1, 2})
    expect_same_snapshot<3>(one_dir / sph::snapshot_name(k), two_dir / sph::snapshot_name(k));
}

} // namespace
