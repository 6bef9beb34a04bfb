#include "notereach/lab/instrument.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <optional>
#include <stdexcept>

#include "notereach/engine/special_functions.h"
#include "internal.h"

namespace notereach::lab {
namespace {

engine::IncrementalGmmOptions ModelOptions(const InstrumentOptions& o, int sound_dim, double epsilon) {
  engine::IncrementalGmmOptions m;
  if (o.sound_scale == SoundScale::kFromGoals) {
    const double chi2 = engine::ChiSquareQuantile(o.novelty_quantile, 2 + sound_dim);
    m.initial_scale = Eigen::VectorXd::Constant(2 + sound_dim, epsilon / std::sqrt(chi2));
  } else {
    m.initial_scale = Eigen::VectorXd::Constant(2 + sound_dim, o.scale_bof);
    m.initial_scale[1 + sound_dim] = kIoiWeight * o.scale_ioi_s;
  }
  m.initial_scale.head(2).setConstant(o.scale_x_m);
  m.novelty_quantile = o.novelty_quantile;
  m.min_scale = 0.02 * m.initial_scale;
  m.prune_min_age = o.prune_min_age;
  return m;
}

using internal::kXDims;

// Index of the sample touched nearest to x (Euclidean in the keyboard plane; the first of ties).
// Brute force: O(samples) per draw, ~1e6 distance evaluations for 1000 draws after 1000 samples.
std::size_t NearestHeard(const std::vector<HeardSample>& heard, const Eigen::Vector2d& x) {
  std::size_t best = 0;
  double best_d2 = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < heard.size(); ++i) {
    const double d2 = (heard[i].x_K - x).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best = i;
    }
  }
  return best;
}

std::vector<Eigen::VectorXd> CheckedGoals(std::vector<Eigen::VectorXd> goals) {
  if (goals.empty()) throw std::invalid_argument("InstrumentLearner: no goals");
  for (const auto& g : goals) {
    if (g.size() != goals[0].size() || !g.allFinite()) throw std::invalid_argument("InstrumentLearner: goals differ in size or are not finite");
  }
  return goals;
}

}  // namespace

InstrumentLearner::InstrumentLearner(std::vector<Eigen::VectorXd> goals, const sim::Layout& layout,
                                     InstrumentOptions options)
    : options_(std::move(options)),
      goals_(CheckedGoals(std::move(goals))),
      epsilon_(Epsilon(goals_, options_.epsilon_fraction)),
      model_(ModelOptions(options_, static_cast<int>(goals_[0].size()), epsilon_)),
      reaches_(options_.scale_x_m) {
  box_.lower = Eigen::Vector2d::Zero();
  box_.upper = Eigen::Vector2d(layout.width_m, layout.height_m);
}

double InstrumentLearner::Epsilon(const std::vector<Eigen::VectorXd>& goals, double epsilon_fraction) {
  double nearest = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < goals.size(); ++i)
    for (std::size_t j = 0; j < i; ++j) {
      const double d = (goals[i] - goals[j]).norm();
      if (d > 0.05) nearest = std::min(nearest, d);  // identical notes heard twice are one goal
    }
  return std::isfinite(nearest) ? epsilon_fraction * nearest : 0.3;
}

void InstrumentLearner::AddSample(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound) {
  Eigen::VectorXd z(2 + sound.size());
  z << x_K, sound;
  model_.Update(z);
  heard_.push_back({x_K, sound});
}

void InstrumentLearner::Remember(const Eigen::Vector2d& x_K, const Eigen::VectorXd& sound) {
  if (!x_K.allFinite() || sound.size() != goals_[0].size() || !sound.allFinite())
    throw std::invalid_argument("InstrumentLearner::Remember: a finite touch and a sound of the goals' size");
  heard_.push_back({x_K, sound});
}

void InstrumentLearner::ContinueFrom(const InstrumentLearner& from) {
  RestoreModel(from.model_);
  heard_ = from.heard_;
  if (options_.predict_touch || options_.landing_novelty) reaches_ = from.reaches_;  // kept only for them (NoteReach)
}

void InstrumentLearner::NoteReach(const Eigen::Vector2d& aimed_K, const Eigen::Vector2d& touched_K) {
  if (!aimed_K.allFinite() || !touched_K.allFinite()) throw std::invalid_argument("InstrumentLearner::NoteReach: positions must be finite");
  if (options_.predict_touch || options_.landing_novelty) reaches_.Add(aimed_K, touched_K);  // unused otherwise: not kept
}

void InstrumentLearner::RestoreModel(engine::IncrementalGmm model) {
  if (model.dim() != 2 + goals_[0].size()) {
    throw std::invalid_argument("InstrumentLearner::RestoreModel: model dimension " + std::to_string(model.dim()) +
                                ", expected " + std::to_string(2 + goals_[0].size()));
  }
  model_ = std::move(model);
}

engine::Selection InstrumentLearner::Choose(std::mt19937_64& rng,
                                            std::optional<std::chrono::steady_clock::time_point> deadline) const {
  engine::SelectionOptions s;
  s.strategy = options_.strategy;
  s.temperature = options_.temperature;
  s.weights = options_.weights;
  s.max_candidates = options_.candidates;
  s.deadline = deadline;
  s.keep_candidates = options_.keep_candidates;
  s.prediction = options_.sound_prediction;
  s.search = goal_search();
  if (options_.predict_touch) s.reaches = &reaches_;
  if (s.max_candidates == 0 && !s.deadline) s.max_candidates = 1;
  return engine::SelectNextPosition(model_, kXDims, goals_, box_, s, rng);
}

std::vector<Eigen::Vector2d> InstrumentLearner::SampleGoal(int goal, int n, std::mt19937_64& rng) const {
  // With search_in_sampling off, the paper's conditioning: where nothing heard is within ε of g,
  // the least-far sounds may still be the best guess of where g is (a key whose sound has two
  // perceived variants is heard as the other one most of the time).
  const engine::GoalSearch search = sampling_search();
  const engine::GoalSampler sampler(model_, kXDims, {goals_.at(static_cast<std::size_t>(goal))}, box_, options_.weights,
                                    search.radius, search.near_only);
  std::vector<Eigen::Vector2d> out;
  out.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) out.emplace_back(sampler.Draw(rng));
  return out;
}

std::optional<Eigen::VectorXd> InstrumentLearner::PredictSound(const Eigen::Vector2d& x_K) const {
  if (model_.empty()) return std::nullopt;
  return engine::PredictOutput(model_.Mixture(), kXDims, x_K, options_.sound_prediction);
}

double InstrumentLearner::EstimatedPrecision(int goal, int n, std::mt19937_64& rng) const {
  if (model_.empty() || n <= 0) return 0;
  const Eigen::VectorXd& g = goals_.at(static_cast<std::size_t>(goal));
  // Nearest-pluck: whether each remembered sample was heard as g, once per call; the others ask
  // the mixture (a scorer's caches, built only for them).
  std::vector<char> heard_as_g;
  std::optional<engine::EntropyScorer> predictor;
  if (options_.estimate == PrecisionEstimate::kNearestPluck) {
    if (heard_.empty()) return 0;
    heard_as_g.reserve(heard_.size());
    for (const HeardSample& h : heard_) heard_as_g.push_back(engine::SoundError(h.sound, g) < epsilon_);
  } else {
    predictor.emplace(model_, kXDims, std::vector<Eigen::VectorXd>{g}, options_.weights, options_.sound_prediction);
  }
  double right = 0;
  for (const Eigen::Vector2d& x : SampleGoal(goal, n, rng)) {
    switch (options_.estimate) {
      case PrecisionEstimate::kNearestPluck: right += heard_as_g[NearestHeard(heard_, x)]; break;
      case PrecisionEstimate::kExpected: right += predictor->ProbabilityNear(x, g, epsilon_); break;
      case PrecisionEstimate::kPredicted: right += engine::SoundError(predictor->PredictSound(x), g) < epsilon_; break;
      case PrecisionEstimate::kWhereHeard: right += predictor->WhereHeard(x, g, epsilon_); break;
    }
  }
  return right / n;
}

engine::GoalSearch InstrumentLearner::sampling_search() const {
  return options_.search_in_sampling ? goal_search() : engine::GoalSearch{};
}

engine::GoalSearch InstrumentLearner::goal_search() const {
  if (!options_.search_goals) return {};
  engine::GoalSearch search{.radius = epsilon_,
                            .share = options_.search_share,
                            .concentration = options_.search_concentration,
                            .near_only = options_.near_components};
  if (options_.landing_novelty) {
    const std::vector<Eigen::VectorXd>& misses = reaches_.misses();
    const std::size_t keep = std::min(misses.size(), static_cast<std::size_t>(std::max(options_.landing_misses, 0)));
    search.landing.assign(misses.end() - static_cast<std::ptrdiff_t>(keep), misses.end());
  }
  return search;
}

std::optional<int> InstrumentLearner::IdentifyGoal(const Eigen::VectorXd& sound) const {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < goals_.size(); ++i) {
    const double d = engine::SoundError(sound, goals_[i]);
    if (d < best_d) {
      best_d = d;
      best = static_cast<int>(i);
    }
  }
  if (best >= 0 && best_d < epsilon_) return best;
  return std::nullopt;
}

double AutoBudgetS(const InstrumentOptions& o, double event_end_s, double now_s, double min_movement_time_s) {
  if (!std::isfinite(event_end_s) || !std::isfinite(now_s) || !std::isfinite(min_movement_time_s)) {
    throw std::invalid_argument("AutoBudgetS: times must be finite");
  }
  return std::max(event_end_s - now_s - min_movement_time_s - o.reach_margin_s, o.auto_budget_floor_s);
}

int Explore(SimWorld& world, InstrumentLearner& learner, int samples,
            const std::function<bool(const ExplorationStep&)>& on_sample) {
  std::map<int, std::pair<Eigen::Vector2d, sim::Sound>> touched;  // event index → touch, truth
  int learnt = 0;
  const bool watch = learner.options().stop_on_plateau;
  std::optional<engine::PlateauDetector> detector;
  std::mt19937_64 eval_rng;
  if (watch) {
    detector.emplace(learner.options().plateau);
    eval_rng.seed(world.rng()());
  }
  engine::Selection last_selection;
  Reach last_reach;
  bool reached = false;
  while (learnt < samples) {
    const Beat beat = world.BeginEvent();
    const double onset_s = world.now_s();
    // With reach_ahead a reach planned for a later onset is paired with the touch once it landed.
    if (reached && !(learner.options().reach_ahead && world.arm_free_s() > world.now_s())) {
      learner.NoteReach(last_reach.goal_K, beat.touch_K);
      reached = false;
    }
    touched[beat.event.index] = {beat.touch_K, beat.event.sound};
    for (const HeardEvent& h : beat.heard) {
      const auto it = touched.find(h.index);
      if (it == touched.end()) continue;
      learner.AddSample(it->second.first, h.sound);
      ++learnt;
      ExplorationStep step{learnt, it->second.first, h.sound, it->second.second, last_selection, last_reach};
      touched.erase(it);
      if (watch) {
        double mean = 0;
        const int n = static_cast<int>(learner.goals().size());
        for (int g = 0; g < n; ++g) mean += learner.EstimatedPrecision(g, learner.options().plateau_draws, eval_rng);
        step.estimated_precision = mean / n;
        step.plateau = detector->Add(step.estimated_precision);
      }
      if (on_sample && !on_sample(step)) return learnt;
      if (learnt >= samples || step.plateau) return learnt;
    }
    const InstrumentOptions& o = learner.options();
    if (o.reach_ahead && world.arm_free_s() > world.event_end_s()) {
      // The reach on its way was planned for the onset after the next: no decision this note.
      last_selection = engine::Selection{};
      world.WaitUntilEnd();
      continue;
    }
    // Decide during this note, then reach so as to be there when the next one starts.
    const auto t0 = std::chrono::steady_clock::now();
    std::optional<std::chrono::steady_clock::time_point> deadline;
    const bool anytime = o.auto_budget || o.candidates == 0;
    const double budget_s =
        o.auto_budget ? AutoBudgetS(o, world.event_end_s(), world.now_s(), world.controller_options().min_movement_time_s)
                      : o.think_s;
    if (anytime) deadline = t0 + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(budget_s));
    last_selection = learner.Choose(world.rng(), deadline);
    world.Think(anytime ? last_selection.elapsed_s : o.think_s);
    const double start = std::max(world.now_s(), world.arm_free_s());
    double movement_time_s = world.event_end_s() - start - o.reach_margin_s;
    const double reach_ahead_min_s = o.reach_ahead_factor * world.controller_options().min_movement_time_s;
    if (o.reach_ahead && movement_time_s < reach_ahead_min_s) movement_time_s += world.event_end_s() - onset_s;
    last_reach = world.ReachTo(last_selection.position, movement_time_s);
    reached = true;
    world.WaitUntilEnd();
  }
  return learnt;
}

double RealPrecision(const InstrumentLearner& learner, int goal, const sim::Sound& truth,
                     const sim::Oracle& oracle, int n, std::mt19937_64& rng) {
  if (n <= 0) return 0;
  int right = 0;
  for (const Eigen::Vector2d& x : learner.SampleGoal(goal, n, rng)) right += oracle.Produces(x, truth);
  return static_cast<double>(right) / n;
}

}  // namespace notereach::lab
