// genudc profiler: per-op time, calls, flops and bytes, forward and backward apart, as a sorted table,
// plus a Chrome trace (Perfetto, chrome://tracing) with one span per op and one per thread of each
// OpenMP region of the big kernels.
//
// Off by default, and then free: every hook is one relaxed load of a global flag. On for a whole
// command with GENUDC_PROFILE=FILE.json (cli/main.cpp: start_from_env / finish_from_env), or for the
// timed steps of `genudc bench train --profile FILE.json`.
//
// Hooks (all thread-safe; each thread logs into its own buffer):
//   OpScope     at the top of every public op (tensor/ops/*) and around every backward closure
//               (run_backward): the table's rows, by (name, phase). An op called inside another op
//               (the muls of div's backward, a contiguous() copy inside conv3d) is folded into the
//               outer one: its time, flops, bytes and allocations count for the outer row; it keeps
//               its own span in the trace.
//   GroupScope  a span that sets the phase of the ops inside it (backward, optimizer, a train step).
//               Its row counts only its own time outside the rows inside it: the tape walk of
//               backward, the module glue of a step.
//   Region      on each thread of an OpenMP parallel region: a trace span only (load balance).
//   add_flops / add_bytes / note_alloc: credited to the calling thread's innermost scope.
#pragma once
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace genudc::profiler {

enum class Phase : uint8_t { forward, backward, optimizer };
const char* phase_name(Phase p);  // "fwd", "bwd", "optim"

namespace detail {
extern std::atomic<bool> g_on;
enum class Kind : uint8_t { op, group, region };
// One active scope, on the C++ stack of the thread that opened it. Uninitialised while profiling is
// off (only `name` is set), so a closed hook costs nothing but the flag test.
struct Frame {
  const char* name = nullptr;
  Kind kind;
  Phase phase, saved_phase;
  int64_t t0_ns, covered_ns;  // covered: time of the rows nested directly inside (their own rows)
  double flops, bytes, fresh_bytes;
  int64_t allocs;
  Frame* parent;
};
void begin(Frame& f, const char* name, Kind kind, const Phase* set_phase);
void end(Frame& f);
void add(double flops, double bytes);
void alloc(size_t bytes, bool fresh);
}  // namespace detail

inline bool on() { return detail::g_on.load(std::memory_order_relaxed); }

// What the three scopes share: the frame, closed on destruction when it was opened.
class Scope {
 public:
  ~Scope() {
    if (f_.name) detail::end(f_);
  }
  Scope(const Scope&) = delete;
  Scope& operator=(const Scope&) = delete;

 protected:
  Scope() = default;
  detail::Frame f_;
};

class OpScope : public Scope {
 public:
  explicit OpScope(const char* name) {
    if (on()) detail::begin(f_, name, detail::Kind::op, nullptr);
  }
};

class GroupScope : public Scope {
 public:
  GroupScope(const char* name, Phase phase) {
    if (on()) detail::begin(f_, name, detail::Kind::group, &phase);
  }
};

// One span per thread of an OpenMP region, without touching the loop: declare it before the region
// and name it in the pragma, `#pragma omp parallel for schedule(...) firstprivate(region)`. The
// declared object is only a template; each thread's copy (made as the thread enters the region)
// opens that thread's span, and its destruction, when the thread's share of the loop is done (GCC
// runs it before the closing barrier), closes it: the spans show the load balance.
class Region : public Scope {
 public:
  explicit Region(const char* name) : name_(name) {}
  Region(const Region& t) : Scope(), name_(t.name_) {
    if (on()) detail::begin(f_, name_, detail::Kind::region, nullptr);
  }
  Region& operator=(const Region&) = delete;

 private:
  const char* name_;
};

inline void add_flops(double flops) {
  if (on()) detail::add(flops, 0);
}
inline void add_bytes(double bytes) {
  if (on()) detail::add(0, bytes);
}
// Bytes read plus written by an element-wise pass over `floats` float32 values.
inline void add_float_traffic(double floats) { add_bytes(4.0 * floats); }
inline void note_alloc(size_t bytes, bool fresh) {  // fresh: not served by the allocator's cache
  if (on()) detail::alloc(bytes, fresh);
}

// ---------------------------------------------------------------- control and results

void start();  // drops what was logged, restarts the wall clock, turns profiling on
void stop();   // turns it off; what was logged stays for report() / trace_json()

struct Row {
  std::string name;
  Phase phase = Phase::forward;
  bool group = false;
  int64_t calls = 0, allocs = 0;
  double seconds = 0, flops = 0, bytes = 0, fresh_bytes = 0;
};
// An op called directly inside a row's op (the rows count its time already): where a row's time goes.
struct Inside {
  std::string outer, name;
  Phase phase = Phase::forward;  // the outer row's
  int64_t calls = 0;
  double seconds = 0;
};
struct Report {
  std::vector<Row> rows;  // merged over threads, by time, longest first
  std::vector<Inside> inside;  // the same order
  double wall_seconds = 0;  // from start() to stop() (or to now while on)
  int64_t dropped_spans = 0;  // trace spans beyond the per-thread cap (the rows are complete)
};
Report report();
std::string format_table(const Report& r, const std::string& title);
std::string trace_json(const std::string& title);

// FILE.json -> FILE.txt: where the table goes beside the trace.
std::string table_path(const std::string& trace_path);
// Throws std::runtime_error "<what>=<path>: <problem>" unless `path` ends in .json and can be written
// (its folder exists and is writable, and it is not a folder itself).
void check_output_path(const std::string& what, const std::string& path);
// Stops profiling, writes the trace to `trace_path` and the table to table_path() (both atomically)
// and prints the table on stderr.
void write_outputs(const std::string& trace_path, const std::string& title);

// GENUDC_PROFILE=FILE.json: validates it (throws as check_output_path), and starts profiling. Under
// mpirun each rank writes FILE-rankR.json. Returns false when the variable is unset or empty.
bool start_from_env(const std::string& title);
// Writes the outputs of the session start_from_env began (no-op without one).
void finish_from_env();
// The trace path of that session ("" without one), and a way to drop it without writing (a parent
// process that hands profiling over to its children).
std::string env_session_path();
void cancel_env_session();

}  // namespace genudc::profiler
