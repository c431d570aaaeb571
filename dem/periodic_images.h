// Ghost images across the periodic boundaries: a rotated copy of each particle
// near the sector's planes (ring) or a shifted copy near the box's sides. The
// list build finds them, every step refreshes them from their source, and the
// forces they take go back to the source, in the source's frame.
#pragma once

#include <cstddef>
#include <vector>

#include "dem/geometry.h"
#include "dem/neighbour_search.h"
#include "dem/particles.h"

namespace shearband::dem
{

  // The geometry's image transforms: ring, 0 = rotation by +Phi, 1 = by -Phi;
  // box, (sx + 1) * 3 + (sy + 1) for shifts sx, sy in {-1, 0, 1}.
  std::vector<ImageTransform>
  periodic_images(const Geometry &geometry);

  // Moves particle i (position, velocity, force, spin, torque and, if mobile,
  // its springs) by the image transform t.
  void
  transform_particle(Particles &p, std::size_t i, const ImageTransform &t);

  // Brings every mobile particle that left through a periodic boundary back in.
  void
  wrap_mobile(Particles                         &p,
              const Geometry                    &geometry,
              const std::vector<ImageTransform> &images);

  // The ghost list: every real particle within `margin` of a periodic boundary
  // gets an image on the other side. Then the ghosts' slots in the particle
  // arrays, with their sources' radius, mass, id and motion.
  void
  find_ghosts(const Particles &p,
              const Geometry  &geometry,
              double           margin,
              NeighbourList   &list);
  void
  attach_ghost_metadata(Particles &p, const NeighbourList &list);

  // Positions and velocities of ghosts [begin, end) from their sources.
  void
  refresh_ghosts(Particles                         &p,
                 const NeighbourList               &list,
                 const std::vector<ImageTransform> &images,
                 std::size_t                        begin,
                 std::size_t                        end);

  // Forces and torques written to ghost slots, added to their mobile sources.
  void
  fold_ghost_forces(Particles                         &p,
                    const NeighbourList               &list,
                    const std::vector<ImageTransform> &images);

} // namespace shearband::dem
