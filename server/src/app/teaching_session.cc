#include "app/teaching_session.h"

#include <algorithm>
#include <map>
#include <stdexcept>

#include "app/bof_cache.h"
#include "app/session_records.h"
#include "app/stream_messages.h"
#include "app/work_pool.h"
#include "codec/json_fields.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/self_evaluation.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/wav.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

using records::BodySampleJson;
using records::DeadlineSampleJson;

// A session's teaching run: the experiments' defaults (lab::TeachingRunOptions, those of
// `experiment calibration`), run `config.run` of its seed, the precision measured after every
// sample as the session's limits say, and candidates kept for display.
lab::TeachingRunOptions SessionRunOptions(const SessionConfig& config, const SessionLimits& limits) {
  lab::TeachingRunOptions o;
  o.world.layout = config.layout;
  o.world.timbre = config.timbre;
  o.world.seed = config.world_seed();
  o.world.perception.frames_inside = config.frames_inside;
  o.world.bof.pooling = config.pooling;
  o.instrument.keep_candidates = 64;
  o.real_draws = limits.eval_draws_real;
  o.estimated_draws = limits.eval_draws_estimated;
  return o;
}

}  // namespace

TeachingSession::TeachingSession(std::string id, SessionConfig config, store::Store& store, Emit emit,
                                 SessionLimits limits)
    : id_(std::move(id)),
      config_(std::move(config)),
      store_(store),
      emit_(std::move(emit)),
      limits_(limits),
      journal_(store, id_, limits.snapshot_every),
      eval_rng_(config_.seed * 0x9e3779b97f4a7c15ull + 17) {
  const std::string key = config_.custom_layout ? EncodeLayout(config_.layout).dump() : config_.layout_name;
  run_ = std::make_unique<lab::TeachingRun>(SessionRunOptions(config_, limits_),
                                            [key](const lab::WorldOptions& o) { return SharedBof(o, key); });
  Publish();
}

TeachingSession::~TeachingSession() { Shutdown(); }

void TeachingSession::EnsureWorld() {
  if (interrupt_set_) return;
  // Every event and every physics step of a reach asks: a stop is honoured within a step, even
  // by a loop that never reaches a sample (exploration that hears nothing, issue 14).
  run_->world().set_interrupt([this] { return stop_.load(std::memory_order_relaxed); });
  interrupt_set_ = true;
}

void TeachingSession::Publish() {
  auto p = std::make_shared<Published>();
  if (run_->demonstrated()) p->learner = std::make_shared<const lab::InstrumentLearner>(run_->instrument());
  p->body = std::make_shared<const engine::BodyModel>(run_->body());
  p->instrument_samples = instrument_seq_;
  p->body_samples = body_seq_;
  p->trials = trial_seq_;
  p->demonstrations = demonstrations_;
  p->demonstration = run_->demonstration();
  p->goal_durations_s = run_->goal_durations_s();
  p->recalibration = run_->recalibration();
  // Only the practice-state starts read them: the default leaves the per-sample copy out.
  if (run_->options().imitation.self_starts == lab::SelfStarts::kRehearsed) p->forecasts = run_->forecasts();
  p->controller = sim::ControllerOptions{};
  if (run_->has_world()) p->controller = run_->world().controller_options();
  std::lock_guard<std::mutex> lock(mutex_);
  published_ = std::move(p);
}

void TeachingSession::SetPhase(const std::string& phase) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase_ = phase;
  }
  journal_.SetPhase(phase);
}

// ---------------------------------------------------------------------------------------------
// Restore after a restart: snapshot + replay.

void TeachingSession::Restore() {
  std::lock_guard<std::mutex> job(job_mutex_);
  RestoreLocked();
}

void TeachingSession::ResyncIfNeeded() {
  // A job's worker, job_mutex_ held, before the job's body: reading every stored sample back is
  // domain work, never an I/O thread's.
  if (!resync_) return;
  std::string phase;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase = phase_;  // the starting job's: restoring must not show the stored one meanwhile
  }
  run_->ResetModels();
  RestoreLocked();  // throws StoreError if the store cannot be read either; resync_ stays set
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase_ = phase;
    interrupted_ = false;
    interrupted_job_ = nullptr;
  }
  resync_ = false;
}

void TeachingSession::RestoreLocked() {
  JournalState restored = journal_.Restore(*run_);
  if (restored.demonstrated) demonstrations_ = std::max<std::int64_t>(demonstrations_, 1);
  instrument_seq_ = restored.instrument_samples;
  body_seq_ = restored.body_samples;
  trial_seq_ = restored.trials;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    phase_ = restored.phase;
    interrupted_ = restored.interrupted;
    interrupted_job_ = restored.interrupted_job;
    curve_ = std::move(restored.curve);
    plateau_at_ = restored.plateau_at;
  }
  Publish();
  // The evaluation stored at the end of the last job, if the models have not changed since (a
  // restart need not recompute it on the first request).
  if (auto stored = journal_.StoredEvaluation(instrument_seq_, body_seq_, trial_seq_)) {
    std::lock_guard<std::mutex> lock(mutex_);
    evaluation_ = std::move(*stored);
    evaluation_key_ = published_->evaluation_key();
  }
}

// ---------------------------------------------------------------------------------------------
// Reads

// ---------------------------------------------------------------------------------------------
// Demonstration

void TeachingSession::StartDemonstration(const std::vector<sim::Sound>& notes) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  if (notes.empty()) throw std::invalid_argument("the demonstration has no notes");
  if (static_cast<int>(notes.size()) > limits_.max_demonstration_notes) {
    throw std::invalid_argument("at most " + std::to_string(limits_.max_demonstration_notes) + " notes");
  }
  sim::CheckPlayable(config_.layout, notes);
  double total = 0;
  for (const sim::Sound& s : notes) total += s.duration_s;
  if (total > limits_.max_demonstration_s) {
    throw std::invalid_argument("the demonstration lasts " + FormatNumber(total) + " s; at most " +
                                FormatNumber(limits_.max_demonstration_s) + " s");
  }
  Launch("demonstrate", static_cast<int>(notes.size()), {{"sequence", sim::FormatSequence(notes)}},
         [this, notes] { RunDemonstrate(notes); });
}

void TeachingSession::RunDemonstrate(const std::vector<sim::Sound>& notes) {
  // Rendering and perceiving take seconds for long notes: the worker does it, never an I/O thread.
  sim::Rendering audio;
  const std::vector<lab::HeardEvent> heard = run_->Hear(notes, &audio);
  std::vector<Eigen::VectorXd> goals;
  for (const auto& h : heard) goals.push_back(h.sound);
  journal_.PutDemonstration(notes, heard, sim::EncodeWav16(audio.samples, static_cast<int>(audio.sample_rate_hz)));
  run_->RestoreDemonstration(notes, std::move(goals));  // committed
  ++demonstrations_;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    end_phase_ = "demonstrated";
  }
  Progress(static_cast<int>(notes.size()), static_cast<int>(notes.size()));
}

// ---------------------------------------------------------------------------------------------
// Jobs

void TeachingSession::Launch(std::string kind, int total, json request, std::function<void()> body) {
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
    interrupted_job_ = nullptr;
    // Where a job that fails goes back to: a failed demonstration leaves the phase as it was.
    end_phase_ = kind == "demonstrate" ? (phase_ == "created" || phase_ == "demonstrated" ? phase_ : "idle") : "idle";
    last_job_.reset();
    phase_ = phase;
  }
  worker_ = std::thread([this, kind, phase, total, request = std::move(request), body = std::move(body)] {
    LowerThisThreadPriority();
    std::string error;
    json record;  // records::JobRecord, once the counts it starts from are the store's
    {
      std::lock_guard<std::mutex> job(job_mutex_);
      try {
        // After a failed write the live models may hold a sample that was never committed: they
        // are rebuilt from the store first (throws StoreError if it cannot be read either).
        ResyncIfNeeded();
        record = records::JobRecord(kind, total, request, instrument_seq_, body_seq_, trial_seq_);
        // Stored by the worker, not the I/O thread that accepted the job: a commit waits for the
        // store's writer (other sessions' samples) and an fsync. A job that fails to store its
        // phase fails as any other storage error does (the stream and last_job say so).
        journal_.SetPhase(phase, record);
        EnsureWorld();
        pace_origin_wall_ = Clock::now();
        pace_origin_sim_s_ = run_->world().now_s();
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
    // not on shutdown or after a stop, which must end quickly (GET …/evaluation computes it on
    // demand, off the job).
    try {
      if (run_->demonstrated() && !shutting_down_ && !stop_) {
        journal_.PutEvaluation(instrument_seq_, Evaluation());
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
        interrupted_job_ = records::InterruptedJob(record, instrument_seq_, body_seq_, trial_seq_);
      } else {
        SetPhase(end_phase);
      }
    } catch (const std::exception& e) {
      if (error.empty()) error = e.what();
    }
    const bool stopped = stop_.load();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_job_ = json{{"kind", kind}, {"error", error.empty() ? json(nullptr) : json(error)}, {"stopped", stopped},
                       {"done", done}, {"total", of}};
    }
    running_ = false;  // a new job may start now; it joins this thread before changing anything
    {
      std::lock_guard<std::mutex> lock(mutex_);
      job_kind_.clear();  // after running_: a client that sees no job may start one
    }
    if (!error.empty()) emit_(messages::Error(kind + " failed", error));
    std::string phase_now;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      phase_now = phase_;
    }
    json finished = messages::Progress(kind, done, of, phase_now, true);
    finished["stopped"] = stopped;
    emit_(finished);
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
  emit_(messages::Progress(kind, done, total, phase, finished));
}

void TeachingSession::StartExplore(const ExploreRequest& r) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  if (!run_->demonstrated()) throw Conflict("no demonstration yet: POST a demonstration before exploring");
  if (r.samples < 1 || r.samples > limits_.max_samples_per_job) {
    throw std::invalid_argument("samples must lie in [1, " + std::to_string(limits_.max_samples_per_job) + "]");
  }
  json request = {{"strategy", engine::ToString(r.strategy)}, {"samples", r.samples}, {"stop_on_plateau", r.stop_on_plateau}};
  if (r.candidates > 0) {
    request["candidates"] = r.candidates;
  } else {
    request["budget_ms"] = r.auto_budget ? json("auto") : json(r.budget_ms);
  }
  Launch("explore", r.samples, std::move(request), [this, r] { RunExplore(r); });
}

void TeachingSession::StartBody(int reaches) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  if (reaches < 1 || reaches > limits_.max_reaches_per_job) {
    throw std::invalid_argument("reaches must lie in [1, " + std::to_string(limits_.max_reaches_per_job) + "]");
  }
  Launch("body", reaches, {{"reaches", reaches}}, [this, reaches] { RunBody(reaches); });
}

void TeachingSession::StartImitate(int repetitions, bool use_body_model) {
  std::unique_lock<std::mutex> job(job_mutex_, std::try_to_lock);
  if (!job.owns_lock() || running_) throw Conflict("a job is running: POST stop first");
  if (!run_->demonstrated()) throw Conflict("no demonstration yet: nothing to imitate");
  if (run_->instrument().model().empty()) throw Conflict("the robot has not explored yet: POST explore first");
  if (repetitions < 1 || repetitions > limits_.max_repetitions_per_job) {
    throw std::invalid_argument("repetitions must lie in [1, " + std::to_string(limits_.max_repetitions_per_job) + "]");
  }
  Launch("imitate", repetitions * static_cast<int>(run_->instrument().goals().size()),
         {{"repetitions", repetitions}, {"use_body_model", use_body_model}},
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

json TeachingSession::StateMessage(double t_s, const Eigen::Vector2d& tip_K) {
  lab::SimWorld& world = run_->world();
  return messages::State(t_s, lab::BelievedArmPose(world), tip_K, world.oracle().Clamp(tip_K));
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

std::int64_t TeachingSession::StoreInstrumentSample(const json& payload) {
  const std::int64_t seq = instrument_seq_ + 1;
  journal_.AppendInstrument(seq, payload, run_->instrument().model());
  instrument_seq_ = seq;  // committed
  return seq;
}

void TeachingSession::RunExplore(const ExploreRequest& r) {
  const lab::ExploreSettings settings{r.strategy, r.candidates > 0 ? r.candidates : 0,
                                      r.candidates > 0 ? lab::InstrumentOptions{}.think_s : r.budget_ms / 1000,
                                      r.auto_budget};
  int done = 0;
  lab::SimWorld& world = run_->world();
  Eigen::Vector2d last_tip = world.touch_K();
  // A step's selection is the decision made while its sample was heard: it aims at the next
  // sample's touch (perception hears a note as the next begins). Each sample is stored with the
  // decision that aimed at it; the job's first touch is where the arm already was (none).
  std::optional<engine::Selection> aimed;
  // Likewise the arm: when a sample's callback runs the arm is already at the next sample's touch.
  std::vector<Eigen::Vector2d> arm_at_next;
  run_->Explore(r.samples, settings, r.stop_on_plateau, [&](const lab::ExploredSample& s) {
    ++done;
    const lab::ExplorationStep& step = s.step;
    const auto key = world.oracle().KeyAt(step.x_K);
    records::InstrumentRecord record;
    record.x_K = step.x_K;
    record.sound = step.sound;
    record.key = key;
    record.t_s = world.now_s();
    record.heard = step.truth;
    record.real = s.real;
    record.estimated = s.estimated;
    record.real_mean = s.real_mean;
    record.estimated_mean = s.estimated_mean;
    if (aimed) {
      record.scored = aimed->candidates_scored;
      for (const auto& c : aimed->candidates) record.candidates.emplace_back(c[0], c[1]);
      if (aimed->position.size() == 2) record.chosen = Eigen::Vector2d(aimed->position);
    }
    aimed = step.selection;
    record.arm_links = std::move(arm_at_next);
    arm_at_next = lab::BelievedArmPose(world).links_K;
    const json payload = records::InstrumentRecordJson(record);
    const std::int64_t seq = StoreInstrumentSample(payload);
    std::optional<int> plateau_at;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      curve_.push_back({{"sample", seq}, {"real", s.real_mean}, {"estimated", s.estimated_mean}});
      if (s.plateau && !plateau_at_) plateau_at_ = static_cast<int>(seq);
      plateau_at = plateau_at_;
    }
    Publish();
    emit_(messages::Event(seq, world.now_s(), step.truth, step.truth.note.empty(), key, "exploring"));
    emit_(messages::Sample("instrument", seq, payload));
    emit_(messages::Candidates(step.selection, settings.think_s));
    emit_(messages::Metrics(seq, s.real, s.estimated, plateau_at));
    Progress(done, r.samples);
    PaceUntil(world.now_s(), last_tip, step.reach.result.p_KT, step.reach.start_s, step.reach.end_s());
    last_tip = step.reach.result.p_KT;
    return !stop_;
  });
}

void TeachingSession::RunBody(int reaches) {
  int done = 0;
  lab::SimWorld& world = run_->world();
  // One learnt reach: stored (rest and, when practised in the music, deadline sample), published,
  // streamed, paced.
  const auto learnt = [&](const lab::PractisedReach& reach) {
    const std::int64_t seq = body_seq_ + 1;
    json payload = BodySampleJson(reach.rest);
    if (reach.at_deadline) payload["deadline"] = DeadlineSampleJson(*reach.at_deadline);
    journal_.AppendBody(seq, payload, run_->body());
    body_seq_ = seq;  // committed
    Publish();
    emit_(messages::Sample("body", seq, payload));
    Progress(++done, reaches);
    PaceUntil(reach.end_s, reach.rest.start, reach.rest.reached, reach.end_s - reach.rest.time_s, reach.end_s);
    return !stop_;
  };
  // What practice heard teaches the instrument model (and the recalibration): journaled as
  // instrument samples, with the forecast the note resolved.
  const auto heard = [&](const lab::PracticeHeard& h) {
    if (!h.learnt) return;  // a forecast without its sample: practice ended before it was heard
    records::InstrumentRecord record;
    record.explored = false;
    record.x_K = h.x_K;
    record.sound = h.sound;
    record.key = world.oracle().KeyAt(h.x_K);
    record.t_s = world.now_s();
    record.forecast = h.forecast;
    StoreInstrumentSample(records::InstrumentRecordJson(record));
  };
  run_->Practise(reaches, learnt, heard);
}

void TeachingSession::RunImitate(int repetitions, bool use_body_model) {
  const int n = static_cast<int>(run_->instrument().goals().size());
  const bool with_body = use_body_model && !run_->body().empty();
  // Repetitions as the experiments count them (lab::SequenceAttempt), numbered after the stored ones.
  std::int64_t next_repetition = 0;
  for (const lab::TrialOutcome& t : journal_.Trials()) next_repetition = std::max(next_repetition, t.repetition + 1);
  int done = 0;
  lab::SimWorld& world = run_->world();
  Eigen::Vector2d last_touch = world.touch_K();
  double last_onset = world.now_s();
  // Every note the robot plays is shown as it begins (paced in real time); attempts are stored.
  const auto on_note = [&](const lab::Beat& beat) {
    PaceUntil(beat.event.start_s, last_touch, beat.touch_K, last_onset, beat.event.start_s);
    last_touch = beat.touch_K;
    last_onset = beat.event.start_s;
    emit_(messages::Event(beat.event.index, beat.event.start_s, beat.event.sound, beat.event.silent(), beat.event.key,
                          "imitating"));
  };
  int empty_repetitions = 0;
  for (int rep = 0; rep < repetitions && !stop_; ++rep) {
    std::vector<lab::SequenceAttempt> sequences;
    const std::vector<lab::PairAttempt> attempts = run_->Imitate(n, with_body, &sequences, on_note);
    empty_repetitions += attempts.empty();
    for (const lab::PairAttempt& a : attempts) {
      const std::int64_t seq = trial_seq_ + 1;
      const json payload = records::TrialJson(a, with_body, a.repetition >= 0 ? next_repetition + a.repetition : -1);
      journal_.AppendTrial(seq, payload);
      trial_seq_ = seq;
      emit_(messages::Sample("trial", seq, payload));
      Progress(++done, repetitions * n);
    }
    next_repetition += static_cast<std::int64_t>(sequences.size());
    Publish();
  }
  if (empty_repetitions > 0) {
    emit_(messages::Error("No attempts", "in " + std::to_string(empty_repetitions) +
                                             " repetition(s) the robot never found itself on a goal it knows: explore more first"));
  }
}

}  // namespace notereach::server::app
