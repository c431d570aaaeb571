#include "dem/periodic_images.h"

#include <cmath>

#include "common/contact_law.h"

namespace shearband::dem
{

  std::vector<ImageTransform>
  periodic_images(const Geometry &geometry)
  {
    if (geometry.ring())
      {
        const double phi = geometry.sector;
        return {{std::cos(phi), std::sin(phi), 0, 0},
                {std::cos(phi), -std::sin(phi), 0, 0}};
      }
    std::vector<ImageTransform> images(9);
    for (int sx = -1; sx <= 1; ++sx)
      for (int sy = -1; sy <= 1; ++sy)
        images[(sx + 1) * 3 + (sy + 1)] = {1,
                                           0,
                                           sx * geometry.lx,
                                           sy * geometry.ly};
    return images;
  }

  void
  transform_particle(Particles &p, std::size_t i, const ImageTransform &t)
  {
    t.apply_point(p.x[i], p.y[i]);
    t.apply_vector(p.vx[i], p.vy[i]);
    t.apply_vector(p.fx[i], p.fy[i]);
    if (p.rotations)
      {
        t.apply_vector(p.wx[i], p.wy[i]);
        t.apply_vector(p.tx[i], p.ty[i]);
        if (i < p.n_mobile)
          for (int s = 0; s < Particles::spring_slots; ++s)
            t.apply_vector(p.spring_x[i * Particles::spring_slots + s],
                           p.spring_y[i * Particles::spring_slots + s]);
      }
  }

  void
  wrap_mobile(Particles                         &p,
              const Geometry                    &geometry,
              const std::vector<ImageTransform> &images)
  {
    if (geometry.ring())
      {
        if (!geometry.periodic_sector)
          return;
        const double sector = geometry.sector;
        // A sector of at most pi holds the points with y > 0 and
        // x sin(Phi) - y cos(Phi) > 0. Where both exceed the margin, atan2
        // would give 0 < phi < Phi too: only the particles within rounding of
        // a plane pay for it.
        const bool       half_plane = sector <= pi;
        const double     sin_phi = std::sin(sector), cos_phi = std::cos(sector);
        constexpr double margin = 1e-12;
        for (std::size_t i = 0; i < p.n_mobile; ++i)
          {
            const double x = p.x[i], y = p.y[i];
            const double tol = margin * (std::abs(x) + std::abs(y));
            if (half_plane && y > tol && x * sin_phi - y * cos_phi > tol)
              continue;
            double phi = std::atan2(y, x);
            if (phi < 0)
              phi += 2 * pi;
            if (phi < sector)
              continue;
            // Left through phi = Phi (rotate back by -Phi) or through phi = 0
            // (by +Phi).
            transform_particle(
              p, i, (phi - sector) < (2 * pi - phi) ? images[1] : images[0]);
          }
        return;
      }
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      {
        p.x[i] -= geometry.lx * std::floor(p.x[i] / geometry.lx);
        p.y[i] -= geometry.ly * std::floor(p.y[i] / geometry.ly);
      }
  }

  void
  find_ghosts(const Particles &p,
              const Geometry  &geometry,
              double           margin,
              NeighbourList   &list)
  {
    list.ghost_source.clear();
    list.ghost_image.clear();
    auto add = [&](std::size_t src, int image) {
      list.ghost_source.push_back(std::uint32_t(src));
      list.ghost_image.push_back(std::uint8_t(image));
    };
    if (geometry.ring())
      {
        if (geometry.periodic_sector)
          for (std::size_t i = 0; i < p.n_real; ++i)
            {
              if (geometry.distance_to_start_plane(p.x[i], p.y[i]) < margin)
                add(i, 0); // image at +Phi
              if (geometry.distance_to_end_plane(p.x[i], p.y[i]) < margin)
                add(i, 1); // image at -Phi
            }
        return;
      }
    const double lx = geometry.lx, ly = geometry.ly;
    for (std::size_t i = 0; i < p.n_real; ++i)
      {
        const int sx = p.x[i] < margin ? 1 : (p.x[i] > lx - margin ? -1 : 0);
        const int sy = p.y[i] < margin ? 1 : (p.y[i] > ly - margin ? -1 : 0);
        if (sx)
          add(i, (sx + 1) * 3 + 1);
        if (sy)
          add(i, 1 * 3 + (sy + 1));
        if (sx && sy)
          add(i, (sx + 1) * 3 + (sy + 1));
      }
  }

  void
  attach_ghost_metadata(Particles &p, const NeighbourList &list)
  {
    p.resize_total(p.n_real + list.ghost_source.size());
    for (std::size_t g = 0; g < list.ghost_source.size(); ++g)
      {
        const std::size_t k = p.n_real + g, src = list.ghost_source[g];
        p.radius[k]      = p.radius[src];
        p.inv_mass[k]    = p.inv_mass[src];
        p.inv_inertia[k] = p.inv_inertia[src];
        p.half_skin[k]   = p.half_skin[src];
        p.id[k]          = p.id[src];
        p.motion[k]      = p.motion[src];
      }
  }

  void
  refresh_ghosts(Particles                         &p,
                 const NeighbourList               &list,
                 const std::vector<ImageTransform> &images,
                 std::size_t                        begin,
                 std::size_t                        end)
  {
    for (std::size_t g = begin; g < end; ++g)
      {
        const std::size_t     k = p.n_real + g, src = list.ghost_source[g];
        const ImageTransform &t = images[list.ghost_image[g]];
        p.x[k]                  = p.x[src];
        p.y[k]                  = p.y[src];
        p.z[k]                  = p.z[src];
        t.apply_point(p.x[k], p.y[k]);
        p.vx[k] = p.vx[src];
        p.vy[k] = p.vy[src];
        p.vz[k] = p.vz[src];
        t.apply_vector(p.vx[k], p.vy[k]);
        if (p.rotations)
          {
            p.wx[k] = p.wx[src];
            p.wy[k] = p.wy[src];
            p.wz[k] = p.wz[src];
            t.apply_vector(p.wx[k], p.wy[k]);
          }
      }
  }

  void
  fold_ghost_forces(Particles                         &p,
                    const NeighbourList               &list,
                    const std::vector<ImageTransform> &images)
  {
    for (std::size_t g = 0; g < list.ghost_source.size(); ++g)
      {
        const std::size_t k = p.n_real + g, src = list.ghost_source[g];
        if (src >= p.n_mobile)
          continue; // glued: no force needed
        const ImageTransform &t  = images[list.ghost_image[g]];
        double                fx = p.fx[k], fy = p.fy[k];
        t.apply_inverse_vector(fx, fy);
        p.fx[src] += fx;
        p.fy[src] += fy;
        p.fz[src] += p.fz[k];
        if (p.rotations)
          {
            double tx = p.tx[k], ty = p.ty[k];
            t.apply_inverse_vector(tx, ty);
            p.tx[src] += tx;
            p.ty[src] += ty;
            p.tz[src] += p.tz[k];
          }
      }
  }

} // namespace shearband::dem
