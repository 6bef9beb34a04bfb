#include "app/stream_hub.h"

#include <utility>
#include <vector>

#include "notereach/server/json_codec.h"

namespace notereach::server::app {
namespace {

using json = nlohmann::json;

// "/api/v1/sessions/{id}/stream" → id ("" for another path).
std::string SessionOf(const std::string& path) {
  constexpr std::string_view kPrefix = "/api/v1/sessions/", kSuffix = "/stream";
  if (path.size() <= kPrefix.size() + kSuffix.size() || path.compare(0, kPrefix.size(), kPrefix) != 0 ||
      path.compare(path.size() - kSuffix.size(), kSuffix.size(), kSuffix) != 0) {
    return {};
  }
  std::string id = path.substr(kPrefix.size(), path.size() - kPrefix.size() - kSuffix.size());
  return id.find('/') == std::string::npos ? id : std::string();
}

std::shared_ptr<const std::string> Text(const json& message) {
  return std::make_shared<const std::string>(message.dump());
}

}  // namespace

StreamHub::StreamHub(Options options, Sessions sessions) : options_(std::move(options)), sessions_(std::move(sessions)) {}

net::WsHandlers StreamHub::Handlers() {
  net::WsHandlers ws;
  ws.accept = [this](const net::Request& r) { return Accept(r); };
  ws.open = [this](const std::shared_ptr<net::WsConnection>& c, const net::Request& r) { Open(c, r); };
  ws.message = [this](const std::shared_ptr<net::WsConnection>& c, std::string_view text) { OnMessage(c, text); };
  ws.close = [this](std::uint64_t id) {
    std::lock_guard<std::mutex> lock(mutex_);
    followers_.erase(id);
  };
  return ws;
}

std::optional<net::Response> StreamHub::Accept(const net::Request& r) {
  const std::string id = SessionOf(r.path);
  if (id.empty()) return net::Problem(404, "Not Found", "WebSocket streams live at /api/v1/sessions/{id}/stream");
  if (!sessions_.find(id)) return net::Problem(404, "Not Found", "no such session");
  const auto t = r.query.find("token");
  if (t != r.query.end() && sessions_.role_for(id, t->second) == Role::kNone) {
    return net::Problem(401, "Unauthorized", "the token does not open this session");
  }
  std::lock_guard<std::mutex> lock(mutex_);
  int followers = 0;
  for (const auto& [cid, f] : followers_) followers += f.session == id;
  if (followers >= options_.max_followers_per_session) {
    return net::Problem(429, "Too many followers", "this session has too many WebSocket clients");
  }
  return std::nullopt;
}

void StreamHub::Open(const std::shared_ptr<net::WsConnection>& c, const net::Request& r) {
  const std::string id = SessionOf(r.path);
  const auto t = r.query.find("token");
  const Role role = t == r.query.end() ? Role::kNone : sessions_.role_for(id, t->second);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    followers_[c->id()] = Follower{c, id, role != Role::kNone, role};
  }
  if (role != Role::kNone) {
    if (auto s = sessions_.find(id)) c->Send(Text(Hello(s, role)));
  }
}

void StreamHub::OnMessage(const std::shared_ptr<net::WsConnection>& c, std::string_view text) {
  Follower f;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const auto it = followers_.find(c->id());
    if (it == followers_.end()) return;
    f = it->second;
  }
  json m;
  try {
    m = ParseJson(text, options_.max_json_depth);
  } catch (const std::exception&) {
    if (!f.authed) {
      c->Close(1008, "the first message must be {\"type\":\"auth\",\"token\":...}");
      return;
    }
    c->Send(Text({{"type", "error"}, {"title", "Bad message"}, {"detail", "messages must be JSON objects"}}));
    return;
  }
  const std::string type = m.is_object() && m.contains("type") && m["type"].is_string() ? m["type"].get<std::string>() : "";
  if (!f.authed) {
    const std::string token = type == "auth" && m.contains("token") && m["token"].is_string() ? m["token"].get<std::string>() : "";
    const Role role = sessions_.role_for(f.session, token);
    if (role == Role::kNone) {
      c->Close(1008, "bad token");
      return;
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      followers_[c->id()].authed = true;
      followers_[c->id()].role = role;
    }
    if (auto s = sessions_.find(f.session)) c->Send(Text(Hello(s, role)));
    return;
  }
  if (type == "ping") {
    c->Send(Text({{"type", "pong"}}));
    return;
  }
  c->Send(Text({{"type", "error"}, {"title", "Unknown message"}, {"detail", "clients may send auth and ping"}}));
}

json StreamHub::Hello(const std::shared_ptr<TeachingSession>& session, Role role) const {
  json s = session->Describe();
  s["role"] = RoleName(role);
  return {{"type", "hello"},
          {"instance", options_.instance},
          {"version", NOTEREACH_VERSION},
          {"capabilities", json::array({"state", "event", "sample", "candidates", "metrics", "progress", "error"})},
          {"session", std::move(s)}};
}

TeachingSession::Emit StreamHub::EmitterFor(const std::string& id) {
  // Through the gate: a worker abandoned at shutdown may outlive this hub.
  return [this, gate = emit_gate_, id](const json& m) {
    std::lock_guard<std::mutex> lock(gate->mutex);
    if (gate->open) Broadcast(id, m);
  };
}

void StreamHub::Broadcast(const std::string& session_id, const json& message) {
  auto text = std::make_shared<const std::string>(message.dump(-1, ' ', false, json::error_handler_t::replace));
  std::vector<std::shared_ptr<net::WsConnection>> targets;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, f] : followers_) {
      if (f.authed && f.session == session_id) targets.push_back(f.connection);
    }
  }
  for (const auto& c : targets) c->Send(text);  // never blocks; a client that lags is dropped
}

void StreamHub::CloseSession(const std::string& session_id) {
  std::vector<std::shared_ptr<net::WsConnection>> closing;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [id, f] : followers_) {
      if (f.session == session_id) closing.push_back(f.connection);
    }
  }
  for (const auto& c : closing) c->Close(1000, "session deleted");
}

void StreamHub::Close() {
  std::lock_guard<std::mutex> lock(emit_gate_->mutex);
  emit_gate_->open = false;
}

std::size_t StreamHub::num_followers() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return followers_.size();
}

}  // namespace notereach::server::app
