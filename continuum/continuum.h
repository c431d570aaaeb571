// The continuum solver of DESIGN.md §5: the axisymmetric angular velocity
// omega(r, z) of a ring shear cell for a law mu(gamma_dot, p). Public
// interface, free of deal.II (the deal.II code lives in continuum/*.cc behind a
// pointer), so app/ and the tests include it cheaply.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "calibration/laws.h"
#include "common/fields_file.h"
#include "common/scene.h"

namespace shearband::continuum
{

  // One Newton or Picard iteration, as reported.
  struct IterationRecord
  {
    std::string stage; // "newton", "picard", "continuation theta=..."
    int         iteration   = 0;
    double      residual    = 0; // l2 norm of the residual before the step
    double      step_length = 0; // line-search factor t
    double      update      = 0; // max |t delta omega| / Omega
    // nonlocal model only: l2 norm of the fluidity residual R_u, max |t delta
    // u| (u = ln g)
    double residual_fluidity = 0, update_fluidity = 0;
  };

  struct SolveReport
  {
    bool        converged = false;
    std::string path; // e.g. "newton" or "newton stalled -> continuation (5
                      // steps) -> newton"
    int newton_iterations = 0, picard_iterations = 0, continuation_steps = 0;
    // continuum/nonlinear solver = kinsol: KINSOL's non-linear iterations (its
    // own count; not included in newton_iterations)
    int kinsol_iterations = 0;
    // mesh sequencing: the levels solved on the way to the target mesh (0 = not
    // taken)
    int    sequencing_levels = 0;
    double initial_residual = 0, final_residual = 0, final_update = 0;
    // nonlocal_fluidity: the coupled Newton iterations on [omega; ln g]
    // (included in newton_iterations) and the final l2 norm of the fluidity
    // residual
    int                          nonlocal_iterations     = 0;
    double                       final_residual_fluidity = 0;
    double                       regularisation = 0; // gamma_dot_eps used [1/s]
    unsigned                     n_cells = 0, n_dofs = 0;
    double                       wall_seconds = 0;
    std::vector<IterationRecord> history;
  };

  // The geometry and boundary data the solver needs, from a Scene (or set by
  // hand). Boundary ids (also those a user mesh must carry): 0 = at rest (omega
  // = 0), 1 = rotating (omega = Omega), 2 = traction free.
  struct ProblemData
  {
    GeometryType geometry = GeometryType::split_bottom;
    BottomType   bottom   = BottomType::split;
    double       R_i = 0, R_s = 0, R_o = 0, H = 0;
    double       Omega = 0;                             // rad/s
    std::function<double(double r, double z)> pressure; // Pa, >= 0
    std::string                               pressure_description;
    int                                       degree = 2, refinements = 3;
    // Verification only (manufactured solutions): Dirichlet values on ids 0 and
    // 1 from this function instead of 0 / Omega, and a source f in the weak
    // form int c grad w . grad psi = int f psi.
    std::function<double(double r, double z)> boundary_omega, source;
    // A Gmsh .msh coarse mesh in (r, z) instead of the built-in rectangle
    // (empty = built in): the physical tags of its boundary lines are the
    // boundary ids 0/1/2 above (untagged = 0).
    std::string mesh_file;
    double      coarse_cell_size =
      0; // m; 0 = min(H, R_s - R_i, R_o - R_s) (R_o - R_i for Couette)
    double regularisation = 0; // gamma_dot_eps [1/s]; 0 = 1e-3 Omega
    double tolerance =
      1e-10; // Newton: max |delta omega| / Omega after a full step
    int max_newton_iterations = 30;
    int max_picard_iterations = 300;
    // The first solve on the target law: our Newton or SUNDIALS KINSOL
    // (continuum/nonlinear solver).
    NonlinearSolver nonlinear_solver = NonlinearSolver::newton;
    // Tried in turn when the first solve stalls (continuum/fallback order):
    // "continuation", "sequencing", "picard".
    std::vector<std::string> fallback_order = {"continuation",
                                               "sequencing",
                                               "picard"};
    int                      adaptive_cycles =
      0; // Kelly refinement cycles after the solve on the uniform mesh
    double refine_fraction = 0.3; // fraction of cells refined per cycle
    bool   verbose         = false;
  };

  // From a scene: geometry, Omega = 2 pi f_o, the pressure model and the solver
  // options. Throws InputError for a scene the solver cannot take (box
  // geometry), or for continuum/pressure = dem without a readable, matching
  // fields file (continuum/pressure file, else DIRECTORY/fields.h5).
  ProblemData
  problem_data(const Scene &scene, const std::string &directory = "");

  // p(r, z) from a fields.h5 /fields/pressure (n_z x n_r at bin centres):
  // bilinear between centres, constant beyond the outermost centres, NaN bins
  // (no material) and values below 1e-3 of the largest p count as that floor (p
  // = 0 over whole cells makes the problem singular).
  std::function<double(double r, double z)>
  pressure_from_fields(const FieldsData &fields);

  class Solver
  {
  public:
    Solver(const ProblemData &data, const law::Law &law);
    ~Solver();
    Solver(const Solver &) = delete;
    Solver &
    operator=(const Solver &) = delete;

    // Solves; throws RunError (with the path taken and the last residual) if
    // every strategy fails.
    const SolveReport &
    run();
    const SolveReport &
    report() const;

    // The discrete solution at (r, z) and its strain rate 1/2 r |grad omega|.
    double
    omega(double r, double z) const;
    double
    strain_rate(double r, double z) const;
    // ( int (omega_h - exact)^2 dr dz )^(1/2) over the (r, z) rectangle.
    double
    l2_error(const std::function<double(double r, double z)> &exact) const;

    // The Newton Jacobian against central differences of the residual at the
    // current iterate, in a random direction v (zero on Dirichlet dofs): max_i
    // |J v - FD|_i / max_i |J v|_i.
    double
    jacobian_fd_error(unsigned seed, double relative_step = 1e-6) const;
    // The current iterate: the linear (weighted Laplace) start, or the solution
    // after run(). For nonlocal_fluidity also ln g = ln(q / mu_local) from that
    // omega.
    void
    set_initial_guess();
    // nonlocal_fluidity: the coupled Jacobian d[R_omega; R_u]/d[omega; u]
    // against central differences at the current iterate in a random direction
    // (zero on constrained dofs): max_i |J v - FD|_i / max_i |J v|_i. Throws
    // std::logic_error for a local law.
    double
    nonlocal_jacobian_fd_error(unsigned seed,
                               double   relative_step = 1e-6) const;
    // nonlocal_fluidity: the fluidity g [1/s] at (r, z) (NaN for a local law).
    double
    fluidity(double r, double z) const;

    // The flow calibration's inner loop (continuum/sensitivity.cc; one MPI
    // rank). Solves again for LAW, of the same family, from the current
    // solution (warm start). When that fails: with FROM_SCRATCH, run() from the
    // linear start (throws RunError as run() does); without, the last solution
    // is restored and RunError thrown (a trust-region fit then takes a shorter
    // step, which is far cheaper than the fallbacks).
    const SolveReport &
    resolve(const law::Law &law, bool from_scratch = true);
    // omega at the points (r[b], z[b]) and d omega / d theta_k there for each
    // parameter k, from the Newton system at the solution: J s_k =
    // -dR/dtheta_k, one factorisation of J and one solve per parameter (for
    // nonlocal_fluidity the coupled [omega; ln g] system). A point outside the
    // mesh gives NaN. d_omega[k][b].
    struct PointSensitivities
    {
      std::vector<double>              omega;
      std::vector<std::vector<double>> d_omega;
    };
    PointSensitivities
    sensitivities(const std::vector<law::Parameter> &parameters,
                  const std::vector<double>         &r,
                  const std::vector<double>         &z);

    // Samples omega etc. at the grid points (n_z x n_r, NaN above the fill
    // height).
    FieldsData
    sample(const std::vector<double> &r, const std::vector<double> &z) const;
    // DIR/prediction.vtu and DIR/prediction.pvd (omega, omega/Omega, v_phi,
    // gamma_dot, p, mu, eta).
    void
    write_vtu(const std::string &directory) const;

    struct Impl; // the deal.II side (continuum/problem.h)

  private:
    std::unique_ptr<Impl> impl_;
  };

  // MPI: the solver runs on MPI_COMM_WORLD (one rank without mpirun). MPI is
  // initialised on first use (a Solver, or these functions); main calls
  // finalize_mpi() before it returns (a no-op when MPI was never started). All
  // Solvers must be gone by then.
  void
  ensure_mpi();
  void
  finalize_mpi();
  int
  mpi_rank();
  int
  mpi_size();
  void
  mpi_barrier();

  // The predictions are sampled on shearband::averaging_grid
  // (common/fields_file.h).

  // `shearband predict`: solve, sample on the averaging grid, fit the bands,
  // write DIR/prediction.h5 and DIR/prediction.{vtu,pvd}. Returns the fields
  // written.
  FieldsData
  predict(const Scene       &scene,
          const law::Law    &law,
          const std::string &directory,
          SolveReport       *report = nullptr);

} // namespace shearband::continuum
