#include "notereach/server/csv.h"

#include <charconv>
#include <cmath>
#include <istream>
#include <stdexcept>

namespace notereach::server {
namespace {

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

std::vector<std::string> SplitFields(const std::string& line) {
  std::vector<std::string> out;
  std::size_t start = 0;
  for (;;) {
    const auto comma = line.find(',', start);
    out.push_back(Trim(line.substr(start, comma == std::string::npos ? std::string::npos : comma - start)));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

bool ParseDouble(const std::string& s, double* out) {
  if (s.empty()) return false;
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (*b == '+') ++b;
  const auto r = std::from_chars(b, e, *out);
  return r.ec == std::errc() && r.ptr == e;
}

}  // namespace

std::vector<std::string> ForEachCsvRow(std::istream& in, const std::string& source,
                                       const std::function<void(const engine::Vector&, int)>& row) {
  std::vector<std::string> header;
  std::string line;
  int number = 0;
  long columns = -1;
  bool first = true;
  engine::Vector values;
  constexpr std::size_t kMaxLineBytes = 1 << 20;
  while (std::getline(in, line)) {
    ++number;
    auto where = [&] { return source + ":" + std::to_string(number) + ": "; };
    if (line.size() > kMaxLineBytes) throw std::invalid_argument(where() + "line longer than 1 MiB");
    const std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    const std::vector<std::string> fields = SplitFields(t);
    if (first) {
      first = false;
      bool numeric = true;
      double parsed;
      for (const std::string& f : fields) numeric = numeric && ParseDouble(f, &parsed);
      if (!numeric) {
        header = fields;
        columns = static_cast<long>(fields.size());
        continue;
      }
    }
    if (columns < 0) columns = static_cast<long>(fields.size());
    if (static_cast<long>(fields.size()) != columns) {
      throw std::invalid_argument(where() + "expected " + std::to_string(columns) + " columns, found " +
                                  std::to_string(fields.size()));
    }
    values.resize(columns);
    for (long c = 0; c < columns; ++c) {
      double v = 0;
      const std::string& f = fields[static_cast<std::size_t>(c)];
      if (!ParseDouble(f, &v)) {
        throw std::invalid_argument(where() + "column " + std::to_string(c + 1) + ": '" + f.substr(0, 40) +
                                    "' is not a number");
      }
      if (!std::isfinite(v)) {
        throw std::invalid_argument(where() + "column " + std::to_string(c + 1) + ": '" + f.substr(0, 40) +
                                    "' is not a finite number");
      }
      values[c] = v;
    }
    row(values, number);
  }
  if (in.bad()) throw std::invalid_argument(source + ": read error");
  return header;
}

engine::Matrix ReadCsvMatrix(std::istream& in, const std::string& source) {
  std::vector<engine::Vector> rows;
  ForEachCsvRow(in, source, [&](const engine::Vector& v, int) { rows.push_back(v); });
  if (rows.empty()) throw std::invalid_argument(source + ": no data rows");
  engine::Matrix m(static_cast<Eigen::Index>(rows.size()), rows[0].size());
  for (std::size_t i = 0; i < rows.size(); ++i) m.row(static_cast<Eigen::Index>(i)) = rows[i].transpose();
  return m;
}

std::vector<double> ParseNumberList(const std::string& text, const std::string& what) {
  std::vector<double> out;
  if (Trim(text).empty()) throw std::invalid_argument(what + ": empty list");
  for (const std::string& f : SplitFields(text)) {
    double v = 0;
    if (!ParseDouble(f, &v) || !std::isfinite(v)) {
      throw std::invalid_argument(what + ": '" + f.substr(0, 40) + "' is not a finite number");
    }
    out.push_back(v);
  }
  return out;
}

std::vector<int> ParseIndexList(const std::string& text, const std::string& what) {
  std::vector<int> out;
  if (Trim(text).empty()) return out;
  for (const std::string& f : SplitFields(text)) {
    int v = 0;
    const auto r = std::from_chars(f.data(), f.data() + f.size(), v);
    if (f.empty() || r.ec != std::errc() || r.ptr != f.data() + f.size() || v < 0) {
      throw std::invalid_argument(what + ": '" + f.substr(0, 40) + "' is not a non-negative integer");
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace notereach::server
