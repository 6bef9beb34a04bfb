#pragma once
// The messages a teaching session sends on its stream (docs/api.md, "Stream"): one builder per
// message type, the protocol's single home on the server side. Each returns the JSON object sent.

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "notereach/engine/active_learning.h"
#include "notereach/lab/world.h"

namespace notereach::server::app::messages {

/// `state`: the arm as the robot believes it is (for display) at clock time t_s.
nlohmann::json State(double t_s, const lab::ArmPose& pose, const Eigen::Vector2d& tip_K, const Eigen::Vector2d& object_K);
/// `event`: a note beginning (note null when silent).
nlohmann::json Event(std::int64_t index, double t_s, const sim::Sound& sound, bool silent, std::optional<int> key,
                     const std::string& phase);
/// `sample`: a stored sample's payload (without S) with its kind and seq.
nlohmann::json Sample(const std::string& kind, std::int64_t seq, nlohmann::json payload);
/// `candidates`: the positions scored for one decision, the one chosen, the time it had.
nlohmann::json Candidates(const engine::Selection& selection, double time_left_s);
/// `metrics`: the per-goal precisions after sample `samples`.
nlohmann::json Metrics(std::int64_t samples, const std::vector<double>& real, const std::vector<double>& estimated,
                       std::optional<int> plateau_at);
nlohmann::json Progress(const std::string& job, int done, int total, const std::string& phase, bool finished);
nlohmann::json Error(const std::string& title, const std::string& detail);

}  // namespace notereach::server::app::messages
