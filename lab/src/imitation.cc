#include "notereach/lab/imitation.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>

#include "notereach/lab/teaching_run.h"
#include "parallel.h"
#include "internal.h"

namespace notereach::lab {
namespace {

using internal::kXDims;

}  // namespace

double ChargeMeasuredThinking(SimWorld& world, std::chrono::steady_clock::time_point wall_start) {
  const double elapsed_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  world.Think(elapsed_s);
  return elapsed_s;
}

ReachPlanner::ReachPlanner(const InstrumentLearner& instrument, const engine::BodyModel& body,
                           double min_movement_time_s, ImitationOptions options)
    : instrument_(instrument),
      body_(body),
      t_min_(min_movement_time_s),
      options_(std::move(options)),
      predictor_(instrument.model().empty() ? throw std::invalid_argument("ReachPlanner: the instrument model is empty")
                                            : instrument.model(),
                 kXDims, instrument.goals(), instrument.options().weights,
                 instrument.options().sound_prediction) {
  if (options_.candidates < 1 || options_.end_samples < 1 || options_.estimate_samples < 1 ||
      options_.movement_times.empty()) {
    throw std::invalid_argument("ReachPlanner: candidates, end_samples, estimate_samples and movement_times needed");
  }
  const engine::GaussianMixture mixture = instrument.model().Mixture();
  for (int k = 0; k < mixture.size(); ++k) {
    const engine::Gaussian& g = mixture.components[static_cast<std::size_t>(k)];
    const int ds = g.dim() - 2;
    Component c;
    const Eigen::Matrix2d sxx = g.covariance.topLeftCorner<2, 2>();
    c.precision_x = sxx.inverse();
    c.mean_x = g.mean.head<2>();
    c.log_weight = std::log(std::max(mixture.weights[static_cast<std::size_t>(k)], 1e-300)) - 0.5 * std::log(sxx.determinant());
    c.mean_s = g.mean.tail(ds);
    c.slope = g.covariance.bottomLeftCorner(ds, 2) * c.precision_x;
    c.cov_s = g.covariance.bottomRightCorner(ds, ds) - c.slope * g.covariance.topRightCorner(2, ds);
    c.trace = c.cov_s.trace();
    c.trace2 = (c.cov_s.array() * c.cov_s.array()).sum();
    components_.push_back(std::move(c));
  }
  variant_of_.assign(components_.size(), -1);
  if (!options_.sound_variants) return;
  const auto& goals = instrument.goals();
  // The goal each component's sound is within ε of (the nearest), −1 for none.
  std::vector<int> sounds_like(components_.size(), -1);
  for (std::size_t k = 0; k < components_.size(); ++k) {
    const std::optional<int> g = instrument.IdentifyGoal(components_[k].mean_s);
    if (g) sounds_like[k] = *g;
  }
  for (std::size_t j = 0; j < components_.size(); ++j) {
    if (sounds_like[j] >= 0) continue;
    double best = 1;  // squared distance of the X-means in pooled standard deviations
    for (std::size_t k = 0; k < components_.size(); ++k) {
      const int g = sounds_like[k];
      if (g < 0) continue;
      const double ioi = IoiSeconds(goals[static_cast<std::size_t>(g)]);
      if (std::abs(IoiSeconds(components_[j].mean_s) - ioi) > kVariantIoiTolerance * ioi) continue;
      const Eigen::Matrix2d pooled =
          0.5 * (mixture.components[j].covariance.topLeftCorner<2, 2>() + mixture.components[k].covariance.topLeftCorner<2, 2>());
      const Eigen::Vector2d d = components_[j].mean_x - components_[k].mean_x;
      const double d2 = d.dot(pooled.ldlt().solve(d));
      if (d2 < best) {
        best = d2;
        variant_of_[j] = g;
      }
    }
  }
}

std::size_t ReachPlanner::LogWeightsAt(const Eigen::Vector2d& x, std::vector<double>& log_w) const {
  log_w.resize(components_.size());
  std::size_t best = 0;
  for (std::size_t k = 0; k < components_.size(); ++k) {
    const Eigen::Vector2d d = x - components_[k].mean_x;
    log_w[k] = components_[k].log_weight - 0.5 * d.dot(components_[k].precision_x * d);
    if (log_w[k] > log_w[best]) best = k;
  }
  return best;
}

double ReachPlanner::GoalProbability(const Eigen::Vector2d& x, int goal) const {
  const Eigen::VectorXd& g = instrument_.goals()[static_cast<std::size_t>(goal)];
  std::vector<double> log_w;
  const std::size_t best = LogWeightsAt(x, log_w);
  const double top = log_w.empty() ? 0.0 : log_w[best];
  double total = 0, right = 0;
  for (std::size_t k = 0; k < components_.size(); ++k) {
    const double w = std::exp(log_w[k] - top);
    total += w;
    if (w < 1e-4) continue;
    const Component& c = components_[k];
    const Eigen::VectorXd delta = c.mean_s + c.slope * (x - c.mean_x) - g;
    const double eps2 = instrument_.epsilon() * instrument_.epsilon();
    if (variant_of_[k] == goal) {
      right += w;
      continue;
    }
    if (!options_.sound_spread) {
      if (delta.squaredNorm() < eps2) right += w;
      continue;
    }
    // ‖S − g‖² with S ~ 𝒩(μ, Σ): mean ‖δ‖² + tr Σ, variance 2 tr Σ² + 4 δᵀΣδ.
    const double mean = delta.squaredNorm() + c.trace;
    const double var = 2 * c.trace2 + 4 * delta.dot(c.cov_s * delta);
    right += w * 0.5 * std::erfc(-(eps2 - mean) / std::sqrt(2 * std::max(var, 1e-30)));
  }
  return total > 0 ? right / total : 0.0;
}

bool ReachPlanner::SoundsLike(const Eigen::Vector2d& x, int goal) {
  if (!options_.sound_variants) {
    return engine::SoundError(predictor_.PredictSound(x), instrument_.goals()[static_cast<std::size_t>(goal)]) <
           instrument_.epsilon();
  }
  return GoalAt(x) == goal;
}

std::optional<int> ReachPlanner::GoalAt(const Eigen::Vector2d& x) {
  if (const std::optional<int> g = instrument_.IdentifyGoal(predictor_.PredictSound(x)); g || !options_.sound_variants) {
    return g;
  }
  // The most responsible component at x (Bayes, as ŝ's): a variant of a goal or nothing.
  if (components_.empty()) return std::nullopt;
  std::vector<double> log_w;
  const std::size_t best = LogWeightsAt(x, log_w);
  const int variant = variant_of_[best];
  if (variant < 0) return std::nullopt;
  return variant;
}

std::optional<int> ReachPlanner::HearAs(const Eigen::Vector2d& x, const Eigen::VectorXd& s) const {
  if (const std::optional<int> g = instrument_.IdentifyGoal(s); g || !options_.sound_variants) return g;
  std::optional<int> out;
  double nearest = instrument_.epsilon();
  for (std::size_t k = 0; k < components_.size(); ++k) {
    if (variant_of_[k] < 0) continue;
    const Component& c = components_[k];
    const Eigen::Vector2d d = x - c.mean_x;
    if (d.dot(c.precision_x * d) >= 9) continue;
    const double err = engine::SoundError(s, c.mean_s + c.slope * d);
    if (err < nearest) {
      nearest = err;
      out = variant_of_[k];
    }
  }
  return out;
}

std::vector<Eigen::Vector2d> ReachPlanner::Candidates(int goal, int n, std::mt19937_64& rng) {
  if (goal >= 0 && static_cast<std::size_t>(goal) < without_candidates_.size() &&
      without_candidates_[static_cast<std::size_t>(goal)]) {
    return {};
  }
  const auto found = engine::SampleFilteredPositions(instrument_.model(), kXDims,
                                                     instrument_.goals()[static_cast<std::size_t>(goal)], 2 * n,
                                                     instrument_.epsilon(), std::max(80 * n, 400), rng, instrument_.options().weights,
                                                     engine::SoundPrediction::kMostResponsible,
                                                     instrument_.sampling_search().near_radius());
  const engine::Box& box = instrument_.workspace();
  const double m = options_.edge_margin_m;
  std::vector<Eigen::Vector2d> out;
  for (const engine::Vector& x : found.positions) {
    if (static_cast<int>(out.size()) == n) break;
    if ((x.array() >= box.lower.array() + m).all() && (x.array() <= box.upper.array() - m).all()) out.emplace_back(x);
  }
  return out;
}

Eigen::Vector2d ReachPlanner::Position(int goal, std::mt19937_64& rng) {
  const std::vector<Eigen::Vector2d> c = Candidates(goal, 1, rng);
  return c.empty() ? instrument_.SampleGoal(goal, 1, rng)[0] : c[0];
}

double ReachPlanner::MeanGoalProbability(const std::vector<Eigen::Vector2d>& touches, int goal) const {
  double sum = 0;
  const engine::Box& box = instrument_.workspace();
  // The fingertip cannot leave the keyboard.
  for (const Eigen::Vector2d& x : touches) sum += GoalProbability(x.cwiseMax(box.lower).cwiseMin(box.upper), goal);
  return touches.empty() ? 0.0 : sum / static_cast<double>(touches.size());
}

double ReachPlanner::EstimateSuccess(const Eigen::Vector2d& start, const Eigen::Vector2d& command,
                                     double movement_time_s, double deadline_s, int goal, int n,
                                     std::mt19937_64& rng) {
  return MeanGoalProbability(body_.SamplePositionsAtDeadline(start, command, movement_time_s, deadline_s, n, rng), goal);
}

double ReachPlanner::EstimateCalibratedSuccess(const Eigen::Vector2d& start, const Eigen::Vector2d& command,
                                               double movement_time_s, double deadline_s, int goal, int n,
                                               std::mt19937_64& rng) {
  const double p = MeanGoalProbability(
      body_.SampleCalibratedPositionsAtDeadline(start, command, movement_time_s, deadline_s, n, rng), goal);
  return recalibration_ ? recalibration_->Apply(goal, p, movement_time_s, deadline_s, &command) : p;
}

Eigen::Vector2d ReachPlanner::OnKeyboard(const Eigen::Vector2d& command) const {
  return instrument_.workspace().Clamp(command);
}

ReachPlan ReachPlanner::Plan(const Eigen::Vector2d& start, int goal, double deadline_s, bool use_body_model,
                             std::mt19937_64& rng) {
  const double tau = std::max(deadline_s, 0.05);
  std::vector<Eigen::Vector2d> positions = Candidates(goal, use_body_model ? options_.candidates : 1, rng);
  ReachPlan plan;
  plan.deadline_s = tau;
  plan.candidates = static_cast<int>(positions.size());
  if (positions.empty()) positions = instrument_.SampleGoal(goal, 1, rng);
  plan.target = plan.command = positions[0];
  plan.movement_time_s = t_min_;
  if (!use_body_model) return plan;
  double best = -1;
  const TimeFilter filter = options_.time_filter;
  const PlanCommands commands = options_.plan_commands;
  const auto scored = [&](const Eigen::Vector2d& c) -> Eigen::Vector2d {
    return commands == PlanCommands::kPlayed ? OnKeyboard(c) : c;
  };
  for (const Eigen::Vector2d& x : positions) {
    for (double T : options_.movement_times) {
      if (T < t_min_ || (T > tau && T != options_.movement_times.front())) continue;
      Eigen::Vector2d c;
      double p = 0;
      if (filter == TimeFilter::kRest) {
        // §IV-C, eqs. (8)–(11): the command whose rest position is expected on x, its landing at
        // rest, and the chance that it is at rest by the next onset.
        c = scored(body_.CorrectGoal(start, x, T).command);
        p = MeanGoalProbability(body_.SampleEndPositions(start, c, T, options_.end_samples, rng), goal) *
            body_.ProbabilityOnTime(start, c, T, tau - T);
      } else {
        // Fig. 13 for the deadline: the command whose touch at the next onset is expected on x.
        c = scored(body_.CorrectGoalAtDeadline(start, x, T, tau).command);
        p = EstimateSuccess(start, c, T, tau, goal, options_.end_samples, rng);
        if (filter == TimeFilter::kProduct) p *= body_.ProbabilityOnTime(start, c, T, tau - T);
      }
      // Ties (common: many candidates land right every time) go to the slower, surer reach.
      if (p > best || (p == best && T > plan.movement_time_s)) {
        best = p;
        plan.target = x;
        plan.command = c;
        plan.movement_time_s = T;
      }
    }
  }
  plan.score = best;
  // The estimate draws from a stream of its own (one value of rng, however many it draws), so
  // what is played does not depend on how success is estimated: estimators are compared on the
  // same attempts.
  std::mt19937_64 estimate_rng(rng());
  const Eigen::Vector2d estimated = commands == PlanCommands::kAsCorrected ? plan.command : OnKeyboard(plan.command);
  plan.success = EstimateCalibratedSuccess(start, estimated, plan.movement_time_s, tau, goal,
                                           options_.estimate_samples, estimate_rng);
  plan.on_time = body_.ProbabilityOnTime(start, estimated, plan.movement_time_s, tau - plan.movement_time_s);
  return plan;
}

namespace {

enum class Mode { kWithout, kWith, kPractice };

struct Decision {
  std::optional<int> here;  // the goal the robot believes it is on
  int next = 0;
  ReachPlan plan;
  Reach reach;
  bool rehearsal = false;  // practice planned it as imitation would
};

// The sequence played in the event clock (§IV-C), one decision per note. `on_beat` sees every
// note as it begins (before any decision); `on_decision` every decision (nullopt: the arm was
// still busy after the note, nothing was decided). Stops when either returns false, or after
// max_events notes.
// `planner` returns the planner for the instrument model as it is now (practice that learns the
// instrument model rebuilds it when the model has changed). `hearing`: what the robot hears at
// each onset (SimWorld::BeginEvent).
void PlaySequence(SimWorld& world, const InstrumentLearner& instrument, const std::function<ReachPlanner&()>& current,
                  Mode mode, int max_events, double perturbation_m, Hearing hearing, std::mt19937_64& rng,
                  const std::function<bool(const Beat&)>& on_beat,
                  const std::function<bool(const Beat&, const std::optional<Decision>&)>& on_decision) {
  const auto& goals = instrument.goals();
  const int n = static_cast<int>(goals.size());
  // Start on the first goal.
  world.ReachTo(current().Position(0, rng), world.controller_options().comfortable_movement_time_s);
  int block_left = 0;           // practice: reaches left in the current block
  bool block_rehearses = false;  // whether the block's reaches are rehearsals
  for (int event = 0; event < max_events; ++event) {
    const Beat beat = world.BeginEvent(hearing);
    if (!on_beat(beat)) return;
    ReachPlanner& planner = current();
    const ImitationOptions& o = planner.options();
    const double t_min = planner.min_movement_time_s();
    if (world.arm_free_s() > beat.event.end_s) {  // still moving: nothing to decide this note
      if (!on_decision(beat, std::nullopt)) return;
      world.WaitUntilEnd();
      continue;
    }
    // Where am I? ŝ at the hand, the nearest goal within ε (§IV-C) or one of its variants, else
    // back to the first goal.
    Decision d;
    d.here = planner.GoalAt(beat.touch_K);
    d.next = d.here ? (*d.here + 1) % n : 0;
    // The note's predicted length: the identified goal's IOI, else ŝ's.
    const double duration =
        IoiSeconds(d.here ? goals[static_cast<std::size_t>(*d.here)] : *instrument.PredictSound(beat.touch_K));
    // The decision assumes it takes think_s; measured thinking charges what it really took.
    const bool measured = o.think == ThinkCharge::kMeasured;
    const auto wall_start = std::chrono::steady_clock::now();
    if (!measured) world.Think(o.think_s);
    const double start_s = std::max(world.now_s() + (measured ? o.think_s : 0.0), world.arm_free_s());
    const double available = beat.event.start_s + std::max(duration, t_min) - start_s;
    const Eigen::Vector2d start_K = world.touch_K();
    // Practice rehearses in blocks of rehearsal_block reaches (one draw per block): a rehearsal
    // then mostly follows a rehearsal, as an attempt of imitation follows an attempt.
    bool rehearse = false;
    if (mode == Mode::kPractice && planner.body_model().num_deadline_samples() >= o.rehearse_after) {
      if (block_left == 0) {
        block_rehearses = std::uniform_real_distribution<double>(0.0, 1.0)(rng) < o.rehearsal_share;
        block_left = std::max(o.rehearsal_block, 1);
      }
      --block_left;
      rehearse = block_rehearses;
    }
    if (rehearse) {
      d.plan = planner.Plan(start_K, d.next, available, /*use_body_model=*/true, rng);
      d.rehearsal = true;
    } else if (mode == Mode::kPractice) {
      d.plan.target = planner.Position(d.next, rng);
      std::uniform_real_distribution<double> unit(-1.0, 1.0);
      Eigen::Vector2d offset;
      do offset = Eigen::Vector2d(unit(rng), unit(rng));
      while (offset.squaredNorm() > 1);
      d.plan.command = d.plan.target + perturbation_m * offset;
      std::vector<double> times;
      for (double T : o.movement_times)
        if (T >= t_min && (T <= available || T == o.movement_times.front())) times.push_back(T);
      d.plan.movement_time_s = times[std::uniform_int_distribution<std::size_t>(0, times.size() - 1)(rng)];
      d.plan.deadline_s = available;
    } else {
      d.plan = planner.Plan(start_K, d.next, available, mode == Mode::kWith, rng);
    }
    d.plan.think_s = measured ? ChargeMeasuredThinking(world, wall_start) : o.think_s;
    d.reach = world.ReachTo(d.plan.command, d.plan.movement_time_s);
    if (!on_decision(beat, d)) return;
    world.WaitUntilEnd();
  }
}

}  // namespace

std::vector<PairAttempt> Imitate(SimWorld& world, const InstrumentLearner& instrument, const engine::BodyModel& body,
                                 const std::vector<sim::Sound>& truth, const ImitationOptions& o, std::mt19937_64& rng,
                                 std::vector<SequenceAttempt>* sequences, const std::function<void(const Beat&)>& on_note,
                                 const SuccessRecalibration* recalibration) {
  const int n = static_cast<int>(instrument.goals().size());
  if (static_cast<int>(truth.size()) != n) throw std::invalid_argument("Imitate: one true sound per goal needed");
  if (instrument.model().empty()) throw std::invalid_argument("Imitate: the instrument model is empty");
  ReachPlanner planner(instrument, body, world.controller_options().min_movement_time_s, o);
  planner.set_recalibration(recalibration);
  struct {
    std::vector<PairAttempt> attempts;
    std::vector<SequenceAttempt> sequences;
  } out;
  std::optional<PairAttempt> pending;     // an attempt whose outcome the next note tells
  std::optional<SequenceAttempt> repetition;  // the repetition under way
  int expected_from = 0;                   // the goal the repetition's next attempt must start on
  auto end_repetition = [&](bool success) {
    repetition->success = success;
    out.sequences.push_back(*repetition);
    repetition.reset();
  };
  const auto on_beat = [&](const Beat& beat) {
    if (on_note) on_note(beat);
    if (pending) {
      pending->success = !beat.event.silent() && beat.event.sound == truth[static_cast<std::size_t>(pending->to)];
      pending->touch_K = beat.touch_K;
      out.attempts.push_back(*pending);
      if (repetition) {
        if (!pending->success) {
          end_repetition(false);
        } else if (++repetition->pairs_succeeded == n) {
          end_repetition(true);
        } else {
          expected_from = pending->to;
        }
      }
      pending.reset();
    }
    return static_cast<int>(out.attempts.size()) < o.attempts;
  };
  const auto on_decision = [&](const Beat& beat, const std::optional<Decision>& d) {
    const bool truly_here = d && d->here && !beat.event.silent() &&
                            beat.event.sound == truth[static_cast<std::size_t>(*d->here)];
    if (truly_here) {
      pending = PairAttempt{*d->here,         d->next, d->plan.success, d->plan.on_time, false, d->plan.movement_time_s,
                            d->plan.deadline_s, d->reach.start_K, d->plan.target, d->reach.goal_K, Eigen::Vector2d::Zero(),
                            d->plan.think_s};
    }
    // A repetition goes on only with an attempt from the goal it reached.
    if (repetition && !(pending && pending->from == expected_from)) end_repetition(false);
    if (!repetition && pending && pending->from == 0) {
      repetition = SequenceAttempt{};
      expected_from = 0;
    }
    // The repetition under way is pushed at this index when it ends.
    if (repetition && pending) pending->repetition = static_cast<int>(out.sequences.size());
    return true;
  };
  PlaySequence(world, instrument, [&]() -> ReachPlanner& { return planner; },
               o.use_body_model ? Mode::kWith : Mode::kWithout, 20 * o.attempts + 100, 0, Hearing::kNothing, rng, on_beat,
               on_decision);
  for (PairAttempt& a : out.attempts) {
    if (a.repetition >= static_cast<int>(out.sequences.size())) a.repetition = -1;  // left unfinished
  }
  if (sequences) *sequences = std::move(out.sequences);
  return std::move(out.attempts);
}

namespace {

// Practice; with `learn` (the same learner as `instrument`), every event heard also becomes an
// instrument sample (the touch at its onset, its sound), as in exploration.
void Practice(SimWorld& world, const InstrumentLearner& instrument, InstrumentLearner* learn, engine::BodyModel& body,
              int reaches, const ImitationOptions& options, std::mt19937_64& rng, double perturbation_m,
              const PracticeObserver& on_sample, std::vector<SuccessForecast>* forecasts,
              const PracticeHearingObserver& on_heard) {
  if (reaches <= 0) return;
  std::unique_ptr<ReachPlanner> planner;
  std::int64_t planned_at = -1;  // the instrument model's sample count the planner was built for
  const auto current = [&]() -> ReachPlanner& {
    if (!planner || instrument.model().num_samples() != planned_at) {
      planner = std::make_unique<ReachPlanner>(instrument, body, world.controller_options().min_movement_time_s, options);
      planned_at = instrument.model().num_samples();
    }
    return *planner;
  };
  std::map<int, Eigen::Vector2d> touched;  // event index → touch at its onset, until it is heard
  std::optional<Reach> last;  // the last reach, whose touch at the next onset is still to come
  std::map<int, SuccessForecast> forecast;  // event index → the forecast for the reach into it
  std::map<int, std::optional<int>> heard_as;  // event index → the goal its note was heard as
  std::map<int, sim::Sound> played;  // oracle (diagnosis only): event index → the sound it truly made
  std::mt19937_64 forecast_rng(0x5eedf0ca57ull);  // its own stream: forecasting changes no reach
  bool last_rehearsal = false;  // the latest reach was a rehearsal
  int learnt = 0;
  const auto on_beat = [&](const Beat& beat) {
    if (learn != nullptr) {
      touched[beat.event.index] = beat.touch_K;
      played[beat.event.index] = beat.event.silent() ? sim::Sound{"", 0} : beat.event.sound;
      for (const HeardEvent& h : beat.heard) {
        PracticeHeard heard;
        heard.event = h.index;
        const auto at = touched.find(h.index);
        heard_as[h.index] = at != touched.end() ? current().HearAs(at->second, h.sound) : instrument.IdentifyGoal(h.sound);
        heard_as.erase(heard_as.begin(), heard_as.lower_bound(h.index - 1));
        if (const auto f = forecast.find(h.index); f != forecast.end()) {
          const int n = static_cast<int>(instrument.goals().size());
          f->second.heard_goal = heard_as[h.index] == f->second.goal;
          const auto before = heard_as.find(h.index - 1);
          f->second.from_previous_goal = before != heard_as.end() && before->second == (f->second.goal + n - 1) % n;
          if (const auto truth = played.find(h.index); truth != played.end()) f->second.played_oracle = truth->second;
          played.erase(played.begin(), played.lower_bound(h.index - 1));
          forecasts->push_back(f->second);
          heard.forecast = f->second;
          forecast.erase(f);
        }
        if (const auto it = touched.find(h.index); it != touched.end()) {
          learn->AddSample(it->second, h.sound);
          heard.learnt = true;
          heard.x_K = it->second;
          heard.sound = h.sound;
          touched.erase(it);
        }
        if (on_heard && (heard.learnt || heard.forecast)) on_heard(heard);
      }
    }
    bool go_on = true;
    if (last) {
      const engine::BodySample rest = ToBodySample(*last);
      const engine::DeadlineSample at_deadline{last->start_K, last->goal_K, last->movement_time_s,
                                               std::max(beat.event.start_s - last->start_s, 1e-3), beat.touch_K};
      body.Add(rest);
      body.AddAtDeadline(at_deadline);
      last.reset();
      ++learnt;
      if (on_sample) go_on = on_sample(rest, at_deadline);
    }
    return go_on && learnt < reaches;
  };
  const auto on_decision = [&](const Beat& beat, const std::optional<Decision>& d) {
    if (!d) return true;
    last = d->reach;
    const bool previous_rehearsal = last_rehearsal;
    last_rehearsal = d->rehearsal;
    if (forecasts != nullptr && learn != nullptr) {
      const Reach& r = d->reach;
      // The deadline as the deadline sample will have it: from the reach's start to the next onset.
      const double tau = std::max(beat.event.end_s - r.start_s, 1e-3);
      const double p = current().EstimateCalibratedSuccess(r.start_K, r.goal_K, r.movement_time_s, tau, d->next,
                                                           options.estimate_samples, forecast_rng);
      SuccessForecast f{d->next, p, false, d->rehearsal};
      f.after_rehearsal = previous_rehearsal;
      f.start_K = r.start_K;
      f.deadline_s = std::max(d->plan.deadline_s, 1e-3);
      f.movement_time_s = r.movement_time_s;
      f.command_K = r.goal_K;
      f.target_K = d->plan.target;
      forecast[beat.event.index + 1] = f;
    }
    return true;
  };
  // Practice hears without waiting for perception, so that its reaches start as imitation's do
  // and the body model learns where the hand is at the next onset with imitation's timing.
  PlaySequence(world, instrument, current, Mode::kPractice, 4 * reaches + 100, perturbation_m,
               learn != nullptr ? Hearing::kSoFar : Hearing::kNothing, rng, on_beat, on_decision);
}

}  // namespace

void PracticeBody(SimWorld& world, const InstrumentLearner& instrument, engine::BodyModel& body, int reaches,
                  const ImitationOptions& options, std::mt19937_64& rng, double perturbation_m,
                  const PracticeObserver& on_sample) {
  Practice(world, instrument, nullptr, body, reaches, options, rng, perturbation_m, on_sample, nullptr, {});
}

void PracticeBodyAndInstrument(SimWorld& world, InstrumentLearner& instrument, engine::BodyModel& body, int reaches,
                               const ImitationOptions& options, std::mt19937_64& rng, double perturbation_m,
                               const PracticeObserver& on_sample, std::vector<SuccessForecast>* forecasts,
                               const PracticeHearingObserver& on_heard) {
  Practice(world, instrument, &instrument, body, reaches, options, rng, perturbation_m, on_sample, forecasts, on_heard);
}

namespace {

ImitationRun OneImitationRun(const ImitationExperimentOptions& o, int run) {
  const ExperimentOptions& c = o.common;
  TeachingRun teaching(TeachingOptions(o, run));
  teaching.Demonstrate(sim::ParseSequence(c.goals));
  teaching.Explore(c.samples, ExploreSettings{c.instrument.strategy, c.instrument.candidates, c.instrument.think_s,
                                                 c.instrument.auto_budget},
                   /*stop_on_plateau=*/false);
  teaching.Practise(o.body_reaches);
  ImitationRun out;
  out.run = run;
  out.seed = teaching.options().world.seed;
  out.practice_forecasts = teaching.forecasts();
  if (o.self_evaluation_draws > 0) out.self = teaching.Evaluate();
  out.without = teaching.Imitate(o.imitation.attempts, /*use_body_model=*/false, &out.sequences_without);
  out.with = teaching.Imitate(o.imitation.attempts, /*use_body_model=*/true, &out.sequences_with);
  return out;
}

}  // namespace

TeachingRunOptions TeachingOptions(const ImitationExperimentOptions& o, int run) {
  const ExperimentOptions& c = o.common;
  TeachingRunOptions t;
  t.world = RunWorld(c, run);
  t.instrument = c.instrument;
  t.body = o.body;
  t.imitation = o.imitation;
  t.practice_learns_instrument = o.practice_learns_instrument;
  t.recalibrate = o.recalibrate;
  t.self_evaluation_draws = o.self_evaluation_draws;
  return t;
}

std::vector<ImitationRun> RunImitationExperiment(const ImitationExperimentOptions& o, const ProgressFn& progress) {
  if (o.common.runs < 1 || o.imitation.attempts < 1) throw std::invalid_argument("imitation: need runs >= 1 and attempts >= 1");
  const std::vector<int> selected = SelectedRuns(o.common);
  std::vector<ImitationRun> runs(selected.size());
  ParallelFor(static_cast<int>(selected.size()), o.common.jobs, progress, [&](int i) {
    runs[static_cast<std::size_t>(i)] = OneImitationRun(o, selected[static_cast<std::size_t>(i)]);
  });
  return runs;
}

}  // namespace notereach::lab
