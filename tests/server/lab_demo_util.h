#pragma once
// A demonstration through the REST API: POST (202, the session's worker hears it), wait for the
// job to finish, GET the result. For the server tests.

#include <chrono>
#include <string>
#include <thread>

#include "lab_test_util.h"

namespace notereach::server::testing {

/// Waits until the session has no job running (or the timeout); its last description.
inline json WaitNoJob(HttpClient& c, const std::string& id, const std::string& token,
                      std::chrono::milliseconds timeout = std::chrono::seconds(120)) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json s;
  while (std::chrono::steady_clock::now() < deadline) {
    s = Body(c.Request("GET", "/api/v1/sessions/" + id, "", Auth(token, false)));
    if (s.is_object() && s.value("job", json()).is_null()) return s;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return s;
}

/// POSTs the demonstration `sequence` and, if it is accepted (202), waits for the job and returns
/// GET .../demonstration (200 once heard; 409 if the job failed: last_job.error says why).
/// Any other answer to the POST is returned as it is.
inline HttpResult Demonstrate(HttpClient& c, const std::string& id, const std::string& token,
                              const std::string& sequence) {
  const std::string base = "/api/v1/sessions/" + id;
  const HttpResult posted = c.Request("POST", base + "/demonstration", json{{"sequence", sequence}}.dump(), Auth(token));
  if (posted.status != 202) return posted;
  WaitNoJob(c, id, token);
  return c.Request("GET", base + "/demonstration", "", Auth(token, false));
}

/// GET .../model/instrument/samples?goal=&n= until the draws of the current model are ready (the
/// server draws on a pool: 202 first), or the timeout; the last answer's body.
inline json CurrentGoalSamples(HttpClient& c, const std::string& id, const std::string& token, int goal, int n,
                               std::chrono::milliseconds timeout = std::chrono::seconds(30)) {
  const std::string target = "/api/v1/sessions/" + id + "/model/instrument/samples?goal=" + std::to_string(goal) +
                             "&n=" + std::to_string(n);
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  json body;
  while (std::chrono::steady_clock::now() < deadline) {
    const HttpResult r = c.Request("GET", target, "", Auth(token, false));
    body = Body(r);
    if (r.status == 200 && body.value("current", false)) return body;
    if (r.status != 200 && r.status != 202) return body;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return body;
}

}  // namespace notereach::server::testing
