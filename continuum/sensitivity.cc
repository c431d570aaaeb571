// The continuum solver inside the flow calibration (DESIGN.md §4, "Calibration
// on the flow"): a warm-started solve for new law parameters, and the
// sensitivities of omega to those parameters from the converged Newton system.
//
// At a solution R(omega(theta); theta) = 0, so J domega/dtheta_k = -dR/dtheta_k
// with J the Newton matrix: one factorisation of J, one back-substitution per
// parameter. For the local laws R_i = int c(q; theta) grad omega . grad phi_i
// with c = 2 r p (r^2 / 4) mu / q, hence
//   dR_i/dtheta_k = int 2 r p (r^2 / 4) (dmu/dtheta_k) / q  grad omega . grad
//   phi_i.
// The Dirichlet values do not depend on theta: the sensitivities vanish there.
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/fe/mapping_q1.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/lac/sparse_direct.h>
#include <deal.II/lac/trilinos_solver.h>

#include <chrono>
#include <cmath>
#include <limits>
#include <optional>

#include "common/errors.h"
#include "continuum/problem.h"

namespace shearband::continuum
{

  void
  Solver::Impl::parameter_residual(law::Parameter k, VectorType &out) const
  {
    FEValues<2>                          fe_values(fe,
                          quadrature,
                          update_gradients | update_quadrature_points |
                            update_JxW_values);
    const unsigned                       n = fe.n_dofs_per_cell();
    Vector<double>                       cell_residual(n);
    std::vector<types::global_dof_index> dofs(n);
    std::vector<Tensor<1, 2>>            gradients(quadrature.size());
    out.reinit(locally_owned_dofs, mpi_communicator);
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        if (!cell->is_locally_owned())
          continue;
        fe_values.reinit(cell);
        fe_values.get_function_gradients(solution, gradients);
        cell_residual = 0;
        for (unsigned q = 0; q < quadrature.size(); ++q)
          {
            const Point<2> &x = fe_values.quadrature_point(q);
            const double    r = x[0], p = data.pressure(x[0], x[1]);
            if (!(p > 0))
              continue; // no stress, no flux (as in assemble)
            const Tensor<1, 2> &g    = gradients[q];
            const double        a    = 0.25 * r * r;
            const double        rate = std::sqrt(
              a * (g * g) + rheology.regularisation * rheology.regularisation);
            const double dmu =
              law::mu_parameter_derivative(rheology.law, k, rate, p);
            const double coefficient = 2.0 * r * p * a * dmu / rate;
            for (unsigned i = 0; i < n; ++i)
              cell_residual(i) += coefficient *
                                  (g * fe_values.shape_grad(i, q)) *
                                  fe_values.JxW(q);
          }
        cell->get_dof_indices(dofs);
        zero_constraints.distribute_local_to_global(cell_residual, dofs, out);
      }
    out.compress(VectorOperation::add);
  }

  // The cells of the points are searched once per mesh (and per point set): the
  // calibration evaluates the same bins after every solve.
  template <typename V>
  std::vector<double>
  Solver::Impl::values_at(const V &v, const std::vector<Point<2>> &points) const
  {
    const MappingQ1<2> mapping;
    if (located_generation != mesh_generation || located_points != points)
      {
        located.clear();
        for (const auto &x : points)
          {
            std::pair<DoFHandler<2>::active_cell_iterator, Point<2>> at{
              dof_handler.end(), Point<2>()};
            try
              {
                at = GridTools::find_active_cell_around_point(mapping,
                                                              dof_handler,
                                                              x);
              }
            catch (const std::exception &)
              {
                at.first = dof_handler.end(); // outside the mesh
              }
            located.push_back(at);
          }
        located_points     = points;
        located_generation = mesh_generation;
      }
    std::vector<double>                  values(points.size(),
                               std::numeric_limits<double>::quiet_NaN());
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    for (std::size_t b = 0; b < points.size(); ++b)
      {
        const auto &[cell, unit] = located[b];
        if (cell == dof_handler.end())
          continue;
        const Point<2> xi = GeometryInfo<2>::project_to_unit_cell(unit);
        cell->get_dof_indices(dofs);
        double value = 0;
        for (unsigned i = 0; i < dofs.size(); ++i)
          value += v[dofs[i]] * fe.shape_value(i, xi);
        values[b] = value;
      }
    return values;
  }

  namespace
  {
    bool
    same_family(const law::Law &a, const law::Law &b)
    {
      return a.index() == b.index();
    }
  } // namespace

  const SolveReport &
  Solver::resolve(const law::Law &law, bool from_scratch)
  {
    Impl &m = *impl_;
    if (!same_family(law, m.rheology.law))
      throw std::logic_error("Solver::resolve: " + law::model_name(law) +
                             " is not the family of the solver's law (" +
                             law::model_name(m.rheology.law) + ")");
    if (mpi_size() > 1)
      throw InputError("", "mpi", "the flow calibration runs on one MPI rank");
    const auto start = std::chrono::steady_clock::now();
    // The state to restore when a warm start fails without the fallbacks
    // (unused with them).
    struct State
    {
      Rheology                             rheology;
      VectorType                           solution;
      Vector<double>                       omega, log_fluidity;
      std::optional<law::NonlocalFluidity> nonlocal;
    };
    std::optional<State> last;
    if (!from_scratch)
      last =
        State{m.rheology, m.solution, m.nl_omega, m.log_fluidity, m.nonlocal};
    m.rheology     = Rheology(law, m.target_regularisation);
    SolveReport &r = m.report;
    r.history.clear();
    r.newton_iterations = r.picard_iterations = r.continuation_steps = 0;
    r.kinsol_iterations = r.sequencing_levels = r.nonlocal_iterations = 0;
    bool        ok                                                    = false;
    const auto *nonlocal = std::get_if<law::NonlocalFluidity>(&law);
    if (nonlocal && m.nonlocal && nonlocal->A > 0)
      {
        m.nonlocal = *nonlocal;
        ok         = m.nonlocal_iterate("warm nonlocal newton",
                                nonlocal->A,
                                4 * m.data.max_newton_iterations,
                                true);
        if (ok)
          {
            VectorType owned = m.owned_vector();
            for (const auto i : m.locally_owned_dofs)
              owned[i] = m.nl_omega[i];
            owned.compress(VectorOperation::insert);
            m.solution = owned;
            r.path     = "warm start: nonlocal newton (" +
                     std::to_string(r.nonlocal_iterations) + ")";
          }
      }
    else if (!nonlocal || nonlocal->A == 0)
      {
        ok = m.iterate("warm newton", false, m.data.max_newton_iterations, 10);
        if (ok)
          r.path =
            "warm start: newton (" + std::to_string(r.newton_iterations) + ")";
      }
    if (!ok && last)
      {
        m.rheology     = last->rheology;
        m.solution     = last->solution;
        m.nl_omega     = last->omega;
        m.log_fluidity = last->log_fluidity;
        m.nonlocal     = last->nonlocal;
        throw RunError("continuum: the warm-started solve for " +
                       law::model_name(law) + " did not converge (" +
                       std::to_string(r.newton_iterations) +
                       " iterations); the last solution is kept");
      }
    if (!ok)
      {
        // From scratch: the first solve and the fallbacks, as for a new solver.
        if (nonlocal && nonlocal->A > 0)
          m.nonlocal = *nonlocal;
        else
          m.nonlocal.reset();
        m.run();
        r.path = "warm start failed -> " + r.path;
      }
    r.converged = true;
    r.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
        .count();
    return r;
  }

  Solver::PointSensitivities
  Solver::sensitivities(const std::vector<law::Parameter> &parameters,
                        const std::vector<double>         &r,
                        const std::vector<double>         &z)
  {
    Impl &m = *impl_;
    if (mpi_size() > 1)
      throw InputError("", "mpi", "the flow calibration runs on one MPI rank");
    if (r.size() != z.size())
      throw std::invalid_argument(
        "Solver::sensitivities: r and z differ in length");
    std::vector<Point<2>> points;
    for (std::size_t b = 0; b < r.size(); ++b)
      points.emplace_back(r[b], z[b]);
    PointSensitivities out;
    out.omega = m.values_at(m.solution, points);
    if (m.nonlocal)
      {
        const unsigned N = m.dof_handler.n_dofs();
        Vector<double> residual;
        m.nonlocal_assemble(m.nl_omega,
                            m.log_fluidity,
                            m.nonlocal->A,
                            residual,
                            &m.nonlocal_jacobian);
        SparseDirectUMFPACK direct;
        direct.initialize(m.nonlocal_jacobian);
        Vector<double> s, s_omega(N);
        for (const law::Parameter k : parameters)
          {
            m.nonlocal_parameter_residual(k, s);
            s *= -1.0;
            direct.solve(s);
            m.nonlocal_constraints.distribute(s);
            for (unsigned i = 0; i < N; ++i)
              s_omega[i] = s[i];
            out.d_omega.push_back(m.values_at(s_omega, points));
          }
        return out;
      }
    VectorType residual;
    m.assemble(m.solution, residual, &m.jacobian, false);
    SolverControl                  control(1, 0);
    TrilinosWrappers::SolverDirect direct(
      control,
      TrilinosWrappers::SolverDirect::AdditionalData(false, "Amesos_Klu"));
    direct.initialize(m.jacobian);
    VectorType rhs, s = m.owned_vector();
    for (const law::Parameter k : parameters)
      {
        m.parameter_residual(k, rhs);
        rhs *= -1.0;
        direct.solve(s, rhs);
        m.zero_constraints.distribute(s);
        out.d_omega.push_back(m.values_at(s, points));
      }
    return out;
  }

} // namespace shearband::continuum
