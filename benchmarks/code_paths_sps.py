"""What the fixed numerical code paths cost (code_paths.py): the same rest.py run timed alternately with the fixed
paths and with each library's own choice (REST_NATIVE_CODE_PATHS=1), each run a process of its own.

    python benchmarks/code_paths_sps.py                                   # ReST on DoorMaze, 400k steps, 3 pairs
    python benchmarks/code_paths_sps.py --flags="--env-id Hopper-v4 --total-timesteps 100000"

Prints each pair's wall times and the ratio fixed / native (median and range over the pairs). The difference is
mostly MKL's: its COMPATIBLE branch (SSE2) in place of the one it picks for the CPU; on an AVX-512 CPU it is also
the wider vectors given up.
"""

import os
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import runs  # noqa: E402
from studies.plumbing.runner import rest_flags  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@dataclass
class Options:
    flags: str = "--env-id DoorMaze-v0 --total-timesteps 400000"  # the rest.py run to time
    repeats: int = 3  # pairs of runs (fixed, native), alternated


def timed(flags, folder, native):
    env = {**os.environ, "REST_NATIVE_CODE_PATHS": "1" if native else "0"}
    started = time.perf_counter()
    done = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), *flags, "--runs-dir", folder,
                           "--run-name", f"{'native' if native else 'fixed'}-{time.monotonic_ns()}"], env=env,
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    if done.returncode != 0:
        runs.fail(f"the run of --flags {shlex.join(flags)!r} failed: {(done.stderr.strip().splitlines() or ['?'])[-1]}")
    return time.perf_counter() - started


if __name__ == "__main__":
    options = runs.parse(Options, sys.argv[1:], description=__doc__)
    if options.repeats < 1:
        runs.fail(f"--repeats {options.repeats} must be at least 1")
    flags, ratios = rest_flags(options.flags, "--flags"), []
    with tempfile.TemporaryDirectory() as folder:
        for pair in range(options.repeats):
            fixed, native = timed(flags, folder, False), timed(flags, folder, True)
            ratios.append(fixed / native)
            print(f"pair {pair + 1}: fixed {fixed:.1f} s, native {native:.1f} s, ratio {ratios[-1]:.3f}", flush=True)
    print(f"{options.flags}: fixed / native wall time {np.median(ratios):.3f} (median of {len(ratios)}; "
          f"{min(ratios):.3f}-{max(ratios):.3f})")
