"""The 2D navigation benchmark of ReST (Section 4.1): a point mass in four mazes, batched, wall-tight,
with the paper's two metrics (state coverage, mutual information) and Figure 4's trajectory plots.

The point mass lives in [0, 1]^2 and observes (x, y, vx, vy) with vx^2 + vy^2 <= 0.01; it picks a 2-D
acceleration; walls cannot be passed. The appendix with the real layouts is missing, so every layout,
start and horizon below is an assumption, chosen to match the paper's description and figures:

1. Walls are zero-thickness, axis-aligned segments; every maze also has the square's four sides. The
   point mass keeps a clearance of WALL_MARGIN = 1e-4 from every wall, so rounding never puts it on one.
2. Doors are DOOR_WIDTH = 0.1 wide: a real bottleneck (a tenth of a room side) that the point mass,
   at its top speed of 0.1 per step, still crosses in one or two steps.
3. The action is read as an acceleration in [-0.1, 0.1]^2 (the paper prints [0, 0.1], which could never
   move the mass left or down); larger actions are clipped. Velocity v + a is rescaled to |v| <= 0.1.
4. Every episode starts at the maze's start with zero velocity (deterministic; the paper gives no
   initial-state distribution) and is truncated after the maze's horizon; the reward is always 0.
5. The metrics use a DEFAULT_BINS x DEFAULT_BINS = 10 x 10 grid of cells (DISCO-DANCE's maze grid).

Run `python mazes.py --plot results/mazes_random.png` to draw the four mazes with random rollouts.
"""

import functools
import io
import json
import os
import reprlib
import stat
import sys
from dataclasses import dataclass

import code_paths  # noqa: F401  (before numpy: its kernels fixed, as rest.py's)
import gymnasium as gym
import numpy as np
import tyro
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from PIL import Image

SPEED_LIMIT = 0.1  # |v| <= 0.1, i.e. vx^2 + vy^2 <= 0.01 (Section 4.1)
ACCELERATION_LIMIT = 0.1  # each action component is clipped to [-0.1, 0.1] (assumption 3)
DOOR_WIDTH = 0.1  # assumption 2
WALL_MARGIN = 1e-4  # the point mass keeps this clearance from every wall, so rounding can never put it on one
CONTACT_GAP = 1e-9  # a contact stops this far outside the clearance, never exactly on its edge
DEFAULT_BINS = 10  # cells per side of the metric grid (assumption 5)
SWEEP_PAIRS = 2**18  # sweep takes at most this many (wall, path) pairs at once: its memory stays bounded for any maze

# What a maze file may ask for: loading it, checking its reachable cells and evaluating on it stay small and quick.
MAX_FILE_BYTES = 2**20  # 1 MiB: MAX_WALLS walls written at full float precision take under 100 kB
MAX_WALLS = 1_000  # 50 times the built-in mazes' most; every step and the reachability check scan every wall
MAX_HORIZON = 10_000  # 100 times the built-in mazes' longest; evaluation runs rollouts x horizon steps
MAX_NAME_LENGTH = 64  # the name names the run folders, and a file name has at most 255 bytes


# ---------------------------------------------------------------- the mazes: walls, start, horizon
@dataclass(frozen=True, eq=False)
class Maze:
    """A maze is data. `walls` rows are segments (x0, y0, x1, y1); the constructor adds the unit square's
    four sides in front of the walls it is given, so `maze.walls` always holds the border too."""

    name: str
    walls: np.ndarray
    start: tuple[float, float]
    horizon: int

    def __post_init__(self):
        border = [(0, 0, 1, 0), (1, 0, 1, 1), (0, 1, 1, 1), (0, 0, 0, 1)]
        walls = np.array(border + [tuple(wall) for wall in self.walls if tuple(wall) not in border], dtype=np.float64)
        if walls.ndim != 2 or walls.shape[1] != 4 or not np.isfinite(walls).all():
            raise ValueError(f"{self.name}: walls must be finite rows (x0, y0, x1, y1)")
        if ((walls < 0) | (walls > 1)).any():
            raise ValueError(f"{self.name}: walls must lie in [0, 1]^2")
        if not ((walls[:, 0] == walls[:, 2]) | (walls[:, 1] == walls[:, 3])).all():
            raise ValueError(f"{self.name}: walls must be axis-aligned (x0 == x1 or y0 == y1)")
        walls.flags.writeable = False
        object.__setattr__(self, "walls", walls)
        start = np.asarray(self.start, dtype=np.float64)
        low, high = np.minimum(walls[:, :2], walls[:, 2:]), np.maximum(walls[:, :2], walls[:, 2:])
        inside_a_wall = ((low - WALL_MARGIN <= start) & (start <= high + WALL_MARGIN)).all(1).any()
        if start.shape != (2,) or not ((0 < start) & (start < 1)).all() or inside_a_wall:
            raise ValueError(f"{self.name}: start {self.start} must lie in the square, {WALL_MARGIN} clear of walls")
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"{self.name}: horizon must be a positive integer, got {self.horizon}")


def wall_with_doors(orientation, at, doors):
    """The wall across the whole square along x = at ("vertical") or y = at ("horizontal"), open
    DOOR_WIDTH wide around each door centre."""
    ends = [0.0]
    for centre in doors:
        ends += [centre - DOOR_WIDTH / 2, centre + DOOR_WIDTH / 2]
    ends.append(1.0)
    pieces = zip(ends[::2], ends[1::2])
    if orientation == "vertical":
        return [(at, low, at, high) for low, high in pieces]
    return [(low, at, high, at) for low, high in pieces]


# Horizons (assumption): EDL's 2-D mazes use 50-step episodes. Steering along shortest paths reaches
# every open cell within 10, 12, 12 and 14 steps in DoorMaze, CenterMaze, 4RoomMaze and 9RoomMaze (the
# tests drive it), so 50 steps leave a skill time to pass the bottlenecks and spread out behind them;
# 9RoomMaze, four doors from its start to its far room and nine rooms to share, gets 100.
MAZES = {
    maze.name: maze
    for maze in [
        # Figure 1's bottleneck: two rooms, one door in the middle of the wall; start in the left room.
        Maze("DoorMaze", wall_with_doors("vertical", 0.5, [0.5]), start=(0.25, 0.5), horizon=50),
        # A closed square obstacle [0.3, 0.7]^2 in the middle; start in the middle of the left corridor.
        Maze("CenterMaze", [(0.3, 0.3, 0.7, 0.3), (0.7, 0.3, 0.7, 0.7), (0.3, 0.7, 0.7, 0.7), (0.3, 0.3, 0.3, 0.7)],
             start=(0.15, 0.5), horizon=50),
        # 2 x 2 rooms, a door in the middle of every wall between two rooms; start in the lower-left room.
        Maze("4RoomMaze",
             wall_with_doors("vertical", 0.5, [0.25, 0.75]) + wall_with_doors("horizontal", 0.5, [0.25, 0.75]),
             start=(0.25, 0.25), horizon=50),
        # 3 x 3 rooms, a door in the middle of every wall between two rooms; start in the lower-left room.
        Maze("9RoomMaze", [wall for at in (1 / 3, 2 / 3) for orientation in ("vertical", "horizontal")
                           for wall in wall_with_doors(orientation, at, [1 / 6, 1 / 2, 5 / 6])],
             start=(1 / 6, 1 / 6), horizon=100),
    ]
}


def load_maze(path):
    """Your own maze, as data: a JSON file {"name": "MyMaze", "walls": [[x0, y0, x1, y1], ...], "start": [x, y],
    "horizon": 50} (walls besides the square's border, which every maze has), checked by `maze_from_data`. Only a
    regular file of at most MAX_FILE_BYTES is read: a FIFO, a device or a directory is refused unread (opened
    non-blocking, so a FIFO put in its place cannot stall). A bad file raises ValueError, one line naming the file
    and the field."""
    try:
        regular = stat.S_ISREG(os.stat(path).st_mode)
        if regular:
            with open(os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)), "rb") as f:
                regular = stat.S_ISREG(os.fstat(f.fileno()).st_mode)  # the path may have changed since os.stat
                text = f.read(MAX_FILE_BYTES + 1) if regular else b""
    except OSError as error:
        raise ValueError(f"{path}: cannot read it ({error})") from None
    if not regular:
        raise ValueError(f"{path}: not a regular file; a maze file cannot be a FIFO, a device or a directory")
    if len(text) > MAX_FILE_BYTES:
        raise ValueError(f"{path}: larger than MAX_FILE_BYTES = {MAX_FILE_BYTES} bytes")
    try:
        data = json.loads(text)
    except RecursionError:
        raise ValueError(f"{path}: JSON nested too deeply to read; a maze file nests 3 deep") from None
    except ValueError as error:
        raise ValueError(f"{path}: cannot read it as JSON ({error})") from None
    return maze_from_data(data, path)


def maze_from_data(data, source, allow_builtin=False):
    """The Maze that `data` (load_maze's file format, parsed) describes. The Maze constructor's rules hold, the
    start must reach at least one other cell of the metric grid, and the file limits (MAX_WALLS, MAX_HORIZON,
    MAX_NAME_LENGTH) apply. A bad field raises ValueError, one line naming `source` (where the data came from)
    and the field. A built-in maze's name is refused, so that no file passes for a built-in maze; with
    allow_builtin it is accepted when the data is exactly that maze's `maze_data`, and the built-in Maze is
    returned."""
    fields = {"name": str, "walls": list, "start": list, "horizon": int}
    if not isinstance(data, dict):
        raise ValueError(f"{source}: expected a JSON object with keys {', '.join(fields)}")
    for key, kind in fields.items():
        if key not in data:
            raise ValueError(f"{source}: missing key {key!r}")
        if not isinstance(data[key], kind) or isinstance(data[key], bool):
            raise ValueError(f"{source}: {key!r} must be a {kind.__name__}, got {reprlib.repr(data[key])}")
    if unknown := set(data) - set(fields):
        raise ValueError(f"{source}: unknown keys {reprlib.repr(sorted(unknown, key=str))}; a maze has "
                         f"{', '.join(fields)}")
    builtin = allow_builtin and data["name"] in MAZES
    if data["name"] in MAZES and not builtin:
        raise ValueError(f"{source}: 'name' must be new, not a built-in maze ({', '.join(MAZES)}), "
                         f"got {data['name']!r}")
    if not builtin and (not data["name"].isidentifier() or len(data["name"]) > MAX_NAME_LENGTH):
        raise ValueError(f"{source}: 'name' must be an identifier of at most MAX_NAME_LENGTH = {MAX_NAME_LENGTH} "
                         f"characters, got {reprlib.repr(data['name'])}")
    if len(data["walls"]) > MAX_WALLS:
        raise ValueError(f"{source}: 'walls' holds {len(data['walls'])} walls, more than MAX_WALLS = {MAX_WALLS}")
    if not all(isinstance(wall, list) and len(wall) == 4 and all(type(v) in (int, float) for v in wall)
               for wall in data["walls"]):
        raise ValueError(f"{source}: 'walls' must be a list of [x0, y0, x1, y1] number lists")
    if len(data["start"]) != 2 or not all(type(v) in (int, float) for v in data["start"]):
        raise ValueError(f"{source}: 'start' must be [x, y], got {reprlib.repr(data['start'])}")
    if data["horizon"] > MAX_HORIZON:
        raise ValueError(f"{source}: 'horizon' must be at most MAX_HORIZON = {MAX_HORIZON} steps, "
                         f"got {reprlib.repr(data['horizon'])}")
    try:
        maze = Maze(data["name"], np.array(data["walls"], dtype=np.float64).reshape(-1, 4), tuple(data["start"]),
                    data["horizon"])
    except OverflowError:
        raise ValueError(f"{source}: 'walls' and 'start' must lie in [0, 1], got a number beyond floats") from None
    except ValueError as error:
        raise ValueError(f"{source}: {error}") from None
    if builtin:
        known = MAZES[maze.name]
        if (maze.walls.tobytes(), maze.start, maze.horizon) != (known.walls.tobytes(), known.start, known.horizon):
            raise ValueError(f"{source}: 'name' {maze.name} is a built-in maze, but the walls, start or horizon differ")
        return known
    if reachable_cells(maze).sum() < 2:
        raise ValueError(f"{source}: the start reaches no other cell of the {DEFAULT_BINS} x {DEFAULT_BINS} grid")
    return maze


def maze_data(maze):
    """A maze (or its name) as plain JSON data in load_maze's file format: name, walls without the square's
    border (the constructor adds it), start, horizon. maze_from_data(maze_data(maze), source) rebuilds the same
    walls, byte for byte, start, horizon and name (allow_builtin=True for a built-in maze)."""
    maze = resolve_maze(maze)
    return {"name": maze.name, "walls": maze.walls[4:].tolist(), "start": [float(v) for v in maze.start],
            "horizon": int(maze.horizon)}


def maze_for_run(path, saved=None):
    """The maze data a run on the file `path` uses: the file's; or, for a run that has its own (--eval, --resume:
    `saved`), that one, noting in one line a file that is gone or changed since (it is never used then). Saved data
    is checked as a file's is (a checkpoint that no run wrote may hold anything), and only a maze file's run has it."""
    if saved is not None:
        try:
            maze_of_data(saved)
        except TypeError as error:  # not JSON data at all
            raise ValueError(f"the run's maze: {error}") from None
        if not path.endswith(".json"):
            raise ValueError(f"{path} is a built-in env: only a maze file's run has a maze of its own")
    try:
        data = maze_data(load_maze(path))
    except ValueError:
        if saved is None:
            raise
        data = None
    if saved is not None and data != saved:
        print(f"note: {path} is not the maze this run was trained on (any more); the run's own maze is used",
              file=sys.stderr)
    return saved or data


@functools.lru_cache(maxsize=4)
def cached_maze(text):
    return maze_from_data(json.loads(text), "the run's maze")


def maze_of_data(data):
    """The Maze of a run's saved maze data (checked as a file's would be, once per process)."""
    return cached_maze(json.dumps(data))


def resolve_maze(maze):
    """A Maze, given itself or its name."""
    if isinstance(maze, Maze):
        return maze
    if maze not in MAZES:
        raise ValueError(f"unknown maze {maze!r}; known mazes: {', '.join(MAZES)}")
    return MAZES[maze]


# ---------------------------------------------------------------- physics: one vectorised step
@functools.lru_cache(maxsize=32)
def clearance_boxes(wall_bytes):
    """Centre and half-size, each (2, K, 1) [axis, wall, -], of every wall widened by WALL_MARGIN on all
    sides. Cached on the walls' bytes: building them costs more than a step."""
    walls = np.frombuffer(wall_bytes).reshape(-1, 4)
    low = np.minimum(walls[:, :2], walls[:, 2:]) - WALL_MARGIN
    high = np.maximum(walls[:, :2], walls[:, 2:]) + WALL_MARGIN
    return ((low + high) / 2).T[:, :, None], ((high - low) / 2).T[:, :, None]


def sweep(position, motion, boxes):
    """First contact of each straight path position + t * motion, t >= 0, with a wall's clearance box.

    position, motion: (2, B); boxes: `clearance_boxes(walls.tobytes())`. Returns (time, normal): time
    (B,) of the first contact (> 1: none within this motion) and normal (2, B), true for the motion
    component that the contacted face blocks (x for a face normal to x; both at an exact corner), false
    everywhere when there is no contact within this motion. Slab method: on axis a the path is inside a
    box, centre c and half-size h, for t between (c - p) / d -/+ h / |d|; it touches the box when its
    latest entry comes no later than its earliest exit. Elementwise only, so a row's result never depends
    on the other rows (a matrix product would round differently for different B); that lets it take the
    paths SWEEP_PAIRS // walls at a time, bounding its memory for any maze without changing a bit.
    """
    centre, half = boxes
    width = max(1, SWEEP_PAIRS // centre.shape[1])
    if position.shape[1] > width:
        parts = [sweep(position[:, i:i + width], motion[:, i:i + width], boxes)
                 for i in range(0, position.shape[1], width)]
        return np.concatenate([time for time, _ in parts]), np.concatenate([normal for _, normal in parts], 1)
    inverse = 1.0 / (motion + np.copysign(1e-200, motion))  # a still axis gets huge slab times, never 0/0
    middle = (centre - position[:, None]) * inverse[:, None]  # (axis, wall, env)
    spread = half * np.abs(inverse)[:, None]
    entries, exits = middle - spread, middle + spread
    entry = np.maximum(np.maximum(entries[0], entries[1]), 0.0)
    contact = np.where(entry <= np.minimum(exits[0], exits[1]), entry, np.inf)
    first, env = contact.argmin(0), np.arange(position.shape[1])
    time = contact[first, env]
    return time, (entries[:, first, env] == time) & (time <= 1.0)


def step_physics(position, velocity, action, walls):
    """One step of B point masses: arrays (B, 2) in, (position, velocity) (B, 2) out.

    v' = v + clip(a, -0.1, 0.1), rescaled so |v'| <= 0.1; then the mass moves by v' along a straight path
    until it touches a wall's clearance box (WALL_MARGIN wide): it stops CONTACT_GAP short, the velocity
    component normal to that wall becomes 0, the tangential part is kept and the rest of the tangential
    motion slides on, again stopping at the next wall. Walls are axis-aligned, so each contact zeroes one
    component and after the slide's contact nothing is left to move. Positions must start outside every
    clearance box (the envs guarantee it); they then stay outside. A position inside one never moves.
    """
    boxes = clearance_boxes(np.ascontiguousarray(walls, dtype=np.float64).tobytes())
    position = np.ascontiguousarray(position.T)  # (2, B) rows: every broadcast below runs along B
    velocity = np.ascontiguousarray(velocity.T) + np.clip(action.T, -ACCELERATION_LIMIT, ACCELERATION_LIMIT)
    speed = np.sqrt(velocity[0] * velocity[0] + velocity[1] * velocity[1])  # not hypot: sqrt rounds alike for any B
    velocity = velocity * (SPEED_LIMIT / np.maximum(speed, SPEED_LIMIT))
    time, normal = sweep(position, velocity, boxes)  # move by v' (one time unit per step) ...
    travelled = np.minimum(time, 1.0)
    position = position + velocity * travelled - normal * np.copysign(CONTACT_GAP, velocity)
    velocity = np.where(normal, 0.0, velocity)
    slide = velocity * (1.0 - travelled)  # ... then slide on by the rest of the move's tangential part
    time, normal = sweep(position, slide, boxes)
    position = position + slide * np.minimum(time, 1.0) - normal * np.copysign(CONTACT_GAP, slide)
    velocity = np.where(normal, 0.0, velocity)
    return position.T, velocity.T


# ---------------------------------------------------------------- environments (gymnasium 1.x)
def observation_space():
    return gym.spaces.Box(np.array([0, 0, -SPEED_LIMIT, -SPEED_LIMIT], dtype=np.float32),
                          np.array([1, 1, SPEED_LIMIT, SPEED_LIMIT], dtype=np.float32), dtype=np.float32)


def action_space():
    return gym.spaces.Box(-ACCELERATION_LIMIT, ACCELERATION_LIMIT, (2,), dtype=np.float32)


def checked_actions(actions, shape):
    """Actions as float64 of the given shape; wrong shapes, NaN and inf raise ValueError."""
    actions = np.asarray(actions, dtype=np.float64)
    if actions.shape != shape:
        raise ValueError(f"actions must have shape {shape}, got {actions.shape}")
    if not np.isfinite(actions).all():
        raise ValueError(f"actions must be finite, got NaN or inf in {actions.tolist()}")
    return actions


def checked_horizon(maze, horizon):
    horizon = maze.horizon if horizon is None else horizon
    if int(horizon) != horizon or horizon < 1:
        raise ValueError(f"horizon must be a positive integer, got {horizon}")
    return int(horizon)


class PointMazeEnv(gym.Env):
    """One point mass in a maze. Observation (x, y, vx, vy) float32, action a 2-D acceleration. Every
    episode starts at maze.start at rest and is truncated after `horizon` steps (maze.horizon unless
    given); reward 0.0 (skill discovery is reward-free), never terminated. `seed` only seeds np_random:
    the maze itself has no randomness."""

    metadata = {"render_modes": []}

    def __init__(self, maze="DoorMaze", horizon=None):
        self.maze = resolve_maze(maze)
        self.walls = self.maze.walls
        self.horizon = checked_horizon(self.maze, horizon)
        self.observation_space = observation_space()
        self.action_space = action_space()

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position, self.velocity, self.elapsed = np.array([self.maze.start]), np.zeros((1, 2)), 0
        return np.concatenate([self.position[0], self.velocity[0]], dtype=np.float32), {}

    def step(self, action):
        action = checked_actions(action, (2,))
        self.position, self.velocity = step_physics(self.position, self.velocity, action[None], self.walls)
        self.elapsed += 1
        observation = np.concatenate([self.position[0], self.velocity[0]], dtype=np.float32)
        return observation, 0.0, False, self.elapsed >= self.horizon, {}


class PointMazeVectorEnv(gym.vector.VectorEnv):
    """`num_envs` point masses in one maze, stepped as one array operation. Autoreset: SAME_STEP, as in
    gymnasium's SyncVectorEnv: at the step where the copies truncate, the returned observations are
    already the reset ones and infos["final_obs"] holds the last real ones, with infos["_final_obs"] the
    mask of the copies that ended (those keys appear only on such steps). Unlike SyncVectorEnv's object
    array, final_obs is a dense float32 (num_envs, 4) array. All copies start together and share the
    horizon, so they always truncate and reset together."""

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs=1, maze="DoorMaze", horizon=None):
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs}")
        self.num_envs = int(num_envs)
        self.maze = resolve_maze(maze)
        self.walls = self.maze.walls
        self.horizon = checked_horizon(self.maze, horizon)
        self.single_observation_space, self.single_action_space = observation_space(), action_space()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.position = np.tile(np.asarray(self.maze.start, dtype=np.float64), (self.num_envs, 1))
        self.velocity, self.elapsed = np.zeros((self.num_envs, 2)), 0
        return np.concatenate([self.position, self.velocity], axis=1, dtype=np.float32), {}

    def step(self, actions):
        actions = checked_actions(actions, (self.num_envs, 2))
        self.position, self.velocity = step_physics(self.position, self.velocity, actions, self.walls)
        self.elapsed += 1
        observations = np.concatenate([self.position, self.velocity], axis=1, dtype=np.float32)
        truncated = np.full(self.num_envs, self.elapsed >= self.horizon)
        infos = {}
        if self.elapsed >= self.horizon:
            infos = {"final_obs": observations, "_final_obs": truncated.copy()}
            observations, _ = self.reset()
        return observations, np.zeros(self.num_envs), np.zeros(self.num_envs, dtype=bool), truncated, infos


for _name in MAZES:
    if f"{_name}-v0" not in gym.registry:  # importing twice must not register twice
        gym.register(id=f"{_name}-v0", entry_point=PointMazeEnv, vector_entry_point=PointMazeVectorEnv,
                     kwargs={"maze": _name})


# ---------------------------------------------------------------- metrics (Section 4.1, "Evaluation Metrics")
def cells_of(positions, bins):
    """The bins x bins grid cells of positions [..., 2] in [0, 1]^2: int64 [..., 2] of (column, row) = (i, j)
    indices in [0, bins - 1]. Cell (i, j) is x in [i / bins, (i + 1) / bins), y in [j / bins, (j + 1) / bins);
    a coordinate of exactly 1.0 falls in the last cell. positions * bins is rounded in the positions' own
    dtype (float32 stays float32), then truncated."""
    positions = np.asarray(positions)
    return np.clip((positions * positions.dtype.type(bins)).astype(np.int64), 0, bins - 1)


def cell_counts(positions_per_skill, bins):
    """(N, bins * bins) visit counts: row i counts skill i's positions per cell (i, j) of `cells_of`,
    flattened as i * bins + j; positions are taken as float64."""
    if int(bins) != bins or bins < 1:
        raise ValueError(f"bins must be a positive integer, got {bins}")
    if len(positions_per_skill) == 0:
        raise ValueError("positions_per_skill must hold one (M, 2) array per skill, got none")
    counts = np.zeros((len(positions_per_skill), bins * bins), dtype=np.int64)
    for skill, positions in enumerate(positions_per_skill):
        positions = np.asarray(positions, dtype=np.float64)
        if positions.ndim != 2 or positions.shape[1] != 2 or len(positions) == 0:
            raise ValueError(f"skill {skill}: positions must be a non-empty (M, 2) array, got shape {positions.shape}")
        if not (np.isfinite(positions).all() and (positions >= 0).all() and (positions <= 1).all()):
            raise ValueError(f"skill {skill}: positions must be finite and lie in [0, 1]^2")
        cell = cells_of(positions, bins)
        counts[skill] = np.bincount(cell[:, 0] * bins + cell[:, 1], minlength=bins * bins)
    return counts


def state_coverage(positions_per_skill, bins=DEFAULT_BINS, cells=None):
    """SC = |{cells visited by at least one skill} & C| / |C| over a bins x bins grid on [0, 1]^2.

    C, the cells that count, is `cells` (a (bins, bins) bool mask; cells[i, j] as in `cell_counts`), or
    all bins^2 cells when None. Pass cells=reachable_cells(maze, bins) so that cells no trajectory can
    enter (CenterMaze's obstacle) do not count: then SC = 1 means every reachable cell was visited.
    The paper uses 1 rollout per skill.
    """
    visited = cell_counts(positions_per_skill, bins).sum(0) > 0
    if cells is None:
        return float(visited.mean())
    cells = np.asarray(cells)
    if cells.shape != (bins, bins) or cells.dtype != bool or not cells.any():
        raise ValueError(f"cells must be a ({bins}, {bins}) bool mask with at least one True cell")
    return float(visited[cells.ravel()].mean())


def entropy(probabilities):
    """H(p) = -sum_s p(s) log p(s) over the last axis, in nats, with 0 log 0 = 0."""
    logs = np.log(probabilities, out=np.zeros_like(probabilities), where=probabilities > 0)
    return -(probabilities * logs).sum(-1)


def mutual_information(positions_per_skill, bins=DEFAULT_BINS):
    """I(S; Z) = H(S) - (1/N) sum_i H(S | z_i), in nats, S the cell of a visited position.

    p(s | z_i) is skill i's share of its own positions in cell s (every visited position counted);
    p(s) = (1/N) sum_i p(s | z_i), since p(z) is uniform: skills weigh equally even when their numbers of
    positions differ. 0 <= I <= log N. The paper uses 20 rollouts per skill.
    """
    counts = cell_counts(positions_per_skill, bins)
    given_skill = counts / counts.sum(1, keepdims=True)
    return float(entropy(given_skill.mean(0)) - entropy(given_skill).mean())


def evaluation(repeats, maze, bins=DEFAULT_BINS):
    """The paper's two metrics of one model, each computed once per repeat: `repeats` holds per repeat the
    positions [T+1, 2] of every rollout of every skill. SC from each skill's first rollout over the maze's
    reachable cells, MI from all of them; their means, standard deviations and per-repeat values."""
    cells = reachable_cells(maze, bins)
    coverages = [state_coverage([paths[0] for paths in skills], bins, cells=cells) for skills in repeats]
    informations = [mutual_information([np.concatenate(paths) for paths in skills], bins) for skills in repeats]
    result = {}
    for key, values in (("state_coverage", coverages), ("mutual_information", informations)):
        result.update({key: float(np.mean(values)), f"{key}_std": float(np.std(values)), f"{key}_repeats": values})
    return result


def reachable_cells(maze, bins=DEFAULT_BINS):
    """(bins, bins) bool mask of the cells holding a point that the start connects to without crossing a
    wall: the denominator for `state_coverage`. Flood fill over the n x n nodes at the centres of a finer
    grid, n = bins * ceil(200 / bins) (each cell holds the same number of nodes); two neighbouring nodes
    connect when the straight move between them touches no wall clearance (the physics' own `sweep`).
    A free sliver thinner than 1 / n could be missed; the four mazes have none. The horizon is ignored
    here; the tests check that every such cell is also reached within it."""
    maze = resolve_maze(maze)
    per_cell = -(-200 // bins)
    n = bins * per_cell
    centres = (np.arange(n) + 0.5) / n
    nodes = np.stack([np.repeat(centres, n), np.tile(centres, n)])  # node (i, j) = (centres[i], centres[j])
    boxes = clearance_boxes(maze.walls.tobytes())
    open_x = (sweep(nodes, np.broadcast_to([[1 / n], [0.0]], nodes.shape), boxes)[0] > 1).reshape(n, n)[:-1]
    open_y = (sweep(nodes, np.broadcast_to([[0.0], [1 / n]], nodes.shape), boxes)[0] > 1).reshape(n, n)[:, :-1]
    reached = np.zeros((n, n), dtype=bool)
    reached[tuple(cells_of(maze.start, n))] = True
    while True:
        grown = reached.copy()
        grown[1:] |= reached[:-1] & open_x
        grown[:-1] |= reached[1:] & open_x
        grown[:, 1:] |= reached[:, :-1] & open_y
        grown[:, :-1] |= reached[:, 1:] & open_y
        if np.array_equal(grown, reached):
            return reached.reshape(bins, per_cell, bins, per_cell).any(axis=(1, 3))
        reached = grown


# ---------------------------------------------------------------- Figure 4's left columns
def plot_skills(maze, trajectories_per_skill, path=None, ax=None, title=None):
    """Walls in black, every trajectory (a (T, 2) array of positions) as a line in its skill's colour
    (tab10, skill i in colour i mod 10), the start as a star, on [0, 1]^2 with equal aspect.
    trajectories_per_skill[i] is an iterable of skill i's trajectories. Draws on `ax` (a new figure
    when None), saves a PNG at `path` if given, and returns the axes."""
    maze = resolve_maze(maze)
    if ax is None:
        ax = Figure(figsize=(4, 4)).subplots()
    colours = [f"C{skill % 10}" for skill in range(len(trajectories_per_skill))]
    for colour, trajectories in zip(colours, trajectories_per_skill):
        lines = [np.asarray(trajectory)[:, :2] for trajectory in trajectories]
        ax.add_collection(LineCollection(lines, colors=colour, linewidths=0.8, alpha=0.7))
    ax.add_collection(LineCollection(maze.walls.reshape(-1, 2, 2), colors="black", linewidths=2))
    ax.plot(*maze.start, marker="*", color="black", markersize=12, linestyle="none")
    ax.set(xlim=(0, 1), ylim=(0, 1), aspect="equal", xticks=[], yticks=[], title=title or maze.name)
    if path is not None:
        ax.figure.savefig(path, dpi=150, bbox_inches="tight")
    return ax


# ---------------------------------------------------------------- main: the four mazes under random pseudo-skills
@dataclass
class Args:
    plot: str = "results/mazes_random.png"
    """where to write the 2 x 2 figure of the four mazes"""
    num_skills: int = 10
    """pseudo-skills: random policies, each biased towards its own direction so that colours mean something"""
    rollouts: int = 20
    """rollouts per pseudo-skill (Figure 4 draws 20; MI uses all of them, SC the first of each skill)"""
    bias: float = 0.03
    """size of each pseudo-skill's constant acceleration, added to uniform noise in [-0.1, 0.1]^2"""
    seed: int = 0
    maze_files: tuple[str, ...] = ()
    """your own mazes, JSON files (see load_maze), drawn after the four built-in ones"""


def main(args):
    def refuse(line):
        print(f"mazes.py: error: {line}", file=sys.stderr)
        raise SystemExit(2)
    if not (2 <= args.num_skills <= 1000 and 1 <= args.rollouts <= 1000 and args.num_skills * args.rollouts <= 10**5):
        refuse(f"--num-skills {args.num_skills} must be in [2, 1000] and --rollouts {args.rollouts} in [1, 1000], "
               "at most 10^5 rollouts in all")
    if not 0 <= args.bias <= 0.1:  # NaN too
        refuse(f"--bias {args.bias} must be in [0, 0.1], the action box")
    if not args.plot.endswith(".png") or not os.path.isdir(os.path.dirname(args.plot) or "."):
        refuse(f"--plot {args.plot!r} must be a .png file in an existing folder")
    rng = np.random.default_rng(args.seed)
    try:
        layouts = list(MAZES.values()) + [load_maze(path) for path in args.maze_files]
    except ValueError as error:
        refuse(f"--maze-files {error}")
    rows = -(-len(layouts) // 2)
    figure = Figure(figsize=(8, 4 * rows), layout="constrained")
    angles = 2 * np.pi * np.arange(args.num_skills) / args.num_skills
    bias = np.repeat(args.bias * np.stack([np.cos(angles), np.sin(angles)], 1), args.rollouts, axis=0)
    print(f"{'maze':<12}{'SC':>8}{'MI (nats)':>12}   {args.num_skills} random pseudo-skills x {args.rollouts} rollouts")
    axes = figure.subplots(rows, 2, squeeze=False).ravel()
    for ax in axes[len(layouts):]:
        ax.set_axis_off()
    for ax, maze in zip(axes, layouts):
        envs = PointMazeVectorEnv(num_envs=len(bias), maze=maze)
        observations, _ = envs.reset(seed=args.seed)
        positions = [observations[:, :2]]
        for _ in range(envs.horizon):
            observations, _, _, _, infos = envs.step(bias + rng.uniform(-0.1, 0.1, bias.shape))
            positions.append(infos.get("final_obs", observations)[:, :2])
        trajectories = np.stack(positions, 1).reshape(args.num_skills, args.rollouts, -1, 2)  # skill, rollout, time
        coverage = state_coverage([skill[0] for skill in trajectories], cells=reachable_cells(maze))
        information = mutual_information([skill.reshape(-1, 2) for skill in trajectories])
        print(f"{maze.name:<12}{coverage:>8.2f}{information:>12.3f}   (log N = {np.log(args.num_skills):.3f})")
        plot_skills(maze, trajectories, ax=ax, title=f"{maze.name}  SC {coverage:.2f}  MI {information:.2f}")
    image = io.BytesIO()
    figure.savefig(image, dpi=90)
    Image.open(image).convert("RGB").quantize(64).save(args.plot, optimize=True)  # 64 colours: a 4x smaller PNG
    print(f"wrote {args.plot}")


if __name__ == "__main__":
    from runs import parse  # a bad flag in one line, as rest.py's
    main(parse(Args, sys.argv[1:]))
