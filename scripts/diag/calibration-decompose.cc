// Diagnosis driver of issue 13 (oracle-side, for diagnosis only; not built by CMake): where an
// imitation attempt's raw forecast (mean GoalProbability over the body model's calibrated draws of
// the touch at the next onset) loses probability. Per pair: the attempts' success, the raw
// forecast, the share of those draws whose key truly plays the goal (oracle), and the mean
// GoalProbability over the draws that do (the instrument model's belief where it is right) and at
// the real touches of successful attempts. Build like exploration-aims.cc; usage:
//   calibration-decompose SEED RUN [GOALS] [LAYOUT]
// Environment: HALF=h, BW=m, CV=1, CUR=1 set the body model's residual options (half-life,
// bandwidth multiple, cross-validated bandwidth, today's model's errors); DUMP=F,T prints the
// residuals weighed most for pair F→T's first attempt (ALLRES=1: every one weighing ≥ 0.5, with its
// observed error); ATT=F,T every attempt of that pair with its plan's estimate, the estimate recomputed
// for the command as played (raw and recalibrated), its error against today's model and the rest model's
// expected time error E[Δt] for it (REST=1: and the practised reaches nearest it, where they came to rest and
// their real time error); NOTES=1 every note imitation plays, with when the arm is free; FC=g practice's
// forecasts for goal g and the recalibration's map; PLAN=as-corrected|estimate-played|played the
// planner's ImitationOptions::plan_commands; TREND=1, CENT=1 the residuals' trend and centring. Each run
// ends with the residuals' size per sixth of practice and a `trend` line: the attempts' errors against
// today's model beside the residuals' mean size, raw and rescaled by their trend.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <map>
#include <string>
#include <random>
#include "notereach/lab/imitation.h"
#include "notereach/lab/teaching_run.h"
using namespace notereach;
int main(int argc, char** argv) {
  lab::ImitationExperimentOptions e;
  e.common.layout = sim::Multimodal();
  e.common.samples = 400;
  e.common.seed = argc > 1 ? std::stoull(argv[1]) : 11;
  const int run = argc > 2 ? std::atoi(argv[2]) : 0;
  if (argc > 3) e.common.goals = argv[3];
  if (argc > 4) e.common.layout = sim::BuiltinLayout(argv[4]);
  // HALF=h: BodyModelOptions::deadline_residual_half_life (issue 13, sixth round).
  if (const char* half = std::getenv("HALF")) e.body.deadline_residual_half_life = std::atof(half);
  if (const char* bw = std::getenv("BW")) e.body.deadline_residual_bandwidth = std::atof(bw);
  if (std::getenv("CV")) e.body.deadline_residual_cross_validate = true;
  // CUR=1: BodyModelOptions::deadline_residual_current (issue 13, seventh round).
  if (std::getenv("CUR")) e.body.deadline_residual_current = true;
  // TREND=1, CENT=1: deadline_residual_trend, deadline_residual_centred (issue 13, eleventh round).
  if (std::getenv("TREND")) e.body.deadline_residual_trend = true;
  if (std::getenv("CENT")) e.body.deadline_residual_centred = true;
  // TSCALE=S: deadline_residual_time_scale_s, the kernel's bandwidth over T and τ (twelfth round).
  if (const char* ts = std::getenv("TSCALE")) e.body.deadline_residual_time_scale_s = std::atof(ts);
  if (const char* plan = std::getenv("PLAN")) {
    const std::string p = plan;
    e.imitation.plan_commands = p == "as-corrected"      ? lab::PlanCommands::kAsCorrected
                                : p == "estimate-played" ? lab::PlanCommands::kEstimatePlayed
                                                         : lab::PlanCommands::kPlayed;
  }
  lab::TeachingRun teaching(lab::TeachingOptions(e, run));
  const auto notes = sim::ParseSequence(e.common.goals);
  teaching.Demonstrate(notes);
  teaching.Explore(e.common.samples, lab::ExploreSettings{}, false);
  // The practice reaches the rest model learnt (REST=1 prints, for each ATT attempt, the nearest).
  std::vector<engine::BodySample> practised;
  teaching.Practise(e.body_reaches, [&](const lab::PractisedReach& r) {
    practised.push_back(r.rest);
    return true;
  });
  // FC=g (1-based goal): practice's forecasts for goal g (what the recalibration learns from) and
  // the map it fitted.
  if (const char* fc = std::getenv("FC")) {
    const int g = std::atoi(fc) - 1;
    for (const lab::SuccessForecast& f : teaching.forecasts()) {
      if (f.goal != g) continue;
      std::printf("forecast goal %d est %.3f heard %d rehearsal %d from_prev %d after_reh %d start %.3f,%.3f deadline %.2f T %.2f played %s:%g\n",
                  g + 1, f.estimated, f.heard_goal ? 1 : 0, f.rehearsal ? 1 : 0, f.from_previous_goal ? 1 : 0,
                  f.after_rehearsal ? 1 : 0, f.start_K.x(), f.start_K.y(), f.deadline_s, f.movement_time_s,
                  f.played_oracle.note.c_str(), f.played_oracle.duration_s);
    }
    const auto [ma, mb] = teaching.recalibration().Map(g);
    std::printf("map goal %d: a %.3f b %.3f\n", g + 1, ma, mb);
  }
  // NOTES=1: every note imitation plays, with when the arm is free (clock seconds).
  const bool notes_out = std::getenv("NOTES") != nullptr;
  const std::vector<lab::PairAttempt> attempts = teaching.Imitate(e.imitation.attempts, true, nullptr, [&](const lab::Beat& b) {
    if (notes_out) {
      std::printf("note %.3f-%.3f %s:%g arm free %.3f touch %.3f,%.3f\n", b.event.start_s, b.event.end_s, b.event.sound.note.c_str(),
                  b.event.sound.duration_s, teaching.world().arm_free_s(), b.touch_K.x(), b.touch_K.y());
    }
  });
  const auto& oracle = teaching.world().oracle();
  lab::ReachPlanner planner(teaching.instrument(), teaching.body(), teaching.world().controller_options().min_movement_time_s,
                            e.imitation);
  const engine::Box& box = teaching.instrument().workspace();
  std::mt19937_64 rng(7);
  struct Cell { int n = 0; double success = 0, gspread = 0, spread = 0, real = 0, gmm_in = 0, raw = 0, oracle_in = 0, belief_in = 0, belief_out = 0, in_n = 0, out_n = 0, touch_belief = 0; };
  std::map<std::pair<int, int>, Cell> cells;
  // DUMP=F,T (1-based goals): for the first attempt of that pair, the residuals with the largest
  // kernel weights (as SampleCalibratedPositionsAtDeadline weighs them), with their commands.
  int dump_from = -1, dump_to = -1;
  if (const char* d = std::getenv("DUMP")) std::sscanf(d, "%d,%d", &dump_from, &dump_to);
  for (const lab::PairAttempt& a : attempts) {
    if (a.estimated < 0) continue;
    if (a.from + 1 == dump_from && a.to + 1 == dump_to) {
      dump_from = -1;
      const auto& rs = teaching.body().deadline_residuals();
      Eigen::Matrix<double, 6, 1> q;
      q << a.start_K, a.command_K, a.movement_time_s, a.time_available_s;
      std::vector<double> weights;
      teaching.body().residual_kernel().Weights(rs, rs.size(), q, teaching.body().residual_bandwidth(), rs.size(), weights);
      std::vector<std::pair<double, std::size_t>> w;
      double total = 0, heavy = 0;
      for (std::size_t j = 0; j < rs.size(); ++j) {
        w.push_back({weights[j], j});
        total += weights[j];
        if (rs[j].error.norm() > 0.01) heavy += weights[j];
      }
      std::sort(w.rbegin(), w.rend());
      std::printf("query start %.3f,%.3f command %.3f,%.3f T %.2f tau %.2f: total weight %.2f, share over 1 cm %.2f\n",
                  a.start_K.x(), a.start_K.y(), a.command_K.x(), a.command_K.y(), a.movement_time_s, a.time_available_s, total,
                  heavy / total);
      if (std::getenv("ALLRES")) {
        for (std::size_t j = 0; j < rs.size(); ++j) {
          if (weights[j] < 0.5) continue;
          std::printf("  residual #%zu start %.4f,%.4f command %.4f,%.4f T %.2f tau %.2f observed %.4f %.4f\n", j, rs[j].start.x(),
                      rs[j].start.y(), rs[j].goal.x(), rs[j].goal.y(), rs[j].movement_time_s, rs[j].deadline_s,
                      rs[j].observed.x(), rs[j].observed.y());
        }
      }
      for (int i = 0; i < 20 && i < static_cast<int>(w.size()); ++i) {
        const auto& r = rs[w[i].second];
        const Eigen::Vector2d now = teaching.body().draw_error(w[i].second);
        std::printf("  #%3zu w %.3f start %.3f,%.3f goal %.3f,%.3f T %.2f tau %.2f |r| %.1f mm (%.1f, %.1f) drawn (%.1f, %.1f)\n",
                    w[i].second, w[i].first, r.start.x(), r.start.y(), r.goal.x(), r.goal.y(), r.movement_time_s,
                    r.deadline_s, 1e3 * r.error.norm(), 1e3 * r.error.x(), 1e3 * r.error.y(), 1e3 * now.x(), 1e3 * now.y());
      }
    }
    // ATT=F,T: every attempt of that pair, its error against today's model's expectation.
    if (const char* at = std::getenv("ATT")) {
      int f = -1, t = -1;
      std::sscanf(at, "%d,%d", &f, &t);
      if (a.from + 1 == f && a.to + 1 == t) {
        const Eigen::Vector2d e = a.touch_K - a.command_K -
                                  teaching.body().ExpectedPositionErrorAtDeadline(a.start_K, a.command_K, a.movement_time_s,
                                                                                   a.time_available_s);
        const Eigen::Vector2d o = a.touch_K - a.command_K;
        // The rest model's time error for this reach (what the pairwise self-evaluation draws the
        // arm's lateness from): its mean.
        const engine::GaussianMixture dt = teaching.body().TimeError(a.start_K, a.command_K, a.movement_time_s);
        double dt_mean = 0;
        for (int k = 0; k < dt.size(); ++k) dt_mean += dt.weights[static_cast<std::size_t>(k)] * dt.components[static_cast<std::size_t>(k)].mean(0);
        std::printf("  E[dt] %.2f s\n", dt_mean);
        {
          std::mt19937_64 r1(11), r2(11);
          const double raw1 = planner.EstimateCalibratedSuccess(a.start_K, a.command_K, a.movement_time_s, a.time_available_s, a.to, 200, r1);
          planner.set_recalibration(&teaching.recalibration());
          const double cal1 = planner.EstimateCalibratedSuccess(a.start_K, a.command_K, a.movement_time_s, a.time_available_s, a.to, 200, r2);
          planner.set_recalibration(nullptr);
          std::printf("  recomputed raw %.2f recalibrated %.2f\n", raw1, cal1);
        }
        if (std::getenv("REST")) {
          // The practised reaches nearest this one: goal within 3 cm, T within 0.1 s; by distance
          // of the goal. Their real time error, start and length.
          std::vector<std::pair<double, const engine::BodySample*>> near;
          for (const engine::BodySample& s : practised) {
            const double dg = (s.goal - a.command_K).norm();
            if (dg < 0.03 && std::abs(s.movement_time_s - a.movement_time_s) < 0.1) near.push_back({dg, &s});
          }
          std::sort(near.begin(), near.end(), [](const auto& x, const auto& y) { return x.first < y.first; });
          for (std::size_t i = 0; i < near.size() && i < 8; ++i) {
            const engine::BodySample& s = *near[i].second;
            std::printf("    practised goal %.1f mm off, start %.3f,%.3f length %.1f cm T %.2f rest %.3f,%.3f dt %.2f (model %.2f)\n",
                        1e3 * near[i].first, s.start.x(), s.start.y(), 1e2 * (s.goal - s.start).norm(), s.movement_time_s,
                        s.reached.x(), s.reached.y(), s.time_error_s(),
                        teaching.body().ExpectedTimeError(s.start, s.goal, s.movement_time_s));
          }
          std::printf("    this reach: length %.1f cm\n", 1e2 * (a.command_K - a.start_K).norm());
        }
        std::printf("  attempt start %.4f,%.4f command %.4f,%.4f T %.2f tau %.2f ok %d est %.2f error vs today's model (%.1f, %.1f) mm observed %.4f %.4f\n",
                    a.start_K.x(), a.start_K.y(), a.command_K.x(), a.command_K.y(), a.movement_time_s,
                    a.time_available_s, a.success ? 1 : 0, a.estimated, 1e3 * e.x(), 1e3 * e.y(), o.x(), o.y());
      }
    }
    Cell& c = cells[{a.from, a.to}];
    const auto keys = oracle.KeysFor(notes[static_cast<std::size_t>(a.to)]);
    const auto draws = teaching.body().SampleCalibratedPositionsAtDeadline(a.start_K, a.command_K, a.movement_time_s,
                                                                          a.time_available_s, 200, rng);
    double raw = 0, in = 0;
    for (const Eigen::Vector2d& d : draws) {
      const Eigen::Vector2d x = d.cwiseMax(box.lower).cwiseMin(box.upper);
      const double p = planner.GoalProbability(x, a.to);
      raw += p;
      const auto k = oracle.KeyAt(x);
      bool right = false;
      for (int gk : keys) right |= k && *k == gk;
      in += right;
      if (right) { c.belief_in += p; ++c.in_n; } else { c.belief_out += p; ++c.out_n; }
    }
    Eigen::Vector2d m = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& d : draws) m += d / static_cast<double>(draws.size());
    double spread = 0;
    for (const Eigen::Vector2d& d : draws) spread += (d - m).norm() / static_cast<double>(draws.size());
    c.spread += 1e3 * spread;
    c.real += 1e3 * (a.touch_K - m).norm();
    const auto gmm = teaching.body().SamplePositionsAtDeadline(a.start_K, a.command_K, a.movement_time_s, a.time_available_s, 200, rng);
    double gin = 0;
    Eigen::Vector2d gm = Eigen::Vector2d::Zero();
    for (const Eigen::Vector2d& d : gmm) gm += d / static_cast<double>(gmm.size());
    for (const Eigen::Vector2d& d : gmm) c.gspread += 1e3 * (d - gm).norm() / static_cast<double>(gmm.size());
    for (const Eigen::Vector2d& d : gmm) {
      const auto k = oracle.KeyAt(d.cwiseMax(box.lower).cwiseMin(box.upper));
      for (int gk : keys) gin += (k && *k == gk) ? 1.0 / static_cast<double>(gmm.size()) : 0.0;
    }
    c.gmm_in += gin;
    ++c.n;
    c.success += a.success;
    c.raw += raw / draws.size();
    c.oracle_in += in / draws.size();
    if (a.success) c.touch_belief += planner.GoalProbability(a.touch_K.cwiseMax(box.lower).cwiseMin(box.upper), a.to);
  }
  for (const auto& [pair, c] : cells) {
    std::printf("run %d %d->%d n %3d success %.2f raw %.2f draws_in_goal_key %.2f belief_in %.2f belief_out %.2f belief_at_successful_touch %.2f | gmm-only in key %.2f, draws' mean distance from their mean %.1f mm, real touch's %.1f mm, gmm draws' %.1f mm\n",
                run, pair.first + 1, pair.second + 1, c.n, c.success / c.n, c.raw / c.n, c.oracle_in / c.n,
                c.in_n ? c.belief_in / c.in_n : -1, c.out_n ? c.belief_out / c.out_n : -1,
                c.success > 0 ? c.touch_belief / c.success : -1, c.gmm_in / c.n, c.spread / c.n, c.real / c.n, c.gspread / c.n);
  }
  // The prequential residuals by age: mean size per sixth of practice.
  const auto& residuals = teaching.body().deadline_residuals();
  std::printf("bandwidth multiple %.2f\n", teaching.body().residual_bandwidth());
  std::printf("residuals %zu, mean |r| (mm) per sixth:", residuals.size());
  for (int q = 0; q < 6; ++q) {
    double sum = 0;
    const std::size_t lo = q * residuals.size() / 6, hi = (q + 1) * residuals.size() / 6;
    for (std::size_t j = lo; j < hi; ++j) sum += 1e3 * residuals[j].error.norm();
    std::printf(" %.1f", sum / static_cast<double>(hi - lo));
  }
  std::printf("\n");
  // The attempts' errors against today's model (what the draws' residuals stand for), and the
  // least-squares trend of log |r|² over practice's progress t = (j + 1)/N − 1, extrapolated to
  // its end (t = 0): is the size of today's error what the trend of the prequential ones says?
  double attempt_sum = 0;
  int attempt_n = 0;
  for (const lab::PairAttempt& a : attempts) {
    if (a.estimated < 0) continue;
    attempt_sum += 1e3 * (a.touch_K - a.command_K -
                          teaching.body().ExpectedPositionErrorAtDeadline(a.start_K, a.command_K, a.movement_time_s,
                                                                           a.time_available_s)).norm();
    ++attempt_n;
  }
  double st = 0, sy = 0, stt = 0, sty = 0, all = 0;
  const double count = static_cast<double>(residuals.size());
  for (std::size_t j = 0; j < residuals.size(); ++j) {
    const double t = (static_cast<double>(j) + 1) / count - 1, y = std::log(std::max(residuals[j].error.squaredNorm(), 1e-12));
    st += t, sy += y, stt += t * t, sty += t * y;
    all += 1e3 * residuals[j].error.norm();
  }
  const double slope = (count * sty - st * sy) / (count * stt - st * st);
  const double intercept = (sy - slope * st) / count;
  // exp(intercept/2) is the geometric-mean size at the end; against the mean of all, the factor
  // that rescaling each residual to t = 0 would apply on average.
  double rescaled = 0;
  for (std::size_t j = 0; j < residuals.size(); ++j) {
    const double t = (static_cast<double>(j) + 1) / count - 1;
    rescaled += 1e3 * residuals[j].error.norm() * std::exp(-0.5 * slope * t);
  }
  std::printf("trend attempts' |error vs today's model| %.1f mm (%d), residuals mean %.1f mm, slope of log|r|^2 %.2f, "
              "rescaled to the end %.1f mm (intercept %.2f)\n",
              attempt_n ? attempt_sum / attempt_n : -1.0, attempt_n, all / count, slope, rescaled / count, intercept);
}
