// libFuzzer harness: what a stream client sends over /api/v1/sessions/{id}/stream of a real lab
// server (net/websocket_session.cc and the application's handler, app/stream_hub.cc).
//
// The first input byte picks the mode, the rest (its substitution tokens @SID@, @TOK@, … replaced, fuzz_server.h) is split
// at "\n--\n" into at most kMaxMessages text messages:
//   mode 0  messages on one long-lived connection opened with ?token= (authenticated, so its
//           commands are handled: ping, unknown types, malformed JSON);
//   mode 1  messages on a fresh connection without a token (the first must be auth);
//   mode 2  the rest sent verbatim as raw WebSocket frames after a fresh upgrade (the frame
//           parser: masking, lengths, control frames, fragmentation, UTF-8, close codes).
// After the messages the harness sends a ping control frame with a fresh payload and reads until
// its pong (every message before it has then been handled) or until the server closes.
//
// Refusals are WebSocket behaviour (an error message, a close with 1003/1007/1008/1009/...), not
// exceptions. Crashes are sanitizer reports, aborts and these checks: the upgrade succeeds; the
// server answers (or closes) within kReplyTimeoutS; no reply contains the secret file.

#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>

#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_server.h"

namespace {

using namespace notereach::fuzz;

constexpr std::size_t kMaxMessages = 8;
constexpr std::string_view kSeparator = "\n--\n";

[[noreturn]] void Fail(const std::string& what, std::string_view input) {
  std::fprintf(stderr, "fuzz_ws: %s\n--- input (%zu bytes):\n%.*s\n", what.c_str(), input.size(),
               static_cast<int>(std::min<std::size_t>(input.size(), 2000)), input.data());
  std::abort();
}

/// A client frame: FIN, the opcode, masked with the all-zero key (valid, and keeps the payload
/// readable in crash reports).
std::string Frame(std::uint8_t opcode, std::string_view payload) {
  std::string f;
  f.push_back(static_cast<char>(0x80 | opcode));
  if (payload.size() < 126) {
    f.push_back(static_cast<char>(0x80 | payload.size()));
  } else if (payload.size() < 65536) {
    f.push_back(static_cast<char>(0x80 | 126));
    f.push_back(static_cast<char>(payload.size() >> 8));
    f.push_back(static_cast<char>(payload.size() & 0xFF));
  } else {
    f.push_back(static_cast<char>(0x80 | 127));
    for (int i = 7; i >= 0; --i) f.push_back(static_cast<char>((payload.size() >> (8 * i)) & 0xFF));
  }
  f.append(4, '\0');
  f.append(payload);
  return f;
}

/// A connection's receive side: server frames (never masked) parsed from the byte stream.
class Reader {
 public:
  explicit Reader(int fd) : fd_(fd) {}

  struct Result {
    bool ok = false;         // a frame arrived
    bool timed_out = false;  // else: closed or reset
    std::uint8_t opcode = 0;
    std::string payload;
  };

  Result Next() {
    Result r;
    for (;;) {
      if (Parse(r)) return r;
      char chunk[16384];
      const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
      if (n > 0) {
        buffer_.append(chunk, static_cast<std::size_t>(n));
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      r.timed_out = n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK);
      return r;
    }
  }

  /// The bytes after the HTTP upgrade response; false if the server refused (or said nothing:
  /// errno is then 0 for a close, else recv()'s).
  bool ReadUpgrade(std::string* response) {
    for (;;) {
      const auto end = buffer_.find("\r\n\r\n");
      if (end != std::string::npos) {
        *response = buffer_.substr(0, end + 4);
        buffer_.erase(0, end + 4);
        return response->rfind("HTTP/1.1 101", 0) == 0;
      }
      char chunk[4096];
      const ssize_t n = ::recv(fd_, chunk, sizeof chunk, 0);
      if (n < 0 && errno == EINTR) continue;  // libFuzzer's SIGALRM (fuzz_server.cc, Connect)
      if (n <= 0) {
        if (n == 0) errno = 0;
        *response = buffer_;
        return false;
      }
      buffer_.append(chunk, static_cast<std::size_t>(n));
    }
  }

  std::string_view seen() const { return buffer_; }

 private:
  bool Parse(Result& r) {
    if (buffer_.size() < 2) return false;
    const auto b = [&](std::size_t i) { return static_cast<std::uint8_t>(buffer_[i]); };
    std::size_t header = 2;
    std::uint64_t length = b(1) & 0x7F;
    if (length == 126) {
      if (buffer_.size() < 4) return false;
      length = (std::uint64_t{b(2)} << 8) | b(3);
      header = 4;
    } else if (length == 127) {
      if (buffer_.size() < 10) return false;
      length = 0;
      for (std::size_t i = 2; i < 10; ++i) length = (length << 8) | b(i);
      header = 10;
    }
    if ((b(1) & 0x80) != 0) Fail("the server sent a masked frame", "");
    if (length > (std::uint64_t{64} << 20)) Fail("the server sent a frame of " + std::to_string(length) + " bytes", "");
    if (buffer_.size() < header + length) return false;
    r.ok = true;
    r.opcode = b(0) & 0x0F;
    r.payload = buffer_.substr(header, static_cast<std::size_t>(length));
    buffer_.erase(0, header + static_cast<std::size_t>(length));
    return true;
  }

  int fd_;
  std::string buffer_;
};

struct Connection {
  int fd = -1;
  std::unique_ptr<Reader> reader;
  ~Connection() {
    if (fd >= 0) ::close(fd);
  }
};

/// Connects and upgrades; aborts if the server refuses a well-formed upgrade.
std::unique_ptr<Connection> Open(bool with_token) {
  const FuzzLab& lab = Lab();
  auto c = std::make_unique<Connection>();
  c->fd = Connect();
  if (c->fd < 0) Fail("cannot connect (server gone?): " + Diagnose(), "");
  c->reader = std::make_unique<Reader>(c->fd);
  std::string target = "/api/v1/sessions/" + lab.session_id + "/stream";
  if (with_token) target += "?token=" + lab.token;
  const std::string upgrade = "GET " + target +
                              " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(lab.port) +
                              "\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
                              "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";
  std::string response;
  if (!SendAll(c->fd, upgrade)) Fail("cannot send the WebSocket upgrade: " + std::string(std::strerror(errno)), "");
  if (!c->reader->ReadUpgrade(&response)) {
    const int read_errno = errno;
    const char* how = !response.empty()                                  ? "answered"
                      : read_errno == EAGAIN || read_errno == EWOULDBLOCK ? "timed out"
                      : read_errno == 0                                   ? "closed"
                                                                          : "recv failed";
    Fail("WebSocket upgrade refused (" + std::string(how) + ", errno " + std::to_string(read_errno) + " " +
             std::strerror(read_errno) + "): " + Diagnose() + "\n" + response,
         "");
  }
  return c;
}

/// Sends a ping with a fresh payload and reads until its pong. False if the server closed the
/// connection first (a refusal: the connection is finished). Aborts on a timeout.
bool Sync(Connection& c, std::string_view input) {
  static std::uint64_t counter = 0;
  const std::string payload = "fuzz-sync-" + std::to_string(++counter);
  if (!SendAll(c.fd, Frame(0x9, payload))) return false;
  for (;;) {
    const Reader::Result r = c.reader->Next();
    if (r.timed_out) Fail("no pong and no close within the timeout", input);
    if (!r.ok) return false;
    CheckNoSecret(r.payload, input);
    if (r.opcode == 0x8) return false;  // close
    if (r.opcode == 0x9 && !SendAll(c.fd, Frame(0xA, r.payload))) return false;  // keep-alive ping
    if (r.opcode == 0xA && r.payload == payload) return true;
  }
}

std::vector<std::string_view> Split(std::string_view rest) {
  std::vector<std::string_view> parts;
  while (parts.size() + 1 < kMaxMessages) {
    const std::size_t at = rest.find(kSeparator);
    if (at == std::string_view::npos) break;
    parts.push_back(rest.substr(0, at));
    rest.remove_prefix(at + kSeparator.size());
  }
  parts.push_back(rest);
  return parts;
}

std::unique_ptr<Connection> persistent;

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  Lab();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  MaybePrintStats();
  const int mode = data[0] % 3;
  const std::string input = Substitute(std::string_view(reinterpret_cast<const char*>(data) + 1, size - 1));
  if (mode == 2) {
    auto c = Open(/*with_token=*/(data[0] & 0x80) != 0);
    SendAll(c->fd, input);
    ::shutdown(c->fd, SHUT_WR);
    // Until the server's close frame (a refusal) or its end of the connection (after our EOF).
    for (;;) {
      const Reader::Result r = c->reader->Next();
      if (r.timed_out) Fail("no close within the timeout after raw frames", input);
      if (!r.ok || r.opcode == 0x8) break;
      CheckNoSecret(r.payload, input);
    }
    return 0;
  }
  std::unique_ptr<Connection> fresh;
  Connection* c = nullptr;
  if (mode == 0) {
    if (!persistent) persistent = Open(/*with_token=*/true);
    c = persistent.get();
  } else {
    fresh = Open(/*with_token=*/false);
    c = fresh.get();
  }
  bool open = true;
  for (const std::string_view message : Split(input)) {
    if (!SendAll(c->fd, Frame(0x1, message))) {
      open = false;
      break;
    }
  }
  if (open) open = Sync(*c, input);
  if (!open && mode == 0) persistent.reset();  // closed by the server: reconnect next time
  return 0;
}
