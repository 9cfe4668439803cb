"""Tests of studies/plumbing/runner.py, what every study shares: one study at a time per results file, a bad results
file refused before anything trains, a run recorded once and never also listed as failed, run folders another
process holds left alone, and reuse of a recorded run only by the training code that trained it (or code declared
equivalent)."""

import fcntl
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from cli import refused, refused_cli
from processes import load_study
from runs import TRAINING_CODE, training_code
from studies.plumbing import runner

ROOT = Path(__file__).resolve().parents[1]


navigation = load_study("navigation")


def fake_rest(launched, code=0):
    """A stand-in for rest.py's process: records the command and, exiting 0, leaves a finished maze run whose SC
    is 0.5."""
    def run(command, env, **kwargs):
        launched.append(command)
        if code:
            return subprocess.CompletedProcess(command, code)
        directory = Path("runs", command[command.index("--run-name") + 1])
        steps = int(command[command.index("--total-timesteps") + 1])
        result = dict(env_steps=steps, state_coverage=0.5, mutual_information=1.0,
                      state_coverage_repeats=[0.5] * 3, mutual_information_repeats=[1.0] * 3)
        (directory / "eval.json").write_text(json.dumps(result))
        (directory / "eval_history.jsonl").write_text(json.dumps(result) + "\n")
        torch.save(dict(progress=dict(elapsed=1.0)), directory / "checkpoint.pt")
        return subprocess.CompletedProcess(command, 0)
    return run


def tiny(**changes):
    return navigation.Args(**{**dict(mazes=("DoorMaze",), algos=("rest",), seeds=(1,), total_timesteps=38400,
                                     workers=1), **changes})


def test_two_studies_on_one_results_file_record_every_finished_run_once_and_keep_every_log(tmp_path):
    """A second study on the same results file, started while the first trains, waits for it (one line says so)
    instead of emptying the first one's run folders; with --skip-existing it then reuses the first one's runs: every
    run is recorded once and every run folder keeps the one log of its one training."""
    study = [sys.executable, str(ROOT / "studies" / "navigation.py"), "--name", "X", "--mazes", "DoorMaze", "--algos",
             "rest", "diayn", "--seeds", "1", "--total-timesteps", "38400", "--skip-existing"]
    first = subprocess.Popen(study, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(3)
    second = subprocess.run(study, cwd=tmp_path, capture_output=True, text=True, timeout=900)
    out, err = first.communicate(timeout=900)
    assert first.returncode == 0 and second.returncode == 0, out + err + second.stdout + second.stderr
    assert "results/X.json is being written by another study" in second.stdout
    assert second.stdout.count("(reused)") == 2 and "FAILED" not in second.stdout
    report = json.loads((tmp_path / "results" / "X.json").read_text())
    assert sorted((r["algo"], r["seed"]) for r in report["runs"]) == [("diayn", 1), ("rest", 1)]
    assert report["failed"] == []
    for algo in ("rest", "diayn"):
        log = (tmp_path / navigation.run_dir("DoorMaze", algo, 1, "X") / "stdout.log").read_text()
        assert log.count("\neval {") + log.startswith("eval {") == 1, log[-2000:]


@pytest.mark.parametrize("name", ["navigation", "sensitivity", "locomotion", "halfcheetah", "ppo_check",
                                  "downstream"])
@pytest.mark.parametrize("skip_existing", [False, True])
def test_a_results_file_that_is_not_one_stops_the_study_before_anything_trains(tmp_path, monkeypatch, capsys, name,
                                                                             skip_existing):
    """A truncated results file: one line naming it and exit status 2, with or without --skip-existing, before any
    run starts."""
    module = load_study(name)
    path = {"locomotion": "locomotion.json", "halfcheetah": "halfcheetah.json", "ppo_check": "ppo_check.json",
            "sensitivity": "sensitivity.json", "navigation": "navigation.json",
            "downstream": "downstream_DoorMaze.json"}[name]
    monkeypatch.chdir(tmp_path)
    os.makedirs("results")
    Path("results", path).write_text('{"runs": [{"maze": "DoorMaze", "al')
    monkeypatch.setattr(subprocess, "run", lambda *a, **k: pytest.fail(f"{name} started a run"))
    if name == "downstream":
        monkeypatch.setattr(module, "run_method", lambda *a, **k: pytest.fail("downstream trained a method"))
        args = module.Args(mazes=("DoorMaze",), skip_existing=skip_existing)
    elif name in ("navigation", "sensitivity"):
        args = module.Args(mazes=("DoorMaze",), seeds=(1,), skip_existing=skip_existing)
    else:
        args = module.Args(seeds=(1,), skip_existing=skip_existing)
    line = refused(capsys, module.main, args)
    assert f"results/{path} is not a results file" in line and "nothing was trained" in line


def test_a_run_recorded_by_a_study_killed_before_its_end_is_not_also_listed_as_failed(tmp_path, monkeypatch):
    """A run that failed in one study and then finished in a study killed before its end (which writes the failed
    runs anew) is in the results file's runs and not among its failed runs."""
    monkeypatch.chdir(tmp_path)
    launched = []
    monkeypatch.setattr(subprocess, "run", fake_rest(launched, code=1))
    with pytest.raises(SystemExit):
        navigation.main(tiny())
    report = json.loads(Path("results", "navigation.json").read_text())
    assert report["failed"] == [dict(maze="DoorMaze", algo="rest", seed=1)] and report["runs"] == []
    monkeypatch.setattr(subprocess, "run", fake_rest(launched))

    def killed(*args):
        raise KeyboardInterrupt
    monkeypatch.setattr(navigation, "plot_metrics", killed)  # the study's end, after its runs
    with pytest.raises(KeyboardInterrupt):
        navigation.main(tiny(skip_existing=True))
    report = json.loads(Path("results", "navigation.json").read_text())
    assert [(r["algo"], r["seed"]) for r in report["runs"]] == [("rest", 1)] and report["failed"] == []


def test_a_run_folder_another_process_holds_is_never_emptied(tmp_path, monkeypatch, capsys):
    """rest.py locks its run folder while it runs: a study that would start that run afresh leaves the folder as it
    is and names the job as failed."""
    monkeypatch.chdir(tmp_path)
    launched = []
    monkeypatch.setattr(subprocess, "run", fake_rest(launched))
    job = navigation.job("DoorMaze", "rest", 1, tiny())
    os.makedirs(job.run_dir)
    Path(job.run_dir, "stdout.log").write_text("another process's training\n")
    folder = os.open(job.run_dir, os.O_RDONLY)
    try:
        fcntl.flock(folder, fcntl.LOCK_EX | fcntl.LOCK_NB)  # as rest.py's open_run_folder holds it
        assert runner.start_or_resume([sys.executable, *job.command], job.run_dir, False) is None
        with pytest.raises(SystemExit) as exit_status:
            navigation.main(tiny())
    finally:
        os.close(folder)
    assert exit_status.value.code == 1 and launched == []
    assert f"FAILED DoorMaze rest seed 1: {job.run_dir} is in use by another process" in capsys.readouterr().out
    assert os.listdir(job.run_dir) == ["stdout.log"]
    assert Path(job.run_dir, "stdout.log").read_text() == "another process's training\n"


def test_equivalence_links_lead_from_older_training_code_to_this_one(tmp_path, monkeypatch):
    """benchmarks/equivalent.json: an entry of training code B is of this code when following from -> to links from
    B reaches the current training code's id; a missing file declares nothing."""
    current = training_code()
    monkeypatch.setattr(runner, "EQUIVALENT", tmp_path / "equivalent.json")
    assert runner.trained_by_this_code(current) and not runner.trained_by_this_code("a" * 40)
    a, b, c, d = (letter * 40 for letter in "abcd")
    links = [(a, b), (b, current), (c, d), (d, c)]
    (tmp_path / "equivalent.json").write_text(json.dumps(dict(equivalent=[
        {"from": old, "to": new, "command": "python benchmarks/equivalence.py", "output": "0"} for old, new in links])))
    assert runner.trained_by_this_code("a" * 40) and runner.trained_by_this_code("b" * 40)
    assert not runner.trained_by_this_code("c" * 40)  # a cycle that never reaches this code ends


@pytest.mark.parametrize("name", TRAINING_CODE)
def test_an_edit_to_any_module_training_reads_changes_the_training_code_id(tmp_path, name):
    """The id reuse is keyed on covers every file a seed's numbers depend on (rest.py, runs.py, mazes.py, gridworld.py,
    robots.py, code_paths.py, studies/variants.py): an edit to any one gives another id; an edit elsewhere (the README,
    a study) does not."""
    for path in (*TRAINING_CODE, "README.md", "studies/navigation.py"):
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(ROOT / path, tmp_path / path)
    before = training_code(tmp_path)
    assert before == training_code()
    for elsewhere in ("README.md", "studies/navigation.py"):
        with open(tmp_path / elsewhere, "a") as f:
            f.write("\n")
    assert training_code(tmp_path) == before
    with open(tmp_path / name, "a") as f:
        f.write("\n")
    assert training_code(tmp_path) != before


def test_every_project_module_a_run_executes_is_in_the_training_code():
    """The id covers what a run executes: every module of the project that rest.py (and studies/variants.py, the
    HalfCheetah study's entry point) imports is one of runs.TRAINING_CODE."""
    program = """
import os, sys
import rest, studies.variants
root = os.getcwd()
files = [getattr(module, "__file__", None) or "" for module in list(sys.modules.values())]
print("\\n".join(sorted(os.path.relpath(f, root) for f in files
                        if os.path.isabs(f) and f.startswith(root + os.sep) and ".venv" not in f)))
"""
    ran = subprocess.run([sys.executable, "-c", program], capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert ran.returncode == 0, ran.stderr
    imported = {path for path in ran.stdout.split() if not path.endswith("__init__.py")}
    assert {"rest.py", "mazes.py", "studies/variants.py"} <= imported
    assert imported <= set(TRAINING_CODE), imported - set(TRAINING_CODE)


def test_an_edited_rest_py_is_not_served_the_numbers_of_the_rest_py_that_recorded_them(tmp_path, monkeypatch):
    """--skip-existing reuses a recorded run only for the training code that trained it: the repository's own study
    returns the recorded number; a copy of the project whose rest.py has another default trains the run again, says
    so in one line, and records its own number and training code id; declared equivalent in
    benchmarks/equivalent.json, the copy reuses the recorded run."""
    project = tmp_path / "project"
    (project / "studies").mkdir(parents=True)
    for path in ROOT.glob("*.py"):
        shutil.copy(path, project)
    shutil.copytree(ROOT / "studies", project / "studies", dirs_exist_ok=True,
                    ignore=shutil.ignore_patterns("__pycache__"))
    source = (project / "rest.py").read_text()
    edited = source.replace("alpha=1.0,  # ours: errors", "alpha=0.5,  # ours: errors")
    assert edited != source
    (project / "rest.py").write_text(edited)
    work = tmp_path / "work"
    os.makedirs(work / "results")
    monkeypatch.chdir(work)
    history = [dict(env_steps=38400, state_coverage_repeats=[0.123] * 3, mutual_information_repeats=[1.0] * 3)]
    entry = dict(maze="DoorMaze", algo="rest", seed=1, total_timesteps=38400, run_dir="gone",
                 training_code=training_code(), env_steps=38400, train_seconds=1.0, state_coverage=0.123,
                 mutual_information=1.0, state_coverage_repeats=[0.123] * 3, mutual_information_repeats=[1.0] * 3,
                 history=history)
    Path("results", "navigation.json").write_text(json.dumps(dict(total_timesteps=38400, runs=[entry])))

    launched = []
    monkeypatch.setattr(subprocess, "run", fake_rest(launched))
    args = tiny(skip_existing=True)
    [reused], _ = runner.run(navigation.study(args), [navigation.job("DoorMaze", "rest", 1, args)], args)
    assert (reused["state_coverage"], reused["reused"], launched) == (0.123, True, [])
    monkeypatch.undo()
    monkeypatch.chdir(work)

    study = [sys.executable, str(project / "studies" / "navigation.py"), "--mazes", "DoorMaze", "--algos", "rest",
             "--seeds", "1", "--total-timesteps", "38400", "--skip-existing"]
    (project / "benchmarks").mkdir(exist_ok=True)
    (project / "benchmarks" / "equivalent.json").write_text(json.dumps(dict(equivalent=[dict(
        {"from": training_code(), "to": training_code(project)}, command="", output="")])))
    declared = subprocess.run(study, capture_output=True, text=True, timeout=600)
    assert declared.returncode == 0 and "DoorMaze rest seed 1: SC 0.12 MI 1.00 (reused)" in declared.stdout, \
        declared.stdout + declared.stderr
    (project / "benchmarks" / "equivalent.json").unlink()
    again = subprocess.run(study, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "navigation: 1 recorded runs are of other training code; training them again" in again.stdout
    assert "(reused)" not in again.stdout
    [run] = json.loads(Path("results", "navigation.json").read_text())["runs"]
    assert run["state_coverage_repeats"] != [0.123] * 3 and run["training_code"] == training_code(project)


@pytest.mark.parametrize("script, argv, named", [
    ("navigation", ["--workers", "0"], "--workers 0"),
    ("navigation", ["--mazes", "DoorMaze", "--algos", "rest", "--seeds", "1", "1"], "given twice"),
    ("navigation", ["--mazes", "DoorMaze", "--algos", "rest", "rest", "--seeds", "1"], "given twice"),
    ("navigation", ["--mazes", "DoorMaze", "--algos", "rest", "--seeds", "1", "--rest-args=--seed 7"],
     "--seed is set by the study itself"),
    ("navigation", ["--mazes", "DoorMaze", "--algos", "rest", "--seeds", "1", "--rest-args=--num-envs 0"],
     "--num-envs must be in"),
    ("navigation", ["--mazes", "DoorMaze", "--seeds", "-1"], "--seed must be in"),
    ("navigation", ["--rest-args=\"unclosed"], "No closing quotation"),
    ("navigation", ["--seeds"], "--seeds needs at least one value"),
    ("navigation", ["--workers", "two"], "--workers"),
    ("navigation", ["--mazes", "DoorMaze", "--algos", "rest", "--seeds", "1", "--rest-args=--resume runs/x"],
     "--resume in --rest-args"),
    ("navigation", ["--mazes", "DoorMaze", "--algos", "rest", "--seeds", "1", "--rest-args=--runs-dir elsewhere"],
     "--runs-dir or --run-name in --rest-args"),
    ("navigation", ["--name", "../victim"], "--name '../victim' must be a plain name"),
    ("sensitivity", ["--alpha"], "--alpha needs at least one value"),
    ("locomotion", ["--env-ids", "Hopper-v4", "--seeds", "-1"], "--seed must be in"),
], ids=["no workers", "a seed twice", "an algorithm twice", "a study's own flag", "a bad rest.py value",
        "a negative seed", "bad quoting", "no seeds", "not a number", "resume", "another runs folder", "a path as name",
        "an empty grid", "locomotion's seed"])
def test_a_study_whose_runs_cannot_be_right_is_refused_in_one_line_before_anything_starts(tmp_path, script, argv,
                                                                                          named):
    """Bad input gets one line naming it and exit status 2, checked before any run starts: nothing is trained and
    no results file or run folder is made."""
    done = subprocess.run([sys.executable, str(ROOT / "studies" / f"{script}.py"), *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert named in refused_cli(done) and f"{script}.py: error:" in done.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("folder", ["../victim/DoorMaze/rest/1", "/elsewhere/victim/1", "runs/../../victim/1", "runs"])
def test_a_job_whose_run_folder_is_not_inside_runs_is_refused_and_nothing_is_emptied(tmp_path, monkeypatch, capsys,
                                                                                       folder):
    """The runner empties a run's folder before the run starts afresh, so it refuses, before any, a job whose folder
    is not a folder inside runs/ (a path that a study's name or flags made to lead elsewhere)."""
    monkeypatch.chdir(tmp_path)
    job = navigation.job("DoorMaze", "rest", 1, tiny())
    job.run_dir = folder
    line = refused(capsys, runner.check, navigation.study(tiny()), [job], tiny())
    assert line == f"navigation.py: error: DoorMaze rest seed 1's run folder {folder!r} is not inside runs/"
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("content, named", [
    ("[1]", "not a JSON object"), ('{"runs": 5}', "its runs are not a list"), ("[" * 100_000, "nested too deeply"),
    (None, "not a regular file")], ids=["a list", "runs not a list", "nested", "a FIFO"])
def test_a_results_file_that_is_none_is_refused_unread_or_in_one_line(tmp_path, capsys, content, named):
    """Reading a results file never hangs, never exhausts the machine and never ends in a traceback."""
    path = tmp_path / "results.json"
    os.mkfifo(path) if content is None else path.write_text(content)
    assert named in refused(capsys, runner.read_results, str(path), "navigation.py")
