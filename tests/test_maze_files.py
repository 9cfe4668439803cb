"""Your own maze: a JSON file of walls, start and horizon trains and evaluates exactly as the four built-in mazes do,
a malformed file is refused with one line naming the file and the field, exit status 2, and no file can exhaust the
machine's memory or block the run."""

import json
import os
import resource
import subprocess
import sys

import numpy as np
import pytest

import mazes
import rest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
L_MAZE = {"name": "LMaze", "walls": [[0.5, 0.0, 0.5, 0.7], [0.0, 0.7, 0.3, 0.7]], "start": [0.25, 0.25], "horizon": 60}


def write(folder, data, name="maze.json"):
    path = folder / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def test_a_maze_file_is_the_maze_it_describes(tmp_path):
    """load_maze builds the Maze of the file: its walls after the square's border, its start and horizon."""
    maze = mazes.load_maze(write(tmp_path, L_MAZE))
    assert maze.name == "LMaze" and maze.start == (0.25, 0.25) and maze.horizon == 60
    np.testing.assert_array_equal(maze.walls[4:], L_MAZE["walls"])
    assert mazes.reachable_cells(maze).sum() == 100  # the L-shaped wall leaves every cell reachable


def test_a_maze_file_trains_evaluates_and_reloads_as_a_built_in_maze(tmp_path):
    """rest.py --env-id maze.json: SC over the file's reachable cells, MI, skills.png; --eval gives eval.json again."""
    path = write(tmp_path, {**L_MAZE, "walls": L_MAZE["walls"] + [[0.7, 0.7, 0.9, 0.7], [0.7, 0.9, 0.9, 0.9],
                                                                  [0.7, 0.7, 0.7, 0.9], [0.9, 0.7, 0.9, 0.9]]})
    args = rest.Args(env_id=path, num_skills=3, epochs_per_skill=2, num_envs=8, num_steps=30, num_minibatches=2,
                     update_epochs=2, model_steps=5, total_timesteps=8 * 30 * 8, eval_rollouts=3, eval_repeats=2,
                     runs_dir=str(tmp_path / "runs"))
    result = rest.main(args)
    run_dir = tmp_path / "runs" / "LMaze__rest__1"  # named by the maze, not by the file's path
    assert 0.0 < result["state_coverage"] <= 1.0 and 0.0 <= result["mutual_information"] <= np.log(3) + 1e-9
    assert (run_dir / "skills.png").stat().st_size > 0
    cells = mazes.reachable_cells(mazes.load_maze(path))
    assert cells.sum() == 96  # the closed box's 4 cells do not count
    assert all(round(sc * cells.sum()) == sc * cells.sum() for sc in result["state_coverage_repeats"])
    assert rest.main(rest.Args(eval=str(run_dir))) == result


def test_mazes_py_draws_a_maze_file_beside_the_four(tmp_path):
    """python mazes.py --plot F --maze-files M draws the four mazes and M."""
    out = tmp_path / "mazes.png"
    done = subprocess.run([sys.executable, os.path.join(ROOT, "mazes.py"), "--plot", str(out), "--rollouts", "2",
                           "--maze-files", write(tmp_path, L_MAZE)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert "LMaze" in done.stdout and out.stat().st_size > 10_000


@pytest.mark.parametrize("data, words", [
    ("{not json", ["JSON"]),
    ([1, 2], ["JSON object"]),
    ({k: v for k, v in L_MAZE.items() if k != "start"}, ["missing", "start"]),
    ({**L_MAZE, "horizon": "60"}, ["horizon", "int"]),
    ({**L_MAZE, "horizon": 0}, ["horizon", "positive"]),
    ({**L_MAZE, "walls": [[0.5, 0.0, 0.5]]}, ["walls"]),
    ({**L_MAZE, "walls": [[0.2, 0.0, 0.6, 0.7]]}, ["axis-aligned"]),
    ({**L_MAZE, "walls": [[0.5, 0.0, 0.5, 1.5]]}, ["[0, 1]^2"]),
    ({**L_MAZE, "start": [0.5, 0.3]}, ["start", "clear of walls"]),
    ({**L_MAZE, "start": [0.25]}, ["start"]),
    ({**L_MAZE, "walls": [[0.2, 0.2, 0.3, 0.2], [0.2, 0.3, 0.3, 0.3], [0.2, 0.2, 0.2, 0.3], [0.3, 0.2, 0.3, 0.3]]},
     ["reaches no other cell"]),
    ({**L_MAZE, "name": "DoorMaze"}, ["name", "DoorMaze"]),
    ({**L_MAZE, "colour": "red"}, ["unknown", "colour"]),
])
def test_a_malformed_maze_file_is_refused_with_one_line_naming_file_and_field(tmp_path, capsys, data, words):
    """A bad wall, a start inside a wall, no reachable cell beyond the start, a missing key, a wrong type: exit 2,
    one line naming the file and what is wrong, nothing trained."""
    path = write(tmp_path, data)
    with pytest.raises(SystemExit) as exit_status:
        rest.main(rest.Args(env_id=path, runs_dir=str(tmp_path / "runs")))
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert exit_status.value.code == 2 and len(lines) == 1
    assert path in lines[0] and all(word in lines[0] for word in words), lines[0]
    assert not (tmp_path / "runs").exists()


def test_a_malformed_maze_file_on_the_command_line_gives_no_traceback(tmp_path):
    """The same from the shell: exit status 2 and one line, no traceback."""
    path = write(tmp_path, {**L_MAZE, "start": [0.5, 0.3]})
    done = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--env-id", path, "--runs-dir",
                           str(tmp_path / "runs")], capture_output=True, text=True, timeout=120)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr and path in lines[0]


# ---------------------------------------------------------------- files that could exhaust or block the machine
MEMORY_LIMIT = 3 * 2**30  # address space for a rest.py run in these tests: its imports take about 0.7 GiB


def limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))


def link_to_dev_zero(folder):
    path = folder / "zero.json"
    path.symlink_to("/dev/zero")
    return str(path)


def fifo(folder):
    path = folder / "fifo.json"
    os.mkfifo(path)  # nothing ever writes to it: opening it for reading blocks unless done non-blocking
    return str(path)


HOSTILE_FILES = {
    "link_to_dev_zero": (link_to_dev_zero, ["not a regular file"]),
    "fifo": (fifo, ["not a regular file"]),
    "deep_nesting": (lambda folder: write(folder, "[" * 100_000 + "]" * 100_000), ["nested too deeply"]),
    "ten_thousand_walls": (lambda folder: write(folder, {**L_MAZE, "walls": [[0.5, 0.9, 0.5, 0.95]] * 10_000}),
                           ["'walls'", "10000 walls", str(mazes.MAX_WALLS)]),
    "over_the_size_limit": (lambda folder: write(folder, {**L_MAZE, "walls": [[0.5, 0.9, 0.5, 0.95]] * 50_000}),
                            [str(mazes.MAX_FILE_BYTES), "bytes"]),
}


@pytest.mark.parametrize("kind", HOSTILE_FILES)
def test_a_maze_file_that_could_exhaust_or_block_the_machine_is_refused_in_one_line(tmp_path, kind):
    """rest.py --env-id F, for F a link to /dev/zero, a FIFO, 100,000 nested brackets, 10,000 walls or a file over
    MAX_FILE_BYTES: exit status 2 and one line naming the file and why, within a minute and MEMORY_LIMIT."""
    make, words = HOSTILE_FILES[kind]
    path = make(tmp_path)
    done = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--env-id", path, "--runs-dir",
                           str(tmp_path / "runs")], capture_output=True, text=True, timeout=60,
                          preexec_fn=limit_memory)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode == 2 and len(lines) == 1 and "Traceback" not in done.stderr, done.stderr[-2000:]
    assert path in lines[0] and all(word in lines[0] for word in words), lines[0]


def test_a_maze_at_the_wall_limit_loads_within_a_fixed_memory_budget(tmp_path):
    """MAX_WALLS walls: load_maze and its reachability check fit in 256 MiB beyond the imports, since the wall
    checks take (wall, path) pairs in chunks of a fixed size."""
    walls = [[0.01 + i / 50, 0.505 + j / 100, 0.01 + i / 50, 0.507 + j / 100] for i in range(50) for j in range(50)]
    path = write(tmp_path, {**L_MAZE, "walls": walls[:mazes.MAX_WALLS]})
    code = ("import resource, sys, mazes; "
            "size = int(open('/proc/self/statm').read().split()[0]) * resource.getpagesize() + 2**28; "
            "resource.setrlimit(resource.RLIMIT_AS, (size, size)); "
            "print(mazes.reachable_cells(mazes.load_maze(sys.argv[1])).sum())")
    done = subprocess.run([sys.executable, "-c", code, path], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0 and done.stdout.split() == ["100"], done.stderr[-2000:]


@pytest.mark.parametrize("change, words", [
    ({"horizon": 10**9}, ["'horizon'", str(mazes.MAX_HORIZON)]),
    ({"horizon": 10**30}, ["'horizon'", str(mazes.MAX_HORIZON)]),
    ({"walls": [[0.5, 0.9, 0.5, 0.95]] * (mazes.MAX_WALLS + 1)}, ["'walls'", str(mazes.MAX_WALLS)]),
    ({"name": "M" * (mazes.MAX_NAME_LENGTH + 1)}, ["'name'", str(mazes.MAX_NAME_LENGTH)]),
], ids=["horizon_1e9", "horizon_1e30", "walls", "name"])
def test_a_maze_file_asking_beyond_a_limit_is_refused_naming_the_field(tmp_path, change, words):
    """A horizon over MAX_HORIZON, more than MAX_WALLS walls, a name over MAX_NAME_LENGTH: one line naming the
    file, the field and the limit."""
    path = write(tmp_path, {**L_MAZE, **change})
    with pytest.raises(ValueError) as refusal:
        mazes.load_maze(path)
    message = str(refusal.value)
    assert "\n" not in message and path in message and all(word in message for word in words), message


# ---------------------------------------------------------------- a maze as data, for checkpoints and eval.json
@pytest.mark.parametrize("name", [*mazes.MAZES, "LMaze"])
def test_maze_data_round_trips_through_json_to_the_same_maze(tmp_path, name):
    """maze_from_data(maze_data(m)), through JSON, has m's walls byte for byte, its start, horizon and name; a file
    maze's data is its file's contents."""
    maze = mazes.MAZES[name] if name in mazes.MAZES else mazes.load_maze(write(tmp_path, L_MAZE))
    data = json.loads(json.dumps(mazes.maze_data(maze)))
    again = mazes.maze_from_data(data, "the checkpoint", allow_builtin=name in mazes.MAZES)
    assert again.walls.dtype == np.float64 and again.walls.tobytes() == maze.walls.tobytes()
    assert (again.name, again.start, again.horizon) == (maze.name, maze.start, maze.horizon)
    if name == "LMaze":
        assert data == L_MAZE
        assert mazes.load_maze(write(tmp_path, data, "again.json")).walls.tobytes() == maze.walls.tobytes()


def test_maze_from_data_takes_a_built_in_name_only_when_allowed_and_with_exactly_its_data():
    """A built-in maze's data names it: refused by default (a file never passes for a built-in maze), accepted with
    allow_builtin as the built-in Maze itself, and refused when its walls, start or horizon differ."""
    data = mazes.maze_data("DoorMaze")
    assert mazes.maze_from_data(data, "the checkpoint", allow_builtin=True) is mazes.MAZES["DoorMaze"]
    with pytest.raises(ValueError, match="^the checkpoint: 'name' must be new"):
        mazes.maze_from_data(data, "the checkpoint")
    for change in ({"horizon": 51}, {"start": [0.25, 0.4]}, {"walls": data["walls"][:1]}):
        with pytest.raises(ValueError, match="^the checkpoint: 'name' DoorMaze is a built-in maze"):
            mazes.maze_from_data({**data, **change}, "the checkpoint", allow_builtin=True)
    with pytest.raises(ValueError, match="^the checkpoint: 'horizon' must be a int"):
        mazes.maze_from_data({**data, "horizon": "50"}, "the checkpoint", allow_builtin=True)
