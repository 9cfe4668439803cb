"""studies/ppo_check.py: rest.py's PPO at CleanRL's settings, each run recorded as it finishes and reused."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "studies", "ppo_check.py")


def test_ppo_check_records_each_run_with_its_returns_and_reuses_it(tmp_path):
    argv = [sys.executable, SCRIPT, "--env-ids", "Hopper-v4", "--seeds", "1", "--total-timesteps", "4096"]

    def study(*extra):
        done = subprocess.run(argv + list(extra), cwd=tmp_path, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stdout + done.stderr
        with open(tmp_path / "results" / "ppo_check.json") as f:
            return json.load(f), done.stdout

    report, out = study()
    [entry] = report["runs"]
    assert entry["command"] == ("python rest.py --env-id Hopper-v4 --algo ppo --anneal-lr --num-envs 1 --num-steps "
                                "2048 --num-minibatches 32 --update-epochs 10 --seed 1 --total-timesteps 4096")
    assert entry["curve"]["env_steps"] == [2048, 4096]  # one point per PPO iteration of 2,048 steps
    returns = [r for r in entry["curve"]["returns"] if r is not None]
    assert returns and entry["training_return"] == pytest.approx(np.mean(returns[-10:]))
    with open(tmp_path / "runs" / "ppo_check" / "Hopper-v4__1" / "eval.json") as f:
        assert entry["eval_return"] == pytest.approx(json.load(f)["episodic_return"][0])
    cell = report["summary"]["Hopper-v4"]
    assert cell["training_return"]["per_seed"] == [pytest.approx(entry["training_return"])]
    assert cell["cleanrl"] == {"mean": 2383, "std": 272}
    assert (tmp_path / "results" / "ppo_check.png").stat().st_size > 0
    again, out = study("--skip-existing")
    assert "Hopper-v4 seed 1:" in out and "(reused)" in out and again["runs"] == report["runs"]
