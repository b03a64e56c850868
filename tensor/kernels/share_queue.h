// Owner-first work stealing over the items [0, total) of one OpenMP region (docs/kernels.md "Session
// 15: balancing the threads in the far state"). Thread t runs its conv3d_detail::thread_share of the
// items from the front, in order (the items whose inputs it packed); when it is through, it takes the
// items left in the other threads' shares one at a time from their back ends (share t + 1 first, then
// t + 2, ... mod T). Each item is claimed once, by a compare-and-swap on its share's (front, back) pair,
// so when every item owns its outputs the results do not depend on which thread ran it: the same bits
// at any thread count and under any timing.
//
// Why: in the VM's far state one thread runs its equal share of the Winograd blocks up to ~25 % slower
// than the other (the other then waited 14-18 % of the region); a static split cannot know which.
#pragma once
#include <omp.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>

#include "conv3d_plan.h"

namespace genudc::conv3d_detail {

class ShareQueue {
 public:
  // Before the region: shares for `threads` threads (what the region will run at most, omp_get_max_threads()).
  // A region with fewer threads still runs every item: the shares without a thread are all taken by the others.
  ShareQueue(int64_t total, int threads) : threads_(threads), shares_(new Share[threads]) {
    if (total >= (int64_t(1) << 32)) throw std::length_error("ShareQueue: more than 2^32 - 1 items");
    for (int t = 0; t < threads; ++t) {
      const auto [begin, end] = thread_share(total, t, threads);
      shares_[t].range.store(pack(uint64_t(begin), uint64_t(end)), std::memory_order_relaxed);
    }
  }

  // Inside the region, on every thread: body(item) for each item this thread claims, its own share first.
  template <class Body>
  void run(Body&& body) {
    const int t = omp_get_thread_num();
    if (t < threads_)
      for (int64_t item; claim(shares_[t], true, item);) body(item);
    for (int k = 1; k <= threads_; ++k) {
      Share& victim = shares_[(t + k) % threads_];
      for (int64_t item; claim(victim, false, item);) body(item);
    }
  }

 private:
  struct alignas(64) Share {  // one cache line each: the owner's claims touch only its own line
    std::atomic<uint64_t> range;  // front (low 32 bits) and back (high 32): the items [front, back) not yet claimed
  };
  static uint64_t pack(uint64_t front, uint64_t back) { return back << 32 | front; }

  // item <- the front (or back) item of s, claimed; false when s is empty
  static bool claim(Share& s, bool front, int64_t& item) {
    uint64_t r = s.range.load(std::memory_order_relaxed);
    for (;;) {
      const uint64_t f = r & 0xffffffffu, b = r >> 32;
      if (f >= b) return false;
      const uint64_t next = front ? pack(f + 1, b) : pack(f, b - 1);
      if (s.range.compare_exchange_weak(r, next, std::memory_order_relaxed)) {
        item = int64_t(front ? f : b - 1);
        return true;
      }
    }
  }

  int threads_;
  std::unique_ptr<Share[]> shares_;
};

}  // namespace genudc::conv3d_detail
