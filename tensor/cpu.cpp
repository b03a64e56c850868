#include "cpu.h"

#include <dirent.h>
#include <fcntl.h>
#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>

// libgomp's spin count, read at every wait. Hidden in libgomp.so, so resolved (non-null) only where
// libgomp is linked statically (third_party/deps.cmake); a weak reference, null otherwise.
extern "C" __attribute__((weak)) unsigned long long gomp_spin_count_var;

namespace genudc {

Isa best_isa() {
  static const Isa isa = [] {
    const char* force = std::getenv("GENUDC_ISA");
    if (force && std::strcmp(force, "avx2") == 0) return Isa::avx2;
    __builtin_cpu_init();
    const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                        __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl");
    return avx512 ? Isa::avx512 : Isa::avx2;
  }();
  return isa;
}

const char* isa_name(Isa isa) { return isa == Isa::avx512 ? "avx512" : "avx2"; }

long l1d_cache_bytes() {
  static const long bytes = [] {
    const long b = sysconf(_SC_LEVEL1_DCACHE_SIZE);
    return b >= 4096 ? b : 32768L;
  }();
  return bytes;
}

void reexec_with_default_wait_policy(char** argv) {
  if (std::getenv("OMP_WAIT_POLICY") || std::getenv("GOMP_SPINCOUNT")) return;
  setenv("GOMP_SPINCOUNT", kDefaultSpinCount, 1);
  setenv("GENUDC_SPIN_DEFAULT", "1", 1);
  execv("/proc/self/exe", argv);
  unsetenv("GOMP_SPINCOUNT");  // exec failed: run on with libgomp's default, the environment as it was
  unsetenv("GENUDC_SPIN_DEFAULT");
}

bool wait_policy_is_genudc_default() {
  const char* mark = std::getenv("GENUDC_SPIN_DEFAULT");
  return mark && std::strcmp(mark, "1") == 0;
}

unsigned long long SpinPolicy::update(long long now_ns, long long delay_ns) {
  if (last_ns_ >= 0) {
    const long long elapsed = now_ns - last_ns_;
    if (delay_ns * kSpinDelayShare > elapsed) {  // contended
      if (long_) backoff_ns_ = std::min(2 * backoff_ns_, kSpinBackoffMaxNs);  // the long count failed
      long_ = false;
      long_from_ns_ = now_ns + backoff_ns_;
    } else if (long_) {
      backoff_ns_ = kSpinBackoffMinNs;
    } else if (now_ns >= long_from_ns_) {
      long_ = true;
    }
  }
  last_ns_ = now_ns;
  return long_ ? kLongSpinCount : kShortSpinCount;
}

namespace {

long long steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// The run delay (schedstat's second field, ns) summed over the process's threads; -1 where /proc
// does not have it. ~30 us for 3 threads on the VM (0.15 % of a window).
long long process_run_delay_ns() {
  DIR* dir = opendir("/proc/self/task");
  if (!dir) return -1;
  long long sum = 0;
  bool any = false;
  while (const dirent* e = readdir(dir)) {
    if (e->d_name[0] == '.') continue;
    char path[300], text[96];
    std::snprintf(path, sizeof path, "/proc/self/task/%s/schedstat", e->d_name);
    const int fd = open(path, O_RDONLY | O_CLOEXEC);
    if (fd < 0) continue;  // the thread ended
    const ssize_t n = read(fd, text, sizeof text - 1);
    close(fd);
    long long on_cpu = 0, delay = 0;
    if (n <= 0) continue;
    text[n] = '\0';
    if (std::sscanf(text, "%lld %lld", &on_cpu, &delay) == 2) sum += delay, any = true;
  }
  closedir(dir);
  return any ? sum : -1;
}

}  // namespace

void adapt_spin_count() {
  static const bool enabled = &gomp_spin_count_var != nullptr && wait_policy_is_genudc_default() &&
                              process_run_delay_ns() >= 0;
  static std::atomic<long long> next_check_ns{0};
  static std::mutex mutex;
  static SpinPolicy policy;
  static long long last_delay_ns = 0;
  if (!enabled || omp_in_parallel() || omp_get_max_threads() < 2) return;
  const long long now = steady_ns();
  if (now < next_check_ns.load(std::memory_order_relaxed)) return;
  const std::unique_lock<std::mutex> lock(mutex, std::try_to_lock);
  if (!lock.owns_lock()) return;  // another thread is checking
  next_check_ns.store(now + kSpinWindowNs, std::memory_order_relaxed);
  const long long delay = process_run_delay_ns();
  if (delay < 0) return;
  const unsigned long long spins = policy.update(now, std::max(0LL, delay - last_delay_ns));
  last_delay_ns = delay;
  __atomic_store_n(&gomp_spin_count_var, spins, __ATOMIC_RELAXED);
}

int num_threads() { return omp_get_max_threads(); }
void set_num_threads(int n) { omp_set_num_threads(n < 1 ? 1 : n > kMaxThreads ? kMaxThreads : n); }

SerialIfSmall::SerialIfSmall(double work) {
  adapt_spin_count();
  if (work >= kSerialWork || omp_in_parallel()) return;
  saved_ = omp_get_max_threads();
  if (saved_ > 1)
    omp_set_num_threads(1);
  else
    saved_ = 0;
}
SerialIfSmall::~SerialIfSmall() {
  if (saved_) omp_set_num_threads(saved_);
}

std::string thread_count_problem(long long n) {
  if (n >= 1 && n <= kMaxThreads) return "";
  return "must be 1.." + std::to_string(kMaxThreads) + ", got " + std::to_string(n);
}

}  // namespace genudc
