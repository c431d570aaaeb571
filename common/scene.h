// The scene: every parameter of a run as a plain value type.
// Filled by common/parameters.cc from a scene file, with the entries each
// module declares (MODULE/parameters.cc); every stage reads this struct.
#pragma once

#include <cstdint>
#include <string>

namespace shearband
{

  enum class GeometryType
  {
    split_bottom,
    couette,
    box
  };
  enum class BottomType
  {
    split,
    rough,
    free
  };
  // How the DEM's threads share the rows: fixed (a split by counted work; runs
  // with the same thread count are bitwise identical) or adaptive (the split
  // follows the threads' measured speed; the same to round-off only).
  enum class LoadBalance
  {
    fixed,
    adaptive
  };

  enum class AveragingKernel
  {
    bins,
    gaussian
  };
  enum class PressureModel
  {
    lithostatic,
    dem,
    constant
  };
  enum class NonlinearSolver
  {
    newton,
    kinsol
  };

  struct GeometryConfig
  {
    GeometryType type         = GeometryType::split_bottom;
    double       inner_radius = 0.0147;          // m
    double       split_radius = 0.085;           // m
    double       outer_radius = 0.110;           // m
    double       fill_height  = 0.036;           // m
    double       sector_angle = 90.0;            // degrees
    double       box_lx = 0.044, box_ly = 0.044; // m
    BottomType   bottom = BottomType::split;
    double       wall_coverage =
      0.55; // area fraction of walls covered by glued particles
  };

  struct ParticleConfig
  {
    std::int64_t number = 0; // mobile particles; 0 = derive from fill height
    double       mean_radius = 1.1e-3;  // m
    double       radius_min  = 0.78e-3; // m
    double       radius_max  = 1.56e-3; // m
    double       density     = 2000.0;  // kg/m^3
    std::string  initial_file; // LAMMPS text dump; empty = generate and settle
    double       settle_energy_fraction =
      1e-4;                       // stop settling when E_kin/N < this * m g d
    double settle_max_time = 5.0; // s
  };

  struct ContactConfig
  {
    double normal_stiffness     = 100.0; // N/m
    double normal_damping       = 2e-3;  // kg/s
    double friction             = 0.0;
    double tangential_stiffness = 0.0;    // N/m; 0 = 2/7 k_n
    double tangential_damping   = 0.5e-3; // kg/s
  };

  struct DriveConfig
  {
    double rotation_rate = 0.01; // f_o in 1/s; Omega = 2 pi f_o
  };

  struct DemConfig
  {
    double time_step = 0.0;  // s; 0 = t_c/50
    double end_time  = 1.0;  // s (shearing time after preparation)
    double gravity   = 9.81; // m/s^2, along -z
    double checkpoint_interval =
      1.0; // s of simulated time; 0 = only at the end
    double        snapshot_interval = 0.0; // s; 0 = none
    double        vtu_interval      = 0.0; // s; 0 = none
    std::uint64_t seed              = 1;
    int           threads           = 1;
    double        skin              = 0.0; // m; 0 = 0.1 d_mean
    double        overlap_limit =
      0.05; // fraction of the smaller radius that stops the run
    int sort_interval = 1000; // steps between re-sorting particles by cell
    LoadBalance load_balance = LoadBalance::fixed;
    double progress_interval = 5.0; // s of wall time between progress lines
  };

  struct AveragingConfig
  {
    bool            enabled    = true;
    double          start_time = 0.0;
    AveragingKernel kernel     = AveragingKernel::bins;
    double          dr = 0.0025, dz = 0.0028, width = 1.1e-3;
    double sample_interval = 0.02; // s between samples taken while the DEM runs
    double block_interval =
      0.25; // s of samples per block (standard errors from block means)
    double window_interval =
      0.0; // s; > 0: also fields per time window from the shear start
  };

  struct ContinuumConfig
  {
    int degree      = 2;
    int refinements = 3;
    int convergence_refinements =
      4; // shearband run: meshes 1..this for Q1 and Q2 (0 = no study)
    PressureModel pressure          = PressureModel::lithostatic;
    double        constant_pressure = 100.0;
    double        bulk_density = 0.0; // 0 = from the DEM fields or phi*rho_p
    double        regularisation =
      0.0; // strain-rate regularisation gamma_dot_eps [1/s]; 0 = 1e-3 Omega
    double tolerance =
      1e-10; // Newton: max |delta omega| / Omega after a full step
    int max_newton_iterations =
      30; // per Newton solve, before continuation takes over
    double coarse_cell_size = 0.0; // m; 0 = min(H, R_s - R_i, R_o - R_s)
    int adaptive_cycles = 0; // Kelly refinement cycles after the uniform solve
    double refine_fraction = 0.3; // fraction of the cells refined per cycle
    std::string
      mesh_file; // Gmsh .msh in (r, z); empty = the built-in rectangle
    std::string pressure_file; // fields.h5 for pressure = dem; empty = <output
                               // dir>/fields.h5
    NonlinearSolver nonlinear_solver =
      NonlinearSolver::newton; // the first solve on the target law
    // What runs, in this order, when the first solve stalls: "continuation",
    // "sequencing" (mesh sequencing), "picard", comma-separated, each at most
    // once.
    std::string fallback_order = "continuation, sequencing, picard";
  };

  // Which averaged bins the calibration uses (see calibration/selection.h).
  struct CalibrationConfig
  {
    double wall_distance =
      2.0; // mean particle diameters from the inner and outer walls
    double surface_distance =
      2.0; // mean particle diameters below the fill height
    double min_samples      = 20;  // particle-samples per bin
    double flowing_fraction = 0.1; // rate_independent: bins above this fraction
                                   // of the band's strain rate
    double flow_stderr_floor =
      0.01; // flow calibration: smallest standard error of omega/Omega per bin
    int flow_max_iterations =
      200; // flow calibration: Levenberg-Marquardt iterations per family
  };

  struct Scene
  {
    std::string       name; // file stem
    std::string       file; // path as given
    std::string       text; // the full parameter file text after overrides
    GeometryConfig    geometry;
    ParticleConfig    particles;
    ContactConfig     contact;
    DriveConfig       drive;
    DemConfig         dem;
    AveragingConfig   averaging;
    ContinuumConfig   continuum;
    CalibrationConfig calibration;
    std::string       output_directory; // empty = runs/<name>
    std::string size_study_sectors; // "30, 45": shearband run's DEM size study
                                    // (degrees); empty = none
  };

} // namespace shearband
