#include "app/session_records.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "codec/json_fields.h"
#include "codec/names.h"
#include "codec/run_results.h"
#include "notereach/lab/experiments.h"
#include "notereach/server/json_codec.h"

namespace notereach::server::app {

using json = nlohmann::json;

std::uint64_t SessionConfig::world_seed() const { return run ? lab::RunSeed(seed, *run) : seed; }

json EncodeConfig(const SessionConfig& c) {
  json j = {{"layout", c.custom_layout ? EncodeLayout(c.layout) : json(c.layout_name)},
            {"timbre", sim::TimbreName(c.timbre)},
            {"seed", c.seed},
            {"realtime", c.realtime}};
  if (c.run) j["run"] = *c.run;
  j["event_frames"] = NameOf(kEventFrames, c.frames_inside);
  j["pooling"] = NameOf(kPoolings, c.pooling);
  return j;
}

SessionConfig DecodeConfig(const json& j, bool stored) {
  if (!j.is_object()) throw std::invalid_argument("the session must be a JSON object");
  const JsonFields f(j);
  f.OnlyKnown({"layout", "timbre", "seed", "realtime", "run", "event_frames", "pooling"});
  SessionConfig c;
  const json layout = j.value("layout", json("unimodal"));
  if (layout.is_string()) {
    const std::string name = layout.get<std::string>();
    if (name != "unimodal" && name != "multimodal") {
      throw std::invalid_argument("layout must be \"unimodal\", \"multimodal\" or a layout object");
    }
    c.layout_name = name;
    c.layout = sim::BuiltinLayout(name);
  } else if (layout.is_object()) {
    c.layout = DecodeLayout(layout);  // throws std::invalid_argument with the field
    c.layout_name = c.layout.name.empty() ? "custom" : c.layout.name;
    c.custom_layout = true;
  } else {
    throw std::invalid_argument("layout must be a name or a layout object");
  }
  c.timbre = sim::ParseTimbre(f.Choice("timbre", "guitar", {"guitar", "banjo"}, "timbre"));
  c.seed = static_cast<std::uint64_t>(f.Integer("seed", 1, 0, std::int64_t{1} << 53));
  c.realtime = f.Boolean("realtime", true);
  // A request without "run" is run 0; a stored config without it is from before runs.
  if (f.has("run") || !stored) c.run = static_cast<int>(f.Integer("run", 0, 0, 1000000));
  // A stored config without the perception fields is from before issue 12's sixth round.
  const std::string frames = NameOf(kEventFrames, stored ? false : c.frames_inside);
  const std::string pooling = NameOf(kPoolings, stored ? lab::Pooling::kMax : c.pooling);
  c.frames_inside = *FindNamed(kEventFrames, f.Choice("event_frames", frames, NamesOf(kEventFrames), "event frames"));
  c.pooling = *FindNamed(kPoolings, f.Choice("pooling", pooling, NamesOf(kPoolings), "pooling"));
  return c;
}

namespace records {

std::string Hex16(std::uint64_t v) {
  static const char* digits = "0123456789abcdef";
  std::string s(16, '0');
  for (int i = 15; i >= 0; --i, v >>= 4) s[static_cast<std::size_t>(i)] = digits[v & 15];
  return s;
}

json Point(const Eigen::Vector2d& p) { return json::array({p.x(), p.y()}); }

Eigen::Vector2d ToPoint(const json& j) { return {j.at(0).get<double>(), j.at(1).get<double>()}; }

json Vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

Eigen::VectorXd ToVec(const json& j) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(j.size()));
  for (std::size_t i = 0; i < j.size(); ++i) v[static_cast<Eigen::Index>(i)] = j[i].get<double>();
  return v;
}

json BodySampleJson(const engine::BodySample& s) {
  return {{"start", Point(s.start)},
          {"goal", Point(s.goal)},
          {"reached", Point(s.reached)},
          {"movement_time_s", s.movement_time_s},
          {"time_s", s.time_s},
          {"error_mm", 1000 * s.position_error().norm()}};
}

engine::BodySample BodySampleFrom(const json& j) {
  engine::BodySample s;
  s.start = ToPoint(j.at("start"));
  s.goal = ToPoint(j.at("goal"));
  s.reached = ToPoint(j.at("reached"));
  s.movement_time_s = j.at("movement_time_s").get<double>();
  s.time_s = j.at("time_s").get<double>();
  return s;
}

json DeadlineSampleJson(const engine::DeadlineSample& s) {
  return {{"start", Point(s.start)},
          {"goal", Point(s.goal)},
          {"movement_time_s", s.movement_time_s},
          {"deadline_s", s.deadline_s},
          {"touch", Point(s.touch)},
          {"error_mm", 1000 * s.position_error().norm()}};
}

json InstrumentRecordJson(const InstrumentRecord& r) {
  json j = {{"x", r.x_K.x()}, {"y", r.x_K.y()}, {"sound", Vec(r.sound)}};
  if (r.explored) {
    j["heard"] = r.heard.note.empty() ? json(nullptr) : json(r.heard.note);
    j["heard_duration_s"] = r.heard.duration_s;
  }
  j["key"] = r.key ? json(*r.key) : json(nullptr);
  j["t_s"] = r.t_s;
  if (r.explored) {
    j["scored"] = r.scored;
    j["real"] = r.real;
    j["estimated"] = r.estimated;
    j["real_mean"] = r.real_mean;
    j["estimated_mean"] = r.estimated_mean;
    // 0.1 mm: what a replay can show; the stored row stays ≈ 1 kB for 64 candidates.
    const auto shown = [](const Eigen::Vector2d& p) {
      return json::array({std::round(p.x() * 1e4) / 1e4, std::round(p.y() * 1e4) / 1e4});
    };
    if (!r.candidates.empty()) {
      json c = json::array();
      for (const Eigen::Vector2d& p : r.candidates) c.push_back(shown(p));
      j["candidates"] = std::move(c);
      if (r.chosen) j["chosen"] = shown(*r.chosen);
    }
    if (!r.arm_links.empty()) {
      json links = json::array();
      for (const Eigen::Vector2d& p : r.arm_links) links.push_back(shown(p));
      links.push_back(shown(r.x_K));
      j["links"] = std::move(links);
    }
  } else {
    j["source"] = "practice";
    if (r.forecast) j["forecast"] = EncodeForecast(*r.forecast);
  }
  return j;
}

InstrumentRecord InstrumentRecordFrom(const json& j) {
  InstrumentRecord r;
  r.x_K = {j.at("x").get<double>(), j.at("y").get<double>()};
  r.sound = ToVec(j.at("sound"));
  if (const auto k = j.find("key"); k != j.end() && k->is_number_integer()) r.key = k->get<int>();
  r.t_s = j.value("t_s", 0.0);
  r.explored = j.contains("real_mean");  // stored before practice learnt samples: all explored
  if (r.explored) {
    const json heard = j.value("heard", json(nullptr));
    r.heard = {heard.is_string() ? heard.get<std::string>() : std::string(), j.value("heard_duration_s", 0.0)};
    r.scored = j.value("scored", 0);
    r.real = j.value("real", std::vector<double>{});
    r.estimated = j.value("estimated", std::vector<double>{});
    r.real_mean = j.at("real_mean").get<double>();
    r.estimated_mean = j.at("estimated_mean").get<double>();
  }
  if (const auto f = j.find("forecast"); f != j.end()) r.forecast = DecodeForecast(*f);
  return r;
}

json TrialJson(const lab::PairAttempt& a, bool use_body_model, std::int64_t repetition) {
  return {{"from", a.from},
          {"to", a.to},
          {"estimated", a.estimated},
          {"success", a.success},
          {"use_body_model", use_body_model},
          {"movement_time_s", a.movement_time_s},
          {"time_available_s", a.time_available_s},
          {"start", Point(a.start_K)},
          {"target", Point(a.target_K)},
          {"reached", Point(a.touch_K)},
          {"error_mm", 1000 * (a.touch_K - a.target_K).norm()},
          {"repetition", repetition}};
}

lab::TrialOutcome TrialOutcomeFrom(const json& t) {
  return {t.at("from").get<int>(), t.at("to").get<int>(), t.at("success").get<bool>(), t.value("use_body_model", false),
          t.value("repetition", std::int64_t{0})};
}

lab::PlayedTrial PlayedTrialFrom(const json& t) {
  lab::PlayedTrial p;
  if (t.contains("start")) p.start_K = ToPoint(t.at("start"));  // stored before: the first note is not known
  p.touch_K = ToPoint(t.at("reached"));
  p.time_available_s = t.at("time_available_s").get<double>();
  return p;
}

json JobRecord(const std::string& kind, int total, const json& request, std::int64_t instrument, std::int64_t body,
               std::int64_t trials) {
  return {{"kind", kind},
          {"total", total},
          {"request", request},
          {"start", {{"instrument", instrument}, {"body", body}, {"trials", trials}}}};
}

json InterruptedJob(const json& record, std::int64_t instrument, std::int64_t body, std::int64_t trials) {
  try {
    const std::string kind = record.at("kind").get<std::string>();
    const std::int64_t total = record.at("total").get<std::int64_t>();
    const json& start = record.at("start");
    json request = record.at("request");
    std::int64_t done = 0;
    std::string path = kind;
    if (kind == "explore") {
      done = instrument - start.at("instrument").get<std::int64_t>();
      request["samples"] = std::max<std::int64_t>(1, total - done);
    } else if (kind == "body") {
      done = body - start.at("body").get<std::int64_t>();
      request["reaches"] = std::max<std::int64_t>(1, total - done);
    } else if (kind == "imitate") {
      // total counts attempts (repetitions × goals): the rest in whole repetitions.
      done = trials - start.at("trials").get<std::int64_t>();
      const std::int64_t repetitions = std::max<std::int64_t>(1, request.value("repetitions", std::int64_t{1}));
      const std::int64_t per = std::max<std::int64_t>(1, total / repetitions);
      request["repetitions"] = std::max<std::int64_t>(1, (total - done + per - 1) / per);
    } else if (kind == "demonstrate") {
      path = "demonstration";  // heard again from the start
    } else {
      return nullptr;
    }
    done = std::clamp<std::int64_t>(done, 0, total);
    return {{"kind", kind}, {"done", done}, {"total", total}, {"resume", {{"path", path}, {"request", request}}}};
  } catch (const std::exception&) {
    return nullptr;  // a record of another version: shown as interrupted, without a resume
  }
}


json ResidualsJson(const std::vector<engine::DeadlineResidual>& residuals) {
  json out = json::array();
  for (const engine::DeadlineResidual& r : residuals) {
    json v = {r.start.x(), r.start.y(), r.goal.x(), r.goal.y(), r.movement_time_s, r.deadline_s, r.error.x(), r.error.y()};
    if (r.observed.allFinite()) {  // unknown for a residual stored before it was kept: 8 numbers
      v.push_back(r.observed.x());
      v.push_back(r.observed.y());
    }
    out.push_back(std::move(v));
  }
  return out;
}

std::vector<engine::DeadlineResidual> ResidualsFrom(const json& j) {
  std::vector<engine::DeadlineResidual> out;
  for (const json& r : j) {
    const std::vector<double> v = r.get<std::vector<double>>();
    if (v.size() != 8 && v.size() != 10) {
      throw std::runtime_error("a stored deadline residual has " + std::to_string(v.size()) + " numbers, not 8 or 10");
    }
    engine::DeadlineResidual residual{{v[0], v[1]}, {v[2], v[3]}, v[4], v[5], {v[6], v[7]}};
    if (v.size() == 10) residual.observed = {v[8], v[9]};
    out.push_back(residual);
  }
  return out;
}

engine::DeadlineSample DeadlineSampleFrom(const json& j) {
  engine::DeadlineSample s;
  s.start = ToPoint(j.at("start"));
  s.goal = ToPoint(j.at("goal"));
  s.movement_time_s = j.at("movement_time_s").get<double>();
  s.deadline_s = j.at("deadline_s").get<double>();
  s.touch = ToPoint(j.at("touch"));
  return s;
}

}  // namespace records
}  // namespace notereach::server::app
