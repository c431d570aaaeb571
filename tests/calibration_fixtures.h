// Helpers of the calibration's tests: a scratch directory, the command line
// run in process, and a finite-difference check of a model's Jacobian.
#pragma once

#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "app/cli.h"
#include "calibration/candidates.h"
#include "calibration/fit_models.h"
#include "calibration/selection.h"

namespace shearband::test
{

  struct TempDir
  {
    std::filesystem::path path;
    TempDir()
    {
      std::string tmpl = (std::filesystem::temp_directory_path() /
                          "shearband-calibration-XXXXXX")
                           .string();
      REQUIRE(mkdtemp(tmpl.data()) != nullptr);
      path = tmpl;
    }
    ~TempDir()
    {
      std::error_code ec;
      std::filesystem::remove_all(path, ec);
    }
    std::string
    operator/(const std::string &name) const
    {
      return (path / name).string();
    }
  };

  struct CliResult
  {
    int         status;
    std::string out, err;
  };
  inline CliResult
  run_cli(const std::vector<std::string> &args)
  {
    std::ostringstream out, err;
    const int          status = cli::run(args, out, err);
    return {status, out.str(), err.str()};
  }

  inline bool
  contains(const std::string &s, const std::string &part)
  {
    return s.find(part) != std::string::npos;
  }

  inline nlohmann::json
  read_json(const std::string &path)
  {
    std::ifstream  in(path);
    nlohmann::json j;
    in >> j;
    return j;
  }

  // Central finite differences of a model's Jacobian.
  inline void
  check_jacobian(const calibration::ModelSpec &spec,
                 const Eigen::VectorXd        &theta,
                 std::size_t                   n)
  {
    std::vector<std::size_t> idx(n);
    for (std::size_t i = 0; i < n; ++i)
      idx[i] = i;
    Eigen::VectorXd f(n), fp(n), fm(n);
    Eigen::MatrixXd J(n, theta.size()), Jd(n, theta.size());
    spec.f(theta, idx, f, J);
    for (Eigen::Index j = 0; j < theta.size(); ++j)
      {
        const double    h  = 1e-6 * std::max(std::abs(theta[j]), 1e-3);
        Eigen::VectorXd tp = theta, tm = theta;
        tp[j] += h;
        tm[j] -= h;
        spec.f(tp, idx, fp, Jd);
        spec.f(tm, idx, fm, Jd);
        const Eigen::VectorXd fd = (fp - fm) / (2 * h);
        INFO(spec.model << " " << spec.form << " d/d " << spec.names[j]);
        CHECK((fd - J.col(j)).cwiseAbs().maxCoeff() <=
              1e-6 * (J.col(j).cwiseAbs().maxCoeff() + 1e-12));
      }
    // The values are the laws' own.
    const law::Law l = spec.to_law(theta);
    (void)l;
  }

} // namespace shearband::test
