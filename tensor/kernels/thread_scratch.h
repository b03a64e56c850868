// The kernels' per-thread scratch: one buffer per thread, which only that thread touches.
//
// thread_scratch(floats): the calling thread's buffer of at least `floats` 4-byte items, 64-byte aligned,
// its contents undefined. Lifetime: the thread's. It is kept across calls and grown (never shrunk) to the
// largest request; a larger request replaces it (the old pointer dies), so a kernel takes the pointer
// inside its parallel region, holds it only for that region, and calls no other kernel meanwhile (every
// user: the Winograd forward / backward-data's V and M, winograd_simd.h; the Winograd backward-weights'
// X~, dY~, slab and sum rows, winograd_wgrad*.{h,cpp}). All of them share the one buffer, so a thread
// holds the largest of their needs, not their sum.
//
// Why a thread's own pages, in this 2-vCPU VM's far state (docs/kernels.md "Session 14: the stride-2
// position effect": the vCPUs on two L3s, a core round trip ~300 ns):
//  - per-thread parts of a workspace cut afresh from the tensor allocator each call went to either
//    thread call after call: a line last written by the other vCPU costs a trip across the L3s (session
//    15, h154: the Winograd backward-weights' transforms 1.5-2.6 -> 1.1-1.3 ms a chunk);
//  - with thread 1's slot right after thread 0's, the thread using the second slot ran its Winograd input
//    transform 2.2x and its GEMMs 1.14x slower, whichever thread, CPU or half of the blocks it was (h151,
//    "Session 15: balancing the threads in the far state"; likely the first thread's hardware prefetch
//    running past the end of its slot): second slot / first slot input-transform cycles, 2 threads, 64 -> 64
//    32^3 bf16 forward, with a gap of 0 2.2x, 16 KiB 2.0x, 64 KiB 1.45x, 256 KiB 1.0x.
// So each buffer is its own anonymous mapping, its pages first touched by its thread and followed by
// kThreadScratchGap bytes nobody touches (mapped, never resident): no thread's scratch starts less than
// 256 KiB past the end of another's.
//
// Accounting: the buffers are not tensor memory (allocator_stats, the bench's peak_live_tensor_mb, do not
// see them); thread_scratch_bytes() sums what they hold (bench train prints it as thread_scratch_mb), and
// the resident part is in the process's peak RSS.
#pragma once
#include <cstdint>

namespace genudc::conv3d_detail {

constexpr int64_t kThreadScratchGap = int64_t(256) << 10;  // bytes after each buffer, never touched

float* thread_scratch(int64_t floats);
int64_t thread_scratch_bytes();  // all threads' buffers (their largest requests; the gaps not counted)

}  // namespace genudc::conv3d_detail
