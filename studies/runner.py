"""One training run of a study: rest.py (or studies/variants.py) in its own process and a fresh run folder."""

import os
import shutil
import subprocess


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
