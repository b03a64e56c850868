// Several processes, one job: the small interface genudc's data-parallel code uses (docs/distributed.md).
//
// With GENUDC_WITH_MPI (Open MPI found at configure time) and a process started by mpirun or srun,
// the calls below are MPI collectives over MPI_COMM_WORLD; otherwise genudc is one process of rank 0
// and every call is the trivial one (a build without MPI works exactly as before). Every collective must
// be called by all ranks in the same order.
//
// Errors: `agree` runs a piece of work that may fail on some ranks (a bad file) and makes every rank
// throw the same AgreedError, so that rank 0 alone prints it and all exit. An error outside `agree`
// ends the job with `abort` (the failing rank prints its message, MPI_Abort stops the others).
#pragma once
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace genudc::dist {

// MPI_Init when launched by mpirun/srun (OMPI_COMM_WORLD_SIZE, PMI_SIZE or PMIX_RANK is set),
// MPI_Finalize at the end of scope. One per program, in main.
class Session {
 public:
  Session(int& argc, char**& argv);
  ~Session();
  Session(const Session&) = delete;
  Session& operator=(const Session&) = delete;
};

bool built_with_mpi();
int rank();  // 0 .. size() - 1
int size();  // 1 without MPI
inline bool is_root() { return rank() == 0; }

// The same error on every rank (see the header comment).
struct AgreedError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
// Runs `work` on every rank; if it throws on any rank, every rank throws AgreedError with the message
// of the lowest failing rank (prefixed by "rank R: " when that rank is not 0).
void agree(const std::function<void()>& work);
// Prints "PROGRAM: error: MESSAGE" (with the rank when size() > 1) and ends every rank with `code`.
[[noreturn]] void abort(const std::string& program, const std::string& message, int code);

void barrier();
void broadcast(std::vector<float>& v, int root);  // resized on the receivers
void broadcast(std::string& s, int root);

// Every rank holds `count_r` consecutive shards of n floats each (mine.size() = count_r * n); shards
// are numbered in rank order. Returns, on every rank, sum_k shard_k element by element in shard order
// ((0 + s_0) + s_1) + ..., so the floats do not depend on how the shards are spread over the ranks.
// Traffic per rank ~ 2 (N - 1) / N x n floats when each rank holds one shard (an all-to-all of
// segments, the ordered sum per segment, an all-gather), as a ring all-reduce.
std::vector<float> ordered_shard_sum(const std::vector<float>& mine, int64_t n);

// Non-blocking ordered shard sums, for gradient buckets summed while the backward pass runs
// (train/grad_buckets.h). Each posted sum is ordered_shard_sum of its floats, with the same result bit
// for bit: MPI only moves floats (a non-blocking all-to-all, then all-gather, on communicators of their
// own); the additions are genudc's, in shard order, so neither the MPI algorithm nor the timing can
// change a bit. Every rank posts the same sums (the same n) in the same order; the all-gathers are
// started in that order too, whatever the timing. Rank r holds share(shards, r, size()) of the shards.
class OrderedSums {
 public:
  explicit OrderedSums(int64_t shards);
  explicit OrderedSums(std::vector<int> shards_per_rank);
  // Sums still in flight (an exception unwinds the update) are left to the ending job, not waited for.
  ~OrderedSums();
  OrderedSums(const OrderedSums&) = delete;
  OrderedSums& operator=(const OrderedSums&) = delete;

  // Posts the sum of this rank's shards of n floats each, back to back in `mine`; returns its index.
  size_t post(std::vector<float> mine, int64_t n);
  // Lets the posted sums progress without blocking (MPI moves non-blocking data only inside MPI calls).
  void poll();
  // Waits for sum i (and starts the all-gathers before it); then moves its n floats out.
  std::vector<float> take(size_t i);

 private:
  struct Sum;
  std::vector<int> counts_;  // shards per rank
  std::vector<std::unique_ptr<Sum>> sums_;
  size_t gathering_ = 0;  // sums [0, gathering_) have started their all-gather
  void start_gather(size_t i);
};

// The contiguous share [first, last) of `count` items that rank `r` of `ranks` takes.
struct Range {
  int64_t first = 0, last = 0;
  int64_t size() const { return last - first; }
};
Range share(int64_t count, int r, int ranks);
inline Range my_share(int64_t count) { return share(count, rank(), size()); }

// Concatenates every rank's `mine` in rank order, on every rank.
std::vector<double> all_gather(const std::vector<double>& mine);
std::vector<std::string> all_gather(const std::string& mine);

}  // namespace genudc::dist
