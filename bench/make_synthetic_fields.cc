// bench helper: writes a synthetic fields.h5 from a known stretched-exponential
// law (calibration/synthetic.h), for timing `shearband calibrate` on a file of
// a given size.
//   make_synthetic_fields OUT.h5 N_R N_Z [SEED] [--windows N]
#include <cstdlib>
#include <iostream>
#include <string>

#include "calibration/synthetic.h"
#include "common/fields_file.h"

int
main(int argc, char **argv)
{
  using namespace shearband;
  if (argc < 4)
    {
      std::cerr
        << "usage: make_synthetic_fields OUT.h5 N_R N_Z [SEED] [--windows N]\n";
      return 2;
    }
  law::StretchedExponential law;
  law.mu_max.mu_max = 0.4;
  law.gamma_dot_0   = 0.05;
  law.alpha         = 0.5;
  calibration::SyntheticOptions o;
  o.n_r       = std::strtoul(argv[2], nullptr, 10);
  o.n_z       = std::strtoul(argv[3], nullptr, 10);
  int windows = 0;
  for (int i = 4; i < argc; ++i)
    {
      const std::string a = argv[i];
      if (a == "--windows" && i + 1 < argc)
        windows = std::atoi(argv[++i]);
      else
        o.seed = unsigned(std::strtoul(argv[i], nullptr, 10));
    }
  write_fields(argv[1], calibration::synthetic_fields(law, o));
  if (windows > 0)
    {
      calibration::TransientData w;
      for (int k = 1; k <= windows; ++k)
        w.t.push_back(0.25 * k), w.gamma_dot.push_back(0.8);
      w.a = calibration::evolution_closed_form(w, {2.5, 0.38, 0.06});
      w.a_stderr.assign(w.size(), 0.004);
      calibration::append_transient(argv[1], w);
    }
  return 0;
}
