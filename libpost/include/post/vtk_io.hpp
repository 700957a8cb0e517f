// VTK XML files that ParaView opens with no plugin (.vtp, .vti, .pvd), and reading them back
// with VTK's own readers (for the tests). VTK itself stays inside vtk_io.cpp.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "post/field.hpp"

namespace post {

/// A named point-data array, `components` values per point (float, or integer for kinds/ids).
struct Array {
  std::string name;
  int components = 1;
  std::vector<double> values;
};

/// Points with point arrays, in float (as in the snapshots), written as vertices (.vtp).
struct PointSet {
  struct Floats {
    std::string name;
    int components = 1;
    std::vector<float> values;
  };
  std::vector<float> xyz; // 3 per point
  std::vector<Floats> arrays;
  // Integer arrays kept exact: kind, body, id
  std::vector<std::pair<std::string, std::vector<std::uint32_t>>> int_arrays;
  std::size_t size() const { return xyz.size() / 3; }
};

/// File-level metadata: a "frame" string describing the coordinates, and the time [s].
struct FileInfo {
  std::string frame;
  double time = 0;
  std::string description;
};

/// Writes points as a .vtp (one vertex per point), raw binary appended (fast for 1 M points).
void write_points_vtp(const std::filesystem::path &file, const PointSet &p, const FileInfo &info);

/// Iso-contour of node array `g` at `level` (VTK flying edges: 3D surface, 2D polyline),
/// written as .vtp. `map` turns grid coordinates into the product frame (applied to the points).
/// Returns the number of points of the contour.
std::size_t write_contour_vtp(const std::filesystem::path &file, const Grid &g, double level,
                              const std::array<double, 3> &scale,
                              const std::array<double, 3> &shift, const FileInfo &info);

/// An image (.vti) with named point arrays (NaN allowed), `n`, origin and spacing as in Grid.
struct Image {
  std::array<int, 3> n{1, 1, 1};
  std::array<double, 3> origin{}, spacing{1, 1, 1};
  std::vector<Array> arrays;
};
void write_image_vti(const std::filesystem::path &file, const Image &img, const FileInfo &info);

/// A .pvd collection: (time, file relative to the .pvd's folder).
void write_pvd(const std::filesystem::path &file,
               const std::vector<std::pair<double, std::string>> &entries);

/// What a VTK XML file holds, read with VTK's readers (vtkXMLPolyDataReader for .vtp,
/// vtkXMLImageDataReader for .vti): points, cells, point arrays and field-data strings.
struct VtkContent {
  std::size_t points = 0, cells = 0;
  std::vector<std::array<double, 3>> coords;
  std::map<std::string, Array> arrays;
  std::map<std::string, std::string> strings;
  std::map<std::string, double> numbers;
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> origin{}, spacing{};
};
/// Throws std::runtime_error naming the file when VTK cannot read it.
VtkContent read_vtk(const std::filesystem::path &file);

} // namespace post
