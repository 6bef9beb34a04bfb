#include "jobs/child_process.h"

#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <climits>
#include <cstring>
#include <stdexcept>

extern char** environ;

namespace notereach::server::jobs {
namespace {

#ifndef CLOSE_RANGE_CLOEXEC
#define CLOSE_RANGE_CLOEXEC (1U << 2)
#endif

// Exit code of a child whose exec failed (like a shell's "command not found").
constexpr int kExecFailedExit = 127;
// Signals whose disposition the child resets (an ignored signal stays ignored across exec).
constexpr int kResetSignals[] = {SIGPIPE, SIGTERM, SIGINT,  SIGHUP,
                                 SIGQUIT, SIGCHLD, SIGUSR1, SIGUSR2};

void CloseFd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

std::string Errno(int err) { return std::strerror(err); }

// In the child, between fork and exec: async-signal-safe calls only (no allocation, no locks).
[[noreturn]] void ExecChild(char* const* argv, char* const* envp, pid_t parent, int null_fd,
                            int out_fd, int err_fd, int report_fd, long max_fd) {
  ::prctl(PR_SET_PDEATHSIG, SIGKILL);
  if (::getppid() != parent) ::_exit(kExecFailedExit);  // the server died before prctl took effect
  ::setpgid(0, 0);
  sigset_t none;
  sigemptyset(&none);
  ::sigprocmask(SIG_SETMASK, &none, nullptr);
  struct sigaction dfl {};
  dfl.sa_handler = SIG_DFL;
  sigemptyset(&dfl.sa_mask);
  for (int s : kResetSignals) ::sigaction(s, &dfl, nullptr);
  int err = 0;
  if (::dup2(null_fd, STDIN_FILENO) < 0 || ::dup2(out_fd, STDOUT_FILENO) < 0 ||
      ::dup2(err_fd, STDERR_FILENO) < 0) {
    err = errno;
  } else {
    // Descriptors another thread opened without O_CLOEXEC must not reach the experiment; marking
    // them close-on-exec (rather than closing) keeps report_fd open until exec succeeds.
    if (::syscall(SYS_close_range, 3u, ~0u, CLOSE_RANGE_CLOEXEC) != 0) {
      for (long fd = 3; fd < max_fd; ++fd) ::fcntl(static_cast<int>(fd), F_SETFD, FD_CLOEXEC);
    }
    ::execve(argv[0], argv, envp);
    err = errno;
  }
  while (::write(report_fd, &err, sizeof err) < 0 && errno == EINTR) {
  }
  ::_exit(kExecFailedExit);
}

}  // namespace

ChildProcess ChildProcess::Spawn(const std::vector<std::string>& argv,
                                 const std::vector<std::pair<std::string, std::string>>& env,
                                 bool capture_stdout) {
  if (argv.empty()) throw std::invalid_argument("ChildProcess::Spawn: empty argv");
  const std::string& path = argv[0];
  // Everything the child needs is allocated here, before fork.
  std::vector<std::string> env_strings;
  for (char** e = environ; e != nullptr && *e != nullptr; ++e) {
    const std::string entry = *e;
    bool overridden = false;
    for (const auto& [key, value] : env) overridden = overridden || entry.rfind(key + "=", 0) == 0;
    if (!overridden) env_strings.push_back(entry);
  }
  for (const auto& [key, value] : env) env_strings.push_back(key + "=" + value);
  std::vector<char*> argv_ptrs, env_ptrs;
  for (const std::string& a : argv) argv_ptrs.push_back(const_cast<char*>(a.c_str()));
  argv_ptrs.push_back(nullptr);
  for (std::string& e : env_strings) env_ptrs.push_back(e.data());
  env_ptrs.push_back(nullptr);
  long max_fd = ::sysconf(_SC_OPEN_MAX);
  if (max_fd <= 0 || max_fd > INT_MAX) max_fd = 65536;

  int null_fd = ::open("/dev/null", O_RDWR | O_CLOEXEC);
  if (null_fd < 0) throw std::runtime_error("cannot open /dev/null: " + Errno(errno));
  int err_pipe[2] = {-1, -1}, report_pipe[2] = {-1, -1}, out_pipe[2] = {-1, -1};
  if (::pipe2(err_pipe, O_CLOEXEC) != 0 || ::pipe2(report_pipe, O_CLOEXEC) != 0 ||
      (capture_stdout && ::pipe2(out_pipe, O_CLOEXEC) != 0)) {
    const int err = errno;
    CloseFd(null_fd);
    for (int* fd : {&err_pipe[0], &err_pipe[1], &report_pipe[0], &report_pipe[1], &out_pipe[0],
                    &out_pipe[1]})
      CloseFd(*fd);
    throw std::runtime_error("cannot create a pipe for " + path + ": " + Errno(err));
  }
  const pid_t parent = ::getpid();
  const pid_t pid = ::fork();
  if (pid == 0)
    ExecChild(argv_ptrs.data(), env_ptrs.data(), parent, null_fd,
              capture_stdout ? out_pipe[1] : null_fd, err_pipe[1], report_pipe[1], max_fd);
  const int fork_err = errno;
  CloseFd(null_fd);
  CloseFd(err_pipe[1]);
  CloseFd(report_pipe[1]);
  CloseFd(out_pipe[1]);
  if (pid < 0) {
    CloseFd(err_pipe[0]);
    CloseFd(report_pipe[0]);
    CloseFd(out_pipe[0]);
    throw std::runtime_error("cannot start " + path + ": fork failed: " + Errno(fork_err));
  }
  // EOF on the report pipe: exec succeeded (its write end was close-on-exec); else the errno.
  int exec_err = 0;
  ssize_t n;
  while ((n = ::read(report_pipe[0], &exec_err, sizeof exec_err)) < 0 && errno == EINTR) {
  }
  CloseFd(report_pipe[0]);
  ChildProcess child(pid, err_pipe[0]);
  child.stdout_fd_ = out_pipe[0];
  if (n > 0) {
    while (::waitpid(pid, &child.status_, 0) < 0 && errno == EINTR) {
    }
    child.reaped_ = true;
    throw std::runtime_error("cannot run " + path + ": " + Errno(exec_err));
  }
  return child;
}

ChildProcess::ChildProcess(ChildProcess&& other) noexcept
    : pid_(other.pid_),
      stderr_fd_(other.stderr_fd_),
      stdout_fd_(other.stdout_fd_),
      reaped_(other.reaped_),
      status_(other.status_) {
  other.pid_ = -1;
  other.stderr_fd_ = -1;
  other.stdout_fd_ = -1;
  other.reaped_ = true;
}

ChildProcess::~ChildProcess() {
  CloseStderr();
  CloseStdout();
  if (pid_ > 0 && !reaped_) {
    Signal(SIGKILL);
    while (::waitpid(pid_, &status_, 0) < 0 && errno == EINTR) {
    }
  }
}

void ChildProcess::CloseStderr() { CloseFd(stderr_fd_); }
void ChildProcess::CloseStdout() { CloseFd(stdout_fd_); }

void ChildProcess::Signal(int signal) {
  if (pid_ <= 0 || reaped_) return;
  // The child leads its own group (until reaped, its pid cannot name another group): whatever it
  // started gets the signal too. Before its setpgid ran, the group does not exist yet.
  if (::kill(-pid_, signal) != 0) ::kill(pid_, signal);
}

std::optional<int> ChildProcess::TryWait() {
  if (reaped_) return status_;
  int status = 0;
  pid_t r;
  while ((r = ::waitpid(pid_, &status, WNOHANG)) < 0 && errno == EINTR) {
  }
  if (r == 0) return std::nullopt;
  if (r < 0) {
    // ECHILD: someone set SIGCHLD to SIG_IGN, the kernel reaped it; report it as killed.
    status = SIGKILL;
  }
  reaped_ = true;
  status_ = status;
  return status_;
}

std::string DescribeWaitStatus(int status) {
  if (WIFEXITED(status)) return "exit status " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    const int s = WTERMSIG(status);
    const char* name = ::sigdescr_np(s);  // thread-safe, unlike strsignal
    return "killed by signal " + std::to_string(s) + (name ? std::string(" (") + name + ")" : "");
  }
  return "wait status " + std::to_string(status);
}

}  // namespace notereach::server::jobs
