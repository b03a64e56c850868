// conv3d_detail::thread_scratch (tensor/kernels/thread_scratch.h): a thread's own buffer, kept and
// grown across calls, at least kThreadScratchGap bytes clear of every other thread's, counted in
// thread_scratch_bytes() for the thread's life.
#include <catch2/catch.hpp>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <thread>

#include "tensor/kernels/thread_scratch.h"

using genudc::conv3d_detail::kThreadScratchGap;
using genudc::conv3d_detail::thread_scratch;
using genudc::conv3d_detail::thread_scratch_bytes;

TEST_CASE("kernels thread scratch: kept, grown, aligned and counted for the thread's life", "[kernels]") {
  const int64_t before = thread_scratch_bytes();
  std::thread([&] {
    float* a = thread_scratch(1000);
    CHECK(reinterpret_cast<uintptr_t>(a) % 64 == 0);
    CHECK(thread_scratch_bytes() == before + 4000);
    CHECK(thread_scratch(10) == a);  // a smaller request: the same buffer, the count unchanged
    CHECK(thread_scratch_bytes() == before + 4000);
    const int64_t big = int64_t(3) << 20;  // past the first mapping: replaced
    float* b = thread_scratch(big);
    for (int64_t i = 0; i < big; i += 1024) b[i] = float(i);  // every page writable
    b[big - 1] = 1.f;
    CHECK(thread_scratch_bytes() == before + 4 * big);
    CHECK(thread_scratch(big / 2) == b);
  }).join();
  CHECK(thread_scratch_bytes() == before);  // released at the thread's exit
}

TEST_CASE("kernels thread scratch: two threads' buffers are a gap apart", "[kernels]") {
  constexpr int64_t kFloats = ((int64_t(2) << 20) - 4096) / 4;  // just under a 2 MiB mapping: no slack past it
  for (int round = 0; round < 4; ++round) {
    uintptr_t at[2] = {};
    std::atomic<int> taken{0};
    const auto take = [&](int t) {  // both buffers alive at once: each thread waits for the other's
      at[t] = reinterpret_cast<uintptr_t>(thread_scratch(kFloats));
      taken.fetch_add(1);
      while (taken.load() < 2) std::this_thread::yield();
    };
    std::thread first(take, 0), second(take, 1);
    first.join();
    second.join();
    const uintptr_t lo = std::min(at[0], at[1]), hi = std::max(at[0], at[1]);
    INFO("round " << round << " buffers at " << at[0] << ", " << at[1]);
    CHECK(hi - lo >= uintptr_t(kFloats * 4 + kThreadScratchGap));
  }
}
