#include "common/band_fit.h"

#include <algorithm>
#include <cmath>

namespace shearband
{

  namespace
  {

    struct Point
    {
      double r, y, w;
    }; // w = 1 / sigma^2

    double
    model(double r, double rc, double width)
    {
      return 0.5 + 0.5 * std::erf((r - rc) / width);
    }

    double
    chi2(const std::vector<Point> &pts, double rc, double width)
    {
      double s = 0;
      for (const auto &p : pts)
        {
          const double e = p.y - model(p.r, rc, width);
          s += p.w * e * e;
        }
      return s;
    }

    // First r at which the data cross `level` (linear interpolation); NaN if
    // never.
    double
    crossing(const std::vector<Point> &pts, double level)
    {
      for (std::size_t k = 1; k < pts.size(); ++k)
        {
          const double a = pts[k - 1].y - level, b = pts[k].y - level;
          if (a == 0)
            return pts[k - 1].r;
          if ((a < 0) != (b < 0))
            return pts[k - 1].r + (pts[k].r - pts[k - 1].r) * a / (a - b);
        }
      return NAN;
    }

  } // namespace

  BandFit
  fit_band(const std::vector<double> &r,
           const std::vector<double> &y,
           const std::vector<double> &sigma)
  {
    BandFit            fit;
    std::vector<Point> pts;
    for (std::size_t k = 0; k < r.size() && k < y.size(); ++k)
      {
        const double s = sigma.empty() ? 1.0 : sigma[k];
        if (std::isfinite(r[k]) && std::isfinite(y[k]) && std::isfinite(s) &&
            s > 0)
          pts.push_back({r[k], y[k], 1 / (s * s)});
      }
    std::sort(pts.begin(), pts.end(), [](const Point &a, const Point &b) {
      return a.r < b.r;
    });
    fit.n_points = int(pts.size());
    if (pts.size() < 4)
      {
        fit.why = "fewer than 4 points with data";
        return fit;
      }
    const double span = pts.back().r - pts.front().r;
    double       rc   = crossing(pts, 0.5);
    if (!std::isfinite(rc))
      {
        fit.why =
          "omega/Omega never crosses 1/2: no band inside the fitted range";
        return fit;
      }
    const double r16 = crossing(pts, 0.16), r84 = crossing(pts, 0.84);
    double       width = std::isfinite(r16) && std::isfinite(r84) && r84 > r16 ?
                           (r84 - r16) / 1.4 :
                           0.1 * span;
    width              = std::max(width, 1e-3 * span);

    double       lambda = 1e-3, current = chi2(pts, rc, width);
    const double sqrt_pi   = std::sqrt(3.14159265358979323846);
    bool         converged = false;
    for (fit.iterations = 0; fit.iterations < 200 && !converged;
         ++fit.iterations)
      {
        // Normal equations of the linearised problem: (J^T W J + lambda diag)
        // step = J^T W e.
        double a11 = 0, a12 = 0, a22 = 0, g1 = 0, g2 = 0;
        for (const auto &p : pts)
          {
            const double u    = (p.r - rc) / width,
                         bump = std::exp(-u * u) / (width * sqrt_pi);
            const double j1   = -bump,
                         j2   = -u * bump; // d model / d R_c, d model / d W
            const double e    = p.y - model(p.r, rc, width);
            a11 += p.w * j1 * j1;
            a12 += p.w * j1 * j2;
            a22 += p.w * j2 * j2;
            g1 += p.w * j1 * e;
            g2 += p.w * j2 * e;
          }
        for (int attempt = 0; attempt < 30; ++attempt)
          {
            const double b11 = a11 * (1 + lambda), b22 = a22 * (1 + lambda),
                         det = b11 * b22 - a12 * a12;
            if (!(det > 0))
              {
                lambda *= 10;
                continue;
              }
            const double d_rc  = (b22 * g1 - a12 * g2) / det,
                         d_w   = (b11 * g2 - a12 * g1) / det;
            const double new_w = width + d_w;
            if (!(new_w > 0))
              {
                lambda *= 10;
                continue;
              }
            const double trial = chi2(pts, rc + d_rc, new_w);
            if (trial <= current)
              {
                converged =
                  std::abs(d_rc) < 1e-10 * span && std::abs(d_w) < 1e-10 * span;
                rc += d_rc;
                width   = new_w;
                current = trial;
                lambda  = std::max(lambda / 10, 1e-12);
                break;
              }
            lambda *= 10;
            if (attempt == 29)
              converged =
                true; // no step lowers chi^2: at the optimum to round-off
          }
      }
    if (!converged)
      {
        fit.why = "Levenberg-Marquardt did not converge in 200 iterations";
        return fit;
      }
    // Covariance at the optimum.
    double a11 = 0, a12 = 0, a22 = 0, ss = 0;
    for (const auto &p : pts)
      {
        const double u    = (p.r - rc) / width,
                     bump = std::exp(-u * u) / (width * sqrt_pi);
        const double j1 = -bump, j2 = -u * bump,
                     e = p.y - model(p.r, rc, width);
        a11 += p.w * j1 * j1;
        a12 += p.w * j1 * j2;
        a22 += p.w * j2 * j2;
        ss += e * e;
      }
    const double det = a11 * a22 - a12 * a12;
    if (!(det > 0))
      {
        fit.why =
          "the data do not determine R_c and W (singular normal matrix)";
        return fit;
      }
    // An erf whose centre lies outside the data, or wider than their span, is a
    // ramp the data cannot tell from a band (a start-up field that has not
    // localised yet): no band.
    if (rc < pts.front().r || rc > pts.back().r || width > span)
      {
        fit.why = "the fitted band (R_c " + std::to_string(rc) + " m, W " +
                  std::to_string(width) +
                  " m) does not lie inside the data's range: no band";
        return fit;
      }
    const double scale =
      sigma.empty() ? current / std::max<std::size_t>(1, pts.size() - 2) : 1.0;
    fit.ok           = true;
    fit.R_c          = rc;
    fit.W            = width;
    fit.R_c_stderr   = std::sqrt(scale * a22 / det);
    fit.W_stderr     = std::sqrt(scale * a11 / det);
    fit.rms_residual = std::sqrt(ss / pts.size());
    return fit;
  }

} // namespace shearband
