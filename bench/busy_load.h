// `--load K` of the benchmarks: K competing single-threaded busy loops, each a forked child process
// spinning on integer work (what "another CPU-bound program" looks like to the scheduler). Started by
// the constructor, killed (by pid) and reaped by the destructor; a child also dies with its parent
// (PR_SET_PDEATHSIG), so no loop outlives the bench even when it crashes.
#pragma once
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

namespace genudc::bench {

class BusyLoad {
 public:
  explicit BusyLoad(int k) {
    for (int i = 0; i < k; ++i) {
      const pid_t parent = getpid();
      const pid_t pid = fork();
      if (pid < 0) {
        stop();
        throw std::runtime_error(std::string("--load: fork failed: ") + std::strerror(errno));
      }
      if (pid == 0) spin(parent);  // never returns
      pids_.push_back(pid);
    }
    if (k > 0) usleep(20000);  // let the scheduler see the loops before the first timing
  }
  ~BusyLoad() { stop(); }
  BusyLoad(const BusyLoad&) = delete;
  BusyLoad& operator=(const BusyLoad&) = delete;

 private:
  [[noreturn]] static void spin(pid_t parent) {
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (getppid() != parent) _exit(0);  // the parent died between fork and prctl
    volatile unsigned long x = 1;
    for (;;) x = x * 6364136223846793005ul + 1442695040888963407ul;
  }
  void stop() {
    for (pid_t pid : pids_) kill(pid, SIGKILL);
    for (pid_t pid : pids_) waitpid(pid, nullptr, 0);
    pids_.clear();
  }
  std::vector<pid_t> pids_;
};

}  // namespace genudc::bench
