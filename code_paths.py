"""Fixed numerical code paths: the same seed gives the same numbers on every x86-64 CPU with AVX2, Intel or AMD.

numpy, torch and MKL each pick their kernels for the CPU at hand: an AVX-512 CPU adds and rounds in another order
than an AVX2 one, and MKL has branches of its own per CPU maker (on an AMD CPU it runs none of its Intel branches,
AVX2 included, but its own choice), so the same seed would train to other numbers on another machine. Imported
before numpy and torch (rest.py, mazes.py and gridworld.py import it first), this module fixes torch's and numpy's
kernels to their AVX2 paths, which every x86-64 server and laptop CPU of the last decade has, MKL to its COMPATIBLE
branch (SSE2 without the approximate rcpps/rsqrtps: the one fixed branch MKL runs on every maker's CPU), numpy's
OpenBLAS to its Haswell (AVX2) kernels, and torch to one thread: its parallel reductions add in an order that
depends on the thread count. A CPU without AVX2, or another architecture, runs other kernels; rest.py then says in
one line that its numbers may differ.

One kernel stays apart even so: torch's CPU sqrt (of float32 and float64 tensors) is MKL's vector-math square root,
whose COMPATIBLE branch starts from the CPU's approximate rsqrtps, which Intel and AMD CPUs round differently (it is
not exact: about one float32 root in six is one unit in the last place off). So the training code never calls
torch.sqrt, nor MKL's other vector-math functions that start from an approximation (tan, atan, asin, acos, log2,
log10): its normalisers multiply by torch.rsqrt, an IEEE square root and division, the same on every CPU.
tests/test_code_paths.py holds rest.py to both.

    REST_NATIVE_CODE_PATHS=1 python rest.py ...   # let each library choose (faster on some CPUs; numbers may differ)

Every eval.json records the paths its run used (`code_paths`).
"""

import os
import platform
import sys

FIXED = {
    "ATEN_CPU_CAPABILITY": "avx2",  # torch's vectorised kernels: AVX2, not AVX-512
    # MKL's conditional numerical reproducibility: its SSE2 branch without the approximate rcpps/rsqrtps, the one
    # branch besides AUTO that MKL runs on AMD CPUs too (there, AVX2 falls back to AUTO: other numbers than Intel's)
    "MKL_CBWR": "COMPATIBLE",
    "OPENBLAS_CORETYPE": "Haswell",  # numpy's OpenBLAS: its AVX2 kernels (by itself SkylakeX on AVX-512 CPUs)
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",  # numpy's dispatch: up to AVX2 and FMA3
    "OMP_NUM_THREADS": "1",  # torch's and MKL's threads: one, so that no sum depends on a thread count
    "MKL_NUM_THREADS": "1",
}
NATIVE = os.environ.get("REST_NATIVE_CODE_PATHS") == "1"
LATE = "numpy" in sys.modules  # numpy (and its OpenBLAS) chose their kernels already: imported before this module
if not NATIVE:
    os.environ.update(FIXED)


def in_use():
    """The code paths of this process, as eval.json records them."""
    import numpy as np
    import torch
    features = np._core._multiarray_umath.__cpu_features__
    return dict(fixed=not NATIVE and not LATE and torch.get_num_threads() == 1 and portable(),
                machine=platform.machine(), cpu=cpu_name(),
                torch_cpu_capability=torch.backends.cpu.get_cpu_capability(), torch_threads=torch.get_num_threads(),
                numpy_dispatch=[name for name in np._core._multiarray_umath.__cpu_dispatch__ if features.get(name)],
                **{name: os.environ.get(name) for name in FIXED})


def cpu_name():
    """The CPU's model name (Linux's /proc/cpuinfo; elsewhere what platform knows): which CPU a run's numbers are of."""
    try:
        with open("/proc/cpuinfo") as f:
            return next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), "")
    except OSError:
        return platform.processor()


def describe():
    """One phrase for a note: why this process's paths are not the fixed ones."""
    import torch
    if NATIVE:
        return "REST_NATIVE_CODE_PATHS=1"
    if LATE:
        return "numpy was imported before code_paths"
    return f"{platform.machine()}, torch kernels {torch.backends.cpu.get_cpu_capability()}, not AVX2"


def settle():
    """A run's start: one torch thread whatever the process was started with (a thread count changes sums), and a
    note on stderr where the paths are not the fixed ones."""
    import torch
    if not NATIVE:
        torch.set_num_threads(1)
    if not portable() or NATIVE or LATE:
        print(f"note: this run's numerical code paths are not the fixed AVX2 ones ({describe()}): the same seed may "
              "give other numbers on another CPU", file=sys.stderr)


def portable():
    """Whether the fixed paths are the ones every AVX2 x86-64 CPU runs: this CPU has AVX2 and the settings took."""
    import torch
    return platform.machine() in ("x86_64", "AMD64") and torch.backends.cpu.get_cpu_capability() == "AVX2"
