// Particle output for ParaView: one VTU (points with radius, velocity, id and
// motion kind) per call, and a PVD collection that lists them with their times.
#pragma once

#include <string>
#include <utility>

#include "dem/system.h"

namespace shearband::dem
{

  class VtuSeries
  {
  public:
    explicit VtuSeries(std::string directory)
      : directory_(std::move(directory))
    {}
    // Writes DIR/particles_NNNNNN.vtu (N = index) and a DIR/particles.pvd that
    // lists indices 0..index at times index * interval (so a resumed run keeps
    // the series).
    void
    write(const System &system, long long index, double interval);

  private:
    std::string directory_;
  };

} // namespace shearband::dem
