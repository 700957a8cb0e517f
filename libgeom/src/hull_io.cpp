// Mesh import: PLY by the strict reader below, every other format through assimp; and the legacy
// VTK writer of the hull preview.
//
// Why PLY is not left to assimp: the mesh-loader fuzz test (tests/reliability/test_fuzz.cpp) found
// that assimp 5.2's PLY parser loops for ever on a header without an end_header line, aborts
// (ai_assert) or segfaults on face indices out of range, and takes element counts from the header
// without checking them against the data. A damaged mesh must be a MeshError, never a crash or a
// hang, so PLY (a small, fully specified format) is read here with every count and index checked
// against the file before use. The other formats keep assimp, with its data-structure validation
// on, and what it returns is checked again (finite coordinates, indices in range).
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <string_view>
#include <system_error>

#include "geom/hull.hpp"

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/lsan_interface.h>
#define SPH_LSAN 1
#else
#define SPH_LSAN 0
#endif

namespace geom {

namespace fs = std::filesystem;

namespace {

// ---- PLY -------------------------------------------------------------------------------------

enum class PlyType { i8, u8, i16, u16, i32, u32, f32, f64 };

/// The value of type T whose bytes (in native order) start at b.
template <class T> double load(const unsigned char *b) {
  T v;
  std::memcpy(&v, b, sizeof v);
  return static_cast<double>(v);
}

std::optional<PlyType> ply_type(std::string_view s) {
  if (s == "char" || s == "int8")
    return PlyType::i8;
  if (s == "uchar" || s == "uint8")
    return PlyType::u8;
  if (s == "short" || s == "int16")
    return PlyType::i16;
  if (s == "ushort" || s == "uint16")
    return PlyType::u16;
  if (s == "int" || s == "int32")
    return PlyType::i32;
  if (s == "uint" || s == "uint32")
    return PlyType::u32;
  if (s == "float" || s == "float32")
    return PlyType::f32;
  if (s == "double" || s == "float64")
    return PlyType::f64;
  return std::nullopt;
}

std::size_t ply_size(PlyType t) {
  switch (t) {
  case PlyType::i8:
  case PlyType::u8: return 1;
  case PlyType::i16:
  case PlyType::u16: return 2;
  case PlyType::i32:
  case PlyType::u32:
  case PlyType::f32: return 4;
  case PlyType::f64: return 8;
  }
  return 8;
}

bool ply_integer(PlyType t) {
  return t != PlyType::f32 && t != PlyType::f64;
}

/// Text from a file for a message: printable ASCII kept, other bytes as \xNN, at most `limit`
/// bytes.
std::string printable(std::string_view t, std::size_t limit = 40) {
  std::string out;
  for (std::size_t i = 0; i < t.size() && i < limit; ++i) {
    const auto c = static_cast<unsigned char>(t[i]);
    if (c >= 0x20 && c < 0x7f)
      out += static_cast<char>(c);
    else {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    }
  }
  if (t.size() > limit)
    out += "...";
  return out;
}

bool ply_space(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\f' || c == '\v';
}

struct PlyProperty {
  bool list = false;
  PlyType count_type = PlyType::u8, type = PlyType::f32;
  std::string name;
};

struct PlyElement {
  std::string name;
  std::uint64_t count = 0;
  std::vector<PlyProperty> properties;
};

std::vector<std::string_view> words(std::string_view line) {
  std::vector<std::string_view> w;
  std::size_t at = 0;
  while (at < line.size()) {
    while (at < line.size() && (line[at] == ' ' || line[at] == '\t'))
      ++at;
    std::size_t end = at;
    while (end < line.size() && line[end] != ' ' && line[end] != '\t')
      ++end;
    if (end > at)
      w.push_back(line.substr(at, end - at));
    at = end;
  }
  return w;
}

/// The values of a PLY body, ASCII (whitespace-separated tokens) or binary (either byte order),
/// each read as a double (exact for every PLY integer type), with the position checked first.
class PlyBody {
public:
  enum class Format { ascii, binary_le, binary_be };
  PlyBody(std::string_view data, Format f, const std::string &file)
      : data_(data), format_(f), file_(file) {}

  std::size_t left() const { return data_.size() - at_; }
  Format format() const { return format_; }

  double next(PlyType t, const char *what) {
    return format_ == Format::ascii ? next_ascii(t, what) : next_binary(t, what);
  }

private:
  [[noreturn]] void fail(const std::string &what) const { throw MeshError(file_ + ": " + what); }

  double next_ascii(PlyType t, const char *what) {
    while (at_ < data_.size() && ply_space(data_[at_]))
      ++at_;
    std::size_t end = at_;
    while (end < data_.size() && !ply_space(data_[end]))
      ++end;
    if (end == at_)
      fail(std::string("truncated PLY file: the data ends before ") + what);
    const char *b = data_.data() + at_, *e = data_.data() + end;
    at_ = end;
    if (ply_integer(t)) {
      long long v = 0;
      const auto r = std::from_chars(b, e, v);
      if (r.ec != std::errc() || r.ptr != e)
        fail(std::string("PLY data: '") + printable({b, static_cast<std::size_t>(e - b)}) +
             "' is not an integer (" + what + ")");
      const long long lo = t == PlyType::i8    ? -128
                           : t == PlyType::i16 ? -32768
                           : t == PlyType::i32 ? std::numeric_limits<std::int32_t>::min()
                                               : 0;
      const long long hi = t == PlyType::i8    ? 127
                           : t == PlyType::u8  ? 255
                           : t == PlyType::i16 ? 32767
                           : t == PlyType::u16 ? 65535
                           : t == PlyType::i32 ? std::numeric_limits<std::int32_t>::max()
                                               : std::numeric_limits<std::uint32_t>::max();
      if (v < lo || v > hi)
        fail(std::string("PLY data: ") + printable({b, static_cast<std::size_t>(e - b)}) +
             " is out of the range of its type (" + what + ")");
      return static_cast<double>(v);
    }
    double v = 0;
    const auto r = std::from_chars(b, e, v);
    if (r.ec != std::errc() || r.ptr != e)
      fail(std::string("PLY data: '") + printable({b, static_cast<std::size_t>(e - b)}) +
           "' is not a number (" + what + ")");
    return v;
  }

  double next_binary(PlyType t, const char *what) {
    const std::size_t n = ply_size(t);
    if (left() < n)
      fail(std::string("truncated PLY file: the data ends before ") + what);
    unsigned char b[8];
    std::memcpy(b, data_.data() + at_, n);
    at_ += n;
    const bool swap = (format_ == Format::binary_be) != (std::endian::native == std::endian::big);
    if (swap)
      std::reverse(b, b + n);
    switch (t) {
    case PlyType::i8: return static_cast<std::int8_t>(b[0]);
    case PlyType::u8: return b[0];
    case PlyType::i16: return load<std::int16_t>(b);
    case PlyType::u16: return load<std::uint16_t>(b);
    case PlyType::i32: return load<std::int32_t>(b);
    case PlyType::u32: return load<std::uint32_t>(b);
    case PlyType::f32: return load<float>(b);
    case PlyType::f64: return load<double>(b);
    }
    return 0;
  }

  std::string_view data_;
  Format format_;
  const std::string &file_;
  std::size_t at_ = 0;
};

/// A PLY file (ASCII or binary, either byte order): element "vertex" with scalar properties x, y,
/// z; element "face" with a list property vertex_indices (or vertex_index); other elements and
/// properties are read past. Polygons are split into a fan of triangles; faces of fewer than
/// three vertices are dropped (assimp drops points and lines too). Throws MeshError for anything
/// that does not follow the format, naming the header line or the element.
TriMesh read_ply(const std::string &name, const std::string &bytes, double scale) {
  auto fail = [&](const std::string &what) -> void { throw MeshError(name + ": " + what); };
  // Header: lines up to "end_header".
  std::size_t at = 0, line_no = 0;
  std::optional<PlyBody::Format> format;
  std::vector<PlyElement> elements;
  bool ended = false;
  while (at < bytes.size()) {
    const std::size_t nl = bytes.find('\n', at);
    if (nl == std::string::npos)
      break;
    std::string_view line(bytes.data() + at, nl - at);
    at = nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r')
      line.remove_suffix(1);
    const std::string where = "PLY header line " + std::to_string(line_no);
    if (line_no == 1) {
      if (line != "ply")
        fail("not a PLY file: the first line is not 'ply'");
      continue;
    }
    if (line.find('\0') != std::string_view::npos)
      fail(where + ": a NUL byte in the header");
    const auto w = words(line);
    if (w.empty())
      fail(where + ": empty line");
    if (w[0] == "comment" || w[0] == "obj_info")
      continue;
    if (w[0] == "end_header") {
      if (w.size() != 1)
        fail(where + ": text after end_header");
      ended = true;
      break;
    }
    if (w[0] == "format") {
      if (format)
        fail(where + ": a second format line");
      if (!elements.empty())
        fail(where + ": the format line must come before the elements");
      if (w.size() != 3 || w[2] != "1.0")
        fail(where + ": expected 'format ascii|binary_little_endian|binary_big_endian 1.0'");
      if (w[1] == "ascii")
        format = PlyBody::Format::ascii;
      else if (w[1] == "binary_little_endian")
        format = PlyBody::Format::binary_le;
      else if (w[1] == "binary_big_endian")
        format = PlyBody::Format::binary_be;
      else
        fail(where + ": unknown format '" + printable(w[1]) + "'");
      continue;
    }
    if (w[0] == "element") {
      if (!format)
        fail(where + ": an element before the format line");
      std::uint64_t n = 0;
      if (w.size() != 3)
        fail(where + ": expected 'element NAME COUNT'");
      const auto r = std::from_chars(w[2].data(), w[2].data() + w[2].size(), n);
      if (r.ec != std::errc() || r.ptr != w[2].data() + w[2].size() ||
          n > std::numeric_limits<std::uint32_t>::max())
        fail(where + ": the count '" + printable(w[2]) + "' is not a whole number below 2^32");
      for (const PlyElement &e : elements)
        if (e.name == w[1])
          fail(where + ": element '" + printable(w[1]) + "' defined twice");
      elements.push_back({std::string(w[1]), n, {}});
      continue;
    }
    if (w[0] == "property") {
      if (elements.empty())
        fail(where + ": a property before any element");
      PlyProperty p;
      if (w.size() == 5 && w[1] == "list") {
        const auto ct = ply_type(w[2]), it = ply_type(w[3]);
        if (!ct || !it || !ply_integer(*ct))
          fail(where + ": expected 'property list COUNT_TYPE ITEM_TYPE NAME' with an integer "
                       "count type");
        p = {true, *ct, *it, std::string(w[4])};
      } else if (w.size() == 3 && w[1] != "list") {
        const auto t = ply_type(w[1]);
        if (!t)
          fail(where + ": unknown type '" + printable(w[1]) + "'");
        p = {false, PlyType::u8, *t, std::string(w[2])};
      } else
        fail(where + ": expected 'property TYPE NAME' or 'property list COUNT_TYPE ITEM_TYPE "
                     "NAME'");
      for (const PlyProperty &q : elements.back().properties)
        if (q.name == p.name)
          fail(where + ": property '" + printable(p.name) + "' defined twice");
      elements.back().properties.push_back(p);
      continue;
    }
    fail(where + ": unknown keyword '" + printable(w[0]) + "'");
  }
  if (!ended)
    fail("not a PLY file that can be read: the header has no end_header line");

  // Which element and properties hold the mesh.
  std::ptrdiff_t vertex_el = -1, face_el = -1;
  std::array<std::ptrdiff_t, 3> xyz{-1, -1, -1};
  std::ptrdiff_t index_prop = -1;
  for (std::size_t k = 0; k < elements.size(); ++k) {
    const PlyElement &e = elements[k];
    if (e.name == "vertex") {
      vertex_el = static_cast<std::ptrdiff_t>(k);
      for (std::size_t q = 0; q < e.properties.size(); ++q)
        for (int d = 0; d < 3; ++d)
          if (e.properties[q].name == std::string(1, static_cast<char>('x' + d))) {
            if (e.properties[q].list)
              fail("PLY vertex property " + e.properties[q].name + " is a list");
            xyz[d] = static_cast<std::ptrdiff_t>(q);
          }
    } else if (e.name == "face") {
      face_el = static_cast<std::ptrdiff_t>(k);
      for (std::size_t q = 0; q < e.properties.size(); ++q)
        if (e.properties[q].name == "vertex_indices" || e.properties[q].name == "vertex_index") {
          if (!e.properties[q].list || !ply_integer(e.properties[q].type))
            fail("PLY face property " + e.properties[q].name + " is not a list of integers");
          index_prop = static_cast<std::ptrdiff_t>(q);
        }
    }
  }
  if (vertex_el < 0 || xyz[0] < 0 || xyz[1] < 0 || xyz[2] < 0)
    fail("not a mesh: the PLY file has no vertex element with properties x, y and z");
  if (face_el < 0 || index_prop < 0)
    fail("not a mesh: the PLY file has no face element with a vertex_indices list");

  // Body. Before an element is read, its declared count is checked against what the rest of the
  // file can hold (each value takes at least its size in binary, one character in ASCII).
  PlyBody body(std::string_view(bytes).substr(at), *format, name);
  TriMesh m;
  std::vector<std::uint32_t> poly;
  for (std::size_t k = 0; k < elements.size(); ++k) {
    const PlyElement &e = elements[k];
    if (e.properties.empty() || e.count == 0)
      continue;
    std::uint64_t least = 0;
    for (const PlyProperty &p : e.properties)
      least +=
          body.format() == PlyBody::Format::ascii ? 1 : ply_size(p.list ? p.count_type : p.type);
    if (e.count > body.left() / least)
      fail("truncated PLY file: element '" + printable(e.name) + "' declares " +
           std::to_string(e.count) + " entries, more than the rest of the file (" +
           std::to_string(body.left()) + " bytes) can hold");
    const bool is_vertex = static_cast<std::ptrdiff_t>(k) == vertex_el;
    const bool is_face = static_cast<std::ptrdiff_t>(k) == face_el;
    if (is_vertex)
      m.vertices.reserve(e.count);
    const std::string what = "element " + printable(e.name);
    for (std::uint64_t i = 0; i < e.count; ++i) {
      Point3 p{};
      for (std::size_t q = 0; q < e.properties.size(); ++q) {
        const PlyProperty &pr = e.properties[q];
        if (!pr.list) {
          const double v = body.next(pr.type, what.c_str());
          for (int d = 0; d < 3; ++d)
            if (is_vertex && xyz[d] == static_cast<std::ptrdiff_t>(q))
              p[d] = v;
          continue;
        }
        const double n = body.next(pr.count_type, what.c_str());
        const std::size_t item = body.format() == PlyBody::Format::ascii ? 1 : ply_size(pr.type);
        if (n < 0 || n > static_cast<double>(body.left() / item))
          fail("PLY " + what + " entry " + std::to_string(i) + ": a list of " +
               std::to_string(static_cast<long long>(n)) + " values, more than the file holds");
        const bool indices = is_face && static_cast<std::ptrdiff_t>(q) == index_prop;
        poly.clear();
        for (std::size_t j = 0; j < static_cast<std::size_t>(n); ++j) {
          const double v = body.next(pr.type, what.c_str());
          if (indices) {
            if (v < 0)
              fail("PLY face " + std::to_string(i) + ": negative vertex index " +
                   std::to_string(static_cast<long long>(v)));
            poly.push_back(static_cast<std::uint32_t>(v));
          }
        }
        if (indices)
          for (std::size_t j = 2; j < poly.size(); ++j) // a fan; fewer than 3: no face
            m.faces.push_back({poly[0], poly[j - 1], poly[j]});
      }
      if (is_vertex)
        m.vertices.push_back({scale * p[0], scale * p[1], scale * p[2]});
    }
  }
  return m;
}

/// What every reader promises: faces index existing vertices, coordinates are finite.
void check_soup(const std::string &name, const TriMesh &m) {
  for (std::size_t f = 0; f < m.faces.size(); ++f)
    for (std::uint32_t k : m.faces[f])
      if (k >= m.vertices.size())
        throw MeshError(name + ": face " + std::to_string(f) + " refers to vertex " +
                        std::to_string(k) + ", but the file has " +
                        std::to_string(m.vertices.size()) + " vertices");
  for (std::size_t v = 0; v < m.vertices.size(); ++v)
    for (double x : m.vertices[v])
      if (!std::isfinite(x))
        throw MeshError(name + ": vertex " + std::to_string(v) +
                        " has a non-finite coordinate (NaN or infinite, or too large after "
                        "scaling)");
}

bool is_ply(const fs::path &file, const std::string &head) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".ply" || head.rfind("ply\n", 0) == 0 || head.rfind("ply\r\n", 0) == 0;
}

} // namespace

TriMesh read_mesh(const fs::path &file, double scale) {
  const std::string name = file.string();
  std::error_code ec;
  if (!fs::exists(file, ec))
    throw MeshError(name + ": cannot open mesh file: no such file");
  if (fs::is_directory(file, ec))
    throw MeshError(name + ": cannot read mesh file: is a directory");
  const auto bytes = fs::file_size(file, ec);
  if (ec)
    throw MeshError(name + ": cannot read mesh file: " + ec.message());
  if (bytes == 0)
    throw MeshError(name + ": empty file (0 bytes), not a mesh");
  if (!std::isfinite(scale) || !(scale > 0))
    throw MeshError(name + ": scale " + std::to_string(scale) + " is not a positive number");

  std::string head;
  {
    std::ifstream in(file, std::ios::binary);
    if (!in)
      throw MeshError(name + ": cannot open mesh file");
    head.resize(8);
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
  }
  if (is_ply(file, head)) {
    std::ifstream in(file, std::ios::binary);
    std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.good() && !in.eof())
      throw MeshError(name + ": cannot read mesh file");
    TriMesh m = read_ply(name, all, scale);
    check_soup(name, m);
    if (m.faces.empty())
      throw MeshError(name + ": not a mesh: no triangles in the file");
    return m;
  }

  Assimp::Importer importer;
  // Node transforms applied, polygons split into triangles, points and lines dropped. No vertex
  // joining: assimp does not weld STL vertices (per-face normals); check_and_repair welds.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  // aiProcess_ValidateDataStructure runs before the other steps and rejects what the loaders
  // leave inconsistent (indices out of range, ...), which Triangulate would otherwise crash on.
  const aiScene *scene = nullptr;
  {
#if SPH_LSAN
    // assimp 5.2's STL loader leaks the mesh it was building when it rejects a file (found by
    // the mesh-loader fuzz test under LeakSanitizer); that is assimp's, not ours: allocations
    // inside ReadFile are not reported. Everything of ours stays checked.
    __lsan::ScopedDisabler assimp_leaks_on_errors;
#endif
    scene = importer.ReadFile(name, aiProcess_ValidateDataStructure | aiProcess_Triangulate |
                                        aiProcess_PreTransformVertices | aiProcess_SortByPType);
  }
  if (!scene) // the message may quote the file: non-printable bytes escaped, cut at 160 bytes
    throw MeshError(name + ": not a mesh that can be read (assimp: " +
                    printable(importer.GetErrorString(), 160) + ")");
  TriMesh m;
  for (unsigned k = 0; k < scene->mNumMeshes; ++k) {
    const aiMesh *am = scene->mMeshes[k];
    const auto base = static_cast<std::uint32_t>(m.vertices.size());
    for (unsigned v = 0; v < am->mNumVertices; ++v) {
      const aiVector3D &p = am->mVertices[v];
      m.vertices.push_back({scale * p.x, scale * p.y, scale * p.z});
    }
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace &af = am->mFaces[f];
      if (af.mNumIndices == 3) {
        for (unsigned k = 0; k < 3; ++k)
          if (af.mIndices[k] >= am->mNumVertices)
            throw MeshError(name + ": face " + std::to_string(f) + " refers to vertex " +
                            std::to_string(af.mIndices[k]) + " of " +
                            std::to_string(am->mNumVertices));
        m.faces.push_back({base + af.mIndices[0], base + af.mIndices[1], base + af.mIndices[2]});
      }
    }
  }
  check_soup(name, m);
  if (m.faces.empty())
    throw MeshError(name + ": not a mesh: no triangles in the file");
  return m;
}

void write_vtk(const fs::path &file, const TriMesh &mesh, const std::string &title) {
  const fs::path tmp = file.string() + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out)
      throw MeshError(tmp.string() + ": cannot write");
    char buf[128];
    out << "# vtk DataFile Version 3.0\n" << title << "\nASCII\nDATASET POLYDATA\n";
    out << "POINTS " << mesh.vertices.size() << " double\n";
    for (const Point3 &p : mesh.vertices) {
      std::snprintf(buf, sizeof buf, "%.9g %.9g %.9g\n", p[0], p[1], p[2]);
      out << buf;
    }
    out << "POLYGONS " << mesh.faces.size() << ' ' << 4 * mesh.faces.size() << '\n';
    for (const auto &f : mesh.faces)
      out << "3 " << f[0] << ' ' << f[1] << ' ' << f[2] << '\n';
    out.close(); // the last buffer is written here
    if (!out)
      throw MeshError(tmp.string() + ": write failed");
  }
  fs::rename(tmp, file);
}

} // namespace geom
