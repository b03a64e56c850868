// Timing shared by the `genudc bench` commands: medians of wall and CPU milliseconds over repeats.
#pragma once
#include <algorithm>
#include <chrono>
#include <ctime>
#include <vector>

namespace genudc::bench {

// thread: the calling thread's CPU time (single-threaded work, robust on a shared machine);
// process: all threads' CPU time together.
enum class CpuClock { thread, process };

inline double cpu_ms(CpuClock clock) {
  timespec t;
  clock_gettime(clock == CpuClock::thread ? CLOCK_THREAD_CPUTIME_ID : CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) * 1e3 + double(t.tv_nsec) * 1e-6;
}

struct Timing {
  double wall_ms = 0, cpu_ms = 0;  // each the median over the repeats
};

// `repeats` timed runs of f, after one untimed warm-up run (first-touch page faults, allocator cache)
// unless warm_up is false.
template <class F>
Timing median_timing(int repeats, CpuClock clock, F&& f, bool warm_up = true) {
  if (warm_up) f();
  std::vector<double> wall, cpu;
  for (int r = 0; r < repeats; ++r) {
    const double c0 = cpu_ms(clock);
    const auto t0 = std::chrono::steady_clock::now();
    f();
    wall.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu.push_back(cpu_ms(clock) - c0);
  }
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  return {wall[wall.size() / 2], cpu[cpu.size() / 2]};
}

}  // namespace genudc::bench
