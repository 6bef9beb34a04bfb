#pragma once
// The codecs of what a teaching session stores (LevelDB's one-file-per-format rule): its
// configuration (the sessions row) and the JSON of its body samples, deadline samples and
// residuals (sample and snapshot payloads). Every writer and reader goes through these.

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "notereach/engine/body_model.h"
#include "notereach/lab/imitation.h"
#include "notereach/lab/bag_of_features.h"
#include "notereach/lab/played_audio.h"
#include "notereach/lab/self_evaluation.h"
#include "notereach/sim/audio_features.h"
#include "notereach/sim/keyboard.h"
#include "notereach/sim/synth.h"

namespace notereach::server::app {

/// What a session is made of; fixed at creation.
struct SessionConfig {
  std::string layout_name;  ///< "unimodal", "multimodal" or the custom layout's name.
  sim::Layout layout;
  sim::Timbre timbre = sim::Timbre::kGuitar;
  std::uint64_t seed = 1;
  /// Paces the simulation against the wall clock (music at its real speed); false runs as fast
  /// as it can (simulated time only).
  bool realtime = true;
  bool custom_layout = false;
  /// The session's world is run `run` of an experiment with this seed (lab::RunSeed(seed, run)):
  /// `experiment calibration --seed S` run 0 and a session of seed S, run 0 (the default) share
  /// their world. Empty only for sessions stored before issue 13, whose world seed is `seed`.
  std::optional<int> run;
  /// How the robot hears (issue 12's sixth round): an event's frames inside it, and the BoF's
  /// pooling. A request's default is the lab's (inside, held); a stored config without them is a
  /// session from before that round, heard as it was then (centred, max), so that a session
  /// resumed by a newer binary keeps hearing the way its goals and model were heard.
  bool frames_inside = sim::PerceptionOptions{}.frames_inside;
  lab::Pooling pooling = lab::BofOptions{}.pooling;
  std::uint64_t world_seed() const;
};
nlohmann::json EncodeConfig(const SessionConfig& config);
/// Throws std::invalid_argument naming the bad field. A request's config without "run" is run 0;
/// a `stored` one without it is a session from before runs (world seed = seed). Likewise a
/// stored one without "event_frames" / "pooling" is heard centred / max.
SessionConfig DecodeConfig(const nlohmann::json& j, bool stored = false);

namespace records {

/// 16 lowercase hex digits (model fingerprints).
std::string Hex16(std::uint64_t v);
/// [x, y] ↔ a point; [v0, v1, ...] ↔ a vector (at() throws nlohmann's out_of_range on a short array).
nlohmann::json Point(const Eigen::Vector2d& p);
Eigen::Vector2d ToPoint(const nlohmann::json& j);
nlohmann::json Vec(const Eigen::VectorXd& v);
Eigen::VectorXd ToVec(const nlohmann::json& j);

nlohmann::json BodySampleJson(const engine::BodySample& s);
engine::BodySample BodySampleFrom(const nlohmann::json& j);
nlohmann::json DeadlineSampleJson(const engine::DeadlineSample& s);
engine::DeadlineSample DeadlineSampleFrom(const nlohmann::json& j);
/// A stored instrument sample (kind "instrument"): what the journal replays (x, S, the forecast
/// practice resolved with it, the precisions measured after it) and what the stream shows with it
/// (oracle side, for display: what sounded, the key). The one definition of its JSON.
struct InstrumentRecord {
  Eigen::Vector2d x_K = Eigen::Vector2d::Zero();
  Eigen::VectorXd sound;
  std::optional<int> key;  ///< Oracle: the key under x.
  double t_s = 0;          ///< Clock time it was learnt.
  /// Exploration: what sounded (oracle; empty note: silence), how many candidates the decision
  /// that aimed at it scored (0 for a job's first touch), the real and estimated precision per goal
  /// after it and their means.
  bool explored = true;
  sim::Sound heard;
  int scored = 0;
  std::vector<double> real, estimated;
  double real_mean = 0, estimated_mean = 0;
  /// Exploration: the candidate positions scored by the decision that aimed at this touch (≤ 64,
  /// kept for replay) and the chosen one; stored to 0.1 mm, never read back into a model.
  std::vector<Eigen::Vector2d> candidates;
  std::optional<Eigen::Vector2d> chosen;
  /// Exploration: the arm at this touch as the robot believed it (shoulder, elbow, wrist; the
  /// touch is the fingertip), kept for replay like `links` of the stream's state; 0.1 mm.
  std::vector<Eigen::Vector2d> arm_links;
  /// Practice ("source": "practice"): the forecast this note resolved, if any.
  std::optional<lab::SuccessForecast> forecast;
};
nlohmann::json InstrumentRecordJson(const InstrumentRecord& r);
/// Throws nlohmann's exceptions on a payload without x, y or sound.
InstrumentRecord InstrumentRecordFrom(const nlohmann::json& j);

/// A stored imitation attempt (kind "trial").
nlohmann::json TrialJson(const lab::PairAttempt& a, bool use_body_model, std::int64_t repetition);
lab::TrialOutcome TrialOutcomeFrom(const nlohmann::json& j);
/// What a stored trial played (its "start" is absent in trials stored before it was recorded).
lab::PlayedTrial PlayedTrialFrom(const nlohmann::json& j);

/// The job a phase belongs to, stored with it: {"kind","total","request","start":{"instrument",
/// "body","trials"}} (request: the POST body that would start it again; start: the counts when it
/// began).
nlohmann::json JobRecord(const std::string& kind, int total, const nlohmann::json& request, std::int64_t instrument,
                         std::int64_t body, std::int64_t trials);
/// What a session shows of a job that a restart or a shutdown cut short, from its JobRecord and
/// the counts committed: {"kind","done","total","resume":{"path":"explore"|...,"request":{...}}},
/// the request starting the rest of it (the remaining samples, reaches or repetitions; a
/// demonstration again). Null for an empty or unreadable record.
nlohmann::json InterruptedJob(const nlohmann::json& record, std::int64_t instrument, std::int64_t body,
                              std::int64_t trials);

/// The body model's prequential residuals: [start x, y, goal x, y, T, τ, error x, y, observed x, y]
/// each (the last two absent where the observed error is unknown; 8 or 10 numbers read back).
nlohmann::json ResidualsJson(const std::vector<engine::DeadlineResidual>& residuals);
/// Throws std::runtime_error for a residual of another size.
std::vector<engine::DeadlineResidual> ResidualsFrom(const nlohmann::json& j);

}  // namespace records
}  // namespace notereach::server::app
