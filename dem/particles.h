// Particle state as struct-of-arrays. Layout of every per-particle array:
//   [0, n_mobile)            mobile particles (integrated)
//   [n_mobile, n_real)       glued wall particles (moved rigidly with their
//   wall) [n_real, n_real+n_ghost) ghost images across periodic boundaries
//   (rebuilt with the
//                            neighbour list, refreshed every step from their
//                            source)
// Ids are stable labels, mobile ids below every glued id. The half neighbour
// list keeps a pair in one row, by index (frictionless) or id (frictional),
// glued particles last (System::rank_pairs): it never needs a glued row.
#pragma once

#include <cstdint>
#include <vector>

namespace shearband::dem
{

  enum class Motion : std::uint8_t
  {
    mobile        = 0,
    wall_static   = 1,
    wall_rotating = 2
  };

  struct Particles
  {
    std::size_t n_mobile = 0;
    std::size_t n_real   = 0; // mobile + glued
    std::size_t n_total  = 0; // real + ghosts
    bool        rotations =
      false; // angular velocities and torques exist (friction > 0)

    std::vector<double> x, y, z;
    std::vector<double> vx, vy, vz;
    std::vector<double> fx, fy, fz;
    std::vector<double> wx, wy, wz; // angular velocity (rotations only)
    std::vector<double> tx, ty, tz; // torque (rotations only)
    std::vector<double> radius;
    std::vector<double> inv_mass;    // 0 for glued particles
    std::vector<double> inv_inertia; // 0 for glued particles
    // How far the particle may move before the list must be rebuilt: its
    // share of the pair cut-off a_i + a_j + h_i + h_j of the last build.
    std::vector<double>       half_skin;
    std::vector<std::int64_t> id;
    std::vector<Motion>       motion;

    // Glued particles on a rotating wall sit at cylindrical (glue_r, glue_phi,
    // z): angle = glue_phi + Omega * (t - t_ref). Indexed by (k - n_mobile).
    std::vector<double> glue_r, glue_phi;

    // Tangential springs (friction only): each mobile particle owns the springs
    // of the contacts in its neighbour-list row, in its own frame.
    static constexpr int      spring_slots = 16;
    std::vector<std::int64_t> spring_partner; // n_mobile * slots, -1 = free
    std::vector<double>       spring_x, spring_y, spring_z;

    std::size_t
    n_glued() const
    {
      return n_real - n_mobile;
    }

    // Resizes every array to n_total entries, keeping the first n_real.
    void
    resize_total(std::size_t total);
    void
    allocate_springs();
  };

} // namespace shearband::dem
