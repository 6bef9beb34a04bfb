#pragma once
// What an experiment writes on stderr, read back (private to the job runner): the lines
// NOTEREACH_PROGRESS=json makes it print ({"progress":{"done","total","elapsed_s",...}}), its
// "notereach: error: ..." line and its last other line. One reader for both backends: a local
// child's stderr pipe and, on Slurm, each shard's stderr file in the shared directory.

#include <algorithm>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>

namespace notereach::server::jobs {

/// Longer stderr lines are cut (the rest up to the newline is dropped).
inline constexpr std::size_t kMaxLineChars = 2000;
inline constexpr const char* kErrorPrefix = "notereach: error: ";
inline constexpr const char* kProgressPrefix = "{\"progress\"";

// The child's stderr, split into lines: progress reports, error lines and the last other line.
class ProgressLines {
 public:
  void Feed(const char* data, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
      const char c = data[i];
      if (c == '\n' || c == '\r') {
        EndLine();
      } else if (line_.size() < kMaxLineChars) {
        line_.push_back(c);
      }
    }
  }
  void EndLine() {
    if (line_.rfind(kProgressPrefix, 0) == 0) {
      const nlohmann::json j = nlohmann::json::parse(line_, nullptr, false);
      if (!j.is_discarded() && j.contains("progress") && j["progress"].is_object()) {
        const nlohmann::json& p = j["progress"];
        const int d = p.value("done", 0), t = p.value("total", 0);
        done_ = std::max(done_, d);
        total_ = t;
        elapsed_s_ = p.value("elapsed_s", 0.0);
        fresh_ = true;
      }
    } else if (!line_.empty()) {
      if (line_.rfind(kErrorPrefix, 0) == 0) error_line_ = line_;
      last_line_ = line_;
    }
    line_.clear();
  }
  /// True once per new progress report.
  bool TakeFresh() { return std::exchange(fresh_, false); }
  int done() const { return done_; }
  int total() const { return total_; }
  double eta_s() const {
    if (total_ <= 0 || done_ <= 0) return -1;
    return elapsed_s_ * (total_ - done_) / done_;
  }
  const std::string& error_line() const { return error_line_; }
  const std::string& last_line() const { return last_line_; }

 private:
  std::string line_, error_line_, last_line_;
  int done_ = 0, total_ = 0;
  double elapsed_s_ = 0;
  bool fresh_ = false;
};

}  // namespace notereach::server::jobs
