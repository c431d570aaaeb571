#include "common/xdmf.h"

#include <cstdio>
#include <fstream>
#include <sstream>

#include "common/atomic_file.h"

namespace shearband
{

  namespace
  {

    void
    data_item(std::ostream      &x,
              const std::string &dims,
              const std::string &file,
              const std::string &dataset,
              const char        *indent)
    {
      x << indent << "<DataItem Dimensions=\"" << dims
        << "\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << file
        << ":" << dataset << "</DataItem>\n";
    }

    void
    grid(std::ostream &x, const XdmfGrid &g, const char *indent)
    {
      const FieldsData &d  = *g.data;
      const std::string nr = std::to_string(d.n_r()),
                        nz = std::to_string(d.n_z());
      const std::string in(indent);
      x << in << "<Grid Name=\"" << g.name << "\" GridType=\"Uniform\">\n"
        << in << "  <Topology TopologyType=\"2DRectMesh\" Dimensions=\"" << nz
        << " " << nr << "\"/>\n"
        << in << "  <Geometry GeometryType=\"VXVY\">\n";
      data_item(x, nr, g.h5_file, "/grid/r", (in + "    ").c_str());
      data_item(x, nz, g.h5_file, "/grid/z", (in + "    ").c_str());
      x << in << "  </Geometry>\n";
      for (const auto &entry : d.fields)
        {
          x << in << "  <Attribute Name=\"" << entry.first
            << "\" AttributeType=\"Scalar\" Center=\"Node\">\n";
          data_item(x,
                    nz + " " + nr,
                    g.h5_file,
                    "/fields/" + entry.first,
                    (in + "    ").c_str());
          x << in << "  </Attribute>\n";
        }
      x << in << "</Grid>\n";
    }

  } // namespace

  void
  write_xdmf(const std::string &path, const std::vector<XdmfGrid> &grids)
  {
    std::ostringstream x;
    x << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n  <Domain>\n";
    if (grids.size() == 1)
      {
        grid(x, grids[0], "    ");
      }
    else
      {
        x << "    <Grid Name=\"fields and predictions\" GridType=\"Collection\" CollectionType=\"Spatial\">\n";
        for (const auto &g : grids)
          grid(x, g, "      ");
        x << "    </Grid>\n";
      }
    x << "  </Domain>\n</Xdmf>\n";
    write_file_atomic(path, x.str());
  }

} // namespace shearband
