// One anonymous mapping per thread (thread_scratch.h): [buffer | kThreadScratchGap], released at the
// thread's exit or when a larger request replaces it.
#include "thread_scratch.h"

#include <sys/mman.h>

#include <atomic>
#include <new>

namespace genudc::conv3d_detail {
namespace {

constexpr int64_t kGrain = int64_t(1) << 20;  // mappings in whole MiB: a few growths per thread, not one per shape
std::atomic<int64_t> held_bytes{0};

struct ThreadBuffer {
  void* base = nullptr;
  int64_t mapped = 0;  // bytes of the mapping: capacity + the gap
  int64_t capacity = 0;
  int64_t requested = 0;  // the largest request, in bytes (counted in held_bytes)
  ~ThreadBuffer() { release(); }
  void release() {
    if (base) munmap(base, size_t(mapped));
    held_bytes -= requested;
    base = nullptr, mapped = capacity = requested = 0;
  }
};

}  // namespace

float* thread_scratch(int64_t floats) {
  thread_local ThreadBuffer buf;
  const int64_t bytes = floats * 4;
  if (bytes > buf.capacity) {
    buf.release();
    const int64_t capacity = (bytes + kGrain - 1) / kGrain * kGrain;
    void* p = mmap(nullptr, size_t(capacity + kThreadScratchGap), PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS,
                   -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    buf.base = p, buf.mapped = capacity + kThreadScratchGap, buf.capacity = capacity;
  }
  if (bytes > buf.requested) {
    held_bytes += bytes - buf.requested;
    buf.requested = bytes;
  }
  return static_cast<float*>(buf.base);  // page-aligned
}

int64_t thread_scratch_bytes() { return held_bytes.load(); }

}  // namespace genudc::conv3d_detail
