#pragma once
// Running the CLI in-process from tests, and the check every bad input must pass.

#include <gtest/gtest.h>

#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include "notereach/server/cli.h"

namespace notereach::server::testing {

struct CliResult {
  int code;
  std::string out, err;
};

inline CliResult RunCommand(const std::vector<std::string>& args, const std::string& stdin_text = "") {
  std::istringstream in(stdin_text);
  std::ostringstream out, err;
  const int code = RunCli(args, in, out, err);
  return {code, out.str(), err.str()};
}

/// Bad input: a non-zero exit and exactly one line `notereach: error: ...` on stderr.
inline void ExpectOneErrorLine(const std::vector<std::string>& args, const std::string& stdin_text = "") {
  const CliResult r = RunCommand(args, stdin_text);
  std::string joined;
  for (const auto& a : args) joined += a + " ";
  EXPECT_NE(r.code, 0) << joined;
  EXPECT_EQ(r.err.rfind("notereach: error: ", 0), 0u) << joined << " -> " << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << joined << " -> " << r.err;
}

}  // namespace notereach::server::testing
