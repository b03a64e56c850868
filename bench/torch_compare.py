#!/usr/bin/python3
"""Runs `genudc bench ops --json` and the same shapes in PyTorch, case by case (a genudc process for
the case, then the case in PyTorch, so both sides run in the same state of the machine), and prints
PyTorch ms / genudc ms per op and pass (> 1: genudc is faster) and the state of the machine genudc
measured at the case's start: the core-to-core round trip (~60 or ~300 ns) and the 2-thread copy
bandwidth (~53 or ~100 GB/s) of the VM's two states (docs/kernels.md "Session 14: the stride-2
position effect": genudc's kernels run up to 2x slower in the second).

    LD_LIBRARY_PATH=/usr/lib/x86_64-linux-gnu/openblas-openmp /usr/bin/python3 bench/torch_compare.py \
        [--genudc build/genudc] [--threads 2] [--only NAME] [--repeats 5] [--markdown] [--clock cpu]
        [--precision bf16]

PyTorch is the informed user's configuration (bench/torch_setup.py): Debian python3-torch with
OpenBLAS-OpenMP, torch.set_num_threads(threads) and glibc's MALLOC_MMAP_THRESHOLD_ /
MALLOC_TRIM_THRESHOLD_ raised; the script re-executes itself with whatever of that is missing and
prints the configuration. Pass definitions match bench/bench_ops.cpp: fwdbwd =
forward + backward of every input that needs a gradient (not the Cin = 3 input layer's data).
--precision bf16 compares genudc's bf16 kernels (`genudc bench ops --precision bf16`: the conv3d and
GEMM cases) with PyTorch under torch.autocast("cpu", dtype=torch.bfloat16): the forward in autocast,
the backward outside it, as PyTorch's mixed-precision recipe does; fp32 leaves, bf16 operands.
"""
import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import torch_setup  # noqa: E402


def median_ms(fn, repeats, clock=time.perf_counter):
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append((clock() - t0) * 1e3)
    return statistics.median(times)


def torch_case(torch, rec, bf16=False):
    """Returns (fwd, fwdbwd) closures for one genudc record (under bf16 autocast if bf16)."""
    F = torch.nn.functional
    op = rec["op"]
    if op in ("conv3d", "upsample_conv3d"):
        n, cin, cout, k, s = rec["n"], rec["cin"], rec["cout"], rec["k"], rec["stride"]
        pad = 1 if k == 3 else 0
        x = torch.rand(n, cin, rec["d"], rec["h"], rec["w"]) * 2 - 1
        x.requires_grad_(cin > 3)
        w = (torch.rand(cout, cin, k, k, k) * 2 - 1).requires_grad_()
        b = (torch.rand(cout) * 2 - 1).requires_grad_()
        if op == "upsample_conv3d":
            f = lambda: F.conv3d(F.interpolate(x, scale_factor=2, mode="nearest"), w, b, s, pad)
        else:
            f = lambda: F.conv3d(x, w, b, s, pad)
        with torch.no_grad():
            gy = torch.rand_like(f())
    elif op == "attention":
        t, c, nb = rec["tokens"], rec["c"], rec["n"]  # nb = batch x heads
        q, k_, v = [(torch.rand(nb, c, t) * 2 - 1).requires_grad_() for _ in range(3)]
        scale = 1.0 / c ** 0.5

        def f():  # (B, Dh, T) channel-major, as genudc's kernel
            p = torch.softmax(torch.bmm(q.transpose(1, 2), k_) * scale, dim=-1)  # (B, T, T)
            return torch.bmm(v, p.transpose(1, 2))

        gy = torch.rand(nb, c, t)
    elif op in ("group_norm", "group_norm_silu"):
        x = (torch.rand(rec["n"], rec["c"], rec["d"], rec["h"], rec["w"]) * 2 - 1).requires_grad_()
        g = (torch.rand(rec["c"]) * 2 - 1).requires_grad_()
        be = (torch.rand(rec["c"]) * 2 - 1).requires_grad_()
        if op == "group_norm":
            f = lambda: F.group_norm(x, rec["groups"], g, be, 1e-5)
        else:
            f = lambda: F.silu(F.group_norm(x, rec["groups"], g, be, 1e-5))
        gy = torch.rand_like(x)
    elif op == "gemm":
        a = (torch.rand(rec["m"], rec["k"]) * 2 - 1).requires_grad_()
        bm = (torch.rand(rec["k"], rec["n"]) * 2 - 1).requires_grad_()
        f = lambda: a @ bm
        gy = torch.rand(rec["m"], rec["n"])
    else:
        return None

    def autocast():
        return torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16)

    def fwd():
        with torch.no_grad(), autocast():
            f()

    def fwdbwd():
        with autocast():
            y = f()
        y.backward(gy.to(y.dtype))

    return fwd, fwdbwd


def shape_str(rec):
    op = rec["op"]
    if op in ("conv3d", "upsample_conv3d"):
        up = "up2x+" if op == "upsample_conv3d" else ""
        n = f" n{rec['n']}" if rec["n"] > 1 else ""
        return f"{up}conv3d k{rec['k']} s{rec['stride']} {rec['cin']}->{rec['cout']} {rec['d']}^3{n}"
    if op == "attention":
        b = f" B={rec['n']}" if rec["n"] > 1 else ""
        return f"attention {rec['tokens']} tok C={rec['c']}{b}"
    if op.startswith("group_norm"):
        return f"{op} {rec['groups']}g {rec['c']}ch {rec['d']}^3"
    return f"gemm {rec['m']}x{rec['n']}x{rec['k']}"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--genudc", default=os.path.join(os.path.dirname(__file__), "..", "build", "genudc"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--only", default="")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--markdown", action="store_true", help="print a Markdown table")
    ap.add_argument("--clock", choices=["wall", "cpu"], default="wall",
                    help="cpu: both sides timed by their thread's CPU time, 1 thread (robust on a busy machine)")
    ap.add_argument("--precision", choices=["fp32", "bf16"], default="fp32",
                    help="bf16: genudc's bf16 kernels against PyTorch bf16 autocast (conv3d and GEMM cases)")
    args = ap.parse_args()
    bf16 = args.precision == "bf16"
    if args.clock == "cpu" and args.threads != 1:
        sys.exit("torch_compare.py: error: --clock cpu needs --threads 1")
    clock = time.thread_time if args.clock == "cpu" else time.perf_counter

    torch_setup.ensure_env()
    try:
        import torch
    except ImportError:
        sys.exit("torch_compare.py: error: PyTorch is not installed (apt-get install python3-torch libopenblas0-openmp)")
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    print(torch_setup.describe(torch))

    # One genudc process per case, the case's PyTorch passes right after it: this machine switches
    # between two states every few minutes (its vCPUs sharing an L3 or not), so timing all of genudc's
    # cases and then all of PyTorch's (minutes later) could compare the two sides in different states.
    # Each row shows the state its genudc process measured at start, the state both sides ran in.
    env = dict(os.environ, OMP_NUM_THREADS=str(args.threads))
    base = [args.genudc, "bench", "ops", "--threads", str(args.threads)]
    listing = subprocess.run(base + ["--list"] + (["--only", args.only] if args.only else []),
                             capture_output=True, text=True, env=env)
    if listing.returncode != 0:
        sys.exit(f"torch_compare.py: error: {' '.join(base)} --list failed:\n{listing.stderr}")
    rows, peaks = [], []
    peak_name = "bf16" if bf16 else "FMA"  # bf16: "% peak" is of the vdpbf16ps peak
    for name in listing.stdout.split():
        with tempfile.TemporaryDirectory() as tmp:
            out_json = os.path.join(tmp, "genudc.json")
            cmd = base + ["--repeats", str(args.repeats), "--json", out_json, "--clock", args.clock,
                          "--precision", args.precision, "--only", name, "--exact"]
            run = subprocess.run(cmd, capture_output=True, text=True, env=env)
            if run.returncode != 0:
                sys.exit(f"torch_compare.py: error: {' '.join(cmd)} failed:\n{run.stderr}")
            sys.stderr.write(run.stdout)
            records = json.load(open(out_json))
        peak = float(re.search(rf"{peak_name} peak ([0-9.]+)", run.stdout).group(1))
        copy_gbs = float(re.search(r"copy bandwidth ([0-9.]+)", run.stdout).group(1))
        trip_ns = re.search(r"core round trip (\S+) ns", run.stdout).group(1)
        peaks.append(peak)
        fns = torch_case(torch, records[0], bf16) if records else None
        if fns is None:
            continue
        for rec in records:
            t_ms = median_ms(fns[0] if rec["pass"] == "fwd" else fns[1], args.repeats, clock)
            pct = f"{100 * rec['gflops'] / peak:.0f}%" if "gbs" not in rec else f"{rec['gbs']:.1f} GB/s"
            rows.append((shape_str(rec), rec["pass"], rec["ms"], t_ms, t_ms / rec["ms"], pct, copy_gbs, trip_ns))
        del fns  # the case's PyTorch tensors go, as genudc's do at the end of its process
    peak = statistics.median(peaks)

    print(f"threads={args.threads} clock={args.clock} precision={args.precision}  genudc {peak_name} peak {peak:.0f} "
          f"GFLOP/s  {torch_setup.describe(torch)}" + ("  (torch: autocast bf16)" if bf16 else ""))
    print("case by case: a genudc process, then the same case in PyTorch (both in the same machine state); the state "
          "at the case's start: trip = core round trip (~60 or ~300 ns), copy = genudc's copy bandwidth (2 threads: ~53 or ~100 GB/s)")
    if args.markdown:
        print("| op | pass | genudc ms | PyTorch ms | PyTorch / genudc | genudc % of peak | trip ns | copy GB/s |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(f"| {r[0]} | {r[1]} | {r[2]:.2f} | {r[3]:.2f} | {r[4]:.2f}x | {r[5]} | {r[7]} | {r[6]:.0f} |")
    else:
        print(f"{'op':42} {'pass':7} {'genudc ms':>10} {'torch ms':>10} {'torch/genudc':>13} {'% peak':>10} {'trip ns':>8} "
              f"{'copy GB/s':>10}")
        for r in rows:
            print(f"{r[0]:42} {r[1]:7} {r[2]:10.2f} {r[3]:10.2f} {r[4]:12.2f}x {r[5]:>10} {r[7]:>8} {r[6]:10.0f}")


if __name__ == "__main__":
    main()
