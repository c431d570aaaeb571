// deal.II's ParameterHandler and our scene files agree: for every bundled
// scene, deal.II reads the file and writes (ShortPRM, declaration order)
// exactly the Scene::text our reader made of it, and reads that text back to
// the same. A separate program because it is the one test that includes
// deal.II. Exit status 1 and the first differing line on a mismatch.
#include <deal.II/base/parameter_handler.h>

#include <filesystem>
#include <iostream>
#include <sstream>
#include <string>

#include "app/scene_parameters.h"

namespace
{

  void
  declare(dealii::ParameterHandler &prm)
  {
    for (const auto &p :
         shearband::parameter_info(shearband::scene_parameters()))
      {
        const auto k = p.path.find('/');
        prm.enter_subsection(p.path.substr(0, k));
        prm.declare_entry(p.path.substr(k + 1),
                          p.default_value,
                          dealii::Patterns::Anything(),
                          p.doc);
        prm.leave_subsection();
      }
  }

  std::string
  short_prm(const dealii::ParameterHandler &prm)
  {
    std::ostringstream out;
    prm.print_parameters(out,
                         dealii::ParameterHandler::OutputStyle(
                           dealii::ParameterHandler::ShortPRM |
                           dealii::ParameterHandler::KeepDeclarationOrder));
    return out.str();
  }

  bool
  same(const std::string &what,
       const std::string &ours,
       const std::string &theirs)
  {
    if (ours == theirs)
      return true;
    std::istringstream a(ours), b(theirs);
    std::string        la, lb;
    for (int line = 1;; ++line)
      {
        const bool more_a = bool(std::getline(a, la)),
                   more_b = bool(std::getline(b, lb));
        if (!more_a && !more_b)
          break;
        if (la != lb || more_a != more_b)
          {
            std::cerr << what << ": line " << line << ": ours '" << la
                      << "', deal.II '" << lb << "'\n";
            return false;
          }
      }
    std::cerr << what << ": differs (line ends)\n";
    return false;
  }

} // namespace

int
main(int argc, char **argv)
{
  if (argc != 2)
    {
      std::cerr << "usage: dealii_scene_format INPUTS_DIR\n";
      return 2;
    }
  int checked = 0, failed = 0;
  {
    dealii::ParameterHandler prm;
    declare(prm);
    failed += !same("the defaults",
                    shearband::scene_to_prm(shearband::scene_parameters(),
                                            shearband::Scene{}),
                    short_prm(prm));
  }
  for (const auto &entry : std::filesystem::directory_iterator(argv[1]))
    {
      if (entry.path().extension() != ".prm")
        continue;
      const std::string        file  = entry.path().string();
      const auto               scene = shearband::read_scene(file);
      dealii::ParameterHandler prm;
      declare(prm);
      prm.parse_input(file);
      failed += !same(file + " read by deal.II", scene.text, short_prm(prm));
      dealii::ParameterHandler again;
      declare(again);
      again.parse_input_from_string(scene.text);
      failed += !same(file + " text read back by deal.II",
                      scene.text,
                      short_prm(again));
      ++checked;
    }
  std::cout << checked << " scenes, " << failed << " mismatches\n";
  return failed || checked == 0 ? 1 : 0;
}
