#include "storage.h"

#include <cstdint>
#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <utility>

#include "tensor.h"
#include "profiler.h"

// The cache: every block is a piece of a segment (one aligned_alloc of the request that opened it,
// rounded up to whole pages). A request of n bytes (rounded up to 64) takes the smallest free block of
// at least n bytes (the lowest address among equals) and splits the rest off as a free block; without
// one it opens a segment. A freed block merges with the free blocks before and after it in its segment,
// so the memory of the forward's activations and workspaces serves the backward's gradients of other
// shapes. Blocks never move between segments, and a segment goes back to the OS only in
// allocator_release_cache(), whole.
//
// Why (docs/training.md, "Session 11: paper-64 diffusion batch-1 memory"): the size classes without
// splitting that were here kept blocks of the sizes the end of the backward no longer asks for, while
// the gradients arriving then needed fresh memory. paper-64's diffusion step at batch 1 held 886 MiB of
// touched tensor memory at its peak for 828 MiB of live requests, best fit with splitting 834 (the
// step's allocation trace replayed); measured peak RSS at batch 1 (`genudc bench train --config
// paper-64 --measure STAGE --batch 1 --torch off`): diffusion 928 -> 879 MiB, VAE 826 -> 719, refiner
// 1218 -> 1026, same losses, same step times at batch 1 (at the preset batches see the docs).

namespace genudc {
namespace {

constexpr size_t kAlign = 64;
constexpr size_t kPage = 4096;

size_t round_up(size_t n, size_t to) { return (n + to - 1) / to * to; }

struct Block {
  char* ptr = nullptr;
  size_t size = 0;
  bool free = false;
  Block* prev = nullptr;  // neighbours in the segment, in address order (null at its ends)
  Block* next = nullptr;
};

struct Cache {
  std::mutex mu;
  std::map<std::pair<size_t, const char*>, Block*> free_blocks;  // by size, then address
  AllocatorStats stats;

  void put_free(Block* b) {
    b->free = true;
    free_blocks.emplace(std::make_pair(b->size, b->ptr), b);
    stats.cached_bytes += b->size;
  }
  void take_free(Block* b) {
    free_blocks.erase({b->size, b->ptr});
    stats.cached_bytes -= b->size;
    b->free = false;
  }
  // Cuts b (not in free_blocks) to n bytes; the rest becomes a free block after it.
  void split(Block* b, size_t n) {
    if (b->size == n) return;
    Block* rest = new Block{b->ptr + n, b->size - n, false, b, b->next};
    if (b->next) b->next->prev = rest;
    b->next = rest;
    b->size = n;
    put_free(rest);
  }
  // b's free successor (not in free_blocks) joins b.
  static void absorb_next(Block* b) {
    Block* n = b->next;
    b->size += n->size;
    b->next = n->next;
    if (b->next) b->next->prev = b;
    delete n;
  }
};

Cache& cache() {
  static Cache* c = new Cache();  // never destroyed: storages may die during static destruction
  return *c;
}

}  // namespace

std::shared_ptr<Storage> allocate_storage(size_t numel) {
  const size_t bytes = round_up((numel ? numel : 1) * sizeof(float), kAlign);
  auto s = std::make_shared<Storage>();
  s->numel = numel;
  s->capacity_bytes = bytes;
  Cache& c = cache();
  bool fresh = false;
  {
    std::lock_guard<std::mutex> lock(c.mu);
#ifdef GENUDC_NO_ALLOC_CACHE  // sanitizer builds: every block is its own allocation, freed for real
    s->data = static_cast<float*>(std::aligned_alloc(kAlign, bytes));
    if (!s->data) throw std::bad_alloc();
    fresh = true;
#else
    Block* b = nullptr;
    const auto it = c.free_blocks.lower_bound({bytes, nullptr});
    if (it != c.free_blocks.end()) {
      b = it->second;
      c.take_free(b);
    } else {
      const size_t seg = round_up(bytes, kPage);
      char* p = static_cast<char*>(std::aligned_alloc(kAlign, seg));
      if (!p) throw std::bad_alloc();
      b = new Block{p, seg};
      fresh = true;
    }
    c.split(b, bytes);
    s->data = reinterpret_cast<float*>(b->ptr);
    s->block = b;
#endif
    c.stats.live_bytes += bytes;
    if (c.stats.live_bytes > c.stats.peak_live_bytes) c.stats.peak_live_bytes = c.stats.live_bytes;
  }
  profiler::note_alloc(bytes, fresh);
  return s;
}

Storage::~Storage() {
  if (!data) return;
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  c.stats.live_bytes -= capacity_bytes;
#ifdef GENUDC_NO_ALLOC_CACHE
  std::free(data);
#else
  Block* b = static_cast<Block*>(block);
  if (b->next && b->next->free) {
    c.take_free(b->next);
    Cache::absorb_next(b);
  }
  if (b->prev && b->prev->free) {
    b = b->prev;
    c.take_free(b);
    Cache::absorb_next(b);
  }
  c.put_free(b);
#endif
}

AllocatorStats allocator_stats() {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  return c.stats;
}

void allocator_release_cache() {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  for (auto it = c.free_blocks.begin(); it != c.free_blocks.end();) {
    Block* b = it->second;
    if (b->prev || b->next) {  // a piece of a segment still in use
      ++it;
      continue;
    }
    c.stats.cached_bytes -= b->size;
    std::free(b->ptr);
    delete b;
    it = c.free_blocks.erase(it);
  }
}

void allocator_reset_peak() {
  Cache& c = cache();
  std::lock_guard<std::mutex> lock(c.mu);
  c.stats.peak_live_bytes = c.stats.live_bytes;
}

}  // namespace genudc
