#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <array>
#include <functional>
#include <memory>
#include <stdexcept>
#include <optional>
#include <random>
#include <vector>

#include "notereach/lab/bag_of_features.h"
#include "notereach/sim/reach_world.h"
#include "notereach/sim/audio_features.h"
#include "notereach/sim/event_clock.h"
#include "notereach/sim/synth.h"

namespace notereach::lab {

/// Everything that makes one simulated world.
struct WorldOptions {
  sim::Layout layout = sim::Unimodal();
  sim::Timbre timbre = sim::Timbre::kGuitar;
  /// Seeds the arm's miscalibration, the calibration, touch noise and every pluck.
  std::uint64_t seed = 1;
  /// Random events heard to learn the bag-of-features model before anything else.
  int bof_events = 200;
  BofOptions bof;
  /// How the robot's ears cut the audio into events (the BoF model's training events, the
  /// demonstration and everything it hears while it acts).
  sim::PerceptionOptions perception;
  /// How far outside the keyboard ReachTo may command the arm (sim::ReachKeyboardCommand): 0
  /// clamps every command onto the keyboard; more lets a correction aim past an edge the arm
  /// stops short of. At most the table's surface margin (6 cm).
  double command_margin_m = 0;
};

/// The BoF model a world with these options learns (what SimWorld(options) builds).
std::shared_ptr<const BagOfFeatures> LearnWorldBof(const WorldOptions& options);

/// An event the robot heard: its sound vector S = [BoF, kIoiWeight · IOI], from audio alone.
struct HeardEvent {
  int index = 0;            ///< Which event (0-based, in clock order).
  Eigen::VectorXd sound;    ///< S
  double onset_s = 0;       ///< Detected onset.
};

/// What the robot hears as an event begins.
enum class Hearing {
  kNothing,  ///< Nothing yet: the audio waits for a later beat (imitation decides from the hand).
  kWait,     ///< Waits until event t−1's perception completes (the clock advances by the latency).
  kSoFar,    ///< What perception completed by the onset, without waiting: event t−1 comes a beat later.
};

/// One event beginning: what the world did, and what the robot learnt of it.
struct Beat {
  sim::Event event;           ///< Oracle side: the key and sound (the robot never reads these).
  Eigen::Vector2d touch_K;    ///< The touch the table reports at the event's start (≈1 mm noise).
  std::vector<HeardEvent> heard;  ///< Events whose perception completed by now (event t−1).
};

/// A reach in the keyboard frame as the robot commands it (through its calibration).
struct Reach {
  Eigen::Vector2d start_K;     ///< Touch reported before the reach.
  Eigen::Vector2d goal_K;      ///< Commanded goal.
  double movement_time_s = 0;  ///< Commanded T.
  double start_s = 0;          ///< Clock time the reach began.
  sim::ReachResult result;     ///< Reached touch (p_KT), t̂, ...
  double end_s() const { return start_s + result.time_to_done_s; }
};

/// Thrown by SimWorld::BeginEvent and ReachTo when the world's interrupt asks to stop (the arm
/// has been braked to rest where it was; the world stays usable for the next run).
struct Interrupted : std::runtime_error {
  Interrupted() : std::runtime_error("interrupted: a stop was asked for") {}
};

/// The simulated world of one run in simulated time: keyboard and event clock, synthesizer,
/// perception (MFCC → BoF), the arm with its controller and calibration, one seeded generator.
/// The object follows the fingertip; a note that starts while the arm is still moving sounds
/// the key under the fingertip at that instant. Not thread-safe; one per run.
class SimWorld {
 public:
  explicit SimWorld(WorldOptions options);
  /// Shares an already learnt BoF model (learning it is the slowest part of construction).
  SimWorld(WorldOptions options, std::shared_ptr<const BagOfFeatures> bof);
  // The controller's step observer points back here: neither copyable nor movable.
  SimWorld(const SimWorld&) = delete;
  SimWorld& operator=(const SimWorld&) = delete;

  /// Starts the next event with the object where it is at the clock's event start, plays it,
  /// and hears as `hearing` says: kWait feeds the audio up to the moment event t−1's perception
  /// completes, which advances the clock by the perception latency (exploration: Algorithm 1
  /// chooses during the note it heard); kSoFar feeds the audio up to the onset and does not wait;
  /// kNothing leaves the audio for later (imitation decides from the hand alone, ŝ(x), §IV-C).
  Beat BeginEvent(Hearing hearing = Hearing::kWait);
  /// Charges `dt_s` of thinking to the clock.
  void Think(double dt_s) { clock_.Advance(dt_s); }
  /// Commands a reach to goal_K in T; it starts when the arm is free (never before now_s()).
  /// The command is clamped onto the keyboard (Oracle::Clamp) or, with a command margin, into the
  /// keyboard grown by it and accepted by the controller (sim::ClampCommand); T into the controller's allowed range.
  Reach ReachTo(const Eigen::Vector2d& goal_K, double movement_time_s);
  /// Blocks (advances simulated time) until the current event ends.
  void WaitUntilEnd() { clock_.WaitUntilEnd(); }

  /// Asked at every event and after every physics step of a reach (sim::Controller::
  /// set_interrupt): when it returns true, BeginEvent or ReachTo throws Interrupted, so a loop
  /// that runs the world (exploration that never hears a note, say) ends within a physics step.
  /// A reach past the controller's wall-time bound throws sim::ReachOverrun. Empty: never.
  void set_interrupt(std::function<bool()> interrupt);

  /// Renders `sounds`, perceives them and returns their sound vectors (the demonstration).
  /// If `audio` is given, it receives the rendering that was heard.
  std::vector<HeardEvent> Listen(const std::vector<sim::Sound>& sounds, sim::Rendering* audio = nullptr);

  double now_s() const { return clock_.now_s(); }
  double event_end_s() const;
  double arm_free_s() const { return arm_free_s_; }
  /// Latency between an onset and the completion of the previous event's perception.
  double perception_latency_s() const { return latency_s_; }
  const sim::Oracle& oracle() const { return clock_.oracle(); }
  const BagOfFeatures& bof() const { return *bof_; }
  std::shared_ptr<const BagOfFeatures> shared_bof() const { return bof_; }
  const sim::ControllerOptions& controller_options() { return reach_world_->controller().options(); }
  /// The rest touch position now (K).
  Eigen::Vector2d touch_K() const { return rest_touch_K_; }
  std::mt19937_64& rng() { return reach_world_->rng(); }
  /// The arm, controller and calibration (for display: joint readings, the calibration map).
  sim::ReachWorld& reach_world() { return *reach_world_; }
  const WorldOptions& options() const { return options_; }

 private:
  Eigen::Vector2d FingertipAt(double t_s) const;  // R, true

  WorldOptions options_;
  std::shared_ptr<const BagOfFeatures> bof_;
  std::unique_ptr<sim::ReachWorld> reach_world_;
  sim::EventClock clock_;
  sim::SynthStream synth_;
  sim::PerceptionStream ears_;
  double latency_s_ = 0;
  // The last reach's trajectory in clock time, and the rest position after it.
  std::vector<std::pair<double, Eigen::Vector2d>> trajectory_;
  Eigen::Vector2d rest_p_RF_;
  Eigen::Vector2d rest_touch_K_;
  double arm_free_s_ = 0;
  double reach_clock_origin_ = 0, reach_arm_origin_ = 0;
  int heard_count_ = 0;
  std::function<bool()> interrupt_;
};

/// The arm as the robot believes it is, for display: its joint readings and the shoulder, elbow
/// and wrist through the nominal kinematics and its calibration, in the keyboard frame.
struct ArmPose {
  std::array<double, 3> joints{};
  std::vector<Eigen::Vector2d> links_K;  ///< Shoulder, elbow, wrist.
};
ArmPose BelievedArmPose(SimWorld& world);

}  // namespace notereach::lab
