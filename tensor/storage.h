// Tensor storage: 64-byte-aligned float buffers from a caching allocator.
//
// glibc serves large blocks with fresh mmaps and returns them on free, so every reuse pays first-touch
// page faults (~0.9 us per 4 KiB on the 2-core development VM, about 4.5 GB/s, slower than DRAM). The cache
// keeps freed blocks in size classes (powers of two below 1 MiB, 1/8 steps above) and hands them out
// again; allocator_release_cache() returns them to the OS.
#pragma once
#include <cstddef>
#include <memory>

namespace genudc {

struct Storage {
  float* data = nullptr;
  size_t capacity_bytes = 0;  // rounded size class actually held
  size_t numel = 0;           // floats requested
  Storage() = default;
  Storage(const Storage&) = delete;
  Storage& operator=(const Storage&) = delete;
  ~Storage();
};

// A new storage of `numel` floats (uninitialised; at least one float so data is never null).
std::shared_ptr<Storage> allocate_storage(size_t numel);

}  // namespace genudc
