// The nonlocal fluidity model of Henann & Kamrin (2013) in the omega(r, z)
// problem:
//   gamma_dot = g mu,   xi^2 lap g = g - g_loc(mu, p),   xi = A d / sqrt|mu -
//   mu_s|, g_loc = sqrt(p / rho_s) (1 - mu_s / mu) / (b d) for mu > mu_s, else
//   0,
// with the torque balance of DESIGN §5 where mu = gamma_dot / g, i.e. tau = p
// gamma_dot / g:
//   R_omega[psi] = int r^2 tau grad omega . grad psi / |grad omega| = int (r^3
//   p / (2 g)) grad omega . grad psi.
// (The flux is linear in grad omega for a given g: no strain-rate
// regularisation enters it.)
//
// The second unknown is the log-fluidity u = ln(g [s]) on the same DoFHandler
// (same FE_Q space) as omega: g = e^u > 0 for every iterate (g spans many
// decades between the band and the creeping zone). The fluidity equation,
// multiplied by 1/xi^2 = |mu - mu_s| / (A d)^2 ... i.e. (A d)^2 lap g = |mu -
// mu_s| (g - g_loc), is tested in its Galerkin form in g (coercive in g: steep
// fronts of g cost (A d)^2 |grad g|^2), with g = e^u and the axisymmetric
// measure r dr dz:
//   R_u[phi] = int r [ (A d)^2 e^u grad u . grad phi + |mu - mu_s| (e^u -
//   g_loc) phi ] = 0.
// (The form divided by g, in u alone, has a -|grad u|^2 term that admits
// spurious jumps of u: measured, it stalls Newton on a discrete solution with a
// plateau. mu = mu_s is no singularity.) Boundary condition for g: homogeneous
// Neumann on every boundary (grad g . n = 0, natural in this weak form; H&K use
// it at walls). The rate inside mu uses
//   gamma_dot_eps = sqrt(gamma_dot^2 + eps^2) - eps,  eps = 1e-6 x the solver's
//   regularisation,
// which is 0 at rest and smooth for Newton.
// Regularisation of the creeping zone: g_loc is replaced by g_loc + g_min,
// g_min = eps_r / mu_s with eps_r = continuum/strain rate regularisation - the
// fluidity of the regularised local law at rest. Without it g decays like
// exp(-x / xi) to underflow for small A (xi -> 0; at A = 0.015 some 700 e-folds
// across the seed cell) and eta = p / g overflows; with it the creeping zone
// creeps at rates ~ eps_r, as with the local laws, and eps_r -> 0 recovers H&K.
//
// Solver: monolithic Newton on [omega; u] (UMFPACK), line search (Armijo,
// halving) on the block-scaled residual norm m = |R_omega|^2 / s_omega^2 +
// |R_u|^2 / s_u^2 (s: the norms at the start of the stage) - the coupled system
// is not the gradient of a functional, so the dissipation line search of the
// local laws does not apply. Why Newton and not a staggered fixed point: the
// coupling is strong where g is small (eta = p / g), a staggered iteration
// converges linearly at best there, Newton quadratically. Converged when a full
// step changes omega by less than tolerance x Omega and u = ln g by less than
// 100 x tolerance (continuum/tolerance, default 1e-10; ln g stalls at ~1e-10 by
// rounding). Start: the local limit (A = 0: mu = mu_s + b I, solved by the
// local solver), g = q / mu_local. When Newton on the target A fails:
// continuation in A from above (see nonlocal_solve).
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/sparse_direct.h>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <vector>

#include "common/errors.h"
#include "continuum/problem.h"

namespace shearband::continuum
{

  namespace
  {

    // delta of the smoothed |mu - mu_s| (see fluidity_source).
    constexpr double kink_smoothing = 1e-3;

    // The fluidity source F = |mu - mu_s| (g - g_loc(mu, p)) at mu = gamma_eps
    // / g and its derivatives with respect to u = ln g (at fixed gamma_eps) and
    // to gamma_eps (at fixed g).
    struct Source
    {
      double mu = 0, F = 0, dF_du = 0, dF_dgamma = 0;
    };

    Source
    fluidity_source(const law::NonlocalFluidity &law,
                    double                       g,
                    double                       gamma_eps,
                    double                       p,
                    double                       g_min)
    {
      Source s;
      s.mu                             = gamma_eps / g;
      law::NonlocalFluidity::Value loc = law.g_loc(s.mu, p);
      loc.value += g_min; // the background fluidity of the regularisation (see
                          // the top of the file)
      // |mu - mu_s| smoothed as sqrt((mu - mu_s)^2 + delta^2): 1/xi^2 has a
      // kink at mu = mu_s that stalls Newton's line search; this caps xi at A d
      // / sqrt(delta).
      const double distance = s.mu - law.mu_s;
      const double smooth =
        std::sqrt(distance * distance + kink_smoothing * kink_smoothing);
      const double sign = distance / smooth;
      s.F               = smooth * (g - loc.value);
      const double dF_dmu =
        sign * (g - loc.value) - smooth * loc.d_dmu; // at fixed g
      // d/du at fixed gamma_eps: dg/du = g, dmu/du = -mu.
      s.dF_du     = smooth * g - s.mu * dF_dmu;
      s.dF_dgamma = dF_dmu / g;
      return s;
    }

    // dF/dtheta_k of the source at fixed g and gamma_eps, for the flow
    // calibration's sensitivities: theta = mu_s (also in g_min = eps_r / mu_s),
    // b; A does not enter F.
    double
    fluidity_source_derivative(const law::NonlocalFluidity &law,
                               law::Parameter               k,
                               double                       g,
                               double                       gamma_eps,
                               double                       p,
                               double                       g_min)
    {
      const double mu       = gamma_eps / g;
      const double g_loc    = law.g_loc(mu, p).value;
      const double distance = mu - law.mu_s;
      const double smooth =
        std::sqrt(distance * distance + kink_smoothing * kink_smoothing);
      if (k == law::Parameter::b)
        return smooth * g_loc / law.b; // g_loc is proportional to 1 / b
      if (k != law::Parameter::mu_s)
        return 0.0;
      const double dg_loc =
        mu > law.mu_s ? -std::sqrt(p / law.rho_p) / (law.b * law.d * mu) : 0.0;
      const double dg_min = -g_min / law.mu_s;
      return -(distance / smooth) * (g - g_loc - g_min) -
             smooth * (dg_loc + dg_min);
    }

  } // namespace

  // dR/dtheta_k of the coupled residual at the current [omega; u] (R_omega does
  // not depend on the law's parameters: its coefficient is r^3 p / (2 g)); zero
  // on constrained dofs.
  void
  Solver::Impl::nonlocal_parameter_residual(law::Parameter  k,
                                            Vector<double> &out) const
  {
    const law::NonlocalFluidity &law = *nonlocal;
    const double dL    = k == law::Parameter::A ? 2.0 * law.A * law.d * law.d :
                                                  0.0; // d (A d)^2 / dA
    const double eps   = 1e-6 * target_regularisation;
    const double g_min = target_regularisation / law.mu_s;
    const types::global_dof_index        N = dof_handler.n_dofs();
    FEValues<2>                          fe_values(fe,
                          quadrature,
                          update_values | update_gradients |
                            update_quadrature_points | update_JxW_values);
    const unsigned                       n = fe.n_dofs_per_cell();
    Vector<double>                       cell_residual(2 * n);
    std::vector<types::global_dof_index> dofs(n), both(2 * n);
    std::vector<Tensor<1, 2>>            grad_w(quadrature.size()),
      grad_u(quadrature.size());
    std::vector<double> u_values(quadrature.size());
    out.reinit(2 * N);
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        fe_values.reinit(cell);
        fe_values.get_function_gradients(nl_omega, grad_w);
        fe_values.get_function_gradients(log_fluidity, grad_u);
        fe_values.get_function_values(log_fluidity, u_values);
        cell_residual = 0;
        for (unsigned q = 0; q < quadrature.size(); ++q)
          {
            const Point<2> &x = fe_values.quadrature_point(q);
            const double r = x[0], p = std::max(0.0, data.pressure(x[0], x[1])),
                         JxW = fe_values.JxW(q);
            const double g   = std::exp(u_values[q]);
            const double s =
              std::sqrt(0.25 * r * r * (grad_w[q] * grad_w[q]) + eps * eps);
            const double dF =
              fluidity_source_derivative(law, k, g, s - eps, p, g_min);
            for (unsigned i = 0; i < n; ++i)
              cell_residual(n + i) +=
                r *
                (dL * g * (grad_u[q] * fe_values.shape_grad(i, q)) +
                 dF * fe_values.shape_value(i, q)) *
                JxW;
          }
        cell->get_dof_indices(dofs);
        for (unsigned i = 0; i < n; ++i)
          both[i] = dofs[i], both[n + i] = dofs[i] + N;
        nonlocal_constraints.distribute_local_to_global(cell_residual,
                                                        both,
                                                        out);
      }
  }

  // [omega; u] constraints: omega's Dirichlet dofs and hanging nodes, u's
  // hanging nodes (shifted by n_dofs; u has natural, homogeneous Neumann
  // conditions everywhere).
  void
  Solver::Impl::nonlocal_setup()
  {
    const types::global_dof_index N = dof_handler.n_dofs();
    nonlocal_constraints.clear();
    DoFTools::make_hanging_node_constraints(dof_handler, nonlocal_constraints);
    for (const auto &[dof, value] : boundary_values)
      if (!nonlocal_constraints.is_constrained(dof))
        nonlocal_constraints.add_line(dof);
    AffineConstraints<double> hanging_u;
    DoFTools::make_hanging_node_constraints(dof_handler, hanging_u);
    hanging_u.shift(N);
    nonlocal_constraints.merge(hanging_u);
    nonlocal_constraints.close();

    DynamicSparsityPattern               dsp(2 * N);
    const unsigned                       n = fe.n_dofs_per_cell();
    std::vector<types::global_dof_index> dofs(n), both(2 * n);
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        cell->get_dof_indices(dofs);
        for (unsigned i = 0; i < n; ++i)
          both[i] = dofs[i], both[n + i] = dofs[i] + N;
        nonlocal_constraints.add_entries_local_to_global(both, dsp, false);
      }
    nonlocal_sparsity.copy_from(dsp);
    nonlocal_jacobian.reinit(nonlocal_sparsity);
    if (log_fluidity.size() != N)
      log_fluidity.reinit(N);
  }

  // u = ln(q / mu_local(q, p)) from the current omega (the local limit's g at
  // the regularised rate q), averaged over the quadrature points of each cell
  // and then over the cells at a dof (quadrature points only: p > 0 there, also
  // under a free surface with p = 0).
  void
  Solver::Impl::nonlocal_initial_guess()
  {
    nonlocal_setup();
    nl_omega.reinit(dof_handler.n_dofs());
    for (const auto i : locally_owned_dofs)
      nl_omega[i] = solution[i]; // one rank: every dof
    FEValues<2>                          fe_values(fe,
                          quadrature,
                          update_gradients | update_quadrature_points);
    std::vector<Tensor<1, 2>>            gradients(quadrature.size());
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    Vector<double> sum(dof_handler.n_dofs()), count(dof_handler.n_dofs());
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        fe_values.reinit(cell);
        fe_values.get_function_gradients(nl_omega, gradients);
        double mean   = 0;
        int    points = 0;
        for (unsigned k = 0; k < quadrature.size(); ++k)
          {
            const Point<2> &x = fe_values.quadrature_point(k);
            const double    p = data.pressure(x[0], x[1]);
            if (!(p > 0))
              continue;
            const double q =
              std::sqrt(0.25 * x[0] * x[0] * (gradients[k] * gradients[k]) +
                        rheology.regularisation * rheology.regularisation);
            const double mu = nonlocal->local(q, p).mu;
            mean += std::log(q / mu);
            ++points;
          }
        if (points == 0)
          continue;
        cell->get_dof_indices(dofs);
        for (const auto dof : dofs)
          sum[dof] += mean / points, count[dof] += 1;
      }
    for (unsigned i = 0; i < sum.size(); ++i)
      log_fluidity[i] = count[i] > 0 ? sum[i] / count[i] : std::log(data.Omega);
    Vector<double> both(2 * dof_handler.n_dofs());
    for (unsigned i = 0; i < sum.size(); ++i)
      both[sum.size() + i] = log_fluidity[i];
    nonlocal_constraints.distribute(both); // hanging nodes of u
    for (unsigned i = 0; i < sum.size(); ++i)
      log_fluidity[i] = both[sum.size() + i];
  }

  // The coupled residual [R_omega; R_u] (zero on constrained dofs) and its
  // Jacobian.
  void
  Solver::Impl::nonlocal_assemble(const Vector<double> &w,
                                  const Vector<double> &u,
                                  double                A,
                                  Vector<double>       &residual,
                                  SparseMatrix<double> *matrix) const
  {
    const law::NonlocalFluidity &law = *nonlocal;
    const double                 L = (A * law.d) * (A * law.d); // (A d)^2 [m^2]
    const double                 eps       = 1e-6 * target_regularisation;
    const double                 g_min     = target_regularisation / law.mu_s;
    const types::global_dof_index        N = dof_handler.n_dofs();
    FEValues<2>                          fe_values(fe,
                          quadrature,
                          update_values | update_gradients |
                            update_quadrature_points | update_JxW_values);
    const unsigned                       n = fe.n_dofs_per_cell();
    FullMatrix<double>                   cell_matrix(2 * n, 2 * n);
    Vector<double>                       cell_residual(2 * n);
    std::vector<types::global_dof_index> dofs(n), both(2 * n);
    std::vector<Tensor<1, 2>>            grad_w(quadrature.size()),
      grad_u(quadrature.size());
    std::vector<double> u_values(quadrature.size());
    residual.reinit(2 * N);
    if (matrix)
      *matrix = 0;

    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        fe_values.reinit(cell);
        fe_values.get_function_gradients(w, grad_w);
        fe_values.get_function_gradients(u, grad_u);
        fe_values.get_function_values(u, u_values);
        cell_matrix   = 0;
        cell_residual = 0;
        for (unsigned k = 0; k < quadrature.size(); ++k)
          {
            const Point<2> &x = fe_values.quadrature_point(k);
            const double r = x[0], p = std::max(0.0, data.pressure(x[0], x[1])),
                         JxW       = fe_values.JxW(k);
            const Tensor<1, 2> &G  = grad_w[k];
            const Tensor<1, 2> &gu = grad_u[k];
            const double        g  = std::exp(u_values[k]);
            const double        kappa =
              r * r * r * p /
              (2.0 * g); // torque-balance coefficient: flux = kappa grad omega
            const double       a   = 0.25 * r * r;
            const double       s   = std::sqrt(a * (G * G) + eps * eps);
            const Source       src = fluidity_source(law, g, s - eps, p, g_min);
            const Tensor<1, 2> dgamma_dG =
              (a / s) * G; // d gamma_eps / d grad omega
            for (unsigned i = 0; i < n; ++i)
              {
                const double        phi_i  = fe_values.shape_value(i, k);
                const Tensor<1, 2> &dphi_i = fe_values.shape_grad(i, k);
                cell_residual(i) += kappa * (G * dphi_i) * JxW;
                cell_residual(n + i) +=
                  r * (L * g * (gu * dphi_i) + src.F * phi_i) * JxW;
                if (!matrix)
                  continue;
                for (unsigned j = 0; j < n; ++j)
                  {
                    const double        phi_j  = fe_values.shape_value(j, k);
                    const Tensor<1, 2> &dphi_j = fe_values.shape_grad(j, k);
                    cell_matrix(i, j) +=
                      kappa * (dphi_j * dphi_i) * JxW; // d R_omega / d omega
                    cell_matrix(i, n + j) +=
                      -kappa * phi_j * (G * dphi_i) * JxW; // d R_omega / d u
                    cell_matrix(n + i, n + j) +=           // d R_u / d u
                      r *
                      (L * g * ((dphi_j * dphi_i) + phi_j * (gu * dphi_i)) +
                       src.dF_du * phi_j * phi_i) *
                      JxW;
                    cell_matrix(n + i, j) += r * src.dF_dgamma *
                                             (dgamma_dG * dphi_j) * phi_i *
                                             JxW; // d R_u / d omega
                  }
              }
          }
        cell->get_dof_indices(dofs);
        for (unsigned i = 0; i < n; ++i)
          both[i] = dofs[i], both[n + i] = dofs[i] + N;
        if (matrix)
          nonlocal_constraints.distribute_local_to_global(
            cell_matrix, cell_residual, both, *matrix, residual);
        else
          nonlocal_constraints.distribute_local_to_global(cell_residual,
                                                          both,
                                                          residual);
      }
  }

  // Newton on [omega; u] at amplitude A with the line search on the
  // block-scaled residual.
  bool
  Solver::Impl::nonlocal_iterate(const std::string &stage,
                                 double             A,
                                 int                max_iterations,
                                 bool               warm)
  {
    const unsigned N = dof_handler.n_dofs();
    // ln g converges to rounding at ~1e-10 (the coefficient p / g of the omega
    // equation spans many decades between band and creeping zone): its
    // tolerance is 100 x continuum/tolerance.
    const double        tolerance_u = 100 * data.tolerance;
    std::vector<double> merits;
    Vector<double>      residual, trial_residual, dx(2 * N), w_trial, u_trial;
    auto                block_norm = [N](const Vector<double> &R, bool second) {
      double s = 0;
      for (unsigned i = second ? N : 0; i < (second ? 2 * N : N); ++i)
        s += R[i] * R[i];
      return std::sqrt(s);
    };
    nonlocal_assemble(nl_omega, log_fluidity, A, residual, &nonlocal_jacobian);
    // The blocks' scales: their norms at the start of a cold stage. A warm
    // start (the flow calibration's next parameters) starts with R_omega at
    // rounding (R_omega does not depend on the law's parameters), so scaling by
    // it would let the omega block swamp the merit: there each block is scaled
    // by its Jacobian diagonal times its unknown's scale (Omega; 1 for ln g).
    double s_w = std::max(block_norm(residual, false), 1e-300),
           s_u = std::max(block_norm(residual, true), 1e-300);
    if (warm)
      {
        double dw = 0, du = 0;
        for (unsigned i = 0; i < N; ++i)
          {
            dw += std::pow(nonlocal_jacobian.diag_element(i) * data.Omega, 2);
            du += std::pow(nonlocal_jacobian.diag_element(N + i), 2);
          }
        s_w = std::sqrt(dw), s_u = std::sqrt(du);
      }
    auto merit = [&](const Vector<double> &R) {
      const double a = block_norm(R, false) / s_w,
                   b = block_norm(R, true) / s_u;
      return a * a + b * b;
    };
    for (int it = 0; it < max_iterations; ++it)
      {
        if (it > 0)
          nonlocal_assemble(
            nl_omega, log_fluidity, A, residual, &nonlocal_jacobian);
        const double r_w = block_norm(residual, false),
                     r_u = block_norm(residual, true);
        if (!std::isfinite(r_w) || !std::isfinite(r_u))
          return false;
        report.final_residual          = r_w;
        report.final_residual_fluidity = r_u;
        const double        m0         = merit(residual);
        SparseDirectUMFPACK direct;
        try
          {
            direct.initialize(nonlocal_jacobian);
          }
        catch (const std::exception &)
          {
            return false;
          }
        dx = residual;
        dx *= -1.0;
        direct.solve(dx);
        nonlocal_constraints.distribute(dx);
        double du_max = 0, dw_max = 0;
        for (unsigned i = 0; i < N; ++i)
          {
            if (!std::isfinite(dx[i]) || !std::isfinite(dx[N + i]))
              return false;
            dw_max = std::max(dw_max, std::abs(dx[i]));
            du_max = std::max(du_max, std::abs(dx[N + i]));
          }
        // Converged: the Newton correction itself is below the tolerances (near
        // rounding the line search cannot see a decrease any more, so this is
        // checked before it). Or: omega's correction below tolerance and both
        // residual blocks 1e12 below their start (ln g in the creeping zone,
        // under eta = p / g_min, can stay noisy above 100 x tolerance).
        if (dw_max < data.tolerance * data.Omega &&
            (du_max < tolerance_u || m0 < 1e-24))
          {
            for (unsigned i = 0; i < N; ++i)
              nl_omega[i] += dx[i], log_fluidity[i] += dx[N + i];
            report.final_update = dw_max / data.Omega;
            report.history.push_back(
              {stage, it, r_w, 1.0, dw_max / data.Omega, r_u, du_max});
            ++report.newton_iterations;
            ++report.nonlocal_iterations;
            nonlocal_assemble(nl_omega, log_fluidity, A, residual, nullptr);
            report.final_residual          = block_norm(residual, false);
            report.final_residual_fluidity = block_norm(residual, true);
            return true;
          }
        // Stalled: the merit fell by less than 1 % over the last 15 iterations.
        // At rounding in omega (its correction below the tolerance) with ln g's
        // correction below 1e-3 (g to 0.1 %, in the creeping zone under eta = p
        // / g_min where g does not move omega), the stall is the solution's
        // rounding noise: converged.
        merits.push_back(m0);
        if (it >= 15 && m0 > 0.99 * merits[it - 15])
          {
            if (!(dw_max < data.tolerance * data.Omega && du_max < 1e-3))
              return false;
            for (unsigned i = 0; i < N; ++i)
              nl_omega[i] += dx[i], log_fluidity[i] += dx[N + i];
            report.final_update = dw_max / data.Omega;
            report.history.push_back({stage + " (stalled at rounding)",
                                      it,
                                      r_w,
                                      1.0,
                                      dw_max / data.Omega,
                                      r_u,
                                      du_max});
            ++report.newton_iterations;
            ++report.nonlocal_iterations;
            nonlocal_assemble(nl_omega, log_fluidity, A, residual, nullptr);
            report.final_residual          = block_norm(residual, false);
            report.final_residual_fluidity = block_norm(residual, true);
            return true;
          }
        // At most a factor e^5 in g per step (the exponential makes long steps
        // overflow).
        double t        = std::min(1.0, 5.0 / std::max(du_max, 1e-300));
        bool   accepted = false;
        for (int k = 0; k < 30; ++k)
          {
            w_trial = nl_omega;
            u_trial = log_fluidity;
            for (unsigned i = 0; i < N; ++i)
              w_trial[i] += t * dx[i], u_trial[i] += t * dx[N + i];
            nonlocal_assemble(w_trial, u_trial, A, trial_residual, nullptr);
            const double m = merit(trial_residual);
            if (std::isfinite(m) && m <= (1.0 - 2e-4 * t) * m0)
              {
                accepted = true;
                break;
              }
            // Below rounding (the residual cannot fall further): a full step
            // that is already smaller than the tolerance stands.
            if (std::isfinite(m) && t == 1.0 &&
                dw_max < data.tolerance * data.Omega && du_max < tolerance_u)
              {
                accepted = true;
                break;
              }
            t *= 0.5;
          }
        if (!accepted)
          return false;
        nl_omega            = w_trial;
        log_fluidity        = u_trial;
        const double update = t * dw_max / data.Omega;
        report.final_update = update;
        report.history.push_back({stage, it, r_w, t, update, r_u, t * du_max});
        ++report.newton_iterations;
        ++report.nonlocal_iterations;
        if (data.verbose)
          std::cout << "  " << stage << " " << it
                    << ": |R_omega| = " << std::setprecision(3) << r_w
                    << ", |R_u| = " << r_u << ", t = " << t
                    << ", |d omega|/Omega = " << update
                    << ", |d u| = " << t * du_max << "\n";
        if (t == 1.0 && dw_max < data.tolerance * data.Omega &&
            du_max < tolerance_u)
          {
            nonlocal_assemble(nl_omega, log_fluidity, A, residual, nullptr);
            report.final_residual          = block_norm(residual, false);
            report.final_residual_fluidity = block_norm(residual, true);
            return true;
          }
      }
    return false;
  }

  // Newton on the target A from the local-limit start. If it fails:
  // continuation in A from above - the larger A, the smoother g (xi grows with
  // A) and the easier the Newton solve (measured on the Couette case: A = 0.48
  // converges from the local start, A = 0.2 stalls) - from the first of 2 A, 4
  // A, ..., 16 A that converges from the local start down to A, geometrically
  // with an adaptive step (as for the local laws), each step Newton from the
  // last.
  bool
  Solver::Impl::nonlocal_solve()
  {
    const double A_target = nonlocal->A;
    // The start (the local limit) is far from the nonlocal nl_omega where g
    // spreads into the creeping zone: the damped phase takes some 30 iterations
    // (measured), hence 4x.
    const int max_nonlocal_iterations = 4 * data.max_newton_iterations;
    nonlocal_initial_guess();
    const Vector<double> w0 = nl_omega, u0 = log_fluidity;
    std::string          path = " -> nonlocal newton";
    bool   ok      = nonlocal_iterate("nonlocal newton A=" + fmt(A_target),
                               A_target,
                               max_nonlocal_iterations);
    double A_start = A_target;
    for (int k = 1; !ok && k <= 4; ++k)
      {
        A_start      = A_target * std::pow(2.0, k);
        nl_omega     = w0;
        log_fluidity = u0;
        ok           = nonlocal_iterate("nonlocal start A=" + fmt(A_start),
                              A_start,
                              max_nonlocal_iterations);
      }
    if (A_start != A_target)
      {
        path += " stalled -> from A = " + fmt(A_start);
        auto A_of = [&](double theta) {
          return std::exp((1 - theta) * std::log(A_start) +
                          theta * std::log(A_target));
        };
        double         theta = 0, dtheta = 0.25;
        Vector<double> last_w = nl_omega, last_u = log_fluidity;
        int            steps = 0;
        while (ok && theta < 1)
          {
            const double next = std::min(1.0, theta + dtheta);
            // Each step starts from the last step's solution, where R_omega is
            // at rounding: the merit's scales of a warm start.
            if (nonlocal_iterate("nonlocal continuation A=" + fmt(A_of(next)),
                                 A_of(next),
                                 max_nonlocal_iterations,
                                 true))
              {
                theta  = next;
                last_w = nl_omega;
                last_u = log_fluidity;
                dtheta *= 1.5;
                ++steps;
              }
            else
              {
                nl_omega     = last_w;
                log_fluidity = last_u;
                dtheta *= 0.5;
                if (dtheta < 1e-3)
                  ok = false;
              }
          }
        report.continuation_steps += steps;
        path += ", continuation in A (" + std::to_string(steps) + " steps)";
        if (!ok)
          path += " failed";
      }
    report.path +=
      path + " (" + std::to_string(report.nonlocal_iterations) + " iterations)";
    VectorType owned = owned_vector();
    for (const auto i : locally_owned_dofs)
      owned[i] = nl_omega[i];
    owned.compress(VectorOperation::insert);
    solution = owned;
    return ok;
  }

} // namespace shearband::continuum
