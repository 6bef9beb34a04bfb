#pragma once

#include <iosfwd>
#include <string>
#include <vector>

namespace notereach::server {

/// Runs the `notereach` command line: `notereach COMMAND [SUBCOMMAND] [OPTIONS]`.
/// Returns the process exit status: 0 on success, 1 on a runtime failure, 2 on bad usage.
/// Every failure prints exactly one line `notereach: error: ...` on stderr.
int RunCli(int argc, char** argv);

/// The same, with explicit arguments (without the program name) and streams, for tests.
int RunCli(const std::vector<std::string>& args, std::istream& in, std::ostream& out,
           std::ostream& err);

}  // namespace notereach::server
