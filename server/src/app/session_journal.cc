#include "app/session_journal.h"

#include <stdexcept>
#include <utility>

#include "app/session_records.h"
#include "notereach/engine/plateau_detector.h"
#include "notereach/server/json_codec.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;

using store::NowMs;  // the one wall clock of stored rows

// Visits every stored sample of `kind` with seq > after, in order.
template <typename F>
void ForEachSample(store::Store& store, const std::string& id, const char* kind, std::int64_t after, F&& f) {
  for (std::int64_t cursor = after;;) {
    const auto rows = store.Samples(id, kind, cursor, 500);
    if (rows.empty()) return;
    for (const auto& r : rows) {
      f(r.seq, json::parse(r.payload_json));
      cursor = r.seq;
    }
  }
}

}  // namespace

SessionJournal::SessionJournal(store::Store& store, std::string session_id, int snapshot_every)
    : store_(store), id_(std::move(session_id)), snapshot_every_(snapshot_every) {}

void SessionJournal::AppendInstrument(std::int64_t seq, const json& payload, const engine::IncrementalGmm& model) {
  std::optional<store::SnapshotRow> snapshot;
  if (seq % snapshot_every_ == 0) {
    snapshot = store::SnapshotRow{id_, "instrument", seq, EncodeModel(model).dump(), records::Hex16(model.Fingerprint())};
  }
  store_.AppendSampleWithSnapshot(store::SampleRow{id_, "instrument", seq, payload.dump(), NowMs()}, snapshot);
}

void SessionJournal::AppendBody(std::int64_t seq, const json& payload, const engine::BodyModel& body) {
  std::optional<store::SnapshotRow> snapshot;
  if (seq % snapshot_every_ == 0) {
    const json state = {{"rest", EncodeModel(body.model())},
                        {"deadline", EncodeModel(body.deadline_model())},
                        {"deadline_residuals", records::ResidualsJson(body.deadline_residuals())}};
    snapshot = store::SnapshotRow{id_, "body", seq, state.dump(), records::Hex16(body.Fingerprint())};
  }
  store_.AppendSampleWithSnapshot(store::SampleRow{id_, "body", seq, payload.dump(), NowMs()}, snapshot);
}

void SessionJournal::AppendTrial(std::int64_t seq, const json& payload) {
  store_.AppendSample(store::SampleRow{id_, "trial", seq, payload.dump(), NowMs()});
}

void SessionJournal::PutDemonstration(const std::vector<sim::Sound>& notes, const std::vector<lab::HeardEvent>& heard,
                                      const std::vector<std::uint8_t>& wav) {
  json goals = json::array(), onsets = json::array();
  for (const auto& h : heard) {
    goals.push_back(records::Vec(h.sound));
    onsets.push_back(h.onset_s);
  }
  store_.PutDemonstration(store::DemonstrationRow{id_, sim::FormatSequence(notes),
                                                  json{{"goals", goals}, {"onsets", onsets}}.dump(),
                                                  std::string(wav.begin(), wav.end())});
}

void SessionJournal::SetPhase(const std::string& phase, const json& job) {
  store_.SetPhase(id_, phase, job.is_null() ? std::string() : job.dump());
}

void SessionJournal::PutEvaluation(std::int64_t instrument_samples, const json& evaluation) {
  store_.PutEvaluation(store::EvaluationRow{id_, instrument_samples, evaluation.dump(), NowMs()});
}

std::optional<json> SessionJournal::StoredEvaluation(std::int64_t instrument_samples, std::int64_t body_samples,
                                                     std::int64_t trials) {
  const auto stored = store_.LatestEvaluation(id_);
  if (!stored) return std::nullopt;
  json e = json::parse(stored->json, nullptr, /*allow_exceptions=*/false);
  if (e.is_object() && e.value("samples", std::int64_t{-1}) == instrument_samples &&
      e.value("body_samples", std::int64_t{-1}) == body_samples && e.value("trials", std::int64_t{-1}) == trials) {
    return e;
  }
  return std::nullopt;
}

std::vector<lab::TrialOutcome> SessionJournal::Trials() {
  std::vector<lab::TrialOutcome> out;
  ForEachSample(store_, id_, "trial", 0, [&](std::int64_t, const json& t) { out.push_back(records::TrialOutcomeFrom(t)); });
  return out;
}

std::vector<lab::PlayedTrial> SessionJournal::PlayedTrials(std::int64_t from, int count) {
  std::vector<lab::PlayedTrial> out;
  for (const store::SampleRow& row : store_.Samples(id_, "trial", from - 1, count)) {
    out.push_back(records::PlayedTrialFrom(json::parse(row.payload_json)));
  }
  return out;
}

JournalState SessionJournal::Restore(lab::TeachingRun& run) {
  const auto row = store_.GetSession(id_);
  if (!row) throw std::runtime_error("session " + id_ + " is not stored");
  JournalState s;
  if (const auto demo = store_.GetDemonstration(id_)) {
    const json g = json::parse(demo->goals_json);
    std::vector<Eigen::VectorXd> goals;
    for (const json& v : g.at("goals")) goals.push_back(records::ToVec(v));
    run.RestoreDemonstration(sim::ParseSequence(demo->sequence), std::move(goals));
    s.demonstrated = true;
  }
  // The instrument model: the latest snapshot, then the later samples. The curve and the plateau
  // come from every exploration sample (each carries the precisions measured after it); the
  // recalibration from every forecast practice resolved (kept with the sample practice learnt
  // from the same note).
  std::int64_t after = 0;
  if (s.demonstrated) {
    if (const auto snap = store_.LatestSnapshot(id_, "instrument")) {
      run.RestoreInstrumentModel(DecodeModel(json::parse(snap->state_json)));
      after = snap->at_seq;
    }
  }
  engine::PlateauDetector plateau;
  std::vector<lab::SuccessForecast> forecasts;
  ForEachSample(store_, id_, "instrument", 0, [&](std::int64_t seq, const json& p) {
    const records::InstrumentRecord r = records::InstrumentRecordFrom(p);
    // Samples the snapshot holds are remembered (the estimate's memory), the later ones learnt.
    if (s.demonstrated && seq > after) run.AddInstrumentSample(r.x_K, r.sound);
    else if (s.demonstrated) run.RememberInstrumentSample(r.x_K, r.sound);
    if (r.explored) {
      s.curve.push_back({{"sample", seq}, {"real", r.real_mean}, {"estimated", r.estimated_mean}});
      if (plateau.Add(r.estimated_mean) && !s.plateau_at) s.plateau_at = static_cast<int>(seq);
      if (s.demonstrated) run.RestoreEstimatedPrecision(r.estimated_mean);
    }
    if (r.forecast) forecasts.push_back(*r.forecast);
    s.instrument_samples = seq;
  });
  if (s.demonstrated) run.RestoreForecasts(std::move(forecasts));
  // The body model: a snapshot written before the body model kept its residuals cannot be
  // continued: then every stored body sample is replayed, which rebuilds the same model.
  std::int64_t body_after = 0;
  if (const auto snap = store_.LatestSnapshot(id_, "body")) {
    const json stored = json::parse(snap->state_json);
    if (stored.contains("deadline_residuals")) {
      engine::BodyModelState state;
      state.options = run.options().body;
      state.gmm = DecodeModel(stored.at("rest")).State();
      state.deadline_gmm = DecodeModel(stored.at("deadline")).State();
      state.deadline_residuals = records::ResidualsFrom(stored.at("deadline_residuals"));
      state.options.gmm = state.gmm.options;  // as stored (the encoded models carry their options)
      state.options.deadline_gmm = state.deadline_gmm.options;
      run.RestoreBody(engine::BodyModel::FromState(std::move(state)));
      body_after = snap->at_seq;
    }
  }
  s.body_samples = body_after;
  ForEachSample(store_, id_, "body", body_after, [&](std::int64_t seq, const json& p) {
    run.AddBodySample(records::BodySampleFrom(p), p.contains("deadline")
                                                      ? std::optional(records::DeadlineSampleFrom(p["deadline"]))
                                                      : std::nullopt);
    s.body_samples = seq;
  });
  s.trials = store_.CountSamples(id_, "trial");
  s.phase = row->phase;
  if (s.phase == "exploring" || s.phase == "body" || s.phase == "imitating" || s.phase == "demonstrating") {
    s.phase = s.phase != "demonstrating" ? "idle" : !s.demonstrated ? "created" : "demonstrated";
    s.interrupted = true;
    if (!row->job_json.empty()) {
      try {
        s.interrupted_job =
            records::InterruptedJob(json::parse(row->job_json), s.instrument_samples, s.body_samples, s.trials);
      } catch (const std::exception&) {
      }
    }
    try {
      store_.SetPhase(id_, s.phase);
    } catch (const store::StoreError& e) {
      if (e.is_constraint()) throw;  // the store cannot write now: it is fixed at the next job
    }
  }
  return s;
}

}  // namespace notereach::server::app
