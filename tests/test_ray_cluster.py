"""The studies on Ray: with --ray-address every rest.py run is a task on a Ray cluster, and the study
writes what the local study writes; a run that fails or is lost on the cluster is named, never dropped.

The tests start a real two-node cluster on this machine: a head at 127.0.0.2 and a worker at 127.0.0.3 (loopback
addresses: Ray would replace 127.0.0.1 by the machine's outward address), one CPU each, a fresh token, their own
temporary folder; they stop both nodes by process id (never `ray stop`, which ends every Ray process here)."""

import contextlib
import io
import json
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from processes import free_port, load_study, stop

ray = pytest.importorskip("ray")  # the extra: requirements-ray.txt (`make test` installs it)

ROOT = Path(__file__).resolve().parents[1]
RAY = str(Path(sys.executable).parent / "ray")
HEAD, WORKER = "127.0.0.2", "127.0.0.3"
NAVIGATION = ["--mazes", "DoorMaze", "--algos", "rest", "diayn", "--seeds", "1", "--total-timesteps", "38400"]
LOCOMOTION = ["--env-ids", "Hopper-v4", "--algos", "rest", "--seeds", "1", "--total-timesteps", "640",
              "--ship-checkpoints", "--rest-args=--num-skills 2 --num-envs 1 --num-steps 128 --num-minibatches 4 "
              "--update-epochs 2 --model-steps 3 --epochs-per-skill 1"]


navigation, locomotion = load_study("navigation"), load_study("locomotion")
from studies.plumbing import cluster as ray_tasks  # noqa: E402


def wait_for(log, text, process, seconds=60):
    deadline = time.time() + seconds
    while text not in log.read_text():
        assert process.poll() is None and time.time() < deadline, log.read_text()[-3000:]
        time.sleep(0.2)


@pytest.fixture(scope="module")
def cluster():
    """(the head's address, ray.nodes() of the running cluster); the token in this process's environment."""
    temp = tempfile.mkdtemp(prefix="rt", dir="/tmp")  # Ray's socket paths must stay under ~100 characters
    nodes = []
    with pytest.MonkeyPatch.context() as environment:
        environment.setenv("RAY_AUTH_TOKEN", secrets.token_hex(32))  # Ray's token authentication, for this cluster only
        environment.setenv("RAY_USAGE_STATS_ENABLED", "0")
        address = f"{HEAD}:{free_port(HEAD)}"
        try:
            head_log = Path(temp, "head.log")
            with open(head_log, "w") as log:
                nodes.append(subprocess.Popen(
                    [RAY, "start", "--head", "--block", "--node-ip-address", HEAD, "--port", address.split(":")[1],
                     "--include-dashboard", "false", "--num-cpus", "1", "--temp-dir", os.path.join(temp, "ray")],
                    stdout=log, stderr=subprocess.STDOUT))
            wait_for(head_log, "Ray runtime started", nodes[0])
            worker_log = Path(temp, "worker.log")
            with open(worker_log, "w") as log:
                nodes.append(subprocess.Popen(
                    [RAY, "start", "--block", "--address", address, "--node-ip-address", WORKER, "--num-cpus", "1"],
                    stdout=log, stderr=subprocess.STDOUT))
            wait_for(worker_log, "Ray runtime started", nodes[1])
            ray.init(address=address, _node_ip_address=HEAD, log_to_driver=False)
            try:
                deadline = time.time() + 30
                while len([node for node in ray.nodes() if node["Alive"]]) < 2 and time.time() < deadline:
                    time.sleep(0.2)
                alive = [node for node in ray.nodes() if node["Alive"]]
            finally:
                ray.shutdown()
            yield address, alive
        finally:
            for process in reversed(nodes):
                stop(process)
            shutil.rmtree(temp, ignore_errors=True)


def study(script, arguments, cwd, cluster=None):
    command = [sys.executable, str(ROOT / "studies" / script), *arguments]
    if cluster is not None:
        command += ["--ray-address", cluster[0], "--ray-node-ip", HEAD]
    os.makedirs(cwd)
    # the timeout guards against a hung cluster only: a loaded machine may take minutes for these tiny studies
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=900)


def test_the_test_cluster_is_two_nodes_on_loopback_addresses(cluster):
    _, nodes = cluster
    assert sorted(node["NodeManagerAddress"] for node in nodes) == [HEAD, WORKER]


@pytest.fixture(scope="module")
def navigation_on_ray(cluster, tmp_path_factory):
    """NAVIGATION's study on the cluster with a third run, DADS, whose process exits 2 once it runs on its node (its
    script refuses, as rest.py refuses what only it can find out, e.g. a disk that is full): (its folder, the study's
    exit status, stdout, stderr). A test that runs more in the folder copies it first."""
    folder = tmp_path_factory.mktemp("navigation_on_ray")
    refusing = tmp_path_factory.mktemp("refusing") / "rest.py"
    refusing.write_text('import sys\nprint("rest.py: error: refused on its node", file=sys.stderr)\nsys.exit(2)\n')
    out, err = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as patch, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        patch.chdir(folder)
        job = navigation.job

        def failing(maze, algo, seed, args, env_id=None):  # DADS's command: a script that exits 2 where it runs
            made = job(maze, algo, seed, args, env_id)
            if algo == "dads":
                made.command[0] = str(refusing)
            return made
        patch.setattr(navigation, "job", failing)
        with pytest.raises(SystemExit) as exit_status:
            navigation.main(navigation_args(cluster, algos=("rest", "diayn", "dads")))
    return folder, exit_status.value.code, out.getvalue(), err.getvalue()


def navigation_args(cluster, **changes):
    """NAVIGATION's study on the cluster, as navigation.Args."""
    return navigation.Args(**{**dict(mazes=("DoorMaze",), algos=("rest", "diayn"), seeds=(1,), total_timesteps=38400,
                                     ray_address=cluster[0], ray_node_ip=HEAD), **changes})


def test_a_navigation_study_on_ray_writes_what_the_local_study_writes(navigation_on_ray, tmp_path):
    """Same seeds, same eval.json per run (rest.py is deterministic on the CPU), the same navigation.json numbers
    and figures; the runs went to the two nodes, and their folders hold what a local run's folder holds."""
    remote_folder, _, remote_out, _ = navigation_on_ray
    local = study("navigation.py", NAVIGATION, tmp_path / "local")
    assert local.returncode == 0, local.stdout + local.stderr
    assert f"on {HEAD}" in remote_out and f"on {WORKER}" in remote_out
    for algo in ("rest", "diayn"):
        folders = [tmp_path / "local" / navigation.run_dir("DoorMaze", algo, 1),
                   remote_folder / navigation.run_dir("DoorMaze", algo, 1)]
        for name in ("eval.json", "training_visitation.npy", "study_command.json"):
            assert (folders[0] / name).read_bytes() == (folders[1] / name).read_bytes(), name
        for name in ("checkpoint.pt", "skills.png", "stdout.log"):
            assert (folders[1] / name).stat().st_size > 0, name
        assert len(list(folders[1].glob("events.out.tfevents.*"))) == 1
    reports = []
    for where in (tmp_path / "local", remote_folder):
        with open(where / "results" / "navigation.json") as f:
            reports.append(json.load(f))
        for name in ("navigation.png", "DoorMaze.png", "exploration_degradation.png"):
            assert (where / "results" / name).stat().st_size > 0
    for key in ("aggregates", "exploration_degradation", "training_code_versions"):
        assert reports[0][key] == reports[1][key], key
    assert reports[0]["failed"] == [] and reports[1]["failed"] == [dict(maze="DoorMaze", algo="dads", seed=1)]
    unclocked = [[{k: v for k, v in run.items() if k != "train_seconds"} for run in report["runs"]]
                 for report in reports]
    assert unclocked[0] == unclocked[1]


def test_a_locomotion_study_on_ray_writes_what_the_local_study_writes(cluster, tmp_path):
    local = study("locomotion.py", LOCOMOTION, tmp_path / "local")
    assert local.returncode == 0, local.stdout + local.stderr
    remote = study("locomotion.py", LOCOMOTION, tmp_path / "ray", cluster)
    assert remote.returncode == 0, remote.stdout + remote.stderr
    folder = locomotion.run_dir("Hopper-v4", "rest", 1, LOCOMOTION[-1].split("=", 1)[1])  # its --rest-args' folder
    folders = [tmp_path / where / folder for where in ("local", "ray")]
    assert (folders[0] / "eval.json").read_bytes() == (folders[1] / "eval.json").read_bytes()
    assert (folders[1] / "x_position.png").stat().st_size > 0
    assert (tmp_path / "ray" / "results" / "checkpoints" / "Hopper-v4__rest" / "checkpoint.pt").stat().st_size > 0
    summaries = []
    for where in ("local", "ray"):
        with open(tmp_path / where / "results" / "locomotion.json") as f:
            report = json.load(f)
        summaries.append((report["summary"], [{k: v for k, v in run.items() if k != "seconds"}
                                              for run in report["runs"]]))
    assert summaries[0] == summaries[1]


def test_a_run_that_fails_on_a_worker_is_named_and_rerun_with_skip_existing(cluster, navigation_on_ray, tmp_path,
                                                                          monkeypatch):
    """A run whose rest.py exits 2 on the cluster is printed and listed in navigation.json by maze, algorithm and
    seed, its log in its run folder, and the study exits 1; --skip-existing then re-runs only that run."""
    folder, code, out, err = navigation_on_ray
    shutil.copytree(folder, tmp_path, dirs_exist_ok=True)
    monkeypatch.chdir(tmp_path)
    assert code == 1
    assert "FAILED DoorMaze dads seed 1 (exit 2)" in out and "DoorMaze dads seed 1: failed" in out
    assert "'algo': 'dads'" in err
    with open("results/navigation.json") as f:
        report = json.load(f)
    assert report["failed"] == [dict(maze="DoorMaze", algo="dads", seed=1)]
    assert [run["algo"] for run in report["runs"]] == ["rest", "diayn"]
    log = Path(navigation.run_dir("DoorMaze", "dads", 1), "stdout.log").read_text()
    assert "rest.py: error: refused on its node" in log

    navigation.main(navigation_args(cluster, algos=("rest", "diayn", "dads"),
                                    skip_existing=True))
    with open("results/navigation.json") as f:
        report = json.load(f)
    assert report["failed"] == []
    assert [run["algo"] for run in report["runs"]] == ["rest", "diayn", "dads"]
    assert report["reused"] == [dict(maze="DoorMaze", algo="rest", seed=1), dict(maze="DoorMaze", algo="diayn", seed=1)]


def test_a_run_lost_on_the_cluster_is_named_and_not_dropped(cluster, tmp_path, monkeypatch, capsys):
    """A task whose worker process dies (every retry) is reported by name, as a failed run."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(ray_tasks, "train", lambda command, directory, threads: os._exit(1))
    with pytest.raises(SystemExit) as exit_status:
        navigation.main(navigation.Args(mazes=("DoorMaze",), algos=("rest",), seeds=(1,), total_timesteps=38400,
                                        ray_address=cluster[0], ray_node_ip=HEAD))
    assert exit_status.value.code == 1
    out, _ = capsys.readouterr()
    assert "LOST DoorMaze rest seed 1 on the Ray cluster" in out
    with open("results/navigation.json") as f:
        assert json.load(f)["failed"] == [dict(maze="DoorMaze", algo="rest", seed=1)]


def test_a_run_with_cuda_asks_for_a_gpu_and_others_for_cpus_only():
    assert ray_tasks.resources(["rest.py", "--cuda"], 1) == dict(num_cpus=1, num_gpus=1)
    assert ray_tasks.resources(["rest.py", "--algo", "rest"], 2) == dict(num_cpus=2, num_gpus=0)


def test_the_local_studies_do_not_import_ray():
    code = ("import importlib.util, sys\n"
            "for name in ('navigation', 'locomotion'):\n"
            f"    spec = importlib.util.spec_from_file_location(name, {str(ROOT / 'studies')!r} + f'/{{name}}.py')\n"
            "    spec.loader.exec_module(importlib.util.module_from_spec(spec))\n"
            "assert 'ray' not in sys.modules, 'ray imported'\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
