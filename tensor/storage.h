// Tensor storage: 64-byte-aligned float buffers from a caching allocator.
//
// glibc serves large blocks with fresh mmaps and returns them on free, so every reuse pays first-touch
// page faults (~0.9 us per 4 KiB on the 2-core development VM, about 4.5 GB/s, slower than DRAM). The
// cache keeps freed memory instead and cuts the blocks it hands out from segments (storage.cpp): best
// fit, split, freed blocks merged with their free neighbours; allocator_release_cache() returns the
// segments nothing uses any more to the OS.
#pragma once
#include <cstddef>
#include <memory>

namespace genudc {

struct Storage {
  float* data = nullptr;
  size_t capacity_bytes = 0;  // bytes of the block actually held (numel rounded up to 64 bytes)
  size_t numel = 0;           // floats requested
  void* block = nullptr;      // the allocator's record of the block (storage.cpp)
  Storage() = default;
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
  ~Storage();
};

// A new storage of `numel` floats (uninitialised; at least one float so data is never null).
std::shared_ptr<Storage> allocate_storage(size_t numel);

}  // namespace genudc
