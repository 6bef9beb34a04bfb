#pragma once
// Pieces shared by the CLI's command files: option parsing, file/stdin I/O, usage errors.

#include <fstream>
#include <istream>
#include <map>
#include <memory>
#include <ostream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "notereach/engine/gaussian_mixture.h"
#include "codec/names.h"
#include "notereach/server/csv.h"

namespace notereach::server::cli {

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// --key value / --key=value options, checked against the command's known set.
class Options {
 public:
  Options(const std::vector<std::string>& args, std::size_t first, const std::set<std::string>& known) {
    for (std::size_t i = first; i < args.size(); ++i) {
      std::string a = args[i];
      if (a.rfind("--", 0) != 0 && a != "-n") throw UsageError("unexpected argument '" + a + "'");
      std::string key = a == "-n" ? "n" : a.substr(2), value;
      const auto eq = key.find('=');
      if (eq != std::string::npos) {
        value = key.substr(eq + 1);
        key = key.substr(0, eq);
      } else {
        if (i + 1 >= args.size()) throw UsageError("option --" + key + " needs a value");
        value = args[++i];
      }
      if (!known.count(key)) throw UsageError("unknown option --" + key);
      if (values_.count(key)) throw UsageError("option --" + key + " given twice");
      values_[key] = value;
    }
  }
  bool has(const std::string& k) const { return values_.count(k) > 0; }
  std::string get(const std::string& k) const {
    const auto it = values_.find(k);
    if (it == values_.end()) throw UsageError("missing option --" + k);
    return it->second;
  }
  std::string get(const std::string& k, const std::string& fallback) const { return has(k) ? get(k) : fallback; }
  double number(const std::string& k, double fallback) const {
    if (!has(k)) return fallback;
    const auto v = ParseNumberList(get(k), "--" + k);
    if (v.size() != 1) throw UsageError("--" + k + " takes one number");
    return v[0];
  }
  long integer(const std::string& k, long fallback, long lo, long hi) const {
    if (!has(k)) return fallback;
    const double v = number(k, 0);
    if (v != static_cast<double>(static_cast<long>(v)) || v < static_cast<double>(lo) || v > static_cast<double>(hi)) {
      throw UsageError("--" + k + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    return static_cast<long>(v);
  }

 private:
  std::map<std::string, std::string> values_;
};

/// The value named `text` for option --`option`, else a UsageError listing the names.
template <typename E, std::size_t N>
E ValueNamed(const NameTable<E, N>& table, const std::string& text, const std::string& option) {
  if (const std::optional<E> value = FindNamed(table, text)) return *value;
  std::string names;
  for (std::size_t i = 0; i < N; ++i) names += (i == 0 ? "" : i + 1 == N ? " or " : ", ") + std::string(table[i].second);
  throw UsageError("--" + option + " must be " + names);
}

/// Option --`option` read by name from `table`, `fallback` when absent.
template <typename E, std::size_t N>
E Named(const Options& o, const NameTable<E, N>& table, const std::string& option, E fallback) {
  return ValueNamed(table, o.get(option, NameOf(table, fallback)), option);
}

class Io {
 public:
  Io(std::istream& in, std::ostream& out) : in_(in), out_(out) {}
  std::istream& Input(const std::string& path) {
    if (path == "-") return in_;
    auto f = std::make_unique<std::ifstream>(path);
    if (!*f) throw std::runtime_error("cannot open '" + path + "' for reading");
    files_in_.push_back(std::move(f));
    return *files_in_.back();
  }
  std::string ReadAll(const std::string& path) {
    std::istream& s = Input(path);
    std::ostringstream buf;
    buf << s.rdbuf();
    return buf.str();
  }
  void Write(const std::string& path, const std::string& text) {
    if (path == "-") {
      out_ << text;
      return;
    }
    const std::string tmp = path + ".tmp";
    {
      std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
      if (!f) throw std::runtime_error("cannot open '" + path + "' for writing");
      f << text;
      f.flush();
      if (!f) throw std::runtime_error("failed writing '" + path + "'");
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error("cannot replace '" + path + "'");
  }

 private:
  std::istream& in_;
  std::ostream& out_;
  std::vector<std::unique_ptr<std::ifstream>> files_in_;
};


}  // namespace notereach::server::cli

namespace notereach::server::cli {
/// `notereach world render|perceive|reach ...` (cli_world.cc).
int RunWorld(const std::vector<std::string>& args, Io& io, std::ostream& err);
}  // namespace notereach::server::cli

namespace notereach::server::cli {
/// `notereach experiment NAME ...` (cli_experiment.cc).
int RunExperiment(const std::vector<std::string>& args, Io& io, std::ostream& err);
}  // namespace notereach::server::cli

namespace notereach::server::cli {
/// `notereach serve ...` and `notereach healthcheck ...` (cli_serve.cc).
int RunServe(const std::vector<std::string>& args, Io& io, std::ostream& err);
int RunHealthcheck(const std::vector<std::string>& args, Io& io, std::ostream& err);
}  // namespace notereach::server::cli
