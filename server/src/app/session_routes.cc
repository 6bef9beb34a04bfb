// The teaching sessions' routes: /api/v1/sessions and everything under /api/v1/sessions/{id}
// (its stream is the StreamHub's).
#include <limits>
#include <optional>

#include "app/lab_server.h"
#include "app/request_fields.h"
#include "codec/json_fields.h"
#include "store/tokens.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;
using net::HttpError;
using net::Request;
using net::Response;

constexpr int kMaxGoalDraws = 5000;
constexpr int kMaxGoalIndex = 1000;
constexpr int kMaxPageLimit = 1000;
constexpr int kDefaultPageLimit = 100;
// Retry-After (s) of an evaluation, or draws of p(X|S=g), being computed.
constexpr int kRetryAfterEvaluationS = 1;
constexpr int kRetryAfterSamplesS = 1;

Response Accepted(const json& body) { return JsonResponse(202, body); }

}  // namespace

void LabServer::AddSessionRoutes(RouteTable& router) {
  const int depth = options_.http.limits.max_json_depth;

  router.Add("POST", "/api/v1/sessions", [this, depth](Request& r) {
    RequireAdmin(r, "to create sessions");
    const json body = BodyObject(r, depth);
    RequireWritable();
    PruneRetired();
    SessionConfig config;
    try {
      config = DecodeConfig(body);
    } catch (const std::invalid_argument& e) {
      throw HttpError(400, "Bad session", e.what());
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (static_cast<int>(sessions_.size()) >= options_.max_sessions) {
        throw HttpError(429, "Too many sessions", "at most " + std::to_string(options_.max_sessions) +
                                                      " sessions; DELETE one first");
      }
    }
    const std::string id = store::NewId(), token = store::NewToken(), observer = store::NewToken();
    const std::int64_t now = store::NowMs();
    const store::SessionRow row{id, EncodeConfig(config).dump(), store::HashToken(token), store::HashToken(observer),
                                "created", now, now};
    store_->CreateSession(row);
    Add(row, config, /*restore=*/false);
    Response resp = JsonResponse(201, {{"id", id}, {"token", token}, {"observer_token", observer},
                                       {"stream", "/api/v1/sessions/" + id + "/stream"}});
    resp.headers.emplace_back("Location", "/api/v1/sessions/" + id);
    return resp;
  });
  router.Add("GET", "/api/v1/sessions", [this](Request& r) {
    const std::string token = net::BearerToken(r.authorization);
    const bool admin = !options_.admin_token.empty() && store::ConstantTimeEqual(token, options_.admin_token);
    const std::string hash = token.empty() ? "" : store::HashToken(token);
    json list = json::array();
    for (const store::SessionRow& row : store_->ListSessions()) {
      if (!options_.admin_token.empty() && !admin && row.token_hash != hash && row.observer_hash != hash) continue;
      list.push_back({{"id", row.id}, {"phase", row.phase}, {"created_at", row.created_at_ms}});
    }
    return JsonResponse(200, {{"sessions", std::move(list)}});
  });
  router.Add("GET", "/api/v1/sessions/{id}", [this](Request& r) {
    const auto [session, role] = Authorize(r, Role::kObserver);
    json j = session->Describe();
    j["role"] = RoleName(role);
    return JsonResponse(200, j);
  });
  router.Add("DELETE", "/api/v1/sessions/{id}", [this](Request& r) {
    const auto session = Authorize(r, Role::kInstructor).first;
    // Deleted at once, without waiting for a job: the rows go first (if that fails nothing has
    // changed: 507/503), then the session takes no new job and its job is asked to stop; its
    // writes from then on are refused by the store (no such session) and it ends on its own.
    store_->DeleteSession(session->id());
    session->Close();
    PruneRetired();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!session->worker_finished()) retired_.push_back(session);
      sessions_.erase(session->id());
      for (auto it = tokens_.begin(); it != tokens_.end();) {
        it = it->second.first == session->id() ? tokens_.erase(it) : std::next(it);
      }
    }
    streams_.CloseSession(session->id());
    Response resp;
    resp.status = 204;
    resp.content_type.clear();
    return resp;
  });
  router.Add("POST", "/api/v1/sessions/{id}/demonstration", [this, depth](Request& r) {
    const auto session = Authorize(r, Role::kInstructor).first;
    const auto notes = DemonstrationNotes(BodyObject(r, depth));
    RequireWritable();
    // Rendering and perceiving take seconds: the session's worker does it (202); the result is
    // GET .../demonstration once the job has finished (the stream's progress message says when).
    Guard([&] { session->StartDemonstration(notes); });
    Response resp = Accepted({{"job", "demonstrate"}, {"phase", "demonstrating"}, {"total", notes.size()}});
    resp.headers.emplace_back("Location", "/api/v1/sessions/" + session->id() + "/demonstration");
    return resp;
  });
  router.Add("GET", "/api/v1/sessions/{id}/demonstration", [this](Request& r) {
    const auto session = Authorize(r, Role::kObserver).first;
    return Guard([&] { return JsonResponse(200, session->DescribeDemonstration()); });
  });
  router.Add("GET", "/api/v1/sessions/{id}/demonstration.wav", [this](Request& r) {
    const auto session = Authorize(r, Role::kObserver).first;
    Response resp;
    resp.content_type = "audio/wav";
    resp.body = Guard([&] { return session->DemonstrationWav(); });
    return resp;
  });
  router.Add("POST", "/api/v1/sessions/{id}/explore", [this, depth](Request& r) {
    const auto session = Authorize(r, Role::kInstructor).first;
    const json body = BodyObject(r, depth);
    const JsonFields f(body);
    f.OnlyKnown({"strategy", "samples", "budget_ms", "candidates", "stop_on_plateau"});
    if (f.has("budget_ms") && f.has("candidates")) {
      throw HttpError(400, "Bad field", "give budget_ms (anytime) or candidates (deterministic), not both");
    }
    ExploreRequest e;
    e.strategy = ParseStrategy(body);
    e.samples = static_cast<int>(f.Integer("samples", 200, 1, options_.session_limits.max_samples_per_job));
    // Deterministic candidates (the experiments' default) unless an anytime budget is asked for:
    // milliseconds, or "auto" (Algorithm 1: the time left in the note).
    e.candidates = f.has("budget_ms") ? 0 : static_cast<int>(f.Integer("candidates", e.candidates, 1, options_.session_limits.max_candidates));
    e.auto_budget = body.contains("budget_ms") && body["budget_ms"].is_string() && body["budget_ms"] == "auto";
    if (!e.auto_budget) e.budget_ms = f.Number("budget_ms", e.budget_ms, 1, options_.session_limits.max_budget_ms);
    e.stop_on_plateau = f.Boolean("stop_on_plateau", false);
    RequireWritable();
    Guard([&] { session->StartExplore(e); });
    return Accepted({{"job", "explore"}, {"phase", "exploring"}, {"total", e.samples}});
  });
  router.Add("POST", "/api/v1/sessions/{id}/body", [this, depth](Request& r) {
    const auto session = Authorize(r, Role::kInstructor).first;
    const json body = BodyObject(r, depth);
    const JsonFields f(body);
    f.OnlyKnown({"reaches"});
    const int reaches = static_cast<int>(f.Integer("reaches", 100, 1, options_.session_limits.max_reaches_per_job));
    RequireWritable();
    Guard([&] { session->StartBody(reaches); });
    return Accepted({{"job", "body"}, {"phase", "body"}, {"total", reaches}});
  });
  router.Add("POST", "/api/v1/sessions/{id}/imitate", [this, depth](Request& r) {
    const auto session = Authorize(r, Role::kInstructor).first;
    const json body = BodyObject(r, depth);
    const JsonFields f(body);
    f.OnlyKnown({"repetitions", "use_body_model"});
    const int reps = static_cast<int>(f.Integer("repetitions", 10, 1, options_.session_limits.max_repetitions_per_job));
    const bool use_body = f.Boolean("use_body_model", true);
    RequireWritable();
    Guard([&] { session->StartImitate(reps, use_body); });
    return Accepted({{"job", "imitate"}, {"phase", "imitating"}, {"repetitions", reps}});
  });
  router.Add("POST", "/api/v1/sessions/{id}/stop", [this, depth](Request& r) {
    const auto session = Authorize(r, Role::kInstructor).first;
    const json body = BodyObject(r, depth);
    JsonFields(body).OnlyKnown({});
    session->Stop();
    json j = session->Describe();
    j["role"] = RoleName(Role::kInstructor);
    return JsonResponse(200, j);
  });
  router.Add("GET", "/api/v1/sessions/{id}/evaluation", [this](Request& r) {
    const auto session = Authorize(r, Role::kObserver).first;
    // Self-evaluation simulates the planner (seconds): computed on the pool, never here. The last
    // one is served meanwhile ("current": false); before the first, 202 and Retry-After.
    bool current = false;
    const std::optional<json> last = Guard([&] { return session->LastEvaluation(current); });
    bool refused = false;
    if (!current && session->BeginEvaluation() && !pool_->TrySubmit([session] { session->ComputeEvaluation(); })) {
      session->ComputeEvaluationDropped();
      refused = true;
    }
    if (auto wait = NotReady(refused, last.has_value(), kRetryAfterEvaluationS, "evaluations")) return *wait;
    json e = *last;
    e["current"] = current;
    return JsonResponse(200, e);
  });
  router.Add("GET", "/api/v1/sessions/{id}/curves", [this](Request& r) {
    const auto session = Authorize(r, Role::kObserver).first;
    return JsonResponse(200, session->Curves());
  });
  router.Add("GET", "/api/v1/sessions/{id}/model/instrument/samples", [this](Request& r) {
    const auto session = Authorize(r, Role::kObserver).first;
    const int goal = static_cast<int>(QueryInt(r, "goal", 0, 0, kMaxGoalIndex));
    const int n = static_cast<int>(QueryInt(r, "n", 1000, 1, kMaxGoalDraws));
    // Up to 5000 draws: made on the sampling pool, never here. As for evaluations: the last draws
    // of (goal, n) are served meanwhile ("current": false); before the first, 202 and Retry-After.
    bool current = false;
    const std::shared_ptr<const std::string> last = Guard([&] { return session->LastGoalSamples(goal, n, current); });
    bool refused = false;
    if (!current && session->BeginGoalSamples(goal, n) &&
        !sampling_pool_->TrySubmit([session, goal, n] { session->ComputeGoalSamples(goal, n); })) {
      session->ComputeGoalSamplesDropped(goal, n);
      refused = true;
    }
    if (auto wait = NotReady(refused, last != nullptr, kRetryAfterSamplesS, "draws")) return *wait;
    Response resp;
    resp.status = 200;
    resp.content_type = "application/json";
    // The stored object, with "current" appended (no re-serialization of thousands of points here).
    resp.body.reserve(last->size() + 20);
    resp.body.append(*last, 0, last->size() - 1).append(current ? R"(,"current":true})" : R"(,"current":false})");
    return resp;
  });
  router.Add("GET", "/api/v1/sessions/{id}/trials.wav", [this](Request& r) {
    const auto session = Authorize(r, Role::kObserver).first;
    const std::int64_t from = QueryInt(r, "from", 0, 0, std::numeric_limits<int>::max());
    const int count = static_cast<int>(QueryInt(r, "count", 0, 0, TeachingSession::kMaxPlayedTrials));
    // Rendering takes milliseconds per note: on the sampling pool, like the draws (202 meanwhile).
    bool current = false;
    const std::shared_ptr<const std::string> last = Guard([&] { return session->LastPlayedWav(from, count, current); });
    bool refused = false;
    if (!current && session->BeginPlayedWav(from, count) &&
        !sampling_pool_->TrySubmit([session, from, count] { session->ComputePlayedWav(from, count); })) {
      session->ComputePlayedWavDropped(from, count);
      refused = true;
    }
    if (!current || !last) {
      if (auto wait = NotReady(refused, false, kRetryAfterSamplesS, "renderings")) return *wait;
    }
    Response resp;
    resp.content_type = "audio/wav";
    resp.body = *last;
    return resp;
  });
  auto pages = [this](const char* kind, const char* field) {
    return [this, kind, field](Request& r) {
      const auto session = Authorize(r, Role::kObserver).first;
      const long cursor = QueryInt(r, "cursor", 0, 0, std::numeric_limits<int>::max());
      const int limit = static_cast<int>(QueryInt(r, "limit", kDefaultPageLimit, 1, kMaxPageLimit));
      const auto rows = store_->Samples(session->id(), kind, cursor, limit + 1);
      json items = json::array();
      for (std::size_t i = 0; i < rows.size() && static_cast<int>(i) < limit; ++i) {
        json p = json::parse(rows[i].payload_json);
        p.erase("sound");
        p["seq"] = rows[i].seq;
        items.push_back(std::move(p));
      }
      const bool more = static_cast<int>(rows.size()) > limit;
      return JsonResponse(200, {{field, std::move(items)},
                                {"next_cursor", more ? json(rows[static_cast<std::size_t>(limit - 1)].seq) : json(nullptr)}});
    };
  };
  router.Add("GET", "/api/v1/sessions/{id}/samples", pages("instrument", "samples"));
  router.Add("GET", "/api/v1/sessions/{id}/body-samples", pages("body", "samples"));
  router.Add("GET", "/api/v1/sessions/{id}/trials", pages("trial", "trials"));
}

}  // namespace notereach::server::app
