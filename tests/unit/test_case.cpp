// The case-file reader: valid 2D/3D cases, every error class with file:line and dotted key,
// and the sound speed of Eq. 2.
#include "sph/case.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

using sph::Case;
using sph::CaseError;

// A complete 2D dam-break case; line numbers matter for the error tests.
const std::string dam2d = R"(# 2D dam break
[scene]
name = "dam-2d"
dimension = 2

[fluid]
density = 998.2
gravity = [0.5, -9.81]
expected_depth = 0.6
sound_speed_factor = 10

[geometry]
dx = 0.01
[geometry.tank]
min = [0, 0]
max = [3.22, 1]
slip = "no-slip"

[[geometry.fluid]]
min = [0, 0]
max = [1.2, 0.6]

[[geometry.obstacle]]
name = "box"
min = [2.3, 0]
max = [2.4, 0.1]

[numerics]
integrator = "symplectic"
density_gradient = "step_start"
cfl = 0.25
t_end = 2

[output]
snapshot_interval = 0.05
front_position = true
[[output.pressure_probe]]
name = "P1"
position = [3.22, 0.16]
[[output.wave_gauge]]
name = "H1"
position = [2.724]
)";

// A 3D case without a tank: a single block with a standing-wave surface.
const std::string slosh3d = R"([scene]
name = "standing-wave"
dimension = 3

[fluid]
sound_speed = 20
kinematic_viscosity = 1e-6

[geometry]
dx = 1

[[geometry.fluid]]
min = [0, 0, 0]
max = [2, 0.5, 1]
surface_amplitude = 0.05
surface_wavelength = 4

[numerics]
h_over_dx = 1
negative_pressure_treatment = false
t_end = 10
threads = 4

[output]
monitor_interval = 0.01
[[output.wave_gauge]]
name = "G1"
position = [1, 0.25]
[[output.wave_gauge]]
name = "G2"
position = [0.5, 0.25]

[post]
)";

/// `text` with the first occurrence of `from` replaced by `to` (which must exist).
std::string replace(std::string text, const std::string &from, const std::string &to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << "'" << from << "' not in the test case";
  if (at != std::string::npos)
    text.replace(at, from.size(), to);
  return text;
}

/// 1-based line of the first occurrence of `needle` in `text`.
int line_of(const std::string &text, const std::string &needle) {
  const auto at = text.find(needle);
  EXPECT_NE(at, std::string::npos) << "'" << needle << "' not in the test case";
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + at, '\n'));
}

/// The CaseError message of parsing `text` as "test.toml"; empty (and a failure) if none.
std::string error_of(const std::string &text) {
  try {
    sph::parse_case(text, "test.toml");
  } catch (const CaseError &e) {
    return e.what();
  }
  ADD_FAILURE() << "no CaseError for:\n" << text;
  return {};
}

/// The message starts with "test.toml:<line>:" and names `key` and `problem`.
void expect_error(const std::string &text, int line, const std::string &key,
                  const std::string &problem) {
  const std::string msg = error_of(text);
  const std::string prefix = "test.toml:" + std::to_string(line) + ":";
  EXPECT_EQ(msg.rfind(prefix, 0), 0u) << msg;
  EXPECT_NE(msg.find(": " + key + ": "), std::string::npos) << msg;
  EXPECT_NE(msg.find(problem), std::string::npos) << msg;
}

TEST(CaseParse, Valid2D) {
  const Case c = sph::parse_case(dam2d, "cases/dam.toml");
  EXPECT_EQ(c.file, "cases/dam.toml");
  EXPECT_EQ(c.source_text, dam2d);
  EXPECT_EQ(c.name, "dam-2d");
  EXPECT_EQ(c.dimension, 2);
  EXPECT_DOUBLE_EQ(c.density, 998.2);
  // 2D gravity [gx, gz] maps to components 0 and 1.
  EXPECT_DOUBLE_EQ(c.gravity[0], 0.5);
  EXPECT_DOUBLE_EQ(c.gravity[1], -9.81);
  EXPECT_DOUBLE_EQ(c.gravity[2], 0.0);
  EXPECT_DOUBLE_EQ(c.expected_velocity, 0.0);
  EXPECT_DOUBLE_EQ(c.expected_depth, 0.6);
  EXPECT_FALSE(c.sound_speed.has_value());
  EXPECT_DOUBLE_EQ(c.kinematic_viscosity, 0.0);
  EXPECT_DOUBLE_EQ(c.dx, 0.01);
  ASSERT_TRUE(c.tank.has_value());
  EXPECT_DOUBLE_EQ(c.tank->max[0], 3.22);
  EXPECT_DOUBLE_EQ(c.tank->max[1], 1.0);
  EXPECT_TRUE(c.tank->open_top); // default
  EXPECT_EQ(c.tank->slip, sph::Slip::no_slip);
  ASSERT_EQ(c.fluid.size(), 1u);
  EXPECT_DOUBLE_EQ(c.fluid[0].max[0], 1.2);
  EXPECT_DOUBLE_EQ(c.fluid[0].max[1], 0.6);
  EXPECT_DOUBLE_EQ(c.fluid[0].surface_amplitude, 0.0);
  ASSERT_EQ(c.obstacles.size(), 1u);
  EXPECT_EQ(c.obstacles[0].name, "box");
  EXPECT_DOUBLE_EQ(c.obstacles[0].min[0], 2.3);
  EXPECT_EQ(c.obstacles[0].slip, sph::Slip::no_slip); // default
  // [numerics]: set values and defaults.
  EXPECT_EQ(c.integrator, sph::Integrator::symplectic);
  EXPECT_EQ(c.density_gradient, sph::DensityGradientUpdate::step_start);
  EXPECT_DOUBLE_EQ(c.cfl, 0.25);
  EXPECT_DOUBLE_EQ(c.t_end, 2.0);
  EXPECT_DOUBLE_EQ(c.h_over_dx, 2.0);
  EXPECT_DOUBLE_EQ(c.delta, 0.1);
  EXPECT_DOUBLE_EQ(c.alpha, 0.02);
  EXPECT_TRUE(c.negative_pressure_treatment);
  EXPECT_EQ(c.threads, 0);
  // [output]
  EXPECT_DOUBLE_EQ(c.snapshot_interval, 0.05);
  EXPECT_DOUBLE_EQ(c.monitor_interval, 0.0);
  EXPECT_TRUE(c.front_position);
  ASSERT_EQ(c.pressure_probes.size(), 1u);
  EXPECT_EQ(c.pressure_probes[0].name, "P1");
  EXPECT_DOUBLE_EQ(c.pressure_probes[0].position[0], 3.22);
  EXPECT_DOUBLE_EQ(c.pressure_probes[0].position[1], 0.16);
  ASSERT_EQ(c.wave_gauges.size(), 1u);
  EXPECT_EQ(c.wave_gauges[0].name, "H1");
  EXPECT_DOUBLE_EQ(c.wave_gauges[0].position[0], 2.724);
  EXPECT_DOUBLE_EQ(c.wave_gauges[0].position[1], 0.0);
}

TEST(CaseParse, DefaultGravityIsVerticalIn2D) {
  const Case c2 = sph::parse_case(replace(dam2d, "gravity = [0.5, -9.81]\n", ""), "t.toml");
  EXPECT_DOUBLE_EQ(c2.gravity[0], 0.0);
  EXPECT_DOUBLE_EQ(c2.gravity[1], -9.81);
  EXPECT_DOUBLE_EQ(c2.gravity[2], 0.0);
  const Case c3 = sph::parse_case(slosh3d, "t.toml");
  EXPECT_DOUBLE_EQ(c3.gravity[0], 0.0);
  EXPECT_DOUBLE_EQ(c3.gravity[1], 0.0);
  EXPECT_DOUBLE_EQ(c3.gravity[2], -9.81);
}

TEST(CaseParse, Valid3D) {
  const Case c = sph::parse_case(slosh3d, "slosh.toml");
  EXPECT_EQ(c.name, "standing-wave");
  EXPECT_EQ(c.dimension, 3);
  EXPECT_DOUBLE_EQ(c.density, 1000.0); // default
  ASSERT_TRUE(c.sound_speed.has_value());
  EXPECT_DOUBLE_EQ(*c.sound_speed, 20.0);
  EXPECT_DOUBLE_EQ(c.kinematic_viscosity, 1e-6);
  EXPECT_DOUBLE_EQ(c.dx, 1.0); // integer accepted for a float
  EXPECT_FALSE(c.tank.has_value());
  ASSERT_EQ(c.fluid.size(), 1u);
  EXPECT_DOUBLE_EQ(c.fluid[0].max[1], 0.5);
  EXPECT_DOUBLE_EQ(c.fluid[0].max[2], 1.0);
  EXPECT_DOUBLE_EQ(c.fluid[0].surface_amplitude, 0.05);
  EXPECT_DOUBLE_EQ(c.fluid[0].surface_wavelength, 4.0);
  EXPECT_TRUE(c.obstacles.empty());
  EXPECT_DOUBLE_EQ(c.h_over_dx, 1.0);
  EXPECT_EQ(c.integrator, sph::Integrator::rk4);                          // default
  EXPECT_EQ(c.density_gradient, sph::DensityGradientUpdate::every_stage); // default
  EXPECT_FALSE(c.negative_pressure_treatment);
  EXPECT_DOUBLE_EQ(c.t_end, 10.0);
  EXPECT_EQ(c.threads, 4);
  EXPECT_DOUBLE_EQ(c.monitor_interval, 0.01);
  EXPECT_FALSE(c.front_position);
  EXPECT_TRUE(c.pressure_probes.empty());
  ASSERT_EQ(c.wave_gauges.size(), 2u);
  EXPECT_EQ(c.wave_gauges[1].name, "G2");
  EXPECT_DOUBLE_EQ(c.wave_gauges[1].position[0], 0.5);
  EXPECT_DOUBLE_EQ(c.wave_gauges[1].position[1], 0.25);
  EXPECT_DOUBLE_EQ(c.wave_gauges[1].position[2], 0.0);
}

TEST(CaseParse, InlineTablesAndFreeSlip) {
  const std::string text = replace(slosh3d, "[geometry]\ndx = 1\n",
                                   "[geometry]\ndx = 1\ntank = { min = [-1, -1, -1], max = [3, 1, "
                                   "2], open_top = false, slip = \"free-slip\" }\n");
  const Case c = sph::parse_case(text, "t.toml");
  ASSERT_TRUE(c.tank.has_value());
  EXPECT_FALSE(c.tank->open_top);
  EXPECT_EQ(c.tank->slip, sph::Slip::free_slip);
  EXPECT_DOUBLE_EQ(c.tank->min[2], -1.0);
}

TEST(CaseErrors, UnknownKeyWithHint) {
  const std::string text = replace(dam2d, "integrator =", "integratr =");
  const int line = line_of(text, "integratr");
  EXPECT_EQ(error_of(text), "test.toml:" + std::to_string(line) +
                                ":1: numerics.integratr: unknown key (did you mean 'integrator'?)");
  // In an array of tables, with the index in the key.
  const std::string block = replace(dam2d, "max = [1.2, 0.6]", "mxa = [1.2, 0.6]");
  expect_error(block, line_of(block, "mxa"), "geometry.fluid[0].mxa",
               "unknown key (did you mean 'max'?)");
}

TEST(CaseErrors, UnknownKeyWithoutHint) {
  const std::string text = replace(dam2d, "density = 998.2", "colour = 998.2");
  const std::string msg = error_of(text);
  EXPECT_EQ(msg, "test.toml:" + std::to_string(line_of(text, "colour")) +
                     ":1: fluid.colour: unknown key");
}

TEST(CaseErrors, UnknownSection) {
  const std::string text = replace(dam2d, "[numerics]", "[numerix]");
  expect_error(text, line_of(text, "[numerix]"), "numerix",
               "unknown section (did you mean 'numerics'?)");
}

TEST(CaseErrors, PostKeysAreUnknownForNow) {
  const std::string text = slosh3d + "variable = \"pressure\"\n";
  expect_error(text, line_of(text, "variable"), "post.variable", "unknown key");
}

TEST(CaseErrors, WrongType) {
  std::string text = replace(dam2d, "dx = 0.01", "dx = \"0.01\"");
  expect_error(text, line_of(text, "dx ="), "geometry.dx", "expected a number, got a string");
  text = replace(dam2d, "dimension = 2", "dimension = 2.0");
  expect_error(text, line_of(text, "dimension"), "scene.dimension", "expected an integer");
  text = replace(dam2d, "front_position = true", "front_position = 1");
  expect_error(text, line_of(text, "front_position"), "output.front_position",
               "expected a boolean");
  text = replace(dam2d, "[geometry.tank]", "[[geometry.tank]]");
  expect_error(text, line_of(text, "[[geometry.tank]]"), "geometry.tank", "expected a table");
  text = replace(dam2d, "[[geometry.fluid]]", "[geometry.fluid]");
  expect_error(text, line_of(text, "[geometry.fluid]"), "geometry.fluid",
               "expected an array of tables");
  // A string inside a point names the element.
  text = replace(dam2d, "min = [2.3, 0]", "min = [2.3, \"0\"]");
  expect_error(text, line_of(text, "min = [2.3"), "geometry.obstacle[0].min[1]",
               "expected a number, got a string");
}

TEST(CaseErrors, OutOfRange) {
  std::string text = replace(dam2d, "dx = 0.01", "dx = -0.01");
  EXPECT_EQ(error_of(text), "test.toml:" + std::to_string(line_of(text, "dx =")) +
                                ":6: geometry.dx: must be > 0, got -0.01");
  text = replace(slosh3d, "h_over_dx = 1", "h_over_dx = 3.5");
  expect_error(text, line_of(text, "h_over_dx"), "numerics.h_over_dx",
               "must be in [1, 3], got 3.5");
  text = replace(dam2d, "cfl = 0.25", "cfl = 4");
  expect_error(text, line_of(text, "cfl"), "numerics.cfl", "must be in [0, 3], got 4");
  text = replace(dam2d, "dimension = 2", "dimension = 4");
  expect_error(text, line_of(text, "dimension"), "scene.dimension", "must be 2 or 3, got 4");
  text = replace(slosh3d, "threads = 4", "threads = -1");
  expect_error(text, line_of(text, "threads"), "numerics.threads", "must be >= 0, got -1");
  text = replace(dam2d, "density = 998.2", "density = nan");
  expect_error(text, line_of(text, "density"), "fluid.density", "must be a finite number");
  text = replace(dam2d, "integrator = \"symplectic\"", "integrator = \"euler\"");
  expect_error(text, line_of(text, "integrator"), "numerics.integrator",
               "must be 'rk4' or 'symplectic', got 'euler'");
  text = replace(dam2d, "density_gradient = \"step_start\"", "density_gradient = \"once\"");
  expect_error(text, line_of(text, "density_gradient"), "numerics.density_gradient",
               "must be 'every_stage' or 'step_start', got 'once'");
  text = replace(dam2d, "slip = \"no-slip\"", "slip = \"noslip\"");
  expect_error(text, line_of(text, "slip"), "geometry.tank.slip",
               "must be 'no-slip' or 'free-slip'");
}

TEST(CaseErrors, MissingRequired) {
  // A missing key is reported at its enclosing table.
  std::string text = replace(dam2d, "t_end = 2\n", "");
  expect_error(text, line_of(text, "[numerics]"), "numerics.t_end", "missing required key");
  text = replace(dam2d, "name = \"dam-2d\"\n", "");
  expect_error(text, line_of(text, "[scene]"), "scene.name", "missing required key");
  text = replace(dam2d, "name = \"P1\"\n", "");
  expect_error(text, line_of(text, "[[output.pressure_probe]]"), "output.pressure_probe[0].name",
               "missing required key");
  // A missing section at line 1.
  text = replace(dam2d, "[scene]\nname = \"dam-2d\"\ndimension = 2\n", "");
  expect_error(text, 1, "scene", "missing required section");
  // Without a tank, at least one fluid block.
  text = replace(slosh3d,
                 "[[geometry.fluid]]\nmin = [0, 0, 0]\nmax = [2, 0.5, 1]\nsurface_amplitude = "
                 "0.05\nsurface_wavelength = 4\n",
                 "");
  expect_error(text, line_of(text, "[geometry]"), "geometry.fluid", "missing required key");
}

TEST(CaseErrors, WrongArrayLength) {
  std::string text = replace(dam2d, "gravity = [0.5, -9.81]", "gravity = [0, 0, -9.81]");
  expect_error(text, line_of(text, "gravity"), "fluid.gravity",
               "expected an array of 2 numbers (2D case), got 3 elements");
  text = replace(dam2d, "position = [2.724]", "position = [2.724, 0]");
  expect_error(text, line_of(text, "position = [2.724"), "output.wave_gauge[0].position",
               "expected an array of 1 number");
  text = replace(slosh3d, "position = [1, 0.25]", "position = [1, 0.25, 0]");
  expect_error(text, line_of(text, "position = [1, 0.25"), "output.wave_gauge[0].position",
               "expected an array of 2 numbers (3D case), got 3 elements");
  text = replace(dam2d, "min = [0, 0]", "min = 0");
  expect_error(text, line_of(text, "min = 0"), "geometry.tank.min",
               "expected an array of 2 numbers, got an integer");
}

TEST(CaseErrors, SyntaxError) {
  const std::string text = replace(dam2d, "dx = 0.01", "dx = = 0.01");
  const std::string msg = error_of(text);
  EXPECT_EQ(msg.rfind("test.toml:" + std::to_string(line_of(text, "dx =")) + ":", 0), 0u) << msg;
  // A key defined twice is a TOML error too.
  const std::string twice = replace(dam2d, "cfl = 0.25\n", "cfl = 0.25\ncfl = 0.3\n");
  const std::string msg2 = error_of(twice);
  EXPECT_EQ(msg2.rfind("test.toml:" + std::to_string(line_of(twice, "cfl = 0.3")) + ":", 0), 0u)
      << msg2;
}

TEST(CaseErrors, BoxOutsideTank) {
  std::string text = replace(dam2d, "max = [1.2, 0.6]", "max = [3.5, 0.6]");
  expect_error(text, line_of(text, "max = [3.5"), "geometry.fluid[0].max",
               "outside the tank: max.x = 3.5 > tank max.x = 3.22");
  text = replace(dam2d, "min = [2.3, 0]", "min = [2.3, -0.1]");
  expect_error(text, line_of(text, "min = [2.3"), "geometry.obstacle[0].min",
               "outside the tank: min.z = -0.1 < tank min.z = 0");
  // The crest of a perturbed surface must stay below the tank top.
  text = replace(dam2d, "max = [1.2, 0.6]",
                 "max = [1.2, 0.99]\nsurface_amplitude = 0.05\nsurface_wavelength = 2.4");
  expect_error(text, line_of(text, "surface_amplitude"), "geometry.fluid[0].surface_amplitude",
               "above the tank top");
}

TEST(CaseErrors, EmptyOrInvertedBox) {
  std::string text = replace(dam2d, "max = [3.22, 1]", "max = [3.22, 0]");
  expect_error(text, line_of(text, "max = [3.22"), "geometry.tank.max",
               "must be > min in every component, got max.z = 0 <= min.z = 0");
  text = replace(slosh3d, "max = [2, 0.5, 1]", "max = [2, -0.5, 1]");
  expect_error(text, line_of(text, "max = [2,"), "geometry.fluid[0].max", "max.y = -0.5");
  text = replace(slosh3d, "surface_wavelength = 4\n", "");
  expect_error(text, line_of(text, "surface_amplitude"), "geometry.fluid[0].surface_amplitude",
               "needs surface_wavelength > 0");
}

TEST(CaseErrors, ProbeNames) {
  std::string text = replace(dam2d, "name = \"H1\"", "name = \"P1\"");
  expect_error(text, line_of(text, "name = \"P1\"\nposition = [2.724"), "output.wave_gauge[0].name",
               "duplicate name 'P1' (already used by output.pressure_probe[0].name)");
  text = replace(slosh3d, "name = \"G2\"", "name = \"G1\"");
  expect_error(text, line_of(text, "name = \"G1\"\nposition = [0.5"), "output.wave_gauge[1].name",
               "duplicate name 'G1'");
  text = replace(dam2d, "name = \"P1\"", "name = \"\"");
  expect_error(text, line_of(text, "name = \"\""), "output.pressure_probe[0].name",
               "must not be empty");
}

TEST(CaseFile, ReadsFile) {
  const auto path = std::filesystem::temp_directory_path() / "sph_test_case_read.toml";
  {
    std::ofstream out(path, std::ios::binary);
    out << slosh3d;
  }
  const Case c = sph::read_case(path);
  EXPECT_EQ(c.file, path);
  EXPECT_EQ(c.source_text, slosh3d);
  EXPECT_EQ(c.name, "standing-wave");

  // Errors name the file.
  {
    std::ofstream out(path, std::ios::binary);
    out << replace(slosh3d, "t_end = 10", "t_end = 0");
  }
  try {
    sph::read_case(path);
    ADD_FAILURE() << "no CaseError";
  } catch (const CaseError &e) {
    const std::string msg = e.what();
    const std::string prefix = path.string() + ":" + std::to_string(line_of(slosh3d, "t_end")) +
                               ":9: numerics.t_end: must be > 0, got 0";
    EXPECT_EQ(msg, prefix);
  }
  std::filesystem::remove(path);
}

TEST(CaseFile, NonexistentFile) {
  const auto path = std::filesystem::temp_directory_path() / "sph_no_such_case.toml";
  std::filesystem::remove(path);
  try {
    sph::read_case(path);
    ADD_FAILURE() << "no CaseError";
  } catch (const CaseError &e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(path.string() + ": cannot open case file", 0), 0u) << msg;
  }
}

TEST(CaseSoundSpeed, Eq2) {
  Case c = sph::parse_case(dam2d, "t.toml");
  // |g| = sqrt(0.5^2 + 9.81^2), H = 0.6, U = 0: c0 = 10 sqrt(|g| H).
  const double g = std::sqrt(0.25 + 9.81 * 9.81);
  EXPECT_NEAR(sph::sound_speed(c), 10.0 * std::sqrt(g * 0.6), 1e-12);
  EXPECT_NEAR(sph::sound_speed(c), 24.27682, 1e-5); // by hand
  // U_max dominates.
  c.expected_velocity = 5.0;
  EXPECT_DOUBLE_EQ(sph::sound_speed(c), 50.0);
  c.sound_speed_factor = 12.5;
  EXPECT_DOUBLE_EQ(sph::sound_speed(c), 62.5);
  // The explicit value overrides Eq. 2.
  EXPECT_DOUBLE_EQ(sph::sound_speed(sph::parse_case(slosh3d, "t.toml")), 20.0);
  // Nothing to derive it from.
  c.expected_velocity = 0.0;
  c.expected_depth = 0.0;
  try {
    sph::sound_speed(c);
    ADD_FAILURE() << "no CaseError";
  } catch (const CaseError &e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind("t.toml: fluid.sound_speed:", 0), 0u) << msg;
  }
}

} // namespace

TEST(CaseErrors, CylinderAndViscousFlowKeys) {
  // A cylinder obstacle's box is its bounding square in x and the vertical.
  std::string text = replace(dam2d, "name = \"box\"", "name = \"box\"\nshape = \"cylinder\"");
  text = replace(text, "max = [2.4, 0.1]", "max = [2.4, 0.2]");
  expect_error(text, line_of(text, "max = [2.4, 0.2]"), "geometry.obstacle[0].max",
               "a cylinder's box must be square in x and z");
  text = replace(text, "min = [2.3, 0]", "min = [2.3, 0.1]");
  const Case c = sph::parse_case(text, "test.toml");
  EXPECT_EQ(c.obstacles[0].shape, sph::ObstacleShape::cylinder);
  text = replace(dam2d, "name = \"box\"", "name = \"box\"\nshape = \"ball\"");
  expect_error(text, line_of(text, "shape"), "geometry.obstacle[0].shape",
               "must be 'box' or 'cylinder'");
  // A background pressure needs a closed tank (the dam break's is open-topped).
  text = replace(dam2d, "sound_speed_factor = 10",
                 "sound_speed_factor = 10\nbackground_pressure = 100");
  expect_error(text, line_of(text, "background_pressure"), "fluid.background_pressure",
               "needs a closed tank");
  text = replace(text, "slip = \"no-slip\"", "slip = \"no-slip\"\nopen_top = false");
  EXPECT_DOUBLE_EQ(sph::parse_case(text, "test.toml").background_pressure, 100.0);
}

// The outflow's own level (a free outfall) lies between the floor and the inflow's level.
TEST(CaseErrors, OutflowLevel) {
  const std::string base =
      replace(dam2d, "slip = \"no-slip\"", "slip = \"free-slip\"") +
      "[open_boundary]\nvelocity = 1.0\ninflow_length = 0.04\noutflow_length = 0.04\n"
      "water_level = 0.6\n";
  EXPECT_FALSE(sph::parse_case(base, "test.toml").open_boundary->outflow_level.has_value());
  const Case c = sph::parse_case(base + "outflow_level = 0.2\n", "test.toml");
  EXPECT_DOUBLE_EQ(*c.open_boundary->outflow_level, 0.2);
  std::string text = base + "outflow_level = 0.7\n";
  expect_error(text, line_of(text, "outflow_level"), "open_boundary.outflow_level",
               "must lie between the tank's floor and water_level");
  text = base + "outflow_level = 0.0\n";
  expect_error(text, line_of(text, "outflow_level"), "open_boundary.outflow_level",
               "must lie between the tank's floor and water_level");
  text = base + "outflow_level = \"low\"\n";
  expect_error(text, line_of(text, "outflow_level"), "open_boundary.outflow_level", "number");
}

// One still-water level: post.water_level takes the inflow's when it is left out; a tank that
// starts at another level, or an explicit post.water_level that differs, is reported.
TEST(CaseErrors, OneStillWaterLevel) {
  const std::string base =
      replace(dam2d, "slip = \"no-slip\"", "slip = \"free-slip\"") +
      "[open_boundary]\nvelocity = 1.0\ninflow_length = 0.04\noutflow_length = 0.04\n"
      "water_level = 0.6\n";
  EXPECT_DOUBLE_EQ(sph::parse_case(base, "test.toml").post.water_level, 0.6);
  EXPECT_TRUE(sph::still_level_notes(sph::parse_case(base, "test.toml")).empty());
  Case c = sph::parse_case(base + "[post]\nwater_level = 0.0\n", "test.toml");
  EXPECT_DOUBLE_EQ(c.post.water_level, 0.0);
  auto notes = sph::still_level_notes(c);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0], "post.water_level = 0: sph-post's heights are measured from it, not from "
                      "open_boundary.water_level = 0.6");
  c = sph::parse_case(replace(base, "water_level = 0.6", "water_level = 0.5"), "test.toml");
  notes = sph::still_level_notes(c);
  ASSERT_EQ(notes.size(), 1u);
  EXPECT_EQ(notes[0], "the water in the tank starts at z = 0.6 (the top of geometry.fluid[0]), "
                      "0.1 m above open_boundary.water_level = 0.5, the level the inflow fills to");
  // A lower block (water under a plate, say) does not set the level.
  c = sph::parse_case(replace(base, "[[geometry.obstacle]]",
                              "[[geometry.fluid]]\nmin = [1.3, 0]\nmax = [1.5, 0.3]\n\n"
                              "[[geometry.obstacle]]"),
                      "test.toml");
  EXPECT_EQ(c.fluid.size(), 2u);
  EXPECT_TRUE(sph::still_level_notes(c).empty());
  // Without open boundaries post.water_level keeps its default, 0.
  EXPECT_DOUBLE_EQ(sph::parse_case(dam2d, "test.toml").post.water_level, 0.0);
}

// What the inflow holds: the stream and the still level (the default) or the incoming
// characteristic.
TEST(CaseErrors, InflowCondition) {
  const std::string base =
      replace(dam2d, "slip = \"no-slip\"", "slip = \"free-slip\"") +
      "[open_boundary]\nvelocity = 1.0\ninflow_length = 0.04\noutflow_length = 0.04\n"
      "water_level = 0.6\n";
  using Inflow = sph::OpenBoundarySpec::Inflow;
  EXPECT_EQ(sph::parse_case(base, "test.toml").open_boundary->inflow, Inflow::fixed);
  EXPECT_EQ(
      sph::parse_case(base + "inflow = \"characteristic\"\n", "test.toml").open_boundary->inflow,
      Inflow::characteristic);
  const std::string text = base + "inflow = \"riemann\"\n";
  expect_error(text, line_of(text, "inflow ="), "open_boundary.inflow",
               "must be 'fixed' or 'characteristic', got 'riemann'");
}

TEST(CaseErrors, NoSlipTankWithOpenBoundaries) {
  std::string text = dam2d + "[open_boundary]\nvelocity = 1.0\ninflow_length = 0.04\n"
                             "outflow_length = 0.04\nwater_level = 0.6\n";
  expect_error(text, line_of(text, "slip = \"no-slip\""), "geometry.tank.slip",
               "a no-slip tank cannot have open boundaries");
}
