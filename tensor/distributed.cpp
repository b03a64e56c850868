#include "tensor/distributed.h"

#include <cstdio>
#include <cstdlib>
#include <utility>

#ifdef GENUDC_WITH_MPI
#include <mpi.h>
#endif

namespace genudc::dist {

namespace {
[[maybe_unused]] bool g_mpi = false;  // MPI_Init was called
int g_rank = 0, g_size = 1;
#ifdef GENUDC_WITH_MPI
// OrderedSums' all-to-alls and all-gathers, each kind on a communicator of its own: on one communicator
// every rank must start collectives in the same order, and when the all-gather of sum i starts beside
// the all-to-all of sum i + 1 depends on timing.
MPI_Comm g_scatter_comm = MPI_COMM_NULL, g_gather_comm = MPI_COMM_NULL;
#endif

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

// (0 + s_0) + s_1 + ... over `count` shards of n floats at `shards`, into out[0, n).
void sum_in_order(const float* shards, int64_t count, int64_t n, float* out) {
  for (int64_t e = 0; e < n; ++e) out[e] = 0.0f;
  for (int64_t k = 0; k < count; ++k)
    for (int64_t e = 0; e < n; ++e) out[e] += shards[k * n + e];
}
}  // namespace

#ifdef GENUDC_WITH_MPI
namespace {
// Every rank's `n` (counts) and where its part starts in the rank-order concatenation (at); the total.
int part_layout(int n, std::vector<int>& counts, std::vector<int>& at) {
  counts.assign(size_t(g_size), 0);
  at.assign(size_t(g_size), 0);
  MPI_Allgather(&n, 1, MPI_INT, counts.data(), 1, MPI_INT, MPI_COMM_WORLD);
  int total = 0;
  for (int i = 0; i < g_size; ++i) {
    at[size_t(i)] = total;
    total += counts[size_t(i)];
  }
  return total;
}
}  // namespace
#endif

bool built_with_mpi() {
#ifdef GENUDC_WITH_MPI
  return true;
#else
  return false;
#endif
}

Session::Session(int& argc, char**& argv) {
#ifdef GENUDC_WITH_MPI
  if (!launched_by_mpi()) return;
  int provided = 0;
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);  // MPI calls come from the main thread only
  MPI_Comm_rank(MPI_COMM_WORLD, &g_rank);
  MPI_Comm_size(MPI_COMM_WORLD, &g_size);
  MPI_Comm_dup(MPI_COMM_WORLD, &g_scatter_comm);
  MPI_Comm_dup(MPI_COMM_WORLD, &g_gather_comm);
  g_mpi = true;
#else
  (void)argc;
  (void)argv;
  if (launched_by_mpi() && std::getenv("OMPI_COMM_WORLD_SIZE") && std::atoi(std::getenv("OMPI_COMM_WORLD_SIZE")) > 1) {
    std::fprintf(stderr, "genudc: error: started by mpirun, but this genudc was built without MPI (see docs/distributed.md)\n");
    std::exit(1);
  }
#endif
}

Session::~Session() {
#ifdef GENUDC_WITH_MPI
  if (!g_mpi) return;
  MPI_Comm_free(&g_scatter_comm);
  MPI_Comm_free(&g_gather_comm);
  MPI_Finalize();
#endif
}

int rank() { return g_rank; }
int size() { return g_size; }

Range share(int64_t count, int r, int ranks) { return {count * r / ranks, count * (r + 1) / ranks}; }

void agree(const std::function<void()>& work) {
  if (g_size == 1) {
    work();  // one process: the error as it is
    return;
  }
#ifdef GENUDC_WITH_MPI
  std::string error;
  bool failed = false;
  try {
    work();
  } catch (const std::exception& e) {
    failed = true;
    error = e.what();
  }
  int mine = failed ? g_rank : g_size, first = g_size;
  MPI_Allreduce(&mine, &first, 1, MPI_INT, MPI_MIN, MPI_COMM_WORLD);
  if (first == g_size) return;
  broadcast(error, first);
  throw AgreedError(first == 0 ? error : "rank " + std::to_string(first) + ": " + error);
#endif
}

void abort(const std::string& program, const std::string& message, int code) {
  if (g_size > 1)
    std::fprintf(stderr, "%s: error (rank %d of %d): %s\n", program.c_str(), g_rank, g_size, message.c_str());
  else
    std::fprintf(stderr, "%s: error: %s\n", program.c_str(), message.c_str());
  std::fflush(stderr);
#ifdef GENUDC_WITH_MPI
  if (g_mpi) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

void barrier() {
#ifdef GENUDC_WITH_MPI
  if (g_mpi) MPI_Barrier(MPI_COMM_WORLD);
#endif
}

void broadcast(std::vector<float>& v, int root) {
#ifdef GENUDC_WITH_MPI
  if (!g_mpi) return;
  long long n = (long long)v.size();
  MPI_Bcast(&n, 1, MPI_LONG_LONG, root, MPI_COMM_WORLD);
  v.resize(size_t(n));
  MPI_Bcast(v.data(), int(n), MPI_FLOAT, root, MPI_COMM_WORLD);
#endif
}

void broadcast(std::string& s, int root) {
#ifdef GENUDC_WITH_MPI
  if (!g_mpi) return;
  long long n = (long long)s.size();
  MPI_Bcast(&n, 1, MPI_LONG_LONG, root, MPI_COMM_WORLD);
  s.resize(size_t(n));
  MPI_Bcast(s.data(), int(n), MPI_CHAR, root, MPI_COMM_WORLD);
#endif
}

std::vector<float> ordered_shard_sum(const std::vector<float>& mine, int64_t n) {
  const int count = n > 0 ? int(int64_t(mine.size()) / n) : 0;
  std::vector<int> counts(1, count), first;
#ifdef GENUDC_WITH_MPI
  if (g_size > 1) part_layout(count, counts, first);
#endif
  OrderedSums sums(counts);
  return sums.take(sums.post(mine, n));
}

// One posted sum. Rank j owns segment j (share(n, j, N)) of the n elements: the all-to-all brings it
// that segment of every shard in shard order, it adds them, the all-gather returns every segment.
struct OrderedSums::Sum {
  int64_t n = 0;
  std::vector<float> send, recv, part, out;
  std::vector<int> send_n, send_at, recv_n, recv_at, seg_n, seg_at;  // must live until the MPI calls end
  int shards = 0;  // in all
#ifdef GENUDC_WITH_MPI
  MPI_Request scatter = MPI_REQUEST_NULL, gather = MPI_REQUEST_NULL;
#endif
  explicit Sum(int64_t n_) : n(n_), out(size_t(n_)) {}
  // mine: this rank's counts[rank] shards of n floats; lays out the all-to-all and the all-gather.
  void lay_out(const std::vector<float>& mine, const std::vector<int>& counts) {
    const int N = int(counts.size()), count = counts[size_t(g_rank)];
    send.resize(mine.size());
    for (int j = 0, at = 0; j < N; ++j) {
      const Range seg = share(n, j, N);
      send_at.push_back(at);
      for (int k = 0; k < count; ++k)
        for (int64_t e = seg.first; e < seg.last; ++e) send[size_t(at++)] = mine[size_t(k * n + e)];
      send_n.push_back(at - send_at.back());
      seg_n.push_back(int(seg.size()));
      seg_at.push_back(int(seg.first));
    }
    const Range me = share(n, g_rank, N);
    for (int i = 0, total = 0; i < N; ++i) {
      recv_at.push_back(total);
      recv_n.push_back(counts[size_t(i)] * int(me.size()));
      total += recv_n.back();
      shards += counts[size_t(i)];
    }
    recv.resize(size_t(recv_at.back() + recv_n.back()));
    part.resize(size_t(me.size()));
  }
};

OrderedSums::OrderedSums(int64_t shards) {
  for (int r = 0; r < g_size; ++r) counts_.push_back(int(share(shards, r, g_size).size()));
}
OrderedSums::OrderedSums(std::vector<int> shards_per_rank) : counts_(std::move(shards_per_rank)) {}

OrderedSums::~OrderedSums() {
#ifdef GENUDC_WITH_MPI
  for (std::unique_ptr<Sum>& s : sums_)  // MPI may still write into a sum in flight: keep its buffers
    if (s && (s->scatter != MPI_REQUEST_NULL || s->gather != MPI_REQUEST_NULL)) s.release();
#endif
}

size_t OrderedSums::post(std::vector<float> mine, int64_t n) {
  sums_.push_back(std::make_unique<Sum>(n));
  Sum& s = *sums_.back();
  if (g_size == 1) {  // one process: the sum now
    sum_in_order(mine.data(), n > 0 ? int64_t(mine.size()) / n : 0, n, s.out.data());
    gathering_ = sums_.size();
    return sums_.size() - 1;
  }
  s.lay_out(mine, counts_);
#ifdef GENUDC_WITH_MPI
  MPI_Ialltoallv(s.send.data(), s.send_n.data(), s.send_at.data(), MPI_FLOAT, s.recv.data(), s.recv_n.data(),
                 s.recv_at.data(), MPI_FLOAT, g_scatter_comm, &s.scatter);
#endif
  return sums_.size() - 1;
}

void OrderedSums::start_gather(size_t i) {
#ifdef GENUDC_WITH_MPI
  Sum& s = *sums_[i];
  MPI_Wait(&s.scatter, MPI_STATUS_IGNORE);
  sum_in_order(s.recv.data(), s.shards, int64_t(s.part.size()), s.part.data());
  std::vector<float>().swap(s.send);
  std::vector<float>().swap(s.recv);
  MPI_Iallgatherv(s.part.data(), int(s.part.size()), MPI_FLOAT, s.out.data(), s.seg_n.data(), s.seg_at.data(),
                  MPI_FLOAT, g_gather_comm, &s.gather);
#else
  (void)i;
#endif
}

void OrderedSums::poll() {
#ifdef GENUDC_WITH_MPI
  if (g_size == 1) return;  // nothing in flight
  for (; gathering_ < sums_.size(); ++gathering_) {  // in post order: every rank starts them alike
    int arrived = 0;
    MPI_Test(&sums_[gathering_]->scatter, &arrived, MPI_STATUS_IGNORE);
    if (!arrived) return;
    start_gather(gathering_);
  }
  for (std::unique_ptr<Sum>& s : sums_)  // one test drives the progress of every all-gather in flight
    if (s->gather != MPI_REQUEST_NULL) {
      int done = 0;
      MPI_Test(&s->gather, &done, MPI_STATUS_IGNORE);
      return;
    }
#endif
}

std::vector<float> OrderedSums::take(size_t i) {
  for (; gathering_ <= i; ++gathering_) start_gather(gathering_);
#ifdef GENUDC_WITH_MPI
  if (g_size > 1) MPI_Wait(&sums_[i]->gather, MPI_STATUS_IGNORE);
#endif
  return std::move(sums_[i]->out);
}

std::vector<double> all_gather(const std::vector<double>& mine) {
  if (g_size == 1) return mine;
  std::vector<double> out;
#ifdef GENUDC_WITH_MPI
  std::vector<int> counts, at;
  out.resize(size_t(part_layout(int(mine.size()), counts, at)));
  MPI_Allgatherv(mine.data(), int(mine.size()), MPI_DOUBLE, out.data(), counts.data(), at.data(), MPI_DOUBLE, MPI_COMM_WORLD);
#endif
  return out;
}

std::vector<std::string> all_gather(const std::string& mine) {
  if (g_size == 1) return {mine};
  std::vector<std::string> out;
#ifdef GENUDC_WITH_MPI
  std::vector<int> counts, at;
  std::string all(size_t(part_layout(int(mine.size()), counts, at)), '\0');
  MPI_Allgatherv(mine.data(), int(mine.size()), MPI_CHAR, all.data(), counts.data(), at.data(), MPI_CHAR, MPI_COMM_WORLD);
  for (int i = 0; i < g_size; ++i) out.push_back(all.substr(size_t(at[size_t(i)]), size_t(counts[size_t(i)])));
#endif
  return out;
}

}  // namespace genudc::dist
