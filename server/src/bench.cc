#include "notereach/server/bench.h"

#include <sched.h>

#include <chrono>
#include <ostream>
#include <thread>

#include "notereach/engine/active_learning.h"
#include "notereach/engine/reference.h"
#include "notereach/engine/synthetic.h"
#include "notereach/lab/bag_of_features.h"
#include "notereach/sim/audio_features.h"
#include "notereach/sim/reach_world.h"
#include "notereach/sim/synth.h"

namespace notereach::server {
namespace {

using Clock = std::chrono::steady_clock;
using nlohmann::json;

bool PinToOneCore() {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(0, &set);
  return sched_setaffinity(0, sizeof(set), &set) == 0;
}

engine::Vector UniformIn(const engine::Box& box, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  engine::Vector x(box.lower.size());
  for (Eigen::Index i = 0; i < x.size(); ++i) x[i] = box.lower[i] + u(rng) * (box.upper[i] - box.lower[i]);
  return x;
}

// Runs `step` until the budget is spent; returns how many steps fit.
template <typename F>
long CountWithin(double budget_ms, F&& step) {
  const auto end = Clock::now() + std::chrono::duration<double, std::milli>(budget_ms);
  long n = 0;
  do {
    step();
    ++n;
  } while (Clock::now() < end);
  return n;
}

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

json BenchCase(const BenchEngineOptions& o, int goals, std::ostream* progress) {
  std::mt19937_64 rng(o.seed);
  const engine::SyntheticInstrument s =
      engine::MakeSyntheticInstrument({.components = o.components, .dim_s = o.dim_s, .goals = goals}, rng);
  std::vector<engine::Vector> g = s.goals;

  const auto t0 = Clock::now();
  engine::EntropyScorer scorer(s.model, s.x_dims, g);
  const double build_ms = Ms(Clock::now() - t0);
  double checksum = 0;
  long exact = 0;
  const long fast = CountWithin(o.budget_ms, [&] {
    checksum += scorer.Score(UniformIn(s.workspace, rng));
    exact += scorer.last_exact_evaluations();
  });
  if (progress) *progress << "bench engine: |G|=" << goals << " cached: " << fast << " candidates\n";

  const engine::GaussianMixture mixture = s.model.Mixture();
  const long naive = CountWithin(o.budget_ms, [&] {
    const engine::Vector x = UniformIn(s.workspace, rng);
    engine::Vector z(s.model.dim());
    z << x, engine::reference::PredictSound(mixture, s.x_dims, x);
    checksum += engine::reference::EntropyAfterUpdate(s.model, s.x_dims, g, z);
  });
  if (progress) *progress << "bench engine: |G|=" << goals << " naive: " << naive << " candidates\n";

  engine::SelectionOptions sel{.strategy = engine::Strategy::kPrior};
  sel.deadline = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                    std::chrono::duration<double, std::milli>(o.budget_ms));
  const engine::Selection chosen = engine::SelectNextPosition(s.model, s.x_dims, g, s.workspace, sel, rng);

  const double us_fast = o.budget_ms * 1e3 / static_cast<double>(fast);
  const double us_naive = o.budget_ms * 1e3 / static_cast<double>(naive);
  return {{"goals", goals},
          {"cached", {{"candidates_in_budget", fast},
                      {"us_per_candidate", us_fast},
                      {"exact_distances_per_candidate", static_cast<double>(exact) / static_cast<double>(fast)},
                      {"scorer_build_ms", build_ms}}},
          {"naive", {{"candidates_in_budget", naive}, {"us_per_candidate", us_naive}}},
          {"speedup", us_naive / us_fast},
          {"select_next_position", {{"strategy", "prior"},
                                    {"candidates_scored", chosen.candidates_scored},
                                    {"elapsed_ms", chosen.elapsed_s * 1e3}}},
          {"checksum", checksum}};
}

}  // namespace

json BenchEngine(const BenchEngineOptions& o, std::ostream* progress) {
  const bool pinned = PinToOneCore();
  json out;
  out["benchmark"] = "engine";
  out["config"] = {{"budget_ms", o.budget_ms}, {"components", o.components}, {"dim_x", 2},
                   {"dim_s", o.dim_s}, {"dim", o.dim_s + 2}, {"seed", o.seed},
                   {"threads", 1}, {"pinned_to_cpu0", pinned},
                   {"hardware_threads", std::thread::hardware_concurrency()}};
  out["model"] = "synthetic instrument model (engine::MakeSyntheticInstrument): X-blocks overlap (σ 1–3 cm), S-blocks narrow";
  json cases = json::array();
  for (int goals : {4, 1}) cases.push_back(BenchCase(o, goals, progress));
  out["cases"] = std::move(cases);

  std::mt19937_64 rng(o.seed + 1);
  const engine::SyntheticInstrument s =
      engine::MakeSyntheticInstrument({.components = o.components, .dim_s = o.dim_s}, rng);
  const engine::GaussianMixture mixture = s.model.Mixture();
  std::vector<engine::Vector> points;
  for (int i = 0; i < 256; ++i) {
    engine::Vector z(mixture.dim());
    const engine::Vector x = UniformIn(s.workspace, rng);
    z << x, engine::SyntheticSound(s, x, rng);
    points.push_back(z);
  }
  double sink = 0;
  std::size_t i = 0;
  const auto t0 = Clock::now();
  const long evals = CountWithin(o.budget_ms, [&] { sink += engine::LogDensity(mixture, points[i++ % points.size()]); });
  const double ns = Ms(Clock::now() - t0) * 1e6 / static_cast<double>(evals);
  out["log_density"] = {{"ns_per_mixture_evaluation", ns},
                        {"ns_per_component", ns / o.components},
                        {"evaluations", evals},
                        {"checksum", sink}};
  return out;
}

json BenchWorld(const BenchWorldOptions& o, std::ostream* progress) {
  const bool pinned = PinToOneCore();
  json out;
  out["benchmark"] = "world";
  out["config"] = {{"audio_s", o.audio_s}, {"reaches", o.reaches}, {"steps", o.steps}, {"seed", o.seed},
                   {"threads", 1}, {"pinned_to_cpu0", pinned}};
  std::mt19937_64 rng(o.seed);
  const sim::Layout layout = sim::Unimodal();
  const lab::BagOfFeatures bof = lab::LearnBagOfFeatures(layout, sim::Timbre::kGuitar, 200, o.seed);

  // Perception: a random sequence of about audio_s seconds.
  std::vector<sim::Sound> seq;
  for (double t = 0; t < o.audio_s;) {
    seq.push_back(lab::RandomSequence(layout, 1, rng)[0]);
    t += seq.back().duration_s;
  }
  const sim::Rendering audio = sim::RenderSequence(seq, sim::Timbre::kGuitar, rng);
  const double audio_s = static_cast<double>(audio.samples.size()) / audio.sample_rate_hz;
  auto t0 = Clock::now();
  sim::FeatureExtractor mfcc_only(audio.sample_rate_hz);
  const Eigen::MatrixXd frames = mfcc_only.Mfcc(audio.samples);
  const double mfcc_wall = Ms(Clock::now() - t0) / 1e3;
  t0 = Clock::now();
  sim::PerceptionStream stream(audio.sample_rate_hz);
  std::vector<sim::PerceivedEvent> events = stream.Push(audio.samples);
  double sink = 0;
  for (const sim::PerceivedEvent& e : events) sink += bof.SoundVector(e).sum();
  const double perception_wall = Ms(Clock::now() - t0) / 1e3;
  if (progress) *progress << "bench world: perception done\n";
  out["perception"] = {{"audio_s", audio_s},
                       {"events", events.size()},
                       {"bof_components", bof.size()},
                       {"mfcc_frames", frames.cols()},
                       {"mfcc_only_x_realtime", audio_s / mfcc_wall},
                       {"full_x_realtime", audio_s / perception_wall},
                       {"full_vs_mfcc_only_cost_ratio", perception_wall / mfcc_wall},
                       {"checksum", sink}};

  // Arm: random reaches over the keyboard, movement times between the fastest and comfortable.
  sim::ReachWorld world(sim::ReachWorldOptions{.seed = o.seed});
  const sim::ControllerOptions& co = world.controller().options();
  std::uniform_real_distribution<double> ux(0.005, layout.width_m - 0.005), uy(0.005, layout.height_m - 0.005),
      ut(co.min_movement_time_s, co.comfortable_movement_time_s);
  const double sim_t0 = world.arm().time_s();
  t0 = Clock::now();
  for (int i = 0; i < o.reaches; ++i) world.Reach({ux(rng), uy(rng)}, ut(rng));
  const double arm_wall = Ms(Clock::now() - t0) / 1e3;
  const double arm_sim = world.arm().time_s() - sim_t0;
  if (progress) *progress << "bench world: arm done\n";
  out["arm"] = {{"reaches", o.reaches}, {"simulated_s", arm_sim}, {"wall_s", arm_wall}, {"x_realtime", arm_sim / arm_wall}};

  // Whole exploration steps: reach within the note, hear it, learn one sample.
  engine::IncrementalGmmOptions mo;
  mo.initial_scale = Eigen::VectorXd::Constant(2 + bof.sound_dim(), 0.3);
  mo.initial_scale.head(2).setConstant(0.04);
  engine::IncrementalGmm model(mo);
  sim::SynthStream synth(sim::Timbre::kGuitar);
  sim::PerceptionStream ears(sim::kSynthSampleRateHz);
  sim::Oracle oracle(layout);
  double music_s = 0, step_wall = 0, t_now = 0;
  sim::ReachResult last = world.Reach({0.14, 0.06}, co.comfortable_movement_time_s);
  for (int i = 0; i < o.steps; ++i) {
    t0 = Clock::now();
    const auto key = oracle.KeyAt(last.p_KO);  // the object decides the note
    const sim::Sound sound = layout.keys[static_cast<std::size_t>(*key)].sound;
    synth.Play(sound, t_now, rng);
    const double reach_t = std::clamp(sound.duration_s - 0.1, co.min_movement_time_s, co.max_movement_time_s);
    const sim::ReachResult r = world.Reach({ux(rng), uy(rng)}, reach_t);
    t_now += sound.duration_s;
    const std::vector<float> chunk = synth.PullUntil(t_now);
    for (const sim::PerceivedEvent& e : ears.Push(chunk)) {
      Eigen::VectorXd z(2 + bof.sound_dim());
      z << last.p_KT, bof.SoundVector(e);  // the robot knows only the touch it felt
      model.Update(z);
    }
    last = r;
    step_wall += Ms(Clock::now() - t0) / 1e3;
    music_s += sound.duration_s;
  }
  out["exploration_step"] = {{"steps", o.steps},
                             {"ms_per_step", 1e3 * step_wall / o.steps},
                             {"music_s_per_step", music_s / o.steps},
                             {"x_realtime", music_s / step_wall},
                             {"samples_learnt", model.num_samples()},
                             {"note", "simulation cost only: reach, synthesis, perception, BoF, model update; "
                                      "the thinking budget (Algorithm 1) is measured by bench engine"}};
  return out;
}

}  // namespace notereach::server
