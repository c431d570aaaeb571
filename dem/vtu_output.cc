#include "dem/vtu_output.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <tuple>
#include <vector>

#include "common/atomic_file.h"
#include "common/errors.h"

namespace shearband::dem
{

  namespace
  {

    // An UnstructuredGrid VTU with its arrays in one raw appended block (each
    // array preceded by its length in bytes as UInt64): binary, and readable by
    // ParaView and VTK's readers.
    class AppendedVtu
    {
    public:
      enum class Section
      {
        points,
        cells,
        point_data,
        cell_data
      };

      template <class T>
      void
      add(Section               section,
          const std::string    &name,
          const char           *vtk_type,
          int                   components,
          const std::vector<T> &v)
      {
        Array a{section,
                name,
                vtk_type,
                components,
                std::string(v.size() * sizeof(T), '\0')};
        if (!v.empty())
          std::memcpy(a.bytes.data(), v.data(), a.bytes.size());
        arrays_.push_back(std::move(a));
      }

      void
      save(const std::string &path, std::size_t points, std::size_t cells) const
      {
        std::ostringstream xml;
        xml
          << "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" "
             "header_type=\"UInt64\">\n<UnstructuredGrid><Piece NumberOfPoints=\""
          << points << "\" NumberOfCells=\"" << cells << "\">\n";
        std::uint64_t offset = 0;
        const char   *tags[] = {"Points", "Cells", "PointData", "CellData"};
        for (int s = 0; s < 4; ++s)
          {
            xml << "<" << tags[s] << ">\n";
            for (const auto &a : arrays_)
              {
                if (int(a.section) != s)
                  continue;
                xml << "<DataArray type=\"" << a.vtk_type << "\" Name=\""
                    << a.name << "\" NumberOfComponents=\"" << a.components
                    << "\" format=\"appended\" offset=\"" << offset << "\"/>\n";
                offset += sizeof(std::uint64_t) + a.bytes.size();
              }
            xml << "</" << tags[s] << ">\n";
          }
        xml
          << "</Piece></UnstructuredGrid>\n<AppendedData encoding=\"raw\">\n_";
        std::ofstream out(temporary_path(path), std::ios::binary);
        if (!out)
          throw RunError("cannot write " + temporary_path(path));
        out << xml.str();
        for (const auto &a : arrays_)
          {
            const std::uint64_t n = a.bytes.size();
            out.write(reinterpret_cast<const char *>(&n), sizeof n);
            out.write(a.bytes.data(), std::streamsize(a.bytes.size()));
          }
        out << "\n</AppendedData>\n</VTKFile>\n";
        out.close();
        if (!out)
          throw RunError("cannot write " + temporary_path(path));
        commit_temporary(path);
      }

    private:
      struct Array
      {
        Section     section;
        std::string name;
        const char *vtk_type;
        int         components;
        std::string bytes;
      };
      std::vector<Array> arrays_;
    };

    constexpr std::uint8_t vtk_vertex = 1, vtk_quad = 9;
    constexpr double       degree = 3.14159265358979323846 / 180;

    // The smooth walls as quads: cylinders and bottom annuli over the sector
    // (rings), the bottom plane (box). Cell data: which wall, and whether it
    // turns with the drive.
    void
    write_walls(const Geometry &g, const std::string &path)
    {
      std::vector<double>       points;
      std::vector<std::int64_t> connectivity, offsets;
      std::vector<std::int32_t> wall;
      std::vector<std::uint8_t> types, rotating;
      auto quad = [&](const double(&c)[4][3], int id, bool turns) {
        const std::int64_t first = std::int64_t(points.size() / 3);
        for (const auto &p : c)
          points.insert(points.end(), {p[0], p[1], p[2]});
        for (int k = 0; k < 4; ++k)
          connectivity.push_back(first + k);
        offsets.push_back(std::int64_t(connectivity.size()));
        types.push_back(vtk_quad);
        wall.push_back(id);
        rotating.push_back(turns);
      };
      if (g.ring())
        {
          const double height   = g.fill_height;
          const int    segments = std::max(
            8, int(std::ceil(g.sector / (2 * degree)))); // 2-degree facets
          const bool split = g.type == GeometryType::split_bottom &&
                             g.bottom == BottomType::split;
          for (int k = 0; k < segments; ++k)
            {
              const double a0 = g.sector * k / segments,
                           a1 = g.sector * (k + 1) / segments;
              const double c0 = std::cos(a0), s0 = std::sin(a0),
                           c1 = std::cos(a1), s1 = std::sin(a1);
              for (const auto &[radius, id, turns] :
                   {std::tuple{g.r_in, 0, false}, std::tuple{g.r_out, 1, true}})
                quad({{radius * c0, radius * s0, 0},
                      {radius * c1, radius * s1, 0},
                      {radius * c1, radius * s1, height},
                      {radius * c0, radius * s0, height}},
                     id,
                     turns);
              if (g.bottom == BottomType::free)
                continue;
              auto annulus = [&](double r0, double r1, int id, bool turns) {
                quad({{r0 * c0, r0 * s0, 0},
                      {r1 * c0, r1 * s0, 0},
                      {r1 * c1, r1 * s1, 0},
                      {r0 * c1, r0 * s1, 0}},
                     id,
                     turns);
              };
              if (split)
                {
                  annulus(g.r_in, g.r_split, 2, false);
                  annulus(g.r_split, g.r_out, 3, true);
                }
              else
                {
                  annulus(g.r_in, g.r_out, 2, false);
                }
            }
        }
      else
        {
          quad({{0, 0, 0}, {g.lx, 0, 0}, {g.lx, g.ly, 0}, {0, g.ly, 0}},
               2,
               false);
        }
      AppendedVtu vtu;
      using S = AppendedVtu::Section;
      vtu.add(S::points, "Points", "Float64", 3, points);
      vtu.add(S::cells, "connectivity", "Int64", 1, connectivity);
      vtu.add(S::cells, "offsets", "Int64", 1, offsets);
      vtu.add(S::cells, "types", "UInt8", 1, types);
      vtu.add(S::cell_data, "wall", "Int32", 1, wall);
      vtu.add(S::cell_data, "rotating", "UInt8", 1, rotating);
      vtu.save(path, points.size() / 3, types.size());
    }

  } // namespace

  void
  VtuSeries::write(const System &s, long long index, double interval)
  {
    const Particles  &p = s.particles;
    const std::size_t n = p.n_real;
    char              name[64];
    std::snprintf(name, sizeof name, "particles_%06lld.vtu", index);
    std::filesystem::create_directories(directory_);
    // Rewritten with every frame (a few hundred quads): a new run into the same
    // directory must not show the walls of the last one.
    write_walls(s.geometry, directory_ + "/walls.vtu");

    std::vector<double>       points(3 * n), velocity(3 * n);
    std::vector<std::int64_t> connectivity(n), offsets(n), id(n);
    std::vector<std::uint8_t> types(n, vtk_vertex), motion(n);
    for (std::size_t i = 0; i < n; ++i)
      {
        points[3 * i] = p.x[i], points[3 * i + 1] = p.y[i],
                   points[3 * i + 2] = p.z[i];
        velocity[3 * i] = p.vx[i], velocity[3 * i + 1] = p.vy[i],
                     velocity[3 * i + 2] = p.vz[i];
        connectivity[i] = std::int64_t(i), offsets[i] = std::int64_t(i + 1),
        id[i]     = p.id[i];
        motion[i] = std::uint8_t(p.motion[i]);
      }
    AppendedVtu vtu;
    using S = AppendedVtu::Section;
    vtu.add(S::points, "Points", "Float64", 3, points);
    vtu.add(S::cells, "connectivity", "Int64", 1, connectivity);
    vtu.add(S::cells, "offsets", "Int64", 1, offsets);
    vtu.add(S::cells, "types", "UInt8", 1, types);
    vtu.add(S::point_data,
            "radius",
            "Float64",
            1,
            std::vector<double>(p.radius.begin(), p.radius.begin() + n));
    vtu.add(S::point_data, "velocity", "Float64", 3, velocity);
    vtu.add(S::point_data, "id", "Int64", 1, id);
    vtu.add(S::point_data, "motion", "UInt8", 1, motion);
    vtu.save(directory_ + "/" + name, n, n);

    // The collection: the particles (part 0) and the walls (part 1) at every
    // time.
    std::ostringstream pvd;
    pvd
      << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
    for (long long k = 0; k <= index; ++k)
      {
        std::snprintf(name, sizeof name, "particles_%06lld.vtu", k);
        if (!std::filesystem::exists(directory_ + "/" + name))
          continue;
        pvd << "<DataSet timestep=\"" << k * interval << "\" part=\"0\" file=\""
            << name << "\"/>\n"
            << "<DataSet timestep=\"" << k * interval
            << "\" part=\"1\" file=\"walls.vtu\"/>\n";
      }
    pvd << "</Collection>\n</VTKFile>\n";
    write_file_atomic(directory_ + "/particles.pvd", pvd.str());
  }

} // namespace shearband::dem
