// The read side of a TeachingSession: what it describes (the Session object, its demonstration,
// curves, draws of p(X|S=g)) and its evaluation, all from the published view of its models.

#include <random>

#include "app/session_records.h"
#include "app/teaching_session.h"
#include "codec/names.h"
#include "notereach/lab/experiments.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/wav.h"

namespace notereach::server::app {

using json = nlohmann::json;
using records::Hex16;
using records::Point;

json TeachingSession::Describe() const {
  std::shared_ptr<const Published> p;
  json j;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    p = published_;
    j["phase"] = phase_;
    j["job"] = job_kind_.empty() ? json(nullptr) : json{{"kind", job_kind_}, {"done", job_done_}, {"total", job_total_}};
    j["interrupted"] = interrupted_;
    j["interrupted_job"] = interrupted_job_;
    j["last_job"] = last_job_ ? *last_job_ : json(nullptr);
    j["plateau_at"] = plateau_at_ ? json(*plateau_at_) : json(nullptr);
  }
  j["id"] = id_;
  j["layout"] = EncodeLayout(config_.layout);
  j["layout_name"] = config_.layout_name;
  j["timbre"] = sim::TimbreName(config_.timbre);
  j["seed"] = config_.seed;
  j["run"] = config_.run ? json(*config_.run) : json(nullptr);
  j["world_seed"] = config_.world_seed();
  j["realtime"] = config_.realtime;
  j["event_frames"] = NameOf(kEventFrames, config_.frames_inside);
  j["pooling"] = NameOf(kPoolings, config_.pooling);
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

std::vector<std::uint8_t> TeachingSession::PlayedWav(std::int64_t from, int count) {
  const std::vector<lab::TrialOutcome> trials = journal_.Trials();
  const auto n = static_cast<std::int64_t>(trials.size());
  if (n == 0) throw Conflict("no imitation trials yet: POST .../imitate first");
  if (from > n) throw std::invalid_argument("from must lie in [1, " + std::to_string(n) + "] (0: the latest repetition)");
  const auto repetition = [&](std::int64_t seq) { return trials[static_cast<std::size_t>(seq - 1)].repetition; };
  if (from == 0) {  // the first trial of the latest repetition (or the last trial, if none has one)
    from = n;
    while (from > 1 && repetition(from) < 0) --from;
    if (repetition(from) < 0) from = n;
    while (from > 1 && repetition(from) >= 0 && repetition(from - 1) == repetition(from)) --from;
  }
  if (count == 0) {
    count = 1;
    while (repetition(from) >= 0 && from + count <= n && count < kMaxPlayedTrials &&
           repetition(from + count) == repetition(from)) {
      ++count;
    }
  }
  const sim::Rendering audio =
      lab::RenderPlayed(config_.layout, config_.timbre, journal_.PlayedTrials(from, count),
                        config_.seed ^ (static_cast<std::uint64_t>(from) << 32) ^ static_cast<std::uint64_t>(count));
  return sim::EncodeWav16(audio.samples, static_cast<int>(audio.sample_rate_hz));
}

std::shared_ptr<const std::string> TeachingSession::LastPlayedWav(std::int64_t from, int count, bool& current) const {
  std::int64_t trials = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    trials = published_->trials;
  }
  if (trials == 0) throw Conflict("no imitation trials yet: POST .../imitate first");
  if (from > trials) {
    throw std::invalid_argument("from must lie in [1, " + std::to_string(trials) + "] (0: the latest repetition)");
  }
  const auto entry = played_wavs_.Get(static_cast<int>(from), count);
  current = entry && entry->version == trials;
  return entry ? entry->body : nullptr;
}

bool TeachingSession::BeginPlayedWav(std::int64_t from, int count) { return played_wavs_.Begin(static_cast<int>(from), count); }

void TeachingSession::ComputePlayedWav(std::int64_t from, int count) noexcept {
  try {
    std::int64_t trials = 0;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      trials = published_->trials;
    }
    const std::vector<std::uint8_t> wav = PlayedWav(from, count);
    played_wavs_.Put(static_cast<int>(from), count,
                     {std::make_shared<const std::string>(wav.begin(), wav.end()), trials});
  } catch (const std::exception&) {
    // A store error or out of memory: the next request tries again.
  }
  played_wavs_.End(static_cast<int>(from), count);
}

void TeachingSession::ComputePlayedWavDropped(std::int64_t from, int count) { played_wavs_.End(static_cast<int>(from), count); }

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
  const lab::ObservedImitation observed = lab::Observe(journal_.Trials(), n);
  const sim::Oracle oracle(config_.layout);
  json goals = json::array();
  for (int g = 0; g < n; ++g) {
    goals.push_back({{"index", g},
                     {"note", p->demonstration[static_cast<std::size_t>(g)].note},
                     {"estimated_precision", learner.EstimatedPrecision(g, limits_.eval_draws_estimated, rng)},
                     {"real_precision", lab::RealPrecision(learner, g, p->demonstration[static_cast<std::size_t>(g)], oracle,
                                                           limits_.eval_draws_real, rng)}});
  }
  // What `experiment calibration` scores for the same models (its planner, draws, recalibration).
  const lab::SelfEvaluation self =
      lab::EvaluateTeaching(run_->options(), learner, *p->body, p->recalibration, p->controller, &p->forecasts);
  const auto rate = [](const lab::ObservedCounts& c) {
    return c.attempts ? json(static_cast<double>(c.successes) / c.attempts) : json(nullptr);
  };
  json pairs = json::array();
  for (const lab::PairEstimate& e : self.pairs) {
    const auto k = static_cast<std::size_t>(e.from);
    pairs.push_back({{"from", e.from},
                     {"to", e.to},
                     {"estimated_success", e.success},
                     {"observed_success", rate(observed.pairs[k])},
                     {"attempts", observed.pairs[k].attempts},
                     {"observed_with_body_model", rate(observed.with_body[k])},
                     {"attempts_with_body_model", observed.with_body[k].attempts},
                     {"observed_without_body_model", rate(observed.without_body[k])},
                     {"attempts_without_body_model", observed.without_body[k].attempts},
                     {"text", e.text}});
  }
  json out = {{"samples", p->instrument_samples},
              {"body_samples", p->body_samples},
              {"trials", p->trials},
              {"goals", std::move(goals)},
              {"pairs", std::move(pairs)},
              {"sequence",
               {{"estimated_success", self.sequence_success},
                {"observed_success", rate(observed.sequences)},
                {"repetitions", observed.sequences.attempts},
                {"text", self.sequence_text}}},
              {"plateau_at", plateau ? json(*plateau) : json(nullptr)}};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    evaluation_ = out;
    evaluation_key_ = p->evaluation_key();
  }
  return out;
}

}  // namespace notereach::server::app
