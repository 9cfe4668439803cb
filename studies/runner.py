"""What the studies share: one training run (rest.py, or studies/variants.py, in its own process and a fresh run
folder), and running a study's jobs, each printing its status line as it ends."""

import os
import shutil
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor


def run_afresh(command, run_dir, what):
    """Empty run_dir, run `command` there with one torch thread, its output in run_dir/stdout.log. True where it
    exited 0; else False, after printing `what` and the log's tail."""
    shutil.rmtree(run_dir, ignore_errors=True)
    os.makedirs(run_dir)
    with open(os.path.join(run_dir, "stdout.log"), "w") as log:
        code = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT,
                              env={**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}).returncode
    if code != 0:
        with open(os.path.join(run_dir, "stdout.log")) as log:
            print(f"FAILED {what} (exit {code}):\n{log.read()[-3000:]}", flush=True)
    return code == 0


def reporting(run, status_line):
    """A job: run(spec) -> (result, reused), then the spec's status line, with its time or "reused"."""
    def job(spec):
        started = time.time()
        result, reused = run(spec)
        print(status_line(spec, result, "reused" if reused else f"{time.time() - started:.0f}s"), end="", flush=True)
        return result, reused
    return job


def run_jobs(jobs, job, workers):
    """job(spec) for every spec, `workers` at a time (threads: each run is a process of its own), in the jobs' order."""
    with ThreadPoolExecutor(workers) as pool:
        return list(pool.map(job, jobs))


def finished_and_failed(jobs, results, fields):
    """The finished jobs' entries, each marked reused or not, and the failed jobs, named by `fields` of their spec."""
    runs = [dict(entry, reused=reused) for entry, reused in results if entry is not None]
    failed = [dict(zip(fields, spec)) for spec, (entry, _) in zip(jobs, results) if entry is None]
    return runs, failed
