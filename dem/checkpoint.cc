#include "dem/checkpoint.h"

#include <cstdio>
#include <sstream>

#include "common/atomic_file.h"
#include "common/code_version.h"
#include "common/errors.h"
#include "common/hdf5_file.h"

namespace shearband::dem
{

  namespace
  {

    constexpr std::int64_t checkpoint_format = 1;

    template <class T>
    std::vector<T>
    head(const std::vector<T> &v, std::size_t n)
    {
      return std::vector<T>(v.begin(), v.begin() + std::min(n, v.size()));
    }

    std::vector<std::uint8_t>
    motion_bytes(const Particles &p, std::size_t n)
    {
      std::vector<std::uint8_t> m(n);
      for (std::size_t i = 0; i < n; ++i)
        m[i] = std::uint8_t(p.motion[i]);
      return m;
    }

  } // namespace

  void
  write_checkpoint(const std::string     &path,
                   const System          &s,
                   const RunClock        &clock,
                   const std::mt19937_64 &rng,
                   const std::string     &scene_text,
                   const RunObserver     *observer)
  {
    const std::string tmp = temporary_path(path);
    {
      Hdf5File          f(tmp, Hdf5File::Mode::truncate);
      const Particles  &p = s.particles;
      const std::size_t n = p.n_real;
      f.write_attribute("format", checkpoint_format);
      f.write_attribute("phase", std::int64_t(clock.phase));
      f.write_attribute("settle_time", clock.settle_time);
      f.write_attribute("step", std::int64_t(s.step));
      f.write_attribute("time", s.time());
      f.write_attribute("dt", s.dt);
      f.write_attribute("shearing", std::int64_t(s.shearing));
      f.write_attribute("n_mobile", std::int64_t(p.n_mobile));
      f.write_attribute("n_real", std::int64_t(n));
      f.write_attribute("rotations", std::int64_t(p.rotations));
      f.write_attribute("list_builds", std::int64_t(s.list.builds));
      f.write_attribute("steps_since_sort",
                        std::int64_t(s.list.steps_since_sort));
      f.write_attribute("list_skin", s.list.skin);
      std::ostringstream r;
      r << rng;
      f.write_attribute("rng", r.str());
      f.write_attribute("scene", scene_text);
      f.write_attribute("code", code_identity());
      f.write("/particles/x", head(p.x, n));
      f.write("/particles/y", head(p.y, n));
      f.write("/particles/z", head(p.z, n));
      f.write("/particles/vx", head(p.vx, n));
      f.write("/particles/vy", head(p.vy, n));
      f.write("/particles/vz", head(p.vz, n));
      f.write("/particles/fx", head(p.fx, n));
      f.write("/particles/fy", head(p.fy, n));
      f.write("/particles/fz", head(p.fz, n));
      f.write("/particles/radius", head(p.radius, n));
      f.write("/particles/inv_mass", head(p.inv_mass, n));
      f.write("/particles/inv_inertia", head(p.inv_inertia, n));
      f.write("/particles/id", head(p.id, n));
      f.write("/particles/motion", motion_bytes(p, n));
      f.write("/particles/glue_r", p.glue_r);
      f.write("/particles/glue_phi", p.glue_phi);
      if (p.rotations)
        {
          f.write("/particles/wx", head(p.wx, n));
          f.write("/particles/wy", head(p.wy, n));
          f.write("/particles/wz", head(p.wz, n));
          f.write("/particles/tx", head(p.tx, n));
          f.write("/particles/ty", head(p.ty, n));
          f.write("/particles/tz", head(p.tz, n));
          f.write("/springs/partner", p.spring_partner);
          f.write("/springs/x", p.spring_x);
          f.write("/springs/y", p.spring_y);
          f.write("/springs/z", p.spring_z);
        }
      f.write("/list/row_start", s.list.row_start);
      f.write("/list/partner", s.list.partner);
      f.write("/list/ghost_source", s.list.ghost_source);
      f.write("/list/ghost_image", s.list.ghost_image);
      f.write("/list/x_built", s.list.x_built);
      f.write("/list/y_built", s.list.y_built);
      f.write("/list/z_built", s.list.z_built);
      f.write("/list/half_skin", head(p.half_skin, n));
      if (observer)
        observer->save(f);
    }
    commit_temporary(path);
  }

  void
  read_checkpoint(const std::string &path,
                  System            &s,
                  RunClock          &clock,
                  std::mt19937_64   &rng,
                  RunObserver       *observer)
  {
    Hdf5File f(path, Hdf5File::Mode::read);
    if (f.read_attribute_int64("format") != checkpoint_format)
      throw InputError(path,
                       "",
                       "checkpoint format " +
                         std::to_string(f.read_attribute_int64("format")) +
                         " is not the supported format " +
                         std::to_string(checkpoint_format));
    Particles &p = s.particles;
    if (bool(f.read_attribute_int64("rotations")) != p.rotations)
      throw InputError(
        path,
        "contact/friction",
        "the checkpoint was written with a different friction setting");
    if (f.read_attribute_double("dt") != s.dt)
      throw InputError(path,
                       "dem/time step",
                       "the checkpoint was written with a different time step");
    clock.phase             = Phase(f.read_attribute_int64("phase"));
    clock.settle_time       = f.read_attribute_double("settle_time");
    s.step                  = f.read_attribute_int64("step");
    s.shearing              = f.read_attribute_int64("shearing") != 0;
    s.list.builds           = f.read_attribute_int64("list_builds");
    s.list.steps_since_sort = f.read_attribute_int64("steps_since_sort");
    // Without the list's skin (older checkpoints) the list is rebuilt at the
    // first step: a skin of 0 makes any displacement too far.
    s.list.skin =
      f.has_attribute("list_skin") ? f.read_attribute_double("list_skin") : 0.0;
    std::istringstream r(f.read_attribute_string("rng"));
    r >> rng;

    p.n_mobile = std::size_t(f.read_attribute_int64("n_mobile"));
    p.n_real   = std::size_t(f.read_attribute_int64("n_real"));
    p.resize_total(p.n_real);
    auto load = [&](const char *name, std::vector<double> &v) {
      auto d = f.read_double(std::string("/particles/") + name);
      if (d.size() != p.n_real)
        throw InputError(path,
                         "",
                         std::string("dataset /particles/") + name +
                           " has the wrong length");
      std::copy(d.begin(), d.end(), v.begin());
    };
    load("x", p.x);
    load("y", p.y);
    load("z", p.z);
    load("vx", p.vx);
    load("vy", p.vy);
    load("vz", p.vz);
    load("fx", p.fx);
    load("fy", p.fy);
    load("fz", p.fz);
    load("radius", p.radius);
    load("inv_mass", p.inv_mass);
    load("inv_inertia", p.inv_inertia);
    const auto ids    = f.read_int64("/particles/id");
    const auto motion = f.read_uint8("/particles/motion");
    for (std::size_t i = 0; i < p.n_real; ++i)
      {
        p.id[i]     = ids.at(i);
        p.motion[i] = Motion(motion.at(i));
      }
    p.glue_r   = f.read_double("/particles/glue_r");
    p.glue_phi = f.read_double("/particles/glue_phi");
    if (p.rotations)
      {
        load("wx", p.wx);
        load("wy", p.wy);
        load("wz", p.wz);
        load("tx", p.tx);
        load("ty", p.ty);
        load("tz", p.tz);
        p.spring_partner = f.read_int64("/springs/partner");
        p.spring_x       = f.read_double("/springs/x");
        p.spring_y       = f.read_double("/springs/y");
        p.spring_z       = f.read_double("/springs/z");
      }
    s.list.row_start    = f.read_uint32("/list/row_start");
    s.list.partner      = f.read_uint32("/list/partner");
    s.list.ghost_source = f.read_uint32("/list/ghost_source");
    s.list.ghost_image  = f.read_uint8("/list/ghost_image");
    s.list.x_built      = f.read_double("/list/x_built");
    s.list.y_built      = f.read_double("/list/y_built");
    s.list.z_built      = f.read_double("/list/z_built");
    // Older checkpoints: every particle's half skin was half the list's skin.
    if (f.exists("/list/half_skin"))
      {
        const auto h = f.read_double("/list/half_skin");
        if (h.size() != p.n_real)
          throw InputError(path,
                           "",
                           "dataset /list/half_skin has the wrong length");
        std::copy(h.begin(), h.end(), p.half_skin.begin());
      }
    else
      std::fill(p.half_skin.begin(), p.half_skin.end(), 0.5 * s.list.skin);
    if (s.list.row_start.size() != p.n_mobile + 1)
      throw InputError(path,
                       "",
                       "neighbour list does not match the particle count");
    s.attach_restored_list();
    if (observer)
      observer->load(f);
  }

  Frame
  capture_frame(const System &s)
  {
    const Particles  &p = s.particles;
    const std::size_t n = p.n_real;
    Frame             fr;
    fr.time   = s.time();
    fr.id     = head(p.id, n);
    fr.motion = motion_bytes(p, n);
    fr.radius = head(p.radius, n);
    fr.position.resize(3 * n);
    fr.velocity.resize(3 * n);
    for (std::size_t i = 0; i < n; ++i)
      {
        fr.position[3 * i]     = p.x[i];
        fr.position[3 * i + 1] = p.y[i];
        fr.position[3 * i + 2] = p.z[i];
        fr.velocity[3 * i]     = p.vx[i];
        fr.velocity[3 * i + 1] = p.vy[i];
        fr.velocity[3 * i + 2] = p.vz[i];
      }
    const auto        contacts = s.contacts();
    const std::size_t m        = contacts.size();
    fr.pair.resize(2 * m);
    fr.force.resize(3 * m);
    fr.branch.resize(3 * m);
    for (std::size_t c = 0; c < m; ++c)
      {
        const auto &k        = contacts[c];
        fr.pair[2 * c]       = k.id_i;
        fr.pair[2 * c + 1]   = k.id_j;
        fr.force[3 * c]      = k.fx;
        fr.force[3 * c + 1]  = k.fy;
        fr.force[3 * c + 2]  = k.fz;
        fr.branch[3 * c]     = k.bx;
        fr.branch[3 * c + 1] = k.by;
        fr.branch[3 * c + 2] = k.bz;
      }
    return fr;
  }

  void
  write_snapshot(const std::string &path,
                 const System      &s,
                 const std::string &scene_text)
  {
    const std::string tmp = temporary_path(path);
    {
      Hdf5File          f(tmp, Hdf5File::Mode::truncate);
      const Particles  &p  = s.particles;
      const Frame       fr = capture_frame(s);
      const std::size_t n = fr.motion.size(), m = fr.pair.size() / 2;
      f.write_attribute("time", fr.time);
      f.write_attribute("step", std::int64_t(s.step));
      f.write_attribute("n_mobile", std::int64_t(p.n_mobile));
      f.write_attribute("Omega", s.shearing ? s.geometry.omega : 0.0);
      f.write_attribute("scene", scene_text);
      f.write_attribute("code", code_identity());
      f.write("/particles/id", fr.id);
      f.write("/particles/motion", fr.motion);
      f.write("/particles/radius", fr.radius);
      f.write("/particles/position", fr.position, {n, 3});
      f.write("/particles/velocity", fr.velocity, {n, 3});
      if (p.rotations)
        {
          std::vector<double> w(3 * n);
          for (std::size_t i = 0; i < n; ++i)
            {
              w[3 * i]     = p.wx[i];
              w[3 * i + 1] = p.wy[i];
              w[3 * i + 2] = p.wz[i];
            }
          f.write("/particles/angular_velocity", w, {n, 3});
        }
      f.write("/contacts/pair", fr.pair, {m, 2});
      f.write("/contacts/force", fr.force, {m, 3});
      f.write("/contacts/branch", fr.branch, {m, 3});
    }
    commit_temporary(path);
  }

} // namespace shearband::dem
