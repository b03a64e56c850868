#include "storage.h"

#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <vector>

#include "tensor.h"
#include "profiler.h"

namespace genudc {
namespace {

constexpr size_t kAlign = 64;
constexpr size_t kReuseLargerAbove = size_t(1) << 20;

size_t size_class(size_t bytes) {
  if (bytes < kAlign) bytes = kAlign;
  if (bytes <= (size_t(1) << 20)) {
    size_t c = kAlign;
    while (c < bytes) c <<= 1;
    return c;
  }
  size_t p = size_t(1) << 20;
  while (p * 2 <= bytes) p <<= 1;
  const size_t step = p / 8;
  return (bytes + step - 1) / step * step;
}

struct Cache {
  std::mutex mu;
  std::map<size_t, std::vector<float*>> free_blocks;  // size class -> blocks
  AllocatorStats stats;
};

Cache& cache() {
  static Cache* c = new Cache();  // never destroyed: storages may die during static destruction
  return *c;
}

}  // namespace

std::shared_ptr<Storage> allocate_storage(size_t numel) {
  const size_t bytes = size_class((numel ? numel : 1) * sizeof(float));
  auto s = std::make_shared<Storage>();
  s->numel = numel;
  s->capacity_bytes = bytes;
  Cache& c = cache();
  {
    std::lock_guard<std::mutex> lock(c.mu);
    // The block of this size class; failing that, for a large request, the smallest cached block of
    // at most twice its size (a freed activation serving a gradient of another shape keeps the
    // resident set near the live peak instead of caching blocks no later request fits).
    auto it = c.free_blocks.find(bytes);
    if ((it == c.free_blocks.end() || it->second.empty()) && bytes > kReuseLargerAbove) {
      it = c.free_blocks.upper_bound(bytes);
      while (it != c.free_blocks.end() && it->first <= 2 * bytes && it->second.empty()) ++it;
      if (it != c.free_blocks.end() && it->first > 2 * bytes) it = c.free_blocks.end();
    }
    if (it != c.free_blocks.end() && !it->second.empty()) {
      s->data = it->second.back();
      it->second.pop_back();
      s->capacity_bytes = it->first;
      c.stats.cached_bytes -= it->first;
    }
    c.stats.live_bytes += s->capacity_bytes;
    if (c.stats.live_bytes > c.stats.peak_live_bytes) c.stats.peak_live_bytes = c.stats.live_bytes;
  }
  profiler::note_alloc(s->capacity_bytes, !s->data);
  if (!s->data) {
    s->data = static_cast<float*>(std::aligned_alloc(kAlign, bytes));
    if (!s->data) {
      std::lock_guard<std::mutex> lock(c.mu);
      c.stats.live_bytes -= s->capacity_bytes;
      throw std::bad_alloc();
    }
  }
  return s;
}

Storage::~Storage() {
  if (!data) return;
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
#ifdef GENUDC_NO_ALLOC_CACHE  // sanitizer builds: every free is real, so use-after-free is caught
  std::free(data);
  c.stats.live_bytes -= capacity_bytes;
  return;
#endif
  c.free_blocks[capacity_bytes].push_back(data);
  c.stats.live_bytes -= capacity_bytes;
  c.stats.cached_bytes += capacity_bytes;
}

AllocatorStats allocator_stats() {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  return c.stats;
}

void allocator_release_cache() {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  for (auto& [bytes, blocks] : c.free_blocks)
    for (float* p : blocks) std::free(p);
  c.free_blocks.clear();
  c.stats.cached_bytes = 0;
}

void allocator_reset_peak() {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  c.stats.peak_live_bytes = c.stats.live_bytes;
}

}  // namespace genudc
