// Frames into the averager: a frame's particles and contacts as its samples
// (add_frame), and the snapshots of a DEM run directory averaged offline
// (average_snapshots), with the scene they were written with.
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <string>
#include <unordered_map>
#include <vector>

#include "averaging/averaging.h"
#include "common/contact_law.h"
#include "common/errors.h"
#include "common/hdf5_file.h"

namespace shearband::averaging
{

  void
  add_frame(Averager &avg, const Frame &fr, const std::string &where)
  {
    add_frame(std::vector<Averager *>{&avg}, fr, where);
  }

  void
  add_frame(const std::vector<Averager *> &averagers,
            const Frame                   &fr,
            const std::string             &where)
  {
    const std::size_t n = fr.motion.size(), m = fr.pair.size() / 2;
    if (fr.id.size() != n || fr.radius.size() != n ||
        fr.position.size() != 3 * n || fr.velocity.size() != 3 * n)
      throw InputError(where, "", "particle datasets of different lengths");
    if (fr.pair.size() != 2 * m || fr.force.size() != 3 * m ||
        fr.branch.size() != 3 * m)
      throw InputError(where, "", "contact datasets of different lengths");
    // Particle ids to indices: a table when the ids are dense (the engine's
    // are 0 .. n - 1), else a hash map (files from other tools).
    constexpr std::size_t none   = std::size_t(-1);
    std::int64_t          id_min = 0, id_max = -1;
    if (n > 0)
      {
        const auto [lo, hi] = std::minmax_element(fr.id.begin(), fr.id.end());
        id_min              = *lo;
        id_max              = *hi;
      }
    const bool dense = id_min >= 0 && id_max < std::int64_t(4 * n + 1024);
    std::vector<std::size_t>                      table;
    std::unordered_map<std::int64_t, std::size_t> map;
    if (dense)
      table.assign(std::size_t(id_max + 1), none);
    else
      map.reserve(2 * n);
    for (std::size_t i = 0; i < n; ++i)
      (dense ? table[std::size_t(fr.id[i])] : map[fr.id[i]]) = i;
    auto lookup = [&](std::int64_t id) {
      std::size_t i = none;
      if (dense)
        {
          if (id >= 0 && id <= id_max)
            i = table[std::size_t(id)];
        }
      else if (const auto it = map.find(id); it != map.end())
        i = it->second;
      if (i == none)
        throw InputError(where,
                         "",
                         "a contact names particle " + std::to_string(id) +
                           ", which is not in the snapshot");
      return i;
    };
    // Per particle: contact count and sum of n (x) n over its contacts (walls
    // included).
    std::vector<double>         per_particle(n, 0.0), fabric(6 * n, 0.0);
    std::vector<ContactSegment> contacts;
    contacts.reserve(m);
    for (std::size_t c = 0; c < m; ++c)
      {
        const std::size_t i           = lookup(fr.pair[2 * c]);
        const bool        mobile_pair = fr.pair[2 * c + 1] >= 0;
        const std::size_t j = mobile_pair ? lookup(fr.pair[2 * c + 1]) : n;
        // The share of the branch inside the flow (see ContactSegment).
        const double   share = mobile_pair && fr.motion[j] != 0 ?
                                 fr.radius[i] / (fr.radius[i] + fr.radius[j]) :
                                 1.0;
        ContactSegment seg{};
        for (int q = 0; q < 3; ++q)
          {
            seg.start[q]  = fr.position[3 * i + q];
            seg.branch[q] = share * fr.branch[3 * c + q];
            seg.force[q]  = fr.force[3 * c + q];
          }
        contacts.push_back(seg);
        const double *l   = &fr.branch[3 * c];
        const double  len = std::sqrt(l[0] * l[0] + l[1] * l[1] + l[2] * l[2]);
        if (!(len > 0))
          continue;
        const double u[3]  = {l[0] / len, l[1] / len, l[2] / len};
        const double nn[6] = {u[0] * u[0],
                              u[0] * u[1],
                              u[0] * u[2],
                              u[1] * u[1],
                              u[1] * u[2],
                              u[2] * u[2]};
        for (std::size_t k : {i, j})
          {
            if (k == n)
              continue;
            per_particle[k] += 1;
            for (int q = 0; q < 6; ++q)
              fabric[6 * k + q] += nn[q];
          }
      }
    std::vector<double> x, y, z, vx, vy, vz, a, bonds, fab;
    for (std::size_t i = 0; i < n; ++i)
      {
        if (fr.motion[i] != 0)
          continue; // glued wall particles are not part of the flow
        x.push_back(fr.position[3 * i]);
        y.push_back(fr.position[3 * i + 1]);
        z.push_back(fr.position[3 * i + 2]);
        vx.push_back(fr.velocity[3 * i]);
        vy.push_back(fr.velocity[3 * i + 1]);
        vz.push_back(fr.velocity[3 * i + 2]);
        a.push_back(fr.radius[i]);
        bonds.push_back(per_particle[i]);
        fab.insert(fab.end(),
                   fabric.begin() + 6 * i,
                   fabric.begin() + 6 * i + 6);
      }
    ParticleSample sample{x.data(),
                          y.data(),
                          z.data(),
                          vx.data(),
                          vy.data(),
                          vz.data(),
                          a.data(),
                          x.size()};
    sample.contacts = bonds.data();
    sample.fabric   = fab.data();
    std::vector<std::pair<const Averager *, GridSample>> grids;
    for (Averager *avg : averagers)
      {
        auto same = std::find_if(grids.begin(), grids.end(), [&](auto &g) {
          return g.first->same_grid(*avg);
        });
        if (same == grids.end())
          same =
            grids.insert(grids.end(), {avg, avg->on_grid(sample, contacts)});
        avg->add(same->second, fr.time);
      }
  }

  namespace
  {
    std::vector<std::string>
    snapshot_files(const std::string &dir)
    {
      namespace fs = std::filesystem;
      std::vector<std::string> files;
      const fs::path           snaps = fs::path(dir) / "snapshots";
      std::error_code          ec;
      if (fs::is_directory(snaps, ec))
        for (const auto &e : fs::directory_iterator(snaps))
          if (e.path().extension() == ".h5" &&
              e.path().filename().string().rfind("snapshot_", 0) == 0)
            files.push_back(e.path().string());
      std::sort(files.begin(), files.end());
      if (files.empty())
        throw InputError(
          dir,
          "",
          "no snapshots (snapshots/snapshot_*.h5) in this run directory");
      return files;
    }
  } // namespace

  std::string
  snapshot_scene_text(const std::string &dir)
  {
    return Hdf5File(snapshot_files(dir).front(), Hdf5File::Mode::read)
      .read_attribute_string("scene");
  }

  FieldsData
  average_snapshots(const Scene &scene, const std::string &dir)
  {
    Averager avg(scene);
    for (const auto &file : snapshot_files(dir))
      {
        Hdf5File f(file, Hdf5File::Mode::read);
        Frame    fr;
        fr.time = f.read_attribute_double("time");
        if (fr.time < scene.averaging.start_time - 1e-12)
          continue;
        fr.id       = f.read_int64("/particles/id");
        fr.motion   = f.read_uint8("/particles/motion");
        fr.radius   = f.read_double("/particles/radius");
        fr.position = f.read_double("/particles/position");
        fr.velocity = f.read_double("/particles/velocity");
        fr.pair     = f.read_int64("/contacts/pair");
        fr.force    = f.read_double("/contacts/force");
        fr.branch   = f.read_double("/contacts/branch");
        add_frame(avg, fr, file);
      }
    if (avg.samples() == 0)
      throw InputError(dir,
                       "averaging/start time",
                       "no snapshot at or after " +
                         std::to_string(scene.averaging.start_time) + " s");
    return avg.finish();
  }

} // namespace shearband::averaging
