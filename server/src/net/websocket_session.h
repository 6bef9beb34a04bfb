#pragma once

#include <atomic>
#include <chrono>
#include <deque>
#include <memory>
#include <optional>
#include <string>

#include "net/beast.h"
#include "net/server_state.h"
#include "net/websocket.h"

namespace notereach::server::net {

/// One accepted WebSocket. Reads continuously (text frames → WsHandlers::message); writes from a
/// bounded queue, one frame at a time, on the connection's strand. Send only counts and posts, so
/// it never blocks and never holds a lock across a write. A client that falls behind — its queue
/// over Limits' caps, or the oldest message it has not received older than ws_max_lag (counted
/// through the kernel's send queue, so the socket buffers cannot hide a stalled reader) — is
/// closed with 1013.
class WebSocketSession : public Session,
                         public WsConnection,
                         public std::enable_shared_from_this<WebSocketSession> {
 public:
  WebSocketSession(beast::tcp_stream&& stream, std::shared_ptr<ServerState> state, ConnectionSlot slot,
                   Request upgrade, std::uint64_t id);
  ~WebSocketSession() override;

  /// Completes the upgrade (runs on the connection's strand).
  void Run(http::request<http::string_body> upgrade);

  std::uint64_t id() const override { return id_; }
  bool Send(std::shared_ptr<const std::string> text) override;
  void Close(std::uint16_t code, std::string reason) override;
  void Shutdown() override;
  void Abandon() override;

 private:
  void DoAccept(http::request<http::string_body> upgrade);
  void OnAccept(beast::error_code ec);
  void DoRead();
  void OnRead(beast::error_code ec, std::size_t bytes);
  using Clock = std::chrono::steady_clock;
  struct Pending {
    std::shared_ptr<const std::string> text;
    Clock::time_point queued;  // when Send accepted it
  };

  void OnSend(Pending pending);
  /// Arms the lag timer for the oldest message the client has not received, if not armed.
  void ArmLagTimer();
  /// Forgets the written messages the client's TCP has acknowledged (the kernel's send queue
  /// holds less than what came after them).
  void PruneDelivered();
  std::optional<Clock::time_point> OldestUndelivered() const;
  void OnLagTimer(beast::error_code ec);
  /// Closes with 1013 for falling behind (counted once).
  void DropSlow(const char* why, std::chrono::milliseconds close_timeout);
  void DoWrite();
  void OnWrite(beast::error_code ec, std::size_t bytes);
  void DoClose(std::uint16_t code, std::string reason);  // within Limits::ws_close_timeout
  void DoClose(std::uint16_t code, std::string reason, std::chrono::milliseconds close_timeout);
  void OnClose(beast::error_code ec);
  void OnCloseTimeout(beast::error_code ec);
  void OnCloseStuck(beast::error_code ec);
  /// Drops every queued message except one being written.
  void DiscardQueue();
  void Release(std::size_t bytes);
  /// Reports the end to the application, once.
  void Finish();
  void Fail(beast::error_code ec, const char* what);

  std::shared_ptr<ServerState> state_;
  ConnectionSlot slot_;
  const std::uint64_t id_;
  asio::any_io_executor executor_;  // the connection's strand
  // Reset only to release operations Beast will never complete (OnCloseStuck).
  std::optional<websocket::stream<beast::tcp_stream>> ws_;
  beast::flat_buffer buffer_;
  asio::steady_timer close_timer_;
  asio::steady_timer lag_timer_;
  Request upgrade_;
  std::uint64_t registry_key_ = 0;
  // Strand-only state.
  std::deque<Pending> queue_;
  // Written to the kernel, perhaps not yet received: (end offset in bytes_written_, queued time).
  std::deque<std::pair<std::uint64_t, Clock::time_point>> in_kernel_;
  std::uint64_t bytes_written_ = 0;  // frame bytes of the messages written so far
  bool writing_ = false;
  bool reading_ = false;  // a read is outstanding (after our own close none is started)
  bool lag_armed_ = false;
  bool close_started_ = false;
  // Any thread.
  std::atomic<bool> opened_{false};
  std::atomic<bool> closing_{false};
  std::atomic<bool> finished_{false};
  std::atomic<bool> overflowed_{false};
  std::atomic<std::size_t> queued_messages_{0};  // queued or posted, not yet written
  std::atomic<std::size_t> queued_bytes_{0};
};

}  // namespace notereach::server::net
