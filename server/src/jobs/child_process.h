#pragma once
// A child process with its stderr on a pipe (private to the job runner). Linux only: the child
// gets PR_SET_PDEATHSIG(SIGKILL), so it dies with the thread that started it (the runner keeps
// that thread alive until the child is reaped) or with the server.

#include <sys/types.h>

#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace notereach::server::jobs {

class ChildProcess {
 public:
  /// Starts argv[0] (a path, no PATH search) with `argv`, the server's environment plus `env`
  /// (overriding variables of the same name), stdin on /dev/null, stdout on /dev/null or, with
  /// capture_stdout, into a pipe of its own (stdout_fd()), stderr into a pipe (stderr_fd()), in its own process group, with default signal dispositions and an empty
  /// signal mask. No descriptor of the server other than these three reaches the child. Throws
  /// std::runtime_error naming argv[0] and the reason if it cannot be started (fork failed, exec
  /// failed: missing file, not executable, ...).
  static ChildProcess Spawn(const std::vector<std::string>& argv,
                            const std::vector<std::pair<std::string, std::string>>& env,
                            bool capture_stdout = false);

  ChildProcess(ChildProcess&& other) noexcept;
  ChildProcess& operator=(ChildProcess&&) = delete;
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;
  /// Kills (SIGKILL) and reaps the child if it was not reaped yet; closes the pipe.
  ~ChildProcess();

  pid_t pid() const { return pid_; }
  /// The read end of the child's stderr (−1 once closed).
  int stderr_fd() const { return stderr_fd_; }
  void CloseStderr();
  /// The read end of the child's stdout with capture_stdout (−1 without it, or once closed).
  int stdout_fd() const { return stdout_fd_; }
  void CloseStdout();
  /// Sends `signal` to the child's process group (the child and anything it started) unless the
  /// child has been reaped (so never to a reused pid).
  void Signal(int signal);
  /// The raw wait status once the child has exited (reaping it), nullopt while it runs.
  std::optional<int> TryWait();

 private:
  ChildProcess(pid_t pid, int stderr_fd) : pid_(pid), stderr_fd_(stderr_fd) {}
  pid_t pid_ = -1;
  int stderr_fd_ = -1;
  int stdout_fd_ = -1;
  bool reaped_ = false;
  int status_ = 0;
};

/// "exit status 2", "killed by signal 9 (Killed)".
std::string DescribeWaitStatus(int status);

}  // namespace notereach::server::jobs
