// CPU features and threads. The binary's baseline is AVX2+FMA; AVX-512 kernels (in *_avx512.cpp
// translation units) run only where the CPU has AVX-512F/DQ/BW/VL. GENUDC_ISA=avx2 forces the AVX2
// path (for testing both on an AVX-512 machine).
#pragma once
#include <string>

namespace genudc {

enum class Isa { avx2, avx512 };
Isa best_isa();            // what the kernels use: runtime detection, capped by GENUDC_ISA
const char* isa_name(Isa isa);
// The per-core L1 data cache in bytes (sysconf, i.e. CPUID), or 32 KiB where the system does not say:
// what the kernels size their cache blocking from.
long l1d_cache_bytes();

// The OpenMP wait policy genudc runs with unless the user chose one. libgomp reads OMP_WAIT_POLICY and
// GOMP_SPINCOUNT once, when it is loaded (before main), and by default spins ~300000 iterations (a few
// ms) at every barrier: on a machine where another program holds a core, a spinning thread burns the
// time slice its preempted partner needs and a training step runs at ~1/8 of its quiet speed. So
// main() calls this first: when neither variable is set, it sets GOMP_SPINCOUNT=kDefaultSpinCount and
// re-executes the binary (/proc/self/exe, same argv) once; GENUDC_SPIN_DEFAULT=1 marks the child.
// 1000 spins (tens of microseconds) keep the threads hot between the back-to-back regions of one
// kernel; measured on a loaded 2-core machine, 10000 was 3-5x slower per step and 0 (passive) no faster.
// Returns only when nothing had to change (or the exec failed: then the run continues unchanged).
constexpr const char* kDefaultSpinCount = "1000";
void reexec_with_default_wait_policy(char** argv);
// While the process runs alone on its cores, though, 1000 spins (~20 us of pause) run out in the main
// thread's serial stretches between regions (op glue, the SerialIfSmall kernels), and the next region
// waits for a futex wake of the sleeping worker, ~25-30 us on the 2-vCPU VM: 10000 spins took 12-15 %
// off the tiny-32 diffusion 8 step (docs/kernels.md "Session 17: an adaptive OpenMP spin"). So with the
// genudc default, adapt_spin_count() sets libgomp's count from the threads' run delay (time runnable
// but not running, /proc/self/task/*/schedstat) over windows of kSpinWindowNs: kLongSpinCount while the
// delay stays under 1/kSpinDelayShare of the window, else kShortSpinCount, held for a back-off that
// doubles (kSpinBackoffMinNs..kSpinBackoffMaxNs) each time a window at the long count ends contended.
// SerialIfSmall calls it (every dispatched kernel); a no-op once checked within the window, with the
// user's own OMP_WAIT_POLICY / GOMP_SPINCOUNT, on one thread, or where libgomp is linked shared
// (third_party/deps.cmake). The spin count never changes results.
constexpr unsigned long long kShortSpinCount = 1000;
constexpr unsigned long long kLongSpinCount = 10000;
constexpr long long kSpinWindowNs = 20'000'000;
constexpr long long kSpinDelayShare = 20;
constexpr long long kSpinBackoffMinNs = 50'000'000;
constexpr long long kSpinBackoffMaxNs = 1'600'000'000;
void adapt_spin_count();
// adapt_spin_count's decision, apart from the clock and /proc: update() takes the time now and the run
// delay summed over the process's threads since the previous call, and returns the spin count to use.
class SpinPolicy {
 public:
  unsigned long long update(long long now_ns, long long delay_ns);

 private:
  long long last_ns_ = -1;       // time of the previous update (-1: none yet)
  long long long_from_ns_ = 0;   // the long count is allowed again from this time
  long long backoff_ns_ = kSpinBackoffMinNs;
  bool long_ = false;            // starts short: the first window is measured at libgomp's count
};
// True when this process runs with the spin count set by reexec_with_default_wait_policy (so child
// processes of other programs, e.g. PyTorch in the benchmarks, can be given the user's own settings).
bool wait_policy_is_genudc_default();

int num_threads();          // OpenMP threads the kernels use (OMP_NUM_THREADS / set_num_threads)
void set_num_threads(int n);  // clamped to 1..kMaxThreads

// Runs the kernel call in its scope on one thread when its work is too small to split: below
// kSerialWork FLOPs (or FLOP-equivalents: the dispatchers count memory-bound kernels at 8 per element)
// a kernel takes ~20 us on one core, while each of its parallel regions costs a wake-up on a quiet
// machine and, on a busy one, can wait a whole time slice for a preempted thread. Sets the calling
// thread's OpenMP thread count to 1 and restores it. The choice depends on the shape only, so the
// same shape and thread count still give the same bits. Also the place adapt_spin_count() runs.
constexpr double kSerialWork = 4e6;
class SerialIfSmall {
 public:
  explicit SerialIfSmall(double work);
  ~SerialIfSmall();
  SerialIfSmall(const SerialIfSmall&) = delete;
  SerialIfSmall& operator=(const SerialIfSmall&) = delete;

 private:
  int saved_ = 0;  // 0: nothing changed
};

// Upper bound of a thread count asked for (--threads): far above the cores of any machine this runs
// on, low enough that OpenMP can create the threads (each one reserves a stack; libgomp aborts or
// crashes when it cannot).
constexpr int kMaxThreads = 1024;
// "" if n is a usable thread count, else the problem ("must be 1..1024, got 5000").
std::string thread_count_problem(long long n);

}  // namespace genudc
