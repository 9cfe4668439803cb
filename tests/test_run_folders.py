"""Bad values and sizes are refused before anything runs, a diverging run stops
with its last good checkpoint, and run folders are locked, named safely, written atomically and
read back with one clear line for anything wrong."""

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import pytest
import torch

import rest
import runs
from cli import refused, refused_cli, refused_in_process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PNG_START, PNG_END = b"\x89PNG\r\n\x1a\n", b"IEND\xaeB`\x82"


def small_args(runs_dir, **overrides):
    """tests/test_rest.py's tiny maze run: 3 skills, M = 2, 13 rollouts (the initial RND phase, round 0, two
    blocks of round 1), an evaluation after every round."""
    fields = dict(env_id="DoorMaze-v0", num_skills=3, epochs_per_skill=2, num_envs=8, num_steps=25,
                  num_minibatches=2, update_epochs=2, model_steps=5, total_timesteps=8 * 25 * 13,
                  eval_rollouts=3, eval_repeats=2, eval_every_rounds=1, runs_dir=str(runs_dir), run_name="run")
    fields.update(overrides)
    return rest.Args(**fields)


# A tiny run as command-line flags; ENDLESS has a budget it never reaches (it is killed first).
TINY = ["--num-skills", "2", "--epochs-per-skill", "1", "--num-envs", "8", "--num-steps", "25", "--num-minibatches",
        "2", "--update-epochs", "2", "--model-steps", "5", "--eval-rollouts", "2", "--eval-repeats", "1"]
ENDLESS = [*TINY, "--total-timesteps", "20000000"]


def run_cli(*argv, cwd, timeout=60, **kwargs):
    return subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), *argv], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout, **kwargs)


def start_cli(*argv, cwd, log):
    with open(log, "w") as out:  # a file, not a pipe: a chatty child never blocks on a full pipe
        return subprocess.Popen([sys.executable, os.path.join(ROOT, "rest.py"), *argv], cwd=cwd, stdout=out,
                                stderr=subprocess.STDOUT)


def strict_json(text):
    """json.loads that refuses NaN and Infinity, which Python's json would otherwise read."""
    def no_constant(name):
        raise ValueError(f"{name} in JSON")
    return json.loads(text, parse_constant=no_constant)


def wait_for(condition, process, log, timeout=60):
    deadline = time.time() + timeout
    while not condition():
        if process.poll() is not None:
            pytest.fail(f"rest.py ended with status {process.returncode}:\n{open(log).read()}")
        if time.time() > deadline:
            pytest.fail(f"timed out:\n{open(log).read()}")
        time.sleep(0.001)


def stop(process):
    if process.poll() is None:
        process.send_signal(signal.SIGKILL)
    process.wait()


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One finished tiny run, shared: tests that write into a run folder copy it first."""
    args = small_args(tmp_path_factory.mktemp("trained"))
    result = rest.main(args)
    return os.path.join(args.runs_dir, args.run_name), result


def copy_of(trained, tmp_path, name="run"):
    folder = tmp_path / name
    shutil.copytree(trained[0], folder)
    return folder


# ----------------------------------------------------------------------------- values
def out_of_range(flag, value):
    """A single bad value: the line names the flag, the value and its range."""
    return [flag, value], [flag, f"got {value}"], runs.RANGES[flag[2:].replace("-", "_")][:2]


REFUSED = [out_of_range(flag, value) for flag, value in [
    ("--alpha", "inf"), ("--learning-rate", "inf"), ("--model-learning-rate", "inf"), ("--actor-init-std", "inf"),
    ("--rnd-frequency", "inf"), ("--rnd-frequency", "nan"), ("--rnd-frequency", "-1"), ("--rnd-frequency", "0"),
    ("--gamma", "nan"), ("--gamma", "2"), ("--gamma", "-1"), ("--gae-lambda", "nan"), ("--gae-lambda", "-1"),
    ("--clip-coef", "0"), ("--clip-coef", "-1"), ("--clip-coef", "nan"), ("--clip-coef", "inf"),
    ("--ent-coef", "nan"), ("--vf-coef", "nan"), ("--vf-coef", "inf"), ("--max-grad-norm", "nan"),
    ("--max-grad-norm", "-1"), ("--seed", "4294967296"),
    ("--num-envs", "1000000000"), ("--hidden", "1000000000"), ("--num-skills", "1000000"), ("--bins", "10000"),
    ("--eval-rollouts", "1000000000")]] + [
    (["--num-skills", "1000", "--hidden", "4096"], ["--num-skills 1000", "--hidden 4096", str(runs.MAX_WEIGHTS)], None),
    (["--num-envs", "4096", "--num-steps", "100000"], ["--num-envs", "--num-steps", "409600000",
                                                       str(runs.MAX_ROLLOUT)], None)]


def assert_names_the_value(line, words, bounds):
    for word in words:
        assert word in line
    if bounds:  # the range as "[low, high]" or "(low, high]", in any number format
        low, high = re.search(r"[\[(]([^,]+), ([^\]]+)\]", line).groups()
        assert (float(low), float(high)) == bounds


@pytest.mark.parametrize("argv, words, bounds", REFUSED, ids=[" ".join(argv) for argv, _, _ in REFUSED])
def test_bad_values_and_huge_sizes_are_refused_with_one_line_before_anything_runs(tmp_path, capsys, monkeypatch, argv,
                                                                                 words, bounds):
    """Values: a non-finite, out-of-range or far too large value exits 2 with one line naming it (and
    the range of a single value), before any run folder is opened (a size that got through would allocate or
    train for minutes instead). In this process (tests/cli.py); the next test runs some as the command itself."""
    line = refused_in_process(capsys, monkeypatch, *argv, "--runs-dir", str(tmp_path / "runs"))
    assert_names_the_value(line, words, bounds)
    assert os.listdir(tmp_path) == []  # no run folder, nothing else either


AS_COMMANDS = [REFUSED[0], *REFUSED[-2:]]  # one value and both size products


@pytest.mark.parametrize("argv, words, bounds", AS_COMMANDS, ids=[" ".join(argv) for argv, _, _ in AS_COMMANDS])
def test_the_command_itself_refuses_them_with_one_line_and_no_traceback(tmp_path, argv, words, bounds):
    """The same refusals from `python rest.py ...` in a process of its own: exit status 2, one line, no traceback,
    nothing written."""
    line = refused_cli(run_cli(*argv, "--runs-dir", str(tmp_path / "runs"), cwd=tmp_path))
    assert_names_the_value(line, words, bounds)
    assert os.listdir(tmp_path) == []


def test_largest_numpy_seed_is_accepted():
    """Values: --seed 2**32 - 1, the last seed numpy takes, is accepted (2**32 is refused above)."""
    assert rest.resolve_args(rest.Args(seed=2**32 - 1)).seed == 2**32 - 1


def assert_last_good_state(folder, round, skill):
    """The checkpoint left behind loads, holds only finite numbers and is the one saved before the
    divergence; eval.json, if any, is strict JSON."""
    _, payload = runs.load_checkpoint(str(folder), rest.Args, rest.PROGRESS)
    assert (payload["progress"]["round"], payload["progress"]["skill"]) == (round, skill)
    assert all(torch.isfinite(t).all() for module in payload["modules"] for t in module.values()
               if t.is_floating_point())
    if os.path.exists(os.path.join(folder, "eval.json")):
        with open(os.path.join(folder, "eval.json")) as f:
            strict_json(f.read())


def test_non_finite_loss_stops_training_with_one_line_and_keeps_the_last_good_checkpoint(tmp_path, monkeypatch,
                                                                                          capsys):
    """Values: a loss that becomes NaN (here in round 1's first block) stops the run with one line
    naming it, exit 2; the checkpoint of the end of round 0 and its eval.json stay as they were."""
    original, calls = rest.ppo_update, []

    def diverging(*args, **kwargs):
        stats = original(*args, **kwargs)
        calls.append(1)
        return dict(stats, policy_loss=float("nan")) if len(calls) > 6 else stats  # round 0 is 3 skills x M = 2

    monkeypatch.setattr(rest, "ppo_update", diverging)
    args = small_args(tmp_path)
    line = refused(capsys, rest.main, args)
    assert "policy_loss" in line and "not finite" in line
    assert os.path.exists(tmp_path / "run" / "eval.json")
    assert_last_good_state(tmp_path / "run", round=1, skill=0)


@pytest.mark.parametrize("poisoned_iteration", [4, 3], ids=["last-iteration-of-a-block", "mid-block"])
def test_non_finite_parameter_stops_training_with_one_line_and_keeps_the_last_good_checkpoint(
        tmp_path, monkeypatch, capsys, poisoned_iteration):
    """Values: a parameter of skill 1 that becomes NaN in its block (after the block's last PPO
    iteration, or after its first, so that the next rollout acts with it) stops the run with one line, exit 2;
    the checkpoint of the end of skill 0's block stays, with finite parameters."""
    original, calls = rest.train_iteration, []

    def poisoning(args, training, *rest_of_args, **kwargs):
        stats = original(args, training, *rest_of_args, **kwargs)
        calls.append(1)
        if len(calls) == poisoned_iteration:
            with torch.no_grad():
                training.skills[1].actor[0].weight.fill_(float("nan"))
        return stats

    monkeypatch.setattr(rest, "train_iteration", poisoning)
    line = refused(capsys, rest.main, small_args(tmp_path))
    assert "not finite" in line
    assert_last_good_state(tmp_path / "run", round=0, skill=1)


# ----------------------------------------------------------------------------- run folders
@pytest.mark.parametrize("kept", [("checkpoint.pt", "eval.json"), ("checkpoint.pt",), ("eval.json",)],
                         ids=["checkpoint-and-eval", "checkpoint", "eval"])
def test_new_run_in_a_folder_holding_a_run_is_refused_with_one_line_and_changes_nothing(tmp_path, capsys, trained, kept):
    """Run folders: a new run in a folder holding checkpoint.pt or eval.json is refused with one line
    pointing to --resume, --run-name and --overwrite, and the old run's files stay as they were."""
    folder = copy_of(trained, tmp_path)
    for name in {"checkpoint.pt", "eval.json"} - set(kept):
        (folder / name).unlink()
    before = {name: (folder / name).read_bytes() for name in os.listdir(folder)}
    line = refused(capsys, rest.main, small_args(tmp_path, seed=2))
    for word in ("--resume", "--run-name", "--overwrite"):
        assert word in line
    assert {name: (folder / name).read_bytes() for name in os.listdir(folder)} == before


def test_refused_new_run_leaves_its_folder_unlocked(tmp_path, capsys, trained):
    """Run folders: the lock belongs to a rest.py at work in the folder; after a refused new run, the
    same process (a notebook calling rest.main) can --eval the folder, not told it is in use."""
    folder = copy_of(trained, tmp_path)
    refused(capsys, rest.main, small_args(tmp_path, seed=2))
    assert rest.main(rest.Args(eval=str(folder))) == trained[1]


def test_overwrite_deletes_the_old_run_and_trains_anew(tmp_path, trained):
    """Run folders: --overwrite in a folder holding a run deletes its files and trains a new run,
    whose eval.json replaces the old one."""
    folder = copy_of(trained, tmp_path)
    (folder / "notes.txt").write_text("of the old run")
    old_events = {name for name in os.listdir(folder) if name.startswith("events.out.tfevents")}
    args = small_args(tmp_path, seed=2, overwrite=True)
    result = rest.main(args)
    assert old_events and not old_events & set(os.listdir(folder)) and not os.path.exists(folder / "notes.txt")
    with open(folder / "eval.json") as f:
        assert strict_json(f.read()) == result != trained[1]
    assert result["env_steps"] == args.total_timesteps
    _, payload = runs.load_checkpoint(str(folder), rest.Args, rest.PROGRESS)
    assert payload["args"]["seed"] == 2


def test_a_run_is_never_put_inside_another_nor_deleted_with_the_one_around_it(tmp_path, trained, capsys):
    """No run overwrites another: a --run-name inside a run folder (which that run's --overwrite would delete), or a
    --runs-dir that is one, is refused, and so is an --overwrite of a folder holding another run below it; every
    file stays."""
    folder = copy_of(trained, tmp_path)
    line = refused(capsys, rest.main, small_args(tmp_path, run_name="run/inner"))
    assert "inside the run" in line and not (folder / "inner").exists()
    line = refused(capsys, rest.main, small_args(folder, run_name="inner"))
    assert "inside the run" in line and not (folder / "inner").exists()
    shutil.copytree(trained[0], folder / "videos" / "nested")  # a run that got below another some other way
    line = refused(capsys, rest.main, small_args(tmp_path, overwrite=True))
    assert "--overwrite would delete the run in" in line and "nested" in line
    assert (folder / "eval.json").is_file() and (folder / "videos" / "nested" / "checkpoint.pt").is_file()


def test_second_process_on_a_run_folder_is_refused_at_once_and_the_lock_goes_with_the_first(tmp_path):
    """Run folders: while one rest.py trains in a folder, a second one on it exits 2 at once with one
    line saying it is in use; once the first is killed (SIGKILL), the folder can be used again (--eval of it)."""
    flags = ["--runs-dir", str(tmp_path / "runs"), "--run-name", "run", "--eval-every-rounds", "1000", *ENDLESS]
    folder = tmp_path / "runs" / "run"
    first = start_cli(*flags, cwd=tmp_path, log=tmp_path / "first.log")
    try:
        wait_for(lambda: os.path.exists(folder / "checkpoint.pt"), first, tmp_path / "first.log")
        second = run_cli(*flags, cwd=tmp_path)
        assert "in use" in refused_cli(second)
        assert first.poll() is None  # the first held its lock all along: the second did not wait for it
    finally:
        stop(first)
    assert not os.path.exists(folder / "eval.json")
    evaluated = run_cli("--eval", str(folder), cwd=tmp_path)
    assert evaluated.returncode == 0, evaluated.stderr
    with open(folder / "eval.json") as f:
        assert 0.0 <= strict_json(f.read())["state_coverage"] <= 1.0


@pytest.mark.parametrize("name", ["", "..", "../x", "a/../../b", "ABSOLUTE", "."])
def test_run_name_must_name_a_folder_under_runs_dir(tmp_path, capsys, name):
    """Run folders: --run-name '', '..', '../x', 'a/../../b' or an absolute path is refused with one line,
    and nothing is written anywhere; '.' (the runs dir itself, whose --overwrite would delete every other run)
    is no folder under --runs-dir either."""
    name = str(tmp_path / "elsewhere") if name == "ABSOLUTE" else name
    line = refused(capsys, rest.main, small_args(tmp_path / "runs", run_name=name))
    assert "--run-name" in line
    assert os.listdir(tmp_path) == []


@pytest.mark.parametrize("command, name, value", [("resume", "alpha", 3.0), ("eval", "num_skills", 4),
                                                  ("resume", "eval_rollouts", 5)])
def test_flags_the_saved_run_overrides_are_refused_naming_them(trained, capsys, command, name, value):
    """Run folders: --resume / --eval take every value from the saved run, so a flag it would override
    (--resume RUN --alpha 3, --eval RUN --num-skills 4, an evaluation setting with --resume) is refused with one
    line naming it, before anything is written."""
    before = os.stat(os.path.join(trained[0], "checkpoint.pt")).st_mtime_ns, sorted(os.listdir(trained[0]))
    line = refused(capsys, rest.main, rest.Args(**{command: trained[0], name: value}))
    assert f"{runs.flag(name)} {value}" in line
    assert (os.stat(os.path.join(trained[0], "checkpoint.pt")).st_mtime_ns, sorted(os.listdir(trained[0]))) == before


def test_eval_honours_evaluation_settings_and_records_them_in_eval_json(tmp_path, trained):
    """Run folders: --eval RUN --eval-rollouts 5 --bins 20 evaluates with those settings and eval.json
    records them in evaluation_overrides; they are not kept: a plain --eval gives the run's own numbers again."""
    folder = copy_of(trained, tmp_path)
    result = rest.main(rest.Args(eval=str(folder), eval_rollouts=5, bins=20))
    assert result["evaluation_overrides"] == {"eval_rollouts": 5, "bins": 20}
    with open(folder / "eval.json") as f:
        assert strict_json(f.read()) == result
    assert 0.0 <= result["state_coverage"] <= 1.0
    assert result["mutual_information"] != trained[1]["mutual_information"]  # MI depends on both settings
    assert rest.main(rest.Args(eval=str(folder))) == trained[1]


def test_eval_honours_an_evaluation_setting_given_at_its_default_value(tmp_path, trained):
    """Run folders: --eval RUN --eval-rollouts 20 on a run trained with --eval-rollouts 3 is a setting
    given, to be honoured and recorded, even though 20 is also the flag's default."""
    folder = copy_of(trained, tmp_path)
    result = run_cli("--eval", str(folder), "--eval-rollouts", "20", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    with open(folder / "eval.json") as f:
        assert strict_json(f.read()).get("evaluation_overrides") == {"eval_rollouts": 20}


def test_resume_refuses_a_flag_given_at_its_default_value(tmp_path, trained):
    """Run folders: --resume RUN --num-skills 10 on a 3-skill run is a flag the saved run overrides,
    refused with one line naming it, even though 10 is also the flag's default."""
    folder = copy_of(trained, tmp_path)
    line = refused_cli(run_cli("--resume", str(folder), "--num-skills", "10", cwd=tmp_path))
    assert "--num-skills" in line


def test_kill_in_the_initial_rnd_phase_resumes_to_the_uninterrupted_eval_json(tmp_path, monkeypatch, trained):
    """Run folders: a run killed inside Algorithm 1's initial RND phase keeps the checkpoint saved
    before that phase, and --resume from it ends with the eval.json of the uninterrupted run."""
    original, fits = rest.SkillRNDs.fit, []

    def fit_then_die(model, *fit_args):
        fits.append(1)
        if len(fits) == 2:  # skill 0's predictor is fitted in the initial phase, skill 1's is not
            raise KeyboardInterrupt
        return original(model, *fit_args)

    monkeypatch.setattr(rest.SkillRNDs, "fit", fit_then_die)
    args = small_args(tmp_path)
    with pytest.raises(KeyboardInterrupt):
        rest.main(args)
    monkeypatch.setattr(rest.SkillRNDs, "fit", original)
    _, payload = runs.load_checkpoint(str(tmp_path / "run"), rest.Args, rest.PROGRESS)
    assert payload["progress"]["initialised"] is False and payload["progress"]["global_step"] == 0
    assert rest.main(rest.Args(resume=str(tmp_path / "run"))) == trained[1]  # same args as the shared run


def assert_whole_files(folder, num_skills):
    """What a reader finds in a run folder is whole: eval.json strict JSON, eval_history.jsonl whole lines in
    order, skills.png a complete PNG,
    training_visitation.npy a full array, checkpoint.pt readable; anything else half-written is a *.tmp."""
    names = set(os.listdir(folder))
    if "eval.json" in names:
        with open(folder / "eval.json") as f:
            assert 0.0 <= strict_json(f.read())["state_coverage"] <= 1.0
    if "skills.png" in names:
        data = (folder / "skills.png").read_bytes()
        assert data.startswith(PNG_START) and data.endswith(PNG_END)
    if "training_visitation.npy" in names:
        assert np.load(folder / "training_visitation.npy").shape == (num_skills, rest.VISITATION_BINS,
                                                                     rest.VISITATION_BINS)
    if "eval_history.jsonl" in names:
        text = (folder / "eval_history.jsonl").read_text()
        steps = [strict_json(line)["env_steps"] for line in text.splitlines()]
        assert text.endswith("\n") and steps == sorted(set(steps))
    _, payload = runs.load_checkpoint(str(folder), rest.Args, rest.PROGRESS)
    known = {"checkpoint.pt", "eval.json", "eval_history.jsonl", "skills.png", "training_visitation.npy"}
    assert all(name in known or name.endswith(".tmp") or name.startswith("events.out.tfevents") for name in names)
    return payload["progress"]["global_step"], {name for name in names if name.endswith(".tmp")}


def test_sigkill_at_any_moment_never_leaves_a_partial_eval_json_figure_or_visitation(tmp_path):
    """Run folders: eval.json, skills.png and training_visitation.npy are written atomically: SIGKILLs
    of a run that evaluates after every round (after its first evaluation, in the middle of writing skills.png,
    at a random moment) leave each of them whole or absent, a partial write only as a stray *.tmp, and --resume
    goes on from there."""
    folder, log, rng = tmp_path / "runs" / "run", tmp_path / "run.log", random.Random(18)
    flags = ["--runs-dir", str(tmp_path / "runs"), "--run-name", "run", "--eval-every-rounds", "1", *ENDLESS]
    steps, strays = [], set()
    for kill in ("after the first evaluation", "while skills.png is written", "at a random moment"):
        process = start_cli(*(flags if not steps else ["--resume", str(folder)]), cwd=tmp_path, log=log)
        try:
            if kill == "after the first evaluation":
                wait_for(lambda: os.path.exists(folder / "eval.json"), process, log)
                time.sleep(rng.uniform(0, 0.3))
            elif kill == "while skills.png is written":
                wait_for(lambda: os.path.exists(folder / "skills.png.tmp"), process, log)
            else:  # at a random moment once the resumed run has checkpointed a block of its own
                saved = os.stat(folder / "checkpoint.pt").st_mtime_ns
                wait_for(lambda: os.stat(folder / "checkpoint.pt").st_mtime_ns != saved, process, log)
                time.sleep(rng.uniform(0, 1))
        finally:
            stop(process)
        step, tmp = assert_whole_files(folder, num_skills=2)
        steps.append(step)
        strays |= tmp
    assert "skills.png.tmp" in strays  # a kill did land in the middle of a write
    assert steps == sorted(steps) and steps[-1] > steps[0]  # each --resume went on past the stray files


def modified_checkpoint(trained, tmp_path, edit):
    payload = torch.load(os.path.join(trained[0], "checkpoint.pt"), map_location="cpu", weights_only=True)
    edit(payload)
    folder = tmp_path / "run"
    folder.mkdir()
    torch.save(payload, folder / "checkpoint.pt")
    return str(folder)


@pytest.mark.parametrize("part", ["rng", "progress.round", "rng.python"])
def test_checkpoint_missing_a_part_is_refused_naming_it(tmp_path, capsys, trained, part):
    """Run folders: a checkpoint without one of its parts (its random states, its progress.round, the
    Python random state among its random states) is refused with one line naming what is missing, no KeyError."""
    *outer, last = part.split(".")

    def remove(payload):
        for key in outer:
            payload = payload[key]
        del payload[last]

    folder = modified_checkpoint(trained, tmp_path, remove)
    line = refused(capsys, rest.main, rest.Args(eval=folder))
    assert last in line.replace(folder, "")


@pytest.mark.parametrize("edit", [dict(num_skills=4), dict(hidden=32)], ids=["num_skills", "hidden"])
def test_checkpoint_whose_networks_do_not_fit_its_args_is_refused(tmp_path, capsys, trained, edit):
    """Run folders: a checkpoint of 3 skills whose args were edited to 4 skills (or to another width)
    is refused with one line naming its folder, for --eval and for --resume."""
    folder = modified_checkpoint(trained, tmp_path, lambda payload: payload["args"].update(edit))
    for command in ("eval", "resume"):
        assert folder in refused(capsys, rest.main, rest.Args(**{command: folder}))


def test_run_name_that_is_a_file_is_refused_with_one_line(tmp_path, capsys):
    """Run folders: a --run-name naming a file under --runs-dir is refused with one line, exit 2, and
    the file is left alone; --eval and --resume of it too."""
    (tmp_path / "run").write_text("not a run folder")
    assert str(tmp_path / "run") in refused(capsys, rest.main, small_args(tmp_path))
    for command in ("eval", "resume"):
        assert str(tmp_path / "run") in refused(capsys, rest.main, rest.Args(**{command: str(tmp_path / "run")}))
    assert (tmp_path / "run").read_text() == "not a run folder"


def unprivileged():
    """How to start a child that file permissions apply to: as it is for a normal user; for root, as user
    65534, or else in a new user namespace (unshare --user), where root's override of permissions does not
    reach files. None if neither can start Python."""
    if os.geteuid() != 0:
        return [], {}
    for prefix, kwargs in (([], dict(user=65534, group=65534, extra_groups=[])), (["unshare", "--user"], {})):
        try:
            if subprocess.run([*prefix, sys.executable, "-c", "pass"], capture_output=True, timeout=30,
                              **kwargs).returncode == 0:
                return prefix, kwargs
        except OSError:
            pass
    return None


def test_read_only_run_folder_is_refused_with_one_line():
    """Run folders: a run folder this user cannot write is refused with one line, exit 2, no
    traceback, before anything is trained."""
    launch = unprivileged()
    if launch is None:
        pytest.skip(f"running as root, and neither user 65534 nor a user namespace can start {sys.executable}")
    prefix, kwargs = launch
    base = tempfile.mkdtemp()  # not under tmp_path: user 65534 must be able to reach the folder
    try:
        os.chmod(base, 0o755)
        folder = os.path.join(base, "runs", "run")
        os.makedirs(folder)
        os.makedirs(os.path.join(base, "matplotlib"))
        os.chmod(os.path.join(base, "matplotlib"), 0o777)
        os.chmod(folder, 0o555)
        argv = ["--runs-dir", os.path.join(base, "runs"), "--run-name", "run", *TINY, "--total-timesteps", "1000"]
        result = subprocess.run([*prefix, sys.executable, os.path.join(ROOT, "rest.py"), *argv], capture_output=True,
                                text=True, cwd=base, timeout=60,
                                env=dict(os.environ, MPLCONFIGDIR=os.path.join(base, "matplotlib")), **kwargs)
        line = refused_cli(result)
        assert folder in line
        assert os.listdir(folder) == []
    finally:
        if os.path.isdir(os.path.join(base, "runs", "run")):
            os.chmod(os.path.join(base, "runs", "run"), 0o755)
        shutil.rmtree(base)
