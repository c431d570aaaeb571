// The axisymmetric omega(r, z) problem of DESIGN.md §5 in the style of
// deal.II's step-15 (and step-40 for the MPI side: p4est triangulation,
// Trilinos vectors and matrix, owned cells only): a class with make_mesh,
// setup_system, assemble and the linear solve; the Newton loop (or KINSOL) and
// the strategies that run when the first solve stalls (continuation, mesh
// sequencing, Picard) are in nonlinear_solve.cc.
//
// Equations (r, z the meridional coordinates, g = grad omega):
//   gamma_dot   = 1/2 r |g|, regularised  q = sqrt(r^2 |g|^2 / 4 + eps^2)
//   dissipation D[omega] = int 2 r p Psi(q) dr dz,  Psi(q) = int_0^q mu(s, p)
//   ds residual    R_i = dD/domega_i = int c(q) g . grad phi_i,  c = 2 r p
//   (r^2/4) mu(q) / q
//               (for eps = 0: int r^2 mu p g . grad phi_i / |g|, the weak form
//               of §5)
//   Jacobian    J_ij = int c grad phi_j . grad phi_i + c'(q) (r^2/4) / q (g .
//   grad phi_j)(g . grad phi_i)
// D is convex when mu(q) q is non-decreasing in q, so Newton's direction is a
// descent direction of D and the line search is done on D itself (Armijo).
#include <deal.II/base/function.h>
#include <deal.II/base/mpi.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/distributed/grid_refinement.h>
#include <deal.II/distributed/solution_transfer.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/grid/grid_generator.h>
#include <deal.II/grid/grid_in.h>
#include <deal.II/grid/grid_refinement.h>
#include <deal.II/lac/dynamic_sparsity_pattern.h>
#include <deal.II/lac/sparse_direct.h>
#include <deal.II/lac/sparsity_tools.h>
#include <deal.II/lac/trilinos_solver.h>
#include <deal.II/numerics/error_estimator.h>
#include <deal.II/numerics/vector_tools.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>

#include "common/errors.h"
#include "continuum/gmsh_check.h"
#include "continuum/problem.h"

namespace shearband::continuum
{

  namespace
  {

    // Gauss-Legendre nodes on [0, 1] for Psi(q) = q int_0^1 mu(q u^4) 4 u^3 du:
    // the substitution s = q u^4 smooths the s^n behaviour of mu near s = 0.
    const QGauss<1> psi_quadrature(12);

  } // namespace

  // ------------------------------------------------------------------ rheology

  // For nonlocal_fluidity the law evaluated here is its local limit mu = mu_s +
  // b I (the start of the coupled solve, and the whole model when A = 0);
  // continuum/nonlocal.cc adds g.
  Rheology::Rheology(const law::Law &target, double eps)
    : law(target)
    , regularisation(eps)
  {}

  double
  Rheology::exponent() const
  {
    if (const auto *p = std::get_if<law::PowerLaw>(&law))
      return p->n;
    if (const auto *s = std::get_if<law::StretchedExponential>(&law))
      return s->alpha;
    return 1.0;
  }

  void
  Rheology::set_exponent(double e)
  {
    if (auto *p = std::get_if<law::PowerLaw>(&law))
      p->n = e;
    if (auto *s = std::get_if<law::StretchedExponential>(&law))
      s->alpha = e;
  }

  PointState
  Rheology::state(const Tensor<1, 2> &g, double r, double p) const
  {
    PointState s;
    s.a = 0.25 * r * r;
    s.q = std::sqrt(s.a * (g * g) + regularisation * regularisation);
    if (linear)
      { // the weighted Laplacian int r^3 g . grad psi: the start of every solve
        s.c  = r * r * r;
        s.mu = 0;
        return s;
      }
    // The local limit mu_s + b I of the nonlocal model is unbounded at p = 0,
    // but its stress p mu ~ sqrt(p) vanishes there: no flux (mu reported as
    // NaN).
    if (!(p > 0) && std::holds_alternative<law::NonlocalFluidity>(law))
      {
        s.mu = std::numeric_limits<double>::quiet_NaN();
        return s;
      }
    const law::MuValue m = law::evaluate(law, s.q, p);
    s.mu                 = m.mu;
    const double w       = 2.0 * r * p * s.a;
    s.c                  = w * m.mu / s.q;
    s.dc                 = w * (m.dmu_dgamma_dot * s.q - m.mu) / (s.q * s.q);
    return s;
  }

  double
  Rheology::dissipation_density(const Tensor<1, 2> &g, double r, double p) const
  {
    const double a = 0.25 * r * r;
    const double q = std::sqrt(a * (g * g) + regularisation * regularisation);
    if (linear)
      return 0.5 * r * r * r * (g * g);
    if (!(p > 0))
      return 0.0; // 2 r p Psi = 0 at p = 0 (also for the nonlocal model's local
                  // limit)
    double psi = 0.0;
    for (unsigned k = 0; k < psi_quadrature.size(); ++k)
      {
        const double u = psi_quadrature.point(k)[0];
        psi += psi_quadrature.weight(k) *
               law::evaluate(law, q * u * u * u * u, p).mu * 4.0 * u * u * u;
      }
    return 2.0 * r * p * q * psi;
  }

  // ------------------------------------------------------------------ set-up

  Solver::Impl::Impl(const ProblemData &d, const law::Law &law)
    : data(d)
    , rheology(law, 0.0)
    , mpi_communicator((ensure_mpi(), MPI_COMM_WORLD))
    , triangulation(mpi_communicator)
    , fe(d.degree)
    , dof_handler(triangulation)
    , quadrature(d.degree + 2)
  {
    if (!(data.Omega > 0))
      throw InputError("",
                       "drive/rotation rate",
                       "must be > 0 for the continuum solver");
    if (!data.pressure)
      throw InputError("", "continuum/pressure", "no pressure function given");
    target_regularisation =
      data.regularisation > 0 ? data.regularisation : 1e-3 * data.Omega;
    rheology.regularisation = target_regularisation;
    if (const auto *l = std::get_if<law::NonlocalFluidity>(&law))
      if (l->A > 0)
        {
          nonlocal = *l; // A = 0: the local limit, the omega problem alone
          if (Utilities::MPI::n_mpi_processes(mpi_communicator) > 1)
            throw InputError(
              "",
              "model",
              "nonlocal_fluidity runs on one MPI rank only (its coupled [omega; g] "
              "system is serial); run shearband predict without mpirun");
        }
    make_mesh();
    setup_system();
  }

  // The rectangle [R_i, R_o] x [0, H] with a vertex at the split (R_s, 0);
  // cells about square, of coarse size h0, then refined globally. Boundary ids
  // 0/1/2 as in continuum.h.
  void
  Solver::Impl::make_mesh()
  {
    if (!data.mesh_file.empty())
      {
        read_mesh();
        triangulation.refine_global(data.refinements);
        return;
      }
    const bool split = data.geometry == GeometryType::split_bottom;
    double     h0    = data.coarse_cell_size;
    if (!(h0 > 0))
      h0 = split ?
             std::min({data.H, data.R_s - data.R_i, data.R_o - data.R_s}) :
             std::min(data.H, data.R_o - data.R_i);
    auto steps = [h0](double length) {
      const int n = std::max(1, int(std::lround(length / h0)));
      return std::vector<double>(n, length / n);
    };
    std::vector<double> dr =
      split ? steps(data.R_s - data.R_i) : steps(data.R_o - data.R_i);
    if (split)
      {
        const auto outer = steps(data.R_o - data.R_s);
        dr.insert(dr.end(), outer.begin(), outer.end());
      }
    GridGenerator::subdivided_hyper_rectangle(triangulation,
                                              {dr, steps(data.H)},
                                              Point<2>(data.R_i, 0.0),
                                              Point<2>(data.R_o, data.H),
                                              false);
    for (const auto &cell : triangulation.active_cell_iterators())
      for (const auto &face : cell->face_iterators())
        {
          if (!face->at_boundary())
            continue;
          const Point<2>     c   = face->center();
          const double       tol = 1e-9 * (data.R_o - data.R_i);
          types::boundary_id id  = 2;
          if (std::abs(c[0] - data.R_i) < tol)
            id = 0; // inner wall: at rest
          else if (std::abs(c[0] - data.R_o) < tol)
            id = 1; // outer wall: rotating
          else if (std::abs(c[1] - data.H) < tol)
            id = 2; // free surface
          else if (split)
            id = c[0] < data.R_s ? 0 : 1; // the split bottom
          else
            id =
              data.bottom == BottomType::free ? 2 : 0; // Couette: free or rough
          face->set_boundary_id(id);
        }
    triangulation.refine_global(data.refinements);
  }

  // A user mesh: Gmsh .msh (deal.II's GridIn), coordinates (r, z) with r > 0,
  // boundary ids 0/1/2 from the physical tags of the boundary lines.
  void
  Solver::Impl::read_mesh()
  {
    const std::string entry = "continuum/mesh file";
    check_gmsh_file(data.mesh_file,
                    entry); // before GridIn allocates by the file's counts
    std::ifstream in(data.mesh_file);
    if (!in)
      throw InputError(data.mesh_file, entry, "cannot open the mesh file");
    GridIn<2> grid_in;
    grid_in.attach_triangulation(triangulation);
    try
      {
        grid_in.read_msh(in);
      }
    catch (const std::exception &e)
      {
        std::string what = e.what();
        throw InputError(
          data.mesh_file,
          entry,
          "not a readable Gmsh .msh mesh of quadrilaterals: " +
            what.substr(0, std::min<std::size_t>(what.size(), 200)));
      }
    for (const auto &v : triangulation.get_vertices())
      if (!(v[0] > 0))
        throw InputError(data.mesh_file,
                         entry,
                         "a vertex has r = " + fmt(v[0]) +
                           " m: the mesh is in (r, z) with r > 0");
    for (const auto &cell : triangulation.active_cell_iterators())
      for (const auto &face : cell->face_iterators())
        if (face->at_boundary() && face->boundary_id() > 2)
          throw InputError(
            data.mesh_file,
            entry,
            "boundary id " + std::to_string(face->boundary_id()) +
              " is not allowed; physical tags: 0 = at rest, 1 = rotating, 2 = traction free");
  }

  void
  Solver::Impl::setup_system()
  {
    ++mesh_generation;
    dof_handler.distribute_dofs(fe);
    locally_owned_dofs = dof_handler.locally_owned_dofs();
    DoFTools::extract_locally_relevant_dofs(dof_handler, locally_relevant_dofs);
    solution.reinit(locally_owned_dofs,
                    locally_relevant_dofs,
                    mpi_communicator);
    make_constraints();
    DynamicSparsityPattern dsp(locally_relevant_dofs);
    DoFTools::make_sparsity_pattern(dof_handler, dsp, zero_constraints, false);
    SparsityTools::distribute_sparsity_pattern(dsp,
                                               locally_owned_dofs,
                                               mpi_communicator,
                                               locally_relevant_dofs);
    jacobian.reinit(locally_owned_dofs,
                    locally_owned_dofs,
                    dsp,
                    mpi_communicator);
    report.n_cells = triangulation.n_global_active_cells();
    report.n_dofs  = dof_handler.n_dofs();
  }

  // Dirichlet data: omega = 0 on id 0, Omega on id 1. A dof on both (the slit
  // vertex) gets Omega/2, the mean of the jump. The Newton updates use the same
  // dofs with 0.
  void
  Solver::Impl::make_constraints()
  {
    std::map<types::global_dof_index, double> rest, turning;
    VectorTools::interpolate_boundary_values(dof_handler,
                                             0,
                                             Functions::ZeroFunction<2>(),
                                             rest);
    VectorTools::interpolate_boundary_values(
      dof_handler, 1, Functions::ConstantFunction<2>(data.Omega), turning);
    std::map<types::global_dof_index, double> values = rest;
    for (const auto &[dof, v] : turning)
      values[dof] = rest.count(dof) ? 0.5 * data.Omega : v;
    if (data.boundary_omega)
      { // manufactured data
        const ScalarFunctionFromFunctionObject<2> f([this](const Point<2> &x) {
          return data.boundary_omega(x[0], x[1]);
        });
        values.clear();
        VectorTools::interpolate_boundary_values(dof_handler, 0, f, values);
        VectorTools::interpolate_boundary_values(dof_handler, 1, f, values);
      }
    boundary_values = values;
    // Hanging nodes (adaptive meshes) first, then the Dirichlet dofs not
    // already constrained (on each rank its locally relevant dofs: the maps
    // above hold those of its non-artificial cells).
    zero_constraints.clear();
    zero_constraints.reinit(locally_relevant_dofs);
    DoFTools::make_hanging_node_constraints(dof_handler, zero_constraints);
    boundary_constraints.clear();
    boundary_constraints.reinit(locally_relevant_dofs);
    DoFTools::make_hanging_node_constraints(dof_handler, boundary_constraints);
    for (const auto &[dof, v] : values)
      if (!zero_constraints.is_constrained(dof))
        {
          zero_constraints.add_line(dof);
          boundary_constraints.add_line(dof);
          boundary_constraints.set_inhomogeneity(dof, v);
        }
    zero_constraints.close();
    boundary_constraints.close();
  }

  void
  Solver::Impl::apply_boundary_values(VectorType &w) const
  {
    VectorType owned = owned_vector();
    owned            = w;
    boundary_constraints.distribute(owned);
    w = owned;
  }

  VectorType
  Solver::Impl::owned_vector() const
  {
    return VectorType(locally_owned_dofs, mpi_communicator);
  }

  // Kelly's indicator (jumps of grad omega across faces) marks the top refine
  // fraction of cells - around the slit and in the band; omega moves to the new
  // mesh by interpolation.
  void
  Solver::Impl::refine_adaptively()
  {
    Vector<float> indicator(triangulation.n_active_cells());
    KellyErrorEstimator<2>::estimate(
      dof_handler, QGauss<1>(fe.degree + 1), {}, solution, indicator);
    parallel::distributed::GridRefinement::refine_and_coarsen_fixed_number(
      triangulation, indicator, data.refine_fraction, 0.0);
    refine_and_transfer();
  }

  void
  Solver::Impl::refine_and_transfer()
  {
    parallel::distributed::SolutionTransfer<2, VectorType> transfer(
      dof_handler);
    triangulation.prepare_coarsening_and_refinement();
    transfer.prepare_for_coarsening_and_refinement(solution);
    triangulation.execute_coarsening_and_refinement();
    setup_system();
    VectorType owned = owned_vector();
    transfer.interpolate(owned);
    boundary_constraints.distribute(owned);
    solution = owned;
  }

  // ------------------------------------------------------------------ assembly

  // Residual R = dD/domega (zero on Dirichlet dofs) and, if wanted, the
  // Jacobian: the full Newton matrix, or Picard's frozen-coefficient one (the c
  // term only, SPD).
  void
  Solver::Impl::assemble(const VectorType &w,
                         VectorType       &residual,
                         MatrixType       *matrix,
                         bool              picard) const
  {
    FEValues<2>                          fe_values(fe,
                          quadrature,
                          update_values | update_gradients |
                            update_quadrature_points | update_JxW_values);
    const unsigned                       n = fe.n_dofs_per_cell();
    FullMatrix<double>                   cell_matrix(n, n);
    Vector<double>                       cell_residual(n);
    std::vector<types::global_dof_index> dofs(n);
    std::vector<Tensor<1, 2>>            gradients(quadrature.size());
    residual.reinit(locally_owned_dofs, mpi_communicator);
    if (matrix)
      *matrix = 0;

    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        if (!cell->is_locally_owned())
          continue;
        fe_values.reinit(cell);
        fe_values.get_function_gradients(w, gradients);
        cell_matrix   = 0;
        cell_residual = 0;
        for (unsigned k = 0; k < quadrature.size(); ++k)
          {
            const Point<2>     &x = fe_values.quadrature_point(k);
            const Tensor<1, 2> &g = gradients[k];
            const PointState    s =
              rheology.state(g, x[0], data.pressure(x[0], x[1]));
            const double JxW   = fe_values.JxW(k);
            const double cross = picard ? 0.0 : s.dc * s.a / s.q;
            const double f     = data.source && !rheology.linear ?
                                   data.source(x[0], x[1]) :
                                   0.0; // the start: no source
            for (unsigned i = 0; i < n; ++i)
              {
                const Tensor<1, 2> &gi = fe_values.shape_grad(i, k);
                cell_residual(i) +=
                  (s.c * (g * gi) - f * fe_values.shape_value(i, k)) * JxW;
                if (!matrix)
                  continue;
                const double g_gi = g * gi;
                for (unsigned j = 0; j < n; ++j)
                  {
                    const Tensor<1, 2> &gj = fe_values.shape_grad(j, k);
                    cell_matrix(i, j) +=
                      (s.c * (gj * gi) + cross * (g * gj) * g_gi) * JxW;
                  }
              }
          }
        cell->get_dof_indices(dofs);
        if (matrix)
          zero_constraints.distribute_local_to_global(
            cell_matrix, cell_residual, dofs, *matrix, residual);
        else
          zero_constraints.distribute_local_to_global(cell_residual,
                                                      dofs,
                                                      residual);
      }
    residual.compress(VectorOperation::add);
    if (matrix)
      matrix->compress(VectorOperation::add);
  }

  double
  Solver::Impl::dissipation(const VectorType &w) const
  {
    FEValues<2>               fe_values(fe,
                          quadrature,
                          update_values | update_gradients |
                            update_quadrature_points | update_JxW_values);
    std::vector<Tensor<1, 2>> gradients(quadrature.size());
    std::vector<double>       values(quadrature.size());
    double                    D = 0.0;
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        if (!cell->is_locally_owned())
          continue;
        fe_values.reinit(cell);
        fe_values.get_function_gradients(w, gradients);
        if (data.source)
          fe_values.get_function_values(w, values);
        for (unsigned k = 0; k < quadrature.size(); ++k)
          {
            const Point<2> &x    = fe_values.quadrature_point(k);
            const double    work = data.source ?
                                     data.source(x[0], x[1]) * values[k] :
                                     0.0; // the source's power
            D += (rheology.dissipation_density(gradients[k],
                                               x[0],
                                               data.pressure(x[0], x[1])) -
                  work) *
                 fe_values.JxW(k);
          }
      }
    return Utilities::MPI::sum(D, mpi_communicator);
  }

  // J du = -R by a direct solve: Trilinos Amesos (KLU), distributed over the
  // ranks (2D, a few 10^4 dofs at most here; exact to rounding, so one and
  // several ranks agree to rounding).
  bool
  Solver::Impl::solve_linear(const VectorType &residual, VectorType &du) const
  {
    SolverControl                  control(1, 0);
    TrilinosWrappers::SolverDirect direct(
      control,
      TrilinosWrappers::SolverDirect::AdditionalData(false, "Amesos_Klu"));
    VectorType rhs = residual;
    rhs *= -1.0;
    du.reinit(locally_owned_dofs, mpi_communicator);
    try
      {
        direct.solve(jacobian, du, rhs);
      }
    catch (const std::exception &)
      {
        return false; // singular matrix
      }
    zero_constraints.distribute(du);
    return std::isfinite(du.l2_norm());
  }

  // ------------------------------------------------------------------
  // iterations

  // The weighted Laplace problem int r^3 grad omega . grad psi = 0 (the power
  // law with n = 1): linear, one solve; the non-zero start of every non-linear
  // solve.
  void
  Solver::Impl::set_initial_guess()
  {
    VectorType owned = owned_vector();
    boundary_constraints.distribute(owned);
    solution        = owned;
    rheology.linear = true;
    VectorType residual, du;
    assemble(solution, residual, &jacobian, false);
    if (!solve_linear(residual, du))
      throw RunError("continuum: the linear start problem is singular");
    owned += du;
    solution        = owned;
    rheology.linear = false;
  }

  // The first solve on the target law; when it stalls, the strategies of
  // continuum/fallback order in turn (default: continuation, mesh sequencing,
  // Picard).
  SolveReport
  Solver::Impl::run()
  {
    const auto     start  = std::chrono::steady_clock::now();
    const Rheology target = rheology;
    report.history.clear();
    report.newton_iterations    = report.picard_iterations =
      report.continuation_steps = 0;
    report.kinsol_iterations = report.sequencing_levels = 0;
    report.nonlocal_iterations                          = 0;
    report.regularisation                               = target.regularisation;
    set_initial_guess();
    std::string path;
    bool        ok = first_solve("", path);
    for (const std::string &strategy : data.fallback_order)
      {
        if (ok)
          break;
        path += " -> ";
        rheology = target;
        if (strategy == "continuation")
          ok = continuation(path);
        else if (strategy == "sequencing")
          ok = mesh_sequencing(path);
        else if (strategy == "picard")
          ok = picard_then_newton(path);
        else
          throw std::logic_error("continuum: unknown fallback strategy '" +
                                 strategy + "'");
      }
    rheology = target;
    // Adaptive cycles: refine by Kelly and continue Newton from the
    // interpolated solution.
    for (int cycle = 0; ok && cycle < data.adaptive_cycles; ++cycle)
      {
        refine_adaptively();
        const std::string stage = "adaptive cycle " + std::to_string(cycle + 1);
        ok = iterate(stage, false, data.max_newton_iterations) ||
             (iterate(stage + " picard", true, data.max_picard_iterations) &&
              iterate(stage + " newton", false, data.max_newton_iterations));
        path += " -> " + stage + " (" +
                std::to_string(triangulation.n_global_active_cells()) +
                " cells)";
      }
    rheology = target;
    // The nonlocal model: the coupled [omega; g] Newton on the final mesh, from
    // the local limit.
    if (ok && nonlocal)
      {
        report.path = path;
        ok          = nonlocal_solve();
        path        = report.path;
      }
    report.n_cells   = triangulation.n_global_active_cells();
    report.n_dofs    = dof_handler.n_dofs();
    report.path      = path;
    report.converged = ok;
    report.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
        .count();
    if (!ok)
      {
        std::ostringstream s;
        s << "continuum: no convergence (path: " << path << "; last residual "
          << report.final_residual << ", last update " << report.final_update
          << " Omega, tolerance " << data.tolerance
          << "); try more continuum/refinements or a larger continuum/strain rate regularisation";
        throw RunError(s.str());
      }
    return report;
  }

  // ------------------------------------------------------------------ Solver

  Solver::Solver(const ProblemData &data, const law::Law &law)
    : impl_(std::make_unique<Impl>(data, law))
  {}
  Solver::~Solver() = default;

  const SolveReport &
  Solver::run()
  {
    impl_->run();
    return impl_->report;
  }
  const SolveReport &
  Solver::report() const
  {
    return impl_->report;
  }
  void
  Solver::set_initial_guess()
  {
    impl_->set_initial_guess();
    if (impl_->nonlocal)
      impl_->nonlocal_initial_guess();
  }

  double
  Solver::nonlocal_jacobian_fd_error(unsigned seed, double relative_step) const
  {
    Impl &m = *impl_;
    if (!m.nonlocal)
      throw std::logic_error(
        "nonlocal_jacobian_fd_error: the law is not nonlocal_fluidity with A > 0");
    const unsigned                         N = m.dof_handler.n_dofs();
    Vector<double>                         r0, rp, rm, v(2 * N), jv(2 * N);
    std::mt19937                           rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (unsigned i = 0; i < N; ++i)
      v[i]     = u(rng) * m.data.Omega,
      v[N + i] = u(rng); // omega in Omega, u = ln g in 1
    m.nonlocal_constraints.distribute(
      v); // 0 on omega's Dirichlet dofs, hanging nodes consistent
    const double A = m.nonlocal->A;
    m.nonlocal_assemble(
      m.nl_omega, m.log_fluidity, A, r0, &m.nonlocal_jacobian);
    m.nonlocal_jacobian.vmult(jv, v);
    m.nonlocal_constraints.set_zero(jv);
    auto shifted = [&](double h, Vector<double> &R) {
      Vector<double> w = m.nl_omega, lg = m.log_fluidity;
      for (unsigned i = 0; i < N; ++i)
        w[i] += h * v[i], lg[i] += h * v[N + i];
      m.nonlocal_assemble(w, lg, A, R, nullptr);
    };
    shifted(relative_step, rp);
    shifted(-relative_step, rm);
    double max_diff = 0.0;
    for (unsigned i = 0; i < 2 * N; ++i)
      max_diff =
        std::max(max_diff,
                 std::abs(jv[i] - (rp[i] - rm[i]) / (2.0 * relative_step)));
    return max_diff / jv.linfty_norm();
  }

  double
  Solver::jacobian_fd_error(unsigned seed, double relative_step) const
  {
    Impl      &m = *impl_;
    VectorType r0, rp, rm, v = m.owned_vector(), jv = m.owned_vector(),
                           w = m.owned_vector();
    VectorType                             ghosted(m.solution);
    std::mt19937                           rng(seed);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    for (types::global_dof_index i = 0; i < m.dof_handler.n_dofs(); ++i)
      { // the same v on every rank
        const double x = u(rng) * m.data.Omega;
        if (m.locally_owned_dofs.is_element(i))
          v[i] = x;
      }
    v.compress(VectorOperation::insert);
    m.zero_constraints.distribute(v);
    m.assemble(m.solution, r0, &m.jacobian, false);
    m.jacobian.vmult(jv, v);
    m.zero_constraints.set_zero(jv);
    w = m.solution;
    w.add(relative_step, v);
    ghosted = w;
    m.assemble(ghosted, rp, nullptr, false);
    w.add(-2.0 * relative_step, v);
    ghosted = w;
    m.assemble(ghosted, rm, nullptr, false);
    VectorType fd = rp;
    fd.add(-1.0, rm);
    fd *= 1.0 / (2.0 * relative_step);
    fd.add(-1.0, jv);
    return fd.linfty_norm() / jv.linfty_norm();
  }

  // ------------------------------------------------------------------ MPI

  namespace
  {
    // Deleted by finalize_mpi() (main), not by a static destructor:
    // MPI_InitFinalize's destructor releases deal.II's static vector pools,
    // which may be gone at static destruction (a crash at exit, measured).
    Utilities::MPI::MPI_InitFinalize *mpi_session = nullptr;
  } // namespace

  // MPI (with p4est and Trilinos) is initialised when the first solver is made:
  // the other commands do not pay for it (an OpenMPI singleton takes 0.3-1 s to
  // start here). Under mpirun every rank gets here in the same order.
  void
  ensure_mpi()
  {
    int initialised = 0;
    MPI_Initialized(&initialised);
    if (initialised)
      return;
    // A singleton (no mpirun) that never spawns: its start-up is about half as
    // long.
    setenv("OMPI_MCA_ess_singleton_isolated", "1", 0);
    static int    argc           = 1;
    static char   name[]         = "shearband";
    static char  *argv_storage[] = {name, nullptr};
    static char **argv           = argv_storage;
    mpi_session = new Utilities::MPI::MPI_InitFinalize(argc, argv, 1);
  }

  void
  finalize_mpi()
  {
    delete mpi_session;
    mpi_session = nullptr;
  }

  int
  mpi_rank()
  {
    ensure_mpi();
    return int(Utilities::MPI::this_mpi_process(MPI_COMM_WORLD));
  }

  int
  mpi_size()
  {
    ensure_mpi();
    return int(Utilities::MPI::n_mpi_processes(MPI_COMM_WORLD));
  }

  void
  mpi_barrier()
  {
    ensure_mpi();
    MPI_Barrier(MPI_COMM_WORLD);
  }

} // namespace shearband::continuum
