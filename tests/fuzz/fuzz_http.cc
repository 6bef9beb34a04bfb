// libFuzzer harness: the HTTP request path of a real lab server. The input (its substitution tokens @SID@, @TOK@, …
// replaced, fuzz_server.h) is written as-is on a fresh loopback connection, which is then
// half-closed; the harness reads until the server closes. That runs the whole path of a request:
// Beast's parser under the header and body limits (net/http_session.cc), target parsing,
// router, the application's handlers (app/*_routes.cc: sessions, demonstrations, jobs,
// experiments, auth), the store, static files and the WebSocket upgrade check.
//
// Bad input is answered, not thrown: every documented refusal is an HTTP status (4xx, 5xx
// problem+json, or a closed connection). Crashes are sanitizer reports, aborts and these
// checks: the server answers (or closes) within kReplyTimeoutS; every reply starts with a
// status line; no reply ever contains the file outside the web root; and after a connection
// closed without a reply the server still answers GET /api/v1/health.

#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "fuzz_server.h"

namespace {

using namespace notereach::fuzz;

[[noreturn]] void Fail(const char* what, std::string_view input, std::string_view reply) {
  std::fprintf(stderr, "fuzz_http: %s\n--- input (%zu bytes):\n%.*s\n--- reply:\n%.*s\n", what, input.size(),
               static_cast<int>(std::min<std::size_t>(input.size(), 2000)), input.data(),
               static_cast<int>(std::min<std::size_t>(reply.size(), 2000)), reply.data());
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  Lab();  // start the server before the first input, outside the timed runs
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  MaybePrintStats();
  const std::string input = Substitute(std::string_view(reinterpret_cast<const char*>(data), size));
  const int fd = Connect();
  if (fd < 0) Fail(("cannot connect (server gone?): " + Diagnose()).c_str(), input, "");
  SendAll(fd, input);  // the server may close early (a 4xx before the whole body): not an error
  ::shutdown(fd, SHUT_WR);
  bool timed_out = false;
  const std::string reply = ReadToEnd(fd, &timed_out);
  ::close(fd);
  if (timed_out) Fail("no reply and no close within the timeout", input, reply);
  if (!reply.empty() && reply.rfind("HTTP/1.1 ", 0) != 0) Fail("reply does not start with a status line", input, reply);
  CheckNoSecret(reply, input);
  Tidy(input, reply);
  if (!reply.empty()) return 0;
  // Closed without a word (a partial request, or worse): still serving?
  const std::string health = Exchange("GET /api/v1/health HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n");
  if (health.rfind("HTTP/1.1 200", 0) != 0) Fail("GET /api/v1/health fails after this input", input, health);
  return 0;
}
