// The gradient sum of a sharded update (train/optim_step.h) in buckets, overlapped with the backward
// pass (docs/distributed.md).
//
// The parameters are grouped into buckets of about ReduceOptions::bucket_mb, from the last registered
// parameter to the first, the order in which the backward pass finishes their gradients. A rank runs
// its shards one after the other; during the backward pass of its last shard, as soon as every
// gradient of the next bucket is final (tensor/autograd.h, LeafFinalHook), that bucket (its floats of
// every own shard) is posted to dist::OrderedSums and travels while the backward pass goes on. The
// buckets are posted in bucket order on every rank, whatever the timing. After the backward pass the
// rest is posted (with the shards' losses and extras as a last, small sum) and everything is waited
// for before the gradients are set.
//
// Determinism: each element of the result is (0 + g_0) + g_1 + ... over the shards in shard order,
// computed by genudc, exactly as one dist::ordered_shard_sum over all floats: how the elements are cut
// into buckets, and when a bucket travels, cannot change a bit. overlap = false posts one bucket of
// all gradients after the backward pass (the A/B of bench/distributed.sh).
#pragma once
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <utility>
#include <vector>

#include "tensor/autograd.h"
#include "tensor/distributed.h"

namespace genudc {

struct ReduceOptions {
  bool overlap = true;     // buckets posted during the backward pass
  double bucket_mb = 1.0;  // MiB of gradient per bucket (a bucket holds at least one parameter)
};

// The buckets' parameters [first, last) in registration order; the first bucket holds the last
// parameters. One bucket of all when !opt.overlap.
std::vector<std::pair<size_t, size_t>> bucket_ranges(const std::vector<Tensor>& params, const ReduceOptions& opt);

class GradBuckets {
 public:
  // This rank's `own` shards of `shards` (dist::my_share); the buckets over `params`.
  GradBuckets(const std::vector<Tensor>& params, int64_t shards, const ReduceOptions& opt);
  // Before the backward pass of own shard j (0-based, in order): the hook to pass to run_backward.
  LeafFinalHook begin_shard(int64_t j);
  // After that backward pass: the shard's loss and extras; packs what the hook did not see (gradients
  // no path reached are zeros). After the last own shard every bucket is posted.
  void end_shard(std::vector<float> loss_and_extras);
  // Waits for every sum, sets the parameters' gradients to them; returns the summed loss and extras.
  std::vector<float> finish();

 private:
  struct Bucket {
    size_t first = 0, last = 0;  // parameters [first, last) in registration order
    int64_t n = 0;               // floats per shard
    std::vector<float> mine;     // own shards x n
    size_t ready = 0;            // parameters packed for the current shard
    size_t sum = 0;              // index in sums_
  };
  std::vector<Tensor> params_;
  std::vector<int64_t> offset_;  // per parameter: where it starts in its bucket
  std::vector<size_t> bucket_of_;
  std::vector<bool> packed_;     // per parameter, for the current shard
  std::unordered_map<const TensorImpl*, size_t> index_;
  std::vector<Bucket> buckets_;  // buckets_[0] holds the last parameters
  int64_t own_ = 0, shard_ = 0;
  size_t next_post_ = 0;
  bool overlap_ = true;
  std::vector<float> tail_;  // per own shard: loss, extras
  dist::OrderedSums sums_;

  void pack(size_t p);
  void post_ready(bool all);
};

}  // namespace genudc
