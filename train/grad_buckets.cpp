#include "train/grad_buckets.h"

#include <algorithm>

namespace genudc {

std::vector<std::pair<size_t, size_t>> bucket_ranges(const std::vector<Tensor>& params, const ReduceOptions& opt) {
  const double floats_per_bucket = opt.bucket_mb * double(1 << 20) / sizeof(float);
  std::vector<std::pair<size_t, size_t>> out;
  double floats = 0;  // in the bucket being filled
  for (size_t p = params.size(); p-- > 0;) {  // from the last parameter: backward finishes it first
    if (out.empty() || (opt.overlap && floats >= floats_per_bucket)) {
      out.push_back({p + 1, p + 1});
      floats = 0;
    }
    out.back().first = p;
    floats += double(params[p].numel());
  }
  return out;
}

GradBuckets::GradBuckets(const std::vector<Tensor>& params, int64_t shards, const ReduceOptions& opt)
    : params_(params),
      offset_(params.size()),
      bucket_of_(params.size()),
      packed_(params.size()),
      own_(dist::my_share(shards).size()),
      overlap_(opt.overlap),
      sums_(shards) {
  for (const auto& [first, last] : bucket_ranges(params, opt)) {
    Bucket b{first, last, 0, {}, 0, 0};
    for (size_t p = first; p < last; ++p) {  // in registration order inside the bucket
      bucket_of_[p] = buckets_.size();
      index_[params[p].impl()] = p;
      offset_[p] = b.n;
      b.n += params[p].numel();
    }
    b.mine.assign(size_t(own_ * b.n), 0.0f);
    buckets_.push_back(std::move(b));
  }
}

void GradBuckets::pack(size_t p) {
  Bucket& b = buckets_[bucket_of_[p]];
  float* dst = b.mine.data() + shard_ * b.n + offset_[p];
  const Tensor g = params_[p].grad();
  if (g.defined()) {
    const Tensor c = g.contiguous();
    std::copy(c.data(), c.data() + c.numel(), dst);
  } else {
    std::fill(dst, dst + params_[p].numel(), 0.0f);
  }
  packed_[p] = true;
  ++b.ready;
}

void GradBuckets::post_ready(bool all) {
  for (; next_post_ < buckets_.size(); ++next_post_) {
    Bucket& b = buckets_[next_post_];
    if (!all && b.ready < b.last - b.first) return;
    b.sum = sums_.post(std::move(b.mine), b.n);
  }
}

LeafFinalHook GradBuckets::begin_shard(int64_t j) {
  shard_ = j;
  std::fill(packed_.begin(), packed_.end(), false);
  for (Bucket& b : buckets_) b.ready = 0;
  if (!overlap_) return {};
  const bool last = j == own_ - 1;
  return [this, last](const std::vector<Tensor>& final_leaves) {
    for (const Tensor& t : final_leaves) {
      const auto it = index_.find(t.impl());
      if (it != index_.end() && !packed_[it->second]) pack(it->second);
    }
    if (last) post_ready(false);
    sums_.poll();
  };
}

void GradBuckets::end_shard(std::vector<float> loss_and_extras) {
  for (size_t p = 0; p < params_.size(); ++p)
    if (!packed_[p]) pack(p);
  tail_.insert(tail_.end(), loss_and_extras.begin(), loss_and_extras.end());
  if (shard_ == own_ - 1) post_ready(true);
}

std::vector<float> GradBuckets::finish() {
  const size_t tail = sums_.post(tail_, int64_t(tail_.size()) / own_);
  for (Bucket& b : buckets_) {
    const std::vector<float> total = sums_.take(b.sum);
    for (size_t p = b.first; p < b.last; ++p) {
      Tensor g = Tensor::empty(params_[p].shape());
      std::copy(total.begin() + offset_[p], total.begin() + offset_[p] + params_[p].numel(), g.data());
      Tensor(params_[p]).set_grad(g);
    }
  }
  return sums_.take(tail);
}

}  // namespace genudc
