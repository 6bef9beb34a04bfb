#include "codec/run_results.h"

#include <cmath>
#include <limits>
#include <string>

#include "codec/json_fields.h"

namespace notereach::server {

using nlohmann::json;

namespace {

// ---- scalars: doubles exactly, NaN and ±∞ by name ----

json Num(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return v;
}

const json& At(const json& j, const char* key) {
  if (!j.is_object()) throw FieldError(std::string(key) + ": the enclosing value must be an object");
  const auto it = j.find(key);
  if (it == j.end()) throw FieldError(std::string(key) + ": missing");
  return *it;
}

double ToNum(const json& v, const char* key) {
  if (v.is_number()) return v.get<double>();
  if (v.is_string()) {
    const std::string& s = v.get_ref<const std::string&>();
    if (s == "nan") return std::numeric_limits<double>::quiet_NaN();
    if (s == "inf") return std::numeric_limits<double>::infinity();
    if (s == "-inf") return -std::numeric_limits<double>::infinity();
  }
  throw FieldError(std::string(key) + ": must be a number, \"nan\", \"inf\" or \"-inf\", got " + Shown(v));
}

double GetNum(const json& j, const char* key) { return ToNum(At(j, key), key); }

long long GetInt(const json& j, const char* key) {
  const json& v = At(j, key);
  if (!v.is_number_integer()) throw FieldError(std::string(key) + ": must be an integer, got " + Shown(v));
  return v.get<long long>();
}

std::uint64_t GetU64(const json& j, const char* key) {
  const json& v = At(j, key);
  if (!v.is_number_unsigned() && !(v.is_number_integer() && v.get<long long>() >= 0)) {
    throw FieldError(std::string(key) + ": must be an unsigned integer, got " + Shown(v));
  }
  return v.get<std::uint64_t>();
}

int GetI(const json& j, const char* key) { return static_cast<int>(GetInt(j, key)); }

bool GetBool(const json& j, const char* key) {
  const json& v = At(j, key);
  if (!v.is_boolean()) throw FieldError(std::string(key) + ": must be true or false, got " + Shown(v));
  return v.get<bool>();
}

std::string GetStr(const json& j, const char* key) {
  const json& v = At(j, key);
  if (!v.is_string()) throw FieldError(std::string(key) + ": must be a string, got " + Shown(v));
  return v.get<std::string>();
}

const json& GetArr(const json& j, const char* key) {
  const json& v = At(j, key);
  if (!v.is_array()) throw FieldError(std::string(key) + ": must be an array, got " + Shown(v));
  return v;
}

json Nums(const std::vector<double>& v) {
  json a = json::array();
  for (double x : v) a.push_back(Num(x));
  return a;
}
std::vector<double> GetNums(const json& j, const char* key) {
  std::vector<double> v;
  for (const json& x : GetArr(j, key)) v.push_back(ToNum(x, key));
  return v;
}

json Table(const std::vector<std::vector<double>>& t) {
  json a = json::array();
  for (const auto& row : t) a.push_back(Nums(row));
  return a;
}
std::vector<std::vector<double>> GetTable(const json& j, const char* key) {
  std::vector<std::vector<double>> t;
  for (const json& row : GetArr(j, key)) {
    if (!row.is_array()) throw FieldError(std::string(key) + ": must be an array of arrays");
    std::vector<double>& r = t.emplace_back();
    for (const json& x : row) r.push_back(ToNum(x, key));
  }
  return t;
}

json Vec(const Eigen::Vector2d& p) { return json::array({Num(p.x()), Num(p.y())}); }
Eigen::Vector2d ToVec(const json& v, const char* key) {
  if (!v.is_array() || v.size() != 2) throw FieldError(std::string(key) + ": must be [x, y], got " + Shown(v));
  return {ToNum(v[0], key), ToNum(v[1], key)};
}
Eigen::Vector2d GetVec(const json& j, const char* key) { return ToVec(At(j, key), key); }

json OptInt(const std::optional<int>& v) { return v ? json(*v) : json(nullptr); }
std::optional<int> GetOptInt(const json& j, const char* key) {
  if (At(j, key).is_null()) return std::nullopt;
  return GetI(j, key);
}

template <typename T, typename Encode>
json List(const std::vector<T>& v, Encode encode) {
  json a = json::array();
  for (const T& x : v) a.push_back(encode(x));
  return a;
}
template <typename T, typename Decode>
std::vector<T> GetList(const json& j, const char* key, Decode decode) {
  std::vector<T> v;
  for (const json& x : GetArr(j, key)) v.push_back(decode(x));
  return v;
}

// ---- the pieces the results are made of ----

json Encode(const lab::ModelDiagnosis& d) {
  return {{"components", d.components},       {"mixed_components", d.mixed_components},
          {"mixed_share", Num(d.mixed_share)}, {"max_keys_per_component", d.max_keys_per_component},
          {"goal_spread_mm", Nums(d.goal_spread_mm)}, {"estimated_map", Nums(d.estimated_map)}};
}
lab::ModelDiagnosis DecodeDiagnosis(const json& j) {
  lab::ModelDiagnosis d;
  d.components = GetI(j, "components");
  d.mixed_components = GetI(j, "mixed_components");
  d.mixed_share = GetNum(j, "mixed_share");
  d.max_keys_per_component = GetI(j, "max_keys_per_component");
  d.goal_spread_mm = GetNums(j, "goal_spread_mm");
  d.estimated_map = GetNums(j, "estimated_map");
  return d;
}

json Encode(const lab::GoalSnapshot& g) {
  return {{"goal", {{"note", g.goal.note}, {"duration_s", Num(g.goal.duration_s)}}},
          {"positions", List(g.positions, Vec)},
          {"estimated_precision", Num(g.estimated_precision)},
          {"real_precision", Num(g.real_precision)}};
}
lab::GoalSnapshot DecodeGoalSnapshot(const json& j) {
  lab::GoalSnapshot g;
  const json& goal = At(j, "goal");
  g.goal = sim::Sound{GetStr(goal, "note"), GetNum(goal, "duration_s")};
  g.positions = GetList<Eigen::Vector2d>(j, "positions", [](const json& v) { return ToVec(v, "positions"); });
  g.estimated_precision = GetNum(j, "estimated_precision");
  g.real_precision = GetNum(j, "real_precision");
  return g;
}

json Encode(const lab::Snapshot& s) {
  return {{"samples", s.samples}, {"num_components", s.num_components},
          {"goals", List(s.goals, [](const lab::GoalSnapshot& g) { return Encode(g); })}};
}
lab::Snapshot DecodeSnapshot(const json& j) {
  lab::Snapshot s;
  s.samples = GetI(j, "samples");
  s.num_components = GetI(j, "num_components");
  s.goals = GetList<lab::GoalSnapshot>(j, "goals", DecodeGoalSnapshot);
  return s;
}

json Encode(const lab::BodyTest& t) {
  return {{"start_plain", Vec(t.start_plain)},         {"goal", Vec(t.goal)},
          {"movement_time_s", Num(t.movement_time_s)}, {"predicted_error", Vec(t.predicted_error)},
          {"error_plain", Vec(t.error_plain)},         {"start_corrected", Vec(t.start_corrected)},
          {"command", Vec(t.command)},                 {"error_corrected", Vec(t.error_corrected)}};
}
lab::BodyTest DecodeBodyTest(const json& j) {
  lab::BodyTest t;
  t.start_plain = GetVec(j, "start_plain");
  t.goal = GetVec(j, "goal");
  t.movement_time_s = GetNum(j, "movement_time_s");
  t.predicted_error = GetVec(j, "predicted_error");
  t.error_plain = GetVec(j, "error_plain");
  t.start_corrected = GetVec(j, "start_corrected");
  t.command = GetVec(j, "command");
  t.error_corrected = GetVec(j, "error_corrected");
  return t;
}

json Encode(const engine::BodySample& s) {
  return {{"start", Vec(s.start)}, {"goal", Vec(s.goal)}, {"movement_time_s", Num(s.movement_time_s)},
          {"reached", Vec(s.reached)}, {"time_s", Num(s.time_s)}};
}
engine::BodySample DecodeBodySample(const json& j) {
  engine::BodySample s;
  s.start = GetVec(j, "start");
  s.goal = GetVec(j, "goal");
  s.movement_time_s = GetNum(j, "movement_time_s");
  s.reached = GetVec(j, "reached");
  s.time_s = GetNum(j, "time_s");
  return s;
}

json Encode(const lab::PairAttempt& a) {
  return {{"from", a.from},
          {"to", a.to},
          {"estimated", Num(a.estimated)},
          {"on_time", Num(a.on_time)},
          {"success", a.success},
          {"movement_time_s", Num(a.movement_time_s)},
          {"time_available_s", Num(a.time_available_s)},
          {"start_K", Vec(a.start_K)},
          {"target_K", Vec(a.target_K)},
          {"command_K", Vec(a.command_K)},
          {"touch_K", Vec(a.touch_K)},
          {"think_s", Num(a.think_s)},
          {"repetition", a.repetition}};
}
lab::PairAttempt DecodePairAttempt(const json& j) {
  lab::PairAttempt a;
  a.from = GetI(j, "from");
  a.to = GetI(j, "to");
  a.estimated = GetNum(j, "estimated");
  a.on_time = GetNum(j, "on_time");
  a.success = GetBool(j, "success");
  a.movement_time_s = GetNum(j, "movement_time_s");
  a.time_available_s = GetNum(j, "time_available_s");
  a.start_K = GetVec(j, "start_K");
  a.target_K = GetVec(j, "target_K");
  a.command_K = GetVec(j, "command_K");
  a.touch_K = GetVec(j, "touch_K");
  a.think_s = GetNum(j, "think_s");
  a.repetition = GetI(j, "repetition");
  return a;
}

json Encode(const lab::SequenceAttempt& q) { return {{"pairs_succeeded", q.pairs_succeeded}, {"success", q.success}}; }
lab::SequenceAttempt DecodeSequenceAttempt(const json& j) {
  return lab::SequenceAttempt{.pairs_succeeded = GetI(j, "pairs_succeeded"), .success = GetBool(j, "success")};
}

json Encode(const lab::PairEstimate& p) {
  return {{"from", p.from}, {"to", p.to}, {"success", Num(p.success)}, {"target_precision", Num(p.target_precision)},
          {"time_available_s", Num(p.time_available_s)}, {"reach_time_s", Num(p.reach_time_s)},
          {"reach_time_sd_s", Num(p.reach_time_sd_s)}, {"text", p.text}};
}
lab::PairEstimate DecodePairEstimate(const json& j) {
  lab::PairEstimate p;
  p.from = GetI(j, "from");
  p.to = GetI(j, "to");
  p.success = GetNum(j, "success");
  p.target_precision = GetNum(j, "target_precision");
  p.time_available_s = GetNum(j, "time_available_s");
  p.reach_time_s = GetNum(j, "reach_time_s");
  p.reach_time_sd_s = GetNum(j, "reach_time_sd_s");
  p.text = GetStr(j, "text");
  return p;
}

}  // namespace

// ---- the per-run results ----

json EncodeRun(const lab::PrecisionRun& r) {
  return {{"strategy", r.strategy},
          {"run", r.run},
          {"seed", r.seed},
          {"real_precision", Nums(r.real_precision)},
          {"estimated_precision", Nums(r.estimated_precision)},
          {"samples_to_target", r.samples_to_target},
          {"diagnosis", List(r.diagnosis, [](const lab::ModelDiagnosis& d) { return Encode(d); })},
          {"real_by_goal", Table(r.real_by_goal)},
          {"estimated_by_goal", Table(r.estimated_by_goal)},
          {"mean_candidates_scored", Num(r.mean_candidates_scored)},
          {"mean_think_s", Num(r.mean_think_s)}};
}
void DecodeRun(const json& j, lab::PrecisionRun& r) {
  r.strategy = GetStr(j, "strategy");
  r.run = GetI(j, "run");
  r.seed = GetU64(j, "seed");
  r.real_precision = GetNums(j, "real_precision");
  r.estimated_precision = GetNums(j, "estimated_precision");
  r.samples_to_target = GetI(j, "samples_to_target");
  r.diagnosis = GetList<lab::ModelDiagnosis>(j, "diagnosis", DecodeDiagnosis);
  r.real_by_goal = GetTable(j, "real_by_goal");
  r.estimated_by_goal = GetTable(j, "estimated_by_goal");
  r.mean_candidates_scored = GetNum(j, "mean_candidates_scored");
  r.mean_think_s = GetNum(j, "mean_think_s");
}

json EncodeRun(const lab::SnapshotRun& r) {
  return {{"run", r.run}, {"seed", r.seed}, {"stages", List(r.stages, [](const lab::Snapshot& s) { return Encode(s); })}};
}
void DecodeRun(const json& j, lab::SnapshotRun& r) {
  r.run = GetI(j, "run");
  r.seed = GetU64(j, "seed");
  r.stages = GetList<lab::Snapshot>(j, "stages", DecodeSnapshot);
}

json EncodeRun(const lab::ProgressReport& r) {
  return {{"run", r.run},
          {"seed", r.seed},
          {"real_precision", Nums(r.real_precision)},
          {"estimated_precision", Nums(r.estimated_precision)},
          {"real_derivative", Nums(r.real_derivative)},
          {"estimated_derivative", Nums(r.estimated_derivative)},
          {"derivative_correlation", Num(r.derivative_correlation)},
          {"precision_correlation", Num(r.precision_correlation)},
          {"estimated_plateau", OptInt(r.estimated_plateau)},
          {"real_plateau", OptInt(r.real_plateau)},
          {"samples_to_target", r.samples_to_target},
          {"diagnosis", List(r.diagnosis, [](const lab::ModelDiagnosis& d) { return Encode(d); })},
          {"real_by_goal", Table(r.real_by_goal)},
          {"estimated_by_goal", Table(r.estimated_by_goal)}};
}
void DecodeRun(const json& j, lab::ProgressReport& r) {
  r.run = GetI(j, "run");
  r.seed = GetU64(j, "seed");
  r.real_precision = GetNums(j, "real_precision");
  r.estimated_precision = GetNums(j, "estimated_precision");
  r.real_derivative = GetNums(j, "real_derivative");
  r.estimated_derivative = GetNums(j, "estimated_derivative");
  r.derivative_correlation = GetNum(j, "derivative_correlation");
  r.precision_correlation = GetNum(j, "precision_correlation");
  r.estimated_plateau = GetOptInt(j, "estimated_plateau");
  r.real_plateau = GetOptInt(j, "real_plateau");
  r.samples_to_target = GetI(j, "samples_to_target");
  r.diagnosis = GetList<lab::ModelDiagnosis>(j, "diagnosis", DecodeDiagnosis);
  r.real_by_goal = GetTable(j, "real_by_goal");
  r.estimated_by_goal = GetTable(j, "estimated_by_goal");
}

json EncodeRun(const lab::BodyRun& r) {
  json learnt = json::array();
  for (const bool b : r.learnt) learnt.push_back(b);
  return {{"run", r.run},
          {"seed", r.seed},
          {"error_without_mm", Nums(r.error_without_mm)},
          {"error_with_mm", Nums(r.error_with_mm)},
          {"time_error_without_s", Nums(r.time_error_without_s)},
          {"time_error_with_s", Nums(r.time_error_with_s)},
          {"tests", List(r.tests, [](const lab::BodyTest& t) { return Encode(t); })},
          {"training", List(r.training, [](const engine::BodySample& s) { return Encode(s); })},
          {"learnt", learnt}};
}
void DecodeRun(const json& j, lab::BodyRun& r) {
  r.run = GetI(j, "run");
  r.seed = GetU64(j, "seed");
  r.error_without_mm = GetNums(j, "error_without_mm");
  r.error_with_mm = GetNums(j, "error_with_mm");
  r.time_error_without_s = GetNums(j, "time_error_without_s");
  r.time_error_with_s = GetNums(j, "time_error_with_s");
  r.tests = GetList<lab::BodyTest>(j, "tests", DecodeBodyTest);
  r.training = GetList<engine::BodySample>(j, "training", DecodeBodySample);
  r.learnt.clear();
  for (const json& b : GetArr(j, "learnt")) {
    if (!b.is_boolean()) throw FieldError("learnt: must be an array of true/false");
    r.learnt.push_back(b.get<bool>());
  }
}

json EncodeRun(const lab::ImitationRun& r) {
  const auto attempts = [](const std::vector<lab::PairAttempt>& v) { return List(v, [](const lab::PairAttempt& a) { return Encode(a); }); };
  const auto sequences = [](const std::vector<lab::SequenceAttempt>& v) {
    return List(v, [](const lab::SequenceAttempt& q) { return Encode(q); });
  };
  return {{"run", r.run},
          {"seed", r.seed},
          {"without", attempts(r.without)},
          {"with", attempts(r.with)},
          {"sequences_without", sequences(r.sequences_without)},
          {"sequences_with", sequences(r.sequences_with)},
          {"self",
           {{"estimated_precision", Nums(r.self.estimated_precision)},
            {"pairs", List(r.self.pairs, [](const lab::PairEstimate& p) { return Encode(p); })},
            {"sequence_success", Num(r.self.sequence_success)},
            {"sequence_text", r.self.sequence_text}}},
          {"practice_forecasts", List(r.practice_forecasts, [](const lab::SuccessForecast& f) { return EncodeForecast(f); })}};
}
void DecodeRun(const json& j, lab::ImitationRun& r) {
  r.run = GetI(j, "run");
  r.seed = GetU64(j, "seed");
  r.without = GetList<lab::PairAttempt>(j, "without", DecodePairAttempt);
  r.with = GetList<lab::PairAttempt>(j, "with", DecodePairAttempt);
  r.sequences_without = GetList<lab::SequenceAttempt>(j, "sequences_without", DecodeSequenceAttempt);
  r.sequences_with = GetList<lab::SequenceAttempt>(j, "sequences_with", DecodeSequenceAttempt);
  const json& self = At(j, "self");
  r.self.estimated_precision = GetNums(self, "estimated_precision");
  r.self.pairs = GetList<lab::PairEstimate>(self, "pairs", DecodePairEstimate);
  r.self.sequence_success = GetNum(self, "sequence_success");
  r.self.sequence_text = GetStr(self, "sequence_text");
  r.practice_forecasts = GetList<lab::SuccessForecast>(j, "practice_forecasts", DecodeForecast);
}

// ---- a forecast practice made (shards and a session's journal share this one definition) ----

json EncodeForecast(const lab::SuccessForecast& f) {
  return {{"goal", f.goal},
          {"estimated", Num(f.estimated)},
          {"heard_goal", f.heard_goal},
          {"rehearsal", f.rehearsal},
          {"from_previous_goal", f.from_previous_goal},
          {"after_rehearsal", f.after_rehearsal},
          {"start", Vec(f.start_K)},
          {"deadline_s", Num(f.deadline_s)},
          {"movement_time_s", Num(f.movement_time_s)},
          {"command", Vec(f.command_K)},
          {"target", Vec(f.target_K)},
          {"played_oracle", {{"note", f.played_oracle.note}, {"duration_s", Num(f.played_oracle.duration_s)}}}};
}

lab::SuccessForecast DecodeForecast(const json& j) {
  lab::SuccessForecast f;
  f.goal = GetI(j, "goal");
  f.estimated = GetNum(j, "estimated");
  f.heard_goal = GetBool(j, "heard_goal");
  // Optional, for records written before them (a session's journal keeps its old records): before
  // issue 13's rehearsal flags, not a rehearsal; before its fifth round, no state (deadline 0: the
  // self-evaluation then draws one); before its seventh, no movement time; before its fourteenth, no command or target; no oracle in a record
  // that never had one.
  const auto flag = [&j](const char* key) { return j.contains(key) && GetBool(j, key); };
  f.rehearsal = flag("rehearsal");
  f.from_previous_goal = flag("from_previous_goal");
  f.after_rehearsal = flag("after_rehearsal");
  if (j.contains("start")) f.start_K = GetVec(j, "start");
  if (j.contains("deadline_s")) f.deadline_s = GetNum(j, "deadline_s");
  if (j.contains("movement_time_s")) f.movement_time_s = GetNum(j, "movement_time_s");
  if (j.contains("command")) f.command_K = GetVec(j, "command");
  if (j.contains("target")) f.target_K = GetVec(j, "target");
  if (j.contains("played_oracle")) {
    const json& played = At(j, "played_oracle");
    f.played_oracle = sim::Sound{GetStr(played, "note"), GetNum(played, "duration_s")};
  }
  return f;
}

}  // namespace notereach::server
