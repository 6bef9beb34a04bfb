// The server's own routes: health, the OpenAPI description, metrics, the built-in layouts.
#include "app/lab_server.h"
#include "notereach/server/json_codec.h"
#include "notereach/sim/keyboard.h"

namespace notereach::server::app {

using json = nlohmann::json;
using net::Request;
using net::Response;

void LabServer::AddServiceRoutes(RouteTable& router) {
  router.Add("GET", "/api/v1/health", [this](Request&) {
    // While the store cannot write this probes it (at most once a second, Store::CheckWritable),
    // so health turns "ok" again on its own when space returns.
    const bool writable = store_ && store_->CheckWritable();
    json j = {{"status", writable ? "ok" : "degraded"}, {"version", NOTEREACH_VERSION}, {"instance", instance_}};
    if (!writable && store_) {
      const store::StoreHealth h = store_->Health();
      j["storage"] = {{"writable", false}, {"error", h.last_error.substr(0, 200)}, {"since", h.since_ms}};
    }
    return JsonResponse(200, j);
  });
  router.Add("GET", "/api/v1/openapi.json", [](Request&) {
    Response r;
    r.body = OpenApiText();
    return r;
  });
  router.Add("GET", "/api/v1/metrics", [this](Request&) {
    json m = http_ ? http_->Metrics() : json::object();
    const std::size_t followers = streams_.num_followers();
    {
      std::lock_guard<std::mutex> lock(mutex_);
      int busy = 0;
      for (const auto& [id, s] : sessions_) busy += s->busy();
      m["sessions"] = {{"count", sessions_.size()}, {"busy", busy}, {"followers", followers}};
    }
    if (runner_) m["experiments"] = {{"running", runner_->running()}, {"queued", runner_->queued()}};
    if (store_) {
      const store::StoreHealth h = store_->Health();
      m["storage"] = {{"writable", h.writable},
                      {"errors", {{"full", h.full}, {"io", h.io}, {"readonly", h.readonly}, {"busy", h.busy}, {"other", h.other}}}};
    }
    if (pool_) m["evaluations"] = {{"queued", pool_->queued()}};
    return JsonResponse(200, m);
  });
  // The limits every request is checked against and each built-in layout's playable sounds, so a
  // page can check its fields as the server will (same numbers, same words).
  router.Add("GET", "/api/v1/limits", [this](Request&) {
    const SessionLimits& s = options_.session_limits;
    json layouts = json::object();
    for (const char* name : {"unimodal", "multimodal"}) {
      json playable = json::array();
      for (const sim::Sound& sound : sim::Oracle(sim::BuiltinLayout(name)).DistinctSounds()) {
        playable.push_back({{"note", sound.note}, {"duration_s", sound.duration_s}});
      }
      layouts[name] = {{"playable", std::move(playable)}};
    }
    return JsonResponse(
        200, {{"sequence", {{"max_notes", sim::kMaxSequenceLength}, {"max_duration_s", sim::kMaxNoteDurationS}}},
              {"sessions",
               {{"max_sessions", options_.max_sessions},
                {"demonstration", {{"max_notes", s.max_demonstration_notes}, {"max_seconds", s.max_demonstration_s}}},
                {"explore",
                 {{"max_samples", s.max_samples_per_job}, {"max_candidates", s.max_candidates},
                  {"max_budget_ms", s.max_budget_ms}}},
                {"body", {{"max_reaches", s.max_reaches_per_job}}},
                {"imitate", {{"max_repetitions", s.max_repetitions_per_job}}}}},
              {"experiments", jobs::ExperimentLimits()},
              {"layouts", std::move(layouts)}});
  });
  router.Add("GET", "/api/v1/layouts", [](Request&) {
    return JsonResponse(200, {{"unimodal", EncodeLayout(sim::Unimodal())}, {"multimodal", EncodeLayout(sim::Multimodal())}});
  });
}

}  // namespace notereach::server::app
