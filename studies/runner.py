"""What the studies share: one training run (rest.py, or studies/variants.py, in its own process and its own run
folder, resumed where a stopped study left it), and running a study's jobs, each printing its status line as it
ends."""

import hashlib
import json
import os
import shutil
import subprocess
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STARTED = "study_command.json"  # in a run folder: the command that started the run, and rest.py's blob id


def rest_version():
    """rest.py's git blob id (`git hash-object rest.py`): which code a run was trained with."""
    source = (ROOT / "rest.py").read_bytes()
    return hashlib.sha1(b"blob %d\0" % len(source) + source).hexdigest()


def start_or_resume(command, run_dir, resume):
    """The command that trains the run in run_dir. With resume (a study's --skip-existing), where run_dir holds a
    checkpoint of a run started by this very command with this rest.py (a study stopped in the middle of it),
    `--resume run_dir`: rest.py goes on from its last checkpoint exactly as if it had not stopped. Otherwise
    run_dir is emptied and `command` starts afresh (STARTED records it). The interpreter, command[0], may differ."""
    started = dict(command=command[1:], rest_py=rest_version())
    path = os.path.join(run_dir, STARTED)
    if resume and os.path.isfile(os.path.join(run_dir, "checkpoint.pt")) and os.path.isfile(path):
        with open(path) as f:
            if json.load(f) == started:
                return command[:2] + ["--resume", run_dir]
    shutil.rmtree(run_dir, ignore_errors=True)
    os.makedirs(run_dir)
    with open(path, "w") as f:
        json.dump(started, f)
    return command


def train(command, run_dir):
    """Run `command` (one torch thread) with its output added to run_dir/stdout.log; its exit status."""
    with open(os.path.join(run_dir, "stdout.log"), "a") as log:
        return subprocess.run(command, stdout=log, stderr=subprocess.STDOUT,
                              env={**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}).returncode


def run_in_folder(command, run_dir, what, resume):
    """Train the run of `command` in run_dir (start_or_resume, resume as it takes it), its output in
    run_dir/stdout.log. Where it exited 0, the fields its entry adds: {"resumed": True} for a run that went on from a
    stopped study's checkpoint (its seconds count from there), else {}; where it failed, None, after printing `what`
    and the log's tail."""
    command = start_or_resume(command, run_dir, resume)
    code = train(command, run_dir)
    if code != 0:
        return print_failure(what, code, run_dir)
    return {"resumed": True} if "--resume" in command else {}


def print_failure(what, code, run_dir):
    """Print that the run `what` failed with exit status `code`, and the end of its log; None (no entry)."""
    with open(os.path.join(run_dir, "stdout.log")) as log:
        print(f"FAILED {what} (exit {code}):\n{log.read()[-3000:]}", flush=True)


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
