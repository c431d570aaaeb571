// Small hand-built DEM systems for the engine's tests.
#pragma once

#include <cmath>
#include <filesystem>
#include <string>

#include "common/contact_law.h"
#include "common/scene.h"
#include "dem/system.h"

namespace shearband::test
{

  // A scene without glued particles or gravity, far from every wall.
  inline Scene
  free_space_scene()
  {
    Scene s;
    s.name            = "test";
    s.geometry.type   = GeometryType::box;
    s.geometry.box_lx = s.geometry.box_ly = 1.0;
    s.dem.gravity                         = 0;
    s.particles.radius_min = s.particles.radius_max = s.particles.mean_radius =
      1e-3;
    return s;
  }

  // Appends a mobile particle (call finish() after the last one).
  inline void
  add_mobile(dem::System &sys,
             double       x,
             double       y,
             double       z,
             double       a,
             double       density,
             double       vx = 0,
             double       vy = 0,
             double       vz = 0)
  {
    auto             &p = sys.particles;
    const std::size_t i = p.n_mobile;
    p.n_mobile = p.n_real = i + 1;
    p.resize_total(i + 1);
    p.x[i]           = x;
    p.y[i]           = y;
    p.z[i]           = z;
    p.radius[i]      = a;
    p.vx[i]          = vx;
    p.vy[i]          = vy;
    p.vz[i]          = vz;
    const double m   = sphere_mass(a, density);
    p.inv_mass[i]    = 1 / m;
    p.inv_inertia[i] = 1 / (0.4 * m * a * a);
    p.id[i]          = std::int64_t(i);
  }

  // Runs `seconds` of simulated time; a fault fails the test, with its message.
  // (Catch2's macros: include catch.hpp before this header.)
  inline void
  run_for(dem::System &sys, double seconds)
  {
    const auto fault = sys.advance((long long)(seconds / sys.dt));
    INFO(fault.message);
    REQUIRE_FALSE(fault);
  }

  inline void
  finish(dem::System &sys)
  {
    sys.particles.allocate_springs();
    sys.initialise();
  }

  // Scratch directories live in the build tree (SHEARBAND_TEST_TMP), not in
  // /tmp: two build trees (git worktrees, CI next to a developer) running the
  // suite at once would otherwise share and clobber the same directories.
  inline std::filesystem::path
  scratch_root()
  {
#ifdef SHEARBAND_TEST_TMP
    const std::filesystem::path root = SHEARBAND_TEST_TMP;
    std::filesystem::create_directories(root);
    return root;
#else
    return std::filesystem::temp_directory_path();
#endif
  }

  inline std::string
  temp_dir(const std::string &name)
  {
    const auto d = scratch_root() / ("shearband_test_" + name);
    std::filesystem::remove_all(d);
    std::filesystem::create_directories(d);
    return d.string();
  }

} // namespace shearband::test
