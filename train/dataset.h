// The training data: a folder of .udc grids (udc/udc_file.h), a seeded held-out split, a seeded
// shuffled order and optional augmentation by a set of the 48 cube symmetries (train/augment.h).
//
// The batch of a step is a pure function of (seed, step): sample j = step * batch + b is item
// perm_e[j % n] of epoch e = j / n, where perm_e is a shuffle seeded by (seed, e), and its symmetry is
// drawn from an Rng seeded by (seed, j). So a resumed run sees exactly the batches an uninterrupted one
// sees, without saving any data-loader state.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "tensor/tensor.h"
#include "train/augment.h"
#include "udc/udc_grid.h"

namespace genudc {

// Reads every *.udc below `dir` (sorted by path), each grid named by its file stem (UdcGrid::name). Throws FileError for an unreadable or invalid file,
// an empty folder, or grids of different resolutions (naming both files).
std::vector<UdcGrid> load_udc_folder(const std::string& dir);

struct Split {
  std::vector<int> train, holdout;  // indices into the samples, each sorted
};
// round(fraction * n) items, chosen by a seeded shuffle, go to holdout (at least one item stays in train).
Split make_split(int n, double holdout_fraction, uint64_t seed);

class BatchSampler {
 public:
  // symmetries: the indices a sample may get (train/augment.h allowed_symmetries), drawn uniformly;
  // {0} = no augmentation.
  BatchSampler(std::vector<int> items, int batch_size, uint64_t seed, std::vector<int> symmetries = {0});
  struct Pick {
    int item;      // index into the samples
    int symmetry;  // 0 = identity
  };
  std::vector<Pick> batch(int64_t step) const;
  int batch_size() const { return batch_size_; }

 private:
  std::vector<int> permutation(int64_t epoch) const;
  std::vector<int> items_;
  int batch_size_;
  uint64_t seed_;
  std::vector<int> symmetries_;
};

// Network inputs of a batch (N = picks.size()), each symmetry applied, F and V in the layout of
// udc/udc_grid.h encoded as
//   F -> (N, 3, X, X, X) with 2F - 1 (values -1 / +1); V -> (N, 3, X, X, X) with 2V - 1 (in [-1, 1]).
Tensor batch_f(const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks);
// Both at once (one symmetry application per sample).
void batch_fv(const std::vector<UdcGrid>& data, const std::vector<BatchSampler::Pick>& picks, Tensor& f, Tensor& v);

// The refiner loss mask (nn::refiner_loss) of encoded F: f (N, 3, X, X, X) -> (N, 1, X, X, X), 1 for the
// cubes that carry a vertex (udc/udc_grid.h cube_has_vertex), 0 elsewhere. No autograd.
Tensor vertex_mask(const Tensor& f);

}  // namespace genudc
