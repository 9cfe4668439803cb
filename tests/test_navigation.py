"""Tests of studies/navigation.py: its aggregation (per-seed values, intervals, probability of improvement,
curves against env steps) and a tiny study."""

import hashlib
import importlib.util
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "studies", "navigation.py")
spec = importlib.util.spec_from_file_location("navigation", SCRIPT)
navigation = importlib.util.module_from_spec(spec)
spec.loader.exec_module(navigation)
from studies.plumbing import runner  # noqa: E402
from runs import training_code  # noqa: E402
from studies.plumbing.stats import bootstrap_ci  # noqa: E402


def fake_run(maze, algo, seed, sc, mi):
    return dict(maze=maze, algo=algo, seed=seed, state_coverage_repeats=sc, mutual_information_repeats=mi)


def test_aggregate_takes_each_seeds_mean_then_an_interval_over_seeds_and_reST_s_probability_of_improvement():
    """A seed's value is the mean of its 3 evaluations; over seeds the mean with a 95% bootstrap
    interval; ReST's probability of improvement over each other algorithm is the share of seed pairs it wins."""
    runs = [fake_run("DoorMaze", "rest", 1, [0.5, 0.6, 0.7], [1.0, 1.0, 1.0]),
            fake_run("DoorMaze", "rest", 2, [0.9, 0.9, 0.9], [2.0, 2.0, 2.0]),
            fake_run("DoorMaze", "diayn", 1, [0.2, 0.2, 0.2], [1.5, 1.5, 1.5]),
            fake_run("DoorMaze", "diayn", 2, [0.7, 0.7, 0.7], [2.5, 2.5, 2.5])]
    table = navigation.aggregate(runs)
    sc = table["DoorMaze"]["rest"]["state_coverage"]
    assert sc["per_seed"] == {"1": pytest.approx(0.6), "2": pytest.approx(0.9)}
    assert sc["mean"] == pytest.approx(0.75) and sc["ci95"][0] <= 0.75 <= sc["ci95"][1]
    assert 0.6 - 1e-9 <= sc["ci95"][0] and sc["ci95"][1] <= 0.9 + 1e-9
    assert table["DoorMaze"]["rest"]["mutual_information"]["mean"] == pytest.approx(1.5)
    diayn = table["DoorMaze"]["diayn"]
    assert diayn["state_coverage"]["rest_improvement_probability"] == pytest.approx(3 / 4)  # 0.6 < 0.7 only
    assert diayn["mutual_information"]["rest_improvement_probability"] == pytest.approx(1 / 4)  # 2.0 > 1.5 only
    assert "rest_improvement_probability" not in sc


def test_curves_give_every_evaluation_step_with_an_interval_over_seeds(tmp_path):
    """SC and MI against env steps from each run's eval_history.jsonl, at the steps all seeds have."""
    runs = []
    for seed, values in ((1, [0.2, 0.4, 0.6]), (2, [0.4, 0.6])):
        folder = tmp_path / str(seed)
        folder.mkdir()
        folder.joinpath("eval_history.jsonl").write_text("".join(json.dumps(dict(
            env_steps=1000 * (k + 1), state_coverage_repeats=[v, v], mutual_information_repeats=[2 * v])) + "\n"
            for k, v in enumerate(values)))
        runs.append(dict(maze="DoorMaze", algo="rest", seed=seed, history=navigation.read_history(folder)))
    curve = navigation.curves(runs)["DoorMaze"]["rest"]
    assert curve["env_steps"] == [1000, 2000]
    assert [p["mean"] for p in curve["state_coverage"]] == pytest.approx([0.3, 0.5])
    assert [p["per_seed"] for p in curve["mutual_information"]] == [pytest.approx([0.4, 0.8]),
                                                                    pytest.approx([0.8, 1.2])]
    for point in curve["state_coverage"] + curve["mutual_information"]:  # each point's 95% bootstrap interval
        assert point["ci95"] == list(bootstrap_ci(point["per_seed"])[1:]) and point["ci95"][0] < point["ci95"][1]


def test_right_room_share_counts_only_cells_right_of_the_door():
    """Figure 1's measure: the share of DoorMaze's cells with x > 0.5 that were visited."""
    counts = np.zeros((10, 10), np.int64)
    counts[:5] = 7  # the whole left room
    counts[5, :5] = 1  # half of one right-room column
    assert navigation.right_room_share(counts) == pytest.approx(5 / 50)


def test_help_names_every_algorithm_and_the_default_budget():
    result = subprocess.run([sys.executable, SCRIPT, "--help"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0
    for word in ["rest-parallel", "diayn-i", "dads-i", "--skip-existing", "2000000"]:
        assert word in result.stdout


def test_a_finished_run_folder_of_this_code_is_reused_and_any_other_run_starts_afresh(tmp_path, monkeypatch):
    """--skip-existing keeps a run whose folder holds a finished run (finished.json) of the job's own command,
    started by this training code; any other run starts afresh, with the algorithm's rest.py --algo, one thread,
    and the id of the training code it was started with."""
    monkeypatch.chdir(tmp_path)
    launched = []

    def fake_rest(command, env, **kwargs):
        launched.append((command, env["OMP_NUM_THREADS"]))
        directory = navigation.run_dir("DoorMaze", "diayn-i", 1)
        for name, content in (("eval.json", dict(env_steps=70400, fresh=True)),
                              ("eval_history.jsonl", dict(env_steps=70400, state_coverage_repeats=[0.5],
                                                          mutual_information_repeats=[1.0]))):
            Path(directory, name).write_text(json.dumps(content) + "\n")
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(subprocess, "run", fake_rest)  # the study runs rest.py through it
    monkeypatch.setattr(navigation, "entry_of", lambda job, finished: dict(  # what the run's entry is made of
        job.key, **runner.evaluation(job.run_dir), training_code=finished["training_code"], state_coverage=0.5,
        mutual_information=1.0))
    monkeypatch.setattr(navigation, "report_of", lambda runs, previous, args, **extra: dict(runs=runs))
    finished = navigation.Args(total_timesteps=35200, skip_existing=True)
    job = navigation.job("DoorMaze", "diayn-i", 1, finished)
    directory = job.run_dir
    os.makedirs(directory)
    started = dict(command=job.command, training_code=training_code())
    Path(directory, "study_command.json").write_text(json.dumps(started))
    study = navigation.study(finished)
    [entry], _ = runner.run(study, [job], finished)  # no finished.json: not a finished run
    assert (entry["fresh"], entry["reused"]) == (True, False) and len(launched) == 1
    os.remove(study.results)  # a fresh clone's folder without the results file: the folder alone is reused
    [entry], _ = runner.run(study, [job], finished)
    assert (entry["fresh"], entry["reused"]) == (True, True) and len(launched) == 1
    os.remove(study.results)
    Path(directory, "study_command.json").write_text(json.dumps(dict(command=job.command, training_code="0" * 40)))
    [entry], _ = runner.run(study, [job], finished)  # another rest.py's run: afresh
    assert (entry["fresh"], entry["reused"]) == (True, False) and len(launched) == 2
    assert json.loads(Path(directory, "study_command.json").read_text())["training_code"] == training_code()
    launched.clear()
    longer = navigation.Args(total_timesteps=70400, skip_existing=True)
    [entry], _ = runner.run(navigation.study(longer), [navigation.job("DoorMaze", "diayn-i", 1, longer)], longer)
    assert (entry["env_steps"], entry["fresh"], entry["reused"]) == (70400, True, False)
    command, threads = launched[0]
    assert command[command.index("--algo") + 1] == "diayn-i"
    assert command[command.index("--run-name") + 1] == os.path.join("navigation", "DoorMaze", "diayn-i", "1")
    assert command[command.index("--total-timesteps") + 1] == "70400"
    assert threads == "1"
    assert json.loads(Path(directory, "study_command.json").read_text())["training_code"] == training_code()


def test_tiny_study_writes_every_output(tmp_path):
    """1 maze x 2 algorithms x 1 seed at a tiny budget: the JSON holds both runs' 3 evaluations, the
    aggregates and Figure 1's right-room shares, and every figure is written."""
    argv = [sys.executable, SCRIPT, "--mazes", "DoorMaze", "--algos", "rest", "diayn", "--seeds", "1",
            "--total-timesteps", "38400"]
    result = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    with open(tmp_path / "results" / "navigation.json") as f:
        report = json.load(f)
    assert [(r["algo"], r["env_steps"]) for r in report["runs"]] == [("rest", 38400), ("diayn", 38400)]
    assert all(len(r["state_coverage_repeats"]) == 3 for r in report["runs"])
    assert report["aggregates"]["DoorMaze"]["rest"]["state_coverage"]["per_seed"].keys() == {"1"}
    assert report["curves"]["DoorMaze"]["rest"]["env_steps"][-1] == 38400
    assert report["training_code_versions"] == [training_code()]
    for key in ("diayn_training", "diayn_converged", "rest_converged"):
        assert 0.0 <= report["exploration_degradation"][key]["1"]["cells_50"] <= 1.0
    for name in ("navigation.png", "navigation_curves.png", "DoorMaze.png", "exploration_degradation.png"):
        assert (tmp_path / "results" / name).stat().st_size > 0
    assert "DIAYN" in result.stdout and "wall time" in result.stdout


def test_a_maze_file_joins_the_study_under_its_own_name(tmp_path, monkeypatch):
    """--maze-files runs your own maze as the four are run: its runs in navigation.json, its Figure 4
    panel; a malformed file stops the study at once with one line (exit status 2)."""
    maze_file = tmp_path / "LMaze.json"
    maze_file.write_text(json.dumps({"name": "LMaze", "walls": [[0.5, 0.0, 0.5, 0.7]], "start": [0.25, 0.25],
                                     "horizon": 50}))
    monkeypatch.chdir(tmp_path)
    navigation.main(navigation.Args(mazes=(), maze_files=(str(maze_file),), algos=("rest",), seeds=(1,),
                                    total_timesteps=38400, workers=1))
    with open(tmp_path / "results" / "navigation.json") as f:
        report = json.load(f)
    assert [(r["maze"], r["algo"], r["env_steps"]) for r in report["runs"]] == [("LMaze", "rest", 38400)]
    assert report["aggregates"]["LMaze"]["rest"]["state_coverage"]["per_seed"].keys() == {"1"}
    assert (tmp_path / "results" / "LMaze.png").stat().st_size > 0
    # the same maze's name with other walls is another maze: trained again, in a folder of its own, its entry in
    # place of the other's
    first = report["runs"][0]
    maze_file.write_text(json.dumps({"name": "LMaze", "walls": [[0.5, 0.3, 0.5, 1.0]], "start": [0.25, 0.25],
                                     "horizon": 50}))
    navigation.main(navigation.Args(mazes=(), maze_files=(str(maze_file),), algos=("rest",), seeds=(1,),
                                    total_timesteps=38400, workers=1, skip_existing=True))
    with open(tmp_path / "results" / "navigation.json") as f:
        [again] = json.load(f)["runs"]
    assert again["maze_file"] != first["maze_file"] and again["run_dir"] != first["run_dir"]
    assert again["maze_file"] == hashlib.sha1(maze_file.read_bytes()).hexdigest()
    assert os.path.isfile(os.path.join(first["run_dir"], "checkpoint.pt"))  # the other maze's run is left alone
    maze_file.write_text(json.dumps({"name": "LMaze", "walls": [], "start": [0.25, 0.25]}))
    with pytest.raises(SystemExit) as exit_status:
        navigation.main(navigation.Args(mazes=(), maze_files=(str(maze_file),), algos=("rest",), seeds=(1,)))
    assert exit_status.value.code == 2


def test_every_finished_run_is_in_the_results_file_and_skip_existing_reuses_it_without_its_folder(tmp_path,
                                                                                                 monkeypatch, capsys):
    """Each run is written to results/<name>.json as soon as it finished; --skip-existing
    reuses it from there (a fresh clone has no run folders); the figure of the first seed's converged skills is
    drawn where its folders are, and left as it is where they are gone. Another --name keeps the default study's
    file. (The study's main() in this process; its runs are rest.py processes, as from the command line.)"""
    monkeypatch.chdir(tmp_path)
    study_of = dict(mazes=("DoorMaze",), algos=("rest",), seeds=(1, 2), total_timesteps=38400)

    def study(**changes):
        capsys.readouterr()
        navigation.main(navigation.Args(**{**study_of, **changes}))
        with open(tmp_path / "results" / "navigation.json") as f:
            out = capsys.readouterr().out
            return json.load(f), [line.split(":")[0] for line in out.splitlines() if "(reused)" in line]

    os.makedirs(tmp_path / "results")
    with open(tmp_path / "results" / "navigation.json", "w") as f:  # an older navigation.py's file: no history
        json.dump(dict(runs=[fake_run("DoorMaze", "rest", 1, [0.5] * 3, [1.0] * 3)]), f)
    first, _ = study()
    assert [(r["seed"], len(r["history"])) for r in first["runs"]] == [(1, 1), (2, 1)]  # one evaluation each
    shutil.rmtree(tmp_path / "runs" / "navigation" / "DoorMaze" / "rest" / "2")
    again, reused = study(skip_existing=True)
    assert sorted(reused) == ["DoorMaze rest seed 1", "DoorMaze rest seed 2"] and again["runs"] == first["runs"]
    figure = tmp_path / "results" / "DoorMaze.png"
    drawn = figure.stat().st_mtime_ns
    shutil.rmtree(tmp_path / "runs")
    fresh, reused = study(skip_existing=True)
    assert sorted(reused) == ["DoorMaze rest seed 1", "DoorMaze rest seed 2"] and fresh["runs"] == first["runs"]
    assert figure.stat().st_mtime_ns == drawn  # no folder of seed 1: its skills' figure is not drawn again
    study(name="navigation_other", seeds=(1,))
    assert (tmp_path / "results" / "navigation_other.json").is_file()
    with open(tmp_path / "results" / "navigation.json") as f:
        assert len(json.load(f)["runs"]) == 2


def test_a_run_recorded_on_its_own_keeps_what_only_the_study_s_end_writes(tmp_path, monkeypatch):
    """Each finished run rewrites the results file: Figure 1's shares and the other values of a study's end stay in
    it until a study's end of the same budget writes them anew (a fresh clone's end, without the run folders of
    Figure 1, keeps them too); a file of another budget keeps none of them."""
    monkeypatch.chdir(tmp_path)
    args = navigation.Args(mazes=("DoorMaze",), algos=("rest",), seeds=(1, 2), total_timesteps=38400)

    def entry(seed, budget=38400):
        history = [dict(env_steps=budget, state_coverage_repeats=[0.5] * 3, mutual_information_repeats=[1.0] * 3)]
        return dict(fake_run("DoorMaze", "rest", seed, [0.5] * 3, [1.0] * 3), total_timesteps=budget,
                    training_code="blob", train_seconds=1.0, history=history)

    def report():
        with open(tmp_path / "results" / "navigation.json") as f:
            return json.load(f)

    study = navigation.study(args)
    runner.record(study, navigation.job("DoorMaze", "rest", 1, args), entry(1))
    shares = {"rest_converged": {"1": {"cells_50": 0.45, "cells_10": 0.96}, "mean_cells_50": 0.45}}
    runner.write(study, report()["runs"], report(), exploration_degradation=shares, workers=2, wall_seconds=5.0)
    runner.record(study, navigation.job("DoorMaze", "rest", 2, args), entry(2))
    assert report()["seeds"] == [1, 2] and report()["exploration_degradation"] == shares
    assert report()["workers"] == 2 and report()["wall_seconds"] == 5.0
    runner.write(study, report()["runs"], report(), workers=1, wall_seconds=7.0)  # an end without Figure 1's folders
    assert report()["exploration_degradation"] == shares and report()["workers"] == 1
    assert list(report())[-1] == "runs"
    other = navigation.Args(mazes=("DoorMaze",), algos=("rest",), seeds=(1,), total_timesteps=76800)
    runner.record(navigation.study(other), navigation.job("DoorMaze", "rest", 1, other), entry(1, 76800))
    assert report()["total_timesteps"] == 76800 and "exploration_degradation" not in report()
    assert len(report()["runs"]) == 3


def test_figure_1_keeps_the_shares_of_seeds_measured_before_and_draws_the_lowest_seed(tmp_path, monkeypatch):
    """A study's end measures Figure 1's right-room shares on the seeds whose DoorMaze folders are here: the seeds
    recorded before stay, the means are over all of them, and the figure, of the lowest seed, is left as it is
    where that seed's folders are gone (a fresh clone running seed 5 does not redraw it from seed 5)."""
    monkeypatch.chdir(tmp_path)
    bins = navigation.rest.VISITATION_BINS

    def folders(seed, right_room):  # DIAYN's training visitation: its left room, and its right room or not
        for algo in ("diayn", "rest"):
            os.makedirs(navigation.run_dir("DoorMaze", algo, seed))
        visitation = np.zeros((2, bins, bins))
        visitation[0, :bins // 2] = 1
        visitation[1, bins // 2:] = right_room
        np.save(os.path.join(navigation.run_dir("DoorMaze", "diayn", seed), "training_visitation.npy"), visitation)

    # every converged skill: one step from the left room's middle to the right room's
    monkeypatch.setattr(navigation, "converged_trajectories", lambda directory: [[np.array([[0.25, 0.5],
                                                                                            [0.75, 0.5]])]])
    keys = ("diayn_training", "diayn_converged", "rest_converged")
    kept = {key: {"1": {"cells_50": 0.9, "cells_10": 0.8}, "mean_cells_50": 0.9, "mean_cells_10": 0.8}
            for key in keys}
    figure = tmp_path / "figure1.png"
    figure.write_bytes(b"seed 1's figure")
    folders(5, right_room=1)
    shares = navigation.exploration_degradation([5], str(figure), kept=kept)
    assert all(shares[key]["1"] == kept[key]["1"] for key in keys)
    assert shares["diayn_training"]["5"] == {"cells_50": 1.0, "cells_10": 1.0}
    assert shares["rest_converged"]["5"] == {"cells_50": 1 / (bins * bins / 2), "cells_10": 1 / 50}
    assert shares["diayn_training"]["mean_cells_50"] == pytest.approx((0.9 + 1.0) / 2)
    assert shares["rest_converged"]["mean_cells_10"] == pytest.approx((0.8 + 1 / 50) / 2)
    assert figure.read_bytes() == b"seed 1's figure"
    folders(1, right_room=0)
    shares = navigation.exploration_degradation([1, 5], str(figure), kept=shares)
    assert shares["diayn_training"]["1"] == {"cells_50": 0.0, "cells_10": 0.0}  # measured again, not kept
    assert shares["diayn_training"]["mean_cells_50"] == pytest.approx(0.5)
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_study_stopped_in_the_middle_of_a_run_goes_on_from_its_checkpoint_to_the_uninterrupted_result(tmp_path,
                                                                                                      monkeypatch):
    """A study killed while a run trains (the study and its rest.py at once, as when a machine stops) does not
    start that run afresh with --skip-existing: rest.py --resume goes on from the run's last checkpoint (the
    folder and its log are kept) and ends with the eval.json of the same run never stopped. A run folder started
    by another command, or with another rest.py, starts afresh."""
    study = [sys.executable, SCRIPT, "--mazes", "DoorMaze", "--algos", "rest", "--seeds", "1",
             "--total-timesteps", "70400"]
    for where in ("stopped", "straight"):
        os.makedirs(tmp_path / where)
    folders = [tmp_path / where / navigation.run_dir("DoorMaze", "rest", 1) for where in ("stopped", "straight")]
    log = folders[0] / "stdout.log"
    process = subprocess.Popen(study, cwd=tmp_path / "stopped", stdout=subprocess.DEVNULL, start_new_session=True)
    try:
        while not (log.is_file() and "round 0 skill 1 " in log.read_text()):  # skill 0's block is checkpointed
            assert process.poll() is None, "the study ended before it was stopped"
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    before = log.read_text()
    for where, flags in (("stopped", ["--skip-existing"]), ("straight", [])):
        done = subprocess.run(study + flags, cwd=tmp_path / where, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stdout + done.stderr
    after = log.read_text()
    assert after.startswith(before) and len(after) > len(before)  # the same folder, gone on with
    assert (folders[0] / "eval.json").read_bytes() == (folders[1] / "eval.json").read_bytes()

    monkeypatch.chdir(tmp_path / "straight")
    directory = navigation.run_dir("DoorMaze", "rest", 1)
    command = [sys.executable, *navigation.job("DoorMaze", "rest", 1, navigation.Args(total_timesteps=70400)).command]
    assert runner.start_or_resume(command, directory, False) == command  # a study without --skip-existing
    assert os.listdir(directory) == ["study_command.json"]
    Path(directory, "checkpoint.pt").write_bytes(b"")
    assert runner.start_or_resume(command, directory, True)[2:] == ["--resume", directory]  # its own command
    started = json.loads(Path(directory, "study_command.json").read_text())
    Path(directory, "study_command.json").write_text(json.dumps(dict(started, training_code="0" * 40)))
    assert runner.start_or_resume(command, directory, True) == command  # another rest.py: afresh, emptied
    assert os.listdir(directory) == ["study_command.json"]
    Path(directory, "checkpoint.pt").write_bytes(b"")
    assert runner.start_or_resume(command + ["--alpha", "3"], directory, True) == command + ["--alpha", "3"]
    assert os.listdir(directory) == ["study_command.json"]


def test_further_rest_py_flags_are_other_runs_recorded_with_them_in_folders_of_their_own(tmp_path, monkeypatch):
    """--rest-args (the authors' RND, for one) reach every run's rest.py; its entries record them, its runs train in
    folders of their own, and in one results file the runs without flags and those with them never stand for each
    other: each --skip-existing reuses only its own, and each report aggregates only its own."""
    monkeypatch.chdir(tmp_path)
    plain = navigation.Args(mazes=("DoorMaze",), algos=("rest",), seeds=(1,), total_timesteps=38400, workers=1,
                            skip_existing=True)
    flagged = navigation.Args(**{**vars(plain), "rest_args": "--rnd-target authors --model-hidden 32"})
    navigation.main(plain)
    navigation.main(flagged)
    with open(tmp_path / "results" / "navigation.json") as f:
        report = json.load(f)
    by_flags = {r.get("rest_args"): r for r in report["runs"]}
    assert set(by_flags) == {None, "--rnd-target authors --model-hidden 32"} and report["rest_args"] == flagged.rest_args
    folder = by_flags[flagged.rest_args]["run_dir"]
    assert folder != by_flags[None]["run_dir"] and folder.startswith(os.path.join("runs", "navigation", "DoorMaze"))
    with open(os.path.join(folder, "eval.json")) as f:
        assert json.load(f)["code_paths"]["fixed"]
    args, _, _ = navigation.rest.load_run(folder)
    assert (args.rnd_target, args.model_hidden) == ("authors", 32)
    assert by_flags[None]["state_coverage_repeats"] != by_flags[flagged.rest_args]["state_coverage_repeats"]
    assert report["aggregates"]["DoorMaze"]["rest"]["state_coverage"]["per_seed"]["1"] == pytest.approx(
        np.mean(by_flags[flagged.rest_args]["state_coverage_repeats"]))
    started = {r["run_dir"]: os.path.getmtime(os.path.join(r["run_dir"], "eval.json")) for r in report["runs"]}
    navigation.main(plain)  # both recorded: nothing trains again, and the plain report is of the plain run
    assert {d: os.path.getmtime(os.path.join(d, "eval.json")) for d in started} == started
    with open(tmp_path / "results" / "navigation.json") as f:
        again = json.load(f)
    assert "rest_args" not in again and len(again["runs"]) == 2
    assert again["aggregates"]["DoorMaze"]["rest"]["state_coverage"]["per_seed"]["1"] == pytest.approx(
        np.mean(by_flags[None]["state_coverage_repeats"]))
