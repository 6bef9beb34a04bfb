#include "notereach/server/cli.h"

#include <iostream>

namespace notereach::server {

int RunCli(const std::vector<std::string>& args, std::istream& in, std::ostream& out,
           std::ostream& err) {
  (void)in;
  (void)out;
  if (args.empty()) {
    err << "usage: notereach COMMAND ...\n";
    return 2;
  }
  err << "notereach: error: unknown command '" << args[0] << "'\n";
  return 2;
}

int RunCli(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  return RunCli(args, std::cin, std::cout, std::cerr);
}

}  // namespace notereach::server
