#include "notereach/lab/teaching_run.h"

#include <stdexcept>
#include <string>
#include <utility>

namespace notereach::lab {
namespace {

// The generators of a run, from its world's seed (the experiments' derivations since issue 12).
std::uint64_t ActSeed(std::uint64_t world_seed) { return world_seed * 131 + 3; }
std::uint64_t EvalSeed(std::uint64_t world_seed) { return world_seed * 7919 + 17; }
std::uint64_t SelfSeed(std::uint64_t world_seed) { return world_seed * 977 + 5; }

}  // namespace

TeachingRun::TeachingRun(TeachingRunOptions options, BofSource bof)
    : options_(std::move(options)),
      bof_(std::move(bof)),
      body_(options_.body),
      act_rng_(ActSeed(options_.world.seed)),
      eval_rng_(EvalSeed(options_.world.seed)),
      plateau_(options_.plateau) {}

SimWorld& TeachingRun::world() {
  if (!world_) {
    world_ = std::make_unique<SimWorld>(options_.world, bof_ ? bof_(options_.world) : LearnWorldBof(options_.world));
  }
  return *world_;
}

const InstrumentLearner& TeachingRun::instrument() const {
  if (!learner_) throw std::logic_error("TeachingRun: no demonstration yet");
  return *learner_;
}

std::vector<double> TeachingRun::goal_durations_s() const {
  return learner_ ? GoalDurations(*learner_) : std::vector<double>{};
}

std::vector<HeardEvent> TeachingRun::Hear(const std::vector<sim::Sound>& notes, sim::Rendering* audio) {
  std::vector<HeardEvent> heard = world().Listen(notes, audio);
  if (heard.size() != notes.size()) {
    throw std::runtime_error("not heard: heard " + std::to_string(heard.size()) + " events for " +
                             std::to_string(notes.size()) + " notes; try longer notes or fewer repeated ones");
  }
  return heard;
}

std::vector<HeardEvent> TeachingRun::Demonstrate(const std::vector<sim::Sound>& notes, sim::Rendering* audio) {
  std::vector<HeardEvent> heard = Hear(notes, audio);
  std::vector<Eigen::VectorXd> goals;
  for (const HeardEvent& h : heard) goals.push_back(h.sound);
  RestoreDemonstration(notes, std::move(goals));
  return heard;
}

void TeachingRun::RestoreDemonstration(const std::vector<sim::Sound>& notes, std::vector<Eigen::VectorXd> goals) {
  if (notes.size() != goals.size()) throw std::invalid_argument("TeachingRun: one goal per demonstrated note");
  auto learner = std::make_unique<InstrumentLearner>(std::move(goals), options_.world.layout,
                                                     learner_ ? learner_->options() : options_.instrument);
  if (learner_) learner->ContinueFrom(*learner_);  // p(X, S) does not depend on the goals
  learner_ = std::move(learner);
  demonstration_ = notes;
  forecasts_.clear();  // per goal index: they were of the old goals
  Refit();
}

void TeachingRun::RestoreInstrumentModel(engine::IncrementalGmm model) {
  if (!learner_) throw std::logic_error("TeachingRun: no demonstration yet");
  learner_->RestoreModel(std::move(model));
}

void TeachingRun::AddInstrumentSample(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound) {
  if (!learner_) throw std::logic_error("TeachingRun: no demonstration yet");
  learner_->AddSample(x_K, sound);
}

void TeachingRun::RememberInstrumentSample(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound) {
  if (!learner_) throw std::logic_error("TeachingRun: no demonstration yet");
  learner_->Remember(x_K, sound);
}

void TeachingRun::RestoreForecasts(std::vector<SuccessForecast> forecasts) {
  forecasts_ = std::move(forecasts);
  Refit();
}

void TeachingRun::ResetModels() {
  learner_.reset();
  body_ = engine::BodyModel(options_.body);
  demonstration_.clear();
  forecasts_.clear();
  Refit();
  plateau_ = engine::PlateauDetector(options_.plateau);
}

void TeachingRun::AddBodySample(const engine::BodySample& rest, const std::optional<engine::DeadlineSample>& at_deadline) {
  body_.Add(rest);
  if (at_deadline) body_.AddAtDeadline(*at_deadline);
}

void TeachingRun::RestoreEstimatedPrecision(double mean) { plateau_.Add(mean); }

void TeachingRun::Refit() {
  if (!options_.recalibrate || !learner_) {
    recalibration_ = SuccessRecalibration{};
    return;
  }
  const ImitationOptions& o = options_.imitation;
  std::vector<double> weights;
  if (o.recalibration_relevance == RecalibrationRelevance::kBelieved && !learner_->model().empty()) {
    // A forecast speaks for imitation's plans only where the robot would still aim for its goal.
    // SoundsLike reads the instrument model alone, so the planner needs no world (restoring a run
    // builds none) and the movement-time bound given is not used.
    ReachPlanner planner(*learner_, body_, sim::ControllerOptions{}.min_movement_time_s, o);
    weights = BelievedRelevance(forecasts_, planner);
  }
  recalibration_ = SuccessRecalibration::Fit(forecasts_, static_cast<int>(learner_->goals().size()), o.recalibrate_on,
                                             o.recalibration_prior_sd, o.recalibration_progress,
                                             o.recalibration_slack, weights.empty() ? nullptr : &weights,
                                             o.recalibration_near_m, o.recalibration_near_prior);
}

int TeachingRun::Explore(int samples, const ExploreSettings& settings, bool stop_on_plateau,
                         const std::function<bool(const ExploredSample&)>& on_sample) {
  if (!learner_) throw std::logic_error("TeachingRun: no demonstration yet");
  InstrumentOptions o = learner_->options();
  if (o.strategy != settings.strategy || o.candidates != settings.candidates || o.think_s != settings.think_s ||
      o.auto_budget != settings.auto_budget) {
    o.strategy = settings.strategy;
    o.candidates = settings.candidates;
    o.think_s = settings.think_s;
    o.auto_budget = settings.auto_budget;
    auto learner = std::make_unique<InstrumentLearner>(learner_->goals(), options_.world.layout, o);
    learner->ContinueFrom(*learner_);
    learner_ = std::move(learner);
  }
  SimWorld& w = world();
  const int goals = static_cast<int>(learner_->goals().size());
  const int real_draws = options_.real_draws;
  const int estimated_draws =
      options_.estimated_draws > 0 ? options_.estimated_draws : stop_on_plateau ? o.plateau_draws : 0;
  const int done = lab::Explore(w, *learner_, samples, [&](const ExplorationStep& step) {
    ExploredSample s{step, {}, {}, -1, -1, false};
    double real = 0, est = 0;
    // Per goal, real then estimated from one stream (the order the experiments always drew in).
    for (int g = 0; g < goals; ++g) {
      if (real_draws > 0) {
        s.real.push_back(RealPrecision(*learner_, g, demonstration_[static_cast<std::size_t>(g)], w.oracle(), real_draws,
                                       eval_rng_));
        real += s.real.back();
      }
      if (estimated_draws > 0) {
        s.estimated.push_back(learner_->EstimatedPrecision(g, estimated_draws, eval_rng_));
        est += s.estimated.back();
      }
    }
    if (real_draws > 0) s.real_mean = real / goals;
    if (estimated_draws > 0) {
      s.estimated_mean = est / goals;
      s.plateau = plateau_.Add(s.estimated_mean);
    }
    if (on_sample && !on_sample(s)) return false;
    return !(stop_on_plateau && s.plateau);
  });
  // Which forecasts the recalibration believes in depends on the instrument model: refitted on the
  // model exploration leaves, as a run restored from its journal refits it.
  if (options_.imitation.recalibration_relevance == RecalibrationRelevance::kBelieved && !forecasts_.empty()) Refit();
  return done;
}

int TeachingRun::Practise(int reaches, const std::function<bool(const PractisedReach&)>& on_reach,
                          const PracticeHearingObserver& on_heard) {
  SimWorld& w = world();
  int done = 0;
  if (learner_ && !learner_->model().empty()) {
    // Practice in the music (§IV-B): reaches towards the goals, timed by the sequence; each teaches
    // where the reach ends and where the hand is when the next note starts.
    const PracticeObserver learnt = [&](const engine::BodySample& rest, const engine::DeadlineSample& at_deadline) {
      ++done;
      return !on_reach || on_reach(PractisedReach{rest, at_deadline, w.now_s()});
    };
    if (options_.practice_learns_instrument) {
      PracticeBodyAndInstrument(w, *learner_, body_, reaches, options_.imitation, act_rng_, kPracticePerturbationM, learnt,
                                &forecasts_, on_heard);
    } else {
      PracticeBody(w, *learner_, body_, reaches, options_.imitation, act_rng_, kPracticePerturbationM, learnt);
    }
    Refit();
    return done;
  }
  // Nothing explored yet: reaches to uniform targets at a comfortable speed (where they end only).
  std::uniform_real_distribution<double> movement_time(1.0, 1.5), u(0, 1);
  const sim::Layout& layout = options_.world.layout;
  for (; done < reaches;) {
    const Eigen::Vector2d goal(u(act_rng_) * layout.width_m, u(act_rng_) * layout.height_m);
    const Reach reach = w.ReachTo(w.oracle().Clamp(goal), movement_time(act_rng_));
    const engine::BodySample sample = ToBodySample(reach);
    body_.Add(sample);
    ++done;
    if (on_reach && !on_reach(PractisedReach{sample, std::nullopt, reach.end_s()})) break;
  }
  return done;
}

std::vector<PairAttempt> TeachingRun::Imitate(int attempts, bool use_body_model, std::vector<SequenceAttempt>* sequences,
                                              const std::function<void(const Beat&)>& on_note) {
  if (!learner_) throw std::logic_error("TeachingRun: no demonstration yet");
  ImitationOptions o = options_.imitation;
  o.attempts = attempts;
  o.use_body_model = use_body_model && !body_.empty();
  return lab::Imitate(world(), *learner_, body_, demonstration_, o, act_rng_, sequences, on_note,
                      o.use_body_model ? &recalibration_ : nullptr);
}

SelfEvaluation TeachingRun::Evaluate() {
  return EvaluateTeaching(options_, instrument(), body_, recalibration_, world().controller_options(), &forecasts_);
}

SelfEvaluation EvaluateTeaching(const TeachingRunOptions& options, const InstrumentLearner& instrument,
                                const engine::BodyModel& body, const SuccessRecalibration& recalibration,
                                const sim::ControllerOptions& controller,
                                const std::vector<SuccessForecast>* forecasts) {
  SelfEvaluation self;
  const int n = static_cast<int>(instrument.goals().size());
  if (instrument.model().empty()) {
    const std::string unknown = "unknown: I have not explored the keyboard yet";
    for (int g = 0; g < n; ++g) self.pairs.push_back({g, (g + 1) % n, 0.0, -1, -1, -1, -1, unknown});
    self.sequence_text = unknown;
    return self;
  }
  std::mt19937_64 rng(SelfSeed(options.world.seed));
  return EvaluateSelf(instrument, body, GoalDurations(instrument), controller, rng, options.self_evaluation_draws,
                      options.imitation, options.recalibrate ? &recalibration : nullptr, forecasts);
}

}  // namespace notereach::lab
