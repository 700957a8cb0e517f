#include "post/vtk_io.hpp"

#include <vtkAbstractArray.h>
#include <vtkCellArray.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkFloatArray.h>
#include <vtkFlyingEdges2D.h>
#include <vtkFlyingEdges3D.h>
#include <vtkIdTypeArray.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkStringArray.h>
#include <vtkTypeUInt32Array.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLImageDataWriter.h>
#include <vtkXMLPolyDataReader.h>
#include <vtkXMLPolyDataWriter.h>

#include <fstream>
#include <stdexcept>

namespace post {

namespace fs = std::filesystem;

namespace {

void add_info(vtkFieldData *fd, const FileInfo &info) {
  vtkNew<vtkStringArray> frame;
  frame->SetName("frame");
  frame->InsertNextValue(info.frame);
  fd->AddArray(frame);
  if (!info.description.empty()) {
    vtkNew<vtkStringArray> d;
    d->SetName("description");
    d->InsertNextValue(info.description);
    fd->AddArray(d);
  }
  vtkNew<vtkDoubleArray> t; // ParaView reads TimeValue as the dataset's time
  t->SetName("TimeValue");
  t->InsertNextValue(info.time);
  fd->AddArray(t);
}

vtkNew<vtkFloatArray> float_array(const Array &a, std::size_t n) {
  vtkNew<vtkFloatArray> v;
  v->SetName(a.name.c_str());
  v->SetNumberOfComponents(a.components);
  v->SetNumberOfTuples(vtkIdType(n));
  if (a.values.size() != n * std::size_t(a.components))
    throw std::logic_error("array " + a.name + ": wrong size");
  float *p = v->GetPointer(0);
  for (std::size_t i = 0; i < a.values.size(); ++i)
    p[i] = float(a.values[i]);
  return v;
}

/// Writes via "<file>.tmp" and renames, so that an existing file is replaced only by a whole one.
template <class Writer, class Data>
void write_atomic(const fs::path &file, Data *data, bool compress) {
  const fs::path tmp = file.string() + ".tmp";
  vtkNew<Writer> w;
  w->SetFileName(tmp.c_str());
  w->SetInputData(data);
  w->SetDataModeToAppended();
  w->EncodeAppendedDataOff();
  if (compress)
    w->SetCompressorTypeToZLib();
  else
    w->SetCompressorTypeToNone();
  if (w->Write() != 1 || w->GetErrorCode() != 0) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(file.string() + ": VTK could not write the file");
  }
  fs::rename(tmp, file);
}

} // namespace

void write_points_vtp(const fs::path &file, const PointSet &ps, const FileInfo &info) {
  const std::size_t n = ps.size();
  vtkNew<vtkPolyData> pd;
  vtkNew<vtkFloatArray> xyz; // borrowed, not copied
  xyz->SetNumberOfComponents(3);
  xyz->SetArray(const_cast<float *>(ps.xyz.data()), vtkIdType(ps.xyz.size()), 1);
  vtkNew<vtkPoints> pts;
  pts->SetData(xyz);
  pd->SetPoints(pts);
  vtkNew<vtkIdTypeArray> offsets, conn;
  offsets->SetNumberOfValues(vtkIdType(n + 1));
  conn->SetNumberOfValues(vtkIdType(n));
  vtkIdType *o = offsets->GetPointer(0), *c = conn->GetPointer(0);
  for (std::size_t i = 0; i <= n; ++i)
    o[i] = vtkIdType(i);
  for (std::size_t i = 0; i < n; ++i)
    c[i] = vtkIdType(i);
  vtkNew<vtkCellArray> verts;
  verts->SetData(offsets, conn);
  pd->SetVerts(verts);
  for (const PointSet::Floats &a : ps.arrays) {
    if (a.values.size() != n * std::size_t(a.components))
      throw std::logic_error("array " + a.name + ": wrong size");
    vtkNew<vtkFloatArray> v;
    v->SetName(a.name.c_str());
    v->SetNumberOfComponents(a.components);
    v->SetArray(const_cast<float *>(a.values.data()), vtkIdType(a.values.size()), 1);
    pd->GetPointData()->AddArray(v);
  }
  for (const auto &[name, values] : ps.int_arrays) {
    vtkNew<vtkTypeUInt32Array> v;
    v->SetName(name.c_str());
    v->SetArray(const_cast<std::uint32_t *>(values.data()), vtkIdType(values.size()), 1);
    pd->GetPointData()->AddArray(v);
  }
  add_info(pd->GetFieldData(), info);
  write_atomic<vtkXMLPolyDataWriter>(file, pd.Get(), false);
}

std::size_t write_contour_vtp(const fs::path &file, const Grid &g, double level,
                              const std::array<double, 3> &scale,
                              const std::array<double, 3> &shift, const FileInfo &info) {
  vtkNew<vtkImageData> img;
  img->SetDimensions(g.n[0], g.n[1], g.n[2]);
  img->SetOrigin(g.origin[0], g.origin[1], g.origin[2]);
  img->SetSpacing(g.spacing[0], g.spacing[1], g.spacing[2]);
  vtkNew<vtkFloatArray> s;
  s->SetName("indicator");
  s->SetArray(const_cast<float *>(g.v.data()), vtkIdType(g.v.size()), 1); // no copy, not owned
  img->GetPointData()->SetScalars(s);
  vtkSmartPointer<vtkPolyData> out;
  if (g.n[2] > 1) {
    vtkNew<vtkFlyingEdges3D> fe;
    fe->SetInputData(img);
    fe->SetValue(0, level);
    fe->ComputeNormalsOff();
    fe->ComputeGradientsOff();
    fe->ComputeScalarsOff();
    fe->Update();
    out = fe->GetOutput();
  } else {
    vtkNew<vtkFlyingEdges2D> fe;
    fe->SetInputData(img);
    fe->SetValue(0, level);
    fe->ComputeScalarsOff();
    fe->Update();
    out = fe->GetOutput();
  }
  vtkPoints *pts = out->GetPoints();
  const vtkIdType np = pts ? pts->GetNumberOfPoints() : 0;
  for (vtkIdType i = 0; i < np; ++i) {
    double p[3];
    pts->GetPoint(i, p);
    for (int d = 0; d < 3; ++d)
      p[d] = scale[d] * p[d] + shift[d];
    pts->SetPoint(i, p);
  }
  vtkNew<vtkPolyData> pd;
  pd->ShallowCopy(out);
  add_info(pd->GetFieldData(), info);
  write_atomic<vtkXMLPolyDataWriter>(file, pd.Get(), true);
  return std::size_t(np);
}

void write_image_vti(const fs::path &file, const Image &im, const FileInfo &info) {
  vtkNew<vtkImageData> img;
  img->SetDimensions(im.n[0], im.n[1], im.n[2]);
  img->SetOrigin(im.origin[0], im.origin[1], im.origin[2]);
  img->SetSpacing(im.spacing[0], im.spacing[1], im.spacing[2]);
  const std::size_t n = std::size_t(im.n[0]) * im.n[1] * im.n[2];
  for (const Array &a : im.arrays)
    img->GetPointData()->AddArray(float_array(a, n));
  add_info(img->GetFieldData(), info);
  write_atomic<vtkXMLImageDataWriter>(file, img.Get(), true);
}

void write_pvd(const fs::path &file, const std::vector<std::pair<double, std::string>> &entries) {
  const fs::path tmp = file.string() + ".tmp";
  {
    std::ofstream o(tmp);
    o.precision(12);
    o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
    for (const auto &[t, f] : entries)
      o << "    <DataSet timestep=\"" << t << "\" group=\"\" part=\"0\" file=\"" << f << "\"/>\n";
    o << "  </Collection>\n</VTKFile>\n";
    if (!o)
      throw std::runtime_error(file.string() + ": cannot write");
  }
  fs::rename(tmp, file);
}

namespace {
void read_arrays(vtkDataSet *ds, VtkContent &c) {
  c.points = std::size_t(ds->GetNumberOfPoints());
  c.cells = std::size_t(ds->GetNumberOfCells());
  vtkPointData *pdata = ds->GetPointData();
  for (int a = 0; a < pdata->GetNumberOfArrays(); ++a) {
    vtkDataArray *arr = pdata->GetArray(a);
    if (!arr || !arr->GetName())
      continue;
    Array out;
    out.name = arr->GetName();
    out.components = arr->GetNumberOfComponents();
    out.values.resize(std::size_t(arr->GetNumberOfTuples()) * out.components);
    for (vtkIdType i = 0; i < arr->GetNumberOfTuples(); ++i)
      for (int k = 0; k < out.components; ++k)
        out.values[std::size_t(i) * out.components + k] = arr->GetComponent(i, k);
    c.arrays[out.name] = std::move(out);
  }
  vtkFieldData *fd = ds->GetFieldData();
  for (int a = 0; a < fd->GetNumberOfArrays(); ++a) {
    vtkAbstractArray *arr = fd->GetAbstractArray(a);
    if (!arr || !arr->GetName() || arr->GetNumberOfValues() < 1)
      continue;
    if (auto *s = vtkStringArray::SafeDownCast(arr))
      c.strings[arr->GetName()] = s->GetValue(0);
    else if (auto *d = vtkDataArray::SafeDownCast(arr))
      c.numbers[arr->GetName()] = d->GetComponent(0, 0);
  }
}
} // namespace

VtkContent read_vtk(const fs::path &file) {
  VtkContent c;
  const std::string ext = file.extension().string();
  if (ext == ".vtp") {
    vtkNew<vtkXMLPolyDataReader> r;
    if (!r->CanReadFile(file.c_str()))
      throw std::runtime_error(file.string() + ": not a VTK XML PolyData file");
    r->SetFileName(file.c_str());
    r->Update();
    vtkPolyData *pd = r->GetOutput();
    read_arrays(pd, c);
    c.coords.resize(c.points);
    for (std::size_t i = 0; i < c.points; ++i)
      pd->GetPoint(vtkIdType(i), c.coords[i].data());
  } else if (ext == ".vti") {
    vtkNew<vtkXMLImageDataReader> r;
    if (!r->CanReadFile(file.c_str()))
      throw std::runtime_error(file.string() + ": not a VTK XML ImageData file");
    r->SetFileName(file.c_str());
    r->Update();
    vtkImageData *img = r->GetOutput();
    read_arrays(img, c);
    img->GetDimensions(c.dims.data());
    img->GetOrigin(c.origin.data());
    img->GetSpacing(c.spacing.data());
  } else {
    throw std::runtime_error(file.string() + ": unknown VTK file kind '" + ext + "'");
  }
  return c;
}

} // namespace post
