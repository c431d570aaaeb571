// Internal to continuum/: the deal.II side of Solver (included by
// continuum/*.cc only).
#pragma once

#include <deal.II/base/index_set.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/base/tensor.h>
#include <deal.II/distributed/tria.h>
#include <deal.II/dofs/dof_handler.h>
#include <deal.II/fe/fe_q.h>
#include <deal.II/grid/tria.h>
#include <deal.II/lac/affine_constraints.h>
#include <deal.II/lac/sparse_matrix.h>
#include <deal.II/lac/sparsity_pattern.h>
#include <deal.II/lac/trilinos_sparse_matrix.h>
#include <deal.II/lac/trilinos_vector.h>
#include <deal.II/lac/vector.h>

#include <iomanip>
#include <map>
#include <optional>
#include <sstream>
#include <string>

#include "continuum/continuum.h"

namespace shearband::continuum
{

  using namespace dealii;

  // A number with three significant digits, for the solver's messages.
  inline std::string
  fmt(double x)
  {
    std::ostringstream s;
    s << std::setprecision(3) << x;
    return s.str();
  }

  // The local-law problem runs on a parallel::distributed::Triangulation with
  // Trilinos matrices and vectors on MPI_COMM_WORLD: the same code for one rank
  // (no mpirun) and many. Ghosted vectors (locally relevant dofs) hold iterates
  // that are read on cells; owned (locally owned dofs) vectors hold residuals
  // and updates.
  using VectorType = TrilinosWrappers::MPI::Vector;
  using MatrixType = TrilinosWrappers::SparseMatrix;

  // The law at one point: the regularised rate q, mu(q, p), the flux
  // coefficient c = 2 r p a mu / q (flux = c grad omega) and dc/dq; a = r^2
  // / 4.
  struct PointState
  {
    double a = 0, q = 0, mu = 0, c = 0, dc = 0;
  };

  // The law with the solver's knobs: the strain-rate regularisation eps, the
  // rate exponent (continuation), and the linear start (c = r^3).
  struct Rheology
  {
    Rheology(const law::Law &law, double eps);
    law::Law law;
    double   regularisation;
    bool     linear = false;

    double
    exponent() const; // n of power_law, alpha of stretched_exponential, else 1
    void
    set_exponent(double e);
    PointState
    state(const Tensor<1, 2> &grad_omega, double r, double p) const;
    double
    dissipation_density(const Tensor<1, 2> &grad_omega,
                        double              r,
                        double              p) const; // 2 r p Psi(q)
  };

  struct Solver::Impl
  {
    Impl(const ProblemData &data, const law::Law &law);

    void
    make_mesh();
    void
    read_mesh();
    void
    setup_system();
    void
    make_constraints();
    void
    apply_boundary_values(
      VectorType &w) const; // w ghosted: the Dirichlet values and hanging nodes
    void
    refine_adaptively();
    // w ghosted; residual owned (reinitialised here)
    void
    assemble(const VectorType &w,
             VectorType       &residual,
             MatrixType       *matrix,
             bool              picard) const;
    double
    dissipation(const VectorType &w) const; // summed over the ranks
    bool
    solve_linear(const VectorType &residual,
                 VectorType       &du) const; // J du = -R, du owned
    VectorType
    owned_vector() const;
    // Values and gradients of a ghosted vector at points, on every rank
    // (collective): each rank evaluates the points in its non-artificial cells,
    // then the mean over the ranks that found a point. found[k] = false for a
    // point outside the mesh.
    void
    point_values(const VectorType            &v,
                 const std::vector<Point<2>> &points,
                 std::vector<double>         &values,
                 std::vector<Tensor<1, 2>>   &gradients,
                 std::vector<bool>           &found) const;
    void
    set_initial_guess();
    bool
    iterate(const std::string &stage,
            bool               picard,
            int                max_iterations,
            int                stall_window = 0);
    double
    line_search(const VectorType &du,
                double            slope,
                bool              picard,
                VectorType       &trial) const; // t, 0 = none
    // SUNDIALS KINSOL (line search on |F|) on the same residual and Newton
    // matrix, from the current iterate; true when our own check passes (see
    // nonlinear_solve.cc).
    bool
    kinsol_iterate(const std::string &stage);
    // The strategies of run(): each appends what it did to `path` and returns
    // success.
    bool
    first_solve(const std::string &stage,
                std::string       &path); // kinsol or newton, on this mesh
    bool
    continuation(std::string &path);
    bool
    picard_then_newton(std::string &path);
    bool
    mesh_sequencing(std::string &path);
    // Refines the cells flagged (refine_adaptively: Kelly; mesh sequencing:
    // all) and moves omega to the new mesh by interpolation.
    void
    refine_and_transfer();
    SolveReport
    run();

    // The nonlocal fluidity model (continuum/nonlocal.cc): the log-fluidity u =
    // ln(g [s]) as a second field on the same DoFHandler (same FE_Q space as
    // omega), the coupled residual [R_omega; R_u] of size 2 n_dofs, Newton with
    // a line search on the residual.
    void
    nonlocal_setup();
    void
    nonlocal_initial_guess(); // u from the current (local-limit) omega: g = q /
                              // mu_local
    void
    nonlocal_assemble(const Vector<double> &w,
                      const Vector<double> &u,
                      double                A,
                      Vector<double>       &residual,
                      SparseMatrix<double> *matrix) const;
    bool
    nonlocal_iterate(const std::string &stage,
                     double             A,
                     int                max_iterations,
                     bool               warm = false);
    bool
    nonlocal_solve(); // Newton on the target A; continuation in A when it
                      // stalls
    // Nodal gamma_dot = 1/2 r |grad omega| at the dof support points (cell
    // average).
    Vector<double>
    nodal_strain_rate() const;

    // The flow calibration (continuum/sensitivity.cc, nonlocal.cc):
    // -dR/dtheta_k at the solution (owned; zero on constrained dofs), and
    // values of dof vectors at points whose cells are found once per mesh.
    void
    parameter_residual(law::Parameter k, VectorType &out) const;
    void
    nonlocal_parameter_residual(law::Parameter k, Vector<double> &out) const;
    template <typename V>
    std::vector<double>
    values_at(const V &v, const std::vector<Point<2>> &points) const;

    ProblemData data;
    Rheology    rheology;
    unsigned mesh_generation = 0; // counts setup_system() calls: a cached point
                                  // location is stale after one
    mutable unsigned              located_generation = ~0u;
    mutable std::vector<Point<2>> located_points;
    mutable std::vector<
      std::pair<DoFHandler<2>::active_cell_iterator, Point<2>>>
                                            located;
    double                                  target_regularisation = 0;
    MPI_Comm                                mpi_communicator;
    parallel::distributed::Triangulation<2> triangulation;
    FE_Q<2>                                 fe;
    DoFHandler<2>                           dof_handler;
    QGauss<2>                               quadrature;
    IndexSet locally_owned_dofs, locally_relevant_dofs;
    std::map<types::global_dof_index, double> boundary_values;
    AffineConstraints<double>
      zero_constraints; // hanging nodes + homogeneous Dirichlet (updates)
    AffineConstraints<double>
      boundary_constraints; // hanging nodes + the Dirichlet values (iterates)
    MatrixType  jacobian;
    VectorType  solution; // ghosted
    SolveReport report;

    // The nonlocal model runs on one MPI rank (refused on more), in serial
    // vectors: nl_omega is omega while the coupled Newton runs (copied from and
    // back to solution).
    std::optional<law::NonlocalFluidity>
                   nonlocal; // set (with A > 0) for the nonlocal model
    Vector<double> nl_omega;
    Vector<double> log_fluidity; // u = ln(g [s]) at the dofs
    AffineConstraints<double>
      nonlocal_constraints; // on [omega; u]: Dirichlet + hanging nodes, hanging
                            // nodes
    SparsityPattern      nonlocal_sparsity;
    SparseMatrix<double> nonlocal_jacobian;
  };

} // namespace shearband::continuum
