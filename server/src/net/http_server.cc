#include "net/http_server.h"

#include <condition_variable>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "log/log.h"
#include "net/beast.h"
#include "net/listener.h"
#include "net/server_state.h"

namespace notereach::server::net {

class HttpServer::Impl {
 public:
  Impl(ServerOptions options, Router router, WsHandlers ws)
      : threads_wanted_(std::max(1, options.threads)),
        ioc_(threads_wanted_),
        state_(std::make_shared<ServerState>(std::move(options), std::move(router), std::move(ws))) {}

  std::uint16_t Start() {
    std::lock_guard<std::mutex> lock(control_mutex_);
    if (started_) throw std::logic_error("HttpServer::Start called twice");
    const ServerOptions& options = state_->options;
    if (!state_->statics.error().empty()) throw std::runtime_error(state_->statics.error());
    beast::error_code ec;
    const asio::ip::address address = asio::ip::make_address(options.bind, ec);
    if (ec) throw std::runtime_error("bad bind address \"" + options.bind + "\": " + ec.message());
    listener_ = std::make_shared<Listener>(ioc_, tcp::endpoint(address, options.port), state_);
    listener_->Run();
    started_ = true;
    running_ = threads_wanted_;
    threads_.reserve(static_cast<std::size_t>(threads_wanted_));
    for (int i = 0; i < threads_wanted_; ++i) threads_.emplace_back([this] { RunThread(); });
    return listener_->port();
  }

  void Stop() {
    std::lock_guard<std::mutex> lock(control_mutex_);
    if (!started_ || stopped_) return;
    stopped_ = true;
    state_->stopping = true;
    listener_->Stop();
    for (const auto& session : state_->LiveSessions()) session->Shutdown();
    {
      std::unique_lock<std::mutex> wait_lock(threads_mutex_);
      if (!threads_done_.wait_for(wait_lock, state_->options.stop_timeout, [this] { return running_ == 0; })) {
        log::Write(log::Level::kWarn, "connections still open at the stop timeout; stopping",
                   {{"timeout_ms", state_->options.stop_timeout.count()}});
        ioc_.stop();
      }
    }
    for (std::thread& thread : threads_) thread.join();
    threads_.clear();
    // Anything still alive never finished; tell the application it is gone.
    for (const auto& session : state_->LiveSessions()) session->Abandon();
  }

  nlohmann::json Metrics() const { return state_->metrics.ToJson(); }

 private:
  void RunThread() {
    while (true) {
      try {
        ioc_.run();
        break;
      } catch (const std::exception& e) {
        log::Write(log::Level::kError, "I/O thread: a handler threw; serving on", {{"error", e.what()}});  // a handler threw; keep serving
      }
    }
    std::lock_guard<std::mutex> lock(threads_mutex_);
    --running_;
    threads_done_.notify_all();
  }

  const int threads_wanted_;
  asio::io_context ioc_;
  std::shared_ptr<ServerState> state_;
  std::shared_ptr<Listener> listener_;
  std::vector<std::thread> threads_;
  std::mutex control_mutex_;
  bool started_ = false;
  bool stopped_ = false;
  std::mutex threads_mutex_;
  std::condition_variable threads_done_;
  int running_ = 0;
};

HttpServer::HttpServer(ServerOptions options, Router router, WsHandlers ws)
    : impl_(std::make_unique<Impl>(std::move(options), std::move(router), std::move(ws))) {}

HttpServer::~HttpServer() { Stop(); }

std::uint16_t HttpServer::Start() { return impl_->Start(); }

void HttpServer::Stop() { impl_->Stop(); }

nlohmann::json HttpServer::Metrics() const { return impl_->Metrics(); }

}  // namespace notereach::server::net
