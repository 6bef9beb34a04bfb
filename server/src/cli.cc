#include "notereach/server/cli.h"

#include <algorithm>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <stdexcept>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/incremental_gmm.h"
#include "notereach/server/bench.h"
#include "notereach/server/csv.h"
#include "notereach/server/json_codec.h"
#include "cli_common.h"

namespace notereach::server {
namespace {

using nlohmann::json;
using cli::Io;
using cli::Options;
using cli::UsageError;

constexpr const char* kUsage = R"(usage: notereach COMMAND [SUBCOMMAND] [OPTIONS]

Engine (JSON in and out; FILE may be '-' for stdin/stdout):
  gmm fit       --in CSV [--out FILE] [--model FILE] [--scale S1,S2,.. | --scale-all S]
                [--novelty Q] [--prune-age N] [--prune-support S] [--refactor-every N]
                stream the CSV's rows through the incremental learner, write the model
                (no --scale: each column's robust spread over the first 200 rows)
  gmm condition --model FILE --given I,J,.. --values V,W,.. [--mapping compressed|clamped|posterior]
                [--decades K] [--out FILE]     conditional mixture p(rest | given = values)
  gmm sample    --model FILE [-n N] [--seed S] [--given .. --values ..] [--out FILE]
                draws as CSV (from the conditional if --given is set)
  gmm score     --model FILE --in CSV [--out FILE]   log-density of each row, as CSV
  gmm entropy   --model FILE [--given .. --values ..] | [--x-dims I,J --goals CSV]
                entropy upper bound (eq. 13) of the mixture, a conditional, or H(X|S=G)
World (the simulated keyboard, synthesizer, perception and arm):
  world render  --sequence "C:0.5 F:0.5 D:0.5 E:1" [--timbre guitar|banjo] [--seed S] --out FILE.wav
  world perceive FILE.wav [--timbre T] [--layout L] [--bof-events N] [--bof-seed S] [--out FILE]
                onsets, IOIs and sound vectors S = [BoF, 3·IOI] of what the robot hears
  world reach   --from x,y --to x,y [--time T] [--repeat N] [--seed S] [--layout L]
                commanded vs reached position and time (keyboard frame, metres)
  L is unimodal, multimodal or a layout FILE.json
Experiments (paper §IV; progress on stderr; CSV, summary.json, report.html, timing.json in --out DIR):
  experiment strategies [--runs 30] [--samples 200] [--seed 1] [--layout L] [--timbre T]
                [--goals "C:0.5 F:0.5 D:0.5 E:1"] [--budget CANDIDATES | --budget-ms MS|auto] [--jobs 2]
                [--strategies random,prior,posterior] [--eval-draws 1000] [--out DIR]
  experiment snapshots [common options] [--runs 1] [--stages 20,80,200] [--draws 300] [--strategy prior]
                samples of p(X|S=g) per goal at each stage, estimated vs real precision (Figs. 7/8;
                --layout multimodal for Fig. 8)
  experiment progress [common options] [--runs 3] [--strategy prior] [--window 20] [--threshold 0.002]
                [--patience 20] [--min-samples 40] [--plateau-window W]
                real vs estimated precision, their derivatives and correlation, plateaus (Fig. 12)
  experiment body [common options] [--body-reaches 900] [--position-scale 0.02] [--test-reaches 100] [--min-time 1]
                [--max-time 1.5] [--perturbation-mm 15] [--inputs approach|start] [--diagnose 1]
                [--command-margin-mm 30] [--practice corrected|target] [--edge-mm 2]
                reaching errors without and with the body model (Fig. 9)
  experiment imitation [common options] [--body-reaches 300] [--attempts 120] [--candidates 16]
                [--self-draws 40] [--practice-learns 1] [--residual-prior 2] [--residual-half-life 0] [--residual-bandwidth 1|cv] [--residual-errors prequential|current] [--residual-trend off|on] [--residual-centred off|on] [--residual-time-scale 0.1] [--deadline-time-scale 0.3] [--recalibrate 1] [--recalibrate-on by-regime|by-start|rehearsals|from-previous|all] [--recalibration-prior-sd 1] [--recalibration-progress on|off] [--recalibration-slack off|lateness|slack] [--recalibration-relevance all|believed] [--recalibration-near 0.01] [--recalibration-near-prior identity|goal] [--self-evaluation pairs|rollout] [--self-starts rehearsed|modelled] [--busy-arrivals failure|no-attempt|at-leisure|next-note]
                [--rehearsal 0.5] [--rehearsal-block 1] [--time-filter off|product|rest] [--think fixed|measured] [--variants on|off] [--plan-commands played|estimate-played|as-corrected]
                success per pairwise goal without and with the body model (Fig. 15; multimodal)
  experiment calibration [same options] [--worlds FILE]
                predicted vs observed success (Brier, ECE, reliability); --worlds runs it on every world
                of a set ({"name":..,"worlds":[{"layout","goals","seed","runs"},..]}, e.g. docs/worlds/*.json)
  learner ablations (every experiment): [--weights clamped|compressed|posterior] [--sound-scale goals|fixed]
                [--sound-prediction responsible|peak] [--goal-search on|hard|explore|off]
                [--touch-prediction off|on] [--reach-ahead off|on]
                [--near-components off|on] [--landing-novelty off|on] [--search-share 0.5] [--event-frames inside|centred]
                [--pooling held|max]
                [--estimate nearest|expected|predicted|where-heard]
  scale-out (every experiment): [--shard I/N] computes runs r with r mod N = I (calibration --worlds:
                the flattened (world, run) index) and writes their raw results into --out (runs/, shard.json)
  experiment merge OUT SHARD_DIR...
                checks the shards agree and writes into OUT what the one-process run writes, byte for
                byte (timing.json, the wall time, is the one file that differs)
Benchmarks:
  bench engine  [--budget-ms 300] [--components 50] [--dim-s 39] [--seed 1] [--out FILE]
  bench world   [--audio-s 120] [--reaches 40] [--steps 40] [--seed 1] [--out FILE]
Server (docs/api.md; stops cleanly on SIGINT/SIGTERM):
  serve         [--port 8080] [--bind 127.0.0.1] [--db notereach.db] [--web web/dist]
                [--log-level info] [--admin-token T] [--threads 2] [--max-sessions 100]
                [--allowed-origins URL,..] [--rate-per-s 50] [--rate-burst 100]
                [--experiment-dir DIR] [--experiments-on local|slurm] [--slurm-shards 4]
                [--slurm-partition P] [--slurm-time T] [--slurm-cpus-per-task C]
                [--slurm-sweep scripts/slurm/sweep.sh] [--slurm-poll-ms 1000]
  healthcheck   [--port 8080] [--host 127.0.0.1]   exit 0 if GET /api/v1/health answers 200
Other:
  help, --help, --version
)";

std::string Dump(const json& j) { return j.dump(2) + "\n"; }

engine::WeightOptions ParseWeights(const Options& o) {
  engine::WeightOptions w;
  w.mapping = cli::Named(o, kWeightMappings, "mapping", engine::WeightMapping::kCompressedRange);
  w.range_decades = o.number("decades", 10);
  if (!(w.range_decades > 0)) throw UsageError("--decades must be positive");
  return w;
}

engine::GaussianMixture LoadMixture(Io& io, const Options& o) {
  return DecodeMixture(ParseJson(io.ReadAll(o.get("model"))));
}

// Applies --given/--values if present; returns the mixture and the dimension labels it covers.
std::pair<engine::GaussianMixture, engine::Indices> MaybeCondition(const engine::GaussianMixture& gmm,
                                                                   const Options& o) {
  engine::Indices all;
  for (int i = 0; i < gmm.dim(); ++i) all.push_back(i);
  if (!o.has("given") && !o.has("values")) return {gmm, all};
  const engine::Indices given = ParseIndexList(o.get("given"), "--given");
  const std::vector<double> values = ParseNumberList(o.get("values"), "--values");
  if (given.size() != values.size()) {
    throw UsageError("--given has " + std::to_string(given.size()) + " indices but --values has " +
                     std::to_string(values.size()));
  }
  for (int i : given) {
    if (i >= gmm.dim()) throw UsageError("--given index " + std::to_string(i) + " outside the model's " + std::to_string(gmm.dim()) + " dimensions");
  }
  const engine::Vector v = Eigen::Map<const engine::Vector>(values.data(), static_cast<Eigen::Index>(values.size()));
  return {engine::Condition(gmm, given, v, ParseWeights(o)), engine::Complement(gmm.dim(), given)};
}

int GmmFit(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  const Options o(args, 2, {"in", "out", "model", "scale", "scale-all", "novelty", "prune-age",
                            "prune-support", "refactor-every", "min-scale"});
  std::unique_ptr<engine::IncrementalGmm> model;
  if (o.has("model")) {
    if (o.has("scale") || o.has("scale-all")) throw UsageError("--model continues a model: its options stand, drop --scale");
    model = std::make_unique<engine::IncrementalGmm>(DecodeModel(ParseJson(io.ReadAll(o.get("model")))));
  }
  long rows = 0;
  const std::string source = o.get("in");
  const std::string where = source == "-" ? std::string("stdin") : source;
  // Without --scale the first kScaleRows rows are read first and set it (InitialScaleFromData).
  constexpr std::size_t kScaleRows = 200;
  const bool scale_from_data = !model && !o.has("scale") && !o.has("scale-all");
  std::vector<engine::Vector> pending;
  const auto make_model = [&](const engine::Vector& x) {
    engine::IncrementalGmmOptions opts;
    if (o.has("scale")) {
      const auto s = ParseNumberList(o.get("scale"), "--scale");
      if (static_cast<Eigen::Index>(s.size()) != x.size()) {
        throw std::invalid_argument("--scale has " + std::to_string(s.size()) + " entries but the CSV has " +
                                    std::to_string(x.size()) + " columns");
      }
      opts.initial_scale = Eigen::Map<const engine::Vector>(s.data(), x.size());
    } else if (o.has("scale-all")) {
      opts.initial_scale = engine::Vector::Constant(x.size(), o.number("scale-all", 1));
    } else {
      opts.initial_scale = engine::InitialScaleFromData(pending);
    }
    if (o.has("min-scale")) {
      const auto s = ParseNumberList(o.get("min-scale"), "--min-scale");
      if (static_cast<Eigen::Index>(s.size()) != x.size()) throw std::invalid_argument("--min-scale needs one entry per column");
      opts.min_scale = Eigen::Map<const engine::Vector>(s.data(), x.size());
    }
    opts.novelty_quantile = o.number("novelty", opts.novelty_quantile);
    opts.prune_min_age = o.integer("prune-age", opts.prune_min_age, 0, 1L << 40);
    opts.prune_min_support = o.number("prune-support", opts.prune_min_support);
    opts.refactor_every = static_cast<int>(o.integer("refactor-every", opts.refactor_every, 0, 1 << 30));
    model = std::make_unique<engine::IncrementalGmm>(opts);
  };
  const auto learn = [&](const engine::Vector& x, int line) {
    if (!model) make_model(x);
    if (x.size() != model->dim()) {
      throw std::invalid_argument(where + ":" + std::to_string(line) + ": row has " + std::to_string(x.size()) +
                                  " columns, the model has " + std::to_string(model->dim()) + " dimensions");
    }
    model->Update(x);
    ++rows;
  };
  const auto flush = [&] {
    if (!model) make_model(pending.front());  // the scale from these rows
    const std::vector<engine::Vector> first = std::move(pending);
    pending.clear();
    for (const engine::Vector& x : first) learn(x, 0);
  };
  ForEachCsvRow(io.Input(source), where, [&](const engine::Vector& x, int line) {
    if (scale_from_data && !model) {
      if (!pending.empty() && x.size() != pending.front().size()) {
        throw std::invalid_argument(where + ":" + std::to_string(line) + ": row has " + std::to_string(x.size()) +
                                    " columns, the first row has " + std::to_string(pending.front().size()));
      }
      pending.push_back(x);
      if (pending.size() == kScaleRows) flush();
      return;
    }
    learn(x, line);
  });
  const std::size_t scale_rows = scale_from_data ? std::min<std::size_t>(static_cast<std::size_t>(rows) + pending.size(), kScaleRows) : 0;
  if (!pending.empty()) flush();
  if (!model) throw std::invalid_argument("no data rows in " + source);
  json out = EncodeModel(*model);
  if (scale_from_data) {
    // Said in the model, so a reader knows where its scale came from (decoders ignore it).
    out["options"]["initial_scale_from"] = "data: 1.4826 × the median absolute deviation of each column over the first " +
                                           std::to_string(scale_rows) + " rows (no --scale given)";
    err << "notereach: no --scale: initial scale from the first " << scale_rows << " rows' robust spread ("
        << out["options"]["initial_scale"].dump() << ")\n";
  }
  io.Write(o.get("out", "-"), Dump(out));
  err << "notereach: fitted " << rows << " rows: " << model->num_components() << " components, "
      << model->num_samples() << " samples in all\n";
  return 0;
}

int GmmCondition(const std::vector<std::string>& args, Io& io) {
  const Options o(args, 2, {"model", "given", "values", "mapping", "decades", "out"});
  if (!o.has("given")) throw UsageError("missing option --given");
  const auto [cond, dims] = MaybeCondition(LoadMixture(io, o), o);
  io.Write(o.get("out", "-"), Dump(EncodeMixture(cond, dims)));
  return 0;
}

int GmmSample(const std::vector<std::string>& args, Io& io) {
  const Options o(args, 2, {"model", "n", "seed", "given", "values", "mapping", "decades", "out"});
  const auto [gmm, dims] = MaybeCondition(LoadMixture(io, o), o);
  const long n = o.integer("n", 100, 0, 10'000'000);
  std::mt19937_64 rng(static_cast<std::uint64_t>(o.integer("seed", 1, 0, 1L << 62)));
  const engine::MixtureSampler sampler(gmm);
  std::ostringstream csv;
  csv << std::setprecision(17);
  for (std::size_t i = 0; i < dims.size(); ++i) csv << (i ? "," : "") << "x" << dims[i];
  csv << "\n";
  for (long i = 0; i < n; ++i) {
    const engine::Vector x = sampler.Draw(rng);
    for (Eigen::Index k = 0; k < x.size(); ++k) csv << (k ? "," : "") << x[k];
    csv << "\n";
  }
  io.Write(o.get("out", "-"), csv.str());
  return 0;
}

int GmmScore(const std::vector<std::string>& args, Io& io) {
  const Options o(args, 2, {"model", "in", "out"});
  const engine::GaussianMixture gmm = LoadMixture(io, o);
  const std::string source = o.get("in");
  std::ostringstream csv;
  csv << std::setprecision(17) << "log_density\n";
  ForEachCsvRow(io.Input(source), source == "-" ? "stdin" : source, [&](const engine::Vector& x, int line) {
    if (x.size() != gmm.dim()) {
      throw std::invalid_argument(source + ":" + std::to_string(line) + ": row has " + std::to_string(x.size()) +
                                  " columns, the model has " + std::to_string(gmm.dim()) + " dimensions");
    }
    csv << engine::LogDensity(gmm, x) << "\n";
  });
  io.Write(o.get("out", "-"), csv.str());
  return 0;
}

int GmmEntropy(const std::vector<std::string>& args, Io& io) {
  const Options o(args, 2, {"model", "given", "values", "mapping", "decades", "x-dims", "goals", "out"});
  json out;
  if (o.has("goals") || o.has("x-dims")) {
    if (o.has("given")) throw UsageError("use either --given/--values or --x-dims/--goals");
    const json j = ParseJson(io.ReadAll(o.get("model")));
    const engine::IncrementalGmm model = DecodeModel(j);
    const engine::Indices x_dims = ParseIndexList(o.get("x-dims"), "--x-dims");
    const std::string goals_path = o.get("goals");
    const engine::Matrix goals = ReadCsvMatrix(io.Input(goals_path), goals_path);
    std::vector<engine::Vector> g;
    for (Eigen::Index i = 0; i < goals.rows(); ++i) g.push_back(goals.row(i).transpose());
    const engine::EntropyScorer scorer(model, x_dims, g, ParseWeights(o));
    out = {{"entropy_upper_bound", scorer.entropy()}, {"goals", goals.rows()}, {"x_dims", x_dims},
           {"combination", "log|G| + mean over goals of the bound of p(X|S=g)"}};
  } else {
    const auto [gmm, dims] = MaybeCondition(LoadMixture(io, o), o);
    out = {{"entropy_upper_bound", engine::EntropyUpperBound(gmm)}, {"dims", dims}, {"components", gmm.size()}};
  }
  io.Write(o.get("out", "-"), Dump(out));
  return 0;
}

int Bench(const std::vector<std::string>& args, Io& io, std::ostream& err) {
  if (args.size() >= 2 && args[1] == "world") {
    const Options o(args, 2, {"audio-s", "reaches", "steps", "seed", "out"});
    BenchWorldOptions w;
    w.audio_s = o.number("audio-s", w.audio_s);
    if (!(w.audio_s >= 1 && w.audio_s <= 3600)) throw UsageError("--audio-s must lie in [1, 3600]");
    w.reaches = static_cast<int>(o.integer("reaches", w.reaches, 1, 100000));
    w.steps = static_cast<int>(o.integer("steps", w.steps, 1, 100000));
    w.seed = static_cast<std::uint64_t>(o.integer("seed", 1, 0, 1L << 62));
    io.Write(o.get("out", "-"), Dump(BenchWorld(w, &err)));
    return 0;
  }
  if (args.size() < 2 || args[1] != "engine") throw UsageError("bench needs a target: engine or world");
  const Options o(args, 2, {"budget-ms", "components", "dim-s", "seed", "out"});
  BenchEngineOptions b;
  b.budget_ms = o.number("budget-ms", b.budget_ms);
  if (!(b.budget_ms > 0 && b.budget_ms <= 60000)) throw UsageError("--budget-ms must lie in (0, 60000]");
  b.components = static_cast<int>(o.integer("components", b.components, 1, 1000));
  b.dim_s = static_cast<int>(o.integer("dim-s", b.dim_s, 1, 500));
  b.seed = static_cast<std::uint64_t>(o.integer("seed", 1, 0, 1L << 62));
  io.Write(o.get("out", "-"), Dump(BenchEngine(b, &err)));
  return 0;
}

// The usage entries of one command ("experiment calibration", "serve", "gmm"...): each entry is
// a line indented by two spaces and the more deeply indented lines that follow it. Everything if
// no entry matches.
std::string UsageOf(const std::vector<std::string>& args) {
  std::string prefix = "  " + args[0];
  if (args.size() > 1 && args[1].rfind("-", 0) != 0) prefix += " " + args[1];
  std::istringstream lines(kUsage);
  std::string line, picked;
  bool in_entry = false;
  while (std::getline(lines, line)) {
    const bool entry = line.size() > 2 && line.compare(0, 2, "  ") == 0 && line[2] != ' ';
    if (entry) {
      in_entry = line.compare(0, prefix.size(), prefix) == 0 &&
                 (line.size() == prefix.size() || line[prefix.size()] == ' ');
    } else if (line.rfind("   ", 0) != 0) {
      in_entry = false;
    }
    if (in_entry) picked += line + "\n";
  }
  return picked.empty() ? std::string(kUsage) : "usage: notereach " + prefix.substr(2) + " [OPTIONS]\n" + picked;
}

}  // namespace

int RunCli(const std::vector<std::string>& args, std::istream& in, std::ostream& out, std::ostream& err) {
  Io io(in, out);
  try {
    if (args.empty() || args[0] == "help" || args[0] == "--help" || args[0] == "-h") {
      (args.empty() ? err : out) << kUsage;
      return args.empty() ? 2 : 0;
    }
    // `notereach COMMAND ... --help` describes that command.
    if (std::find_if(args.begin(), args.end(), [](const std::string& a) { return a == "--help" || a == "-h"; }) !=
        args.end()) {
      out << UsageOf(args);
      return 0;
    }
    if (args[0] == "--version") {
      out << "notereach 0.1.0\n";
      return 0;
    }
    if (args[0] == "gmm") {
      const std::string sub = args.size() > 1 ? args[1] : "";
      if (sub == "fit") return GmmFit(args, io, err);
      if (sub == "condition") return GmmCondition(args, io);
      if (sub == "sample") return GmmSample(args, io);
      if (sub == "score") return GmmScore(args, io);
      if (sub == "entropy") return GmmEntropy(args, io);
      throw UsageError("gmm needs a subcommand: fit, condition, sample, score, entropy");
    }
    if (args[0] == "world") return cli::RunWorld(args, io, err);
    if (args[0] == "experiment") return cli::RunExperiment(args, io, err);
    if (args[0] == "bench") return Bench(args, io, err);
    if (args[0] == "serve") return cli::RunServe(args, io, err);
    if (args[0] == "healthcheck") return cli::RunHealthcheck(args, io, err);
    throw UsageError("unknown command '" + args[0] + "' (try 'notereach help')");
  } catch (const UsageError& e) {
    err << "notereach: error: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    err << "notereach: error: " << e.what() << "\n";
    return 1;
  }
}

int RunCli(int argc, char** argv) {
  std::vector<std::string> args(argv + 1, argv + argc);
  return RunCli(args, std::cin, std::cout, std::cerr);
}

}  // namespace notereach::server
