#include "dem/system.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "common/contact_law.h"
#include "dem/periodic_images.h"

namespace shearband::dem
{

  namespace
  {

    // One thread's reactions: straight onto the partner, a ghost image's slot
    // included (fold_ghost_forces takes it to the source afterwards).
    // Glued particles move as the walls prescribe: no force on them is kept.
    template <bool Friction>
    struct SerialReactions
    {
      double     *fx, *fy, *fz, *tx, *ty, *tz;
      std::size_t n_mobile, n_real;
      void
      add(std::size_t j,
          double      rx,
          double      ry,
          double      rz,
          double      qx,
          double      qy,
          double      qz)
      {
        if (j >= n_mobile && j < n_real)
          return;
        fx[j] -= rx;
        fy[j] -= ry;
        fz[j] -= rz;
        if constexpr (Friction)
          {
            tx[j] -= qx;
            ty[j] -= qy;
            tz[j] -= qz;
          }
      }
    };

    // One function per kernel: inlined into one caller together, the two
    // shared a register allocation and the frictionless loop ran slower.
    template <bool Friction>
    [[gnu::noinline]] void
    serial_pass(Particles           &p,
                const NeighbourList &list,
                const ForceStep     &step,
                WorstOverlap        &overlap)
    {
      SerialReactions<Friction> reactions{p.fx.data(),
                                          p.fy.data(),
                                          p.fz.data(),
                                          Friction ? p.tx.data() : nullptr,
                                          Friction ? p.ty.data() : nullptr,
                                          Friction ? p.tz.data() : nullptr,
                                          p.n_mobile,
                                          p.n_real};
      pair_forces<Friction>(
        p, list, step, RowRange{0, p.n_mobile}, reactions, overlap);
    }

  } // namespace

  System::System(const Scene &scene, const Geometry &geo)
    : geometry(geo)
  {
    const auto &c       = scene.contact;
    contact.kn          = c.normal_stiffness;
    contact.gamma_n     = c.normal_damping;
    contact.friction    = c.friction;
    contact.kt          = c.tangential_stiffness > 0 ? c.tangential_stiffness :
                                                       2.0 / 7.0 * c.normal_stiffness;
    contact.gamma_t     = c.tangential_damping;
    particles.rotations = contact.friction > 0;
    dt                  = scene_time_step(scene);
    gravity             = scene.dem.gravity;
    radius_max          = scene.particles.radius_max;
    skin                = scene_skin(scene);
    threads             = std::max(1, scene.dem.threads);
    sort_interval       = std::max(1, scene.dem.sort_interval);
    adaptive_balance    = scene.dem.load_balance == LoadBalance::adaptive;
    overlap_limit       = scene.dem.overlap_limit;
    // Ring: rows sorted in layers along x, which in a sector from phi = 0 is
    // nearly the radius: two threads' blocks meet on a plane x = const of area
    // H x (sector width there), about half the sector's floor area that layers
    // along z share. Fewer particles read by both threads means fewer cache
    // lines moved between the cores each step.
    if (geometry.ring())
      cell_axes_ = {1, 2, 0};
    images = periodic_images(geometry);
  }

  void
  System::start_shearing()
  {
    shearing = true;
    step     = 0;
  }

  void
  System::refresh_glue_cache()
  {
    const auto &p = particles;
    glue_x0_.resize(p.glue_r.size());
    glue_y0_.resize(p.glue_r.size());
    for (std::size_t g = 0; g < p.glue_r.size(); ++g)
      {
        glue_x0_[g] = p.glue_r[g] * std::cos(p.glue_phi[g]);
        glue_y0_[g] = p.glue_r[g] * std::sin(p.glue_phi[g]);
      }
    // The rotating glued particles as runs of consecutive indices (one per
    // wall, as they were placed), and the farthest from the axis: the walls
    // turn rigidly, so it is the one that has moved most since a list build.
    glue_runs_.clear();
    glue_rotating_ = 0;
    glue_farthest_ = 0;
    double r_far   = -1;
    for (std::size_t k = p.n_mobile; k < p.n_real; ++k)
      {
        if (p.motion[k] != Motion::wall_rotating)
          continue;
        if (glue_runs_.empty() || glue_runs_.back().second != k)
          glue_runs_.push_back({k, k});
        ++glue_runs_.back().second;
        ++glue_rotating_;
        if (p.glue_r[k - p.n_mobile] > r_far)
          {
            r_far          = p.glue_r[k - p.n_mobile];
            glue_farthest_ = k;
          }
      }
  }

  void
  System::set_glued_kinematics()
  {
    // Before the drive starts every glued particle stays where it was placed.
    if (!shearing)
      return;
    auto        &p     = particles;
    const double omega = geometry.omega;
    const double c = std::cos(omega * time()), s = std::sin(omega * time());
    double *__restrict x  = p.x.data();
    double *__restrict y  = p.y.data();
    double *__restrict vx = p.vx.data();
    double *__restrict vy = p.vy.data();
    // indexed by k
    const double *__restrict x0 = glue_x0_.data() - p.n_mobile;
    const double *__restrict y0 = glue_y0_.data() - p.n_mobile;
    for (const auto &[begin, end] : glue_runs_)
      {
        for (std::size_t k = begin; k < end; ++k)
          {
            const double xk = c * x0[k] - s * y0[k], yk = s * x0[k] + c * y0[k];
            x[k]  = xk;
            y[k]  = yk;
            vx[k] = -omega * yk;
            vy[k] = omega * xk;
          }
        if (p.rotations)
          std::fill(p.wz.begin() + begin, p.wz.begin() + end, omega);
      }
  }

  bool
  System::glued_moved_far() const
  {
    if (!shearing || glue_runs_.empty())
      return false;
    const auto       &p = particles;
    const std::size_t k = glue_farthest_;
    const double dx = p.x[k] - list.x_built[k], dy = p.y[k] - list.y_built[k];
    return !(dx * dx + dy * dy <= 0.25 * list.skin * list.skin);
  }

  void
  System::wrap_periodic()
  {
    auto &p = particles;
    wrap_mobile(p, geometry, images);
    if (!geometry.ring() || !geometry.periodic_sector)
      return;
    // The rotating walls' particles: their angle at drive angle 0 back into
    // the sector.
    const double sector  = geometry.sector;
    const double omega_t = (shearing ? geometry.omega : 0.0) * time();
    bool         wrapped = false;
    for (std::size_t k = p.n_mobile; k < p.n_real; ++k)
      {
        if (p.motion[k] != Motion::wall_rotating)
          continue;
        double &phi0 = p.glue_phi[k - p.n_mobile];
        while (phi0 + omega_t >= sector)
          {
            phi0 -= sector;
            wrapped = true;
          }
      }
    if (wrapped)
      {
        refresh_glue_cache();
        set_glued_kinematics();
      }
  }

  void
  System::attach_restored_list()
  {
    measure_radius_max();
    refresh_glue_cache(); // balance_rows counts the rotating glued particles
    // The rows' costs as the build counted them, at the positions of the build
    // (ghost images as refresh_ghosts placed them): the row split of the run
    // that wrote the checkpoint, and so the same force sums and the same next
    // list.
    auto &p = particles;
    attach_ghost_metadata(p, list);
    std::vector<double> x(list.x_built), y(list.y_built), z(list.z_built);
    x.resize(p.n_total);
    y.resize(p.n_total);
    z.resize(p.n_total);
    for (std::size_t g = 0; g < list.ghost_source.size(); ++g)
      {
        const std::size_t k = p.n_real + g, src = list.ghost_source[g];
        x[k] = x[src];
        y[k] = y[src];
        z[k] = z[src];
        images[list.ghost_image[g]].apply_point(x[k], y[k]);
      }
    row_cost_.resize(p.n_mobile);
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      row_cost_[i] = row_work(list,
                              p.radius.data(),
                              i,
                              list.row_start[i],
                              list.row_start[i + 1],
                              x.data(),
                              y.data(),
                              z.data());
    balance_rows();
    set_glued_kinematics();
    refresh_ghosts(p, list, images, 0, list.ghost_source.size());
  }

  void
  System::measure_radius_max()
  {
    const auto &r = particles.radius;
    radius_max =
      std::max(radius_max,
               *std::max_element(r.begin(), r.begin() + particles.n_real));
  }

  void
  System::initialise()
  {
    measure_radius_max();
    refresh_glue_cache();
    set_glued_kinematics();
    rebuild_list();
    refresh_ghosts(particles, list, images, 0, list.ghost_source.size());
    compute_forces();
  }

  ForceStep
  System::force_step() const
  {
    return {contact, {geometry.ring(), geometry.r_in, geometry.r_out}, dt};
  }

  VerletStep
  System::verlet_step() const
  {
    return {dt, gravity, speed_limit};
  }

  BuiltPositions
  System::built_positions() const
  {
    return {list.x_built.data(),
            list.y_built.data(),
            list.z_built.data(),
            particles.half_skin.data()};
  }

  void
  System::zero_forces(std::size_t begin, std::size_t end)
  {
    auto                &p    = particles;
    std::vector<double> *f[6] = {&p.fx, &p.fy, &p.fz, &p.tx, &p.ty, &p.tz};
    for (int c = 0; c < (p.rotations ? 6 : 3); ++c)
      std::fill(f[c]->begin() + begin, f[c]->begin() + end, 0.0);
  }

  // Forces at the current state (the start of a run), by one thread;
  // advance() computes the later ones.
  void
  System::compute_forces()
  {
    auto &p = particles;
    zero_forces(0, p.n_total);
    serial_forces();
    fold_ghost_forces(p, list, images);
  }

  void
  System::serial_forces()
  {
    auto        &p = particles;
    WorstOverlap overlap;
    p.rotations ? serial_pass<true>(p, list, force_step(), overlap) :
                  serial_pass<false>(p, list, force_step(), overlap);
    note_overlap(overlap);
  }

  void
  System::note_overlap(const WorstOverlap &overlap)
  {
    const double worst = overlap.worst;
    if (worst > peak_overlap)
      {
#pragma omp critical(shearband_peak)
        peak_overlap = std::max(peak_overlap, worst);
      }
    if (!(worst > overlap_limit))
      return;
#pragma omp critical(shearband_overlap)
    if (worst > worst_overlap_)
      {
        worst_overlap_       = worst;
        const auto        &p = particles;
        std::ostringstream os;
        if (overlap.j == WorstOverlap::slot_overflow)
          os << "particle " << p.id[overlap.i] << " has more than "
             << Particles::spring_slots << " frictional contacts";
        else
          {
            os << "overlap of " << 100 * worst
               << " % of the smaller radius between particle "
               << p.id[overlap.i] << " and ";
            if (overlap.j >= 0)
              os << "particle " << overlap.j;
            else
              os << (overlap.j == bottom_wall         ? "the bottom wall" :
                     overlap.j == inner_cylinder_wall ? "the inner cylinder" :
                                                        "the outer cylinder");
          }
        os << " (limit " << 100 * overlap_limit
           << " %; time step too large or stiffness too small for the load?)";
        overlap_message_ = os.str();
      }
  }

  Fault
  System::particle_outside() const
  {
    const auto &p = particles;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      if (geometry.outside(p.x[i], p.y[i], p.z[i], p.radius[i]))
        {
          std::ostringstream os;
          os << "particle " << p.id[i] << " at (" << p.x[i] << ", " << p.y[i]
             << ", " << p.z[i] << ") m is "
             << (std::isfinite(p.x[i] + p.y[i] + p.z[i]) ?
                   "outside the domain" :
                   "NaN")
             << " at t = " << time() << " s";
          return {os.str()};
        }
    return {};
  }

  double
  System::kinetic_energy() const
  {
    const auto &p = particles;
    double      e = 0;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      {
        e += 0.5 / p.inv_mass[i] *
             (p.vx[i] * p.vx[i] + p.vy[i] * p.vy[i] + p.vz[i] * p.vz[i]);
        if (p.rotations)
          e += 0.5 / p.inv_inertia[i] *
               (p.wx[i] * p.wx[i] + p.wy[i] * p.wy[i] + p.wz[i] * p.wz[i]);
      }
    return e;
  }

  double
  System::gravitational_energy() const
  {
    const auto &p = particles;
    double      e = 0;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      e += gravity * p.z[i] / p.inv_mass[i];
    return e;
  }

  std::vector<ContactRecord>
  System::contacts() const
  {
    const auto             &p = particles;
    const ContactParameters c = contact;
    const Walls   walls{geometry.ring(), geometry.r_in, geometry.r_out};
    constexpr int S = Particles::spring_slots;
    std::vector<ContactRecord> out;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      {
        const double ai = p.radius[i];
        for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1];
             ++k)
          {
            const std::uint32_t j  = list.partner[k];
            const double        rx = p.x[i] - p.x[j], ry = p.y[i] - p.y[j],
                         rz = p.z[i] - p.z[j];
            PairGeometry g;
            if (!touching(rx, ry, rz, ai + p.radius[j], g))
              continue;
            const double vn = (p.vx[i] - p.vx[j]) * g.nx +
                              (p.vy[i] - p.vy[j]) * g.ny +
                              (p.vz[i] - p.vz[j]) * g.nz;
            const double  fn = normal_force(c.kn, c.gamma_n, g.delta, vn);
            ContactRecord r{
              p.id[i], p.id[j], fn * g.nx, fn * g.ny, fn * g.nz, -rx, -ry, -rz};
            if (p.rotations)
              for (int s = 0; s < S; ++s)
                if (p.spring_partner[i * S + s] == p.id[j])
                  {
                    const Tangential t =
                      elastic_tangential_force(c.kt,
                                               c.friction,
                                               fn,
                                               p.spring_x[i * S + s],
                                               p.spring_y[i * S + s],
                                               p.spring_z[i * S + s]);
                    r.fx += t.fx;
                    r.fy += t.fy;
                    r.fz += t.fz;
                  }
            out.push_back(r);
          }
        for_each_wall(
          walls,
          p.x[i],
          p.y[i],
          p.z[i],
          ai,
          [&](
            double delta, double nx, double ny, double nz, std::int64_t wall) {
            const double vn    = p.vx[i] * nx + p.vy[i] * ny + p.vz[i] * nz;
            const double fn    = normal_force(c.kn, c.gamma_n, delta, vn);
            const double reach = ai - delta; // centre to contact
            out.push_back({p.id[i],
                           wall,
                           fn * nx,
                           fn * ny,
                           fn * nz,
                           -reach * nx,
                           -reach * ny,
                           -reach * nz});
          });
      }
    return out;
  }

  double
  System::elastic_energy() const
  {
    const auto  &p  = particles;
    const double kn = contact.kn;
    const Walls  walls{geometry.ring(), geometry.r_in, geometry.r_out};
    double       e = 0;
    for (std::size_t i = 0; i < p.n_mobile; ++i)
      {
        for (std::uint32_t k = list.row_start[i]; k < list.row_start[i + 1];
             ++k)
          {
            const std::uint32_t j = list.partner[k];
            PairGeometry        g;
            if (touching(p.x[i] - p.x[j],
                         p.y[i] - p.y[j],
                         p.z[i] - p.z[j],
                         p.radius[i] + p.radius[j],
                         g))
              e += 0.5 * kn * g.delta * g.delta;
          }
        for_each_wall(walls,
                      p.x[i],
                      p.y[i],
                      p.z[i],
                      p.radius[i],
                      [&](double delta, double, double, double, std::int64_t) {
                        e += 0.5 * kn * delta * delta;
                      });
      }
    for (std::size_t q = 0; q < p.spring_partner.size(); ++q)
      if (p.spring_partner[q] >= 0)
        e += 0.5 * contact.kt *
             (p.spring_x[q] * p.spring_x[q] + p.spring_y[q] * p.spring_y[q] +
              p.spring_z[q] * p.spring_z[q]);
    return e;
  }

} // namespace shearband::dem
