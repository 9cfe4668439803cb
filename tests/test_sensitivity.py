"""Tests of studies/sensitivity.py: the grids' rest.py commands, resuming from the results file alone, the claim's
shares, and a tiny study."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys

import pytest
import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "studies", "sensitivity.py")
spec = importlib.util.spec_from_file_location("sensitivity", SCRIPT)
sensitivity = importlib.util.module_from_spec(spec)
spec.loader.exec_module(sensitivity)
from runs import training_code  # noqa: E402


def fake_rest(launched):
    """A stand-in for rest.py's process: records the command and writes a finished run whose SC is a function of
    the cell's first value (alpha / 10, or the learning rate x 10), so that every cell's numbers can be told."""
    def run(command, env, **kwargs):
        launched.append(command)
        value = lambda name: float(command[command.index(name) + 1])  # noqa: E731
        sc = value("--alpha") / 10 if "--alpha" in command else value("--model-learning-rate") * 10
        directory = os.path.join("runs", command[command.index("--run-name") + 1])
        batch = sensitivity.rest.PRESETS["maze"]["num_envs"] * sensitivity.rest.PRESETS["maze"]["num_steps"]
        steps = int(command[command.index("--total-timesteps") + 1]) // batch * batch  # as rest.py stops
        result = dict(env_steps=steps, state_coverage_repeats=[sc] * 3, mutual_information_repeats=[1.0, 1.5, 2.0])
        with open(os.path.join(directory, "eval.json"), "w") as f:
            json.dump(result, f)
        with open(os.path.join(directory, "eval_history.jsonl"), "w") as f:
            f.write(json.dumps(result) + "\n")
        torch.save(dict(progress=dict(elapsed=1.0)), os.path.join(directory, "checkpoint.pt"))
        return subprocess.CompletedProcess(command, 0)
    return run


def tiny_args(**changes):
    return sensitivity.Args(**{**dict(mazes=("DoorMaze",), alpha=(0.3, 1.0), rnd_frequency=(3.0,),
                                      model_learning_rate=(3e-3, 1e-2), model_steps=(10,), seeds=(1,),
                                      total_timesteps=38400, workers=1), **changes})


def test_the_default_grids_are_3_by_3_around_rest_py_s_maze_defaults():
    """The grids: alpha 0.3/1/3 x frequency 1/3/10; the discriminator's learning rate 1e-3/3e-3/1e-2 x
    steps 3/10/30, each with rest.py's maze default in the middle, on DoorMaze and 9RoomMaze, 3 seeds."""
    args = sensitivity.Args()
    for name, values in (("alpha", (0.3, 1.0, 3.0)), ("rnd_frequency", (1.0, 3.0, 10.0)),
                         ("model_learning_rate", (1e-3, 3e-3, 1e-2)), ("model_steps", (3, 10, 30))):
        assert getattr(args, name) == values and values[1] == sensitivity.rest.PRESETS["maze"][name]
    assert args.mazes == ("DoorMaze", "9RoomMaze") and args.seeds == (1, 2, 3) and args.grids == ("rest", "diayn")
    assert args.total_timesteps == sensitivity.rest.PRESETS["maze"]["total_timesteps"]


def test_every_rest_py_command_carries_its_cells_values_in_its_own_folder(tmp_path, monkeypatch):
    """ReST's runs set --alpha and --rnd-frequency, DIAYN's (one shared network) --model-learning-rate and
    --model-steps, each run in its own folder; the jobs go seed after seed."""
    monkeypatch.chdir(tmp_path)
    launched = []
    monkeypatch.setattr(subprocess, "run", fake_rest(launched))
    sensitivity.main(tiny_args(seeds=(1, 2)))
    flags = [tuple(command[command.index(name) + 1] for name in ("--algo", "--seed", "--run-name"))
             for command in launched]
    assert [seed for _, seed, _ in flags] == ["1"] * 4 + ["2"] * 4
    assert len({name for _, _, name in flags}) == 8
    cells = set()
    for command in launched:
        if command[command.index("--algo") + 1] == "rest":
            assert "--model-learning-rate" not in command and "--model-steps" not in command
            cells.add(("rest", command[command.index("--alpha") + 1], command[command.index("--rnd-frequency") + 1]))
        else:
            assert sensitivity.rest.ALGORITHMS[command[command.index("--algo") + 1]].shared and "--alpha" not in command
            cells.add(("diayn", command[command.index("--model-learning-rate") + 1],
                       command[command.index("--model-steps") + 1]))
    assert cells == {("rest", "0.3", "3.0"), ("rest", "1.0", "3.0"), ("diayn", "0.003", "10"), ("diayn", "0.01", "10")}
    with open(tmp_path / "results" / "sensitivity.json") as f:
        report = json.load(f)
    rest_cells = report["cells"]["DoorMaze"]["rest"]
    assert [(c["alpha"], c["rnd_frequency"], c["state_coverage"]["mean"]) for c in rest_cells] == [
        (0.3, 3.0, pytest.approx(0.03)), (1.0, 3.0, pytest.approx(0.1))]
    assert rest_cells[0]["mutual_information"]["per_seed"] == {"1": 1.5, "2": 1.5}
    run = report["runs"][0]
    assert run["training_code"] == training_code() and run["env_steps"] == 38400
    assert report["claim"]["DoorMaze"]["share_above_mean"] == 0.0  # 0.03 and 0.1 against DIAYN's best, 0.1


def test_skip_existing_goes_on_from_the_results_file_alone_and_runs_only_the_missing_cells(tmp_path, monkeypatch):
    """A fresh clone has results/sensitivity.json but no run folders: --skip-existing reuses its entries of this
    budget and trains only the cells (and budgets) it lacks."""
    monkeypatch.chdir(tmp_path)
    launched = []
    monkeypatch.setattr(subprocess, "run", fake_rest(launched))
    sensitivity.main(tiny_args())
    assert len(launched) == 4
    shutil.rmtree(tmp_path / "runs")
    launched.clear()
    sensitivity.main(tiny_args(alpha=(0.3, 1.0, 3.0), skip_existing=True))
    assert [command[command.index("--alpha") + 1] for command in launched] == ["3.0"]
    with open(tmp_path / "results" / "sensitivity.json") as f:
        report = json.load(f)
    assert len(report["runs"]) == 5 and [c["alpha"] for c in report["cells"]["DoorMaze"]["rest"]] == [0.3, 1.0, 3.0]
    launched.clear()
    sensitivity.main(tiny_args(total_timesteps=41600, skip_existing=True))  # another budget: every run again
    assert len(launched) == 4


def test_the_claim_counts_rest_s_cells_above_diayn_s_best_mean_and_above_its_upper_end():
    """The claim's reading: DIAYN's best cell is the one of highest mean SC (not of highest upper end); the shares
    are of ReST's cells above that mean, and above that cell's interval's upper end."""
    def cell(mean, low, high):
        return dict(state_coverage=dict(mean=mean, ci95=[low, high]))
    table = {"diayn": [cell(0.50, 0.30, 0.80), cell(0.55, 0.50, 0.70), cell(0.40, 0.35, 0.45)],
             "rest": [cell(0.90, 0.8, 1.0), cell(0.60, 0.5, 0.7), cell(0.65, 0.6, 0.7), cell(0.52, 0.5, 0.6)]}
    reading = sensitivity.claim(table)
    assert reading["diayn_best"]["state_coverage"]["mean"] == 0.55
    assert reading["rest_cells"] == 4
    assert reading["share_above_mean"] == pytest.approx(3 / 4)  # 0.90, 0.60, 0.65 > 0.55
    assert reading["share_above_upper"] == pytest.approx(1 / 4)  # only 0.90 > 0.70


def test_tiny_study_writes_every_cell_and_the_heat_maps(tmp_path):
    """1 maze, 2 x 1 values per grid, 1 seed, at a tiny budget: rest.py trains all 4 runs in their folders; the JSON
    holds every run and every cell; the figure is written; the claim is read out."""
    argv = [sys.executable, SCRIPT, "--mazes", "DoorMaze", "--alpha", "0.3", "1", "--rnd-frequency", "3",
            "--model-learning-rate", "3e-3", "1e-2", "--model-steps", "10", "--seeds", "1",
            "--total-timesteps", "38400"]
    result = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=150)
    assert result.returncode == 0, result.stdout + result.stderr
    with open(tmp_path / "results" / "sensitivity.json") as f:
        report = json.load(f)
    assert [(r["algo"], r.get("alpha", r.get("model_learning_rate")), r["env_steps"]) for r in report["runs"]] == [
        ("rest", 0.3, 38400), ("rest", 1.0, 38400), ("diayn", 0.003, 38400), ("diayn", 0.01, 38400)]
    assert all(len(r["state_coverage_repeats"]) == 3 and r["training_code"] == training_code()
               for r in report["runs"])
    cells = report["cells"]["DoorMaze"]
    assert [(c["model_learning_rate"], c["model_steps"]) for c in cells["diayn"]] == [(0.003, 10), (0.01, 10)]
    assert all(0.0 <= c["state_coverage"]["mean"] <= 1.0 and c["mutual_information"]["per_seed"].keys() == {"1"}
               for c in cells["rest"] + cells["diayn"])
    assert 0.0 <= report["claim"]["DoorMaze"]["share_above_upper"] <= 1.0
    assert (tmp_path / "results" / "sensitivity.png").stat().st_size > 0
    assert os.path.isfile(tmp_path / "runs" / "sensitivity" / "DoorMaze" / "rest" / "alpha_0.3__rnd_frequency_3.0" / "1"
                          / "eval.json")
    assert "DIAYN's best cell" in result.stdout and "wall time" in result.stdout
