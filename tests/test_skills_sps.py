"""Smoke test of benchmarks/skills_sps.py: with tiny settings it times every N and algorithm and writes its results
(no speed is asserted: the machine's load decides those)."""

import json
import os
import subprocess
import sys

import pytest

from runs import training_code

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "benchmarks", "skills_sps.py")


def test_every_n_and_algorithm_gets_a_positive_speed_in_the_json_and_the_figure(tmp_path):
    """N = 2 and 3, one repeat, one PPO iteration per skill: ReST, DIAYN and DIAYN-i (the default --algos) each have a
    speed at both N, their ratio to the smallest N, and the budgets N x 2 x 3,200 env steps."""
    argv = [sys.executable, SCRIPT, "--num-skills-list", "2", "3", "--repeats", "1", "--iterations-per-skill", "1"]
    result = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    with open(tmp_path / "results" / "skills_sps.json") as f:
        report = json.load(f)
    assert report["total_timesteps"] == {"2": 12800, "3": 19200} and report["reference_num_skills"] == 2
    assert report["speeds"].keys() == {"rest", "diayn", "diayn-i"}
    for per_n in report["speeds"].values():
        assert per_n.keys() == {"2", "3"}
        assert all(len(cell["runs"]) == 1 and cell["mean"] > 0 for cell in per_n.values())
        assert all(cell["mean"] == pytest.approx(sum(cell["runs"]) / len(cell["runs"])) for cell in per_n.values())
        assert per_n["3"]["ratio_to_reference"] == pytest.approx(per_n["3"]["mean"] / per_n["2"]["mean"])
    assert "goal" not in report  # only with N = 10 and 50 among the values
    assert report["training_code"] == training_code()  # the code that was timed, and the paths of its runs
    assert report["code_paths"]["MKL_CBWR"] == "COMPATIBLE" and report["code_paths"]["torch_threads"] == 1
    assert (tmp_path / "results" / "skills_sps.png").stat().st_size > 0
    assert "DIAYN-i env-steps/s" in result.stdout


@pytest.mark.parametrize("argv", [["--num-skills-list", "1", "10"], ["--algos", "rest", "nope"], ["--algos", "ppo"]],
                         ids=["N below two", "not a row of ALGORITHMS", "PPO has no N"])
def test_a_bad_n_or_algorithm_is_refused_with_one_line_before_any_run(argv, tmp_path):
    result = subprocess.run([sys.executable, SCRIPT, *argv], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not (tmp_path / "results").exists()
