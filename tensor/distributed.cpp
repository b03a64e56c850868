#include "tensor/distributed.h"

#include <cstdio>
#include <cstdlib>

#ifdef GENUDC_WITH_MPI
#include <mpi.h>
#endif

namespace genudc::dist {

namespace {
[[maybe_unused]] bool g_mpi = false;  // MPI_Init was called
int g_rank = 0, g_size = 1;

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
  if (g_mpi) MPI_Finalize();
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
  std::vector<float> out(size_t(n), 0.0f);
  if (g_size == 1) {
    sum_in_order(mine.data(), n > 0 ? int64_t(mine.size()) / n : 0, n, out.data());
    return out;
  }
#ifdef GENUDC_WITH_MPI
  const int N = g_size;
  const int count = n > 0 ? int(int64_t(mine.size()) / n) : 0;
  std::vector<int> counts, first_shard;
  part_layout(count, counts, first_shard);
  // Rank j owns segment j of the n elements: it receives that segment of every shard, in shard order.
  std::vector<int> send_n(static_cast<size_t>(N)), send_at(static_cast<size_t>(N)), recv_n(static_cast<size_t>(N)), recv_at(static_cast<size_t>(N));
  std::vector<float> send(mine.size());
  int at = 0;
  for (int j = 0; j < N; ++j) {
    const Range seg = share(n, j, N);
    send_at[size_t(j)] = at;
    for (int k = 0; k < count; ++k)
      for (int64_t e = seg.first; e < seg.last; ++e) send[size_t(at++)] = mine[size_t(k * n + e)];
    send_n[size_t(j)] = at - send_at[size_t(j)];
  }
  const Range me = share(n, g_rank, N);
  int total = 0, shards = 0;
  for (int i = 0; i < N; ++i) {
    recv_at[size_t(i)] = total;
    recv_n[size_t(i)] = counts[size_t(i)] * int(me.size());
    total += recv_n[size_t(i)];
    shards += counts[size_t(i)];
  }
  std::vector<float> recv(static_cast<size_t>(total));
  MPI_Alltoallv(send.data(), send_n.data(), send_at.data(), MPI_FLOAT, recv.data(), recv_n.data(), recv_at.data(),
                MPI_FLOAT, MPI_COMM_WORLD);
  std::vector<float> part(static_cast<size_t>(me.size()));
  sum_in_order(recv.data(), shards, me.size(), part.data());
  std::vector<int> seg_n(static_cast<size_t>(N)), seg_at(static_cast<size_t>(N));
  for (int j = 0; j < N; ++j) {
    const Range seg = share(n, j, N);
    seg_n[size_t(j)] = int(seg.size());
    seg_at[size_t(j)] = int(seg.first);
  }
  MPI_Allgatherv(part.data(), int(part.size()), MPI_FLOAT, out.data(), seg_n.data(), seg_at.data(), MPI_FLOAT,
                 MPI_COMM_WORLD);
#endif
  return out;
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
