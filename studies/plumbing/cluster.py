"""The studies' --ray-address: each rest.py run as one Ray task on a cluster (docs/cluster.md).

A task starts the driver's command (its python, its rest.py: every node has the repository and its
.venv at the same paths, as on a shared file system) in a fresh folder on its node, and returns the
run folder's files (eval.json, the figure, training_visitation.npy, checkpoint.pt, stdout.log, the
TensorBoard log). The driver writes them into the run folder the local mode would have written, so
everything after training reads the same files either way. Ray is imported only here, and only when
a study is given --ray-address (requirements-ray.txt).
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time


def resources(command, cpus_per_run):
    """What one run's task asks of the cluster: its CPUs, and a GPU when rest.py is given --cuda."""
    return dict(num_cpus=cpus_per_run, num_gpus=1 if "--cuda" in command else 0)


def train(command, directory, threads):
    """One run on whichever node Ray chose: `command` writes its run folder at `directory`, relative to
    the working folder. Returns (exit status, the run folder's files {relative path: bytes}, node, seconds)."""
    import ray

    start = time.time()
    workdir = tempfile.mkdtemp(prefix="rest-run-")
    try:
        run_folder = os.path.join(workdir, directory)
        os.makedirs(run_folder)
        with open(os.path.join(run_folder, "stdout.log"), "w") as log:
            code = subprocess.run(command, cwd=workdir, stdout=log, stderr=subprocess.STDOUT,
                                  env={**os.environ, "OMP_NUM_THREADS": threads, "MKL_NUM_THREADS": threads}
                                  ).returncode
        files = {}
        for folder, _, names in os.walk(run_folder):
            for name in names:
                with open(os.path.join(folder, name), "rb") as f:
                    files[os.path.relpath(os.path.join(folder, name), run_folder)] = f.read()
        return code, files, ray.util.get_node_ip_address(), time.time() - start
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def run_on_ray(runs, address, node_ip, cpus_per_run):
    """runs: (run folder, rest.py command) per run. Yields (index, exit status, node, seconds) as each
    run ends, its files already in its run folder; a run that Ray lost (its node died, its task failed)
    yields (index, None, Ray's error, seconds)."""
    import ray

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the nodes need not import studies/
    ray.init(address=address, _node_ip_address=node_ip, log_to_driver=False)
    try:
        task = ray.remote(train)
        pending = {task.options(**resources(command, cpus_per_run)).remote(command, directory, str(cpus_per_run)): index
                   for index, (directory, command) in enumerate(runs)}
        start = time.time()
        while pending:
            [ready], _ = ray.wait(list(pending), num_returns=1)
            index = pending.pop(ready)
            directory = runs[index][0]
            try:
                code, files, node, seconds = ray.get(ready)
            except ray.exceptions.RayError as error:
                yield index, None, f"{type(error).__name__}: {error}", time.time() - start
                continue
            for name, content in files.items():
                os.makedirs(os.path.dirname(os.path.join(directory, name)), exist_ok=True)
                with open(os.path.join(directory, name), "wb") as f:
                    f.write(content)
            yield index, code, node, seconds
    finally:
        ray.shutdown()
