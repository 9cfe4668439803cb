"""What reading and writing a run folder may never do: run code from a checkpoint, leave a partial file after a
failed write, leave a folder behind a refused command, or take a name a folder cannot safely have."""

import json
import os
import shutil
import subprocess
import sys

import pytest
import torch

import rest
from cli import refused, refused_cli, refused_in_process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ["--num-skills", "2", "--epochs-per-skill", "1", "--num-envs", "8", "--num-steps", "25", "--num-minibatches",
        "2", "--update-epochs", "2", "--model-steps", "5", "--eval-rollouts", "2", "--eval-repeats", "1",
        "--total-timesteps", "600"]


def run_cli(*argv, cwd):
    return subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), *argv], capture_output=True, text=True,
                          cwd=cwd, timeout=120)


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A finished tiny DoorMaze run's folder."""
    folder = tmp_path_factory.mktemp("trained")
    rest.main(rest.Args(**{key: value for key, value in (("runs_dir", str(folder)), ("run_name", "run"))},
                        num_skills=2, epochs_per_skill=1, num_envs=8, num_steps=25, num_minibatches=2,
                        update_epochs=2, model_steps=5, eval_rollouts=2, eval_repeats=1, total_timesteps=600))
    return str(folder / "run")


class Payload:
    """A pickled object whose unpickling runs a shell command: what a hostile checkpoint.pt can hold."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def hostile_copy(trained, tmp_path, marker):
    folder = tmp_path / "hostile"
    shutil.copytree(trained, folder)
    payload = torch.load(folder / "checkpoint.pt", weights_only=True)
    payload["args"] = Payload(marker)
    torch.save(payload, folder / "checkpoint.pt")
    return str(folder)


@pytest.mark.parametrize("command", ["--eval", "--resume", "--init-from"])
def test_a_checkpoint_that_would_run_code_is_refused_and_the_code_never_runs(tmp_path, trained, command):
    """Loading a run reads tensors and plain data only: the hostile file's command never runs, in any command."""
    marker = tmp_path / "it-ran"
    folder = hostile_copy(trained, tmp_path, marker)
    argv = [command, folder] if command != "--init-from" else ["--algo", "ppo", "--init-from", folder,
                                                                 "--runs-dir", str(tmp_path / "runs")]
    line = refused_cli(run_cli(*argv, cwd=tmp_path))
    assert "checkpoint" in line and not marker.exists()
    assert not (tmp_path / "runs").exists()  # nothing was made for the refused command



def altered_copy(trained, tmp_path, name, change):
    """A copy of the trained run whose checkpoint.pt `change` altered (the loaded contents, in place)."""
    folder = tmp_path / name
    shutil.copytree(trained, folder)
    payload = torch.load(folder / "checkpoint.pt", weights_only=True)
    change(payload)
    torch.save(payload, folder / "checkpoint.pt")
    return str(folder)


@pytest.mark.parametrize("part, key, value, named", [
    ("args", "num_envs", "abc", "num_envs 'abc' is not of the type Optional[int]"),
    ("args", "env_id", 5, "env_id 5 is not of the type str"),
    ("args", "seed", 1.5, "seed 1.5 is not of the type int"),
    ("args", "rnd_error", "other", "rnd_error 'other'"),
    ("args", "maze", "notadict", "maze 'notadict'"),
    ("progress", "round", "x", "its round is 'x'"),
])
def test_a_checkpoint_value_of_the_wrong_type_is_refused_in_one_line_naming_it(tmp_path, trained, capsys, part,
                                                                                key, value, named):
    """A saved value that its Args field (or the training state) cannot hold is named, never a traceback later."""
    folder = altered_copy(trained, tmp_path, "typed", lambda payload: payload[part].__setitem__(key, value))
    assert named in refused(capsys, rest.main, rest.Args(eval=folder))


def numpy_state(length=None, position=None):
    """A change to a checkpoint's numpy random state: its keys cut to `length`, or its position `position`."""
    def change(payload):
        name, keys, at, *rest = payload["rng"]["numpy"]
        payload["rng"]["numpy"] = (name, keys[:length], at if position is None else position, *rest)
    return change


@pytest.mark.parametrize("command, change, named", [
    ("eval", lambda payload: payload["args"].__setitem__("maze", {"name": "mine", "walls": [[0.5, 0, 0.5, 0.4]],
                                                                  "start": [0.25, 0.5], "horizon": 50}),
     "the run's saved maze: DoorMaze-v0 is a built-in env: only a maze file's run has a maze of its own"),
    ("eval", lambda payload: payload["args"].__setitem__("maze", {"walls": []}),
     "the run's saved maze: the run's maze: missing key 'name'"),
    ("eval", lambda payload: payload["args"].__setitem__("maze", {"name": "m", "walls": [[0.5, 0, 0.5, float("nan")]],
                                                                  "start": [0.2, 0.2], "horizon": 50}),
     "the run's saved maze"),
    ("resume", numpy_state(length=3), "does not fit the networks of its own arguments (index 3 is out of bounds"),
    ("resume", numpy_state(position=2**70), "does not fit the networks of its own arguments (Python int too large"),
], ids=["a maze on a built-in env", "a maze lacking a key", "a maze with NaN", "numpy's state cut short",
        "numpy's position too large"])
def test_a_crafted_checkpoint_is_refused_in_one_line_naming_what_is_wrong(tmp_path, trained, capsys, command,
                                                                         change, named):
    """A checkpoint whose saved maze or random state no run writes is refused in one line, never a traceback."""
    folder = altered_copy(trained, tmp_path, "crafted", change)
    assert named in refused(capsys, rest.main, rest.Args(**{command: folder}))


def test_a_resumed_run_whose_evaluation_history_is_not_one_stops_in_one_line(tmp_path, trained, capsys):
    """eval_history.jsonl with a line rest.py never writes: the resumed run's first evaluation names the file."""
    folder = altered_copy(trained, tmp_path, "history", lambda payload: payload["progress"].__setitem__("round", 0))
    with open(os.path.join(folder, "eval_history.jsonl"), "a") as f:
        f.write("garbage\n")
    line = refused(capsys, rest.main, rest.Args(resume=folder))
    assert line.split(": error: ")[1].startswith(f"{os.path.join(folder, 'eval_history.jsonl')!r} is not a run's "
                                                 "evaluation history (JSONDecodeError")


def test_a_run_folder_inside_another_run_is_refused_through_runs_dir_too(tmp_path, trained, capsys):
    """--runs-dir inside a run folder is refused as --run-name inside one is: --overwrite would delete both."""
    line = refused(capsys, rest.main, rest.Args(env_id="GridWorld2x2-v0", num_skills=2,
                                               runs_dir=os.path.join(trained, "sub"), run_name="x"))
    assert line.split(": error: ")[1] == f"--run-name 'x' is inside the run {trained!r}, which --overwrite would " \
                                         "delete; pick another"
    assert not os.path.exists(os.path.join(trained, "sub"))


def test_a_checkpoint_with_compressed_records_is_refused_before_it_is_unpacked(tmp_path, trained, capsys):
    """A compressed record could unpack to far more memory than its file: torch never writes one, so it is refused."""
    import zipfile
    folder = tmp_path / "compressed"
    shutil.copytree(trained, folder)
    with zipfile.ZipFile(trained + "/checkpoint.pt") as plain, zipfile.ZipFile(
            folder / "checkpoint.pt", "w", zipfile.ZIP_DEFLATED) as packed:
        for record in plain.infolist():
            packed.writestr(record.filename, plain.read(record))
    assert "compressed records" in refused(capsys, rest.main, rest.Args(eval=str(folder)))


def test_a_checkpoint_that_is_no_regular_file_is_refused(tmp_path, trained, capsys):
    folder = tmp_path / "device"
    shutil.copytree(trained, folder)
    os.remove(folder / "checkpoint.pt")
    os.symlink("/dev/zero", folder / "checkpoint.pt")
    assert "is not a regular file" in refused(capsys, rest.main, rest.Args(eval=str(folder)))


@pytest.mark.parametrize("command", ["--eval", "--resume", "--init-from"])
def test_an_empty_run_folder_is_refused_and_nothing_trains(tmp_path, capsys, monkeypatch, command):
    argv = [command, ""] + (["--algo", "ppo"] if command == "--init-from" else [])
    assert f"{command} needs a run folder" in refused_in_process(capsys, monkeypatch, *argv)

def test_the_shipped_checkpoints_load_as_plain_data():
    """Every shipped checkpoint loads with torch's weights-only reader, so its runs are evaluated without risk."""
    folders = sorted(os.listdir(os.path.join(ROOT, "results", "checkpoints")))
    assert len(folders) == 9
    for name in folders:
        torch.load(os.path.join(ROOT, "results", "checkpoints", name, "checkpoint.pt"), weights_only=True)
        args, training, _ = rest.load_run(os.path.join(ROOT, "results", "checkpoints", name))
        assert args.algo in rest.ALGORITHMS and len(training.skills) >= 1


def test_a_refused_init_from_leaves_no_run_folder(tmp_path, trained):
    """--init-from is checked before the run folder exists: a refused command leaves nothing behind."""
    line = refused_cli(run_cli("--algo", "ppo", "--init-from", trained, "--init-skill", "7", "--runs-dir",
                               str(tmp_path / "runs"), cwd=tmp_path))
    assert "--init-skill 7" in line and not (tmp_path / "runs").exists()


@pytest.mark.parametrize("name", ["a\nb", "tab\there", "bell\x07", " ", "  /x", "x" * 256])
def test_run_names_a_folder_cannot_safely_have_are_refused_before_runs_dir_is_made(tmp_path, capsys, name):
    """A run name is printable, not blank and at most 255 bytes a folder; --runs-dir is not made for a refused one."""
    args = rest.Args(run_name=name, runs_dir=str(tmp_path / "runs"))
    line = refused(capsys, rest.main, args)
    assert "--run-name" in line and not (tmp_path / "runs").exists()


def test_a_maze_name_too_long_for_a_folder_is_refused_naming_the_file_and_field(tmp_path, capsys):
    maze = tmp_path / "long.json"
    maze.write_text(json.dumps({"name": "M" * 300, "walls": [], "start": [0.5, 0.5], "horizon": 50}))
    line = refused(capsys, rest.main, rest.Args(env_id=str(maze), runs_dir=str(tmp_path / "runs")))
    assert str(maze) in line and "'name'" in line and not (tmp_path / "runs").exists()


def test_a_stray_temporary_file_of_a_killed_write_is_removed_when_the_run_is_opened(tmp_path, trained):
    folder = tmp_path / "run"
    shutil.copytree(trained, folder)
    for name in ("skills.png.tmp", "checkpoint.pt.tmp"):
        (folder / name).write_bytes(b"partial")
    rest.main(rest.Args(eval=str(folder)))
    assert not [name for name in os.listdir(folder) if name.endswith(".tmp")]


def test_a_full_disk_stops_with_one_line_removes_the_partial_file_and_keeps_the_last_checkpoint(tmp_path, trained):
    """A write that fails for want of space: one line naming the folder and "no space left", no partial file,
    the previous checkpoint intact (so --resume goes on from it)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1200k", "tmpfs", str(disk)]).returncode:
        pytest.skip("needs a small tmpfs (root)")
    try:
        size = os.path.getsize(os.path.join(trained, "checkpoint.pt"))
        (disk / "filler").write_bytes(b"\0" * (shutil.disk_usage(disk).free - int(1.5 * size) - 20_000))
        line = refused_cli(run_cli(*TINY, "--runs-dir", str(disk), "--run-name", "run", cwd=tmp_path))
        folder = disk / "run"
        assert "no space left" in line and str(folder) in line
        assert not [name for name in os.listdir(folder) if name.endswith(".tmp")]
        _, payload = rest.load_checkpoint(str(folder), rest.Args, rest.PROGRESS)  # the last whole checkpoint
        assert payload["progress"]["global_step"] < 600  # a whole checkpoint of an earlier state
    finally:
        subprocess.run(["umount", str(disk)])


def test_a_run_on_a_maze_file_keeps_its_maze_when_the_file_is_edited_or_gone(tmp_path):
    """The maze's data is saved with the run: --eval from another folder, after the file's walls changed or the
    file went, evaluates the run's own maze (the same eval.json), with one line saying the file is not used."""
    maze = tmp_path / "mine.json"
    data = {"name": "Mine", "walls": [[0.5, 0.0, 0.5, 0.45], [0.5, 0.55, 0.5, 1.0]], "start": [0.25, 0.5],
            "horizon": 50}
    maze.write_text(json.dumps(data))
    run = run_cli("--env-id", "mine.json", *TINY, "--runs-dir", "runs", "--run-name", "run", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    folder = tmp_path / "runs" / "run"
    trained = json.loads((folder / "eval.json").read_text())
    assert trained["maze"] == data
    maze.write_text(json.dumps({**data, "walls": [[0.3, 0.0, 0.3, 0.9]]}))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    for edit in ("changed", "gone"):
        if edit == "gone":
            maze.unlink()
        again = run_cli("--eval", str(folder), cwd=tmp_path if edit == "changed" else elsewhere)
        assert again.returncode == 0, again.stderr
        assert [line for line in again.stderr.splitlines() if line.startswith("note:")] == [
            "note: mine.json is not the maze this run was trained on (any more); the run's own maze is used"]
        assert json.loads((folder / "eval.json").read_text()) == trained


@pytest.mark.parametrize("argv, words", [(["--num-skills", "abc"], ["--num-skills", "'abc'"]),
                                         (["--frobnicate", "3"], ["--frobnicate"]),
                                         (["--rnd-error", "median"], ["--rnd-error", "'median'", "'sum'"]),
                                         (["--seed", "1.5"], ["--seed", "'1.5'"])])
def test_a_value_of_the_wrong_type_or_an_unknown_flag_is_refused_in_one_line(tmp_path, argv, words):
    """What the parser refuses gets one line naming the flag and the value, exit 2: not tyro's multi-line box."""
    line = refused_cli(run_cli(*argv, cwd=tmp_path))
    assert all(word in line for word in words), line
