#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"

namespace notereach::server {

/// Streams a numeric CSV (comma separated; blank lines and lines starting with '#' skipped; a
/// first line with a non-numeric field is taken as a header). Calls `row` once per data line with
/// the values and the 1-based line number. Every row must have the same number of columns and
/// only finite numbers; otherwise throws std::invalid_argument as "SOURCE:LINE: what".
/// Returns the header (empty if none).
std::vector<std::string> ForEachCsvRow(std::istream& in, const std::string& source,
                                       const std::function<void(const engine::Vector&, int)>& row);

/// Reads the whole CSV into an n×d matrix (rows are samples). Throws as ForEachCsvRow, and if
/// there are no data rows.
engine::Matrix ReadCsvMatrix(std::istream& in, const std::string& source);

/// Parses "1.5,2,-3" (the CLI's list syntax). Throws std::invalid_argument naming `what`.
std::vector<double> ParseNumberList(const std::string& text, const std::string& what);
std::vector<int> ParseIndexList(const std::string& text, const std::string& what);

}  // namespace notereach::server
