// XDMF descriptions of fields.h5 and prediction.h5 for ParaView ("Xdmf3
// Reader"): the (r, z) grid as a 2-D rectilinear mesh of the bin centres and
// every /fields dataset as a node attribute, read from the HDF5 file itself
// (nothing is copied).
#pragma once

#include <string>
#include <vector>

#include "common/fields_file.h"

namespace shearband
{

  struct XdmfGrid
  {
    std::string name; // the block's name in ParaView
    std::string
      h5_file; // as written into the XDMF: relative to the XDMF file's folder
    const FieldsData *data;
  };

  // One grid per entry; several grids form a spatial collection (the DEM beside
  // the predictions on the same grid). Written to a temporary file and renamed.
  void
  write_xdmf(const std::string &path, const std::vector<XdmfGrid> &grids);

} // namespace shearband
