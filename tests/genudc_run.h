// Runs the real `genudc` binary (GENUDC_BINARY) for the fault-injection tests (test_faults*.cpp):
// with a file-size limit, as an unprivileged user, with its stdout on a file, /dev/full or a closed
// pipe, or SIGKILLed when a condition holds. Plus the checks on what a run leaves on disk.
#pragma once
#include <catch2/catch.hpp>
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "tensor/fileio.h"

namespace genudc_run {

struct Run {
  int exit_code = -1;   // when it exited
  bool killed = false;  // we sent SIGKILL
  std::string err;      // its stderr
};

// Where the child's stdout goes: this file (created), or a pipe whose reading end is closed.
constexpr const char* kClosedPipe = "<closed pipe>";

struct RunOptions {
  rlim_t fsize_limit = RLIM_INFINITY;
  bool drop_root = false;                  // as root, become nobody so permissions apply
  std::function<bool()> kill_when;         // polled every 2 ms; true -> SIGKILL
  double kill_after_ms = -1;               // then wait this long before the kill
  std::string stdout_to = "/dev/null";     // a path, or kClosedPipe
};

// The child's side of run_genudc: redirections, limits, exec. Never returns.
[[noreturn]] inline void exec_child(const std::vector<std::string>& args, const RunOptions& o, int err_fd, int out_fd) {
  if (out_fd < 0) out_fd = ::open(o.stdout_to.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (out_fd < 0) _exit(126);
  ::dup2(err_fd, 2);
  ::dup2(out_fd, 1);
  if (o.fsize_limit != RLIM_INFINITY) {
    const rlimit lim{o.fsize_limit, o.fsize_limit};
    ::setrlimit(RLIMIT_FSIZE, &lim);
  }
  if (o.drop_root && ::geteuid() == 0 && (::setgid(65534) != 0 || ::setuid(65534) != 0)) _exit(125);
  std::vector<char*> argv{const_cast<char*>(GENUDC_BINARY)};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  ::setenv("OMP_NUM_THREADS", "1", 1);
  ::execv(GENUDC_BINARY, argv.data());
  _exit(127);
}

// A started genudc: its pid and the reading end of its stderr pipe.
struct Child {
  pid_t pid = -1;
  int err_fd = -1;
};

// Starts GENUDC_BINARY with `args`, stderr on a pipe (a pipe is not subject to the child's
// RLIMIT_FSIZE, a file would be).
inline Child start_genudc(const std::vector<std::string>& args, const RunOptions& o = {}) {
  int fds[2], out[2] = {-1, -1};
  REQUIRE(::pipe2(fds, O_CLOEXEC) == 0);
  if (o.stdout_to == kClosedPipe) REQUIRE(::pipe2(out, O_CLOEXEC) == 0);
  const pid_t pid = fork();
  REQUIRE(pid >= 0);
  if (pid == 0) exec_child(args, o, fds[1], out[1]);
  ::close(fds[1]);
  if (out[0] >= 0) {  // no reader left once the child has exec'd (its copy is close-on-exec)
    ::close(out[0]);
    ::close(out[1]);
  }
  ::fcntl(fds[0], F_SETFL, O_NONBLOCK);
  return {pid, fds[0]};
}

// Waits for `c` (at most 60 s), collecting its stderr; SIGKILLs it when o.kill_when() holds. A death
// by a signal we did not send fails the test.
inline Run wait_genudc(const Child& c, const RunOptions& o = {}) {
  Run r;
  auto drain = [&] {
    char buf[4096];
    ssize_t n;
    while ((n = ::read(c.err_fd, buf, sizeof buf)) > 0) r.err.append(buf, size_t(n));
  };
  int status = 0;
  const auto t0 = std::chrono::steady_clock::now();
  while (::waitpid(c.pid, &status, WNOHANG) == 0) {
    drain();
    if (o.kill_when && o.kill_when()) {
      std::this_thread::sleep_for(std::chrono::microseconds(int64_t(o.kill_after_ms * 1000)));
      ::kill(c.pid, SIGKILL);
      r.killed = true;
      ::waitpid(c.pid, &status, 0);
      break;
    }
    REQUIRE(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60));
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  drain();
  ::close(c.err_fd);
  if (WIFEXITED(status)) r.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status) && !r.killed) FAIL("genudc died of signal " << WTERMSIG(status));
  return r;
}

inline Run run_genudc(const std::vector<std::string>& args, const RunOptions& o = {}) {
  return wait_genudc(start_genudc(args, o), o);
}

inline size_t lines(const std::string& s) { return size_t(std::count(s.begin(), s.end(), '\n')); }

// File names in `dir` (recursive, relative), sorted.
inline std::vector<std::string> listing(const std::filesystem::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    out.push_back(std::filesystem::relative(e.path(), dir).string());
  std::sort(out.begin(), out.end());
  return out;
}

// No file in `dir` is a visible temporary (hidden ".NAME.tmp-PID-X" ones of a SIGKILLed write may remain).
inline void require_no_visible_temporary(const std::filesystem::path& dir) {
  for (const std::string& name : listing(dir)) {
    INFO(name);
    const std::string base = std::filesystem::path(name).filename().string();
    if (base[0] != '.') {
      REQUIRE(!genudc::is_temporary_file_name(base));
      REQUIRE(base.find("tmp") == std::string::npos);
    }
  }
}

inline std::string tetra_obj() {
  return "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
}

}  // namespace genudc_run
