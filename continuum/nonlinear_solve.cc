// The non-linear solve of the omega(r, z) problem (solver.cc has the problem
// itself: mesh, assembly, the linear solve): the Newton loop with its line
// search on the dissipation, KINSOL as the alternative, and the strategies
// that run when the first solve stalls (continuation in the law's exponent,
// mesh sequencing, Picard then Newton), in the order of continuum/fallback.
#include <deal.II/base/mpi.h>
#include <deal.II/lac/trilinos_solver.h>
#include <deal.II/sundials/kinsol.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>

#include "common/errors.h"
#include "continuum/problem.h"

namespace shearband::continuum
{

  // The step length t along du from the iterate `solution`; trial = solution +
  // t du (ghosted). Armijo on D itself first: D(w + t du) <= D(w) + 1e-4 t
  // slope, backtracking by quadratic interpolation (at most to t/10 per trial).
  // D's Psi is a 12-point quadrature, and for a law with a sharp rise (a
  // stretched exponential with alpha > 1, from a DEM calibration) its error
  // exceeds the decrease near the solution: Armijo then accepts only tiny steps
  // (seen: t ~ 1e-6 at |R| = 7e-7, and a stall). When Armijo gives no step or
  // one below 0.01, the step comes from the exact directional derivative
  // phi'(t) = R(w + t du) . du instead (D is convex along the line, so phi'
  // increases): t = 1 if phi'(1) <= 0.25 |phi'(0)|, else regula falsi
  // (Illinois) on [0, 1] down to |phi'(t)| <= 0.25 |phi'(0)| (the strong Wolfe
  // curvature condition). Every decision is on global sums, so all ranks take
  // the same steps.
  double
  Solver::Impl::line_search(const VectorType &du,
                            double            slope,
                            bool              picard,
                            VectorType       &trial) const
  {
    VectorType owned     = owned_vector();
    auto       set_trial = [&](double s, VectorType &target) {
      owned = solution;
      owned.add(s, du);
      target = owned;
    };
    const double D0       = dissipation(solution);
    double       t        = 1.0;
    bool         accepted = false;
    for (int k = 0; k < 40; ++k)
      {
        set_trial(t, trial);
        const double D = dissipation(trial);
        if (std::isfinite(D) && D <= D0 + 1e-4 * t * slope)
          {
            accepted = true;
            break;
          }
        // Below the resolution of D (rounding of the sum): the Newton step
        // stands.
        if (std::isfinite(D) && std::abs(slope) * t < 1e-12 * std::abs(D0) &&
            !picard && t == 1.0)
          {
            accepted = true;
            break;
          }
        const double t_quadratic =
          std::isfinite(D) ? -slope * t * t / (2.0 * (D - D0 - slope * t)) :
                             0.1 * t;
        t = std::max(0.1 * t, std::min(0.5 * t, t_quadratic));
        if (t < 1e-10)
          break;
      }
    if (accepted && t >= 0.01)
      return t;

    VectorType residual, candidate(solution);
    auto       derivative = [&](double s) {
      set_trial(s, candidate);
      assemble(candidate, residual, nullptr, false);
      const double d = residual * du;
      return std::isfinite(d) ? d : INFINITY;
    };
    const double wolfe = 0.25 * std::abs(slope);
    double       a = 0.0, fa = slope, b = 1.0, fb = derivative(1.0);
    double       found = 0.0;
    if (fb <= wolfe)
      {
        found = 1.0;
      }
    else if (std::isfinite(fb))
      {
        int side = 0;
        for (int k = 0; k < 30; ++k)
          {
            const double s  = a - fa * (b - a) / (fb - fa);
            const double fs = derivative(s);
            if (std::abs(fs) <= wolfe)
              {
                found = s;
                break;
              }
            if (fs < 0)
              {
                a = s, fa = fs;
                if (side == -1)
                  fb *= 0.5;
                side = -1;
              }
            else
              {
                b = s, fb = fs;
                if (side == 1)
                  fa *= 0.5;
                side = 1;
              }
          }
      }
    if (found > 0 && (!accepted || found > t))
      {
        set_trial(found, trial);
        return found;
      }
    return accepted ?
             t :
             0.0; // Armijo's short step (trial still holds it), or none
  }

  // Newton (or Picard) with an Armijo line search on the dissipation. Returns
  // true when a full step changed omega by less than tolerance * Omega.
  bool
  Solver::Impl::iterate(const std::string &stage,
                        bool               picard,
                        int                max_iterations,
                        int                stall_window)
  {
    VectorType residual, du, trial(solution);
    int        damped = 0; // consecutive steps the line search shortened
    // A Newton iteration that converges (full steps, the residual at least
    // halved) when it reaches the limit gets up to 10 more: a continuation step
    // cut off one step before convergence (rate independent, mu_max(p) -> 0.04
    // at the surface: |R| 2.5e-7 -> 1.3e-8 at iteration 30) cost a Picard
    // fallback of 300 iterations and a halved step.
    int    extra           = 0;
    double previous_r_norm = INFINITY;
    for (int it = 0; it < max_iterations + extra; ++it)
      {
        assemble(solution, residual, &jacobian, picard);
        const double r_norm = residual.l2_norm();
        if (!std::isfinite(r_norm))
          return false;
        if (report.history.empty())
          report.initial_residual = r_norm;
        report.final_residual = r_norm;
        if (!solve_linear(residual, du))
          return false;
        double slope = residual * du; // dD/dt at t = 0 along du
        if (!(slope < 0))
          { // not a descent direction (should not happen for a convex D)
            if (picard)
              return false;
            assemble(solution, residual, &jacobian, true);
            if (!solve_linear(residual, du))
              return false;
            slope = residual * du;
            if (!(slope < 0))
              return false;
          }
        const double t = line_search(du, slope, picard, trial);
        if (!(t > 0))
          return false;
        solution            = trial;
        const double update = t * du.linfty_norm() / data.Omega;
        report.final_update = update;
        report.history.push_back({stage, it, r_norm, t, update});
        (picard ? report.picard_iterations : report.newton_iterations) += 1;
        if (data.verbose)
          std::cout << "  " << stage << " " << it
                    << ": |R| = " << std::setprecision(3) << r_norm
                    << ", t = " << t << ", |du|/Omega = " << update << "\n";
        if (!picard && it == max_iterations + extra - 1 && extra < 10 &&
            t == 1.0 && r_norm < 0.5 * previous_r_norm)
          ++extra;
        previous_r_norm = r_norm;
        damped          = t < 1.0 ? damped + 1 : 0;
        if (stall_window > 0 && damped >= stall_window)
          return false; // stalled: let continuation take over
        if (t == 1.0 && update < data.tolerance)
          {
            assemble(solution, residual, nullptr, false);
            report.final_residual = residual.l2_norm();
            return true;
          }
      }
    return false;
  }

  // SUNDIALS KINSOL through deal.II's wrapper, on our residual and our Newton
  // matrix (factorised by Amesos KLU in setup_jacobian, a fresh one every
  // iteration: maximum_setup_calls = 1, i.e. full Newton), with KINSOL's own
  // line search (KIN_LINESEARCH: backtracking with the alpha/beta conditions on
  // |F|^2 / 2, not on the dissipation). Scaling: omega by 1/Omega, F by
  // 1/|F(start)|_inf, so its stopping tests are relative; scaled step tolerance
  // 0.1 x continuum/tolerance. KINSOL's failure codes are not reported in a
  // Release build of deal.II 9.4 (DESIGN §8), so the result is checked here:
  // one Newton correction at KINSOL's final iterate must be below
  // continuum/tolerance x Omega (the criterion of our Newton); it is applied.
  // Returns false (the fallbacks run) otherwise.
  bool
  Solver::Impl::kinsol_iterate(const std::string &stage)
  {
    using KINSOL = SUNDIALS::KINSOL<VectorType>;
    KINSOL::AdditionalData options(KINSOL::AdditionalData::linesearch,
                                   data.max_newton_iterations,
                                   /*function_tolerance=*/1e-13,
                                   /*step_tolerance=*/0.1 * data.tolerance,
                                   /*no_init_setup=*/false,
                                   /*maximum_setup_calls=*/1);
    KINSOL                 kinsol(options, mpi_communicator);
    VectorType residual, u_scale = owned_vector(), f_scale = owned_vector(),
                         u = owned_vector();
    VectorType ghosted(solution); // KINSOL's iterates (owned) for the assembly,
                                  // which reads cells
    u = solution;
    assemble(solution, residual, nullptr, false);
    const double f0 = residual.linfty_norm();
    if (!std::isfinite(f0))
      return false;
    u_scale = 1.0 / data.Omega;
    f_scale = f0 > 0 ? 1.0 / f0 : 1.0;
    if (report.history.empty())
      report.initial_residual = residual.l2_norm();
    // The factorisation (Amesos KLU) is done in setup_jacobian, once per Newton
    // iteration.
    SolverControl                  control(1, 0);
    TrilinosWrappers::SolverDirect direct(
      control,
      TrilinosWrappers::SolverDirect::AdditionalData(false, "Amesos_Klu"));
    int setups           = 0;
    kinsol.reinit_vector = [this](VectorType &v) {
      v.reinit(locally_owned_dofs, mpi_communicator);
    };
    kinsol.get_solution_scaling = [&]() -> VectorType & { return u_scale; };
    kinsol.get_function_scaling = [&]() -> VectorType & { return f_scale; };
    // Return codes (9.4): 0 ok, > 0 recoverable (KINSOL shortens the step), < 0
    // fatal.
    kinsol.residual = [&](const VectorType &w, VectorType &F) -> int {
      ghosted = w;
      assemble(ghosted, F, nullptr, false);
      return std::isfinite(F.l2_norm()) ? 0 : 1;
    };
    kinsol.setup_jacobian = [&](const VectorType &w,
                                const VectorType &F) -> int {
      VectorType r;
      ghosted = w;
      assemble(ghosted, r, &jacobian, false);
      report.history.push_back({stage, setups++, F.l2_norm(), 0.0, 0.0});
      if (data.verbose)
        std::cout << "  " << stage << " " << setups - 1
                  << ": |R| = " << F.l2_norm() << "\n";
      try
        {
          direct.initialize(jacobian);
        }
      catch (const std::exception &)
        {
          return -1; // singular: nothing KINSOL can do about it
        }
      return 0;
    };
    kinsol.solve_with_jacobian =
      [&](const VectorType &rhs, VectorType &dst, double) -> int {
      try
        {
          direct.solve(dst, rhs);
        }
      catch (const std::exception &)
        {
          return 1;
        }
      zero_constraints.distribute(dst);
      return std::isfinite(dst.l2_norm()) ? 0 : 1;
    };
    unsigned iterations = 0;
    try
      {
        iterations = kinsol.solve(u);
      }
    catch (const std::exception &)
      {
        return false;
      }
    report.kinsol_iterations += iterations;
    if (!std::isfinite(u.l2_norm()))
      return false;
    // Our check: the residual and one Newton correction at KINSOL's answer.
    solution = u;
    assemble(solution, residual, &jacobian, false);
    report.final_residual = residual.l2_norm();
    VectorType du;
    if (!solve_linear(residual, du))
      return false;
    report.final_update = du.linfty_norm() / data.Omega;
    if (!(report.final_update < data.tolerance))
      return false;
    u += du;
    solution = u;
    assemble(solution, residual, nullptr, false);
    report.final_residual = residual.l2_norm();
    return true;
  }

  // The first solve on the current mesh from the current iterate: KINSOL or our
  // Newton (10 damped steps in a row count as a stall: far from the quadratic
  // range the fallbacks are cheaper than creeping on). A KINSOL failure falls
  // back to our Newton from the same start.
  bool
  Solver::Impl::first_solve(const std::string &stage, std::string &path)
  {
    if (data.nonlinear_solver == NonlinearSolver::kinsol)
      {
        const VectorType start  = solution;
        const int        before = report.kinsol_iterations;
        const bool       ok =
          kinsol_iterate(stage.empty() ? "kinsol" : stage + " kinsol");
        path += "kinsol (" + std::to_string(report.kinsol_iterations - before) +
                " iterations)";
        if (ok)
          return true;
        path += " failed (correction " + fmt(report.final_update) +
                " Omega, |R| " + fmt(report.final_residual) + ") -> ";
        solution = start;
      }
    const int  before = report.newton_iterations;
    const bool ok     = iterate(stage.empty() ? "newton" : stage + " newton",
                            false,
                            data.max_newton_iterations,
                            10);
    path += "newton (" + std::to_string(report.newton_iterations - before) +
            (ok ? ")" : ", stalled)");
    return ok;
  }

  // Continuation along theta in [0, 1] from an easy problem (rate exponent 1,
  // regularisation 10 Omega) to the target, geometrically in both, with an
  // adaptive step, each step by Newton with Picard as its fallback.
  bool
  Solver::Impl::continuation(std::string &path)
  {
    const Rheology target = rheology;
    path += "continuation";
    const int    steps_before = report.continuation_steps;
    const double e_target     = target.exponent(),
                 eps_target   = target.regularisation;
    const double eps_easy     = std::max(eps_target, 10.0 * data.Omega);
    auto         set_theta    = [&](double theta) {
      rheology = target;
      rheology.set_exponent(
        std::exp((1.0 - theta) * std::log(std::max(1.0, e_target)) +
                 theta * std::log(e_target)));
      rheology.regularisation = std::exp((1.0 - theta) * std::log(eps_easy) +
                                         theta * std::log(eps_target));
    };
    set_initial_guess();
    set_theta(0.0);
    bool ok =
      iterate("continuation theta=0", false, data.max_newton_iterations) ||
      iterate("continuation theta=0 picard", true, data.max_picard_iterations);
    double     theta = 0.0, dtheta = 0.25;
    VectorType last = solution;
    while (ok && theta < 1.0)
      {
        const double next = std::min(1.0, theta + dtheta);
        set_theta(next);
        const std::string stage = "continuation theta=" + fmt(next);
        bool step_ok = iterate(stage, false, data.max_newton_iterations);
        if (!step_ok)
          {
            solution = last;
            step_ok =
              iterate(stage + " picard", true, data.max_picard_iterations);
          }
        if (step_ok)
          {
            theta = next;
            last  = solution;
            dtheta *= 1.5;
            ++report.continuation_steps;
          }
        else
          {
            solution = last;
            dtheta *= 0.5;
            if (dtheta < 1e-3)
              ok = false;
          }
      }
    rheology = target;
    path += " (" + std::to_string(report.continuation_steps - steps_before) +
            " steps)";
    if (!ok)
      path += " failed";
    return ok;
  }

  bool
  Solver::Impl::picard_then_newton(std::string &path)
  {
    path += "picard";
    set_initial_guess();
    const bool ok =
      iterate("picard", true, data.max_picard_iterations) &&
      iterate("newton after picard", false, data.max_newton_iterations);
    if (!ok)
      path += " failed";
    return ok;
  }

  // Mesh sequencing: coarsen back to the coarse mesh (level 0), solve there
  // (the first solve, then continuation and Picard as its fallbacks: cheap on
  // few cells), then refine all cells once, interpolate omega and run Newton
  // from it, level by level up to continuum/refinements. On the finer levels
  // the interpolated solution is already close (in the quadratic range in the
  // tests), so Newton there has no fallback. On failure the mesh is rebuilt at
  // the target level for the strategies after this one.
  bool
  Solver::Impl::mesh_sequencing(std::string &path)
  {
    path += "mesh sequencing";
    const int levels = triangulation.n_global_levels() - 1;
    if (levels <= 0)
      {
        path += " (no coarser mesh) failed";
        return false;
      }
    auto to_level = [&](int level) { // uniform meshes only (sequencing runs
                                     // before the adaptive cycles)
      while (int(triangulation.n_global_levels()) - 1 > level)
        {
          for (const auto &cell : triangulation.active_cell_iterators())
            if (cell->is_locally_owned())
              cell->set_coarsen_flag();
          triangulation.execute_coarsening_and_refinement();
        }
      while (int(triangulation.n_global_levels()) - 1 < level)
        triangulation.refine_global(1);
      setup_system();
    };
    to_level(0);
    set_initial_guess();
    path += " [level 0: ";
    bool ok = first_solve("sequencing level 0", path);
    if (!ok)
      {
        path += " -> ";
        ok = continuation(path);
      }
    if (!ok)
      {
        path += " -> ";
        ok = picard_then_newton(path);
      }
    path += "]";
    int level = 0;
    while (ok && level < levels)
      {
        ++level;
        for (const auto &cell : triangulation.active_cell_iterators())
          if (cell->is_locally_owned())
            cell->set_refine_flag();
        refine_and_transfer();
        const std::string stage  = "sequencing level " + std::to_string(level);
        const int         before = report.newton_iterations;
        ok = iterate(stage, false, data.max_newton_iterations);
        path += " -> level " + std::to_string(level) + " (" +
                std::to_string(report.newton_iterations - before) + " newton" +
                (ok ? ")" : ", stalled)");
      }
    report.sequencing_levels = level + 1;
    if (!ok)
      {
        path += " failed";
        to_level(levels);
        set_initial_guess();
      }
    return ok;
  }

} // namespace shearband::continuum
