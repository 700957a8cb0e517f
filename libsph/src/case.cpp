// The case-file reader. The schema is a set of tables (one per TOML table kind) of field
// descriptors: a key, whether it is required, and a reader that converts, range-checks and stores
// the value through a member pointer. Unknown keys, missing keys and type errors are found
// generically from these tables; rules that span several keys are per-table check hooks.
// Adding a key is one line in the schema below.
#include "sph/case.hpp"

#include <toml++/toml.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <climits>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <sstream>
#include <string_view>
#include <utility>

namespace sph {
namespace {

constexpr double inf = std::numeric_limits<double>::infinity();

// ---------------------------------------------------------------------------------------------
// Messages

/// Shortest round-trip representation ("-0.01", "1e-05", "3").
std::string fmt(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string location(const std::string &file, const toml::source_region &where) {
  const auto line = where.begin.line ? where.begin.line : 1u;
  const auto column = where.begin.column ? where.begin.column : 1u;
  return file + ":" + std::to_string(line) + ":" + std::to_string(column);
}

std::string join(const std::string &path, std::string_view key) {
  return path.empty() ? std::string(key) : path + "." + std::string(key);
}

std::string indexed(const std::string &path, std::size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

std::string type_name(const toml::node &n) {
  switch (n.type()) {
  case toml::node_type::none: return "nothing";
  case toml::node_type::table: return "a table";
  case toml::node_type::array: return "an array";
  case toml::node_type::string: return "a string";
  case toml::node_type::integer: return "an integer";
  case toml::node_type::floating_point: return "a floating-point number";
  case toml::node_type::boolean: return "a boolean";
  case toml::node_type::date: return "a date";
  case toml::node_type::time: return "a time";
  case toml::node_type::date_time: return "a date-time";
  }
  return "an unknown value";
}

/// Optimal-string-alignment distance (Levenshtein plus adjacent transpositions).
std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::vector<std::size_t>> d(a.size() + 1, std::vector<std::size_t>(b.size() + 1));
  for (std::size_t i = 0; i <= a.size(); ++i)
    d[i][0] = i;
  for (std::size_t j = 0; j <= b.size(); ++j)
    d[0][j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t cost = a[i - 1] == b[j - 1] ? 0 : 1;
      d[i][j] = std::min({d[i - 1][j] + 1, d[i][j - 1] + 1, d[i - 1][j - 1] + cost});
      if (i > 1 && j > 1 && a[i - 1] == b[j - 2] && a[i - 2] == b[j - 1])
        d[i][j] = std::min(d[i][j], d[i - 2][j - 2] + 1);
    }
  }
  return d[a.size()][b.size()];
}

/// Where we are: the file name for messages and what the values read so far imply.
struct Ctx {
  std::string file;
  int dimension = 3; // set once [scene] has been read, which is first

  [[noreturn]] void fail(const toml::source_region &where, const std::string &key,
                         const std::string &problem) const {
    throw CaseError(location(file, where) + ": " + key + ": " + problem);
  }
};

// ---------------------------------------------------------------------------------------------
// Value conversion

struct Range {
  double lo = -inf, hi = inf;
  bool lo_open = false, hi_open = false;
};
constexpr Range any_value{};
constexpr Range positive{0.0, inf, true, false};
constexpr Range non_negative{0.0, inf, false, false};
constexpr Range closed(double lo, double hi) {
  return {lo, hi, false, false};
}

bool contains(const Range &r, double v) {
  const bool lo_ok = r.lo_open ? v > r.lo : v >= r.lo;
  const bool hi_ok = r.hi_open ? v < r.hi : v <= r.hi;
  return lo_ok && hi_ok;
}

std::string describe(const Range &r) {
  const bool has_lo = r.lo > -inf, has_hi = r.hi < inf;
  if (has_lo && has_hi)
    return std::string("must be in ") + (r.lo_open ? "(" : "[") + fmt(r.lo) + ", " + fmt(r.hi) +
           (r.hi_open ? ")" : "]");
  if (has_lo)
    return std::string("must be ") + (r.lo_open ? "> " : ">= ") + fmt(r.lo);
  return std::string("must be ") + (r.hi_open ? "< " : "<= ") + fmt(r.hi);
}

double get_number(const Ctx &ctx, const toml::node &n, const std::string &key,
                  const Range &range = any_value) {
  double v = 0.0;
  if (const auto *i = n.as_integer())
    v = static_cast<double>(i->get());
  else if (const auto *f = n.as_floating_point())
    v = f->get();
  else
    ctx.fail(n.source(), key, "expected a number, got " + type_name(n));
  if (!std::isfinite(v))
    ctx.fail(n.source(), key, "must be a finite number, got " + fmt(v));
  if (!contains(range, v))
    ctx.fail(n.source(), key, describe(range) + ", got " + fmt(v));
  return v;
}

int get_integer(const Ctx &ctx, const toml::node &n, const std::string &key, int lo, int hi) {
  const auto *i = n.as_integer();
  if (!i)
    ctx.fail(n.source(), key, "expected an integer, got " + type_name(n));
  const std::int64_t v = i->get();
  if (v < lo || v > hi) {
    const std::string allowed =
        hi == lo + 1    ? "must be " + std::to_string(lo) + " or " + std::to_string(hi)
        : hi == INT_MAX ? "must be >= " + std::to_string(lo)
                        : "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
    ctx.fail(n.source(), key, allowed + ", got " + std::to_string(v));
  }
  return static_cast<int>(v);
}

std::string get_string(const Ctx &ctx, const toml::node &n, const std::string &key) {
  const auto *s = n.as_string();
  if (!s)
    ctx.fail(n.source(), key, "expected a string, got " + type_name(n));
  return s->get();
}

bool get_bool(const Ctx &ctx, const toml::node &n, const std::string &key) {
  const auto *b = n.as_boolean();
  if (!b)
    ctx.fail(n.source(), key, "expected a boolean (true or false), got " + type_name(n));
  return b->get();
}

/// A point: `dimension` numbers, or the `dimension - 1` horizontal ones (x in 2D, x and y in 3D).
enum class Components { all, horizontal };

Vec3d get_vec(const Ctx &ctx, const toml::node &n, const std::string &key, Components which) {
  const std::size_t want =
      static_cast<std::size_t>(which == Components::all ? ctx.dimension : ctx.dimension - 1);
  const std::string expected =
      "expected an array of " + std::to_string(want) + (want == 1 ? " number" : " numbers");
  const auto *a = n.as_array();
  if (!a)
    ctx.fail(n.source(), key, expected + ", got " + type_name(n));
  if (a->size() != want)
    ctx.fail(n.source(), key,
             expected + " (" + std::to_string(ctx.dimension) + "D case), got " +
                 std::to_string(a->size()) + (a->size() == 1 ? " element" : " elements"));
  Vec3d v{};
  for (std::size_t i = 0; i < want; ++i)
    v[i] = get_number(ctx, *a->get(i), indexed(key, i));
  return v;
}

// ---------------------------------------------------------------------------------------------
// Schema

template <class T>
using Reader = std::function<void(Ctx &, const toml::node &, const std::string &key, T &)>;
/// Runs after all fields of a table were read: rules spanning several keys.
template <class T>
using Check = std::function<void(Ctx &, const toml::table &, const std::string &path, T &)>;

enum class Need { optional, required };

template <class T> struct Field {
  std::string_view key;
  Need need;
  Reader<T> read;
};

template <class T> struct Schema {
  std::vector<Field<T>> fields;
  Check<T> check = {};
};

template <class T>
void read_table(Ctx &ctx, const toml::table &tbl, const std::string &path, const Schema<T> &schema,
                T &obj) {
  // Unknown keys; the first in the file is reported (toml++ iterates in key order).
  const toml::key *unknown = nullptr;
  for (auto &&kv : tbl) {
    const toml::key &k = kv.first;
    const bool known = std::any_of(schema.fields.begin(), schema.fields.end(),
                                   [&](const Field<T> &f) { return f.key == k.str(); });
    const auto before = [](const toml::source_position &a, const toml::source_position &b) {
      return a.line != b.line ? a.line < b.line : a.column < b.column;
    };
    if (!known && (!unknown || before(k.source().begin, unknown->source().begin)))
      unknown = &k;
  }
  if (unknown) {
    std::string problem = path.empty() ? "unknown section" : "unknown key";
    std::string_view best;
    std::size_t best_distance = 3; // hints only within edit distance 2
    for (const auto &f : schema.fields) {
      const std::size_t d = edit_distance(unknown->str(), f.key);
      if (d < best_distance) {
        best_distance = d;
        best = f.key;
      }
    }
    if (!best.empty())
      problem += " (did you mean '" + std::string(best) + "'?)";
    ctx.fail(unknown->source(), join(path, unknown->str()), problem);
  }

  for (const auto &f : schema.fields) {
    const std::string key = join(path, f.key);
    if (const toml::node *n = tbl.get(f.key))
      f.read(ctx, *n, key, obj);
    else if (f.need == Need::required)
      ctx.fail(tbl.source(), key,
               path.empty() ? "missing required section" : "missing required key");
  }
  if (schema.check)
    schema.check(ctx, tbl, path, obj);
}

// Field readers, each storing through a member pointer.

template <class T> Reader<T> number(double T::*m, Range range = any_value) {
  return [m, range](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    obj.*m = get_number(ctx, n, key, range);
  };
}

template <class T> Reader<T> optional_number(std::optional<double> T::*m, Range range) {
  return [m, range](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    obj.*m = get_number(ctx, n, key, range);
  };
}

template <class T> Reader<T> integer(int T::*m, int lo, int hi) {
  return [m, lo, hi](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    obj.*m = get_integer(ctx, n, key, lo, hi);
  };
}

template <class T> Reader<T> boolean(bool T::*m) {
  return [m](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    obj.*m = get_bool(ctx, n, key);
  };
}

template <class T> Reader<T> name(std::string T::*m) {
  return [m](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    obj.*m = get_string(ctx, n, key);
    if ((obj.*m).empty())
      ctx.fail(n.source(), key, "must not be empty");
  };
}

template <class T> Reader<T> point(Vec3d T::*m, Components which = Components::all) {
  return [m, which](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    obj.*m = get_vec(ctx, n, key, which);
  };
}

template <class T, class E>
Reader<T> choice(E T::*m, std::vector<std::pair<std::string_view, E>> options) {
  return [m, options](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    const std::string s = get_string(ctx, n, key);
    std::string list;
    for (std::size_t i = 0; i < options.size(); ++i) {
      if (options[i].first == s) {
        obj.*m = options[i].second;
        return;
      }
      list += (i == 0                    ? ""
               : i + 1 == options.size() ? " or "
                                         : ", ") +
              std::string("'") + std::string(options[i].first) + "'";
    }
    ctx.fail(n.source(), key, "must be " + list + ", got '" + s + "'");
  };
}

/// A sub-table whose fields are stored in the same object (the sections of the case).
template <class T> Reader<T> section(const Schema<T> &schema) {
  return [&schema](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    const auto *t = n.as_table();
    if (!t)
      ctx.fail(n.source(), key, "expected a table ([" + key + "]), got " + type_name(n));
    read_table(ctx, *t, key, schema, obj);
  };
}

/// An optional sub-table stored as its own struct.
template <class T, class S> Reader<T> table(std::optional<S> T::*m, const Schema<S> &schema) {
  return [m, &schema](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    const auto *t = n.as_table();
    if (!t)
      ctx.fail(n.source(), key, "expected a table ([" + key + "]), got " + type_name(n));
    S s{};
    read_table(ctx, *t, key, schema, s);
    obj.*m = std::move(s);
  };
}

/// An array of tables ([[key]]), each stored as its own struct.
template <class T, class S> Reader<T> table_array(std::vector<S> T::*m, const Schema<S> &schema) {
  return [m, &schema](Ctx &ctx, const toml::node &n, const std::string &key, T &obj) {
    const auto *a = n.as_array();
    if (!a)
      ctx.fail(n.source(), key,
               "expected an array of tables ([[" + key + "]]), got " + type_name(n));
    for (std::size_t i = 0; i < a->size(); ++i) {
      const toml::node &e = *a->get(i);
      const auto *t = e.as_table();
      if (!t)
        ctx.fail(e.source(), indexed(key, i), "expected a table, got " + type_name(e));
      S s{};
      read_table(ctx, *t, indexed(key, i), schema, s);
      (obj.*m).push_back(std::move(s));
    }
  };
}

// Check hooks.

int vertical(int dimension) {
  return dimension == 2 ? 1 : 2;
}

std::string axis(int dimension, std::size_t i) {
  static constexpr const char *names2[] = {"x", "z"};
  static constexpr const char *names3[] = {"x", "y", "z"};
  return dimension == 2 ? names2[i] : names3[i];
}

const toml::node &child(const toml::table &t, std::string_view key) {
  return *t.get(key);
}

const toml::table &element(const toml::table &t, std::string_view key, std::size_t i) {
  return *t.get(key)->as_array()->get(i)->as_table();
}

template <class T>
void check_box(Ctx &ctx, const toml::table &tbl, const std::string &path, T &box) {
  for (std::size_t i = 0; i < static_cast<std::size_t>(ctx.dimension); ++i) {
    if (!(box.min[i] < box.max[i])) {
      const std::string a = axis(ctx.dimension, i);
      ctx.fail(child(tbl, "max").source(), join(path, "max"),
               "must be > min in every component, got max." + a + " = " + fmt(box.max[i]) +
                   " <= min." + a + " = " + fmt(box.min[i]));
    }
  }
}

void check_scene(Ctx &ctx, const toml::table &, const std::string &, Case &c) {
  ctx.dimension = c.dimension;
  if (c.dimension == 2)
    c.gravity = {0.0, -9.81, 0.0}; // the default, with the vertical as component 1
}

void check_fluid_block(Ctx &ctx, const toml::table &tbl, const std::string &path,
                       FluidBlockSpec &b) {
  check_box(ctx, tbl, path, b);
  if (b.surface_amplitude > 0.0) {
    const auto &where = child(tbl, "surface_amplitude").source();
    const std::string key = join(path, "surface_amplitude");
    if (b.surface_wavelength == 0.0)
      ctx.fail(where, key, "needs surface_wavelength > 0");
    const int v = vertical(ctx.dimension);
    const double height = b.max[v] - b.min[v];
    if (!(b.surface_amplitude < height))
      ctx.fail(where, key,
               "must be < the block height " + fmt(height) + ", got " + fmt(b.surface_amplitude));
  }
}

void check_geometry(Ctx &ctx, const toml::table &tbl, const std::string &path, Case &c) {
  if (c.hull && !c.tank)
    ctx.fail(child(tbl, "hull").source(), join(path, "hull"),
             "needs a [geometry.tank] to be placed in");
  if (!c.tank) {
    if (c.fluid.empty())
      ctx.fail(tbl.source(), join(path, "fluid"),
               "missing required key (a case without [geometry.tank] needs at least one "
               "[[geometry.fluid]] block)");
    return;
  }
  const TankSpec &tank = *c.tank;
  const auto inside = [&](std::string_view list, std::size_t k, const Vec3d &min,
                          const Vec3d &max) {
    const toml::table &t = element(tbl, list, k);
    const std::string p = indexed(join(path, list), k);
    for (std::size_t i = 0; i < static_cast<std::size_t>(ctx.dimension); ++i) {
      const std::string a = axis(ctx.dimension, i);
      if (min[i] < tank.min[i])
        ctx.fail(child(t, "min").source(), join(p, "min"),
                 "outside the tank: min." + a + " = " + fmt(min[i]) + " < tank min." + a + " = " +
                     fmt(tank.min[i]));
      if (max[i] > tank.max[i])
        ctx.fail(child(t, "max").source(), join(p, "max"),
                 "outside the tank: max." + a + " = " + fmt(max[i]) + " > tank max." + a + " = " +
                     fmt(tank.max[i]));
    }
  };
  const int v = vertical(ctx.dimension);
  for (std::size_t k = 0; k < c.fluid.size(); ++k) {
    const FluidBlockSpec &b = c.fluid[k];
    inside("fluid", k, b.min, b.max);
    const double top = b.max[v] + b.surface_amplitude;
    if (top > tank.max[v])
      ctx.fail(child(element(tbl, "fluid", k), "surface_amplitude").source(),
               join(indexed(join(path, "fluid"), k), "surface_amplitude"),
               "the block's crest max.z + surface_amplitude = " + fmt(top) +
                   " is above the tank top max.z = " + fmt(tank.max[v]));
  }
  for (std::size_t k = 0; k < c.obstacles.size(); ++k)
    inside("obstacle", k, c.obstacles[k].min, c.obstacles[k].max);
}

void check_output(Ctx &ctx, const toml::table &tbl, const std::string &path, Case &c) {
  // Probe and gauge names label the monitor columns: unique across both kinds.
  std::map<std::string, std::string> used; // name -> key of its first use
  const auto unique = [&](std::string_view list, std::size_t k, const std::string &name) {
    const std::string key = join(indexed(join(path, list), k), "name");
    const auto [it, inserted] = used.emplace(name, key);
    if (!inserted)
      ctx.fail(child(element(tbl, list, k), "name").source(), key,
               "duplicate name '" + name + "' (already used by " + it->second + ")");
  };
  for (std::size_t k = 0; k < c.pressure_probes.size(); ++k)
    unique("pressure_probe", k, c.pressure_probes[k].name);
  for (std::size_t k = 0; k < c.wave_gauges.size(); ++k)
    unique("wave_gauge", k, c.wave_gauges[k].name);
}

// [geometry.hull]: 3D only; the mesh path is resolved against the case file's folder.
void check_hull(Ctx &ctx, const toml::table &tbl, const std::string &path, HullSpec &h) {
  if (ctx.dimension != 3)
    ctx.fail(tbl.source(), path, "a hull needs a 3D case (scene.dimension = 3)");
  if (h.file.is_relative())
    h.file = std::filesystem::path(ctx.file).parent_path() / h.file;
  if (!h.pivot)
    h.pivot = Vec3d{0.5 * h.lpp, 0.0, 0.0};
}

// Rules between [open_boundary], [geometry] and [numerics] (read before it).
void check_root(Ctx &ctx, const toml::table &tbl, const std::string &, Case &c) {
  if (c.background_pressure > 0 && (!c.tank || c.tank->open_top))
    ctx.fail(child(*tbl.get("fluid")->as_table(), "background_pressure").source(),
             "fluid.background_pressure",
             "needs a closed tank ([geometry.tank] open_top = false): a free surface has p = 0");
  if (!c.open_boundary)
    return;
  const toml::table &ob = *tbl.get("open_boundary")->as_table();
  const OpenBoundarySpec &o = *c.open_boundary;
  if (!c.tank)
    ctx.fail(ob.source(), "open_boundary",
             "needs a [geometry.tank]: the buffers are slabs at its two x faces");
  const TankSpec &tank = *c.tank;
  // A no-slip wall meets the uniform inflow at a corner the model cannot resolve: the rigid
  // buffer pushes the fluid at rest on the wall through it (measured: a 2D channel at Re = 10
  // lost a third of its particles into the walls within 12 s). No-slip solids inside the tank
  // (a cylinder, the hull) are fine.
  if (tank.slip == Slip::no_slip)
    ctx.fail(child(*tbl.get("geometry")->as_table()->get("tank")->as_table(), "slip").source(),
             "geometry.tank.slip",
             "a no-slip tank cannot have open boundaries (the uniform inflow would push the fluid "
             "at rest on the walls through them); use slip = \"free-slip\"");
  const double support = 2.0 * c.h_over_dx * c.dx;
  for (const char *key : {"inflow_length", "outflow_length"}) {
    const double len =
        std::string_view(key) == "inflow_length" ? o.inflow_length : o.outflow_length;
    if (len < support * (1.0 - 1e-9))
      ctx.fail(child(ob, key).source(), join("open_boundary", key),
               "must be at least the kernel support 2h = " + fmt(support) + " m, got " + fmt(len));
  }
  if (o.inflow_length + o.outflow_length >= tank.max[0] - tank.min[0])
    ctx.fail(child(ob, "outflow_length").source(), "open_boundary.outflow_length",
             "the inflow and outflow buffers overlap: inflow_length + outflow_length = " +
                 fmt(o.inflow_length + o.outflow_length) + " m >= the tank length " +
                 fmt(tank.max[0] - tank.min[0]) + " m");
  const int v = vertical(ctx.dimension);
  if (!(o.water_level > tank.min[v] && o.water_level <= tank.max[v]))
    ctx.fail(child(ob, "water_level").source(), "open_boundary.water_level",
             "must lie inside the tank (" + fmt(tank.min[v]) + ", " + fmt(tank.max[v]) + "], got " +
                 fmt(o.water_level));
  if (o.side == OpenBoundarySpec::Side::pressure) {
    if (ctx.dimension != 3)
      ctx.fail(child(ob, "side").source(), "open_boundary.side",
               "\"pressure\" is the tank's y-max face, which only a 3D tank has");
    if (o.inflow == OpenBoundarySpec::Inflow::characteristic)
      ctx.fail(child(ob, "side").source(), "open_boundary.side",
               "\"pressure\" cannot go with inflow = \"characteristic\" (its level is "
               "measured over the tank's width, which the side buffer would enter)");
  }
  if (o.outflow_level && !(*o.outflow_level > tank.min[v] && *o.outflow_level <= o.water_level))
    ctx.fail(child(ob, "outflow_level").source(), "open_boundary.outflow_level",
             "must lie between the tank's floor and water_level (" + fmt(tank.min[v]) + ", " +
                 fmt(o.water_level) + "], got " + fmt(*o.outflow_level));
  // sph-post measures heights from the still-water level: the inflow's, unless [post] says.
  const toml::table *post = tbl.get("post") ? tbl.get("post")->as_table() : nullptr;
  if (!post || !post->get("water_level"))
    c.post.water_level = o.water_level;
}

const std::vector<std::pair<std::string_view, Slip>> slips = {{"no-slip", Slip::no_slip},
                                                              {"free-slip", Slip::free_slip}};
const std::vector<std::pair<std::string_view, ObstacleShape>> obstacle_shapes = {
    {"box", ObstacleShape::box}, {"cylinder", ObstacleShape::cylinder}};

void check_obstacle(Ctx &ctx, const toml::table &tbl, const std::string &path, ObstacleSpec &o) {
  check_box(ctx, tbl, path, o);
  if (o.shape != ObstacleShape::cylinder)
    return;
  // The circle lies in the plane of x and the vertical: its bounding square there.
  const int v = vertical(ctx.dimension);
  const double dx = o.max[0] - o.min[0], dz = o.max[v] - o.min[v];
  if (std::abs(dx - dz) > 1e-9 * std::max(dx, dz))
    ctx.fail(child(tbl, "max").source(), join(path, "max"),
             "a cylinder's box must be square in x and " + axis(ctx.dimension, v) +
                 " (its diameter), got " + fmt(dx) + " by " + fmt(dz) + " m");
}

const Schema<Case> &case_schema() {
  using R = Need;
  static const Schema<Case> scene{{
                                      {"name", R::required, name(&Case::name)},
                                      {"dimension", R::required, integer(&Case::dimension, 2, 3)},
                                  },
                                  check_scene};
  static const Schema<Case> fluid{{
      {"density", R::optional, number(&Case::density, positive)},
      {"gravity", R::optional, point(&Case::gravity)},
      {"expected_velocity", R::optional, number(&Case::expected_velocity, non_negative)},
      {"expected_depth", R::optional, number(&Case::expected_depth, non_negative)},
      {"sound_speed_factor", R::optional, number(&Case::sound_speed_factor, positive)},
      {"sound_speed", R::optional, optional_number(&Case::sound_speed, positive)},
      {"kinematic_viscosity", R::optional, number(&Case::kinematic_viscosity, non_negative)},
      {"background_pressure", R::optional, number(&Case::background_pressure, non_negative)},
  }};
  static const Schema<TankSpec> tank{
      {
          {"min", R::required, point(&TankSpec::min)},
          {"max", R::required, point(&TankSpec::max)},
          {"open_top", R::optional, boolean(&TankSpec::open_top)},
          {"slip", R::optional, choice(&TankSpec::slip, slips)},
          {"symmetry_min_y", R::optional, boolean(&TankSpec::symmetry_min_y)},
      },
      check_box<TankSpec>};
  static const Schema<FluidBlockSpec> fluid_block{
      {
          {"min", R::required, point(&FluidBlockSpec::min)},
          {"max", R::required, point(&FluidBlockSpec::max)},
          {"surface_amplitude", R::optional,
           number(&FluidBlockSpec::surface_amplitude, non_negative)},
          {"surface_wavelength", R::optional,
           number(&FluidBlockSpec::surface_wavelength, non_negative)},
      },
      check_fluid_block};
  static const Schema<ObstacleSpec> obstacle{
      {
          {"name", R::optional, name(&ObstacleSpec::name)},
          {"min", R::required, point(&ObstacleSpec::min)},
          {"max", R::required, point(&ObstacleSpec::max)},
          {"shape", R::optional, choice(&ObstacleSpec::shape, obstacle_shapes)},
          {"slip", R::optional, choice(&ObstacleSpec::slip, slips)},
      },
      check_obstacle};
  static const Schema<HullSpec> hull{
      {
          {"file", R::required,
           [](Ctx &ctx, const toml::node &n, const std::string &key, HullSpec &h) {
             h.file = get_string(ctx, n, key);
             if (h.file.empty())
               ctx.fail(n.source(), key, "must not be empty");
           }},
          {"scale", R::optional, number(&HullSpec::scale, positive)},
          {"lpp", R::required, number(&HullSpec::lpp, positive)},
          {"trim_deg", R::optional, number(&HullSpec::trim_deg, closed(-45.0, 45.0))},
          {"pivot", R::optional,
           [](Ctx &ctx, const toml::node &n, const std::string &key, HullSpec &h) {
             h.pivot = get_vec(ctx, n, key, Components::all);
           }},
          {"sinkage", R::optional, number(&HullSpec::sinkage)},
          {"fp_position", R::required, point(&HullSpec::fp_position)},
          {"extrude_to", R::optional, optional_number(&HullSpec::extrude_to, any_value)},
          {"cap_deck", R::optional, boolean(&HullSpec::cap_deck)},
          {"max_hole_edges", R::optional, integer(&HullSpec::max_hole_edges, 0, INT_MAX)},
          {"slip", R::optional, choice(&HullSpec::slip, slips)},
      },
      check_hull};
  static const Schema<Case> geometry{
      {
          {"dx", R::required, number(&Case::dx, positive)},
          {"tank", R::optional, table(&Case::tank, tank)},
          {"fluid", R::optional, table_array(&Case::fluid, fluid_block)},
          {"obstacle", R::optional, table_array(&Case::obstacles, obstacle)},
          {"hull", R::optional, table(&Case::hull, hull)},
      },
      check_geometry};
  static const Schema<Case> numerics{{
      {"h_over_dx", R::optional, number(&Case::h_over_dx, closed(1.0, 3.0))},
      {"integrator", R::optional,
       choice(&Case::integrator,
              {{"rk4", Integrator::rk4}, {"symplectic", Integrator::symplectic}})},
      {"cfl", R::optional, number(&Case::cfl, closed(0.0, 3.0))},
      {"delta", R::optional, number(&Case::delta, non_negative)},
      {"alpha", R::optional, number(&Case::alpha, non_negative)},
      {"density_gradient", R::optional,
       choice(&Case::density_gradient, {{"every_stage", DensityGradientUpdate::every_stage},
                                        {"step_start", DensityGradientUpdate::step_start}})},
      {"blowup_speed", R::optional, number(&Case::blowup_speed, Range{0.0, 10.0, true, false})},
      {"blowup_density", R::optional, number(&Case::blowup_density, Range{0.0, 1.0, true, false})},
      {"negative_pressure_treatment", R::optional, boolean(&Case::negative_pressure_treatment)},
      {"wall_tension", R::optional, boolean(&Case::wall_tension)},
      {"t_end", R::required, number(&Case::t_end, positive)},
      {"threads", R::optional, integer(&Case::threads, 0, INT_MAX)},
  }};
  static const Schema<PressureProbeSpec> pressure_probe{{
      {"name", R::required, name(&PressureProbeSpec::name)},
      {"position", R::required, point(&PressureProbeSpec::position)},
  }};
  static const Schema<WaveGaugeSpec> wave_gauge{{
      {"name", R::required, name(&WaveGaugeSpec::name)},
      {"position", R::required, point(&WaveGaugeSpec::position, Components::horizontal)},
  }};
  static const Schema<Case> output{
      {
          {"snapshot_interval", R::optional, number(&Case::snapshot_interval, non_negative)},
          {"monitor_interval", R::optional, number(&Case::monitor_interval, non_negative)},
          {"front_position", R::optional, boolean(&Case::front_position)},
          {"pressure_probe", R::optional, table_array(&Case::pressure_probes, pressure_probe)},
          {"wave_gauge", R::optional, table_array(&Case::wave_gauges, wave_gauge)},
      },
      check_output};
  static const Schema<OpenBoundarySpec> open_boundary{{
      {"velocity", R::required, number(&OpenBoundarySpec::velocity, positive)},
      {"ramp_time", R::optional, number(&OpenBoundarySpec::ramp_time, non_negative)},
      {"inflow_length", R::required, number(&OpenBoundarySpec::inflow_length, positive)},
      {"outflow_length", R::required, number(&OpenBoundarySpec::outflow_length, positive)},
      {"water_level", R::required, number(&OpenBoundarySpec::water_level, non_negative)},
      {"outflow_level", R::optional,
       optional_number(&OpenBoundarySpec::outflow_level, non_negative)},
      {"inflow", R::optional,
       choice(&OpenBoundarySpec::inflow,
              {{"fixed", OpenBoundarySpec::Inflow::fixed},
               {"characteristic", OpenBoundarySpec::Inflow::characteristic}})},
      {"side", R::optional,
       choice(&OpenBoundarySpec::side, {{"wall", OpenBoundarySpec::Side::wall},
                                        {"pressure", OpenBoundarySpec::Side::pressure}})},
  }};
  // [post] belongs to sph-post (libpost); positions in its product frame (see PostSpec).
  static const Schema<PostGaugeSpec> post_gauge{{
      {"name", R::required, name(&PostGaugeSpec::name)},
      {"position", R::required, point(&PostGaugeSpec::position, Components::horizontal)},
      {"group", R::optional, name(&PostGaugeSpec::group)},
  }};
  const auto horizontal_point = [](std::optional<Vec3d> PostSpec::*m) -> Reader<PostSpec> {
    return [m](Ctx &ctx, const toml::node &n, const std::string &key, PostSpec &p) {
      p.*m = get_vec(ctx, n, key, Components::horizontal);
    };
  };
  static const Schema<PostSpec> post{{
      {"particles", R::optional, boolean(&PostSpec::particles)},
      {"free_surface", R::optional, boolean(&PostSpec::free_surface)},
      {"gauges", R::optional, boolean(&PostSpec::gauges)},
      {"mean_map", R::optional, boolean(&PostSpec::mean_map)},
      {"slices", R::optional, boolean(&PostSpec::slices)},
      {"hull_profile", R::optional, boolean(&PostSpec::hull_profile)},
      {"breaking", R::optional, boolean(&PostSpec::breaking)},
      {"forces", R::optional, boolean(&PostSpec::forces)},
      {"x_fp", R::optional, number(&PostSpec::x_fp)},
      {"x_direction", R::optional, choice(&PostSpec::x_direction, {{"+x", 1}, {"-x", -1}})},
      {"y_centreplane", R::optional, number(&PostSpec::y_centreplane)},
      {"water_level", R::optional, number(&PostSpec::water_level)},
      {"lpp", R::optional, number(&PostSpec::lpp, non_negative)},
      {"grid_spacing", R::optional, number(&PostSpec::grid_spacing, non_negative)},
      {"kcs_table2", R::optional, boolean(&PostSpec::kcs_table2)},
      {"gauge", R::optional, table_array(&PostSpec::gauges_list, post_gauge)},
      {"mean_map_start", R::optional, number(&PostSpec::mean_map_start, non_negative)},
      {"mean_map_end", R::optional, number(&PostSpec::mean_map_end, non_negative)},
      {"mean_map_min", R::optional, horizontal_point(&PostSpec::mean_map_min)},
      {"mean_map_max", R::optional, horizontal_point(&PostSpec::mean_map_max)},
      {"slice_x", R::optional,
       [](Ctx &ctx, const toml::node &n, const std::string &key, PostSpec &p) {
         const auto *a = n.as_array();
         if (!a)
           ctx.fail(n.source(), key, "expected an array of numbers, got " + type_name(n));
         for (std::size_t i = 0; i < a->size(); ++i)
           p.slice_x.push_back(get_number(ctx, *a->get(i), indexed(key, i)));
       }},
      {"hull_x_min", R::optional, optional_number(&PostSpec::hull_x_min, any_value)},
      {"hull_x_max", R::optional, optional_number(&PostSpec::hull_x_max, any_value)},
      {"hull_body", R::optional, integer(&PostSpec::hull_body, -1, 255)},
  }};
  // Reads [post] into Case::post, then the rules that need [geometry] (read before it).
  const Reader<Case> post_section = [](Ctx &ctx, const toml::node &n, const std::string &key,
                                       Case &c) {
    const auto *t = n.as_table();
    if (!t)
      ctx.fail(n.source(), key, "expected a table ([" + key + "]), got " + type_name(n));
    read_table(ctx, *t, key, post, c.post);
    const PostSpec &p = c.post;
    const auto where = [&](std::string_view k) {
      return t->get(k) ? t->get(k)->source() : t->source();
    };
    if (p.grid_spacing > 0.5 * c.dx * (1 + 1e-9))
      ctx.fail(where("grid_spacing"), join(key, "grid_spacing"),
               "must be at most dx/2 = " + fmt(0.5 * c.dx) + " m, got " + fmt(p.grid_spacing));
    if (p.gauges && !p.kcs_table2 && p.gauges_list.empty())
      ctx.fail(where("gauges"), join(key, "gauges"),
               "needs kcs_table2 = true or at least one [[post.gauge]]");
    if (p.kcs_table2 && ctx.dimension != 3)
      ctx.fail(where("kcs_table2"), join(key, "kcs_table2"), "the Table 2 gauges are 3D (x, y)");
    if (p.slices && p.slice_x.empty())
      ctx.fail(where("slices"), join(key, "slices"), "needs slice_x = [x_p, ...] (m)");
    if (p.mean_map_end > 0 && p.mean_map_end < p.mean_map_start)
      ctx.fail(where("mean_map_end"), join(key, "mean_map_end"),
               "must be >= mean_map_start = " + fmt(p.mean_map_start) +
                   " (or 0: the last snapshot)");
    if (p.mean_map_min.has_value() != p.mean_map_max.has_value())
      ctx.fail(where(p.mean_map_min ? "mean_map_min" : "mean_map_max"),
               join(key, p.mean_map_min ? "mean_map_max" : "mean_map_min"),
               "mean_map_min and mean_map_max go together");
    if (p.mean_map_min)
      for (int i = 0; i < ctx.dimension - 1; ++i)
        if (!((*p.mean_map_min)[i] < (*p.mean_map_max)[i]))
          ctx.fail(where("mean_map_max"), join(key, "mean_map_max"),
                   "must be > mean_map_min in every component");
    std::map<std::string, std::string> used;
    for (std::size_t k = 0; k < p.gauges_list.size(); ++k) {
      const std::string gk = join(indexed(join(key, "gauge"), k), "name");
      const auto [it, inserted] = used.emplace(p.gauges_list[k].name, gk);
      if (!inserted)
        ctx.fail(child(element(*t, "gauge", k), "name").source(), gk,
                 "duplicate name '" + p.gauges_list[k].name + "' (already used by " + it->second +
                     ")");
    }
  };
  // [scene] first: the dimension decides the length of every point.
  static const Schema<Case> root{
      {
          {"scene", R::required, section(scene)},
          {"fluid", R::optional, section(fluid)},
          {"geometry", R::required, section(geometry)},
          {"numerics", R::required, section(numerics)},
          {"open_boundary", R::optional, table(&Case::open_boundary, open_boundary)},
          {"output", R::optional, section(output)},
          {"post", R::optional, post_section},
      },
      check_root};
  return root;
}

} // namespace

Case parse_case(const std::string &text, const std::filesystem::path &name) {
  Ctx ctx{name.string()};
  toml::table root;
  try {
    root = toml::parse(std::string_view(text), std::string_view(ctx.file));
  } catch (const toml::parse_error &e) {
    throw CaseError(location(ctx.file, e.source()) + ": " + std::string(e.description()));
  }
  Case c;
  c.file = name;
  c.source_text = text;
  read_table(ctx, root, "", case_schema(), c);
  return c;
}

Case read_case(const std::filesystem::path &file) {
  std::error_code ec;
  if (std::filesystem::is_directory(file, ec))
    throw CaseError(file.string() + ": cannot read case file: is a directory");
  std::ifstream in(file, std::ios::binary);
  if (!in)
    throw CaseError(file.string() + ": cannot open case file: " + std::strerror(errno));
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad())
    throw CaseError(file.string() + ": cannot read case file");
  Case c = parse_case(text.str(), file);
  c.file = file;
  return c;
}

std::vector<std::string> still_level_notes(const Case &c) {
  std::vector<std::string> notes;
  if (!c.open_boundary || c.fluid.empty())
    return notes;
  const int v = c.dimension - 1;
  const double level = c.open_boundary->water_level;
  std::size_t k = 0;
  for (std::size_t i = 1; i < c.fluid.size(); ++i)
    if (c.fluid[i].max[v] > c.fluid[k].max[v])
      k = i;
  const double top = c.fluid[k].max[v];
  const double tol = 1e-9 * std::max(1.0, std::abs(level));
  char diff[32];
  std::snprintf(diff, sizeof diff, "%.4g", std::abs(top - level));
  if (std::abs(top - level) > tol)
    notes.push_back(
        "the water in the tank starts at z = " + fmt(top) + " (the top of geometry.fluid[" +
        std::to_string(k) + "]), " + diff + " m " + (top > level ? "above" : "below") +
        " open_boundary.water_level = " + fmt(level) + ", the level the inflow fills to");
  if (std::abs(c.post.water_level - level) > tol)
    notes.push_back(
        "post.water_level = " + fmt(c.post.water_level) +
        ": sph-post's heights are measured from it, not from open_boundary.water_level = " +
        fmt(level));
  return notes;
}

std::vector<PostGaugeSpec> kcs_table2_gauges() {
  // Xu, Sun et al. (2024), Table 2: x from the FP towards the stern, y from the centreplane [m].
  static const double xs[5] = {0.000, 0.304, 0.850, 1.518, 2.732};
  static const double ys[5][3] = {{0.188, 0.607, 0.996},
                                  {0.304, 0.716, 1.105},
                                  {0.437, 0.826, 1.214},
                                  {0.467, 0.871, 1.275},
                                  {0.467, 0.871, 1.275}};
  std::vector<PostGaugeSpec> g;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 3; ++j) {
      char group[32];
      std::snprintf(group, sizeof group, "x%.3f", xs[i]);
      g.push_back({"WG" + std::to_string(3 * i + j + 1), {xs[i], ys[i][j], 0.0}, group, true});
    }
  return g;
}

std::vector<PostGaugeSpec> post_gauges(const PostSpec &p) {
  std::vector<PostGaugeSpec> g;
  if (p.kcs_table2)
    g = kcs_table2_gauges();
  g.insert(g.end(), p.gauges_list.begin(), p.gauges_list.end());
  return g;
}

double sound_speed(const Case &c) {
  if (c.sound_speed)
    return *c.sound_speed;
  // Eq. 2: c0 = factor * max(U_max, sqrt(P_max / rho0)) with P_max = rho0 |g| H.
  const double g = std::hypot(c.gravity[0], c.gravity[1], c.gravity[2]);
  const double c0 =
      c.sound_speed_factor * std::max(c.expected_velocity, std::sqrt(g * c.expected_depth));
  if (!(c0 > 0.0))
    throw CaseError((c.file.empty() ? std::string("case") : c.file.string()) +
                    ": fluid.sound_speed: cannot be derived from Eq. 2 because "
                    "fluid.expected_velocity and |gravity| * fluid.expected_depth are both 0; "
                    "set one of them, or fluid.sound_speed");
  return c0;
}

} // namespace sph
