// Mesh import through assimp, and the legacy VTK writer of the hull preview.
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cstdio>
#include <fstream>
#include <system_error>

#include "geom/hull.hpp"

namespace geom {

namespace fs = std::filesystem;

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

  Assimp::Importer importer;
  // Node transforms applied, polygons split into triangles, points and lines dropped. No vertex
  // joining: assimp does not weld STL vertices (per-face normals); check_and_repair welds.
  importer.SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE,
                              aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const aiScene *scene = importer.ReadFile(
      name, aiProcess_Triangulate | aiProcess_PreTransformVertices | aiProcess_SortByPType);
  if (!scene)
    throw MeshError(name + ": not a mesh that can be read (assimp: " +
                    std::string(importer.GetErrorString()) + ")");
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
      if (af.mNumIndices == 3)
        m.faces.push_back({base + af.mIndices[0], base + af.mIndices[1], base + af.mIndices[2]});
    }
  }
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
    if (!out)
      throw MeshError(tmp.string() + ": write failed");
  }
  fs::rename(tmp, file);
}

} // namespace geom
