#!/usr/bin/env python3
"""Where a genudc profile's op time goes that no kernel covers (docs/kernels.md "Session 14: time outside
the kernels").

Usage: bench/trace_gaps.py X.json [--top N]    (X.json: GENUDC_PROFILE=X.json genudc bench train ...)

Two tables from the Chrome trace:
- outside: per op span (name, phase, GFLOP), the time in which no thread is inside any region, summed
  by the region that comes next ("before R"; "at the end": after the last one). Work without a region
  of its own: zeroing, copies, gradient adds, serial loops.
- idle: per region name, the time one thread had finished its share while the other still ran
  (the main thread's span ends before the region's barrier), both ways. A gap on the main thread alone
  (tid 1) counts both kinds. Regions that one thread enters alone (the per-item GEMMs of a batch-parallel
  loop) pair up arbitrarily there: read only the parallel regions' rows.
"""
import argparse
import bisect
import collections
import json


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trace")
    ap.add_argument("--top", type=int, default=20)
    a = ap.parse_args()
    with open(a.trace) as f:
        d = json.load(f)
    ev = [e for e in (d["traceEvents"] if isinstance(d, dict) else d) if e.get("ph") == "X"]
    ops = [e for e in ev if e.get("cat") == "op"]
    regions = sorted((e for e in ev if e.get("cat") not in ("op", "group")), key=lambda e: e["ts"])
    starts = [e["ts"] for e in regions]

    outside = collections.defaultdict(lambda: [0, 0.0, collections.Counter()])
    for o in ops:
        t0, t1 = o["ts"], o["ts"] + o["dur"]
        row = outside[(o["name"], o["args"].get("phase"), round(o["args"].get("gflop", 0), 1))]
        row[0] += 1
        row[1] += o["dur"]
        covered = t0
        for r in regions[bisect.bisect_left(starts, t0):bisect.bisect_right(starts, t1)]:
            if r["ts"] + r["dur"] > t1:
                continue
            if r["ts"] > covered:
                row[2]["before " + r["name"]] += r["ts"] - covered
            covered = max(covered, r["ts"] + r["dur"])
        if t1 > covered:
            row[2]["at the end"] += t1 - covered
    total = sum(sum(r[2].values()) for r in outside.values())
    print(f"outside every region: {total / 1000:.1f} ms (op: calls, op ms, then ms by what follows)")
    for key, (calls, dur, gaps) in sorted(outside.items(), key=lambda kv: -sum(kv[1][2].values()))[: a.top]:
        if not gaps:
            break
        parts = ", ".join(f"{n} {v / 1000:.1f}" for n, v in gaps.most_common(4))
        print(f"  {key[0]} {key[1]} {key[2]} GFLOP: {calls} calls, {dur / 1000:.1f} ms; {parts}")

    # idle: the same region's spans on two threads that overlap, matched by name in time order
    by_tid = collections.defaultdict(list)
    for r in regions:
        by_tid[r["tid"]].append(r)
    tids = sorted(by_tid)
    idle = collections.defaultdict(lambda: [0, 0.0, 0.0, 0.0])
    if len(tids) >= 2:
        other = by_tid[tids[1]]
        other_starts = [r["ts"] for r in other]
        for r in by_tid[tids[0]]:
            for m in other[bisect.bisect_left(other_starts, r["ts"] - r["dur"]):]:
                if m["ts"] > r["ts"] + r["dur"]:
                    break
                if m["name"] == r["name"] and m["ts"] < r["ts"] + r["dur"] and r["ts"] < m["ts"] + m["dur"]:
                    e0, e1 = r["ts"] + r["dur"], m["ts"] + m["dur"]
                    row = idle[r["name"]]
                    row[0] += 1
                    row[1] += max(0, e1 - e0)
                    row[2] += max(0, e0 - e1)
                    row[3] += max(e0, e1) - min(r["ts"], m["ts"])
                    break
    print(f"idle at a region's end (region: spans, tid {tids[0]} waits ms, the other waits ms, span ms)")
    for name, (n, w0, w1, span) in sorted(idle.items(), key=lambda kv: -(kv[1][1] + kv[1][2]))[: a.top]:
        print(f"  {name}: {n}, {w0 / 1000:.1f}, {w1 / 1000:.1f}, {span / 1000:.1f} ({100 * (w0 + w1) / span:.0f} %)")


if __name__ == "__main__":
    main()
