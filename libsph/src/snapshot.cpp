// HDF5 snapshots and the XDMF index; see sph/snapshot.hpp for the layout.
#include "sph/snapshot.hpp"
#include "sph/solid_distance.hpp"

#include <hdf5.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <system_error>
#include <type_traits>
#include <utility>

namespace sph {

SnapshotError::SnapshotError(const std::filesystem::path &file, const std::string &problem)
    : std::runtime_error("snapshot '" + file.string() + "': " + problem), file_(file) {}

std::filesystem::path tmp_name(const std::filesystem::path &file) {
  std::filesystem::path t = file;
  t += ".tmp";
  return t;
}

namespace {

namespace fs = std::filesystem;

// ---- HDF5 plumbing ------------------------------------------------------------------------

// A file whose close failed (a full disk) stays in HDF5's table, and HDF5 1.10's clean-up at
// exit crashes on it (SIGSEGV in H5F__close_cb), which turned a clear error into exit status 139.
// So no clean-up at exit: every file is closed where it is written or read. H5dont_atexit must
// come before the library's first call: here, before main, so that a program's own HDF5 calls
// (the tests craft files) cannot come first.
[[maybe_unused]] const bool hdf5_no_atexit = H5dont_atexit() >= 0;

/// Stops HDF5 from printing its error stack; errors are reported through SnapshotError.
void silence_hdf5() {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
}

/// The most specific message on HDF5's error stack (empty if none), then clears the stack.
std::string hdf5_detail() {
  std::string out;
  auto walk = [](unsigned, const H5E_error2_t *e, void *data) -> herr_t {
    auto *s = static_cast<std::string *>(data);
    if (!s->empty())
      return 0;
    if (e->desc && *e->desc) {
      *s = e->desc;
    } else {
      char buf[256] = {};
      if (H5Eget_msg(e->min_num, nullptr, buf, sizeof buf) > 0)
        *s = buf;
    }
    return 0;
  };
  H5Ewalk2(H5E_DEFAULT, H5E_WALK_UPWARD, walk, &out);
  H5Eclear2(H5E_DEFAULT);
  // A failed system call comes as "file write failed: time = ..., error message = 'File too
  // large', buf = ...": its head and the system's message are what a user needs.
  const std::string key = "error message = '";
  const auto at = out.find(key), head = out.find(':');
  if (at != std::string::npos && head != std::string::npos && head < at) {
    const auto end = out.find('\'', at + key.size());
    out = out.substr(0, head) + ": " + out.substr(at + key.size(), end - at - key.size());
  }
  for (char &ch : out)
    if (ch == '\n')
      ch = ' ';
  return out;
}

std::string with_detail(std::string problem) {
  const std::string d = hdf5_detail();
  if (!d.empty())
    problem += " (HDF5: " + d + ")";
  return problem;
}

/// Owns one hid_t and closes it with the matching H5?close on every path.
class Hid {
public:
  using Closer = herr_t (*)(hid_t);
  Hid() = default;
  Hid(hid_t id, Closer c) : id_(id), close_(c) {}
  Hid(const Hid &) = delete;
  Hid &operator=(const Hid &) = delete;
  Hid(Hid &&o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
  Hid &operator=(Hid &&o) noexcept {
    if (this != &o) {
      reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      close_ = o.close_;
    }
    return *this;
  }
  ~Hid() { reset(); }

  hid_t get() const { return id_; }
  operator hid_t() const { return id_; }

  /// Closes now and reports the status (a failing H5Fclose means data may not be on disk).
  herr_t close() {
    herr_t r = 0;
    if (id_ >= 0 && close_)
      r = close_(id_);
    id_ = H5I_INVALID_HID;
    return r;
  }

private:
  void reset() noexcept {
    if (id_ >= 0 && close_)
      close_(id_);
    id_ = H5I_INVALID_HID;
  }
  hid_t id_ = H5I_INVALID_HID;
  Closer close_ = nullptr;
};

/// Error context: the file reported in messages.
struct Ctx {
  const fs::path &file;

  [[noreturn]] void fail(const std::string &problem) const { throw SnapshotError(file, problem); }
  [[noreturn]] void fail_h5(const std::string &problem) const {
    throw SnapshotError(file, with_detail(problem));
  }
  Hid check(hid_t id, Hid::Closer c, const std::string &what) const {
    if (id < 0)
      fail_h5(what);
    return Hid(id, c);
  }
  void check(herr_t r, const std::string &what) const {
    if (r < 0)
      fail_h5(what);
  }
};

template <class T> struct H5Type;
template <> struct H5Type<float> {
  static hid_t mem() { return H5T_NATIVE_FLOAT; }
  static hid_t file() { return H5T_IEEE_F32LE; }
  static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <> struct H5Type<double> {
  static hid_t mem() { return H5T_NATIVE_DOUBLE; }
  static hid_t file() { return H5T_IEEE_F64LE; }
  static constexpr H5T_class_t cls = H5T_FLOAT;
};
template <> struct H5Type<std::uint8_t> {
  static hid_t mem() { return H5T_NATIVE_UINT8; }
  static hid_t file() { return H5T_STD_U8LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <> struct H5Type<std::uint32_t> {
  static hid_t mem() { return H5T_NATIVE_UINT32; }
  static hid_t file() { return H5T_STD_U32LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <> struct H5Type<std::int64_t> {
  static hid_t mem() { return H5T_NATIVE_INT64; }
  static hid_t file() { return H5T_STD_I64LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};
template <> struct H5Type<int> {
  static hid_t mem() { return H5T_NATIVE_INT; }
  static hid_t file() { return H5T_STD_I32LE; }
  static constexpr H5T_class_t cls = H5T_INTEGER;
};

const char *class_name(H5T_class_t c) {
  switch (c) {
  case H5T_INTEGER: return "integer";
  case H5T_FLOAT: return "floating-point";
  case H5T_STRING: return "string";
  default: return "other";
  }
}

// ---- writing ------------------------------------------------------------------------------

constexpr hsize_t chunk_rows = 65536;

bool deflate_available() {
  if (H5Zfilter_avail(H5Z_FILTER_DEFLATE) <= 0)
    return false;
  unsigned info = 0;
  if (H5Zget_filter_info(H5Z_FILTER_DEFLATE, &info) < 0)
    return false;
  return (info & H5Z_FILTER_CONFIG_ENCODE_ENABLED) != 0;
}

/// Creation properties of an object (`cls`: H5P_DATASET_CREATE, H5P_GROUP_CREATE,
/// H5P_FILE_CREATE) that keep no time stamps in its header: the same state writes the same
/// bytes, so that two snapshots compare with cmp.
Hid untimed(const Ctx &c, hid_t cls) {
  Hid pl = c.check(H5Pcreate(cls), H5Pclose, "cannot create property list");
  c.check(H5Pset_obj_track_times(pl, false), "cannot switch off time stamps");
  return pl;
}

/// Dataset creation properties for an n x cols per-particle dataset.
Hid particle_dcpl(const Ctx &c, hsize_t n, hsize_t cols, bool compress) {
  Hid dcpl = untimed(c, H5P_DATASET_CREATE);
  if (n == 0)
    return dcpl; // a chunk may not exceed a fixed extent of 0: contiguous, empty
  const std::array<hsize_t, 2> chunk{std::min(n, chunk_rows), cols};
  c.check(H5Pset_chunk(dcpl, cols > 1 ? 2 : 1, chunk.data()), "cannot set chunking");
  if (compress) {
    c.check(H5Pset_shuffle(dcpl), "cannot set shuffle filter");
    c.check(H5Pset_deflate(dcpl, 1), "cannot set deflate filter");
  }
  // A checksum per chunk: damaged particle data is an error on read, never a silent state.
  c.check(H5Pset_fletcher32(dcpl), "cannot set fletcher32 filter");
  return dcpl;
}

template <class T>
void write_dataset(const Ctx &c, hid_t loc, const char *name, const T *data, hsize_t n,
                   hsize_t cols, bool compress) {
  const std::array<hsize_t, 2> dims{n, cols};
  Hid space = c.check(H5Screate_simple(cols > 1 ? 2 : 1, dims.data(), nullptr), H5Sclose,
                      std::string("cannot create dataspace for '") + name + "'");
  Hid dcpl = particle_dcpl(c, n, cols, compress);
  Hid ds = c.check(H5Dcreate2(loc, name, H5Type<T>::file(), space, H5P_DEFAULT, dcpl, H5P_DEFAULT),
                   H5Dclose, std::string("cannot create dataset '") + name + "'");
  if (n > 0)
    c.check(H5Dwrite(ds, H5Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, data),
            std::string("cannot write dataset '") + name + "'");
  c.check(ds.close(), std::string("cannot close dataset '") + name + "'");
}

template <class T> void write_attr(const Ctx &c, hid_t loc, const char *name, T value) {
  Hid space = c.check(H5Screate(H5S_SCALAR), H5Sclose, "cannot create dataspace");
  Hid a = c.check(H5Acreate2(loc, name, H5Type<T>::file(), space, H5P_DEFAULT, H5P_DEFAULT),
                  H5Aclose, std::string("cannot create attribute '") + name + "'");
  c.check(H5Awrite(a, H5Type<T>::mem(), &value),
          std::string("cannot write attribute '") + name + "'");
}

/// A fixed-length UTF-8 string type of the text's length (at least 1; NUL padded).
Hid string_type(const Ctx &c, std::size_t len) {
  Hid t = c.check(H5Tcopy(H5T_C_S1), H5Tclose, "cannot create string type");
  c.check(H5Tset_size(t, std::max<std::size_t>(len, 1)), "cannot size string type");
  c.check(H5Tset_strpad(t, H5T_STR_NULLPAD), "cannot set string padding");
  c.check(H5Tset_cset(t, H5T_CSET_UTF8), "cannot set string character set");
  return t;
}

void write_string_attr(const Ctx &c, hid_t loc, const char *name, const std::string &s) {
  Hid t = string_type(c, s.size());
  const std::string buf = s.empty() ? std::string(1, '\0') : s;
  Hid space = c.check(H5Screate(H5S_SCALAR), H5Sclose, "cannot create dataspace");
  Hid a = c.check(H5Acreate2(loc, name, t, space, H5P_DEFAULT, H5P_DEFAULT), H5Aclose,
                  std::string("cannot create attribute '") + name + "'");
  c.check(H5Awrite(a, t, buf.data()), std::string("cannot write attribute '") + name + "'");
}

void write_string_dataset(const Ctx &c, hid_t loc, const char *name, const std::string &s) {
  Hid t = string_type(c, s.size());
  const std::string buf = s.empty() ? std::string(1, '\0') : s;
  Hid space = c.check(H5Screate(H5S_SCALAR), H5Sclose, "cannot create dataspace");
  Hid dcpl = untimed(c, H5P_DATASET_CREATE);
  Hid ds = c.check(H5Dcreate2(loc, name, t, space, H5P_DEFAULT, dcpl, H5P_DEFAULT), H5Dclose,
                   std::string("cannot create dataset '") + name + "'");
  c.check(H5Dwrite(ds, t, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf.data()),
          std::string("cannot write dataset '") + name + "'");
  c.check(ds.close(), std::string("cannot close dataset '") + name + "'");
}

/// Forces a file's (or directory's) contents to disk.
void sync_path(const Ctx &c, const fs::path &p, bool directory) {
  const int fd = ::open(p.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0) {
    if (directory)
      return; // best effort: some file systems refuse to open directories
    c.fail("cannot open '" + p.string() +
           "' to sync it: " + std::error_code(errno, std::generic_category()).message());
  }
  const int r = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (r != 0 && !directory)
    c.fail("cannot sync '" + p.string() +
           "': " + std::error_code(err, std::generic_category()).message());
}

/// Runs write(tmp) and renames tmp onto file; on any failure removes tmp and throws.
template <class F> void write_atomically(const fs::path &file, F &&write) {
  const Ctx c{file};
  const fs::path tmp = tmp_name(file);
  try {
    write(tmp);
    sync_path(c, tmp, false);
    fs::rename(tmp, file);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    try {
      throw;
    } catch (const SnapshotError &) {
      throw;
    } catch (const std::exception &e) {
      c.fail(std::string("write failed: ") + e.what());
    }
  }
  const fs::path dir = file.parent_path();
  sync_path(c, dir.empty() ? fs::path(".") : dir, true);
}

/// Creates `tmp` for writing in the HDF5 1.8 file format or later.
Hid create_file(const Ctx &c, const fs::path &tmp) {
  // The HDF5 1.8 file format or later: its superblock, object headers and link storage carry
  // checksums, which HDF5 verifies before parsing them. The earliest format has none, and the
  // fuzz test (tests/reliability) found damaged files of that format that crash HDF5 1.10 while it
  // parses a local heap; with checksums a damaged file is an error.
  Hid fapl = c.check(H5Pcreate(H5P_FILE_ACCESS), H5Pclose, "cannot create property list");
  c.check(H5Pset_libver_bounds(fapl, H5F_LIBVER_V18, H5F_LIBVER_LATEST),
          "cannot set the file format version");
  Hid fcpl = untimed(c, H5P_FILE_CREATE); // the root group's header
  return c.check(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, fcpl, fapl), H5Fclose,
                 "cannot create temporary file '" + tmp.string() + "'");
}

template <int D>
void write_snapshot_file(const Ctx &c, const fs::path &tmp, const ParticleStore<D> &ps,
                         const SnapshotMeta &meta) {
  const std::size_t n = ps.size();
  {
    bool ok = true;
    auto &self = const_cast<ParticleStore<D> &>(ps);
    self.for_each_state_field([&](auto &v) { ok = ok && v.size() == n; });
    if (!ok)
      c.fail("particle store fields have inconsistent lengths");
  }
  if (meta.dimension != 0 && meta.dimension != D)
    c.fail("meta.dimension is " + std::to_string(meta.dimension) + " but the store is " +
           std::to_string(D) + "-D");

  const bool compress = deflate_available();
  Hid f = create_file(c, tmp);
  {
    write_attr(c, f, "time", meta.time);
    write_attr(c, f, "step", meta.step);
    write_attr(c, f, "dx", meta.dx);
    write_attr(c, f, "h", meta.h);
    write_attr(c, f, "c0", meta.c0);
    write_attr(c, f, "rho0", meta.rho0);
    write_attr(c, f, "dimension", static_cast<int>(D));
    write_string_attr(c, f, "format", snapshot_format);
    write_string_attr(c, f, "case_name", meta.case_name);
    if (!meta.counters.empty()) {
      std::string text;
      char buf[64];
      for (const auto &[key, value] : meta.counters) {
        std::snprintf(buf, sizeof buf, " %.17g\n", value);
        text += key;
        text += buf;
      }
      write_string_attr(c, f, "counters", text);
    }
    write_string_dataset(c, f, "case", meta.case_text);

    Hid gcpl = untimed(c, H5P_GROUP_CREATE);
    Hid g = c.check(H5Gcreate2(f, "particles", H5P_DEFAULT, gcpl, H5P_DEFAULT), H5Gclose,
                    "cannot create group '/particles'");
    std::vector<Real> rows(n * D);
    auto interleave = [&](const std::array<std::vector<Real>, D> &a) {
      for (std::size_t i = 0; i < n; ++i)
        for (int d = 0; d < D; ++d)
          rows[i * D + d] = a[d][i];
      return rows.data();
    };
    write_dataset(c, g, "position", interleave(ps.pos), n, D, compress);
    write_dataset(c, g, "velocity", interleave(ps.vel), n, D, compress);
    write_dataset(c, g, "density", ps.rho.data(), n, 1, compress);
    write_dataset(c, g, "pressure", ps.p.data(), n, 1, compress);
    write_dataset(c, g, "mass", ps.mass.data(), n, 1, compress);
    write_dataset(c, g, "kind", ps.kind.data(), n, 1, compress);
    write_dataset(c, g, "body", ps.body.data(), n, 1, compress);
    write_dataset(c, g, "id", ps.id.data(), n, 1, compress);
    c.check(g.close(), "cannot close group '/particles'");
  }
  c.check(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush file");
  c.check(f.close(), "cannot close file");
}

// ---- reading ------------------------------------------------------------------------------

Hid open_file(const Ctx &c) {
  std::error_code ec;
  if (!fs::exists(c.file, ec))
    c.fail("cannot open: no such file");
  if (!fs::is_regular_file(c.file, ec))
    c.fail("cannot open: not a regular file");
  const htri_t is = H5Fis_hdf5(c.file.c_str());
  if (is < 0)
    c.fail_h5("cannot open file");
  if (is == 0)
    c.fail("not an HDF5 file");
  return c.check(H5Fopen(c.file.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose,
                 "cannot open HDF5 file (truncated or corrupt?)");
}

bool has_link(const Ctx &c, hid_t loc, const char *name) {
  const htri_t r = H5Lexists(loc, name, H5P_DEFAULT);
  if (r < 0)
    c.fail_h5(std::string("cannot look up '") + name + "'");
  return r > 0;
}

Hid open_attr(const Ctx &c, hid_t loc, const char *name) {
  const htri_t r = H5Aexists(loc, name);
  if (r < 0)
    c.fail_h5(std::string("cannot look up attribute '") + name + "'");
  if (r == 0)
    c.fail(std::string("missing attribute '") + name + "'");
  return c.check(H5Aopen(loc, name, H5P_DEFAULT), H5Aclose,
                 std::string("cannot open attribute '") + name + "'");
}

void check_scalar_space(const Ctx &c, hid_t space, const std::string &what) {
  if (space < 0)
    c.fail_h5("cannot get dataspace of " + what);
  if (H5Sget_simple_extent_npoints(space) != 1)
    c.fail(what + " is not a scalar");
}

template <class T> T read_attr(const Ctx &c, hid_t loc, const char *name) {
  const std::string what = std::string("attribute '") + name + "'";
  Hid a = open_attr(c, loc, name);
  Hid space(H5Aget_space(a), H5Sclose);
  check_scalar_space(c, space, what);
  Hid type = c.check(H5Aget_type(a), H5Tclose, "cannot get type of " + what);
  const H5T_class_t cls = H5Tget_class(type);
  if (cls != H5Type<T>::cls)
    c.fail(what + " has " + class_name(cls) + " type, expected " + class_name(H5Type<T>::cls));
  T v{};
  c.check(H5Aread(a, H5Type<T>::mem(), &v), "cannot read " + what);
  return v;
}

/// Reads a scalar string from an attribute (is_attr) or a dataset; fixed or variable length.
std::string read_string(const Ctx &c, hid_t obj, bool is_attr, const std::string &what) {
  Hid space(is_attr ? H5Aget_space(obj) : H5Dget_space(obj), H5Sclose);
  check_scalar_space(c, space, what);
  Hid type = c.check(is_attr ? H5Aget_type(obj) : H5Dget_type(obj), H5Tclose,
                     "cannot get type of " + what);
  if (H5Tget_class(type) != H5T_STRING)
    c.fail(what + " is not a string");
  const htri_t vlen = H5Tis_variable_str(type);
  if (vlen < 0)
    c.fail_h5("cannot inspect type of " + what);
  Hid mem = c.check(H5Tcopy(H5T_C_S1), H5Tclose, "cannot create string type");
  c.check(H5Tset_cset(mem, H5Tget_cset(type)), "cannot set string character set");
  auto rd = [&](void *buf) {
    return is_attr ? H5Aread(obj, mem, buf) : H5Dread(obj, mem, H5S_ALL, H5S_ALL, H5P_DEFAULT, buf);
  };
  if (vlen > 0) {
    c.check(H5Tset_size(mem, H5T_VARIABLE), "cannot size string type");
    char *p = nullptr;
    c.check(rd(&p), "cannot read " + what);
    std::string s = p ? std::string(p) : std::string();
    H5free_memory(p);
    return s;
  }
  const std::size_t size = H5Tget_size(type);
  if (size == 0)
    c.fail_h5("cannot get size of " + what);
  c.check(H5Tset_size(mem, size), "cannot size string type");
  c.check(H5Tset_strpad(mem, H5T_STR_NULLPAD), "cannot set string padding");
  std::string s(size, '\0');
  c.check(rd(s.data()), "cannot read " + what);
  s.resize(std::min(s.find('\0'), s.size()));
  return s;
}

std::string read_string_attr(const Ctx &c, hid_t loc, const char *name) {
  Hid a = open_attr(c, loc, name);
  return read_string(c, a, true, std::string("attribute '") + name + "'");
}

Hid open_dataset(const Ctx &c, hid_t loc, const std::string &path) {
  if (!has_link(c, loc, path.c_str()))
    c.fail("missing dataset '" + path + "'");
  Hid ds = c.check(H5Dopen2(loc, path.c_str(), H5P_DEFAULT), H5Dclose,
                   "'" + path + "' is not a readable dataset");
  return ds;
}

SnapshotMeta read_meta(const Ctx &c, hid_t f) {
  SnapshotMeta m;
  const std::string format = read_string_attr(c, f, "format");
  if (format != snapshot_format)
    c.fail("wrong format '" + format + "', expected '" + snapshot_format + "'");
  m.dimension = read_attr<int>(c, f, "dimension");
  if (m.dimension != 2 && m.dimension != 3)
    c.fail("invalid dimension " + std::to_string(m.dimension));
  m.time = read_attr<double>(c, f, "time");
  m.step = read_attr<std::int64_t>(c, f, "step");
  m.dx = read_attr<double>(c, f, "dx");
  m.h = read_attr<double>(c, f, "h");
  m.c0 = read_attr<double>(c, f, "c0");
  m.rho0 = read_attr<double>(c, f, "rho0");
  m.case_name = read_string_attr(c, f, "case_name");
  const htri_t has_counters = H5Aexists(f, "counters");
  if (has_counters < 0)
    c.fail_h5("cannot look up attribute 'counters'");
  if (has_counters > 0) {
    std::istringstream in(read_string_attr(c, f, "counters"));
    std::string line;
    while (std::getline(in, line)) {
      const auto sp = line.find(' ');
      char *end = nullptr;
      const double v = sp == std::string::npos ? 0.0 : std::strtod(line.c_str() + sp + 1, &end);
      if (sp == std::string::npos || sp == 0 || end == line.c_str() + sp + 1 || *end != '\0')
        c.fail("attribute 'counters': malformed line '" + line + "'");
      m.counters[line.substr(0, sp)] = v;
    }
  }
  Hid ds = open_dataset(c, f, "/case");
  m.case_text = read_string(c, ds, false, "dataset '/case'");
  return m;
}

/// Shape of a per-particle dataset: {rows, cols}; cols = 0 for a rank-1 dataset.
std::array<hsize_t, 2> shape_of(const Ctx &c, hid_t ds, const std::string &path) {
  Hid space = c.check(H5Dget_space(ds), H5Sclose, "cannot get dataspace of '" + path + "'");
  const int rank = H5Sget_simple_extent_ndims(space);
  if (rank < 0)
    c.fail_h5("cannot get rank of '" + path + "'");
  if (rank != 1 && rank != 2)
    c.fail("dataset '" + path + "' has rank " + std::to_string(rank));
  std::array<hsize_t, 2> dims{0, 0};
  c.check(H5Sget_simple_extent_dims(space, dims.data(), nullptr),
          "cannot get extent of '" + path + "'");
  if (rank == 1)
    dims[1] = 0;
  return dims;
}

/// Reads a per-particle dataset of n rows and `cols` columns (0: rank 1) into out.
template <class T>
void read_dataset(const Ctx &c, hid_t g, const char *name, hsize_t n, hsize_t cols,
                  std::vector<T> &out) {
  const std::string path = std::string("/particles/") + name;
  Hid ds = open_dataset(c, g, path); // the absolute path, so that messages name it in full
  const auto dims = shape_of(c, ds, path);
  if (cols == 0 && dims[1] != 0)
    c.fail("dataset '" + path + "' has rank 2, expected rank 1");
  if (cols != 0 && dims[1] == 0)
    c.fail("dataset '" + path + "' has rank 1, expected rank 2");
  if (cols != 0 && dims[1] != cols)
    c.fail("dataset '" + path + "' has " + std::to_string(dims[1]) + " columns, expected " +
           std::to_string(cols));
  if (dims[0] != n)
    c.fail("dataset '" + path + "' has " + std::to_string(dims[0]) +
           " rows, but '/particles/position' has " + std::to_string(n));
  Hid type = c.check(H5Dget_type(ds), H5Tclose, "cannot get type of '" + path + "'");
  const H5T_class_t cls = H5Tget_class(type);
  if (cls != H5Type<T>::cls)
    c.fail("dataset '" + path + "' has " + class_name(cls) + " type, expected " +
           class_name(H5Type<T>::cls));
  out.resize(n * std::max<hsize_t>(cols, 1));
  if (n > 0)
    c.check(H5Dread(ds, H5Type<T>::mem(), H5S_ALL, H5S_ALL, H5P_DEFAULT, out.data()),
            "cannot read dataset '" + path + "'");
}

std::size_t particle_count(const Ctx &c, hid_t f, int dimension) {
  if (!has_link(c, f, "particles"))
    c.fail("missing group '/particles'");
  Hid ds = open_dataset(c, f, "/particles/position");
  const auto dims = shape_of(c, ds, "/particles/position");
  if (dims[1] != static_cast<hsize_t>(dimension))
    c.fail("dataset '/particles/position' has shape " + std::to_string(dims[0]) + " x " +
           std::to_string(dims[1]) + ", expected N x " + std::to_string(dimension));
  return static_cast<std::size_t>(dims[0]);
}

} // namespace

// ---- public API -----------------------------------------------------------------------------

template <int D>
void write_snapshot(const std::filesystem::path &file, const ParticleStore<D> &ps,
                    const SnapshotMeta &meta) {
  silence_hdf5();
  const Ctx c{file};
  write_atomically(file, [&](const fs::path &tmp) { write_snapshot_file(c, tmp, ps, meta); });
}

template <int D>
void read_snapshot(const std::filesystem::path &file, ParticleStore<D> &ps, SnapshotMeta &meta) {
  silence_hdf5();
  const Ctx c{file};
  Hid f = open_file(c);
  SnapshotMeta m = read_meta(c, f);
  if (m.dimension != D)
    c.fail("snapshot is " + std::to_string(m.dimension) + "-D, reader expects " +
           std::to_string(D) + "-D");
  const std::size_t n = particle_count(c, f, D);
  Hid g =
      c.check(H5Gopen2(f, "particles", H5P_DEFAULT), H5Gclose, "cannot open group '/particles'");

  std::vector<Real> rows;
  std::array<std::vector<Real>, D> pos, vel;
  std::vector<Real> rho, p, mass;
  std::vector<std::uint8_t> kind, body;
  std::vector<std::uint32_t> id;
  auto split = [&](std::array<std::vector<Real>, D> &a) {
    for (int d = 0; d < D; ++d) {
      a[d].resize(n);
      for (std::size_t i = 0; i < n; ++i)
        a[d][i] = rows[i * D + d];
    }
  };
  read_dataset(c, g, "position", n, D, rows);
  for (std::size_t k = 0; k < rows.size(); ++k)
    if (!std::isfinite(rows[k]))
      c.fail("non-finite position of particle " + std::to_string(k / D));
  split(pos);
  read_dataset(c, g, "velocity", n, D, rows);
  split(vel);
  read_dataset(c, g, "density", n, 0, rho);
  read_dataset(c, g, "pressure", n, 0, p);
  read_dataset(c, g, "mass", n, 0, mass);
  read_dataset(c, g, "kind", n, 0, kind);
  for (std::size_t i = 0; i < n; ++i)
    if (kind[i] > static_cast<std::uint8_t>(Kind::side))
      c.fail("invalid kind " + std::to_string(kind[i]) + " of particle " + std::to_string(i));
  read_dataset(c, g, "body", n, 0, body);
  read_dataset(c, g, "id", n, 0, id);

  // Everything is valid: commit (no HDF5 calls below, nothing can fail but allocation).
  ps.pos = std::move(pos);
  ps.vel = std::move(vel);
  ps.rho = std::move(rho);
  ps.p = std::move(p);
  ps.mass = std::move(mass);
  ps.kind = std::move(kind);
  ps.body = std::move(body);
  ps.id = std::move(id);
  ps.resize(n); // resizes the work fields to match
  meta = std::move(m);
}

SnapshotMeta read_snapshot_meta(const std::filesystem::path &file) {
  silence_hdf5();
  const Ctx c{file};
  Hid f = open_file(c);
  return read_meta(c, f);
}

std::size_t read_snapshot_size(const std::filesystem::path &file) {
  silence_hdf5();
  const Ctx c{file};
  Hid f = open_file(c);
  const int dim = read_attr<int>(c, f, "dimension");
  if (dim != 2 && dim != 3)
    c.fail("invalid dimension " + std::to_string(dim));
  return particle_count(c, f, dim);
}

XdmfEntry xdmf_entry(const std::filesystem::path &snapshot_file,
                     const std::filesystem::path &xdmf_file) {
  const SnapshotMeta m = read_snapshot_meta(snapshot_file);
  XdmfEntry e;
  e.time = m.time;
  e.dimension = m.dimension;
  e.n = read_snapshot_size(snapshot_file);
  std::error_code ec;
  const fs::path dir = fs::absolute(xdmf_file, ec).parent_path();
  const fs::path abs = fs::absolute(snapshot_file, ec);
  fs::path rel = abs.lexically_relative(dir);
  e.file = rel.empty() ? abs : rel;
  return e;
}

namespace {

std::string xml_escape(const std::string &s) {
  std::string o;
  o.reserve(s.size());
  for (char ch : s) {
    switch (ch) {
    case '&': o += "&amp;"; break;
    case '<': o += "&lt;"; break;
    case '>': o += "&gt;"; break;
    case '"': o += "&quot;"; break;
    case '\'': o += "&apos;"; break;
    default: o += ch;
    }
  }
  return o;
}

std::string xdmf_text(const fs::path &xdmf_file, const std::vector<XdmfEntry> &entries) {
  const Ctx c{xdmf_file};
  std::error_code ec;
  const fs::path dir = fs::absolute(xdmf_file, ec).parent_path();
  std::ostringstream o;
  o.precision(17);
  o << "<?xml version=\"1.0\" ?>\n"
    << "<!DOCTYPE Xdmf SYSTEM \"Xdmf.dtd\" []>\n"
    << "<Xdmf Version=\"3.0\" xmlns:xi=\"http://www.w3.org/2001/XInclude\">\n"
    << "  <Domain>\n"
    << "    <Grid Name=\"particles\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  const int real_bytes = static_cast<int>(sizeof(Real));
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const XdmfEntry &e = entries[k];
    if (e.dimension != 2 && e.dimension != 3)
      c.fail("entry " + std::to_string(k) + " ('" + e.file.string() + "') has dimension " +
             std::to_string(e.dimension));
    if (e.file.empty())
      c.fail("entry " + std::to_string(k) + " has no file name");
    fs::path name = e.file;
    if (name.is_absolute()) {
      const fs::path rel = name.lexically_relative(dir);
      if (!rel.empty())
        name = rel;
    }
    const std::string h5 = xml_escape(name.generic_string());
    const std::string n = std::to_string(e.n);
    const std::string nd = n + " " + std::to_string(e.dimension);
    auto item = [&](const std::string &dims, const char *type, int bytes, const char *ds) {
      o << "          <DataItem Dimensions=\"" << dims << "\" NumberType=\"" << type
        << "\" Precision=\"" << bytes << "\" Format=\"HDF\">" << h5 << ":/particles/" << ds
        << "</DataItem>\n";
    };
    auto attribute = [&](const char *name_, const char *atype, const std::string &dims,
                         const char *type, int bytes) {
      o << "        <Attribute Name=\"" << name_ << "\" AttributeType=\"" << atype
        << "\" Center=\"Node\">\n";
      item(dims, type, bytes, name_);
      o << "        </Attribute>\n";
    };
    o << "      <Grid Name=\"t" << k << "\" GridType=\"Uniform\">\n"
      << "        <Time Value=\"" << e.time << "\"/>\n"
      << "        <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
      << "\" NodesPerElement=\"1\"/>\n"
      << "        <Geometry GeometryType=\"" << (e.dimension == 2 ? "XY" : "XYZ") << "\">\n";
    item(nd, "Float", real_bytes, "position");
    o << "        </Geometry>\n";
    attribute("velocity", "Vector", nd, "Float", real_bytes);
    attribute("density", "Scalar", n, "Float", real_bytes);
    attribute("pressure", "Scalar", n, "Float", real_bytes);
    attribute("mass", "Scalar", n, "Float", real_bytes);
    attribute("kind", "Scalar", n, "UChar", 1);
    attribute("body", "Scalar", n, "UChar", 1);
    attribute("id", "Scalar", n, "UInt", 4);
    o << "      </Grid>\n";
  }
  o << "    </Grid>\n"
    << "  </Domain>\n"
    << "</Xdmf>\n";
  return o.str();
}

} // namespace

void write_xdmf(const std::filesystem::path &xdmf_file, const std::vector<XdmfEntry> &entries) {
  const Ctx c{xdmf_file};
  const std::string text = xdmf_text(xdmf_file, entries);
  write_atomically(xdmf_file, [&](const fs::path &tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out)
      c.fail("cannot create temporary file '" + tmp.string() + "'");
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out)
      c.fail("cannot write temporary file '" + tmp.string() + "'");
  });
}

// ---- the solid distance field (sph/solid_distance.hpp) --------------------------------------

void write_solid_distance(const std::filesystem::path &file, const SolidDistance &field) {
  silence_hdf5();
  const Ctx c{file};
  const std::int64_t nx = field.n[0], ny = field.n[1], nz = field.n[2];
  if (nx < 2 || ny < 2 || nz < 2 || field.phi.size() != std::size_t(nx * ny * nz) ||
      !(field.spacing > 0))
    c.fail("solid distance field is not a lattice of at least 2 x 2 x 2 samples");
  write_atomically(file, [&](const fs::path &tmp) {
    Hid f = create_file(c, tmp);
    write_string_attr(c, f, "format", solid_distance_format);
    write_attr(c, f, "origin_x", field.origin[0]);
    write_attr(c, f, "origin_y", field.origin[1]);
    write_attr(c, f, "origin_z", field.origin[2]);
    write_attr(c, f, "spacing", field.spacing);
    write_attr(c, f, "n_y", ny);
    write_attr(c, f, "n_z", nz);
    write_attr(c, f, "body", field.body);
    write_attr(c, f, "exact_within", field.exact_within);
    write_dataset(c, f, "distance", field.phi.data(), hsize_t(ny * nz), hsize_t(nx),
                  deflate_available());
    c.check(H5Fflush(f, H5F_SCOPE_GLOBAL), "cannot flush file");
    c.check(f.close(), "cannot close file");
  });
}

SolidDistance read_solid_distance(const std::filesystem::path &file) {
  silence_hdf5();
  const Ctx c{file};
  Hid f = open_file(c);
  const std::string format = read_string_attr(c, f, "format");
  if (format != solid_distance_format)
    c.fail("wrong format '" + format + "', expected '" + solid_distance_format + "'");
  SolidDistance s;
  s.origin = {read_attr<double>(c, f, "origin_x"), read_attr<double>(c, f, "origin_y"),
              read_attr<double>(c, f, "origin_z")};
  s.spacing = read_attr<double>(c, f, "spacing");
  const std::int64_t ny = read_attr<std::int64_t>(c, f, "n_y"),
                     nz = read_attr<std::int64_t>(c, f, "n_z");
  s.body = read_attr<int>(c, f, "body");
  s.exact_within = read_attr<double>(c, f, "exact_within");
  for (double v : {s.origin[0], s.origin[1], s.origin[2], s.exact_within})
    if (!std::isfinite(v))
      c.fail("non-finite origin or exact_within");
  if (!(s.spacing > 0) || !std::isfinite(s.spacing))
    c.fail("spacing must be positive and finite");
  if (ny < 2 || nz < 2 || ny > (1 << 20) || nz > (1 << 20))
    c.fail("n_y and n_z must lie in [2, 2^20]");
  if (s.body < 0 || s.body > 255)
    c.fail("body must lie in [0, 255]");
  Hid ds = open_dataset(c, f, "/distance");
  const auto dims = shape_of(c, ds, "/distance");
  if (dims[1] > (hsize_t(1) << 20) || dims[0] * dims[1] > (hsize_t(1) << 31))
    c.fail("dataset '/distance' is too large (" + std::to_string(dims[0]) + " x " +
           std::to_string(dims[1]) + ")");
  if (dims[0] != hsize_t(ny * nz) || dims[1] < 2)
    c.fail("dataset '/distance' has shape " + std::to_string(dims[0]) + " x " +
           std::to_string(dims[1]) + ", expected (n_y n_z) = " + std::to_string(ny * nz) +
           " x n_x (n_x >= 2)");
  Hid type = c.check(H5Dget_type(ds), H5Tclose, "cannot get type of '/distance'");
  if (H5Tget_class(type) != H5T_FLOAT)
    c.fail("dataset '/distance' is not floating point");
  s.n = {std::int64_t(dims[1]), ny, nz};
  s.phi.resize(std::size_t(dims[0] * dims[1]));
  c.check(H5Dread(ds, H5T_NATIVE_FLOAT, H5S_ALL, H5S_ALL, H5P_DEFAULT, s.phi.data()),
          "cannot read dataset '/distance'");
  for (std::size_t k = 0; k < s.phi.size(); ++k)
    if (!std::isfinite(s.phi[k]))
      c.fail("non-finite distance at sample " + std::to_string(k));
  return s;
}

template void write_snapshot<2>(const std::filesystem::path &, const ParticleStore<2> &,
                                const SnapshotMeta &);
template void write_snapshot<3>(const std::filesystem::path &, const ParticleStore<3> &,
                                const SnapshotMeta &);
template void read_snapshot<2>(const std::filesystem::path &, ParticleStore<2> &, SnapshotMeta &);
template void read_snapshot<3>(const std::filesystem::path &, ParticleStore<3> &, SnapshotMeta &);

} // namespace sph
