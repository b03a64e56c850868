"""The informed user's PyTorch on a CPU (../shared/reference/perf_anchors.md), shared by every
PyTorch comparison in bench/: Debian python3-torch with OpenBLAS-OpenMP (not the reference BLAS),
torch.set_num_threads(threads) (torch picks 1 on some VMs), and glibc kept from handing large
temporaries back to the kernel (MALLOC_MMAP_THRESHOLD_ / MALLOC_TRIM_THRESHOLD_, PyTorch's own CPU
tuning advice; without them each reuse pays first-touch page faults and training steps run up to 5x
slower). The allocator variables are read when the process starts, so ensure_env() re-executes the
script once with whatever is missing.
"""
import os
import sys

OPENBLAS = "/usr/lib/x86_64-linux-gnu/openblas-openmp"
MALLOC = {"MALLOC_MMAP_THRESHOLD_": "1073741824", "MALLOC_TRIM_THRESHOLD_": "4294967296"}


def ensure_env():
    """Re-executes this Python script with OpenBLAS-OpenMP and the allocator variables if missing."""
    env = dict(os.environ)
    changed = False
    if os.path.isdir(OPENBLAS) and OPENBLAS not in env.get("LD_LIBRARY_PATH", ""):
        env["LD_LIBRARY_PATH"] = OPENBLAS + (":" + env["LD_LIBRARY_PATH"] if env.get("LD_LIBRARY_PATH") else "")
        changed = True
    for k, v in MALLOC.items():
        if k not in env:
            env[k] = v
            changed = True
    if changed:
        os.execve(sys.executable, [sys.executable] + sys.argv, env)


def describe(torch):
    """One line naming the configuration the timings were taken with."""
    blas = "OpenBLAS-OpenMP" if OPENBLAS in os.environ.get("LD_LIBRARY_PATH", "") else "default BLAS (!)"
    malloc = " ".join(f"{k}={os.environ.get(k, 'unset')}" for k in MALLOC)
    return f"PyTorch {torch.__version__}, {blas}, torch.set_num_threads({torch.get_num_threads()}), {malloc}"
