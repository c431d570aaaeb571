#include "averaging/averaging.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>

#include "common/contact_law.h"
#include "common/errors.h"
#include "common/hdf5_file.h"

namespace shearband::averaging
{

  namespace
  {
    // Accumulated per grid point, each already multiplied by the kernel weight
    // (so a sum over particles is a density): mass, particle volume, momentum
    // (r, phi, z), m omega, particle count (weight x cell volume), kinetic m u
    // u (6), contact -f (x) l (6), contacts (weight x cell volume), fabric V_p
    // n (x) n (6).
    enum Q
    {
      mass = 0,
      volume,
      mom_r,
      mom_phi,
      mom_z,
      mom_omega,
      count,
      kin        = 7,
      con        = 13,
      bonds      = 19,
      fab        = 20,
      quantities = 26
    };
    // Tensor components in this order: rr, rphi, rz, phiphi, phiz, zz.
    constexpr int tensor_a[6] = {0, 0, 0, 1, 1, 2},
                  tensor_b[6] = {0, 1, 2, 1, 2, 2};
    constexpr int segment_points =
      16; // sub-points of the line integral along a branch
    constexpr double kernel_cutoff =
      3; // the Gaussian window is +-3 w in each direction

    // Integral of the unit 1-d Gaussian of width w centred at c over [a, b].
    double
    gauss_integral(double c, double w, double a, double b)
    {
      if (b <= a)
        return 0;
      return 0.5 * (std::erf((b - c) / (std::sqrt(2.0) * w)) -
                    std::erf((a - c) / (std::sqrt(2.0) * w)));
    }
  } // namespace

  Averager::Averager(const Scene &scene)
    : scene_(scene)
  {
    const auto &g = scene.geometry;
    box_          = g.type == GeometryType::box;
    gaussian_     = scene.averaging.kernel == AveragingKernel::gaussian;
    // First coordinate: r in [R_i, R_o] for the ring cells, x in [0, L_x) for
    // the box.
    averaging_grid(scene, r_, z_);
    c0_     = box_ ? 0.0 : g.inner_radius;
    dc_     = (box_ ? g.box_lx : g.outer_radius - g.inner_radius) / r_.size();
    dz_     = scene.averaging.dz;
    sector_ = g.sector_angle >= 360 ? 2 * pi : g.sector_angle * pi / 180;
    extent_ = box_ ?
                g.box_ly :
                sector_; // the averaged-over direction: length (box) or angle
    omega_drive_ = box_ ? 0.0 : 2 * pi * scene.drive.rotation_rate;
    width_       = scene.averaging.width;
    wall_lo_     = box_ ? -INFINITY : g.inner_radius;
    wall_hi_     = box_ ? INFINITY : g.outer_radius;
    period_      = box_ ? g.box_lx : 0;
    inv_cell_volume_.resize(r_.size());
    for (std::size_t ir = 0; ir < r_.size(); ++ir)
      inv_cell_volume_[ir] = 1.0 / cell_volume(ir);
  }

  double
  Averager::cell_volume(std::size_t ir) const
  {
    if (box_)
      return dc_ * dz_ * extent_;
    const double a = c0_ + ir * dc_, b = a + dc_;
    return 0.5 * sector_ * (b * b - a * a) * dz_;
  }

  std::size_t
  Averager::samples() const
  {
    return samples(0, blocks_.size());
  }

  std::size_t
  Averager::samples(std::size_t first, std::size_t last) const
  {
    std::size_t n = 0;
    for (std::size_t k = first; k < last; ++k)
      n += blocks_[k].samples;
    return n;
  }

  long
  Averager::bin_of(double c1, double c2) const
  {
    const long nc = long(r_.size()), nz = long(z_.size());
    const long ic = long(std::floor((c1 - c0_) / dc_)),
               iz = long(std::floor(c2 / dz_));
    if (ic < 0 || ic >= nc || iz < 0 || iz >= nz)
      return -1;
    return iz * nc + ic;
  }

  // Calls visit(grid index, kernel weight [1/m^3]) for every grid point the
  // point (c1, z) contributes to.
  template <class Visit>
  void
  Averager::deposit(double c1, double c2, Visit &&visit) const
  {
    const long nc = long(r_.size()), nz = long(z_.size());
    if (!gaussian_)
      {
        const long b = bin_of(c1, c2);
        if (b >= 0)
          visit(std::size_t(b), inv_cell_volume_[std::size_t(b % nc)]);
        return;
      }
    const double w = width_, reach = kernel_cutoff * w;
    // Normalisation: the part of the window inside the walls (x is periodic:
    // all of it).
    const double norm_c = period_ > 0 ?
                            gauss_integral(0, w, -reach, reach) :
                            gauss_integral(c1,
                                           w,
                                           std::max(wall_lo_, c1 - reach),
                                           std::min(wall_hi_, c1 + reach));
    const double norm_z =
      gauss_integral(c2, w, std::max(0.0, c2 - reach), c2 + reach);
    if (!(norm_c > 0 && norm_z > 0))
      return;
    const double inv_two_w2 = 1 / (2 * w * w),
                 g0         = 1 / (2 * pi * w * w * norm_c * norm_z);
    const long z_lo = std::max(0L, long(std::ceil((c2 - reach) / dz_ - 0.5)));
    const long z_hi =
      std::min(nz - 1, long(std::floor((c2 + reach) / dz_ - 0.5)));
    long c_lo = long(std::ceil((c1 - reach - c0_) / dc_ - 0.5)),
         c_hi = long(std::floor((c1 + reach - c0_) / dc_ - 0.5));
    if (period_ == 0)
      {
        c_lo = std::max(0L, c_lo);
        c_hi = std::min(nc - 1, c_hi);
      }
    for (long iz = z_lo; iz <= z_hi; ++iz)
      {
        const double dz = z_[iz] - c2, gz = std::exp(-dz * dz * inv_two_w2);
        for (long k = c_lo; k <= c_hi; ++k)
          {
            const long   ic = period_ > 0 ? ((k % nc) + nc) % nc : k;
            const double dc = c0_ + (k + 0.5) * dc_ -
                              c1; // unwrapped: the periodic image's distance
            const double jacobian =
              box_ ? extent_ : extent_ * r_[ic]; // Phi r (ring) or L_y (box)
            visit(std::size_t(iz * nc + ic),
                  g0 * gz * std::exp(-dc * dc * inv_two_w2) / jacobian);
          }
      }
  }

  void
  Averager::add(const ParticleSample              &s,
                const std::vector<ContactSegment> &contacts,
                double                             time)
  {
    add(on_grid(s, contacts), time);
  }

  bool
  Averager::same_grid(const Averager &o) const
  {
    return box_ == o.box_ && gaussian_ == o.gaussian_ && r_ == o.r_ &&
           z_ == o.z_ && c0_ == o.c0_ && dc_ == o.dc_ && dz_ == o.dz_ &&
           extent_ == o.extent_ && sector_ == o.sector_ && width_ == o.width_ &&
           wall_lo_ == o.wall_lo_ && wall_hi_ == o.wall_hi_ &&
           period_ == o.period_ &&
           scene_.particles.density == o.scene_.particles.density;
  }

  GridSample
  Averager::on_grid(const ParticleSample              &s,
                    const std::vector<ContactSegment> &contacts) const
  {
    GridSample out;
    out.stress             = !contacts.empty();
    out.coordination       = s.contacts != nullptr;
    out.fabric             = s.fabric != nullptr;
    const std::size_t   nc = r_.size(), nz = z_.size();
    std::vector<double> acc(quantities * nc * nz, 0.0);
    const double        rho = scene_.particles.density;
    for (std::size_t i = 0; i < s.count; ++i)
      {
        // Local frame: (e_r, e_phi, e_z) for the ring cells, (e_x, e_y, e_z)
        // for the box.
        const double r = box_ ? 0.0 : std::hypot(s.x[i], s.y[i]);
        if (!box_ && r == 0)
          continue;
        const double ex = box_ ? 1.0 : s.x[i] / r, ey = box_ ? 0.0 : s.y[i] / r;
        double       c1 = box_ ? s.x[i] : r;
        if (box_)
          c1 -= period_ * std::floor(c1 / period_);
        const double vol =
                       4.0 / 3.0 * pi * s.radius[i] * s.radius[i] * s.radius[i],
                     m               = rho * vol;
        const double u[3]            = {s.vx[i] * ex + s.vy[i] * ey,
                                        s.vy[i] * ex - s.vx[i] * ey,
                                        s.vz[i]};
        double       fabric_local[6] = {};
        if (s.fabric)
          {
            const double *F        = s.fabric + 6 * i; // xx xy xz yy yz zz
            const double  Fm[3][3] = {{F[0], F[1], F[2]},
                                      {F[1], F[3], F[4]},
                                      {F[2], F[4], F[5]}};
            const double  e[3][3]  = {{ex, ey, 0}, {-ey, ex, 0}, {0, 0, 1}};
            for (int c = 0; c < 6; ++c)
              {
                double v = 0;
                for (int a = 0; a < 3; ++a)
                  for (int b = 0; b < 3; ++b)
                    v += e[tensor_a[c]][a] * Fm[a][b] * e[tensor_b[c]][b];
                fabric_local[c] = v;
              }
          }
        deposit(c1, s.z[i], [&](std::size_t b, double w) {
          double      *a     = &acc[quantities * b];
          const double cells = w * cell_volume(b % nc);
          a[mass] += w * m;
          a[volume] += w * vol;
          a[mom_r] += w * m * u[0];
          a[mom_phi] += w * m * u[1];
          a[mom_z] += w * m * u[2];
          if (!box_)
            a[mom_omega] += w * m * u[1] / r;
          a[count] += cells;
          if (s.contacts)
            a[bonds] += cells * s.contacts[i];
          for (int c = 0; c < 6; ++c)
            a[kin + c] += w * m * u[tensor_a[c]] * u[tensor_b[c]];
          if (s.fabric)
            for (int c = 0; c < 6; ++c)
              a[fab + c] += w * vol * fabric_local[c];
        });
      }
    // Kinetic stress of this sample: sum m u u W - rho U U, the fluctuation
    // about the local mean velocity at the grid point.
    for (std::size_t b = 0; b < nc * nz; ++b)
      {
        double *a = &acc[quantities * b];
        if (!(a[mass] > 0))
          continue;
        const double U[3] = {a[mom_r] / a[mass],
                             a[mom_phi] / a[mass],
                             a[mom_z] / a[mass]};
        for (int c = 0; c < 6; ++c)
          a[kin + c] -= a[mass] * U[tensor_a[c]] * U[tensor_b[c]];
      }
    add_contact_stress(contacts, acc);
    out.sums = std::move(acc);
    return out;
  }

  void
  Averager::add(const GridSample &sample, double time)
  {
    stress_         = stress_ || sample.stress;
    coordination_   = coordination_ || sample.coordination;
    fabric_         = fabric_ || sample.fabric;
    const auto &acc = sample.sums;
    // Blocks are fixed intervals of averaging/block interval from
    // averaging/start time; a sample within 1 % of an interval's end belongs to
    // the next one (sample times fall on whole time steps, not exactly on
    // multiples of the interval).
    const double block = scene_.averaging.block_interval;
    const long   index =
      block > 0 ?
          long(std::floor((time - scene_.averaging.start_time) / block + 0.01)) :
          (blocks_.empty() ? 0 : blocks_.back().index + 1);
    if (blocks_.empty() || index > blocks_.back().index)
      blocks_.push_back(
        {index, 0.0, time, 0, std::vector<double>(acc.size(), 0.0)});
    auto &current = blocks_.back();
    for (std::size_t k = 0; k < acc.size(); ++k)
      current.sums[k] += acc[k];
    current.time_sum += time;
    current.last_time =
      current.samples == 0 ? time : std::max(current.last_time, time);
    ++current.samples;
  }

  // Contact stress: -f (x) l spread along the branch by a midpoint rule, each
  // piece in the local frame at its own position (for bins the integral over
  // the bins is exact). The pieces are E T E^T of one Cartesian tensor T, E the
  // local frame's rotation about z (rows e_r = (ex, ey, 0), e_phi = (-ey, ex,
  // 0), e_z). With bins, the sub-points' frames and bins are computed first
  // (a loop the compiler vectorises), and a run of consecutive sub-points in
  // one bin adds sum E T E^T, which needs only the sums of ex^2, ex ey, ey^2,
  // ex and ey over the run (most branches lie in one bin).
  void
  Averager::add_contact_stress(const std::vector<ContactSegment> &contacts,
                               std::vector<double>               &acc) const
  {
    constexpr int     S   = segment_points;
    const std::size_t nc  = r_.size();
    const long        n_c = long(nc), n_z = long(z_.size());
    for (const auto &c : contacts)
      {
        // Symmetrised: f (x) l is symmetric only on average (torques
        // balance). Components xx xy xz yy yz zz.
        const double *f = c.force, *l = c.branch;
        double        T[6];
        for (int q = 0; q < 6; ++q)
          T[q] = -0.5 *
                 (f[tensor_a[q]] * l[tensor_b[q]] +
                  f[tensor_b[q]] * l[tensor_a[q]]) /
                 S;
        double       ex[S], ey[S], c1[S], pz[S];
        const double x0 = c.start[0], y0 = c.start[1], z0 = c.start[2];
        for (int k = 0; k < S; ++k)
          pz[k] = z0 + (k + 0.5) / S * l[2];
        if (box_)
          for (int k = 0; k < S; ++k)
            {
              const double px = x0 + (k + 0.5) / S * l[0];
              ex[k]           = 1;
              ey[k]           = 0;
              c1[k]           = px - period_ * std::floor(px / period_);
            }
        else
          for (int k = 0; k < S; ++k)
            {
              const double t  = (k + 0.5) / S;
              const double px = x0 + t * l[0], py = y0 + t * l[1];
              const double r = std::sqrt(px * px + py * py);
              ex[k]          = px / r; // r = 0: NaN, and no bin (below)
              ey[k]          = py / r;
              c1[k]          = r;
            }
        if (gaussian_)
          {
            for (int k = 0; k < S; ++k)
              {
                if (!box_ && c1[k] == 0)
                  continue;
                const double piece[6] = {
                  ex[k] * (ex[k] * T[0] + ey[k] * T[1]) +
                    ey[k] * (ex[k] * T[1] + ey[k] * T[3]),
                  -ey[k] * (ex[k] * T[0] + ey[k] * T[1]) +
                    ex[k] * (ex[k] * T[1] + ey[k] * T[3]),
                  ex[k] * T[2] + ey[k] * T[4],
                  -ey[k] * (-ey[k] * T[0] + ex[k] * T[1]) +
                    ex[k] * (-ey[k] * T[1] + ex[k] * T[3]),
                  -ey[k] * T[2] + ex[k] * T[4],
                  T[5]};
                deposit(c1[k], pz[k], [&](std::size_t b, double w) {
                  double *a = &acc[quantities * b];
                  for (int q = 0; q < 6; ++q)
                    a[con + q] += w * piece[q];
                });
              }
            continue;
          }
        long bin[S];
        for (int k = 0; k < S; ++k)
          {
            const long ic = long(std::floor((c1[k] - c0_) / dc_)),
                       iz = long(std::floor(pz[k] / dz_));
            const bool inside =
              ic >= 0 && ic < n_c && iz >= 0 && iz < n_z && (box_ || c1[k] > 0);
            bin[k] = inside ? iz * n_c + ic : -1;
          }
        for (int k = 0; k < S;)
          {
            const long b   = bin[k];
            double     sxx = 0, sxy = 0, syy = 0, sx = 0, sy = 0;
            int        m = 0;
            for (; k < S && bin[k] == b; ++k, ++m)
              {
                sxx += ex[k] * ex[k];
                sxy += ex[k] * ey[k];
                syy += ey[k] * ey[k];
                sx += ex[k];
                sy += ey[k];
              }
            if (b < 0)
              continue;
            const double xx = T[0], xy = T[1], xz = T[2], yy = T[3], yz = T[4];
            double      *a = &acc[quantities * std::size_t(b)];
            const double w = inv_cell_volume_[std::size_t(b) % nc];
            a[con + 0] += w * (xx * sxx + 2 * xy * sxy + yy * syy);
            a[con + 1] += w * ((yy - xx) * sxy + xy * (sxx - syy));
            a[con + 2] += w * (xz * sx + yz * sy);
            a[con + 3] += w * (xx * syy - 2 * xy * sxy + yy * sxx);
            a[con + 4] += w * (yz * sx - xz * sy);
            a[con + 5] += w * (T[5] * m);
          }
      }
  }

  namespace
  {
    // Standard error of the mean of block values (NaN with fewer than two
    // blocks).
    double
    standard_error(const std::vector<double> &values)
    {
      const std::size_t k = values.size();
      if (k < 2)
        return NAN;
      double s = 0, s2 = 0;
      for (double v : values)
        {
          s += v;
          s2 += v * v;
        }
      const double mean = s / k,
                   var  = std::max(0.0, (s2 - k * mean * mean) / (k - 1));
      return std::sqrt(var / k);
    }
  } // namespace

  FieldsData
  Averager::finish() const
  {
    return finish_blocks(0, blocks_.size(), true);
  }

  void
  Averager::add_windows(FieldsData &d) const
  {
    static const char *names[] = {"density",
                                  "omega_over_Omega",
                                  "strain_rate",
                                  "pressure",
                                  "shear_stress",
                                  "deviator",
                                  "anisotropy",
                                  "mu",
                                  "samples"};
    d.window_time.clear();
    d.windows.clear();
    for (std::size_t k = 0; k < blocks_.size(); ++k)
      {
        const FieldsData w = finish_blocks(k, k + 1, false);
        d.window_time.push_back(
          blocks_[k].time_sum /
          blocks_[k].samples); // the mean time of its samples
        for (const char *name : names)
          {
            const auto it = w.fields.find(name);
            if (it == w.fields.end())
              continue;
            auto &v = d.windows[name];
            v.insert(v.end(), it->second.begin(), it->second.end());
          }
      }
    d.numbers["window_interval"] = scene_.averaging.block_interval;
  }

  FieldsData
  Averager::finish_blocks(std::size_t first, std::size_t last, bool fit) const
  {
    const std::size_t        n = samples(first, last);
    const std::vector<Block> used(blocks_.begin() + first,
                                  blocks_.begin() +
                                    last); // copies: fine for the sizes here
    if (n == 0)
      throw InputError("",
                       "averaging/start time",
                       "no sample at or after the start time");
    const std::size_t nr = r_.size(), nz = z_.size();
    FieldsData        d;
    d.r           = r_;
    d.z           = z_;
    const auto &g = scene_.geometry;
    d.R_i         = box_ ? 0.0 : g.inner_radius;
    d.R_s         = box_ ? 0.0 : g.split_radius;
    d.R_o         = box_ ? g.box_lx : g.outer_radius;
    d.H           = g.fill_height;
    d.Omega       = omega_drive_;
    d.d_mean      = 2 * scene_.particles.mean_radius;
    d.rho_p       = scene_.particles.density;
    d.geometry    = box_                            ? "box" :
                    g.type == GeometryType::couette ? "couette" :
                                                      "split_bottom";
    d.coordinates = box_ ? "xz" : "rz";
    d.source      = std::string("shearband dem averaging (") +
               (gaussian_ ? "gaussian" : "bins") + ")";
    d.scene                           = scene_.text;
    d.numbers["samples"]              = double(n);
    d.numbers["blocks"]               = double(used.size());
    d.numbers["averaging_start_time"] = scene_.averaging.start_time;
    if (!used.empty())
      d.numbers["averaging_end_time"] =
        used.back().last_time; // the last sample's time
    if (gaussian_)
      d.numbers["kernel_width"] = width_;

    // The velocity names follow the coordinates: (v_r, v_phi, v_z) or (v_x,
    // v_y, v_z).
    const std::string v1 = box_ ? "v_x" : "v_r", v2 = box_ ? "v_y" : "v_phi";
    for (const std::string &name : {std::string("volume_fraction"),
                                    std::string("density"),
                                    v1,
                                    v2,
                                    std::string("v_z"),
                                    std::string("samples"),
                                    std::string("density_stderr"),
                                    v2 + "_stderr",
                                    std::string("strain_rate"),
                                    std::string("d1"),
                                    std::string("d2"),
                                    std::string("theta")})
      d.add(name);
    if (!box_)
      for (const char *name : {"omega",
                               "omega_over_Omega",
                               "omega_stderr",
                               "omega_over_Omega_stderr"})
        d.add(name);
    std::vector<double> block_rho, block_v, block_w;
    for (std::size_t iz = 0; iz < nz; ++iz)
      for (std::size_t ir = 0; ir < nr; ++ir)
        {
          const std::size_t b               = iz * nr + ir;
          double            tot[quantities] = {};
          for (const auto &blk : used)
            for (int q = 0; q < quantities; ++q)
              tot[q] += blk.sums[quantities * b + q];
          d.fields["samples"][b]         = tot[count];
          d.fields["volume_fraction"][b] = tot[volume] / n;
          d.fields["density"][b]         = tot[mass] / n;
          if (!(tot[mass] > 0))
            continue; // no particle ever: velocities stay NaN
          d.fields[v1][b]    = tot[mom_r] / tot[mass];
          d.fields[v2][b]    = tot[mom_phi] / tot[mass];
          d.fields["v_z"][b] = tot[mom_z] / tot[mass];
          if (!box_)
            {
              const double omega   = tot[mom_omega] / tot[mass];
              d.fields["omega"][b] = omega;
              d.fields["omega_over_Omega"][b] =
                omega_drive_ != 0 ? omega / omega_drive_ : NAN;
            }
          // Standard errors from the block means.
          block_rho.clear();
          block_v.clear();
          block_w.clear();
          for (const auto &blk : used)
            {
              const double *a = &blk.sums[quantities * b];
              block_rho.push_back(a[mass] / blk.samples);
              if (!(a[mass] > 0))
                continue;
              block_v.push_back(a[mom_phi] / a[mass]);
              block_w.push_back(a[mom_omega] / a[mass]);
            }
          d.fields["density_stderr"][b] = standard_error(block_rho);
          d.fields[v2 + "_stderr"][b]   = standard_error(block_v);
          if (!box_)
            {
              d.fields["omega_stderr"][b] = standard_error(block_w);
              d.fields["omega_over_Omega_stderr"][b] =
                omega_drive_ != 0 ?
                  d.fields["omega_stderr"][b] / std::abs(omega_drive_) :
                  NAN;
            }
        }
    // Eq. (1) with omega = v_phi / r: d1 = r/2 d(omega)/dr, d2 = r/2
    // d(omega)/dz (the same as 1/2 (d v_phi/dr - v_phi/r) and 1/2 d v_phi/dz).
    // For the box the flow v_y(x, z): d1 = 1/2 dv_y/dx, d2 = 1/2 dv_y/dz.
    // Centred differences (one-sided at the edges, periodic in x for the box,
    // NaN next to a point without data).
    const auto &w          = box_ ? d.fields[v2] : d.fields["omega"];
    auto        derivative = [&](std::size_t iz, std::size_t ir, bool along_r) {
      const std::size_t n_along = along_r ? nr : nz, k = along_r ? ir : iz;
      auto              value = [&](std::size_t j) {
        return along_r ? w[iz * nr + j] : w[j * nr + ir];
      };
      const double h = along_r ? dc_ : dz_;
      if (n_along < 2)
        return double(NAN);
      if (along_r && period_ > 0)
        return (value((k + 1) % n_along) - value((k + n_along - 1) % n_along)) /
               (2 * h);
      const std::size_t lo = k == 0 ? 0 : k - 1,
                        hi = k + 1 == n_along ? k : k + 1;
      return (value(hi) - value(lo)) / ((hi - lo) * h); // NaN propagates
    };
    for (std::size_t iz = 0; iz < nz; ++iz)
      for (std::size_t ir = 0; ir < nr; ++ir)
        {
          const std::size_t b        = iz * nr + ir;
          const double      scale    = box_ ? 0.5 : 0.5 * r_[ir];
          const double      d1       = scale * derivative(iz, ir, true),
                       d2            = scale * derivative(iz, ir, false);
          const double rate          = std::sqrt(d1 * d1 + d2 * d2);
          d.fields["d1"][b]          = d1;
          d.fields["d2"][b]          = d2;
          d.fields["strain_rate"][b] = rate;
          d.fields["theta"][b] =
            rate > 0 ? std::acos(std::clamp(d1 / rate, -1.0, 1.0)) : NAN;
        }
    if (stress_)
      add_stress_fields(d, used);
    if (coordination_)
      {
        auto &z_field = d.add("coordination");
        for (std::size_t b = 0; b < nr * nz; ++b)
          {
            double contacts_sum = 0, particles = 0;
            for (const auto &blk : used)
              {
                contacts_sum += blk.sums[quantities * b + bonds];
                particles += blk.sums[quantities * b + count];
              }
            if (particles > 0)
              z_field[b] = contacts_sum / particles;
          }
      }
    if (fabric_)
      add_fabric_fields(d, used);
    if (!box_ && fit)
      d.fit_bands();
    return d;
  }

  void
  Averager::add_fabric_fields(FieldsData               &d,
                              const std::vector<Block> &used) const
  {
    const std::size_t nb = r_.size() * z_.size();
    std::size_t       n  = 0;
    for (const auto &blk : used)
      n += blk.samples;
    const std::string names[6] = {box_ ? "fabric_xx" : "fabric_rr",
                                  box_ ? "fabric_xy" : "fabric_rphi",
                                  box_ ? "fabric_xz" : "fabric_rz",
                                  box_ ? "fabric_yy" : "fabric_phiphi",
                                  box_ ? "fabric_yz" : "fabric_phiz",
                                  "fabric_zz"};
    for (const auto &name : names)
      d.add(name);
    auto &anisotropy = d.add("fabric_anisotropy");
    for (std::size_t b = 0; b < nb; ++b)
      {
        if (!(d.fields["samples"][b] > 0))
          continue;
        double F[6] = {};
        for (const auto &blk : used)
          for (int c = 0; c < 6; ++c)
            F[c] += blk.sums[quantities * b + fab + c] / n;
        for (int c = 0; c < 6; ++c)
          d.fields[names[c]][b] = F[c];
        // Deviatoric fabric relative to its trace: sqrt(3/2 F':F') / tr F.
        const double tr = F[0] + F[3] + F[5];
        if (tr > 0)
          {
            const double m = tr / 3, f0 = F[0] - m, f3 = F[3] - m,
                         f5 = F[5] - m;
            const double dd = f0 * f0 + f3 * f3 + f5 * f5 +
                              2 * (F[1] * F[1] + F[2] * F[2] + F[4] * F[4]);
            anisotropy[b] = std::sqrt(1.5 * dd) / tr;
          }
      }
  }

  namespace
  {
    struct StressMeasures
    {
      double p, tau, deviator;
    };
    // p, |tau| (Eq. 3: the shear stress on the planes of the flow,
    // sqrt(s_rphi^2 + s_phiz^2)), sigma_D = sqrt(J2), of a tensor in the order
    // rr, rphi, rz, phiphi, phiz, zz.
    StressMeasures
    measures(const double *s)
    {
      const double p = (s[0] + s[3] + s[5]) / 3;
      const double a = s[0] - p, b = s[3] - p, c = s[5] - p;
      const double j2 =
        0.5 * (a * a + b * b + c * c) + s[1] * s[1] + s[2] * s[2] + s[4] * s[4];
      return {p, std::hypot(s[1], s[4]), std::sqrt(j2)};
    }
  } // namespace

  void
  Averager::add_stress_fields(FieldsData               &d,
                              const std::vector<Block> &used) const
  {
    const std::size_t nr = r_.size(), nz = z_.size();
    std::size_t       n = 0;
    for (const auto &blk : used)
      n += blk.samples;
    const std::string axis[3] = {box_ ? "x" : "r", box_ ? "y" : "phi", "z"};
    std::string       names[6];
    for (int c = 0; c < 6; ++c)
      names[c] = "sigma_" + axis[tensor_a[c]] + axis[tensor_b[c]];
    for (const auto &name : names)
      d.add(name);
    // The standard error of sigma_rz (sigma_xz in the box): whether sigma_rz
    // is consistent with zero is one of the seed's claims.
    const std::string rz_stderr = names[2] + "_stderr";
    d.add(rz_stderr);
    for (const char *name : {"pressure",
                             "sigma_max",
                             "sigma_mid",
                             "sigma_min",
                             "shear_stress",
                             "deviator",
                             "anisotropy",
                             "mu",
                             "inertial_number",
                             "pressure_stderr",
                             "anisotropy_stderr",
                             "mu_stderr"})
      d.add(name);
    const char *which[3] = {"max", "mid", "min"};
    for (const char *w : which)
      for (const auto &a : axis)
        d.add(std::string("e_") + w + "_" + a);
    if (!box_)
      for (const char *name :
           {"coaxiality", "principal_misalignment", "neutral_misalignment"})
        d.add(name);
    d.numbers["stress_sign_compression_positive"] = 1;
    std::vector<double> block_p, block_a, block_mu, block_rz;
    for (std::size_t iz = 0; iz < nz; ++iz)
      for (std::size_t ir = 0; ir < nr; ++ir)
        {
          const std::size_t b = iz * nr + ir;
          if (!(d.fields["samples"][b] > 0))
            continue;
          double sigma[6] = {};
          block_p.clear();
          block_a.clear();
          block_mu.clear();
          block_rz.clear();
          for (const auto &blk : used)
            {
              const double *a = &blk.sums[quantities * b];
              double        s_block[6];
              for (int c = 0; c < 6; ++c)
                {
                  s_block[c] = (a[con + c] + a[kin + c]) / blk.samples;
                  sigma[c] += (a[con + c] + a[kin + c]) / n;
                }
              const auto m = measures(s_block);
              block_p.push_back(m.p);
              block_rz.push_back(s_block[2]);
              if (m.p > 0)
                {
                  block_a.push_back(m.deviator / m.p);
                  block_mu.push_back(m.tau / m.p);
                }
            }
          for (int c = 0; c < 6; ++c)
            d.fields[names[c]][b] = sigma[c];
          const auto   m                   = measures(sigma);
          const double p                   = m.p;
          d.fields["pressure"][b]          = p;
          d.fields["pressure_stderr"][b]   = standard_error(block_p);
          d.fields["anisotropy_stderr"][b] = standard_error(block_a);
          d.fields["mu_stderr"][b]         = standard_error(block_mu);
          d.fields[rz_stderr][b]           = standard_error(block_rz);
          Eigen::Matrix3d t;
          t << sigma[0], sigma[1], sigma[2], sigma[1], sigma[3], sigma[4],
            sigma[2], sigma[4], sigma[5];
          const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(t);
          // Eigen sorts ascending: min, mid, max. Sign of each eigenvector: its
          // largest component positive (an eigenvector is a direction, not an
          // orientation).
          Eigen::Vector3d e[3];
          for (int k = 0; k < 3; ++k)
            {
              e[k] = eig.eigenvectors().col(2 - k);
              Eigen::Index big;
              e[k].cwiseAbs().maxCoeff(&big);
              if (e[k][big] < 0)
                e[k] = -e[k];
              for (int q = 0; q < 3; ++q)
                d.fields[std::string("e_") + which[k] + "_" + axis[q]][b] =
                  e[k][q];
            }
          d.fields["sigma_max"][b]    = eig.eigenvalues()[2];
          d.fields["sigma_mid"][b]    = eig.eigenvalues()[1];
          d.fields["sigma_min"][b]    = eig.eigenvalues()[0];
          d.fields["shear_stress"][b] = m.tau;
          d.fields["deviator"][b]     = m.deviator;
          if (p > 0)
            {
              d.fields["anisotropy"][b] = m.deviator / p;
              d.fields["mu"][b]         = m.tau / p;
              const double rate         = d.fields["strain_rate"][b];
              d.fields["inertial_number"][b] =
                rate * d.d_mean / std::sqrt(p / d.rho_p);
            }
          // Co-axiality with the strain rate D = sym grad v of v_phi(r, z):
          // D_rphi = d1, D_phiz = d2, eigenvalues -rate, 0, +rate. Co-axial
          // stress (compression positive) has its major principal direction
          // along D's compressive one, (d1/rate, -1, d2/rate)/sqrt 2, and its
          // middle one along the neutral direction (d2, 0, -d1)/rate.
          const double d1 = d.fields["d1"][b], d2 = d.fields["d2"][b],
                       rate = d.fields["strain_rate"][b];
          if (box_ || !(rate > 0))
            continue;
          Eigen::Matrix3d D;
          D << 0, d1, 0, d1, 0, d2, 0, d2, 0;
          const Eigen::Matrix3d dev = t - p * Eigen::Matrix3d::Identity();
          if (dev.norm() > 0)
            d.fields["coaxiality"][b] =
              -(dev.array() * D.array()).sum() / (dev.norm() * D.norm());
          const Eigen::Vector3d compressive =
            Eigen::Vector3d(d1 / rate, -1, d2 / rate) / std::sqrt(2.0);
          const Eigen::Vector3d neutral(d2 / rate, 0, -d1 / rate);
          auto angle = [](const Eigen::Vector3d &a, const Eigen::Vector3d &c) {
            return std::acos(std::clamp(std::abs(a.dot(c)), 0.0, 1.0)) * 180 /
                   pi;
          };
          d.fields["principal_misalignment"][b] = angle(e[0], compressive);
          d.fields["neutral_misalignment"][b]   = angle(e[1], neutral);
        }
  }

  void
  Averager::save(Hdf5File &f, const std::string &group) const
  {
    std::vector<double> meta = {double(r_.size()),
                                double(z_.size()),
                                double(quantities),
                                double(blocks_.size()),
                                double(coordination_),
                                double(stress_),
                                double(fabric_)};
    std::vector<double> starts, times, lasts, counts, sums;
    for (const auto &b : blocks_)
      {
        starts.push_back(double(b.index));
        times.push_back(b.time_sum);
        lasts.push_back(b.last_time);
        counts.push_back(double(b.samples));
        sums.insert(sums.end(), b.sums.begin(), b.sums.end());
      }
    f.write(group + "/meta", meta);
    f.write(group + "/block_index", starts);
    f.write(group + "/block_time_sum", times);
    f.write(group + "/block_last_time", lasts);
    f.write(group + "/block_samples", counts);
    f.write(group + "/sums", sums);
  }

  void
  Averager::load(const Hdf5File &f, const std::string &group)
  {
    const auto meta = f.read_double(group + "/meta");
    if (meta.size() != 7 || std::size_t(meta[0]) != r_.size() ||
        std::size_t(meta[1]) != z_.size() || int(meta[2]) != quantities)
      throw InputError(f.path(),
                       "averaging",
                       "the stored averaging state was made with another grid; "
                       "start a new run (without --resume)");
    const auto starts      = f.read_double(group + "/block_index"),
               counts      = f.read_double(group + "/block_samples");
    const auto times       = f.read_double(group + "/block_time_sum"),
               lasts       = f.read_double(group + "/block_last_time");
    const auto        sums = f.read_double(group + "/sums");
    const std::size_t per  = quantities * r_.size() * z_.size();
    if (starts.size() != std::size_t(meta[3]) ||
        counts.size() != starts.size() || times.size() != starts.size() ||
        lasts.size() != starts.size() || sums.size() != per * starts.size())
      throw InputError(
        f.path(),
        "averaging",
        "the stored averaging state is inconsistent (truncated file?)");
    blocks_.clear();
    for (std::size_t k = 0; k < starts.size(); ++k)
      blocks_.push_back({long(starts[k]),
                         times[k],
                         lasts[k],
                         std::size_t(counts[k]),
                         std::vector<double>(sums.begin() + k * per,
                                             sums.begin() + (k + 1) * per)});
    coordination_ = meta[4] != 0;
    stress_       = meta[5] != 0;
    fabric_       = meta[6] != 0;
  }

} // namespace shearband::averaging
