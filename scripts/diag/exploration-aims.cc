// Diagnosis driver of issue 12's fourth round (oracle-side, for diagnosis only; not built by CMake).
// Per run: when each goal's key was first touched, what it sounded like (distance to the goal in ε),
// when the goal was discovered, the key sequence (* = first visit) and the samples to 60 % (real
// precision from 200 draws, so it differs from the experiments' 1000). Build against a release tree:
//   cd build/release && g++ -std=c++20 -O3 -DNDEBUG -march=native -I../../engine/include \
//     -I../../sim/include -I../../lab/include -isystem /usr/include/eigen3 -isystem /usr/include/bullet \
//     ../../scripts/diag/exploration-aims.cc -o /tmp/exploration-aims lab/liblab.a engine/libengine.a \
//     sim/libsim.a -lBulletDynamics -lBulletCollision -lLinearMath -lBulletSoftBody -lfftw3 -lpthread
// Usage: exploration-aims SEED RUNS SAMPLES [GOALS] [STRATEGY] [ALPHA] [SHARE]; environment:
//   RA=0|1 reach-ahead off/on; RUN=r one run only; AIMS=1 per sample the reach (Q: start, aim, touch,
//   T; R: distance, miss) — scripts/diag/exploration-aims.py summarises them; PROBE=1 (MAP=1) the
//   best scores of visited and unvisited keys every 5 samples; PERGOAL=1 per-goal real precision;
//   GOALW=g FROM=a TO=b the three heaviest components of p(X|S=g) at samples a..b; EST=n ESTG=g
//   why goal g's estimated precision differs from the real one at sample n (fifth round); ESTEQ=n
//   every goal's estimate at sample n with the mixture's weights and with equal weights (sixth).
//   AIMKEY=1 per decision the key aimed at, the reach's commanded and final key and its miss (eighth).
//   LANDING=0|1 the goal search's landing-averaged novelty off/on (ninth).
#include <cstdio>
#include <map>
#include <algorithm>
#include <cstdlib>
#include "notereach/engine/active_learning.h"
#include "notereach/lab/experiments.h"
#include "notereach/lab/teaching_run.h"
using namespace notereach;
int main(int argc, char** argv) {
  lab::ExperimentOptions o;
  o.seed = argc > 1 ? std::stoull(argv[1]) : 11;
  int runs = argc > 2 ? std::atoi(argv[2]) : 10;
  int samples = argc > 3 ? std::atoi(argv[3]) : 80;
  if (argc > 4) o.goals = argv[4];
  engine::Strategy strategy = argc > 5 ? engine::ParseStrategy(argv[5]) : engine::Strategy::kPrior;
  if (argc > 6) o.instrument.search_concentration = std::atof(argv[6]);
  bool probe = std::getenv("PROBE") != nullptr;
  if (std::getenv("RA")) o.instrument.reach_ahead = std::atoi(std::getenv("RA")) != 0;
  const int only_run = std::getenv("RUN") ? std::atoi(std::getenv("RUN")) : -1;
  if (argc > 7) o.instrument.search_share = std::atof(argv[7]);
  if (std::getenv("LANDING")) o.instrument.landing_novelty = std::atoi(std::getenv("LANDING")) != 0;
  for (int run = 0; run < runs; ++run) {
    if (only_run >= 0 && run != only_run) continue;
    lab::TeachingRunOptions t;
    t.world = lab::RunWorld(o, run);
    t.instrument = o.instrument;
    t.instrument.strategy = strategy;
    t.real_draws = 200;
    lab::TeachingRun teaching(t);
    const auto notes = sim::ParseSequence(o.goals);
    teaching.Demonstrate(notes);
    const auto& oracle = teaching.world().oracle();
    std::vector<std::vector<int>> goal_keys;
    for (const auto& n : notes) goal_keys.push_back(oracle.KeysFor(n));
    const int G = static_cast<int>(notes.size());
    std::vector<int> first_touch(G, -1), discovered_at(G, -1), touches_before(G, 0);
    std::vector<std::string> heard_first(G);
    std::map<int, int> key_count;
    int to60 = -1;
    std::string keyseq;
    int prev_key = -1;
    teaching.Explore(samples, lab::ExploreSettings{strategy, 300, 0.05, false}, false, [&](const lab::ExploredSample& s) {
      const auto& st = s.step;
      auto key = oracle.KeyAt(st.x_K);
      int k = key ? *key : -1;
      key_count[k]++;
      keyseq += std::to_string(k) + (key_count[k] == 1 ? "*" : "") + " ";
      if (std::getenv("AIMKEY")) {
        // The key aimed at (selection.position) against the key touched, and the chosen score.
        auto aim = st.selection.position.size() == 2 ? oracle.KeyAt(Eigen::Vector2d(st.selection.position)) : std::optional<int>();
        auto rg = oracle.KeyAt(st.reach.goal_K), rr = oracle.KeyAt(st.reach.result.p_KT);
        std::printf("   s%d aim %d touch %d score %.3f scored %d reach cmd %d end %d T %.2f miss_mm %.1f\n", st.sample,
                    aim ? *aim : -1, k, st.selection.score, st.selection.candidates_scored, rg ? *rg : -1, rr ? *rr : -1,
                    st.reach.movement_time_s, 1e3 * (st.reach.result.p_KT - st.reach.goal_K).norm());
      }
      const auto& L = teaching.instrument();
      auto disc = engine::DiscoveredGoals(L.model(), {0, 1}, L.goals(), L.epsilon());
      for (int g = 0; g < G; ++g) {
        bool on = false;
        for (int gk : goal_keys[g]) on |= gk == k;
        if (on && first_touch[g] < 0) {
          first_touch[g] = st.sample;
          char buf[64];
          std::snprintf(buf, sizeof buf, "%s:%.1f d=%.2f", st.truth.note.c_str(), st.truth.duration_s,
                        (st.sound - L.goals()[g]).norm() / L.epsilon());
          heard_first[g] = buf;
        }
        if (on && discovered_at[g] < 0 && !disc[g]) touches_before[g]++;
        if (disc[g] && discovered_at[g] < 0) discovered_at[g] = st.sample;
      }
      if (to60 < 0 && s.real_mean >= 0.6) to60 = st.sample;
      if (std::getenv("GOALW") && st.sample >= std::atoi(std::getenv("FROM")) && st.sample <= std::atoi(std::getenv("TO"))) {
        const int g = std::atoi(std::getenv("GOALW"));
        const auto joint = L.model().Mixture();
        const engine::Indices sd = [&] { engine::Indices v; for (int i = 2; i < L.model().dim(); ++i) v.push_back(i); return v; }();
        const auto c = engine::Condition(joint, sd, L.goals()[g], L.options().weights);
        std::vector<int> order(c.weights.size());
        for (int i = 0; i < (int)order.size(); ++i) order[i] = i;
        std::sort(order.begin(), order.end(), [&](int a, int b) { return c.weights[a] > c.weights[b]; });
        std::printf("   w@%d goal %d real %.2f:", st.sample, g, s.real[g]);
        for (int q = 0; q < 3 && q < (int)order.size(); ++q) {
          const int i = order[q];
          const auto& comp = L.model().components()[i];
          const Eigen::Vector2d mx = comp.gaussian.mean.head(2);
          auto kk = oracle.KeyAt(mx);
          std::printf("  [k%d w %.2f sp %.1f key %d dS/eps %.2f]", i, c.weights[i], comp.support, kk ? *kk : -1,
                      (comp.gaussian.mean.tail(L.model().dim() - 2) - L.goals()[g]).norm() / L.epsilon());
        }
        std::printf("\n");
      }
      if (std::getenv("KEYHEAR") && k == std::atoi(std::getenv("KEYHEAR"))) {
        // Each pluck of key KEYHEAR: its distance to every goal in ε, split into the BoF part and the IOI.
        std::printf("   hear@%d key %d after key %d:", st.sample, k, prev_key);
        for (int g = 0; g < G; ++g) {
          const Eigen::VectorXd d = st.sound - L.goals()[g];
          const auto n = d.size();
          std::printf("  g%d %.2f (bof %.2f ioi %.2f = %.3f vs %.3f)", g, d.norm() / L.epsilon(), d.head(n - 1).norm() / L.epsilon(),
                      std::abs(d[n - 1]) / L.epsilon(), st.sound[n - 1], L.goals()[g][n - 1]);
        }
        std::printf("\n");
      }
      prev_key = k;
      if (std::getenv("EST") && st.sample == std::atoi(std::getenv("EST"))) {
        // Why the estimated precision of goal ESTG differs from the real one: per component, the
        // mean X-responsibility over draws of p(X|S=g), and how often its E[S|x] is within ε of g.
        const int g = std::atoi(std::getenv("ESTG"));
        const auto joint = L.model().Mixture();
        std::mt19937_64 rng(5);
        const auto xs = L.SampleGoal(g, 400, rng);
        std::map<int, std::pair<double, double>> by;  // component → (Σ w, Σ w·near)
        double est = 0, real = 0;
        for (const auto& x : xs) {
          const auto c = engine::Condition(joint, {0, 1}, x, engine::WeightOptions{.mapping = engine::WeightMapping::kPosterior});
          for (std::size_t k = 0; k < c.weights.size(); ++k) {
            if (c.weights[k] < 1e-4) continue;
            const bool near = (c.components[k].mean - L.goals()[g]).norm() < L.epsilon();
            by[(int)k].first += c.weights[k];
            by[(int)k].second += near ? c.weights[k] : 0;
            est += near ? c.weights[k] : 0;
          }
          real += oracle.Produces(x, notes[g]);
        }
        std::printf("   EST@%d goal %d est %.3f real %.3f (eps %.3f)\n", st.sample, g, est / xs.size(), real / xs.size(), L.epsilon());
        for (const auto& [k, v] : by) {
          const auto& comp = L.model().components()[k];
          auto kk = oracle.KeyAt(Eigen::Vector2d(comp.gaussian.mean.head(2)));
          std::printf("     comp %d key %d sp %.1f dS/eps %.2f  mean w %.3f near share %.2f  sx %.1f mm\n", k, kk ? *kk : -1, comp.support,
                      (comp.gaussian.mean.tail(L.model().dim() - 2) - L.goals()[g]).norm() / L.epsilon(), v.first / xs.size(),
                      v.first > 0 ? v.second / v.first : 0.0, 1000 * std::sqrt(comp.gaussian.covariance.topLeftCorner(2, 2).trace()));
        }
        std::printf("     goal keys:");
        for (int gk : goal_keys[g]) std::printf(" %d", gk);
        std::printf("\n");
      }
      if (std::getenv("ESTEQ") && st.sample == std::atoi(std::getenv("ESTEQ"))) {
        // Sixth round: the estimate's P(near g | x) with the mixture's weights (support: how often
        // exploration sampled there) and with equal weights (where each component's X-region is),
        // for every goal: "ESTEQ@n goal g est e est_equal q real r".
        const auto joint = L.model().Mixture();
        auto equal = joint;
        for (double& w : equal.weights) w = 1.0 / static_cast<double>(equal.weights.size());
        std::mt19937_64 rng(5);
        for (int g = 0; g < G; ++g) {
          const auto xs = L.SampleGoal(g, 400, rng);
          double est = 0, est_equal = 0, real = 0, miss_same = 0, miss_other = 0, false_near = 0;
          for (const auto& x : xs) {
            // The estimate's P(near g | x) under both weightings; under the mixture's, where its
            // errors lie: on the goal's key, the responsibility of components that do not sound
            // like g, by where their mean lies; off it, of those that do.
            const bool on_key = oracle.Produces(x, notes[g]);
            const engine::GaussianMixture* both[] = {&joint, &equal};
            for (const engine::GaussianMixture* m : both) {
              const auto c = engine::Condition(*m, {0, 1}, x, engine::WeightOptions{.mapping = engine::WeightMapping::kPosterior});
              double near_weight = 0;
              for (std::size_t k = 0; k < c.weights.size(); ++k) {
                const bool near = (c.components[k].mean - L.goals()[g]).norm() < L.epsilon();
                if (near) near_weight += c.weights[k];
                if (m != &joint) continue;
                const bool same = oracle.Produces(L.model().components()[k].gaussian.mean.head(2), notes[g]);
                if (on_key && !near) (same ? miss_same : miss_other) += c.weights[k];
                if (!on_key && near) false_near += c.weights[k];
              }
              (m == &joint ? est : est_equal) += near_weight;
            }
            real += on_key;
          }
          const double n = static_cast<double>(xs.size());
          std::printf("ESTEQ@%d goal %d est %.3f est_equal %.3f real %.3f miss_same_key %.3f miss_other_key %.3f false_near %.3f\n",
                      st.sample, g, est / n, est_equal / n, real / n, miss_same / n, miss_other / n, false_near / n);
        }
      }
      if (std::getenv("PERGOAL") && st.sample % 5 == 0) {
        std::printf("   g@%d", st.sample);
        for (double r : s.real) std::printf(" %.2f", r);
        std::printf("  comps %d  heard %s:%.1f key %d\n", L.model().num_components(), st.truth.note.c_str(), st.truth.duration_s, k);
      }

      if (std::getenv("AIMS") && (std::count(disc.begin(), disc.end(), 0) > 0 || true)) {
        // before this sample: p_new at the aim under the previous model is not available; use the
        // current one minus this sample's own pluck (approximate: report n at aim now)
        static Eigen::Vector2d prev_aim(-1, -1); const Eigen::Vector2d aim = prev_aim; prev_aim = st.selection.position;
        static lab::Reach prev_reach; const lab::Reach rr = prev_reach; prev_reach = st.reach;
        std::printf("   Q %.4f %.4f %.4f %.4f %.4f %.4f %.3f\n", rr.start_K.x(), rr.start_K.y(), rr.goal_K.x(), rr.goal_K.y(), st.x_K.x(), st.x_K.y(), rr.movement_time_s);
        std::printf("   R T %.3f dist %.1f mm cmd-touch %.1f mm overrun %.3f\n", rr.movement_time_s, 1000 * (rr.goal_K - rr.start_K).norm(), 1000 * (rr.goal_K - st.x_K).norm(), rr.result.time_to_done_s - rr.movement_time_s);
        double n = 0, nt = 0;
        for (const auto& c : L.model().components()) {
          n += c.support * std::exp(-0.5 * (aim - c.gaussian.mean.head(2)).squaredNorm() / (0.015 * 0.015));
          nt += c.support * std::exp(-0.5 * (st.x_K - c.gaussian.mean.head(2)).squaredNorm() / (0.015 * 0.015));
        }
        auto ak = oracle.KeyAt(aim);
        std::printf("   s%d aim (%.3f,%.3f) key %d touch key %d visits %d |aim-touch| %.1f mm n(aim) %.2f n(touch) %.2f score %.3f\n", st.sample, aim.x(), aim.y(),
                    ak ? *ak : -1, k, key_count[k], 1000 * (aim - st.x_K).norm(), n - 1, nt - 1, st.selection.score);
      }
      if (probe && st.sample % 5 == 0 && st.sample <= 60) {
        engine::EntropyScorer sc(L.model(), {0, 1}, L.goals(), L.options().weights, L.options().sound_prediction,
                                 L.goal_search(), &L.workspace());
        double best_new = -1e9, best_old = -1e9; int kn = -1, ko = -1;
        for (int kk = 0; kk < static_cast<int>(oracle.layout().keys.size()); ++kk) {
          const auto c = oracle.layout().keys[kk].center_K();
          // best over a few points in the key
          double best = -1e9;
          for (double dx : {-0.01, 0.0, 0.01}) for (double dy : {-0.01, 0.0, 0.01}) {
            Eigen::Vector2d p = c + Eigen::Vector2d(dx, dy);
            best = std::max(best, sc.Score(p));
          }
          if (std::getenv("MAP")) std::printf("    key %2d %s:%.1f visits %d score %.3f\n", kk, oracle.layout().keys[kk].sound.note.c_str(), oracle.layout().keys[kk].sound.duration_s, key_count.count(kk) ? key_count[kk] : 0, best);
          if (key_count.count(kk)) { if (best > best_old) best_old = best, ko = kk; }
          else if (best > best_new) best_new = best, kn = kk;
        }
        std::printf("  @%d H=%.2f undiscovered=%d best_unvisited key %d %.3f  best_visited key %d %.3f  chosen_score %.3f\n",
                    st.sample, sc.entropy(), (int)std::count(disc.begin(), disc.end(), 0), kn, best_new, ko, best_old, st.selection.score);
      }
      return true;
    });
    std::printf("run %d to60 %d keys_visited %zu\n", run, to60, key_count.size());
    for (int g = 0; g < G; ++g)
      std::printf("  goal %d %s:%.1f keys%s first_touch %d (%s, d/eps) discovered %d touches_before_disc %d\n", g,
                  notes[g].note.c_str(), notes[g].duration_s, goal_keys[g].size() > 1 ? "(multi)" : "", first_touch[g],
                  heard_first[g].c_str(), discovered_at[g], touches_before[g]);
    std::printf("  seq %s\n", keyseq.substr(0, 400).c_str());
  }
}
