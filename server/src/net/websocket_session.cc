#include "net/websocket_session.h"

#include <sys/ioctl.h>

#include <algorithm>

#include "log/log.h"

namespace notereach::server::net {
namespace {

constexpr std::size_t kMaxCloseReasonBytes = 123;  // RFC 6455 §5.5: control frame payload ≤ 125
constexpr std::uint16_t kCloseTryAgainLater = 1013;
constexpr std::size_t kMaxTrackedWrites = 4096;  // written messages remembered until acknowledged

/// Bytes of an unmasked server text frame carrying `payload` bytes (RFC 6455 §5.2).
std::uint64_t FrameBytes(std::size_t payload) {
  const std::uint64_t header = payload < 126 ? 2 : payload <= 0xffff ? 4 : 10;
  return header + payload;
}

}  // namespace

WebSocketSession::WebSocketSession(beast::tcp_stream&& stream, std::shared_ptr<ServerState> state,
                                   ConnectionSlot slot, Request upgrade, std::uint64_t id)
    : state_(std::move(state)),
      slot_(std::move(slot)),
      id_(id),
      executor_(stream.get_executor()),
      ws_(std::in_place, std::move(stream)),
      close_timer_(executor_),
      lag_timer_(executor_),
      upgrade_(std::move(upgrade)) {}

WebSocketSession::~WebSocketSession() {
  if (registry_key_ != 0) state_->Unregister(registry_key_);
}

void WebSocketSession::Run(http::request<http::string_body> upgrade) {
  registry_key_ = state_->Register(weak_from_this());
  asio::dispatch(executor_, [self = shared_from_this(), req = std::move(upgrade)]() mutable {
    self->DoAccept(std::move(req));
  });
}

void WebSocketSession::DoAccept(http::request<http::string_body> upgrade) {
  const Limits& limits = state_->options.limits;
  // The websocket stream runs its own timers; the TCP stream's must be off.
  beast::get_lowest_layer(*ws_).expires_never();
  websocket::stream_base::timeout timeouts{};
  timeouts.handshake_timeout = limits.handshake_timeout;
  timeouts.idle_timeout = limits.idle_timeout;
  timeouts.keep_alive_pings = true;
  ws_->set_option(timeouts);
  websocket::permessage_deflate deflate;
  deflate.server_enable = false;
  deflate.client_enable = false;
  ws_->set_option(deflate);
  ws_->read_message_max(limits.max_ws_message_bytes);
  if (limits.ws_send_buffer_bytes > 0) {
    // The kernel would otherwise absorb MiBs for a client that does not read, hiding its lag.
    beast::error_code ec;
    beast::get_lowest_layer(*ws_).socket().set_option(asio::socket_base::send_buffer_size(limits.ws_send_buffer_bytes), ec);
  }
  ws_->auto_fragment(false);
  ws_->set_option(websocket::stream_base::decorator(
      [](websocket::response_type& res) { res.set(http::field::server, "notereach"); }));
  ws_->async_accept(upgrade, beast::bind_front_handler(&WebSocketSession::OnAccept, shared_from_this()));
}

void WebSocketSession::OnAccept(beast::error_code ec) {
  if (!ws_) return;
  if (ec) return Fail(ec, "accept");
  ServerMetrics& metrics = state_->metrics;
  metrics.ws_open.fetch_add(1, std::memory_order_relaxed);
  metrics.ws_total.fetch_add(1, std::memory_order_relaxed);
  opened_ = true;
  const auto self = shared_from_this();
  if (state_->ws.open) {
    try {
      state_->ws.open(self, upgrade_);
    } catch (const std::exception& e) {
      log::Write(log::Level::kError, "WebSocket open handler failed", {{"error", e.what()}});
      DoClose(static_cast<std::uint16_t>(websocket::close_code::internal_error), "internal error");
    }
  }
  if (state_->stopping.load()) DoClose(static_cast<std::uint16_t>(websocket::close_code::going_away), "server shutting down");
  DoRead();
}

void WebSocketSession::DoRead() {
  reading_ = true;
  ws_->async_read(buffer_, beast::bind_front_handler(&WebSocketSession::OnRead, shared_from_this()));
}

void WebSocketSession::OnRead(beast::error_code ec, std::size_t /*bytes*/) {
  reading_ = false;
  if (ec || !ws_) {
    // Too big a message: the stream has already sent close 1009.
    Fail(ec, "read");
    close_timer_.cancel();
    lag_timer_.cancel();
    DiscardQueue();
    return Finish();
  }
  if (!ws_->got_text()) {
    buffer_.consume(buffer_.size());
    // No read after our own close: the close reads until the peer's close frame by itself. (With
    // a read as well, Beast 1.74 can deadlock: a read that fails a frame waits for the close's
    // write lock while the close waits for the read's lock — the fuzz_ws slot leak.)
    return DoClose(static_cast<std::uint16_t>(websocket::close_code::unknown_data), "binary frames are not supported");
  }
  state_->metrics.ws_messages_in.fetch_add(1, std::memory_order_relaxed);
  if (!close_started_ && state_->ws.message) {
    const auto data = buffer_.cdata();
    try {
      state_->ws.message(shared_from_this(), std::string_view(static_cast<const char*>(data.data()), data.size()));
    } catch (const std::exception& e) {
      log::Write(log::Level::kError, "WebSocket message handler failed", {{"error", e.what()}});
      DoClose(static_cast<std::uint16_t>(websocket::close_code::internal_error), "internal error");
    }
  }
  buffer_.consume(buffer_.size());
  // The handler may have asked to close (posted): then the close does the reading (see above).
  if (closing_.load()) return;
  DoRead();
}

bool WebSocketSession::Send(std::shared_ptr<const std::string> text) {
  if (!text || closing_.load() || finished_.load()) return false;
  const Limits& limits = state_->options.limits;
  const std::size_t size = text->size();
  const std::size_t messages = queued_messages_.fetch_add(1) + 1;
  const std::size_t bytes = queued_bytes_.fetch_add(size) + size;
  if (messages > limits.max_ws_queue_messages || bytes > limits.max_ws_queue_bytes) {
    queued_messages_.fetch_sub(1);
    queued_bytes_.fetch_sub(size);
    if (!overflowed_.exchange(true)) {
      state_->metrics.ws_dropped_slow.fetch_add(1, std::memory_order_relaxed);
      closing_ = true;
      asio::post(executor_, [self = shared_from_this()] { self->DoClose(kCloseTryAgainLater, "client too slow"); });
    }
    return false;
  }
  ServerMetrics& metrics = state_->metrics;
  metrics.ws_queue_messages.fetch_add(1, std::memory_order_relaxed);
  metrics.ws_queue_bytes.fetch_add(static_cast<std::int64_t>(size), std::memory_order_relaxed);
  ServerMetrics::RaisePeak(metrics.ws_queue_peak_messages, messages);
  ServerMetrics::RaisePeak(metrics.ws_queue_peak_bytes, bytes);
  asio::post(executor_, [self = shared_from_this(), pending = Pending{std::move(text), Clock::now()}]() mutable {
    self->OnSend(std::move(pending));
  });
  return true;
}

void WebSocketSession::Close(std::uint16_t code, std::string reason) {
  if (finished_.load() || closing_.exchange(true)) return;
  asio::post(executor_, [self = shared_from_this(), code, reason = std::move(reason)]() mutable {
    self->DoClose(code, std::move(reason));
  });
}

void WebSocketSession::Shutdown() {
  closing_ = true;
  asio::post(executor_, [self = shared_from_this()] {
    if (!self->opened_.load()) {
      if (self->ws_) beast::get_lowest_layer(*self->ws_).close();  // still in the handshake
      return;
    }
    self->DoClose(static_cast<std::uint16_t>(websocket::close_code::going_away), "server shutting down");
  });
}

void WebSocketSession::Abandon() { Finish(); }

void WebSocketSession::Release(std::size_t bytes) {
  queued_messages_.fetch_sub(1);
  queued_bytes_.fetch_sub(bytes);
  state_->metrics.ws_queue_messages.fetch_sub(1, std::memory_order_relaxed);
  state_->metrics.ws_queue_bytes.fetch_sub(static_cast<std::int64_t>(bytes), std::memory_order_relaxed);
}

void WebSocketSession::OnSend(Pending pending) {
  if (close_started_ || finished_.load()) return Release(pending.text->size());
  queue_.push_back(std::move(pending));
  if (!writing_) DoWrite();
}

std::optional<WebSocketSession::Clock::time_point> WebSocketSession::OldestUndelivered() const {
  if (!in_kernel_.empty()) return in_kernel_.front().second;
  if (!queue_.empty()) return queue_.front().queued;
  return std::nullopt;
}

void WebSocketSession::PruneDelivered() {
  if (in_kernel_.empty()) return;
  int unsent = 0;  // written but not acknowledged by the peer (TIOCOUTQ = SIOCOUTQ for TCP)
  if (::ioctl(beast::get_lowest_layer(*ws_).socket().native_handle(), TIOCOUTQ, &unsent) != 0 || unsent <= 0) {
    in_kernel_.clear();  // all acknowledged (or unknown: then only the queue counts)
    return;
  }
  const std::uint64_t delivered = bytes_written_ - std::min<std::uint64_t>(bytes_written_, static_cast<std::uint64_t>(unsent));
  while (!in_kernel_.empty() && in_kernel_.front().first <= delivered) in_kernel_.pop_front();
}

void WebSocketSession::ArmLagTimer() {
  const std::chrono::milliseconds lag = state_->options.limits.ws_max_lag;
  if (lag_armed_ || lag <= std::chrono::milliseconds::zero()) return;
  const std::optional<Clock::time_point> oldest = OldestUndelivered();
  if (!oldest) return;
  lag_armed_ = true;
  lag_timer_.expires_at(*oldest + lag);
  lag_timer_.async_wait(beast::bind_front_handler(&WebSocketSession::OnLagTimer, shared_from_this()));
}

void WebSocketSession::OnLagTimer(beast::error_code ec) {
  lag_armed_ = false;
  if (ec || close_started_ || finished_.load()) return;
  PruneDelivered();
  const std::optional<Clock::time_point> oldest = OldestUndelivered();
  if (!oldest) return;
  const Limits& limits = state_->options.limits;
  if (Clock::now() - *oldest >= limits.ws_max_lag) return DropSlow("lag", limits.ws_lag_close_timeout);
  ArmLagTimer();  // what it was armed for has arrived; watch the next oldest
}

void WebSocketSession::DropSlow(const char* why, std::chrono::milliseconds close_timeout) {
  if (!overflowed_.exchange(true)) state_->metrics.ws_dropped_slow.fetch_add(1, std::memory_order_relaxed);
  log::Write(log::Level::kInfo, "WebSocket client dropped: too slow", {{"ws", id_}, {"why", why}});
  closing_ = true;
  DoClose(kCloseTryAgainLater, "client too slow", close_timeout);
}

void WebSocketSession::DoWrite() {
  writing_ = true;
  ArmLagTimer();
  ws_->text(true);
  ws_->async_write(asio::buffer(*queue_.front().text),
                  beast::bind_front_handler(&WebSocketSession::OnWrite, shared_from_this()));
}

void WebSocketSession::OnWrite(beast::error_code ec, std::size_t /*bytes*/) {
  writing_ = false;
  if (queue_.empty()) return;  // released meanwhile (OnCloseStuck)
  const std::size_t size = queue_.front().text->size();
  const Clock::time_point queued = queue_.front().queued;
  Release(size);
  queue_.pop_front();
  if (!ws_) return DiscardQueue();  // released (OnCloseStuck)
  if (ec) {
    Fail(ec, "write");
    DiscardQueue();
    beast::get_lowest_layer(*ws_).close();  // ends the read loop, which reports the close
    if (!reading_ && close_started_) Finish();  // no read loop: the close was doing the reading
    return;
  }
  state_->metrics.ws_messages_out.fetch_add(1, std::memory_order_relaxed);
  bytes_written_ += FrameBytes(size);
  in_kernel_.emplace_back(bytes_written_, queued);
  if (in_kernel_.size() > kMaxTrackedWrites) PruneDelivered();
  if (!queue_.empty() && !close_started_) DoWrite();
}

void WebSocketSession::DiscardQueue() {
  const std::size_t keep = writing_ ? 1 : 0;
  while (queue_.size() > keep) {
    Release(queue_.back().text->size());
    queue_.pop_back();
  }
}

void WebSocketSession::DoClose(std::uint16_t code, std::string reason) {
  DoClose(code, std::move(reason), state_->options.limits.ws_close_timeout);
}

void WebSocketSession::DoClose(std::uint16_t code, std::string reason, std::chrono::milliseconds close_timeout) {
  if (close_started_ || finished_.load()) return;
  close_started_ = true;
  closing_ = true;
  DiscardQueue();
  // A client that reads nothing cannot take the close frame either: cut it off after a while.
  lag_timer_.cancel();
  close_timer_.expires_after(close_timeout);
  close_timer_.async_wait(beast::bind_front_handler(&WebSocketSession::OnCloseTimeout, shared_from_this()));
  if (reason.size() > kMaxCloseReasonBytes) reason.resize(kMaxCloseReasonBytes);
  ws_->async_close(websocket::close_reason(static_cast<websocket::close_code>(code), reason),
                   beast::bind_front_handler(&WebSocketSession::OnClose, shared_from_this()));
}

void WebSocketSession::OnClose(beast::error_code ec) {
  if (ec) Fail(ec, "close");
  // Without a read loop (a close started from it), the end is the close's.
  if (!reading_) {
    close_timer_.cancel();
    Finish();
  }
}

void WebSocketSession::OnCloseTimeout(beast::error_code ec) {
  if (ec || finished_.load() || !ws_) return;  // cancelled: the connection ended in time
  beast::get_lowest_layer(*ws_).close();
  // Closing the socket completes every operation waiting on it at once. One that has not
  // completed a close timeout later waits inside Beast for another (see OnRead): then nothing
  // will ever complete it (OnCloseStuck).
  close_timer_.expires_after(state_->options.limits.ws_close_timeout);
  close_timer_.async_wait(beast::bind_front_handler(&WebSocketSession::OnCloseStuck, shared_from_this()));
}

void WebSocketSession::OnCloseStuck(beast::error_code ec) {
  if (ec || finished_.load() || !ws_) return;
  // Beast 1.74 (websocket/impl/read.hpp, close.hpp): a close started while the read was inside a
  // frame's payload, and that frame then failed (not UTF-8, say), leaves the read waiting for the
  // close's write lock and the close waiting for the read's lock. Their handlers hold this
  // session, and the stream holds them: destroying the stream destroys them (never invoked),
  // which releases the session and its connection slot.
  state_->metrics.ws_stuck_released.fetch_add(1, std::memory_order_relaxed);
  log::Write(log::Level::kWarn, "WebSocket operations stuck after the socket closed; released", {{"ws", id_}});
  Finish();
  ws_.reset();
  writing_ = false;  // a write waiting in Beast went with the stream: its message is released here
  DiscardQueue();
}

void WebSocketSession::Finish() {
  closing_ = true;
  if (!opened_.load() || finished_.exchange(true)) return;
  state_->metrics.ws_open.fetch_sub(1, std::memory_order_relaxed);
  if (state_->ws.close) {
    try {
      state_->ws.close(id_);
    } catch (const std::exception& e) {
      log::Write(log::Level::kError, "WebSocket close handler failed", {{"error", e.what()}});
    }
  }
}

void WebSocketSession::Fail(beast::error_code ec, const char* what) {
  if (ec == asio::error::operation_aborted || ec == websocket::error::closed || ec == asio::error::eof ||
      ec == asio::error::connection_reset || ec == asio::error::broken_pipe || ec == beast::error::timeout ||
      ec == websocket::error::message_too_big || ec == asio::error::bad_descriptor ||
      ec == asio::error::not_connected) {
    return;
  }
  log::Write(log::Level::kWarn, "WebSocket error", {{"during", what}, {"error", ec.message()}});
}

}  // namespace notereach::server::net
