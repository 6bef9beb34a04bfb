#pragma once
// The lab server the HTTP and WebSocket harnesses talk to: one real app::LabServer per fuzzing
// process (started on first use, never stopped: libFuzzer exits with it), on an ephemeral
// loopback port, over a sqlite database in a fresh temporary directory, with a web root (for the
// static-file path) and a secret file just outside it (no response may ever contain it).
//
// A session is created at start-up (with a demonstration, so the learning routes do real work);
// inputs name it with substitution tokens that the harnesses replace before sending:
//   @SID@ its id   @TOK@ its instructor token   @OBS@ its observer token   @ADM@ the admin token
//
// Plain POSIX sockets with receive/send timeouts: no call can hang the fuzzer.

#include <cstdint>
#include <string>
#include <string_view>

namespace notereach::fuzz {

/// Marker written into <tmp>/secret.txt, outside the web root: seeing it in a reply is a bug.
inline constexpr std::string_view kSecretMarker = "NOTEREACH-FUZZ-SECRET-7f3a";
/// How long a reply may take before the harness declares the server stuck (and aborts). Domain
/// work runs off the I/O threads (issue 14, item 2), but under ASan a loaded machine is slow.
inline constexpr int kReplyTimeoutS = 20;

struct FuzzLab {
  std::uint16_t port = 0;
  std::string session_id, token, observer_token, admin_token;
};

/// The server, started on first call. Aborts (with a message) if it cannot start.
FuzzLab& Lab();

/// `text` with the substitution tokens above replaced by their values.
std::string Substitute(std::string_view text);

/// Sessions the fuzz input created (found in `replies`) are deleted, and the start-up session is
/// re-created if an input deleted it, so that every input sees the same server state (close to
/// it: jobs and stored samples accumulate).
void Tidy(std::string_view input, std::string_view replies);

/// A connected TCP socket to the lab, with kReplyTimeoutS send/receive timeouts; -1 on failure
/// (errno is then connect()'s). A connect interrupted by a signal (libFuzzer's SIGALRM) is waited
/// for, not failed; so are the harnesses' reads and writes.
int Connect();
/// For a failure report: the last connect() errno, this process's open descriptors, the
/// loopback TCP sockets of the lab's port by state (server side and client side, from
/// /proc/net/tcp) and the server's connection gauges (GET /api/v1/metrics, if it answers).
std::string Diagnose();
/// Every kStatsEvery calls, prints one Diagnose() line to stderr (trends in a long run's log).
void MaybePrintStats();
/// Writes all of `bytes` (MSG_NOSIGNAL); false if the server closed or reset the connection.
bool SendAll(int fd, std::string_view bytes);
/// Reads until EOF, a reset, or the timeout. *timed_out says whether the timeout ended it.
std::string ReadToEnd(int fd, bool* timed_out);
/// Aborts with a message if `replies` contains the secret marker and `input` does not (libFuzzer
/// learns the marker from this very comparison and puts it in a path, which a 404 echoes).
void CheckNoSecret(std::string_view replies, std::string_view input);

/// One request on a fresh connection, for set-up; returns the whole raw response.
std::string Exchange(std::string_view raw_request);

}  // namespace notereach::fuzz
