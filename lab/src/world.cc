#include "notereach/lab/world.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace notereach::lab {

std::shared_ptr<const BagOfFeatures> LearnWorldBof(const WorldOptions& options) {
  return std::make_shared<const BagOfFeatures>(LearnBagOfFeatures(
      options.layout, options.timbre, options.bof_events, options.seed ^ 0x9e3779b97f4a7c15ull, options.bof,
      options.perception));
}

SimWorld::SimWorld(WorldOptions options) : SimWorld(options, LearnWorldBof(options)) {}

SimWorld::SimWorld(WorldOptions options, std::shared_ptr<const BagOfFeatures> bof)
    : options_(std::move(options)),
      bof_(std::move(bof)),
      reach_world_(std::make_unique<sim::ReachWorld>(sim::ReachWorldOptions{.seed = options_.seed, .layout = options_.layout})),
      clock_(sim::Oracle(options_.layout), sim::ClockMode::kSimulated),
      synth_(options_.timbre),
      ears_(sim::kSynthSampleRateHz, options_.perception) {
  if (!bof_) throw std::invalid_argument("SimWorld: no bag-of-features model");
  const double surface = reach_world_->table().options().surface_margin_m;
  if (!(options_.command_margin_m >= 0 && options_.command_margin_m <= surface)) {
    throw std::invalid_argument("SimWorld: command_margin_m " + std::to_string(options_.command_margin_m) +
                                " must lie in [0, " + std::to_string(surface) + "] m");
  }
  latency_s_ = ears_.max_latency_s() + 0.005;
  sim::Controller& controller = reach_world_->controller();
  controller.set_step_observer([this](double t, const Eigen::Vector2d& p_RF) {
    trajectory_.emplace_back(reach_clock_origin_ + (t - reach_arm_origin_), p_RF);
  });
  // Start at the centre of the keyboard, at rest.
  const Eigen::Vector2d centre(0.5 * options_.layout.width_m, 0.5 * options_.layout.height_m);
  const sim::ReachResult r = reach_world_->Reach(centre, controller.options().comfortable_movement_time_s);
  trajectory_.clear();
  rest_p_RF_ = r.p_RF;
  rest_touch_K_ = r.p_KT;
}

double SimWorld::event_end_s() const {
  return clock_.current() ? clock_.current()->end_s : clock_.now_s();
}

Eigen::Vector2d SimWorld::FingertipAt(double t_s) const {
  if (trajectory_.empty() || t_s >= trajectory_.back().first) return rest_p_RF_;
  if (t_s <= trajectory_.front().first) return trajectory_.front().second;
  const auto it = std::lower_bound(trajectory_.begin(), trajectory_.end(), t_s,
                                   [](const auto& a, double t) { return a.first < t; });
  return it->second;
}

void SimWorld::set_interrupt(std::function<bool()> interrupt) {
  interrupt_ = interrupt;
  reach_world_->controller().set_interrupt(std::move(interrupt));
}

Beat SimWorld::BeginEvent(Hearing hearing) {
  if (interrupt_ && interrupt_()) throw Interrupted();
  Beat beat;
  // The clock's next start: now if nothing played yet, else the current event's end.
  const double start = clock_.current() ? clock_.current()->end_s : clock_.now_s();
  const Eigen::Vector2d p_RF = FingertipAt(start);
  const sim::Table& table = reach_world_->table();
  beat.event = clock_.Begin(table.ObjectPosition(p_RF));
  beat.touch_K = table.Touch(p_RF, reach_world_->rng());
  if (!beat.event.silent()) synth_.Play(beat.event.sound, beat.event.start_s, reach_world_->rng());
  if (hearing == Hearing::kNothing) return beat;
  // kWait hears up to the moment event t−1 is perceived (its end is the onset of event t).
  const double until = beat.event.start_s + (hearing == Hearing::kWait ? latency_s_ : 0.0);
  for (const sim::PerceivedEvent& e : ears_.Push(synth_.PullUntil(until))) {
    beat.heard.push_back(HeardEvent{heard_count_++, bof_->SoundVector(e), e.onset_s});
  }
  if (clock_.now_s() < until) clock_.Advance(until - clock_.now_s());
  return beat;
}

Reach SimWorld::ReachTo(const Eigen::Vector2d& goal_K, double movement_time_s) {
  const sim::ControllerOptions& co = reach_world_->controller().options();
  Reach r;
  r.start_K = rest_touch_K_;
  const double margin = options_.command_margin_m;
  // Onto the keyboard (grown by the margin), and pulled in where the controller would refuse it.
  r.goal_K = reach_world_->ClampCommand(margin > 0 ? goal_K : clock_.oracle().Clamp(goal_K), margin);
  r.movement_time_s = std::clamp(movement_time_s, co.min_movement_time_s, co.max_movement_time_s);
  r.start_s = std::max(clock_.now_s(), arm_free_s_);
  trajectory_.clear();
  reach_clock_origin_ = r.start_s;
  reach_arm_origin_ = reach_world_->arm().time_s();
  // An interrupted or overrun reach leaves the arm braked where it stopped: the world rests there.
  auto rest_at = [&](const sim::ReachResult& stopped) {
    rest_p_RF_ = stopped.p_RF;
    rest_touch_K_ = stopped.p_KO;
    arm_free_s_ = r.start_s + stopped.time_to_done_s;
  };
  try {
    r.result = margin > 0 ? reach_world_->Command(r.goal_K, r.movement_time_s, margin)
                          : reach_world_->Reach(r.goal_K, r.movement_time_s);
  } catch (const sim::ReachInterrupted& e) {
    rest_at(e.result);
    throw Interrupted();
  } catch (const sim::ReachOverrun& e) {
    rest_at(e.result);
    throw;
  }
  rest_p_RF_ = r.result.p_RF;
  rest_touch_K_ = r.result.p_KT;
  arm_free_s_ = r.end_s();
  return r;
}

std::vector<HeardEvent> SimWorld::Listen(const std::vector<sim::Sound>& sounds, sim::Rendering* audio_out) {
  sim::Rendering audio = sim::RenderSequence(sounds, options_.timbre, reach_world_->rng());
  sim::PerceptionStream ears(audio.sample_rate_hz, options_.perception);
  std::vector<sim::PerceivedEvent> events = ears.Push(audio.samples);
  for (sim::PerceivedEvent& e : ears.Finish()) events.push_back(std::move(e));
  std::vector<HeardEvent> out;
  for (std::size_t i = 0; i < events.size(); ++i) {
    out.push_back(HeardEvent{static_cast<int>(i), bof_->SoundVector(events[i]), events[i].onset_s});
  }
  if (audio_out) *audio_out = std::move(audio);
  return out;
}

ArmPose BelievedArmPose(SimWorld& world) {
  sim::ReachWorld& rw = world.reach_world();
  const sim::JointVector q = rw.arm().joint_positions();
  const sim::ArmGeometry g = sim::DesignGeometry();
  const double a = q[0], b = q[0] + g.elbow_sign * q[1];
  const Eigen::Vector2d base_R = g.p_RB_m;
  const Eigen::Vector2d elbow_R = base_R + g.upper_arm_m * Eigen::Vector2d(std::cos(a), std::sin(a));
  const Eigen::Vector2d wrist_R = elbow_R + g.forearm_m * Eigen::Vector2d(std::cos(b), std::sin(b));
  const auto& map = rw.calibration().map;
  return ArmPose{{q[0], q[1], q[2]}, {map.ToKeyboard(base_R), map.ToKeyboard(elbow_R), map.ToKeyboard(wrist_R)}};
}

}  // namespace notereach::lab
