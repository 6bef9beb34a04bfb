// `--shard I/N` and `notereach experiment merge` (experiment_shard.h).
#include "experiment_shard.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <set>

namespace notereach::server::cli {

using nlohmann::json;
namespace fs = std::filesystem;

namespace {

constexpr const char* kManifest = "shard.json";

std::string RunFileName(int index) {
  char name[32];
  std::snprintf(name, sizeof name, "run-%06d.json", index);
  return name;
}

// The runs of [0, total) that shard `s` computes.
std::vector<int> ShardIndices(const ShardSpec& s, int total) {
  std::vector<int> v;
  for (int i = s.index; i < total; i += s.count) v.push_back(i);
  return v;
}

bool ParseInt(const std::string& t, int& v) {
  if (t.empty() || t.size() > 9 || !std::all_of(t.begin(), t.end(), [](char c) { return c >= '0' && c <= '9'; })) return false;
  v = std::stoi(t);
  return true;
}

}  // namespace

ShardSpec ParseShard(const std::string& text) {
  const auto slash = text.find('/');
  ShardSpec s;
  if (slash == std::string::npos || !ParseInt(text.substr(0, slash), s.index) || !ParseInt(text.substr(slash + 1), s.count)) {
    throw UsageError("--shard must be I/N (shard I of N, 0 <= I < N), got '" + text + "'");
  }
  if (s.count < 1 || s.count > kMaxShards) {
    throw UsageError("--shard " + text + ": N must lie in [1, " + std::to_string(kMaxShards) + "]");
  }
  if (s.index >= s.count) throw UsageError("--shard " + text + ": I must lie in [0, N - 1] (shards are numbered from 0)");
  return s;
}

std::vector<int> RunPlan::Indices(int runs) const {
  if (!sharding()) return {};
  std::vector<int> v;
  for (int r = 0; r < runs; ++r)
    if ((offset + r) % shard->count == shard->index) v.push_back(r);
  return v;  // empty for an empty shard (N > runs): see ObtainRuns
}

void RunPlan::CheckConfig(const json& config) const {
  if (merged_config == nullptr || *merged_config == config) return;
  throw UsageError("the shards were run with another config than their command line gives now (a --layout or --worlds "
                   "file changed?): shards " + merged_config->dump() + ", now " + config.dump());
}

json RunPlan::Timing(double wall_s, int jobs) const {
  if (merging()) return merge_timing;
  return {{"wall_s", wall_s}, {"jobs", jobs}};
}

const MergedRun& RunPlan::Find(int index) const {
  const auto it = merged->find(index);
  if (it == merged->end()) throw UsageError("merge: no shard has run " + std::to_string(index));
  return it->second;
}

std::vector<std::string> CanonicalArgs(const std::vector<std::string>& args) {
  std::vector<std::string> kept;
  for (std::size_t i = 0; i < args.size(); ++i) {
    bool dropped = false;
    for (const char* key : {"out", "jobs", "shard"}) {
      const std::string flag = std::string("--") + key;
      if (i >= 2 && args[i] == flag) {
        ++i;  // and its value
        dropped = true;
      } else if (i >= 2 && args[i].rfind(flag + "=", 0) == 0) {
        dropped = true;
      }
      if (dropped) break;
    }
    if (!dropped) kept.push_back(args[i]);
  }
  return kept;
}

RunPlan PlanFor(const Options& o, const RunPlan* given) {
  if (given != nullptr) {
    if (o.has("shard")) throw UsageError("--shard is not for this command line");
    return *given;
  }
  RunPlan plan;
  if (o.has("shard")) plan.shard = ParseShard(o.get("shard"));
  return plan;
}

void WriteTiming(const fs::path& out, const json& timing, Io& io) {
  io.Write((out / "timing.json").string(), timing.dump(2) + "\n");
}

void WriteShard(const fs::path& out, const std::string& experiment, const std::vector<std::string>& args,
                const json& config, const json& seed, const ShardSpec& shard, int total_runs,
                const std::map<int, json>& runs, double wall_s, int jobs, Io& io, std::ostream& err) {
  fs::create_directories(out / "runs");
  // A rerun into the same directory must not leave another split's runs behind.
  for (const fs::directory_entry& f : fs::directory_iterator(out / "runs")) {
    if (f.path().extension() == ".json") fs::remove(f.path());
  }
  const std::vector<int> indices = ShardIndices(shard, total_runs);
  for (const int i : indices) {
    const auto it = runs.find(i);
    if (it == runs.end()) throw std::logic_error("shard: run " + std::to_string(i) + " was not computed");
    io.Write((out / "runs" / RunFileName(i)).string(), it->second.dump() + "\n");
  }
  const json manifest{{"format", kRunResultsFormat},
                      {"experiment", experiment},
                      {"args", CanonicalArgs(args)},
                      {"config", config},
                      {"seed", seed},
                      {"shard", {{"index", shard.index}, {"count", shard.count}}},
                      {"total_runs", total_runs},
                      {"run_indices", indices}};
  io.Write((out / kManifest).string(), manifest.dump(2) + "\n");
  WriteTiming(out, {{"wall_s", wall_s}, {"jobs", jobs}, {"shard", std::to_string(shard.index) + "/" + std::to_string(shard.count)}},
              io);
  err << experiment << ": shard " << shard.index << "/" << shard.count << ": wrote " << indices.size() << " of "
      << total_runs << " runs into " << (out / "runs").string() << ", " << kManifest << ", timing.json (merge with "
      << "`notereach experiment merge OUT DIR...`)\n";
}

namespace {

struct Shard {
  fs::path dir;
  json manifest;
};

Shard ReadManifest(const fs::path& dir, Io& io) {
  const std::string at = dir.string();
  if (!fs::is_directory(dir)) throw UsageError("merge: " + at + ": not a directory");
  if (!fs::exists(dir / kManifest)) throw UsageError("merge: " + at + ": no " + kManifest + " (not a shard's --out)");
  Shard s{dir, {}};
  try {
    s.manifest = json::parse(io.ReadAll((dir / kManifest).string()));
  } catch (const json::exception& e) {
    throw UsageError("merge: " + (dir / kManifest).string() + ": not JSON: " + e.what());
  }
  const json& m = s.manifest;
  const auto bad = [&](const std::string& what) { return UsageError("merge: " + (dir / kManifest).string() + ": " + what); };
  if (!m.is_object()) throw bad("must be an object");
  if (!m.contains("format") || m["format"] != kRunResultsFormat) {
    throw bad("format " + (m.contains("format") ? m["format"].dump() : std::string("missing")) + ", this notereach reads " +
              std::to_string(kRunResultsFormat));
  }
  for (const char* key : {"experiment", "args", "config", "seed", "shard", "total_runs", "run_indices"}) {
    if (!m.contains(key)) throw bad(std::string("no \"") + key + "\"");
  }
  if (!m["experiment"].is_string() || !m["args"].is_array() || !m["total_runs"].is_number_integer() ||
      !m["run_indices"].is_array() || !m["shard"].is_object() || !m["shard"].contains("index") ||
      !m["shard"].contains("count") || !m["shard"]["index"].is_number_integer() || !m["shard"]["count"].is_number_integer()) {
    throw bad("fields of the wrong type");
  }
  for (const json& a : m["args"])
    if (!a.is_string()) throw bad("args must be strings");
  return s;
}

}  // namespace

int ExperimentMerge(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  if (args.size() < 4) throw UsageError("usage: notereach experiment merge OUT SHARD_DIR... (at least one shard directory)");
  const auto t0 = std::chrono::steady_clock::now();
  const fs::path out = args[2];
  std::vector<Shard> shards;
  for (std::size_t i = 3; i < args.size(); ++i) {
    const fs::path dir = args[i];
    std::error_code ec;
    if (fs::exists(out) && fs::exists(dir) && fs::equivalent(out, dir, ec)) {
      throw UsageError("merge: OUT " + out.string() + " is the shard directory " + dir.string() + ": write the merge elsewhere");
    }
    shards.push_back(ReadManifest(dir, io));
  }
  // Every shard must be of the same experiment, command line, config, seed and split.
  const json& first = shards.front().manifest;
  const int count = first["shard"]["count"].get<int>();
  const int total = first["total_runs"].get<int>();
  std::map<int, fs::path> seen;
  for (const Shard& s : shards) {
    const json& m = s.manifest;
    const std::string at = "merge: " + s.dir.string() + ": ";
    for (const char* key : {"experiment", "args", "config", "seed", "total_runs"}) {
      if (m[key] != first[key]) {
        throw UsageError(at + "its " + key + " " + m[key].dump() + " is not " + shards.front().dir.string() + "'s " +
                         first[key].dump());
      }
    }
    if (m["shard"]["count"] != count) {
      throw UsageError(at + "shard of " + m["shard"]["count"].dump() + ", " + shards.front().dir.string() + " of " +
                       std::to_string(count));
    }
    const int index = m["shard"]["index"].get<int>();
    if (index < 0 || index >= count) throw UsageError(at + "shard index " + std::to_string(index) + " outside [0, N)");
    if (const auto it = seen.find(index); it != seen.end()) {
      throw UsageError(at + "shard " + std::to_string(index) + "/" + std::to_string(count) + " given twice (also " +
                       it->second.string() + ")");
    }
    seen[index] = s.dir;
    if (m["run_indices"] != json(ShardIndices(ShardSpec{index, count}, total))) {
      throw UsageError(at + "its run_indices are not those of shard " + std::to_string(index) + "/" + std::to_string(count) +
                       " of " + std::to_string(total) + " runs");
    }
  }
  for (int i = 0; i < count; ++i) {
    if (!seen.count(i)) {
      throw UsageError("merge: shard " + std::to_string(i) + "/" + std::to_string(count) + " is missing (given " +
                       std::to_string(shards.size()) + " of " + std::to_string(count) + " shard directories)");
    }
  }
  // Every run's results, read back.
  MergedRuns merged;
  json timing_shards = json::array();
  for (const Shard& s : shards) {
    for (const json& i : s.manifest["run_indices"]) {
      const fs::path file = s.dir / "runs" / RunFileName(i.get<int>());
      MergedRun& run = merged[i.get<int>()];
      run.file = file.string();
      if (!fs::exists(file)) throw UsageError("merge: " + file.string() + ": missing (the shard's manifest lists run " + i.dump() + ")");
      try {
        run.results = json::parse(io.ReadAll(file.string()));
      } catch (const json::exception& e) {
        throw UsageError("merge: " + file.string() + ": not JSON: " + e.what());
      }
      if (!run.results.is_array() || run.results.empty()) {
        throw UsageError("merge: " + file.string() + ": must be a non-empty array of the run's results");
      }
    }
    json timing = json::object();
    if (fs::exists(s.dir / "timing.json")) {
      try {
        timing = json::parse(io.ReadAll((s.dir / "timing.json").string()));
      } catch (const json::exception&) {
        timing = json::object();  // informative only
      }
    }
    timing_shards.push_back({{"dir", s.dir.string()}, {"shard", s.manifest["shard"]}, {"timing", timing}});
  }
  fs::create_directories(out);
  RunPlan plan;
  plan.merged = &merged;
  plan.merge_out = out;
  plan.merged_config = &first["config"];
  plan.merge_timing = {{"merged_from", timing_shards}};
  const std::vector<std::string> command = first["args"].get<std::vector<std::string>>();
  if (command.size() < 2 || command[0] != "experiment") throw UsageError("merge: the shards' args are not an experiment's");
  try {
    const int rc = RunExperimentPlanned(command, io, err, &plan);
    if (rc != 0) return rc;
  } catch (const FieldError& e) {
    throw UsageError(std::string("merge: ") + e.what());
  }
  json timing = plan.merge_timing;
  timing["merge_wall_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  WriteTiming(out, timing, io);
  err << "merge: " << shards.size() << " shards of " << first["experiment"].get<std::string>() << " (" << total
      << " runs) into " << out.string() << "\n";
  return 0;
}

}  // namespace notereach::server::cli
