#include "dem/particles.h"

namespace shearband::dem
{

  void
  Particles::resize_total(std::size_t total)
  {
    n_total = total;
    for (auto *v : {&x,
                    &y,
                    &z,
                    &vx,
                    &vy,
                    &vz,
                    &fx,
                    &fy,
                    &fz,
                    &radius,
                    &inv_mass,
                    &inv_inertia,
                    &half_skin})
      v->resize(total, 0.0);
    if (rotations)
      for (auto *v : {&wx, &wy, &wz, &tx, &ty, &tz})
        v->resize(total, 0.0);
    id.resize(total, -1);
    motion.resize(total, Motion::mobile);
  }

  void
  Particles::allocate_springs()
  {
    if (!rotations)
      return;
    spring_partner.assign(n_mobile * spring_slots, -1);
    spring_x.assign(n_mobile * spring_slots, 0.0);
    spring_y.assign(n_mobile * spring_slots, 0.0);
    spring_z.assign(n_mobile * spring_slots, 0.0);
  }

} // namespace shearband::dem
