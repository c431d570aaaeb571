#include "calibration/fluidity.h"

#include <cmath>

namespace shearband::calibration
{

  FluidityStencil
  fluidity_stencil(const FieldsData &f, const Selection &sel, double rest)
  {
    const std::size_t   nr = f.n_r(), nz = f.n_z();
    std::vector<double> g(nr * nz, NAN), mu(nr * nz, NAN), p(nr * nz, NAN);
    FluidityStencil     out;
    for (const Bin &b : sel.bins)
      if (b.gamma_dot > rest && b.mu > 0)
        {
          const std::size_t k = b.iz * nr + b.ir;
          g[k] = b.gamma_dot / b.mu, mu[k] = b.mu, p[k] = b.p;
          ++out.candidates;
        }
    const bool rz  = f.coordinates == "rz";
    out.data.d     = f.d_mean;
    out.data.rho_p = f.rho_p;
    for (std::size_t iz = 1; iz + 1 < nz; ++iz)
      for (std::size_t ir = 1; ir + 1 < nr; ++ir)
        {
          const std::size_t c = iz * nr + ir, w = c - 1, e = c + 1, s = c - nr,
                            n = c + nr;
          if (!(std::isfinite(g[c]) && std::isfinite(g[w]) &&
                std::isfinite(g[e]) && std::isfinite(g[s]) &&
                std::isfinite(g[n])))
            continue;
          const double r = f.r[ir], h_w = r - f.r[ir - 1],
                       h_e = f.r[ir + 1] - r;
          const double r_w = rz ? r - 0.5 * h_w : 1.0,
                       r_e = rz ? r + 0.5 * h_e : 1.0, r_c = rz ? r : 1.0;
          const double radial =
            (r_e * (g[e] - g[c]) / h_e - r_w * (g[c] - g[w]) / h_w) /
            (r_c * 0.5 * (h_w + h_e));
          const double h_s = f.z[iz] - f.z[iz - 1], h_n = f.z[iz + 1] - f.z[iz];
          const double vertical =
            ((g[n] - g[c]) / h_n - (g[c] - g[s]) / h_s) / (0.5 * (h_s + h_n));
          out.data.mu.push_back(mu[c]);
          out.data.g.push_back(g[c]);
          out.data.p.push_back(p[c]);
          out.data.laplacian.push_back(radial + vertical);
          out.iz.push_back(iz);
          out.ir.push_back(ir);
        }
    return out;
  }

} // namespace shearband::calibration
