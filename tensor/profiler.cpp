#include "profiler.h"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <tuple>

#include "cpu.h"
#include "distributed.h"
#include "fileio.h"

namespace genudc::profiler {

const char* phase_name(Phase p) {
  switch (p) {
    case Phase::forward: return "fwd";
    case Phase::backward: return "bwd";
    case Phase::optimizer: return "optim";
  }
  return "?";
}

namespace detail {

std::atomic<bool> g_on{false};

namespace {

constexpr size_t kMaxSpansPerThread = size_t(1) << 20;  // ~56 MiB of trace per thread at most

int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

struct Span {
  const char* name;
  int64_t t0_ns, dur_ns;
  double flops, bytes;
  int omp_thread;
  Kind kind;
  Phase phase;
};

struct Key {
  const char* name;
  Phase phase;
  bool group;
  bool operator<(const Key& o) const { return std::tie(name, phase, group) < std::tie(o.name, o.phase, o.group); }
};

// One thread's log. Written by its thread only, under `mu` so that a report from another thread
// reads a consistent state.
struct ThreadLog {
  std::mutex mu;
  int tid = 0;  // 1, 2, ... in order of first use
  std::vector<Span> spans;
  int64_t dropped = 0;
  std::map<Key, Row> rows;  // Row::name unset here; the key holds it
  std::map<std::pair<Key, const char*>, Inside> inside;  // (outer row, op called in it); names unset
};

struct Registry {
  std::mutex mu;
  std::vector<std::shared_ptr<ThreadLog>> logs;  // never shrinks: a log outlives its thread
  std::atomic<int64_t> start_ns{0}, stop_ns{0};
};
Registry& registry() {
  static Registry* r = new Registry();  // never destroyed: threads may log during static destruction
  return *r;
}

thread_local ThreadLog* t_log = nullptr;
thread_local Frame* t_top = nullptr;  // innermost open op or group scope of this thread
thread_local Phase t_phase = Phase::forward;

ThreadLog& my_log() {
  if (!t_log) {
    auto log = std::make_shared<ThreadLog>();
    Registry& r = registry();
    std::lock_guard<std::mutex> lock(r.mu);
    log->tid = int(r.logs.size()) + 1;
    r.logs.push_back(log);
    t_log = log.get();
  }
  return *t_log;
}

}  // namespace

void begin(Frame& f, const char* name, Kind kind, const Phase* set_phase) {
  f.name = name;
  f.kind = kind;
  f.saved_phase = t_phase;
  if (set_phase) t_phase = *set_phase;
  f.phase = t_phase;
  f.covered_ns = 0;
  f.flops = f.bytes = f.fresh_bytes = 0;
  f.allocs = 0;
  f.parent = nullptr;
  if (kind != Kind::region) {  // regions run on worker threads: they take no flops, bytes or rows
    f.parent = t_top;
    t_top = &f;
  }
  f.t0_ns = now_ns();
}

void end(Frame& f) {
  const int64_t dur = now_ns() - f.t0_ns;
  ThreadLog& log = my_log();
  const bool folded = f.kind == Kind::op && f.parent && f.parent->kind == Kind::op;
  if (f.kind != Kind::region) {
    t_top = f.parent;
    t_phase = f.saved_phase;
  }
  std::lock_guard<std::mutex> lock(log.mu);
  if (log.spans.size() < kMaxSpansPerThread)
    log.spans.push_back({f.name, f.t0_ns, dur, f.flops, f.bytes, f.kind == Kind::region ? omp_get_thread_num() : -1,
                         f.kind, f.phase});
  else
    ++log.dropped;
  if (f.kind == Kind::region) return;
  if (folded) {  // the outer op's row takes it all
    const Frame* outer = f.parent;
    while (outer->parent && outer->parent->kind == Kind::op) outer = outer->parent;
    if (outer == f.parent) {  // a direct child: deeper ones are inside it already
      Inside& in = log.inside[{Key{outer->name, outer->phase, false}, f.name}];
      ++in.calls;
      in.seconds += double(dur) * 1e-9;
    }
    f.parent->flops += f.flops;
    f.parent->bytes += f.bytes;
    f.parent->allocs += f.allocs;
    f.parent->fresh_bytes += f.fresh_bytes;
    return;
  }
  Row& row = log.rows[{f.name, f.phase, f.kind == Kind::group}];
  ++row.calls;
  row.seconds += double(dur - f.covered_ns) * 1e-9;
  row.flops += f.flops;
  row.bytes += f.bytes;
  row.allocs += f.allocs;
  row.fresh_bytes += f.fresh_bytes;
  if (f.parent) f.parent->covered_ns += dur;
}

void add(double flops, double bytes) {
  if (Frame* f = t_top) {
    f->flops += flops;
    f->bytes += bytes;
  }
}

void alloc(size_t bytes, bool fresh) {
  if (Frame* f = t_top) {
    ++f->allocs;
    if (fresh) f->fresh_bytes += double(bytes);
  }
}

// Calls `visit(log)` for every thread's log, each under its lock.
template <class F>
void for_each_log(F visit) {
  Registry& r = registry();
  std::lock_guard<std::mutex> lock(r.mu);
  for (const auto& log : r.logs) {
    std::lock_guard<std::mutex> log_lock(log->mu);
    visit(*log);
  }
}

}  // namespace detail

using namespace detail;

void start() {
  g_on.store(false);
  for_each_log([](ThreadLog& log) {
    log.spans.clear();
    log.rows.clear();
    log.inside.clear();
    log.dropped = 0;
  });
  registry().start_ns = now_ns();
  registry().stop_ns = 0;
  g_on.store(true);
}

void stop() {
  if (g_on.exchange(false)) registry().stop_ns = now_ns();
}

Report report() {
  Report rep;
  std::map<std::tuple<std::string, Phase, bool>, Row> merged;  // by name text: one op, one row
  std::map<std::tuple<std::string, Phase, std::string>, Inside> inside;
  for_each_log([&](ThreadLog& log) {
    for (const auto& [key, in] : log.inside) {
      Inside& m = inside[{key.first.name, key.first.phase, key.second}];
      m.calls += in.calls;
      m.seconds += in.seconds;
    }
    rep.dropped_spans += log.dropped;
    for (const auto& [key, row] : log.rows) {
      Row& m = merged[{key.name, key.phase, key.group}];
      m.calls += row.calls;
      m.allocs += row.allocs;
      m.seconds += row.seconds;
      m.flops += row.flops;
      m.bytes += row.bytes;
      m.fresh_bytes += row.fresh_bytes;
    }
  });
  for (auto& [key, row] : merged) {
    row.name = std::get<0>(key);
    row.phase = std::get<1>(key);
    row.group = std::get<2>(key);
    rep.rows.push_back(row);
  }
  for (auto& [key, in] : inside) {
    std::tie(in.outer, in.phase, in.name) = key;
    rep.inside.push_back(in);
  }
  const auto longer = [](const auto& a, const auto& b) { return a.seconds > b.seconds; };
  std::stable_sort(rep.rows.begin(), rep.rows.end(), longer);
  std::stable_sort(rep.inside.begin(), rep.inside.end(), longer);
  const Registry& r = registry();
  const int64_t stop_ns = r.stop_ns ? r.stop_ns.load() : now_ns();
  rep.wall_seconds = double(stop_ns - r.start_ns) * 1e-9;
  return rep;
}

std::string format_table(const Report& r, const std::string& title) {
  char line[256];
  std::snprintf(line, sizeof line, ": %.3f s wall, %d threads\n", r.wall_seconds, num_threads());
  std::string out = "genudc profile: " + printable(title) + line;
  std::snprintf(line, sizeof line, "%-28s %-5s %8s %10s %6s %10s %8s %7s %8s %8s\n", "op", "phase", "calls",
                "total ms", "share", "us/call", "GFLOP/s", "GB/s", "allocs", "new MiB");
  out += line;
  double in_rows = 0;
  for (const Row& row : r.rows) {
    in_rows += row.seconds;
    const std::string name = row.group ? row.name + " *" : row.name;
    const double s = row.seconds > 0 ? row.seconds : 1e-30;
    char gf[16] = "-", gb[16] = "-";
    if (row.flops > 0) std::snprintf(gf, sizeof gf, "%.1f", row.flops / s * 1e-9);
    if (row.bytes > 0) std::snprintf(gb, sizeof gb, "%.2f", row.bytes / s * 1e-9);
    std::snprintf(line, sizeof line, "%-28s %-5s %8lld %10.2f %5.1f%% %10.1f %8s %7s %8lld %8.1f\n", name.c_str(),
                  phase_name(row.phase), (long long)row.calls, row.seconds * 1e3,
                  r.wall_seconds > 0 ? 100 * row.seconds / r.wall_seconds : 0.0, row.seconds / double(row.calls) * 1e6,
                  gf, gb, (long long)row.allocs, row.fresh_bytes / (1 << 20));
    out += line;
  }
  const double outside = std::max(0.0, r.wall_seconds - in_rows);
  std::snprintf(line, sizeof line, "%-28s %-5s %8s %10.2f %5.1f%%\n", "(outside every scope)", "", "", outside * 1e3,
                r.wall_seconds > 0 ? 100 * outside / r.wall_seconds : 0.0);
  out += line;
  if (!r.inside.empty()) out += "inside the rows: ops called by a row's op (already counted in its row)\n";
  for (size_t i = 0; i < r.inside.size() && i < 12; ++i) {
    const Inside& in = r.inside[i];
    const std::string what = in.outer + " " + phase_name(in.phase) + " > " + in.name;
    std::snprintf(line, sizeof line, "  %-40s %8lld calls %10.2f ms %5.1f%%\n", what.c_str(), (long long)in.calls,
                  in.seconds * 1e3, r.wall_seconds > 0 ? 100 * in.seconds / r.wall_seconds : 0.0);
    out += line;
  }
  out += "* group: its own time outside the ops inside it (backward: the tape walk; train step: module glue)\n";
  out += "share: of the wall time above; ops nested in ops count for the outer op; bytes: tensor traffic the op "
         "reports; allocs / new MiB: tensor allocations, and bytes not served by the allocator's cache\n";
  if (r.dropped_spans > 0)
    out += "trace: " + std::to_string(r.dropped_spans) + " spans beyond the per-thread cap were left out\n";
  return out;
}

namespace {

// Names are string literals of the code: no character needs escaping but these two.
std::string json_string(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += (static_cast<unsigned char>(c) < 0x20) ? '?' : c;
  }
  return out + "\"";
}

}  // namespace

std::string trace_json(const std::string& title) {
  const int pid = int(getpid());
  const int64_t t_start = registry().start_ns;
  std::string out = "{\"displayTimeUnit\":\"ms\",\"traceEvents\":[\n";
  char buf[512];
  std::snprintf(buf, sizeof buf, "{\"name\":\"process_name\",\"ph\":\"M\",\"pid\":%d,\"tid\":0,\"args\":{\"name\":%s}}",
                pid, json_string("genudc " + title).c_str());
  out += buf;
  for_each_log([&](ThreadLog& log) {
    std::snprintf(buf, sizeof buf,
                  ",\n{\"name\":\"thread_name\",\"ph\":\"M\",\"pid\":%d,\"tid\":%d,\"args\":{\"name\":\"thread %d\"}}",
                  pid, log.tid, log.tid);
    out += buf;
    for (const Span& s : log.spans) {
      if (s.t0_ns < t_start) continue;  // opened before start()
      static const char* const kCat[] = {"op", "group", "omp"};
      char args[160];
      if (s.kind == Kind::region)
        std::snprintf(args, sizeof args, "{\"omp_thread\":%d}", s.omp_thread);
      else
        std::snprintf(args, sizeof args, "{\"phase\":\"%s\",\"gflop\":%.6g,\"mb\":%.6g}", phase_name(s.phase),
                      s.flops * 1e-9, s.bytes / (1 << 20));
      std::snprintf(buf, sizeof buf,
                    ",\n{\"name\":%s,\"cat\":\"%s\",\"ph\":\"X\",\"ts\":%.3f,\"dur\":%.3f,\"pid\":%d,\"tid\":%d,"
                    "\"args\":%s}",
                    json_string(s.name).c_str(), kCat[int(s.kind)], double(s.t0_ns - t_start) * 1e-3,
                    double(s.dur_ns) * 1e-3, pid, log.tid, args);
      out += buf;
    }
  });
  return out + "\n]}\n";
}

std::string table_path(const std::string& trace_path) {
  return trace_path.substr(0, trace_path.size() - std::string(".json").size()) + ".txt";
}

void check_output_path(const std::string& what, const std::string& path) {
  namespace fs = std::filesystem;
  const auto fail = [&](const std::string& problem) {
    throw std::runtime_error(printable(what + "=" + path + ": " + problem));
  };
  if (path.size() <= 5 || path.compare(path.size() - 5, 5, ".json") != 0)
    fail("the trace file must end in .json (the table goes beside it, as .txt)");
  std::error_code ec;
  if (fs::is_directory(path, ec)) fail("is a folder");
  const fs::path folder = fs::path(path).has_parent_path() ? fs::path(path).parent_path() : fs::path(".");
  if (!fs::is_directory(folder, ec)) fail("folder " + folder.string() + " does not exist");
  if (access(folder.c_str(), W_OK) != 0) fail("folder " + folder.string() + " is not writable");
}

void write_outputs(const std::string& trace_path, const std::string& title) {
  stop();
  const std::string table = format_table(report(), title);
  write_file_atomic(trace_path, trace_json(title));
  write_file_atomic(table_path(trace_path), table);
  std::fprintf(stderr, "%strace: %s (Perfetto / chrome://tracing), table: %s\n", table.c_str(), trace_path.c_str(),
               table_path(trace_path).c_str());
}

namespace {
std::string g_env_path, g_env_title;  // the GENUDC_PROFILE session (main thread only)
}

bool start_from_env(const std::string& title) {
  const char* v = std::getenv("GENUDC_PROFILE");
  if (!v || !*v) return false;
  std::string path = v;
  check_output_path("GENUDC_PROFILE", path);
  if (dist::size() > 1) path = path.substr(0, path.size() - 5) + "-rank" + std::to_string(dist::rank()) + ".json";
  g_env_path = path;
  g_env_title = title;
  start();
  return true;
}

void finish_from_env() {
  if (g_env_path.empty()) return;
  const std::string path = g_env_path;
  g_env_path.clear();
  write_outputs(path, g_env_title);
}

std::string env_session_path() { return g_env_path; }

void cancel_env_session() {
  g_env_path.clear();
  stop();
}

}  // namespace genudc::profiler
