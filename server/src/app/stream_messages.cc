#include "app/stream_messages.h"

#include "app/session_records.h"

namespace notereach::server::app::messages {

using json = nlohmann::json;
using records::Point;

json State(double t_s, const lab::ArmPose& pose, const Eigen::Vector2d& tip_K, const Eigen::Vector2d& object_K) {
  json links = json::array();
  for (const Eigen::Vector2d& p : pose.links_K) links.push_back(Point(p));
  links.push_back(Point(tip_K));
  return {{"type", "state"},
          {"t_s", t_s},
          {"joints", json::array({pose.joints[0], pose.joints[1], pose.joints[2]})},
          {"fingertip", Point(tip_K)},
          {"object", Point(object_K)},
          {"links", std::move(links)}};
}

json Event(std::int64_t index, double t_s, const sim::Sound& sound, bool silent, std::optional<int> key,
           const std::string& phase) {
  return {{"type", "event"},
          {"index", index},
          {"t_s", t_s},
          {"note", silent ? json(nullptr) : json(sound.note)},
          {"duration_s", sound.duration_s},
          {"key", key ? json(*key) : json(nullptr)},
          {"phase", phase}};
}

json Sample(const std::string& kind, std::int64_t seq, json payload) {
  payload.erase("sound");
  payload["type"] = "sample";
  payload["kind"] = kind;
  payload["seq"] = seq;
  return payload;
}

json Candidates(const engine::Selection& selection, double time_left_s) {
  json positions = json::array();
  for (const auto& c : selection.candidates) positions.push_back(json::array({c[0], c[1]}));
  return {{"type", "candidates"},
          {"scored", selection.candidates_scored},
          {"positions", std::move(positions)},
          {"chosen", selection.position.size() == 2 ? Point(Eigen::Vector2d(selection.position)) : json(nullptr)},
          {"time_left_s", time_left_s},
          {"elapsed_s", selection.elapsed_s}};
}

json Metrics(std::int64_t samples, const std::vector<double>& real, const std::vector<double>& estimated,
             std::optional<int> plateau_at) {
  json goals = json::array();
  for (std::size_t g = 0; g < real.size(); ++g) {
    goals.push_back({{"index", g},
                     {"estimated_precision", g < estimated.size() ? json(estimated[g]) : json(nullptr)},
                     {"real_precision", real[g]}});
  }
  return {{"type", "metrics"},
          {"samples", samples},
          {"goals", std::move(goals)},
          {"plateau_at", plateau_at ? json(*plateau_at) : json(nullptr)}};
}

json Progress(const std::string& job, int done, int total, const std::string& phase, bool finished) {
  return {{"type", "progress"}, {"job", job}, {"done", done}, {"total", total}, {"phase", phase}, {"finished", finished}};
}

json Error(const std::string& title, const std::string& detail) {
  return {{"type", "error"}, {"title", title}, {"detail", detail}};
}

}  // namespace notereach::server::app::messages
