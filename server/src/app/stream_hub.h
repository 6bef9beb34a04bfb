#pragma once
// The sessions' WebSocket streams (/api/v1/sessions/{id}/stream): the registry of followers,
// their auth (a token in the query or in the first message), the hello message, and the
// broadcast of a session's messages to its followers as one serialized text shared by all.

#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "app/role.h"
#include "app/teaching_session.h"
#include "net/websocket.h"

namespace notereach::server::app {

class StreamHub {
 public:
  struct Options {
    /// The server instance id (in hello).
    std::string instance;
    /// WebSocket clients following one session; past that an upgrade gets 429.
    int max_followers_per_session = 256;
    /// Nesting depth accepted in a client's message.
    int max_json_depth = 64;
  };
  /// How the hub finds a session and what a token may do with it (the lab server's registry).
  /// Called without the hub's lock held.
  struct Sessions {
    std::function<std::shared_ptr<TeachingSession>(const std::string& id)> find;
    std::function<Role(const std::string& session_id, const std::string& token)> role_for;
  };

  StreamHub(Options options, Sessions sessions);
  StreamHub(const StreamHub&) = delete;
  StreamHub& operator=(const StreamHub&) = delete;

  /// The transport's WebSocket handlers; they use this hub, which must outlive the transport.
  net::WsHandlers Handlers();
  /// A session's emitter: broadcasts its messages while the hub is open. It may outlive the hub
  /// once Close() has been called (a worker abandoned at shutdown).
  TeachingSession::Emit EmitterFor(const std::string& session_id);
  /// Sends `message` to every authenticated follower of the session; never blocks (a client
  /// that lags is dropped by the transport).
  void Broadcast(const std::string& session_id, const nlohmann::json& message);
  /// Closes the streams of a deleted session (1000).
  void CloseSession(const std::string& session_id);
  /// Stops every emitter: no session message is broadcast after this returns.
  void Close();
  std::size_t num_followers() const;

 private:
  struct Follower {
    std::shared_ptr<net::WsConnection> connection;
    std::string session;
    bool authed = false;
    Role role = Role::kNone;
  };
  // Closed by Close(): sessions' messages are broadcast only while it is open.
  struct EmitGate {
    std::mutex mutex;
    bool open = true;
  };

  nlohmann::json Hello(const std::shared_ptr<TeachingSession>& session, Role role) const;
  std::optional<net::Response> Accept(const net::Request& upgrade);
  void Open(const std::shared_ptr<net::WsConnection>& c, const net::Request& upgrade);
  void OnMessage(const std::shared_ptr<net::WsConnection>& c, std::string_view text);

  const Options options_;
  const Sessions sessions_;
  mutable std::mutex mutex_;  // followers_
  std::map<std::uint64_t, Follower> followers_;
  std::shared_ptr<EmitGate> emit_gate_ = std::make_shared<EmitGate>();
};

}  // namespace notereach::server::app
