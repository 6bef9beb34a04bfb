#include "app/teaching_session.h"

#include <algorithm>
#include <cmath>
#include <future>
#include <map>
#include <set>
#include <stdexcept>

#include "app/session_records.h"
#include "app/work_pool.h"
#include "notereach/engine/plateau_detector.h"
#include "notereach/lab/body.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/self_evaluation.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/wav.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

std::string Hex16(std::uint64_t v) {
  static const char* digits = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 15; i >= 0; --i, v >>= 4) s[static_cast<std::size_t>(i)] = digits[v & 15];
  return s;
}

using store::NowMs;  // the one wall clock of stored rows

using records::BodySampleFrom;
using records::BodySampleJson;
using records::DeadlineSampleFrom;
using records::DeadlineSampleJson;
using records::Point;
using records::ResidualsFrom;
using records::ResidualsJson;
using records::ToPoint;
using records::ToVec;
using records::Vec;

double Mean(const std::vector<double>& v) {
  if (v.empty()) return 0;
  double s = 0;
  for (double x : v) s += x;
  return s / static_cast<double>(v.size());
}

// One BoF model per (layout, timbre, seed): learning it is the slowest part of building a world
// (seconds on a layout with long notes), and it is a pure function of those (lab::LearnWorldBof).
// Sessions that need the same one at once wait for one computation.
std::shared_ptr<const lab::BagOfFeatures> CachedBof(const lab::WorldOptions& o, const std::string& layout_key) {
  using Bof = std::shared_ptr<const lab::BagOfFeatures>;
  static std::mutex mutex;
  static std::map<std::string, std::shared_future<Bof>> cache;
  const std::string key = layout_key + "|" + sim::TimbreName(o.timbre) + "|" + std::to_string(o.seed);
  std::promise<Bof> promise;
  std::shared_future<Bof> future;
  bool mine = false;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (auto it = cache.find(key); it != cache.end()) {
      future = it->second;
    } else {
      if (cache.size() > 64) cache.clear();  // bounded; rebuilding is only slow, never wrong
      future = promise.get_future().share();
      cache.emplace(key, future);
      mine = true;
    }
  }
  if (mine) {
    try {
      promise.set_value(lab::LearnWorldBof(o));
    } catch (...) {
      promise.set_exception(std::current_exception());
      std::lock_guard<std::mutex> lock(mutex);
      cache.erase(key);  // a later session tries again
    }
  }
  return future.get();
}

lab::InstrumentOptions SessionInstrumentOptions() {
  lab::InstrumentOptions o;
  o.keep_candidates = 64;
  return o;
}

// The planner of a teaching session decides within a note in real time: fewer candidates and
// landing draws than the experiments' defaults (which score offline).
lab::ImitationOptions SessionImitationOptions() {
  lab::ImitationOptions o;
  o.candidates = 6;
  o.end_samples = 12;
  return o;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Published models: what readers see, swapped atomically after each sample.

struct TeachingSession::Published {
  std::shared_ptr<const lab::InstrumentLearner> learner;  // null before the demonstration
  std::shared_ptr<const engine::BodyModel> body;
  std::int64_t instrument_samples = 0, body_samples = 0, trials = 0;
  std::vector<sim::Sound> demonstration;
  std::vector<double> goal_durations_s;
  sim::ControllerOptions controller;

  // What an evaluation is computed from: it stays valid while these are unchanged.
  std::tuple<std::int64_t, std::int64_t, std::int64_t> evaluation_key() const {
    return {instrument_samples, body_samples, trials};
  }
};

TeachingSession::TeachingSession(std::string id, SessionConfig config, store::Store& store, Emit emit,
                                 SessionLimits limits)
    : id_(std::move(id)),
      config_(std::move(config)),
      store_(store),
      emit_(std::move(emit)),
      limits_(limits),
      body_(std::make_unique<engine::BodyModel>(lab::LabBodyModelOptions())),
      eval_rng_(config_.seed * 0x9e3779b97f4a7c15ull + 17) {
  Publish();
}

TeachingSession::~TeachingSession() { Shutdown(); }

void TeachingSession::EnsureWorld() {
  if (world_) return;
  lab::WorldOptions o;
  o.layout = config_.layout;
  o.timbre = config_.timbre;
  o.seed = config_.seed;
  const std::string key = config_.custom_layout ? EncodeLayout(config_.layout).dump() : config_.layout_name;
  world_ = std::make_unique<lab::SimWorld>(o, CachedBof(o, key));
  // Every event and every physics step of a reach asks: a stop is honoured within a step, even
  // by a loop that never reaches a sample (exploration that hears nothing, issue 14).
  world_->set_interrupt([this] { return stop_.load(std::memory_order_relaxed); });
}

void TeachingSession::Publish() {
  auto p = std::make_shared<Published>();
  if (learner_) p->learner = std::make_shared<const lab::InstrumentLearner>(*learner_);
  p->body = std::make_shared<const engine::BodyModel>(*body_);
  p->instrument_samples = instrument_seq_;
  p->body_samples = body_seq_;
  p->trials = trial_seq_;
  p->demonstration = demonstration_;
  p->goal_durations_s = goal_durations_s_;
  p->controller = sim::ControllerOptions{};
  if (world_) p->controller = world_->controller_options();
  std::lock_guard<std::mutex> lock(mutex_);
  published_ = std::move(p);
}

void TeachingSession::SetPhase(const std::string& phase) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase_ = phase;
  }
  store_.SetPhase(id_, phase);
}

// ---------------------------------------------------------------------------------------------
// Restore after a restart: snapshot + replay.

void TeachingSession::Restore() {
  std::lock_guard<std::mutex> job(job_mutex_);
  RestoreLocked();
}

void TeachingSession::ResyncIfNeeded() {
  // job_mutex_ held, no job running.
  if (!resync_) return;
  learner_.reset();
  body_ = std::make_unique<engine::BodyModel>(lab::LabBodyModelOptions());
  demonstration_.clear();
  goal_durations_s_.clear();
  RestoreLocked();  // throws StoreError if the store cannot be read either; resync_ stays set
  resync_ = false;
}

void TeachingSession::RestoreLocked() {
  const auto row = store_.GetSession(id_);
  if (!row) throw std::runtime_error("session " + id_ + " is not stored");
  if (const auto demo = store_.GetDemonstration(id_)) {
    const json g = json::parse(demo->goals_json);
    std::vector<Eigen::VectorXd> goals;
    for (const json& v : g.at("goals")) goals.push_back(ToVec(v));
    demonstration_ = sim::ParseSequence(demo->sequence);
    goal_durations_s_.clear();
    for (const auto& v : goals) goal_durations_s_.push_back(lab::IoiSeconds(v));
    learner_ = std::make_unique<lab::InstrumentLearner>(goals, config_.layout, SessionInstrumentOptions());
  }
  std::int64_t after = 0;
  if (learner_) {
    if (const auto snap = store_.LatestSnapshot(id_, "instrument")) {
      learner_->RestoreModel(DecodeModel(json::parse(snap->state_json)));
      after = snap->at_seq;
    }
  }
  instrument_seq_ = after;
  for (;;) {
    const auto rows = store_.Samples(id_, "instrument", instrument_seq_, 500);
    if (rows.empty()) break;
    for (const auto& r : rows) {
      const json p = json::parse(r.payload_json);
      if (learner_) learner_->AddSample(Eigen::Vector2d(p.at("x").get<double>(), p.at("y").get<double>()), ToVec(p.at("sound")));
      instrument_seq_ = r.seq;
    }
  }
  // The curve comes from every stored sample (each carries the precisions measured after it).
  std::vector<json> curve;
  engine::PlateauDetector plateau;
  std::optional<int> plateau_at;
  for (std::int64_t cursor = 0;;) {
    const auto rows = store_.Samples(id_, "instrument", cursor, 500);
    if (rows.empty()) break;
    for (const auto& r : rows) {
      const json p = json::parse(r.payload_json);
      if (p.contains("real_mean")) {
        curve.push_back({{"sample", r.seq}, {"real", p["real_mean"]}, {"estimated", p["estimated_mean"]}});
        if (plateau.Add(p["estimated_mean"].get<double>()) && !plateau_at) plateau_at = static_cast<int>(r.seq);
      }
      cursor = r.seq;
    }
  }
  std::int64_t body_after = 0;
  const auto snap = store_.LatestSnapshot(id_, "body");
  const json snapped = snap ? json::parse(snap->state_json) : json();
  // A snapshot written before the body model kept its residuals cannot be continued: then every
  // stored body sample is replayed, which rebuilds the same model.
  if (snap && snapped.contains("deadline_residuals")) {
    const json& stored = snapped;
    engine::BodyModelState state;
    state.options = lab::LabBodyModelOptions();
    state.gmm = DecodeModel(stored.at("rest")).State();
    state.deadline_gmm = DecodeModel(stored.at("deadline")).State();
    state.deadline_residuals = ResidualsFrom(stored.at("deadline_residuals"));
    state.options.gmm = state.gmm.options;  // as stored (the encoded models carry their options)
    state.options.deadline_gmm = state.deadline_gmm.options;
    body_ = std::make_unique<engine::BodyModel>(engine::BodyModel::FromState(std::move(state)));
    body_after = snap->at_seq;
  }
  body_seq_ = body_after;
  for (;;) {
    const auto rows = store_.Samples(id_, "body", body_seq_, 500);
    if (rows.empty()) break;
    for (const auto& r : rows) {
      const json p = json::parse(r.payload_json);
      body_->Add(BodySampleFrom(p));
      if (p.contains("deadline")) body_->AddAtDeadline(DeadlineSampleFrom(p["deadline"]));
      body_seq_ = r.seq;
    }
  }
  trial_seq_ = store_.CountSamples(id_, "trial");
  std::string phase = row->phase;
  bool interrupted = false;
  if (phase == "exploring" || phase == "body" || phase == "imitating" || phase == "demonstrating") {
    phase = phase != "demonstrating" ? "idle" : demonstration_.empty() ? "created" : "demonstrated";
    interrupted = true;
    try {
      store_.SetPhase(id_, phase);
    } catch (const store::StoreError& e) {
      if (e.is_constraint()) throw;  // the store cannot write now: it is fixed at the next job
    }
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase_ = phase;
    interrupted_ = interrupted;
    curve_ = std::move(curve);
    plateau_at_ = plateau_at;
  }
  Publish();
  // The evaluation stored at the end of the last job, if the models have not changed since (a
  // restart need not recompute it on the first request).
  if (const auto stored = store_.LatestEvaluation(id_)) {
    const json e = json::parse(stored->json, nullptr, /*allow_exceptions=*/false);
    std::lock_guard<std::mutex> lock(mutex_);
    const auto key = published_->evaluation_key();
    if (e.is_object() && e.value("samples", std::int64_t{-1}) == std::get<0>(key) &&
        e.value("body_samples", std::int64_t{-1}) == std::get<1>(key) && e.value("trials", std::int64_t{-1}) == std::get<2>(key)) {
      evaluation_ = e;
      evaluation_key_ = key;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Reads

json TeachingSession::Describe() const {
  std::shared_ptr<const Published> p;
  json j;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    p = published_;
    j["phase"] = phase_;
    j["job"] = job_kind_.empty() ? json(nullptr) : json{{"kind", job_kind_}, {"done", job_done_}, {"total", job_total_}};
    j["interrupted"] = interrupted_;
    j["last_job"] = last_job_ ? *last_job_ : json(nullptr);
    j["plateau_at"] = plateau_at_ ? json(*plateau_at_) : json(nullptr);
  }
  j["id"] = id_;
  j["layout"] = EncodeLayout(config_.layout);
  j["layout_name"] = config_.layout_name;
  j["timbre"] = sim::TimbreName(config_.timbre);
  j["seed"] = config_.seed;
  j["realtime"] = config_.realtime;
  j["counts"] = {{"instrument_samples", p->instrument_samples}, {"body_samples", p->body_samples}, {"trials", p->trials}};
  j["fingerprint"] = {{"instrument", Hex16(p->learner ? p->learner->model().Fingerprint() : 0)},
                      {"body", Hex16(p->body->Fingerprint())}};
  json goals = nullptr;
  if (!p->demonstration.empty()) {
    goals = json::array();
    for (std::size_t i = 0; i < p->demonstration.size(); ++i) {
      goals.push_back({{"index", i}, {"note", p->demonstration[i].note}, {"duration", p->demonstration[i].duration_s},
                       {"ioi_s", i < p->goal_durations_s.size() ? p->goal_durations_s[i] : 0.0}});
    }
  }
  j["goals"] = std::move(goals);
  j["sequence"] = p->demonstration.empty() ? json(nullptr) : json(sim::FormatSequence(p->demonstration));
  return j;
}

std::uint64_t TeachingSession::instrument_fingerprint() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return published_->learner ? published_->learner->model().Fingerprint() : 0;
}

std::uint64_t TeachingSession::body_fingerprint() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return published_->body->Fingerprint();
}

json TeachingSession::DescribeDemonstration() const {
  const auto demo = store_.GetDemonstration(id_);
  if (!demo) throw Conflict("no demonstration yet: POST one first");
  const json g = json::parse(demo->goals_json);
  const auto notes = sim::ParseSequence(demo->sequence);
  json out;
  out["sequence"] = demo->sequence;
  out["notes"] = json::array();
  out["goals"] = json::array();
  out["pairs"] = json::array();
  for (std::size_t i = 0; i < notes.size(); ++i) {
    out["notes"].push_back({{"note", notes[i].note}, {"duration", notes[i].duration_s}});
    const json& v = g.at("goals").at(i);
    out["goals"].push_back({{"index", i}, {"ioi_s", v.back().get<double>() / lab::kIoiWeight}, {"heard_as", notes[i].note}, {"onset_s", g.at("onsets").at(i)}});
    out["pairs"].push_back(json::array({i, (i + 1) % notes.size()}));
  }
  out["wav"] = "/api/v1/sessions/" + id_ + "/demonstration.wav";
  return out;
}

std::string TeachingSession::DemonstrationWav() const {
  const auto demo = store_.GetDemonstration(id_);
  if (!demo) throw Conflict("no demonstration yet: POST one first");
  return demo->wav;
}

json TeachingSession::Curves() const {
  std::lock_guard<std::mutex> lock(mutex_);
  json points = json::array();
  for (const json& p : curve_) points.push_back(p);
  return {{"points", std::move(points)}, {"plateau_at", plateau_at_ ? json(*plateau_at_) : json(nullptr)}};
}

json TeachingSession::GoalSamples(int goal, int n) {
  std::shared_ptr<const Published> p;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    p = published_;
  }
  if (!p->learner) throw Conflict("no demonstration yet: there are no goals");
  if (goal < 0 || goal >= static_cast<int>(p->learner->goals().size())) {
    throw std::invalid_argument("goal must lie in [0, " + std::to_string(p->learner->goals().size() - 1) + "]");
  }
  std::mt19937_64 rng(config_.seed ^ (static_cast<std::uint64_t>(p->instrument_samples) << 20) ^ static_cast<std::uint64_t>(goal));
  json positions = json::array();
  for (const auto& x : p->learner->SampleGoal(goal, n, rng)) positions.push_back(Point(x));
  return {{"goal", goal}, {"samples", p->instrument_samples}, {"positions", std::move(positions)}};
}

std::shared_ptr<const std::string> TeachingSession::LastGoalSamples(int goal, int n, bool& current) const {
  std::int64_t version = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!published_->learner) throw Conflict("no demonstration yet: there are no goals");
    const auto goals = static_cast<int>(published_->learner->goals().size());
    if (goal < 0 || goal >= goals) throw std::invalid_argument("goal must lie in [0, " + std::to_string(goals - 1) + "]");
    version = published_->instrument_samples;
  }
  const auto entry = goal_samples_.Get(goal, n);
  current = entry && entry->version == version;
  return entry ? entry->body : nullptr;
}

bool TeachingSession::BeginGoalSamples(int goal, int n) { return goal_samples_.Begin(goal, n); }

void TeachingSession::ComputeGoalSamples(int goal, int n) noexcept {
  try {
    const json draws = GoalSamples(goal, n);
    goal_samples_.Put(goal, n, {std::make_shared<const std::string>(draws.dump()), draws["samples"].get<std::int64_t>()});
  } catch (const std::exception&) {
    // No such goal any more (a new demonstration) or out of memory: the next request tries again.
  }
  goal_samples_.End(goal, n);
}

void TeachingSession::ComputeGoalSamplesDropped(int goal, int n) { goal_samples_.End(goal, n); }

std::vector<double> TeachingSession::RealPrecisions(const lab::InstrumentLearner& learner, std::mt19937_64& rng) const {
  std::vector<double> out;
  const sim::Oracle oracle(config_.layout);
  for (std::size_t g = 0; g < learner.goals().size(); ++g) {
    out.push_back(lab::RealPrecision(learner, static_cast<int>(g), demonstration_[g], oracle, limits_.eval_draws_real, rng));
  }
  return out;
}

std::optional<json> TeachingSession::LastEvaluation(bool& current) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!published_->learner) throw Conflict("no demonstration yet: nothing to evaluate");
  current = evaluation_ && evaluation_key_ == published_->evaluation_key();
  return evaluation_;
}

bool TeachingSession::BeginEvaluation() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (evaluating_) return false;
  evaluating_ = true;
  return true;
}

void TeachingSession::ComputeEvaluation() noexcept {
  try {
    Evaluation();
  } catch (const std::exception&) {
    // No demonstration any more, or the store cannot be read: the next request tries again.
  }
  std::lock_guard<std::mutex> lock(mutex_);
  evaluating_ = false;
}

void TeachingSession::ComputeEvaluationDropped() {
  std::lock_guard<std::mutex> lock(mutex_);
  evaluating_ = false;
}

json TeachingSession::Evaluation() {
  std::shared_ptr<const Published> p;
  std::optional<int> plateau;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    p = published_;
    plateau = plateau_at_;
    if (evaluation_ && evaluation_key_ == p->evaluation_key()) {
      return *evaluation_;
    }
  }
  if (!p->learner) throw Conflict("no demonstration yet: nothing to evaluate");
  const lab::InstrumentLearner& learner = *p->learner;
  std::mt19937_64 rng(config_.seed * 7919 + static_cast<std::uint64_t>(p->instrument_samples));
  const int n = static_cast<int>(learner.goals().size());
  // Observed success per pair from the stored trials (oracle side).
  std::vector<int> attempts(static_cast<std::size_t>(n), 0), successes(static_cast<std::size_t>(n), 0);
  std::map<std::int64_t, std::pair<int, int>> repetitions;  // repetition → (pairs tried, pairs succeeded)
  for (std::int64_t cursor = 0;;) {
    const auto rows = store_.Samples(id_, "trial", cursor, 500);
    if (rows.empty()) break;
    for (const auto& r : rows) {
      const json t = json::parse(r.payload_json);
      const int from = t.at("from").get<int>();
      if (from >= 0 && from < n) {
        ++attempts[static_cast<std::size_t>(from)];
        successes[static_cast<std::size_t>(from)] += t.at("success").get<bool>();
        auto& rep = repetitions[t.value("repetition", std::int64_t{0})];
        ++rep.first;
        rep.second += t.at("success").get<bool>();
      }
      cursor = r.seq;
    }
  }
  const sim::Oracle oracle(config_.layout);
  json goals = json::array();
  for (int g = 0; g < n; ++g) {
    goals.push_back({{"index", g},
                     {"note", p->demonstration[static_cast<std::size_t>(g)].note},
                     {"estimated_precision", learner.EstimatedPrecision(g, limits_.eval_draws_estimated, rng)},
                     {"real_precision", lab::RealPrecision(learner, g, p->demonstration[static_cast<std::size_t>(g)], oracle,
                                                           limits_.eval_draws_real, rng)}});
  }
  lab::SelfEvaluation self;
  if (learner.model().empty()) {
    for (int g = 0; g < n; ++g) {
      self.pairs.push_back({g, (g + 1) % n, 0.0, "unknown: I have not explored the keyboard yet"});
    }
    self.sequence_text = "unknown: I have not explored the keyboard yet";
  } else {
    // 40 draws per pair, as the experiments (self_evaluation_draws), with the session's planner.
    self = lab::EvaluateSelf(learner, *p->body, p->goal_durations_s, p->controller, rng, 40, SessionImitationOptions());
  }
  json pairs = json::array();
  for (const lab::PairEstimate& e : self.pairs) {
    const auto k = static_cast<std::size_t>(e.from);
    pairs.push_back({{"from", e.from},
                     {"to", e.to},
                     {"estimated_success", e.success},
                     {"observed_success", attempts[k] ? json(static_cast<double>(successes[k]) / attempts[k]) : json(nullptr)},
                     {"attempts", attempts[k]},
                     {"text", e.text}});
  }
  int whole = 0, whole_ok = 0;
  for (const auto& [rep, counts] : repetitions) {
    if (counts.first == n) {
      ++whole;
      whole_ok += counts.second == n;
    }
  }
  json out = {{"samples", p->instrument_samples},
              {"body_samples", p->body_samples},
              {"trials", p->trials},
              {"goals", std::move(goals)},
              {"pairs", std::move(pairs)},
              {"sequence",
               {{"estimated_success", self.sequence_success},
                {"observed_success", whole ? json(static_cast<double>(whole_ok) / whole) : json(nullptr)},
                {"repetitions", whole},
                {"text", self.sequence_text}}},
              {"plateau_at", plateau ? json(*plateau) : json(nullptr)}};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    evaluation_ = out;
    evaluation_key_ = p->evaluation_key();
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Demonstration

void TeachingSession::StartDemonstration(const std::vector<sim::Sound>& notes) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  if (notes.empty()) throw std::invalid_argument("the demonstration has no notes");
  if (static_cast<int>(notes.size()) > limits_.max_demonstration_notes) {
    throw std::invalid_argument("at most " + std::to_string(limits_.max_demonstration_notes) + " notes");
  }
  double total = 0;
  const sim::Oracle oracle(config_.layout);
  for (const sim::Sound& s : notes) {
    total += s.duration_s;
    if (oracle.KeysFor(s).empty()) {
      throw std::invalid_argument("no key of layout '" + config_.layout_name + "' plays " + s.note + ":" +
                                  std::to_string(s.duration_s).substr(0, 5));
    }
  }
  if (total > limits_.max_demonstration_s) {
    throw std::invalid_argument("the demonstration lasts " + std::to_string(total) + " s; at most " +
                                std::to_string(limits_.max_demonstration_s) + " s");
  }
  ResyncIfNeeded();
  Launch("demonstrate", static_cast<int>(notes.size()), [this, notes] { RunDemonstrate(notes); });
}

void TeachingSession::RunDemonstrate(const std::vector<sim::Sound>& notes) {
  // Rendering and perceiving take seconds for long notes: the worker does it, never an I/O thread.
  sim::Rendering audio;
  const std::vector<lab::HeardEvent> heard = world_->Listen(notes, &audio);
  if (heard.size() != notes.size()) {
    throw std::runtime_error("not heard: heard " + std::to_string(heard.size()) + " events for " +
                             std::to_string(notes.size()) + " notes; try longer notes or fewer repeated ones");
  }
  std::vector<Eigen::VectorXd> goals;
  json goals_json = json::array(), onsets = json::array();
  for (const auto& h : heard) {
    goals.push_back(h.sound);
    goals_json.push_back(Vec(h.sound));
    onsets.push_back(h.onset_s);
  }
  auto learner = std::make_unique<lab::InstrumentLearner>(goals, config_.layout, SessionInstrumentOptions());
  if (learner_) learner->RestoreModel(learner_->model());  // p(X, S) does not depend on the goals
  const std::vector<std::uint8_t> wav = sim::EncodeWav16(audio.samples, static_cast<int>(audio.sample_rate_hz));
  store_.PutDemonstration(store::DemonstrationRow{id_, sim::FormatSequence(notes),
                                                  json{{"goals", goals_json}, {"onsets", onsets}}.dump(),
                                                  std::string(wav.begin(), wav.end())});
  learner_ = std::move(learner);  // committed
  demonstration_ = notes;
  goal_durations_s_.clear();
  for (const auto& g : goals) goal_durations_s_.push_back(lab::IoiSeconds(g));
  {
    std::lock_guard<std::mutex> lock(mutex_);
    end_phase_ = "demonstrated";
  }
  Progress(static_cast<int>(notes.size()), static_cast<int>(notes.size()));
}

// ---------------------------------------------------------------------------------------------
// Jobs

void TeachingSession::Launch(std::string kind, int total, std::function<void()> body) {
  // job_mutex_ held by the caller.
  if (running_) throw Conflict("a " + job_kind_ + " job is running: POST stop first");
  if (worker_.joinable()) worker_.join();
  const std::string phase = kind == "explore"       ? "exploring"
                            : kind == "body"        ? "body"
                            : kind == "demonstrate" ? "demonstrating"
                                                    : "imitating";
  stop_ = false;
  {
    // One critical section with Close(): either the session is closed and nothing starts, or the
    // job starts first and Close()'s stop_ reaches it (worker_finished() is false until it ends).
    std::lock_guard<std::mutex> lock(mutex_);
    if (closed_) throw Conflict("the session is being deleted");
    running_ = true;
    worker_alive_ = true;
    job_kind_ = kind;
    job_done_ = 0;
    job_total_ = total;
    interrupted_ = false;
    // Where a job that fails goes back to: a failed demonstration leaves the phase as it was.
    end_phase_ = kind == "demonstrate" ? (phase_ == "created" || phase_ == "demonstrated" ? phase_ : "idle") : "idle";
    last_job_.reset();
    phase_ = phase;
  }
  worker_ = std::thread([this, kind, phase, body = std::move(body)] {
    LowerThisThreadPriority();
    std::string error;
    {
      std::lock_guard<std::mutex> job(job_mutex_);
      try {
        // Stored by the worker, not the I/O thread that accepted the job: a commit waits for the
        // store's writer (other sessions' samples) and an fsync. A job that fails to store its
        // phase fails as any other storage error does (the stream and last_job say so).
        store_.SetPhase(id_, phase);
        EnsureWorld();
        pace_origin_wall_ = Clock::now();
        pace_origin_sim_s_ = world_->now_s();
        body();
      } catch (const lab::Interrupted&) {
        // Stopped inside an event or a reach: everything committed so far stays; not an error.
      } catch (const store::StoreError& e) {
        // A write failed (disk full, I/O error): the live models may hold a sample that was never
        // committed. The next job rebuilds them from the store first (ResyncIfNeeded).
        error = e.what();
        resync_ = true;
      } catch (const std::exception& e) {
        error = e.what();
      }
      Publish();
    }
    // The evaluation at the end of every job is kept (the history of what the robot believed);
    // not on shutdown, which must end quickly (the next start computes it on demand).
    try {
      if (learner_ && !demonstration_.empty() && !shutting_down_) {
        store_.PutEvaluation(store::EvaluationRow{id_, instrument_seq_, Evaluation().dump(), NowMs()});
      }
    } catch (const std::exception& e) {
      if (error.empty()) error = std::string("evaluation: ") + e.what();
    }
    int done = 0, of = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done = job_done_;
      of = job_total_;
    }
    // On shutdown the stored phase stays the job's, so the next start reports it interrupted
    // (as it does after a crash or an abandoned job); here only readers see "idle".
    try {
      std::string end_phase;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        end_phase = end_phase_;
      }
      if (shutting_down_) {
        std::lock_guard<std::mutex> lock(mutex_);
        phase_ = end_phase;
        interrupted_ = true;
      } else {
        SetPhase(end_phase);
      }
    } catch (const std::exception& e) {
      if (error.empty()) error = e.what();
    }
    const bool stopped = stop_.load();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_job_ = json{{"kind", kind}, {"error", error.empty() ? json(nullptr) : json(error)}, {"stopped", stopped}};
    }
    running_ = false;  // a new job may start now; it joins this thread before changing anything
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_kind_.clear();  // after running_: a client that sees no job may start one
    }
    if (!error.empty()) emit_({{"type", "error"}, {"title", kind + " failed"}, {"detail", error}});
    std::string phase_now;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      phase_now = phase_;
    }
    emit_({{"type", "progress"}, {"job", kind}, {"done", done}, {"total", of}, {"phase", phase_now}, {"finished", true},
           {"stopped", stopped}});
    std::lock_guard<std::mutex> lock(mutex_);
    worker_alive_ = false;
    finished_.notify_all();
  });
}

void TeachingSession::Progress(int done, int total, bool finished) {
  std::string kind;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_done_ = done;
    job_total_ = total;
    kind = job_kind_;
  }
  std::string phase;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase = phase_;
  }
  emit_({{"type", "progress"}, {"job", kind}, {"done", done}, {"total", total}, {"phase", phase}, {"finished", finished}});
}

void TeachingSession::StartExplore(const ExploreRequest& r) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  ResyncIfNeeded();
  if (!learner_) throw Conflict("no demonstration yet: POST a demonstration before exploring");
  if (r.samples < 1 || r.samples > limits_.max_samples_per_job) {
    throw std::invalid_argument("samples must lie in [1, " + std::to_string(limits_.max_samples_per_job) + "]");
  }
  Launch("explore", r.samples, [this, r] { RunExplore(r); });
}

void TeachingSession::StartBody(int reaches) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  ResyncIfNeeded();
  if (reaches < 1 || reaches > limits_.max_reaches_per_job) {
    throw std::invalid_argument("reaches must lie in [1, " + std::to_string(limits_.max_reaches_per_job) + "]");
  }
  Launch("body", reaches, [this, reaches] { RunBody(reaches); });
}

void TeachingSession::StartImitate(int repetitions, bool use_body_model) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  ResyncIfNeeded();
  if (!learner_) throw Conflict("no demonstration yet: nothing to imitate");
  if (learner_->model().empty()) throw Conflict("the robot has not explored yet: POST explore first");
  if (repetitions < 1 || repetitions > limits_.max_repetitions_per_job) {
    throw std::invalid_argument("repetitions must lie in [1, " + std::to_string(limits_.max_repetitions_per_job) + "]");
  }
  Launch("imitate", repetitions * static_cast<int>(learner_->goals().size()),
         [this, repetitions, use_body_model] { RunImitate(repetitions, use_body_model); });
}

void TeachingSession::Stop() { stop_ = true; }

void TeachingSession::Close() {
  std::lock_guard<std::mutex> lock(mutex_);  // as Launch checks closed_: no job starts after this
  closed_ = true;
  shutting_down_ = true;  // the job's end writes nothing more (no evaluation, no phase)
  stop_ = true;
}

bool TeachingSession::worker_finished() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !worker_alive_;
}

void TeachingSession::Shutdown() {
  shutting_down_ = true;
  stop_ = true;
  if (worker_.joinable()) worker_.join();
}

bool TeachingSession::Shutdown(Clock::time_point deadline) {
  shutting_down_ = true;
  stop_ = true;
  {
    std::unique_lock<std::mutex> lock(mutex_);
    if (!finished_.wait_until(lock, deadline, [this] { return !worker_alive_; })) return false;
  }
  if (worker_.joinable()) worker_.join();
  return true;
}

json TeachingSession::StateMessage(double t_s, const Eigen::Vector2d& tip_K) const {
  sim::ReachWorld& rw = world_->reach_world();
  const sim::JointVector q = rw.arm().joint_positions();
  const sim::ArmGeometry g = sim::DesignGeometry();
  // The arm as the robot believes it is (nominal kinematics through its calibration), for display.
  const double a = q[0], b = q[0] + g.elbow_sign * q[1];
  const Eigen::Vector2d base_R = g.p_RB_m;
  const Eigen::Vector2d elbow_R = base_R + g.upper_arm_m * Eigen::Vector2d(std::cos(a), std::sin(a));
  const Eigen::Vector2d wrist_R = elbow_R + g.forearm_m * Eigen::Vector2d(std::cos(b), std::sin(b));
  const auto& map = rw.calibration().map;
  json links = json::array({Point(map.ToKeyboard(base_R)), Point(map.ToKeyboard(elbow_R)),
                            Point(map.ToKeyboard(wrist_R)), Point(tip_K)});
  return {{"type", "state"},
          {"t_s", t_s},
          {"joints", json::array({q[0], q[1], q[2]})},
          {"fingertip", Point(tip_K)},
          {"object", Point(world_->oracle().Clamp(tip_K))},
          {"links", std::move(links)}};
}

void TeachingSession::PaceUntil(double sim_t_s, const Eigen::Vector2d& from_K, const Eigen::Vector2d& to_K,
                                double move_start_s, double move_end_s) {
  const auto period = std::chrono::duration<double>(1.0 / limits_.state_rate_hz);
  auto tip_at = [&](double t) -> Eigen::Vector2d {
    if (move_end_s <= move_start_s || t >= move_end_s) return to_K;
    if (t <= move_start_s) return from_K;
    const double u = (t - move_start_s) / (move_end_s - move_start_s);
    const double s = u * u * u * (10 - 15 * u + 6 * u * u);  // minimum-jerk profile, for display
    return from_K + s * (to_K - from_K);
  };
  if (!config_.realtime) {
    const auto now = Clock::now();
    if (now - last_state_sent_ >= period) {
      last_state_sent_ = now;
      emit_(StateMessage(sim_t_s, to_K));
    }
    return;
  }
  for (;;) {
    if (stop_) return;
    const double sim_now =
        pace_origin_sim_s_ + std::chrono::duration<double>(Clock::now() - pace_origin_wall_).count();
    if (sim_now >= sim_t_s) return;
    const auto now = Clock::now();
    if (now - last_state_sent_ >= period) {
      last_state_sent_ = now;
      emit_(StateMessage(sim_now, tip_at(sim_now)));
    }
    std::this_thread::sleep_for(std::min(std::chrono::duration<double>(sim_t_s - sim_now), period));
  }
}

void TeachingSession::RunExplore(const ExploreRequest& r) {
  lab::InstrumentOptions o = learner_->options();
  o.strategy = r.strategy;
  o.candidates = r.candidates > 0 ? r.candidates : 0;
  o.think_s = r.candidates > 0 ? 0.05 : r.budget_ms / 1000;
  auto learner = std::make_unique<lab::InstrumentLearner>(learner_->goals(), config_.layout, o);
  learner->RestoreModel(learner_->model());
  learner_ = std::move(learner);
  engine::PlateauDetector plateau;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const json& p : curve_) plateau.Add(p["estimated"].get<double>());
  }
  int done = 0;
  Eigen::Vector2d last_tip = world_->touch_K();
  lab::Explore(*world_, *learner_, r.samples, [&](const lab::ExplorationStep& step) {
    ++done;
    const std::int64_t seq = instrument_seq_ + 1;
    const std::vector<double> real = RealPrecisions(*learner_, eval_rng_);
    std::vector<double> estimated;
    for (std::size_t g = 0; g < learner_->goals().size(); ++g) {
      estimated.push_back(learner_->EstimatedPrecision(static_cast<int>(g), limits_.eval_draws_estimated, eval_rng_));
    }
    const sim::Oracle& oracle = world_->oracle();
    const auto key = oracle.KeyAt(step.x_K);
    json payload = {{"x", step.x_K.x()},
                    {"y", step.x_K.y()},
                    {"sound", Vec(step.sound)},
                    {"heard", step.truth.note.empty() ? json(nullptr) : json(step.truth.note)},
                    {"heard_duration_s", step.truth.duration_s},
                    {"key", key ? json(*key) : json(nullptr)},
                    {"t_s", world_->now_s()},
                    {"scored", step.selection.candidates_scored},
                    {"real", real},
                    {"estimated", estimated},
                    {"real_mean", Mean(real)},
                    {"estimated_mean", Mean(estimated)}};
    std::optional<store::SnapshotRow> snapshot;
    if (seq % limits_.snapshot_every == 0) {
      snapshot = store::SnapshotRow{id_, "instrument", seq, EncodeModel(learner_->model()).dump(),
                                    Hex16(learner_->model().Fingerprint())};
    }
    store_.AppendSampleWithSnapshot(store::SampleRow{id_, "instrument", seq, payload.dump(), NowMs()}, snapshot);
    instrument_seq_ = seq;  // committed
    const bool flat = plateau.Add(Mean(estimated));
    json plateau_at;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      curve_.push_back({{"sample", seq}, {"real", Mean(real)}, {"estimated", Mean(estimated)}});
      if (flat && !plateau_at_) plateau_at_ = static_cast<int>(seq);
      plateau_at = plateau_at_ ? json(*plateau_at_) : json(nullptr);
    }
    Publish();
    json shown = payload;
    shown.erase("sound");
    shown["type"] = "sample";
    shown["kind"] = "instrument";
    shown["seq"] = seq;
    emit_({{"type", "event"},
           {"index", seq},
           {"t_s", world_->now_s()},
           {"note", step.truth.note.empty() ? json(nullptr) : json(step.truth.note)},
           {"duration_s", step.truth.duration_s},
           {"key", key ? json(*key) : json(nullptr)},
           {"phase", "exploring"}});
    emit_(shown);
    json cands = json::array();
    for (const auto& c : step.selection.candidates) cands.push_back(json::array({c[0], c[1]}));
    emit_({{"type", "candidates"},
           {"scored", step.selection.candidates_scored},
           {"positions", std::move(cands)},
           {"chosen", step.selection.position.size() == 2 ? Point(Eigen::Vector2d(step.selection.position)) : json(nullptr)},
           {"time_left_s", o.think_s},
           {"elapsed_s", step.selection.elapsed_s}});
    json goals = json::array();
    for (std::size_t g = 0; g < real.size(); ++g) {
      goals.push_back({{"index", g}, {"estimated_precision", estimated[g]}, {"real_precision", real[g]}});
    }
    emit_({{"type", "metrics"}, {"samples", seq}, {"goals", std::move(goals)},
           {"plateau_at", plateau_at}});
    Progress(done, r.samples);
    PaceUntil(world_->now_s(), last_tip, step.reach.result.p_KT, step.reach.start_s, step.reach.end_s());
    last_tip = step.reach.result.p_KT;
    if (r.stop_on_plateau && flat) return false;
    return !stop_;
  });
}

void TeachingSession::RunBody(int reaches) {
  std::mt19937_64 rng(config_.seed * 31 + 7 + static_cast<std::uint64_t>(body_seq_));
  int done = 0;
  // One learnt reach: stored (rest and, when practised in the music, deadline sample), published,
  // streamed, paced.
  auto learnt = [&](const engine::BodySample& sample, const std::optional<engine::DeadlineSample>& at_deadline,
                    double end_s) {
    const std::int64_t seq = body_seq_ + 1;
    json payload = BodySampleJson(sample);
    if (at_deadline) payload["deadline"] = DeadlineSampleJson(*at_deadline);
    std::optional<store::SnapshotRow> snapshot;
    if (seq % limits_.snapshot_every == 0) {
      const json state = {{"rest", EncodeModel(body_->model())},
                          {"deadline", EncodeModel(body_->deadline_model())},
                          {"deadline_residuals", ResidualsJson(body_->deadline_residuals())}};
      snapshot = store::SnapshotRow{id_, "body", seq, state.dump(), Hex16(body_->Fingerprint())};
    }
    store_.AppendSampleWithSnapshot(store::SampleRow{id_, "body", seq, payload.dump(), NowMs()}, snapshot);
    body_seq_ = seq;
    Publish();
    json shown = payload;
    shown["type"] = "sample";
    shown["kind"] = "body";
    shown["seq"] = seq;
    emit_(shown);
    Progress(++done, reaches);
    PaceUntil(end_s, sample.start, sample.reached, end_s - sample.time_s, end_s);
    return !stop_;
  };
  if (learner_ && !learner_->model().empty()) {
    // Practice in the music (§IV-B): reaches towards the goals, timed by the sequence; each teaches
    // where the reach ends and where the hand is when the next note starts.
    lab::ImitationOptions o = SessionImitationOptions();
    lab::PracticeBody(*world_, *learner_, *body_, reaches, o, rng, lab::kPracticePerturbationM,
                      [&](const engine::BodySample& rest, const engine::DeadlineSample& at_deadline) {
                        return learnt(rest, at_deadline, world_->now_s());
                      });
    return;
  }
  // Nothing explored yet: reaches to uniform targets at comfortable speed (where they end only).
  std::uniform_real_distribution<double> movement_time(1.0, 1.5), u(0, 1);
  for (int i = 0; i < reaches && !stop_; ++i) {
    const Eigen::Vector2d goal(u(rng) * config_.layout.width_m, u(rng) * config_.layout.height_m);
    const lab::Reach reach = world_->ReachTo(world_->oracle().Clamp(goal), movement_time(rng));
    const engine::BodySample sample = lab::ToBodySample(reach);
    body_->Add(sample);
    if (!learnt(sample, std::nullopt, reach.end_s())) break;
  }
}

void TeachingSession::RunImitate(int repetitions, bool use_body_model) {
  std::mt19937_64 rng(config_.seed * 131 + 3 + static_cast<std::uint64_t>(trial_seq_));
  lab::ImitationOptions o = SessionImitationOptions();
  o.use_body_model = use_body_model && !body_->empty();
  const int n = static_cast<int>(learner_->goals().size());
  o.attempts = n;
  const std::int64_t first_repetition = trial_seq_ / std::max(1, n);
  int done = 0;
  Eigen::Vector2d last_touch = world_->touch_K();
  double last_onset = world_->now_s();
  // Every note the robot plays is shown as it begins (paced in real time); attempts are stored.
  const auto on_note = [&](const lab::Beat& beat) {
    PaceUntil(beat.event.start_s, last_touch, beat.touch_K, last_onset, beat.event.start_s);
    last_touch = beat.touch_K;
    last_onset = beat.event.start_s;
    emit_({{"type", "event"},
           {"index", beat.event.index},
           {"t_s", beat.event.start_s},
           {"note", beat.event.silent() ? json(nullptr) : json(beat.event.sound.note)},
           {"duration_s", beat.event.sound.duration_s},
           {"key", beat.event.key ? json(*beat.event.key) : json(nullptr)},
           {"phase", "imitating"}});
  };
  int empty_repetitions = 0;
  for (int rep = 0; rep < repetitions && !stop_; ++rep) {
    const std::vector<lab::PairAttempt> attempts =
        lab::Imitate(*world_, *learner_, *body_, demonstration_, o, rng, nullptr, on_note);
    empty_repetitions += attempts.empty();
    for (const lab::PairAttempt& a : attempts) {
      const std::int64_t seq = trial_seq_ + 1;
      const json payload = {{"from", a.from},
                            {"to", a.to},
                            {"estimated", a.estimated},
                            {"success", a.success},
                            {"use_body_model", o.use_body_model},
                            {"movement_time_s", a.movement_time_s},
                            {"time_available_s", a.time_available_s},
                            {"target", Point(a.target_K)},
                            {"reached", Point(a.touch_K)},
                            {"error_mm", 1000 * (a.touch_K - a.target_K).norm()},
                            {"repetition", first_repetition + rep}};
      store_.AppendSample(store::SampleRow{id_, "trial", seq, payload.dump(), NowMs()});
      trial_seq_ = seq;
      json shown = payload;
      shown["type"] = "sample";
      shown["kind"] = "trial";
      shown["seq"] = seq;
      emit_(shown);
      Progress(++done, repetitions * n);
    }
    Publish();
  }
  if (empty_repetitions > 0) {
    emit_({{"type", "error"},
           {"title", "No attempts"},
           {"detail", "in " + std::to_string(empty_repetitions) +
                          " repetition(s) the robot never found itself on a goal it knows: explore more first"}});
  }
}

}  // namespace notereach::server::app
