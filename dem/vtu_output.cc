#include "dem/vtu_output.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>

#include "common/errors.h"

namespace shearband::dem {

void VtuSeries::write(const System& s, long long index, double interval) {
  const Particles& p = s.particles;
  const std::size_t n = p.n_real;
  char name[64];
  std::snprintf(name, sizeof name, "particles_%06lld.vtu", index);
  std::filesystem::create_directories(directory_);
  const std::string path = directory_ + "/" + name;
  {
    std::ofstream out(path + ".tmp");
    if (!out) throw RunError("cannot write " + path);
    out << std::setprecision(9);
    out << "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\">\n"
        << "<UnstructuredGrid><Piece NumberOfPoints=\"" << n << "\" NumberOfCells=\"" << n << "\">\n"
        << "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << p.x[i] << ' ' << p.y[i] << ' ' << p.z[i] << '\n';
    out << "</DataArray></Points>\n<Cells><DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << i << '\n';
    out << "</DataArray><DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << i + 1 << '\n';
    out << "</DataArray><DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << "1\n";  // VTK_VERTEX
    out << "</DataArray></Cells>\n<PointData Scalars=\"radius\" Vectors=\"velocity\">\n"
        << "<DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << p.radius[i] << '\n';
    out << "</DataArray><DataArray type=\"Float64\" Name=\"velocity\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << p.vx[i] << ' ' << p.vy[i] << ' ' << p.vz[i] << '\n';
    out << "</DataArray><DataArray type=\"Int64\" Name=\"id\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << p.id[i] << '\n';
    out << "</DataArray><DataArray type=\"UInt8\" Name=\"motion\" format=\"ascii\">\n";
    for (std::size_t i = 0; i < n; ++i) out << int(p.motion[i]) << '\n';
    out << "</DataArray></PointData>\n</Piece></UnstructuredGrid></VTKFile>\n";
    if (!out) throw RunError("cannot write " + path);
  }
  std::filesystem::rename(path + ".tmp", path);
  std::ofstream pvd(directory_ + "/particles.pvd");
  pvd << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
  for (long long k = 0; k <= index; ++k) {
    std::snprintf(name, sizeof name, "particles_%06lld.vtu", k);
    if (std::filesystem::exists(directory_ + "/" + name))
      pvd << "<DataSet timestep=\"" << k * interval << "\" file=\"" << name << "\"/>\n";
  }
  pvd << "</Collection>\n</VTKFile>\n";
}

}  // namespace shearband::dem
