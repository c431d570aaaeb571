// From a scene to the problem data, and from the solution to prediction.h5 and
// VTU: point evaluation, the L2 error, sampling on the averaging grid, the band
// fit.
#include <deal.II/base/mpi.h>
#include <deal.II/base/quadrature_lib.h>
#include <deal.II/dofs/dof_tools.h>
#include <deal.II/fe/fe_values.h>
#include <deal.II/fe/mapping_q1.h>
#include <deal.II/grid/grid_tools.h>
#include <deal.II/numerics/data_out.h>
#include <deal.II/numerics/data_postprocessor.h>
#include <deal.II/numerics/fe_field_function.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <limits>
#include <map>
#include <memory>
#include <sstream>

#include "common/errors.h"
#include "continuum/problem.h"

namespace shearband::continuum
{

  namespace
  {
    constexpr double pi = 3.14159265358979323846;
    std::string
    number(double x)
    {
      std::ostringstream s;
      s << std::setprecision(6) << x;
      return s.str();
    }
  } // namespace

  std::function<double(double, double)>
  pressure_from_fields(const FieldsData &f)
  {
    if (!f.fields.count("pressure") || f.r.empty() || f.z.empty())
      throw InputError("",
                       "continuum/pressure file",
                       "the fields file has no /fields/pressure");
    // A floor of 1e-3 of the largest p for NaN bins (no material: the DEM's
    // surface lies below the nominal fill height) and for p below it: with p =
    // 0 over whole cells the torque balance has no stress there and the Newton
    // matrix is singular (every strategy failed on the quick scene at H = 24
    // mm; issue #16). At 1e-3 p_max that layer still flows freely.
    std::vector<double> p     = f.fields.at("pressure");
    double              p_max = 0;
    for (const double v : p)
      if (std::isfinite(v))
        p_max = std::max(p_max, v);
    const double floor = 1e-3 * p_max;
    for (double &v : p)
      v = std::isfinite(v) ? std::max(floor, v) : floor;
    const std::vector<double> r = f.r, z = f.z;
    // index k and weight t of x between centres c[k] and c[k+1], clamped at
    // both ends
    auto locate =
      [](const std::vector<double> &c, double x, std::size_t &k, double &t) {
        if (c.size() == 1 || x <= c.front())
          {
            k = 0;
            t = 0;
            return;
          }
        if (x >= c.back())
          {
            k = c.size() - 2;
            t = 1;
            return;
          }
        k = std::upper_bound(c.begin(), c.end(), x) - c.begin() - 1;
        t = (x - c[k]) / (c[k + 1] - c[k]);
      };
    return [p, r, z, locate](double x, double y) {
      std::size_t i, j;
      double      s, t;
      locate(r, x, i, s);
      locate(z, y, j, t);
      const std::size_t n  = r.size();
      const std::size_t i1 = std::min(i + 1, n - 1),
                        j1 = std::min(j + 1, z.size() - 1);
      return (1 - t) * ((1 - s) * p[j * n + i] + s * p[j * n + i1]) +
             t * ((1 - s) * p[j1 * n + i] + s * p[j1 * n + i1]);
    };
  }

  namespace
  {
    // The DEM fields the continuum may use: continuum/pressure file, else
    // DIRECTORY/fields.h5.
    std::string
    fields_file(const Scene &scene, const std::string &directory)
    {
      return !scene.continuum.pressure_file.empty() ?
               scene.continuum.pressure_file :
               (std::filesystem::path(directory) / "fields.h5").string();
    }
  } // namespace

  ProblemData
  problem_data(const Scene &scene, const std::string &directory)
  {
    const auto &g = scene.geometry;
    ProblemData d;
    if (g.type == GeometryType::box)
      throw InputError(
        scene.file,
        "geometry/type",
        "box is not a ring cell: the continuum solver takes split_bottom or couette");
    d.geometry              = g.type;
    d.bottom                = g.bottom;
    d.R_i                   = g.inner_radius;
    d.R_s                   = g.split_radius;
    d.R_o                   = g.outer_radius;
    d.H                     = g.fill_height;
    d.Omega                 = 2 * pi * scene.drive.rotation_rate;
    d.degree                = scene.continuum.degree;
    d.refinements           = scene.continuum.refinements;
    d.regularisation        = scene.continuum.regularisation;
    d.tolerance             = scene.continuum.tolerance;
    d.max_newton_iterations = scene.continuum.max_newton_iterations;
    d.coarse_cell_size      = scene.continuum.coarse_cell_size;
    d.mesh_file             = scene.continuum.mesh_file;
    d.adaptive_cycles       = scene.continuum.adaptive_cycles;
    d.refine_fraction       = scene.continuum.refine_fraction;
    d.nonlinear_solver      = scene.continuum.nonlinear_solver;
    d.fallback_order.clear();
    {
      std::istringstream list(scene.continuum.fallback_order);
      std::string        item;
      while (std::getline(list, item, ','))
        {
          const auto first = item.find_first_not_of(" \t"),
                     last  = item.find_last_not_of(" \t");
          if (first != std::string::npos)
            d.fallback_order.push_back(item.substr(first, last - first + 1));
        }
    }
    switch (scene.continuum.pressure)
      {
        case PressureModel::constant:
          {
            const double p         = scene.continuum.constant_pressure;
            d.pressure             = [p](double, double) { return p; };
            d.pressure_description = "constant " + number(p) + " Pa";
            break;
          }
        case PressureModel::lithostatic:
          {
            // rho_b: continuum/bulk density; else the mean DEM density below
            // 0.8 H (away from the dilated surface) of the fields file, if
            // there is one; else 0.6 particles/density.
            double      rho_b  = scene.continuum.bulk_density;
            std::string source = "continuum/bulk density";
            if (!(rho_b > 0))
              {
                const std::string file = fields_file(scene, directory);
                if (std::filesystem::exists(file))
                  {
                    FieldsData f;
                    try
                      {
                        f = read_fields(file);
                      }
                    catch (const std::exception &e)
                      {
                        throw InputError(
                          file,
                          "continuum/bulk density",
                          std::string(
                            "is 0 (take it from the DEM fields), but the fields file cannot be read: ") +
                            e.what());
                      }
                    double sum = 0;
                    int    n   = 0;
                    if (f.fields.count("density"))
                      for (std::size_t iz = 0; iz < f.n_z(); ++iz)
                        for (std::size_t ir = 0; ir < f.n_r(); ++ir)
                          {
                            const double v = f.at("density", iz, ir);
                            if (f.z[iz] < 0.8 * f.H && std::isfinite(v) &&
                                v > 0)
                              sum += v, ++n;
                          }
                    if (n > 0)
                      {
                        rho_b  = sum / n;
                        source = "mean DEM density below 0.8 H in " + file;
                      }
                  }
              }
            if (!(rho_b > 0))
              {
                rho_b  = 0.6 * scene.particles.density;
                source = "0.6 particles/density";
              }
            const double weight = rho_b * scene.dem.gravity, H = g.fill_height;
            d.pressure = [weight, H](double, double z) {
              return weight * std::max(0.0, H - z);
            };
            d.pressure_description =
              "lithostatic rho_b g (H - z), rho_b = " + number(rho_b) +
              " kg/m^3 (" + source + ")";
            break;
          }
        case PressureModel::dem:
          {
            const std::string file = fields_file(scene, directory);
            if (!std::filesystem::exists(file))
              throw InputError(
                scene.file,
                "continuum/pressure file",
                "'" + file +
                  "' does not exist (continuum/pressure = dem needs a fields.h5 with "
                  "/fields/pressure)");
            FieldsData fields;
            try
              {
                fields = read_fields(file);
              }
            catch (const std::exception &e)
              {
                throw InputError(file,
                                 "continuum/pressure file",
                                 std::string("cannot be read as fields.h5: ") +
                                   e.what());
              }
            const double tol = 1e-6;
            if (std::abs(fields.R_i - d.R_i) > tol ||
                std::abs(fields.R_o - d.R_o) > tol ||
                std::abs(fields.H - d.H) > tol)
              throw InputError(file,
                               "continuum/pressure file",
                               "its cell (R_i, R_o, H) = (" +
                                 number(fields.R_i) + ", " +
                                 number(fields.R_o) + ", " + number(fields.H) +
                                 ") m differs from the scene's");
            try
              {
                d.pressure = pressure_from_fields(fields);
              }
            catch (const InputError &)
              {
                throw InputError(file,
                                 "continuum/pressure file",
                                 "the fields file has no /fields/pressure");
              }
            d.pressure_description = "DEM pressure from " + file;
            break;
          }
      }
    return d;
  }


  // ------------------------------------------------------------------ point
  // values

  void
  Solver::Impl::point_values(const VectorType            &v,
                             const std::vector<Point<2>> &points,
                             std::vector<double>         &values,
                             std::vector<Tensor<1, 2>>   &gradients,
                             std::vector<bool>           &found) const
  {
    const std::size_t n = points.size();
    // per point: value, d/dr, d/dz, count (summed over the ranks)
    std::vector<double> local(4 * n, 0.0), global(4 * n, 0.0);
    const MappingQ1<2>  mapping;
    for (std::size_t k = 0; k < n; ++k)
      {
        std::pair<DoFHandler<2>::active_cell_iterator, Point<2>> at;
        try
          {
            at = GridTools::find_active_cell_around_point(mapping,
                                                          dof_handler,
                                                          points[k]);
          }
        catch (const std::exception &)
          {
            continue; // outside the mesh, or in this rank's artificial part
          }
        if (at.first == dof_handler.end() || at.first->is_artificial())
          continue;
        const Quadrature<2> q(GeometryInfo<2>::project_to_unit_cell(at.second));
        FEValues<2> fe_values(mapping, fe, q, update_values | update_gradients);
        fe_values.reinit(at.first);
        std::vector<double>       value(1);
        std::vector<Tensor<1, 2>> gradient(1);
        fe_values.get_function_values(v, value);
        fe_values.get_function_gradients(v, gradient);
        local[4 * k]     = value[0];
        local[4 * k + 1] = gradient[0][0];
        local[4 * k + 2] = gradient[0][1];
        local[4 * k + 3] = 1;
      }
    MPI_Allreduce(local.data(),
                  global.data(),
                  int(4 * n),
                  MPI_DOUBLE,
                  MPI_SUM,
                  mpi_communicator);
    values.assign(n, std::numeric_limits<double>::quiet_NaN());
    gradients.assign(n, Tensor<1, 2>());
    found.assign(n, false);
    for (std::size_t k = 0; k < n; ++k)
      {
        const double c = global[4 * k + 3];
        if (!(c > 0))
          continue;
        found[k]        = true;
        values[k]       = global[4 * k] / c;
        gradients[k][0] = global[4 * k + 1] / c;
        gradients[k][1] = global[4 * k + 2] / c;
      }
  }

  double
  Solver::omega(double r, double z) const
  {
    std::vector<double>       v;
    std::vector<Tensor<1, 2>> g;
    std::vector<bool>         found;
    impl_->point_values(impl_->solution, {Point<2>(r, z)}, v, g, found);
    return v[0];
  }

  double
  Solver::strain_rate(double r, double z) const
  {
    std::vector<double>       v;
    std::vector<Tensor<1, 2>> g;
    std::vector<bool>         found;
    impl_->point_values(impl_->solution, {Point<2>(r, z)}, v, g, found);
    return 0.5 * r * g[0].norm();
  }

  double
  Solver::fluidity(double r, double z) const
  {
    if (!impl_->nonlocal)
      return std::numeric_limits<double>::quiet_NaN();
    Functions::FEFieldFunction<2> f(impl_->dof_handler,
                                    impl_->log_fluidity); // one rank
    return std::exp(f.value(Point<2>(r, z)));
  }

  double
  Solver::l2_error(const std::function<double(double, double)> &exact) const
  {
    const Impl     &m = *impl_;
    const QGauss<2> q(m.fe.degree + 3);
    FEValues<2>     fe_values(
      m.fe, q, update_values | update_quadrature_points | update_JxW_values);
    std::vector<double> values(q.size());
    double              sum = 0.0;
    for (const auto &cell : m.dof_handler.active_cell_iterators())
      {
        if (!cell->is_locally_owned())
          continue;
        fe_values.reinit(cell);
        fe_values.get_function_values(m.solution, values);
        for (unsigned k = 0; k < q.size(); ++k)
          {
            const Point<2> &x = fe_values.quadrature_point(k);
            const double    e = values[k] - exact(x[0], x[1]);
            sum += e * e * fe_values.JxW(k);
          }
      }
    return std::sqrt(Utilities::MPI::sum(sum, m.mpi_communicator));
  }

  // ------------------------------------------------------------------ sampling

  // Collective: every rank gets the same fields (point_values reduces over the
  // ranks).
  FieldsData
  Solver::sample(const std::vector<double> &r,
                 const std::vector<double> &z) const
  {
    const Impl &m = *impl_;
    FieldsData  d;
    d.r = r;
    d.z = z;
    for (const char *name : {"omega",
                             "omega_over_Omega",
                             "v_phi",
                             "strain_rate",
                             "pressure",
                             "mu",
                             "viscosity"})
      d.add(name);
    if (m.nonlocal)
      d.add("fluidity");
    std::vector<Point<2>>                            points;
    std::vector<std::pair<std::size_t, std::size_t>> where;
    for (std::size_t iz = 0; iz < z.size(); ++iz)
      for (std::size_t ir = 0; ir < r.size(); ++ir)
        {
          const double rr = r[ir], zz = z[iz];
          if (zz > m.data.H || rr < m.data.R_i || rr > m.data.R_o || zz < 0)
            continue; // no material: NaN
          points.emplace_back(rr, zz);
          where.emplace_back(iz, ir);
        }
    std::vector<double>       values, log_g;
    std::vector<Tensor<1, 2>> gradients, unused;
    std::vector<bool>         found;
    m.point_values(m.solution, points, values, gradients, found);
    if (m.nonlocal)
      { // one rank: u = ln g in a serial vector
        Functions::FEFieldFunction<2> lg(m.dof_handler, m.log_fluidity);
        for (const auto &x : points)
          log_g.push_back(lg.value(x));
      }
    for (std::size_t k = 0; k < points.size(); ++k)
      {
        if (!found[k])
          continue;
        const auto [iz, ir]   = where[k];
        const double       rr = points[k][0], zz = points[k][1];
        const double       w  = values[k];
        const Tensor<1, 2> g  = gradients[k];
        const double       p  = m.data.pressure(rr, zz);
        d.at("omega", iz, ir) = w;
        if (m.nonlocal)
          { // mu = gamma_dot / g, eta = tau / gamma_dot = p / g
            const double fl           = std::exp(log_g[k]);
            d.at("fluidity", iz, ir)  = fl;
            d.at("mu", iz, ir)        = 0.5 * rr * g.norm() / fl;
            d.at("viscosity", iz, ir) = p / fl;
          }
        else
          {
            const PointState s = m.rheology.state(g, rr, p);
            d.at("mu", iz, ir) = s.mu;
            d.at("viscosity", iz, ir) =
              s.mu * p / s.q; // eta = tau / gamma_dot_eps [Pa s]
          }
        d.at("omega_over_Omega", iz, ir) = w / m.data.Omega;
        d.at("v_phi", iz, ir)            = rr * w;
        d.at("strain_rate", iz, ir)      = 0.5 * rr * g.norm();
        d.at("pressure", iz, ir)         = p;
      }
    d.R_i   = m.data.R_i;
    d.R_s   = m.data.R_s;
    d.R_o   = m.data.R_o;
    d.H     = m.data.H;
    d.Omega = m.data.Omega;
    d.geometry =
      m.data.geometry == GeometryType::couette ? "couette" : "split_bottom";
    d.coordinates = "rz";
    return d;
  }

  Vector<double>
  Solver::Impl::nodal_strain_rate() const
  {
    const Quadrature<2>                  support(fe.get_unit_support_points());
    FEValues<2>                          fe_values(fe,
                          support,
                          update_gradients | update_quadrature_points);
    std::vector<Tensor<1, 2>>            gradients(support.size());
    std::vector<types::global_dof_index> dofs(fe.n_dofs_per_cell());
    Vector<double> sum(dof_handler.n_dofs()), count(dof_handler.n_dofs());
    for (const auto &cell : dof_handler.active_cell_iterators())
      {
        fe_values.reinit(cell);
        fe_values.get_function_gradients(solution, gradients);
        cell->get_dof_indices(dofs);
        for (unsigned k = 0; k < support.size(); ++k)
          { // FE_Q: support point k belongs to dof k
            sum[dofs[k]] +=
              0.5 * fe_values.quadrature_point(k)[0] * gradients[k].norm();
            count[dofs[k]] += 1;
          }
      }
    for (unsigned i = 0; i < sum.size(); ++i)
      sum[i] = count[i] > 0 ? sum[i] / count[i] : 0.0;
    return sum;
  }

  // ------------------------------------------------------------------ VTU

  namespace
  {

    class DerivedFields : public DataPostprocessor<2>
    {
    public:
      // with_law: mu and eta from the local law at the point (for the nonlocal
      // model they come from the nodal fluidity instead, see write_vtu).
      DerivedFields(const Solver::Impl &m, bool with_law)
        : m_(m)
        , with_law_(with_law)
      {}
      std::vector<std::string>
      get_names() const override
      {
        if (!with_law_)
          return {"omega_over_Omega", "v_phi", "strain_rate", "pressure"};
        return {"omega_over_Omega",
                "v_phi",
                "strain_rate",
                "pressure",
                "mu",
                "viscosity"};
      }
      std::vector<DataComponentInterpretation::DataComponentInterpretation>
      get_data_component_interpretation() const override
      {
        return std::vector<
          DataComponentInterpretation::DataComponentInterpretation>(
          with_law_ ? 6 : 4, DataComponentInterpretation::component_is_scalar);
      }
      UpdateFlags
      get_needed_update_flags() const override
      {
        return update_values | update_gradients | update_quadrature_points;
      }
      void
      evaluate_scalar_field(const DataPostprocessorInputs::Scalar<2> &in,
                            std::vector<Vector<double>> &out) const override
      {
        for (unsigned k = 0; k < in.solution_values.size(); ++k)
          {
            const Point<2> &x = in.evaluation_points[k];
            const double    p = m_.data.pressure(x[0], x[1]);
            out[k](0)         = in.solution_values[k] / m_.data.Omega;
            out[k](1)         = x[0] * in.solution_values[k];
            out[k](2)         = 0.5 * x[0] * in.solution_gradients[k].norm();
            out[k](3)         = p;
            if (!with_law_)
              continue;
            const PointState s =
              m_.rheology.state(in.solution_gradients[k], x[0], p);
            out[k](4) = s.mu;
            out[k](5) = s.mu * p / s.q;
          }
      }

    private:
      const Solver::Impl &m_;
      bool                with_law_;
    };

  } // namespace

  void
  Solver::write_vtu(const std::string &directory) const
  {
    const Impl   &m = *impl_;
    DerivedFields derived(m, !m.nonlocal);
    DataOut<2>    out;
    out.attach_dof_handler(m.dof_handler);
    out.add_data_vector(m.solution, "omega");
    out.add_data_vector(m.solution, derived);
    // Nonlocal model: g, mu = gamma_dot / g and eta = p / g as nodal
    // interpolants (gamma_dot averaged over the cells at a node).
    Vector<double> fluidity, mu, eta;
    if (m.nonlocal)
      {
        const Vector<double> rate = m.nodal_strain_rate();
        std::map<types::global_dof_index, Point<2>> points;
        DoFTools::map_dofs_to_support_points(MappingQ1<2>(),
                                             m.dof_handler,
                                             points);
        fluidity.reinit(rate.size());
        mu.reinit(rate.size());
        eta.reinit(rate.size());
        for (const auto &[dof, x] : points)
          {
            fluidity[dof] = std::exp(m.log_fluidity[dof]);
            mu[dof]       = rate[dof] / fluidity[dof];
            eta[dof] =
              std::max(0.0, m.data.pressure(x[0], x[1])) / fluidity[dof];
          }
        out.add_data_vector(fluidity, "fluidity");
        out.add_data_vector(mu, "mu");
        out.add_data_vector(eta, "viscosity");
      }
    // Each rank its own cells: one rank writes prediction.vtu; several write
    // prediction_RANK.vtu and rank 0 the prediction.pvtu that lists them
    // (ParaView opens either through prediction.pvd). The directory exists
    // (predict makes it on rank 0 first).
    Vector<float>  subdomain(m.triangulation.n_active_cells());
    const unsigned rank  = Utilities::MPI::this_mpi_process(m.mpi_communicator);
    const unsigned ranks = Utilities::MPI::n_mpi_processes(m.mpi_communicator);
    if (ranks > 1)
      {
        for (auto &x : subdomain)
          x = float(rank);
        out.add_data_vector(subdomain, "rank");
      }
    out.build_patches(m.fe.degree);
    auto piece = [ranks](unsigned k) {
      return ranks == 1 ? std::string("prediction.vtu") :
                          "prediction_" + std::to_string(k) + ".vtu";
    };
    {
      std::ofstream f(
        (std::filesystem::path(directory) / piece(rank)).string());
      if (!f)
        throw RunError("continuum: cannot write " + directory + "/" +
                       piece(rank));
      out.write_vtu(f);
    }
    if (rank != 0)
      return;
    std::string name = piece(0);
    if (ranks > 1)
      {
        std::vector<std::string> pieces;
        for (unsigned k = 0; k < ranks; ++k)
          pieces.push_back(piece(k));
        name = "prediction.pvtu";
        std::ofstream f((std::filesystem::path(directory) / name).string());
        out.write_pvtu_record(f, pieces);
      }
    std::ofstream pvd(
      (std::filesystem::path(directory) / "prediction.pvd").string());
    DataOutBase::write_pvd_record(
      pvd, std::vector<std::pair<double, std::string>>{{0.0, name}});
  }

  // ------------------------------------------------------------------ predict

  FieldsData
  predict(const Scene       &scene,
          const law::Law    &law,
          const std::string &directory,
          SolveReport       *out)
  {
    const ProblemData data = problem_data(scene, directory);
    Solver            solver(data, law);
    const SolveReport report = solver.run();
    if (out)
      *out = report;
    std::vector<double> r, z;
    shearband::averaging_grid(scene, r, z);
    FieldsData d = solver.sample(r, z);
    d.d_mean     = 2 * scene.particles.mean_radius;
    d.rho_p      = scene.particles.density;
    d.source =
      "shearband predict (deal.II continuum, " + law::model_name(law) + ")";
    d.scene                         = scene.text;
    d.numbers["newton_iterations"]  = report.newton_iterations;
    d.numbers["picard_iterations"]  = report.picard_iterations;
    d.numbers["continuation_steps"] = report.continuation_steps;
    d.numbers["kinsol_iterations"]  = report.kinsol_iterations;
    d.numbers["sequencing_levels"]  = report.sequencing_levels;
    d.numbers["final_residual"]     = report.final_residual;
    d.numbers["regularisation"]     = report.regularisation;
    d.numbers["n_dofs"]             = report.n_dofs;
    if (std::holds_alternative<law::NonlocalFluidity>(law))
      {
        d.numbers["nonlocal_iterations"]     = report.nonlocal_iterations;
        d.numbers["final_residual_fluidity"] = report.final_residual_fluidity;
      }
    d.numbers["solve_seconds"] = report.wall_seconds;
    d.numbers["mpi_ranks"]     = mpi_size();
    d.fit_bands();
    // prediction.h5 by rank 0 (every rank holds the sampled fields); the VTU
    // pieces by each.
    if (mpi_rank() == 0)
      {
        std::filesystem::create_directories(directory);
        write_fields(
          (std::filesystem::path(directory) / "prediction.h5").string(), d);
      }
    mpi_barrier();
    solver.write_vtu(directory);
    mpi_barrier();
    return d;
  }

} // namespace shearband::continuum
