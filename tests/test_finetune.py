"""studies/finetune.py: PPO on Hopper from a run's best skill against PPO from scratch."""

import hashlib
import json
import os
import subprocess
import sys

import numpy as np

import rest
import runs
from cli import refused_cli
from tests.test_locomotion import tiny_args

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "studies", "finetune.py")


def test_fine_tuning_starts_from_each_runs_best_skill_writes_curves_and_reuses_finished_runs(tmp_path):
    for algo in ("rest", "diayn"):
        rest.main(tiny_args(tmp_path / "checkpoints", "Hopper-v4", algo=algo, num_skills=3,
                            run_name=f"Hopper-v4__{algo}"))
    argv = [sys.executable, SCRIPT, "--checkpoints", str(tmp_path / "checkpoints"), "--seeds", "1",
            "--total-timesteps", "4096"]
    done = subprocess.run(argv, cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr[-3000:]
    with open(tmp_path / "results" / "finetune_hopper.json") as f:
        report = json.load(f)
    by_method = {r["method"]: r for r in report["runs"]}
    assert set(by_method) == {"scratch", "rest", "diayn"}
    for algo in ("rest", "diayn"):
        with open(tmp_path / "checkpoints" / f"Hopper-v4__{algo}" / "eval.json") as f:
            best = int(np.argmax(json.load(f)["episodic_return"]))
        assert by_method[algo]["init_skill"] == best
        source = tmp_path / "checkpoints" / f"Hopper-v4__{algo}"
        assert by_method[algo]["source_checkpoint"] == hashlib.sha1((source / "checkpoint.pt").read_bytes()).hexdigest()
        folder = tmp_path / "runs" / "finetune" / "Hopper-v4" / f"{algo}+{by_method[algo]['source_checkpoint'][:8]}"
        saved, _ = runs.load_checkpoint(str(folder / "1"), rest.Args, rest.PROGRESS)
        assert (saved.init_skill, saved.init_from) == (best, str(source))
    assert by_method["scratch"]["init_skill"] is None
    assert all(r["env_steps"][-1] == 4096 and len(r["returns"]) == len(r["env_steps"]) for r in report["runs"])
    cell = report["summary"]["rest"]["final_return"]
    assert cell["per_seed"] == [by_method["rest"]["returns"][-1]]
    assert (tmp_path / "results" / "finetune_hopper.png").stat().st_size > 5_000
    again = subprocess.run(argv + ["--skip-existing"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and again.stdout.count("(reused)") == 3, again.stdout + again.stderr[-2000:]
    # a source saved anew (here: DIAYN's run trained again from another seed) is another start: trained again
    rest.main(tiny_args(tmp_path / "checkpoints", "Hopper-v4", algo="diayn", num_skills=3, seed=2,
                        run_name="Hopper-v4__diayn", overwrite=True))
    third = subprocess.run(argv + ["--skip-existing"], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert third.returncode == 0 and third.stdout.count("(reused)") == 2, third.stdout + third.stderr[-2000:]
    trained = [line for line in third.stdout.splitlines() if line.startswith("diayn seed 1: final return")]
    assert len(trained) == 1 and not trained[0].endswith("(reused)"), third.stdout
    with open(tmp_path / "results" / "finetune_hopper.json") as f:
        report = json.load(f)
    assert len(report["runs"]) == 4  # the run from the source before stays listed, apart
    assert report["summary"]["diayn"]["final_return"]["per_seed"] == [
        next(r for r in report["runs"] if r["method"] == "diayn" and r["source_checkpoint"] != by_method["diayn"][
            "source_checkpoint"])["returns"][-1]]


def test_a_missing_source_run_is_named_in_one_line(tmp_path):
    done = subprocess.run([sys.executable, SCRIPT, "--checkpoints", str(tmp_path)], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert "Hopper-v4__rest" in refused_cli(done)
