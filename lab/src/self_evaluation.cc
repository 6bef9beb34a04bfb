#include "notereach/lab/self_evaluation.h"

#include <algorithm>
#include <map>
#include <memory>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "notereach/lab/imitation.h"

namespace notereach::lab {

std::string DescribeLikelihood(double p) {
  char number[16];
  std::snprintf(number, sizeof number, "%.2f", p);
  const char* word = p >= 0.7 ? "likely" : p >= 0.4 ? "uncertain" : "unlikely";
  return std::string(word) + " (" + number + ")";
}

std::vector<double> GoalDurations(const InstrumentLearner& instrument) {
  std::vector<double> out;
  for (const Eigen::VectorXd& g : instrument.goals()) out.push_back(IoiSeconds(g));
  return out;
}

SelfEvaluation EvaluateSelf(const InstrumentLearner& instrument, const engine::BodyModel& body,
                            const std::vector<double>& goal_durations_s, const sim::ControllerOptions& controller,
                            std::mt19937_64& rng, int draws) {
  return EvaluateSelf(instrument, body, goal_durations_s, controller, rng, draws, ImitationOptions{});
}

namespace {

double Logit(double p) {
  const double q = std::clamp(p, 1e-3, 1 - 1e-3);
  return std::log(q / (1 - q));
}

}  // namespace

double RecalibrationSlackCovariate(RecalibrationSlack slack, double movement_time_s, double deadline_s) {
  if (slack == RecalibrationSlack::kOff || !(movement_time_s > 0) || !(deadline_s > 0)) return 0;
  constexpr double kUnitS = 0.1, kBoundS = 0.3;
  if (slack == RecalibrationSlack::kLateness) return std::clamp(movement_time_s - deadline_s, 0.0, kBoundS) / kUnitS;
  return std::clamp(deadline_s - movement_time_s, -kBoundS, kBoundS) / kUnitS;
}

namespace {

using Vector6d = SuccessRecalibration::Row;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// The MAP of one goal's map over its rows (each forecast's covariates), what was heard and each
// row's weight, under the prior 𝒩(prior_mean, σ²) on each coefficient (prior_precision = 1/σ²).
Vector6d FitRows(const std::vector<Vector6d>& rows, const std::vector<double>& heard, const std::vector<double>& weight,
                 double prior_precision, const Vector6d& prior_mean) {
  // Minimise −Σ log-likelihood + ‖θ − prior_mean‖² / 2σ²: strictly convex, so
  // its minimum is the MAP. Newton from the prior mean, each step halved until the objective does
  // not rise: a full step can overshoot where the forecasts are near 0 or 1 (|logit| up to 6.9),
  // and undamped iterates then run off to a step-function map (issue 13's thirteenth round).
  // A covariate a mode does not use has input 0, so its coefficient stays at its prior mean's (0).
  // Newton starts at the prior mean: the identity for Fit's maps, the goal's map for Apply's refit.
  Vector6d theta = prior_mean;
  const auto objective = [&](const Vector6d& t) {
    double v = 0.5 * prior_precision * (t - prior_mean).squaredNorm();
    for (std::size_t k = 0; k < rows.size(); ++k) {
      // −log σ(z) for a success, −log(1 − σ(z)) for a failure: softplus(∓z), computed stably.
      const double z = heard[k] > 0 ? -t.dot(rows[k]) : t.dot(rows[k]);
      v += weight[k] * (z > 0 ? z + std::log1p(std::exp(-z)) : std::log1p(std::exp(z)));
    }
    return v;
  };
  double value = objective(theta);
  for (int iteration = 0; iteration < 100; ++iteration) {
    Vector6d gradient = prior_precision * (theta - prior_mean);
    Matrix6d hessian = prior_precision * Matrix6d::Identity();
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const double q = 1 / (1 + std::exp(-theta.dot(rows[k])));
      gradient += weight[k] * (q - heard[k]) * rows[k];
      hessian += weight[k] * q * (1 - q) * rows[k] * rows[k].transpose();
    }
    const Vector6d step = hessian.ldlt().solve(gradient);
    double length = 1;
    Vector6d next = theta - step;
    double next_value = objective(next);
    while (next_value > value && length > 1e-8) {
      length /= 2;
      next = theta - length * step;
      next_value = objective(next);
    }
    if (next_value > value) break;  // no descent left: at the minimum to rounding
    theta = next;
    value = next_value;
    if (length * step.norm() < 1e-10) break;
  }
  return theta;
}

// Fit's prior mean: the identity map p' = p.
const Vector6d kIdentityMap{{0.0, 1.0, 0.0, 0.0, 0.0, 0.0}};

}  // namespace

// The map Apply uses from a fit's coefficients: a reach that starts on the previous goal (after a
// rehearsal), as a pair's attempt does, at the end of practice (the progress covariate's 0).
SuccessRecalibration::GoalMap SuccessRecalibration::MapOf(const Row& theta) {
  return {theta[0] + theta[2] + theta[3], theta[1], theta[5]};
}

SuccessRecalibration SuccessRecalibration::Fit(const std::vector<SuccessForecast>& forecasts, int goals,
                                               RecalibrationData data, double prior_sd, bool progress,
                                               RecalibrationSlack slack, const std::vector<double>* weights,
                                               double near_m, RecalibrationNearPrior near_prior) {
  if (goals < 0) throw std::invalid_argument("SuccessRecalibration: goals must be >= 0");
  if (!(prior_sd > 0) || !std::isfinite(prior_sd)) {
    throw std::invalid_argument("SuccessRecalibration: prior_sd must be positive and finite");
  }
  if (!(near_m >= 0) || !std::isfinite(near_m)) {
    throw std::invalid_argument("SuccessRecalibration: near_m must be finite and >= 0");
  }
  const double prior_precision = 1 / (prior_sd * prior_sd);
  SuccessRecalibration out;
  out.maps_.assign(static_cast<std::size_t>(goals), GoalMap{});
  out.slack_ = slack;
  out.near_m_ = near_m;
  out.prior_precision_ = prior_precision;
  // With near_m, each goal's rows are kept for Apply's refit near a plan's command.
  auto kept = near_m > 0 ? std::make_shared<std::vector<GoalRows>>(static_cast<std::size_t>(goals)) : nullptr;
  for (const SuccessForecast& f : forecasts) {
    if (f.goal < 0 || f.goal >= goals) throw std::invalid_argument("SuccessRecalibration: goal out of range");
    if (!(f.estimated >= 0 && f.estimated <= 1)) throw std::invalid_argument("SuccessRecalibration: forecast outside [0, 1]");
  }
  if (weights != nullptr) {
    if (weights->size() != forecasts.size()) throw std::invalid_argument("SuccessRecalibration: one weight per forecast");
    for (double w : *weights) {
      if (!(w >= 0) || !std::isfinite(w)) throw std::invalid_argument("SuccessRecalibration: a weight must be finite and >= 0");
    }
  }
  const auto chosen = [data](const SuccessForecast& f) {
    switch (data) {
      case RecalibrationData::kAll: return true;
      case RecalibrationData::kRehearsals:
      case RecalibrationData::kRehearsalsByStart:
      case RecalibrationData::kRehearsalsByRegime: return f.rehearsal;
      case RecalibrationData::kRehearsalsFromPrevious: return f.rehearsal && f.from_previous_goal;
    }
    return true;
  };
  const bool by_regime = data == RecalibrationData::kRehearsalsByRegime;
  const bool by_start = data == RecalibrationData::kRehearsalsByStart || by_regime;
  std::vector<int> count(static_cast<std::size_t>(goals), 0);
  // A forecast of weight 0 is left out, so it does not count towards a goal's rehearsals either.
  for (std::size_t i = 0; i < forecasts.size(); ++i) {
    const SuccessForecast& f = forecasts[i];
    count[static_cast<std::size_t>(f.goal)] += chosen(f) && (weights == nullptr || (*weights)[i] > 0);
  }
  const double n = static_cast<double>(forecasts.size());
  for (int g = 0; g < goals; ++g) {
    const bool only_chosen = count[static_cast<std::size_t>(g)] >= kMinRehearsalForecasts;
    // The goal's design: one row per forecast it learns from, and what was heard.
    std::vector<Vector6d> rows;
    std::vector<double> heard, weight;
    std::vector<Eigen::Vector2d> commands;
    for (std::size_t i = 0; i < forecasts.size(); ++i) {
      const SuccessForecast& f = forecasts[i];
      if (f.goal != g || (only_chosen && !chosen(f))) continue;
      const double from = by_start && f.from_previous_goal ? 1.0 : 0.0;
      // How far practice had come when the forecast was made: −1 at its start, 0 at its last reach.
      const double when = progress ? static_cast<double>(i + 1) / n - 1 : 0.0;
      rows.push_back(Vector6d{{1.0, Logit(f.estimated), from, by_regime && f.after_rehearsal ? from : 0.0, when,
                               RecalibrationSlackCovariate(slack, f.movement_time_s, f.deadline_s)}});
      heard.push_back(f.heard_goal ? 1.0 : 0.0);
      weight.push_back(weights != nullptr ? (*weights)[i] : 1.0);
      commands.push_back(f.command_K);
    }
    const Row theta = FitRows(rows, heard, weight, prior_precision, kIdentityMap);
    out.maps_[static_cast<std::size_t>(g)] = MapOf(theta);
    if (kept) {
      (*kept)[static_cast<std::size_t>(g)] = {std::move(rows), std::move(heard), std::move(weight), std::move(commands),
                                              near_prior == RecalibrationNearPrior::kGoal ? theta : kIdentityMap};
    }
  }
  out.rows_ = std::move(kept);
  return out;
}

std::vector<double> BelievedRelevance(const std::vector<SuccessForecast>& forecasts, ReachPlanner& planner) {
  std::vector<double> weights;
  weights.reserve(forecasts.size());
  for (const SuccessForecast& f : forecasts) {
    weights.push_back(f.target_K.isZero() || planner.SoundsLike(f.target_K, f.goal) ? 1.0 : 0.0);
  }
  return weights;
}

double SuccessRecalibration::Apply(int goal, double p, double movement_time_s, double deadline_s,
                                   const Eigen::Vector2d* command) const {
  if (goal < 0 || goal >= static_cast<int>(maps_.size())) return p;
  GoalMap m = maps_[static_cast<std::size_t>(goal)];
  if (rows_ && command != nullptr) {
    // The map of the forecasts sent near this plan's command (a forecast recorded without one
    // keeps its weight): the experience of the reaches this plan repeats.
    const GoalRows& r = (*rows_)[static_cast<std::size_t>(goal)];
    std::vector<double> weight = r.weight;
    const double inv = 1 / (near_m_ * near_m_);
    for (std::size_t k = 0; k < weight.size(); ++k) {
      if (!r.commands[k].isZero()) weight[k] *= std::exp(-0.5 * (r.commands[k] - *command).squaredNorm() * inv);
    }
    m = MapOf(FitRows(r.rows, r.heard, weight, prior_precision_, r.prior_mean));
  }
  const double h = RecalibrationSlackCovariate(slack_, movement_time_s, deadline_s);
  return 1 / (1 + std::exp(-(m.intercept + m.slope * Logit(p) + m.slack * h)));
}

std::pair<double, double> SuccessRecalibration::Map(int goal) const {
  if (goal < 0 || goal >= static_cast<int>(maps_.size())) return {0.0, 1.0};
  const GoalMap& m = maps_[static_cast<std::size_t>(goal)];
  return {m.intercept, m.slope};
}

double SuccessRecalibration::SlackCoefficient(int goal) const {
  if (goal < 0 || goal >= static_cast<int>(maps_.size())) return 0;
  return maps_[static_cast<std::size_t>(goal)].slack;
}

namespace {

std::string Format(const char* format, double a, double b = 0, double c = 0) {
  char text[96];
  std::snprintf(text, sizeof text, format, a, b, c);
  return text;
}

// The verdict on one pair and its reason in words (PairEstimate::text).
std::string PairReason(const PairEstimate& e, bool found_from, bool found_to, int planned, int draws, double on_time) {
  const std::string from = std::to_string(e.from + 1), to = std::to_string(e.to + 1);
  std::string text = DescribeLikelihood(e.success);
  // Imitation still plays a goal it has no sure place for (where its sound is most likely), so
  // the estimate is that of what it would play; the reason says why it is not sure.
  if (!found_to) return text + ": I have not found where goal " + to + " sounds yet (I would try where it most likely is)";
  if (!found_from) return text + ": I have not found where goal " + from + " sounds yet, so I rarely start from it";
  const std::string timing =
      planned > 0 ? Format("I have %.2f s and take %.2f ± %.2f s", e.time_available_s, e.reach_time_s, e.reach_time_sd_s)
                  : std::string("the arm is still moving when goal ") + from + " ends";
  if (e.success >= 0.4) {
    return text + ": goal " + to + " at " + Format("%.0f", 100 * e.target_precision) + " % estimated precision; from goal " +
           from + " " + timing;
  }
  if (planned < draws / 2 || on_time < 0.5 * planned) return text + ": " + from + "→" + to + " needs a faster reach than I can make: " + timing;
  return text + ": my reaches for " + from + "→" + to + " often end off goal " + to + " (" +
         Format("%.0f", 100 * e.target_precision) + " % estimated precision; " + timing + ")";
}

}  // namespace

SelfEvaluation EvaluateSelf(const InstrumentLearner& instrument, const engine::BodyModel& body,
                            const std::vector<double>& goal_durations_s, const sim::ControllerOptions& controller,
                            std::mt19937_64& rng, int draws, const ImitationOptions& imitation,
                            const SuccessRecalibration* recalibration,
                            const std::vector<SuccessForecast>* experience) {
  const int n = static_cast<int>(instrument.goals().size());
  if (instrument.model().empty()) throw std::invalid_argument("EvaluateSelf: the instrument model is empty");
  if (static_cast<int>(goal_durations_s.size()) != n) {
    throw std::invalid_argument("EvaluateSelf: " + std::to_string(goal_durations_s.size()) + " durations for " +
                                std::to_string(n) + " goals");
  }
  if (draws < 1) throw std::invalid_argument("EvaluateSelf: draws must be >= 1");
  const double t_min = controller.min_movement_time_s;
  ReachPlanner planner(instrument, body, t_min, imitation);
  planner.set_recalibration(recalibration);
  SelfEvaluation out;
  std::vector<bool> found(static_cast<std::size_t>(n));
  for (int g = 0; g < n; ++g) {
    out.estimated_precision.push_back(instrument.EstimatedPrecision(g, std::max(draws, 100), rng));
    found[static_cast<std::size_t>(g)] = !planner.Candidates(g, 4, rng).empty();
  }
  // A goal without candidates now has none in the draws either: not searched again for each
  // (the search that finds nothing is the slowest, and it ran draws × pairs times).
  std::vector<bool> without(static_cast<std::size_t>(n));
  for (int g = 0; g < n; ++g) without[static_cast<std::size_t>(g)] = !found[static_cast<std::size_t>(g)];
  planner.set_without_candidates(std::move(without));
  // The time a decision has after a note's onset when the arm is free: the note less the
  // thinking; the arm may still be busy with the reach into the note, which shortens it more.
  auto after_think = [&](int g) { return std::max(goal_durations_s[static_cast<std::size_t>(g)], t_min) - imitation.think_s; };
  const engine::Box& box = instrument.workspace();
  const auto on_keyboard = [&](const Eigen::Vector2d& x) -> Eigen::Vector2d { return x.cwiseMax(box.lower).cwiseMin(box.upper); };
  // One pair's plans, as Imitate would make them, and what the evaluation says of them.
  struct PairDraws {
    double success = 0, on_time = 0;
    int draws = 0, planned = 0;
    // The time the reach has and the time it takes, over the planned draws: Σ, Σ², and the
    // time-error model's own variance (law of total variance).
    double tau_sum = 0, take_sum = 0, take_sq = 0, take_var = 0;
    // The pair as a step of the sequence (BusyArrivals): a busy arrival there is a failure.
    // seq_draws 0: the same as the pair's own figures.
    double seq_success = 0;
    int seq_draws = 0, busy = 0;
  };
  // Accounts one plan and returns the success it added.
  const auto account = [&](PairDraws& p, const Eigen::Vector2d& start, const ReachPlan& plan, double tau, int b) {
    const double success = imitation.use_body_model
                               ? plan.success
                               : planner.EstimateCalibratedSuccess(start, plan.command, plan.movement_time_s, tau, b,
                                                                   imitation.estimate_samples, rng);
    p.success += success;
    p.on_time += body.ProbabilityOnTime(start, plan.command, plan.movement_time_s, tau - plan.movement_time_s);
    const engine::GaussianMixture dt_plan = body.TimeError(start, plan.command, plan.movement_time_s);
    double mean = 0, second = 0;
    for (int k = 0; k < dt_plan.size(); ++k) {
      const double m = dt_plan.components[static_cast<std::size_t>(k)].mean(0);
      const double v = dt_plan.components[static_cast<std::size_t>(k)].covariance(0, 0);
      mean += dt_plan.weights[static_cast<std::size_t>(k)] * m;
      second += dt_plan.weights[static_cast<std::size_t>(k)] * (v + m * m);
    }
    const double take = plan.movement_time_s + mean;
    p.tau_sum += tau;
    p.take_sum += take;
    p.take_sq += take * take;
    p.take_var += std::max(0.0, second - mean * mean);
    ++p.planned;
    return success;
  };
  const auto draw_time_error = [&](const Eigen::Vector2d& start, const ReachPlan& plan) {
    const engine::GaussianMixture dt = body.TimeError(start, plan.command, plan.movement_time_s);
    return engine::MixtureSampler(dt).Draw(1, rng)(0, 0);
  };
  std::vector<PairDraws> pair_draws(static_cast<std::size_t>(n));
  // An attempt with this little time or less left fails (the arm was free only at the note's end).
  constexpr double kBusyUntilS = 0.05;
  // SelfStarts::kRehearsed: the states practice was in when it had heard goal g − 1 after a
  // reach into it planned as imitation plans, and decided its reach towards g — the robot's own
  // experience of where its hand rests and how much time is left when an attempt of (g − 1) → g
  // begins. The models' draw (the default) plans the reach into g − 1 from a position of
  // X(g − 2) and starts it on X(g − 1), where the body model may extrapolate (issue 13, fifth
  // round: from A:1 into C:1 it expected 1.6 s of lateness where the arm took 0.3 s, and
  // announced 0.42 for a pair that succeeded 39 times in 39); on the dev worlds the practice
  // states did worse overall (README), so they are an option.
  std::vector<std::vector<const SuccessForecast*>> rehearsed(static_cast<std::size_t>(n));
  if (experience != nullptr && imitation.self_starts == SelfStarts::kRehearsed) {
    for (const SuccessForecast& f : *experience) {
      if (f.goal >= 0 && f.goal < n && f.after_rehearsal && f.from_previous_goal && f.deadline_s > 0) {
        rehearsed[static_cast<std::size_t>(f.goal)].push_back(&f);
      }
    }
  }
  // Each pair alone (kPairs, and the rollout's pairs its walks never attempt).
  const auto per_pair = [&](int a) {
    const int b = (a + 1) % n, prev = (a + n - 1) % n;
    PairDraws& p = pair_draws[static_cast<std::size_t>(a)];
    const std::vector<const SuccessForecast*>& states = rehearsed[static_cast<std::size_t>(b)];
    if (static_cast<int>(states.size()) >= kMinRehearsedStates) {
      std::uniform_int_distribution<std::size_t> pick(0, states.size() - 1);
      for (int d = 0; d < draws; ++d) {
        ++p.draws;
        const SuccessForecast& s = *states[pick(rng)];
        if (s.deadline_s <= kBusyUntilS) continue;
        account(p, s.start_K, planner.Plan(s.start_K, b, s.deadline_s, imitation.use_body_model, rng), s.deadline_s, b);
      }
      return;
    }
    // The reach into a, from where the robot stood on a's predecessor, planned for `tau_into`:
    // where the arm comes to rest (redrawn up to 4 times until it sounds like a) and how late
    // after a's onset it is free.
    const auto arrive = [&](double tau_into) {
      std::pair<Eigen::Vector2d, double> arrival{Eigen::Vector2d::Zero(), 0.0};
      for (int attempt = 0; attempt < 5; ++attempt) {
        const Eigen::Vector2d origin = planner.Position(prev, rng);
        const ReachPlan into = planner.Plan(origin, a, tau_into, imitation.use_body_model, rng);
        arrival.first = body.SampleEndPositions(origin, into.command, into.movement_time_s, 1, rng)[0];
        arrival.second = into.movement_time_s + draw_time_error(origin, into) - tau_into;
        if (planner.SoundsLike(arrival.first, a)) break;
      }
      return arrival;
    };
    // An arrival at leisure: the reach into a planned with a comfortable time, the arm at rest on
    // a when its note begins (BusyArrivals).
    const auto at_leisure = [&]() {
      const Eigen::Vector2d start = arrive(controller.comfortable_movement_time_s).first;
      const double tau = after_think(a);
      if (tau > kBusyUntilS) account(p, start, planner.Plan(start, b, tau, imitation.use_body_model, rng), tau, b);
      ++p.draws;
    };
    const BusyArrivals busy = imitation.busy_arrivals;
    const double note_a = std::max(goal_durations_s[static_cast<std::size_t>(a)], t_min);
    for (int d = 0; d < draws; ++d) {
      const auto [start, lateness] = arrive(after_think(prev));
      double tau = after_think(a) - std::max(0.0, lateness - imitation.think_s);
      ++p.seq_draws;
      const bool in_turn = tau > 0;  // free before a's note ends: the pair follows in turn
      if (!in_turn && busy != BusyArrivals::kFailure) {  // still moving at a's end: no attempt there
        ++p.busy;
        if (busy == BusyArrivals::kNoAttempt) continue;
        if (busy == BusyArrivals::kAtLeisure) {
          at_leisure();
          continue;
        }
        // kNextNote: at rest on a, whose key sounds again; the first repeated note the arm is free in.
        for (double late = lateness; tau <= 0;) {
          late -= note_a;
          tau = after_think(a) - std::max(0.0, late - imitation.think_s);
        }
      }
      ++p.draws;
      if (tau <= kBusyUntilS) continue;  // an attempt with no time left fails
      const double success = account(p, start, planner.Plan(start, b, tau, imitation.use_body_model, rng), tau, b);
      if (in_turn) p.seq_success += success;
    }
    if (p.draws == 0) {  // never free in a's note: the attempts imitation makes come at leisure
      for (int d = 0; d < draws; ++d) at_leisure();
    }
  };
  if (imitation.self_evaluation == SelfEvaluationMethod::kRollout) {
    // Imitation played in the robot's own models: from each goal, `draws` notes decided as
    // PlaySequence decides them (where am I, the note's length, the time left after thinking or
    // the arm's last reach, the plan), the touch at the next onset and the arm's lateness drawn
    // from the body model. A pair's estimate is the mean success of the plans made while the
    // robot believed it stood on its first goal: the attempts Imitate would make, from the starts
    // it would make them from. The first note of each walk starts at rest on a position of X(goal),
    // as no attempt does, and is not counted; a pair the walks never attempt (the robot never
    // believes it stands on its first goal) is estimated alone, as kPairs does.
    for (int c = 0; c < n; ++c) {
      Eigen::Vector2d x = planner.Position(c, rng);
      double busy = 0;  // from this note's onset until the arm is free
      struct {
        Eigen::Vector2d start = Eigen::Vector2d::Zero(), command = Eigen::Vector2d::Zero();
        double movement_time_s = 0, since_s = 0;  // since the reach's start, at this onset
      } reach;
      for (int step = 0; step < draws; ++step) {
        const std::optional<int> here = planner.GoalAt(x);
        const double duration =
            std::max(here ? goal_durations_s[static_cast<std::size_t>(*here)] : IoiSeconds(*instrument.PredictSound(x)), t_min);
        if (busy > duration) {  // still moving through this note: nothing to decide
          busy -= duration;
          reach.since_s += duration;
          x = on_keyboard(body.SampleCalibratedPositionsAtDeadline(reach.start, reach.command, reach.movement_time_s,
                                                                   reach.since_s, 1, rng)[0]);
          continue;
        }
        const double begin = std::max(imitation.think_s, busy);
        const int next = here ? (*here + 1) % n : 0;
        const ReachPlan plan = planner.Plan(x, next, duration - begin, imitation.use_body_model, rng);
        if (here && step > 0) {
          PairDraws& p = pair_draws[static_cast<std::size_t>(*here)];
          account(p, x, plan, plan.deadline_s, next);
          ++p.draws;
        }
        busy = std::max(0.0, begin + plan.movement_time_s + draw_time_error(x, plan) - duration);
        reach = {x, plan.command, plan.movement_time_s, plan.deadline_s};
        x = on_keyboard(body.SampleCalibratedPositionsAtDeadline(x, plan.command, plan.movement_time_s, plan.deadline_s,
                                                                 1, rng)[0]);
      }
    }
    for (int a = 0; a < n; ++a) {
      if (pair_draws[static_cast<std::size_t>(a)].draws == 0) per_pair(a);
    }
  } else {
    for (int a = 0; a < n; ++a) per_pair(a);
  }
  // The sequence: a repetition begins with an attempt from goal 1 (its pair as announced), and
  // every later pair must follow in turn, where a busy arrival is a failure.
  out.sequence_success = 1;
  for (int a = 0; a < n; ++a) {
    const int b = (a + 1) % n;
    const PairDraws& p = pair_draws[static_cast<std::size_t>(a)];
    PairEstimate e{a, b, 0, -1, -1, -1, -1, ""};
    e.target_precision = out.estimated_precision[static_cast<std::size_t>(b)];
    e.success = p.draws > 0 ? p.success / p.draws : 0.0;
    const double in_turn = a > 0 && p.seq_draws > 0 ? p.seq_success / p.seq_draws : e.success;
    if (p.planned > 0) {
      e.time_available_s = p.tau_sum / p.planned;
      e.reach_time_s = p.take_sum / p.planned;
      const double between = std::max(0.0, p.take_sq / p.planned - e.reach_time_s * e.reach_time_s);
      e.reach_time_sd_s = std::sqrt(between + p.take_var / p.planned);
    }
    e.text = PairReason(e, found[static_cast<std::size_t>(a)], found[static_cast<std::size_t>(b)], p.planned,
                        std::max(p.draws, 1), p.on_time);
    if (p.busy > 0) {
      e.text += "; in " + Format("%.0f", 100.0 * p.busy / std::max(p.seq_draws, 1)) + " % of my reaches into goal " +
                std::to_string(a + 1) + " the arm is still moving when it ends, and I make no attempt then";
    }
    out.sequence_success *= in_turn;
    out.pairs.push_back(std::move(e));
  }
  out.sequence_text = DescribeLikelihood(out.sequence_success);
  if (out.sequence_success < 0.4 && !out.pairs.empty()) {
    const auto hardest = std::min_element(out.pairs.begin(), out.pairs.end(),
                                          [](const PairEstimate& x, const PairEstimate& y) { return x.success < y.success; });
    out.sequence_text += ": the hardest step is " + std::to_string(hardest->from + 1) + "→" +
                         std::to_string(hardest->to + 1);
  }
  return out;
}

ObservedImitation Observe(const std::vector<TrialOutcome>& trials, int goals) {
  const auto n = static_cast<std::size_t>(std::max(goals, 0));
  ObservedImitation o;
  o.pairs.assign(n, {});
  o.with_body.assign(n, {});
  o.without_body.assign(n, {});
  std::map<std::int64_t, ObservedCounts> repetitions;
  for (const TrialOutcome& t : trials) {
    if (t.from < 0 || static_cast<std::size_t>(t.from) >= n) continue;
    const auto k = static_cast<std::size_t>(t.from);
    for (ObservedCounts* c : {&o.pairs[k], t.with_body_model ? &o.with_body[k] : &o.without_body[k]}) {
      ++c->attempts;
      c->successes += t.success;
    }
    if (t.repetition >= 0) {
      ++repetitions[t.repetition].attempts;
      repetitions[t.repetition].successes += t.success;
    }
  }
  for (const auto& [repetition, c] : repetitions) {
    ++o.sequences.attempts;
    o.sequences.successes += c.attempts == goals && c.successes == goals;
  }
  return o;
}

}  // namespace notereach::lab
