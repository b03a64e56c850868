// conv3d_detail::ShareQueue (tensor/kernels/share_queue.h), the owner-first schedule of the Winograd
// blocks: every item runs exactly once whatever the region's thread count against the queue's, and a
// thread through its own share takes the items left in another's, from that share's end.
#include <catch2/catch.hpp>
#include <omp.h>

#include <atomic>
#include <chrono>
#include <thread>
#include <vector>

#include "tensor/kernels/share_queue.h"

using genudc::conv3d_detail::ShareQueue;
using genudc::conv3d_detail::thread_share;

TEST_CASE("kernels conv3d share queue: every item runs once, at any thread count", "[kernels][conv3d]") {
  for (const int64_t total : {0, 1, 2, 3, 7, 100, 1001})
    for (const int shares : {1, 2, 3, 4})
      for (const int threads : {1, 2, 3, 4}) {  // fewer threads than shares: the ownerless shares get stolen
        std::vector<std::atomic<int>> runs(static_cast<size_t>(total));
        ShareQueue queue(total, shares);
#pragma omp parallel num_threads(threads)
        queue.run([&](int64_t item) { runs[size_t(item)].fetch_add(1, std::memory_order_relaxed); });
        for (int64_t i = 0; i < total; ++i) {
          INFO("total " << total << " shares " << shares << " threads " << threads << " item " << i);
          REQUIRE(runs[size_t(i)].load() == 1);
        }
      }
}

TEST_CASE("kernels conv3d share queue: a thread through its share takes the others' items from their ends",
          "[kernels][conv3d]") {
  constexpr int64_t kTotal = 64;
  const auto [begin1, end1] = thread_share(kTotal, 1, 2);
  const int64_t own1 = end1 - begin1;
  std::vector<int64_t> order1;  // the items thread 1 ran, in its order
  std::atomic<int64_t> done1{0};
  std::atomic<bool> waited_out{false};
  int region_threads = 0;
  ShareQueue queue(kTotal, 2);
#pragma omp parallel num_threads(2)
  {
#pragma omp single
    region_threads = omp_get_num_threads();
    queue.run([&](int64_t item) {
      if (omp_get_thread_num() == 1) {
        order1.push_back(item);
        done1.fetch_add(1);
      } else if (item == 0 && region_threads == 2) {  // thread 0 stalls in its first item until thread 1 steals one
        const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
        while (done1.load() <= own1)
          if (std::chrono::steady_clock::now() > give_up) {
            waited_out = true;
            break;
          } else {
            std::this_thread::yield();
          }
      }
    });
  }
  if (region_threads < 2) return;  // no second thread to steal (OMP_NUM_THREADS=1 or no threads to spare)
  REQUIRE_FALSE(waited_out.load());
  REQUIRE(int64_t(order1.size()) > own1);
  for (int64_t k = 0; k < own1; ++k) REQUIRE(order1[size_t(k)] == begin1 + k);  // its own share first, in order
  REQUIRE(order1[size_t(own1)] == begin1 - 1);  // then thread 0's share from its end
}
