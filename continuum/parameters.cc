#include "continuum/parameters.h"

#include <algorithm>

namespace shearband::continuum
{
  namespace
  {

    const char *const strategies[] = {"continuation", "sequencing", "picard"};

    // continuum/fallback order: a comma-separated list of continuation,
    // sequencing, picard, the strategies tried in turn when the first solve
    // stalls.
    Parameter
    fallback_order()
    {
      Parameter p{
        "continuum/fallback order",
        "a comma-separated list of continuation, sequencing, picard (each at most once), or empty",
        "Strategies tried in turn when the first solve (continuum/nonlinear solver) stalls: "
        "continuation (in the rate exponent and the strain-rate regularisation), sequencing "
        "(mesh sequencing: solve on the coarse mesh, then Newton on each finer level from the "
        "interpolated solution) and picard (Picard from the linear start, then Newton); empty = "
        "none, a stall is an error [-]"};
      p.match = [](const std::string &v) {
        const auto names = list_elements(v);
        return names.size() <= 3 &&
               std::all_of(names.begin(), names.end(), [](const auto &n) {
                 return std::find(std::begin(strategies),
                                  std::end(strategies),
                                  n) != std::end(strategies);
               });
      };
      p.get = [](const Scene &s) { return s.continuum.fallback_order; };
      p.set = [](Scene &s, const std::string &v) {
        s.continuum.fallback_order = trimmed(v);
      };
      return p;
    }

    void
    declare_entries(ParameterTable &t)
    {
      t.add(integer("continuum/degree",
                    SCENE_FIELD(continuum.degree),
                    1,
                    8,
                    "Polynomial degree of the finite elements [-]"));
      t.add(integer("continuum/refinements",
                    SCENE_FIELD(continuum.refinements),
                    0,
                    15,
                    "Global refinements of the coarse mesh [-]"));
      t.add(integer(
        "continuum/convergence refinements",
        SCENE_FIELD(continuum.convergence_refinements),
        0,
        8,
        "shearband run: the cost-against-error study solves the best law on 1..this many "
        "refinements with Q1 and Q2 (a degree's sequence stops after a solve of more than "
        "5 s); 0 = no study [-]"));
      t.add(selection<PressureModel>(
        "continuum/pressure",
        SCENE_FIELD(continuum.pressure),
        {{"lithostatic", PressureModel::lithostatic},
         {"dem", PressureModel::dem},
         {"constant", PressureModel::constant}},
        "Pressure field: lithostatic (rho_b g (H - z)), dem (the DEM's p(r, z)) or constant "
        "(continuum/constant pressure) [-]"));
      t.add(real("continuum/constant pressure",
                 SCENE_FIELD(continuum.constant_pressure),
                 positive(),
                 "Pressure when continuum/pressure = constant [Pa]"));
      t.add(real(
        "continuum/bulk density",
        SCENE_FIELD(continuum.bulk_density),
        non_negative(),
        "Bulk density rho_b of the lithostatic pressure; 0 = from the DEM fields, "
        "or volume fraction times particles/density [kg/m^3]"));
      t.add(real(
        "continuum/strain rate regularisation",
        SCENE_FIELD(continuum.regularisation),
        non_negative(),
        "Regularisation gamma_dot_eps of the strain rate, gamma_dot = sqrt((r |grad "
        "omega| / 2)^2 + gamma_dot_eps^2) (the rate-independent limit needs it); 0 = "
        "1e-3 Omega [1/s]"));
      t.add(real(
        "continuum/tolerance",
        SCENE_FIELD(continuum.tolerance),
        open_closed(0, 1e-2),
        "Newton converges when a full step changes omega by less than this times "
        "Omega [-]"));
      t.add(integer(
        "continuum/max newton iterations",
        SCENE_FIELD(continuum.max_newton_iterations),
        1,
        1000,
        "Newton iterations per solve before continuation (in the rate exponent "
        "and the regularisation) and Picard take over [-]"));
      t.add(real(
        "continuum/coarse cell size",
        SCENE_FIELD(continuum.coarse_cell_size),
        non_negative(),
        "Size of the coarse mesh cells before continuum/refinements; 0 = min(H, "
        "R_s - R_i, R_o - R_s) (R_o - R_i for couette) [m]"));
      t.add(integer(
        "continuum/adaptive cycles",
        SCENE_FIELD(continuum.adaptive_cycles),
        0,
        20,
        "Adaptive refinement cycles (Kelly indicator: around the slit and the "
        "band) after the solve on the uniformly refined mesh; 0 = uniform only [-]"));
      t.add(real("continuum/refine fraction",
                 SCENE_FIELD(continuum.refine_fraction),
                 open_closed(0, 1),
                 "Fraction of the cells refined in each adaptive cycle [-]"));
      t.add(text(
        "continuum/mesh file",
        SCENE_FIELD(continuum.mesh_file),
        "Gmsh .msh coarse mesh of quadrilaterals in (r, z) for other geometries; the "
        "physical tags of its boundary lines are the boundary ids: 0 = at rest "
        "(omega = 0), 1 = rotating (omega = Omega), 2 = traction free (untagged = 0); "
        "empty = the built-in rectangle of the geometry [path]",
        TextKind::file));
      t.add(text(
        "continuum/pressure file",
        SCENE_FIELD(continuum.pressure_file),
        "fields.h5 whose /fields/pressure is used when continuum/pressure = dem "
        "(bilinear between bin centres); empty = fields.h5 in the output directory "
        "[path]",
        TextKind::text));
      t.add(selection<NonlinearSolver>(
        "continuum/nonlinear solver",
        SCENE_FIELD(continuum.nonlinear_solver),
        {{"newton", NonlinearSolver::newton},
         {"kinsol", NonlinearSolver::kinsol}},
        "First solve of the local-law problem: newton (ours: direct solve, Armijo line search "
        "on the dissipation) or kinsol (SUNDIALS KINSOL with its line search on |F|, on the same "
        "residual and Newton matrix; its result is accepted only when our own check passes: the "
        "Newton correction at it is below continuum/tolerance x Omega; otherwise the fallbacks "
        "run) [-]"));
      t.add(fallback_order());
    }

    // Each fallback strategy at most once (the pattern checks the names).
    void
    check_fallback_order(const Scene &s, const CheckFailure &fail)
    {
      std::vector<std::string> seen;
      for (const auto &name : list_elements(s.continuum.fallback_order))
        {
          if (std::find(seen.begin(), seen.end(), name) != seen.end())
            fail(
              "continuum/fallback order",
              quoted_value(s.continuum.fallback_order) + " is not allowed: '" +
                name +
                "' appears twice; each of continuation, sequencing, picard at most once");
          seen.push_back(name);
        }
    }

  } // namespace

  void
  declare_parameters(ParameterTable &t)
  {
    declare_entries(t);
    t.add_check(check_fallback_order);
  }

} // namespace shearband::continuum
