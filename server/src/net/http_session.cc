#include "net/http_session.h"

#include "log/log.h"
#include "net/websocket_session.h"

namespace notereach::server::net {
namespace {

constexpr std::size_t kFirstReadBytes = 4096;          // first read of each request (waits for its first byte)
constexpr std::size_t kDrainChunkBytes = 16 * 1024;    // lingering close: discard unread input in these
constexpr std::size_t kMaxDrainBytes = 1 << 20;        // ... but no more than this
constexpr std::string_view kServerName = "notereach";
constexpr std::string_view kContentSecurityPolicy =
    "default-src 'self'; connect-src 'self' ws: wss:; img-src 'self' data: blob:; media-src 'self' blob:; "
    "frame-ancestors 'self'";

bool IEquals(std::string_view a, std::string_view b) { return beast::iequals(a, b); }

/// Header names and values from handlers must not be able to split the response.
std::string Clean(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    if (c != '\r' && c != '\n' && c != '\0') out.push_back(c);
  }
  return out;
}

bool IsMutating(http::verb verb) {
  return verb == http::verb::post || verb == http::verb::put || verb == http::verb::patch ||
         verb == http::verb::delete_;
}

}  // namespace

HttpSession::HttpSession(tcp::socket&& socket, std::shared_ptr<ServerState> state, ConnectionSlot slot)
    : state_(std::move(state)), slot_(std::move(slot)), executor_(socket.get_executor()), stream_(std::move(socket)) {
  beast::error_code ec;
  const tcp::endpoint remote = stream_.socket().remote_endpoint(ec);
  if (!ec) remote_address_ = remote.address().to_string();
  stream_.socket().set_option(tcp::no_delay(true), ec);
}

HttpSession::~HttpSession() {
  if (registry_key_ != 0) state_->Unregister(registry_key_);
}

void HttpSession::Run() {
  registry_key_ = state_->Register(weak_from_this());
  asio::dispatch(executor_, beast::bind_front_handler(&HttpSession::DoWaitForRequest, shared_from_this()));
}

void HttpSession::Shutdown() {
  asio::post(executor_, [self = shared_from_this()] {
    self->stopping_ = true;
    if (self->handed_off_ || !self->reading_) return;  // a response in flight ends the connection after it
    beast::error_code ec;
    self->stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    self->stream_.close();
  });
}

void HttpSession::DoWaitForRequest() {
  if (stopping_ || state_->stopping.load()) return DoLingeringClose();
  if (buffer_.size() > 0) return DoRead();  // a pipelined request is already here
  // Until the first byte of a request: the keep-alive idle limit, or for a new connection the
  // short first-byte limit (idle connections opened to exhaust the caps are freed soon).
  const Limits& limits = state_->options.limits;
  stream_.expires_after(first_request_ ? limits.first_byte_timeout : limits.idle_timeout);
  reading_ = true;
  stream_.async_read_some(buffer_.prepare(kFirstReadBytes),
                          beast::bind_front_handler(&HttpSession::OnWaitForRequest, shared_from_this()));
}

void HttpSession::OnWaitForRequest(beast::error_code ec, std::size_t bytes) {
  reading_ = false;
  buffer_.commit(bytes);
  if (ec == beast::error::timeout) {
    state_->metrics.timeouts.fetch_add(1, std::memory_order_relaxed);
    return;  // the stream has closed the socket
  }
  if (ec == asio::error::eof) {
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    return;
  }
  if (ec) return Fail(ec, "read");
  if (stopping_) return DoLingeringClose();
  DoRead();
}

void HttpSession::DoRead() {
  const Limits& limits = state_->options.limits;
  parser_.emplace();
  parser_->body_limit(static_cast<std::uint64_t>(limits.max_body_bytes));
  header_bytes_ = 0;
  // From here the whole request must arrive within read_timeout (a slow drip is cut off).
  stream_.expires_after(limits.read_timeout);
  reading_ = true;
  DoReadHeader();
}

void HttpSession::DoReadHeader() {
  // The header is parsed here rather than by http::async_read: Beast 1.74 applies header_limit
  // to each parse call, not to the whole header, so the budget left is handed to every call.
  const std::size_t max = state_->options.limits.max_header_bytes;
  while (buffer_.size() > 0) {
    if (header_bytes_ >= max) return OnRead(http::error::header_limit, 0);
    parser_->header_limit(static_cast<std::uint32_t>(std::min<std::size_t>(max - header_bytes_, UINT32_MAX)));
    beast::error_code ec;
    const std::size_t used = parser_->put(buffer_.data(), ec);  // not eager: stops after the header
    buffer_.consume(used);
    header_bytes_ += used;
    if (ec == http::error::need_more) break;
    if (ec) return OnRead(ec, 0);
    if (parser_->is_done()) return OnRead({}, 0);
    if (parser_->is_header_done()) {
      // The body, under body_limit.
      return http::async_read(stream_, buffer_, *parser_,
                              beast::bind_front_handler(&HttpSession::OnRead, shared_from_this()));
    }
  }
  stream_.async_read_some(buffer_.prepare(kFirstReadBytes),
                          beast::bind_front_handler(&HttpSession::OnReadHeader, shared_from_this()));
}

void HttpSession::OnReadHeader(beast::error_code ec, std::size_t bytes) {
  buffer_.commit(bytes);
  if (ec == asio::error::eof) {
    ec = header_bytes_ == 0 && buffer_.size() == 0 ? http::error::end_of_stream : http::error::partial_message;
  }
  if (ec) return OnRead(ec, 0);
  DoReadHeader();
}

void HttpSession::OnRead(beast::error_code ec, std::size_t /*bytes*/) {
  reading_ = false;
  first_request_ = false;
  request_started_ = Clock::now();
  route_index_ = -1;
  if (ec == http::error::end_of_stream || ec == http::error::partial_message) {
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    return;
  }
  if (ec == beast::error::timeout) {
    state_->metrics.timeouts.fetch_add(1, std::memory_order_relaxed);
    return;
  }
  if (ec == http::error::body_limit) {
    return DoWrite(Problem(413, "Content Too Large",
                           "request body exceeds " + std::to_string(state_->options.limits.max_body_bytes) + " bytes"),
                   false, true);
  }
  if (ec == http::error::header_limit || ec == http::error::buffer_overflow) {
    return DoWrite(Problem(431, "Request Header Fields Too Large",
                           "request headers exceed " + std::to_string(state_->options.limits.max_header_bytes) +
                               " bytes"),
                   false, true);
  }
  if (ec && ec.category() == http::make_error_code(http::error::bad_method).category()) {
    return DoWrite(Problem(400, "Bad Request", std::string("malformed HTTP request: ") + ec.message()), false, true);
  }
  if (ec) return Fail(ec, "read");
  HandleRequest();
}

void HttpSession::HandleRequest() {
  http::request<http::string_body>& req = parser_->get();
  const bool head = req.method() == http::verb::head;
  const bool close = !req.keep_alive() || stopping_ || state_->stopping.load();
  if (req.version() != 11 && req.version() != 10) {
    return DoWrite(Problem(505, "HTTP Version Not Supported", "this server speaks HTTP/1.1"), head, true);
  }
  // RFC 9112 §3.2: an HTTP/1.1 request has exactly one Host (HTTP/1.0 may omit it).
  const std::size_t hosts = req.count(http::field::host);
  if (hosts > 1 || (hosts == 0 && req.version() == 11)) {
    return DoWrite(Problem(400, "Bad Request", "a request needs exactly one Host header"), head, true);
  }
  if (hosts == 1) {
    const std::optional<Authority> host = ParseAuthority(req[http::field::host]);
    if (!host) return DoWrite(Problem(400, "Bad Request", "malformed Host header"), head, true);
    if (!state_->hosts.HostAllowed(*host)) {
      state_->metrics.refused_host.fetch_add(1, std::memory_order_relaxed);
      return DoWrite(Problem(421, "Misdirected Request",
                             "this server does not answer for host '" + host->host.substr(0, 64) +
                                 "' (see --allowed-host and --public-url)"),
                     head, close);
    }
  }
  Request request;
  request.method = std::string(req.method_string());
  request.target = std::string(req.target());
  request.authorization = std::string(req[http::field::authorization]);
  request.content_type = std::string(req[http::field::content_type]);
  request.origin = std::string(req[http::field::origin]);
  request.host = std::string(req[http::field::host]);
  request.remote_address = remote_address_;
  request.body = std::move(req.body());
  if (!ParseTarget(request.target, request.path, request.query)) {
    return DoWrite(Problem(400, "Bad Request", "malformed request target"), head, close);
  }
  if (websocket::is_upgrade(req)) return HandleUpgrade(std::move(request));

  const bool api = request.path == "/api" || request.path.rfind("/api/", 0) == 0;
  if (IsMutating(req.method()) && state_->options.browser_guards && api) {
    if (std::optional<Response> refusal = GuardMutation(request)) return DoWrite(std::move(*refusal), head, close);
  }
  if (IsMutating(req.method())) {
    if (const int retry_after_s = state_->limiter.Take(remote_address_); retry_after_s > 0) {
      state_->metrics.rate_limited.fetch_add(1, std::memory_order_relaxed);
      Response response = Problem(429, "Too Many Requests", "rate limit exceeded; retry later");
      response.headers.emplace_back("Retry-After", std::to_string(retry_after_s));
      return DoWrite(std::move(response), head, close);
    }
  }
  Response response;
  if (api) {
    response = state_->router.Handle(request, &route_index_);
  } else if (req.method() == http::verb::get || head) {
    response = state_->statics.Serve(request);
  } else {
    response = Problem(405, "Method Not Allowed", "static files are read with GET or HEAD");
    response.headers.emplace_back("Allow", "GET, HEAD");
  }
  DoWrite(std::move(response), head, close);
}

void HttpSession::HandleUpgrade(Request request) {
  const bool close = !parser_->get().keep_alive() || stopping_;
  if (!state_->hosts.OriginAllowed(request.origin, request.host)) {
    state_->metrics.refused_origin.fetch_add(1, std::memory_order_relaxed);
    return DoWrite(Problem(403, "Forbidden", "WebSocket origin not allowed"), false, close);
  }
  if (!state_->ws.accept) return DoWrite(Problem(404, "Not Found", "no WebSocket at " + request.path), false, close);
  std::optional<Response> refusal;
  try {
    refusal = state_->ws.accept(request);
  } catch (const HttpError& e) {
    refusal = Problem(e.status, e.title, e.what());
  } catch (const std::exception& e) {
    log::Write(log::Level::kError, "WebSocket accept handler failed", {{"error", e.what()}});
    refusal = Problem(500, "Internal Server Error", "the server failed to handle the request");
  }
  if (refusal) return DoWrite(std::move(*refusal), false, close);
  if (stopping_ || state_->stopping.load()) {
    return DoWrite(Problem(503, "Service Unavailable", "the server is shutting down"), false, true);
  }
  state_->metrics.CountRequest(101, -1, Clock::now() - request_started_);
  handed_off_ = true;
  const std::uint64_t id = state_->next_ws_id.fetch_add(1, std::memory_order_relaxed);
  std::make_shared<WebSocketSession>(std::move(stream_), state_, std::move(slot_), std::move(request), id)
      ->Run(parser_->release());
}

std::optional<Response> HttpSession::GuardMutation(const Request& request) {
  if (!state_->hosts.OriginAllowed(request.origin, request.host)) {
    state_->metrics.refused_origin.fetch_add(1, std::memory_order_relaxed);
    return Problem(403, "Forbidden", "cross-site request refused: origin not allowed");
  }
  // After 404/405, before the handler: a form can POST with an empty body and a form type, which
  // must not count as "{}". PUT, PATCH and DELETE cannot come from a form (a cross-site fetch
  // needs a CORS preflight, never granted here), so they need the type only with a body.
  const bool needs_json = request.method == "POST" || !request.body.empty() || !request.content_type.empty();
  if (needs_json && !IsJsonMediaType(request.content_type) && state_->router.Routes(request)) {
    return Problem(415, "Unsupported Media Type", "send Content-Type: application/json (also with an empty body)");
  }
  return std::nullopt;
}

void HttpSession::DoWrite(Response response, bool head, bool close) {
  // Logged (at debug) if the level says so now, before the client can see the response.
  log_request_ = log::Enabled(log::Level::kDebug);
  if (log_request_) {
    log_method_.clear();
    log_target_.clear();
    if (parser_) {  // the request line is parsed first: known even when the header was refused
      log_method_ = std::string(parser_->get().method_string());
      log_target_ = std::string(parser_->get().target());
    }
  }
  int status = response.status;
  if (status < 100 || status > 599) status = 500;
  status_ = status;
  const bool no_body = status < 200 || status == 204 || status == 304;
  response_ = {};
  response_.version(11);
  response_.result(static_cast<unsigned>(status));
  response_.set(http::field::server, kServerName);
  if (!no_body) response_.set(http::field::content_type, Clean(response.content_type));
  response_.set("X-Content-Type-Options", "nosniff");
  response_.set("Content-Security-Policy", kContentSecurityPolicy);
  response_.set("Referrer-Policy", "no-referrer");
  response_.set(http::field::x_frame_options, "SAMEORIGIN");  // the experiments page frames its reports
  bool has_cache_control = false;
  for (const auto& [name, value] : response.headers) {
    if (IEquals(name, "Cache-Control")) has_cache_control = true;
  }
  if (!has_cache_control) response_.set(http::field::cache_control, "no-store");
  for (const auto& [name, value] : response.headers) {
    const std::string clean_name = Clean(name);
    if (!clean_name.empty()) response_.set(clean_name, Clean(value));  // a handler's header replaces a default
  }
  if (!no_body) response_.body() = std::move(response.body);
  response_.keep_alive(!close);
  response_.prepare_payload();
  if (head) response_.body().clear();  // Content-Length stays that of the GET
  writing_ = true;
  stream_.expires_after(state_->options.limits.write_timeout);
  http::async_write(stream_, response_, beast::bind_front_handler(&HttpSession::OnWrite, shared_from_this(), close));
}

void HttpSession::OnWrite(bool close, beast::error_code ec, std::size_t /*bytes*/) {
  writing_ = false;
  const Clock::duration latency = Clock::now() - request_started_;
  state_->metrics.CountRequest(status_, route_index_, latency);
  if (log_request_) {
    log_request_ = false;
    log::Write(log::Level::kDebug, "request",
               {{"method", log_method_}, {"target", log_target_}, {"status", status_}, {"remote", remote_address_},
                {"ms", std::chrono::duration<double, std::milli>(latency).count()}, {"error", ec ? ec.message() : ""}});
    log_method_.clear();
    log_target_.clear();
  }
  if (ec == beast::error::timeout) state_->metrics.timeouts.fetch_add(1, std::memory_order_relaxed);
  if (ec) return Fail(ec, "write");
  response_ = {};
  if (close || stopping_) return DoLingeringClose();
  DoWaitForRequest();
}

void HttpSession::DoLingeringClose() {
  // Send FIN, then discard what the client still sends for a moment: closing with unread input
  // would reset the connection and could destroy the reply before the client reads it.
  beast::error_code ec;
  stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
  if (ec) return;
  buffer_.clear();
  drained_bytes_ = 0;
  stream_.expires_after(state_->options.limits.linger_timeout);
  stream_.async_read_some(buffer_.prepare(kDrainChunkBytes),
                          beast::bind_front_handler(&HttpSession::OnDrain, shared_from_this()));
}

void HttpSession::OnDrain(beast::error_code ec, std::size_t bytes) {
  drained_bytes_ += bytes;
  if (ec || drained_bytes_ > kMaxDrainBytes) return;  // EOF, timeout or enough: the destructor closes
  stream_.async_read_some(buffer_.prepare(kDrainChunkBytes),
                          beast::bind_front_handler(&HttpSession::OnDrain, shared_from_this()));
}

void HttpSession::Fail(beast::error_code ec, const char* what) {
  if (ec == asio::error::operation_aborted || ec == asio::error::eof || ec == asio::error::connection_reset ||
      ec == asio::error::broken_pipe || ec == asio::error::not_connected || ec == beast::error::timeout) {
    return;
  }
  log::Write(log::Level::kWarn, "HTTP error", {{"during", what}, {"error", ec.message()}});
}

}  // namespace notereach::server::net
