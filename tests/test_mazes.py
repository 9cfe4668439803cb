"""Property tests of mazes.py: wall-tight physics, the gymnasium envs, the paper's metrics and plot.

Wall crossings are judged by geometry written here from scratch, independent of mazes.sweep.
"""

import subprocess
import sys
from collections import deque
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from hypothesis import assume, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import mazes  # noqa: E402
from mazes import (  # noqa: E402
    CONTACT_GAP, MAZES, SPEED_LIMIT, WALL_MARGIN, Maze, PointMazeEnv, PointMazeVectorEnv, mutual_information,
    plot_skills, reachable_cells, state_coverage, step_physics, sweep,
)

IDS = [f"{name}-v0" for name in MAZES]
examples = settings(deadline=None, max_examples=150)


# ---------------------------------------------------------------- independent geometry
def cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def point_segment_distance(x, a, b):
    ab = b - a
    u = np.clip(((x - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-300), 0.0, 1.0)
    return np.linalg.norm(x - (a + u[..., None] * ab), axis=-1)


def segment_distances(p, q, walls):
    """(B, K) distance between each motion segment p[b] -> q[b] and each wall segment."""
    p, q, a, b = p[:, None], q[:, None], walls[None, :, :2], walls[None, :, 2:]
    crossing = (np.sign(cross(q - p, a - p)) * np.sign(cross(q - p, b - p)) < 0) & (
        np.sign(cross(b - a, p - a)) * np.sign(cross(b - a, q - a)) < 0)
    ends = np.stack([point_segment_distance(p, a, b), point_segment_distance(q, a, b),
                     point_segment_distance(a, p, q), point_segment_distance(b, p, q)])
    return np.where(crossing, 0.0, ends.min(0))


def assert_no_wall_crossed(before, after, walls):
    """No motion segment comes within half the clearance of a wall, and a point changes side of a wall's
    line only where that line is open. A slide bends a step's path at its contact point; the straight
    chord judged here stays on the same side, since no free wall end lies within one step (0.1) of a
    wall across it in these mazes."""
    assert segment_distances(before, after, walls).min() >= WALL_MARGIN / 2
    a, b = walls[None, :, :2], walls[None, :, 2:]
    side_before, side_after = np.sign(cross(b - a, before[:, None] - a)), np.sign(cross(b - a, after[:, None] - a))
    switched = side_before * side_after < 0
    motion = (after - before)[:, None]
    crossing_on_wall = cross(before[:, None] - a, motion) / np.where(switched, cross(b - a, motion), 1.0)
    assert not (switched & (crossing_on_wall >= 0) & (crossing_on_wall <= 1)).any()
    assert ((after > 0) & (after < 1)).all()


def outside_every_clearance(points, walls):
    low = np.minimum(walls[:, :2], walls[:, 2:]) - WALL_MARGIN
    high = np.maximum(walls[:, :2], walls[:, 2:]) + WALL_MARGIN
    inside = ((low <= points[:, None]) & (points[:, None] <= high)).all(-1).any(-1)
    return ~inside & ((points > 0) & (points < 1)).all(-1)


def drive(walls, position, velocity, actions):
    """Step B point masses through actions (T, B, 2), checking every step; returns the positions."""
    trail = [position]
    for action in actions:
        new_position, velocity = step_physics(position, velocity, action, walls)
        assert_no_wall_crossed(position, new_position, walls)
        assert ((velocity ** 2).sum(1) <= SPEED_LIMIT ** 2 * (1 + 1e-12)).all()
        position = new_position
        trail.append(position)
    return np.stack(trail)


# ---------------------------------------------------------------- physics
full_acceleration = st.sampled_from([(x, y) for x in (-0.1, 0.0, 0.1) for y in (-0.1, 0.0, 0.1)])
any_action = st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
held_actions = st.lists(st.tuples(st.one_of(full_acceleration, any_action), st.integers(1, 12)), min_size=1, max_size=6)


@st.composite
def near_a_wall(draw):
    """A maze and a start within 0.02 of one of its walls, inside the square: beside a wall, beyond an
    interior wall's end, or exactly on a door's line (gap 0, past the end)."""
    maze = MAZES[draw(st.sampled_from(list(MAZES)))]
    index = draw(st.integers(0, len(maze.walls) - 1))
    x0, y0, x1, y1 = maze.walls[index]
    beyond_ends = st.one_of(st.floats(-0.1, -2 * WALL_MARGIN), st.floats(1 + 2 * WALL_MARGIN, 1.1))
    gap = draw(st.one_of(st.just(0.0), st.just(WALL_MARGIN * (1 + 1e-9)), st.floats(WALL_MARGIN, 0.02)))
    if gap == 0.0 and index < 4:  # the border has no door
        gap = 0.01
    beside = st.floats(0.0, 1.0) if index < 4 else st.one_of(st.floats(-0.1, 1.1), st.sampled_from([0.0, 1.0]))
    along = draw(beyond_ends if gap == 0.0 else beside)
    normal = np.array([y0 - y1, x1 - x0]) / np.hypot(x1 - x0, y1 - y0)
    on_wall = np.array([x0 + along * (x1 - x0), y0 + along * (y1 - y0)])
    start = on_wall + draw(st.sampled_from([-1, 1])) * gap * normal
    if not ((start > 0) & (start < 1)).all():
        start = 2 * on_wall - start  # the other side of a border wall
    assume(outside_every_clearance(start[None], maze.walls)[0])
    speed, angle = draw(st.floats(0, SPEED_LIMIT)), draw(st.floats(0, 2 * np.pi))
    return maze, start, speed * np.array([np.cos(angle), np.sin(angle)])


@examples
@given(near_a_wall(), held_actions)
def test_random_and_adversarial_actions_never_cross_a_wall_or_leave_the_square(start, held):
    """Section 4.1: 'the agent cannot go through the walls', in [0, 1]^2, even from starts near walls."""
    maze, position, velocity = start
    actions = np.array([action for action, repeats in held for _ in range(repeats)])[:, None]
    drive(maze.walls, position[None], velocity[None], actions)


def adversarial_batch(maze):
    """Starts 0.15 from every wall end and corner (and points just beside them), at full speed towards it
    from 24 directions; actions: full acceleration towards it, then diagonally along the wall, then along."""
    angles = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    shifts = np.array([0.0, 1e-9, WALL_MARGIN, 2 * WALL_MARGIN, 0.01])
    shifts = np.stack(np.meshgrid(np.concatenate([-shifts, shifts[1:]]), [0.0, 1e-9, -1e-9, WALL_MARGIN]), -1)
    shifts = shifts.reshape(-1, 2)
    targets = (maze.walls.reshape(-1, 1, 2) + shifts).reshape(-1, 2)
    direction = np.stack([np.cos(angles), np.sin(angles)], 1)
    starts = (targets[:, None] - 0.15 * direction).reshape(-1, 2)
    heading = np.tile(direction, (len(targets), 1))
    keep = outside_every_clearance(starts, maze.walls)
    starts, heading = starts[keep], heading[keep]
    push = 0.1 * heading / np.abs(heading).max(1, keepdims=True)
    slide = np.stack([-push[:, 1], push[:, 0]], 1)
    actions = np.concatenate([np.repeat(push[None], 8, 0), np.repeat((push + slide)[None], 8, 0),
                              np.repeat(slide[None], 8, 0)])
    return starts, SPEED_LIMIT * heading, actions


@pytest.mark.parametrize("maze", MAZES.values(), ids=list(MAZES))
def test_full_speed_at_every_wall_end_and_corner_from_every_direction_never_tunnels(maze):
    """Section 4.1: walls cannot be passed at door edges, corners and wall ends, head-on or sliding."""
    drive(maze.walls, *adversarial_batch(maze))


@pytest.mark.parametrize("maze", MAZES.values(), ids=list(MAZES))
def test_a_batch_steps_exactly_as_each_of_its_rows_alone(maze):
    """Batching changes nothing: a row's next state is bit-identical whatever else is in the batch."""
    position, velocity, actions = adversarial_batch(maze)
    rows = np.random.default_rng(0).choice(len(position), 40, replace=False)
    for action in actions:
        next_position, next_velocity = step_physics(position, velocity, action, maze.walls)
        for row in rows:
            alone = step_physics(position[row:row + 1], velocity[row:row + 1], action[row:row + 1], maze.walls)
            assert np.array_equal(alone[0][0], next_position[row]) and np.array_equal(alone[1][0], next_velocity[row])
        position, velocity = next_position, next_velocity


@examples
@given(st.tuples(st.floats(-0.2, 0.2), st.floats(-0.2, 0.2)), st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_speed_never_exceeds_the_limit(velocity, action):
    """Section 4.1: velocities lie in {vx^2 + vy^2 <= 0.01} whatever the action."""
    walls = MAZES["DoorMaze"].walls
    _, new_velocity = step_physics(np.array([[0.25, 0.5]]), np.array([velocity]), np.array([action]), walls)
    assert (new_velocity ** 2).sum() <= 0.01 * (1 + 1e-12)


def test_hitting_a_wall_zeroes_the_normal_velocity_and_slides_on_the_tangential_part():
    """Section 4.1 walls: stop at the wall, the normal component of v becomes 0, the tangential part goes on."""
    velocity = np.array([0.1, 0.05]) * 0.1 / np.hypot(0.1, 0.05)  # v + a, rescaled to |v| = 0.1
    walls = MAZES["DoorMaze"].walls
    position, new_velocity = step_physics(np.array([[0.45, 0.2]]), np.array([[0.1, 0.0]]), np.array([[0.0, 0.05]]), walls)
    np.testing.assert_allclose(position[0], [0.5 - WALL_MARGIN - CONTACT_GAP, 0.2 + velocity[1]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(new_velocity[0], [0.0, velocity[1]], rtol=0, atol=1e-15)


def test_moving_along_a_door_line_stops_at_the_door_edge():
    """A point exactly on the door's line, moving along it, stops at the edge instead of entering the wall."""
    walls = MAZES["DoorMaze"].walls
    position, velocity = np.array([[0.5, 0.5]]), np.array([[0.0, 0.1]])
    for _ in range(3):
        position, velocity = step_physics(position, velocity, np.array([[0.0, 0.1]]), walls)
        np.testing.assert_allclose(position[0], [0.5, 0.55 - WALL_MARGIN - CONTACT_GAP], rtol=0, atol=1e-12)
        assert velocity[0, 1] == 0.0


@examples
@given(near_a_wall(), st.floats(0, 2 * np.pi), st.floats(1e-12, 0.2))
def test_sweep_stops_exactly_at_the_first_wall_clearance(start, angle, length):
    """The straight part of a move keeps the clearance from every wall, and a reported contact is real."""
    maze, position, _ = start
    motion = length * np.array([np.cos(angle), np.sin(angle)])
    time, _ = sweep(position[:, None], motion[:, None], mazes.clearance_boxes(maze.walls.tobytes()))
    end = position + min(time[0], 1.0) * motion
    assert segment_distances(position[None], end[None], maze.walls).min() >= WALL_MARGIN * (1 - 1e-6)
    if time[0] <= 1:
        nearest = point_segment_distance(end, maze.walls[:, :2], maze.walls[:, 2:]).min()
        assert nearest <= WALL_MARGIN * np.sqrt(2) * (1 + 1e-6)


@pytest.mark.parametrize("maze", MAZES.values(), ids=list(MAZES))
def test_sweep_in_chunks_of_any_size_changes_no_bit_of_the_physics_or_the_reachable_cells(maze, monkeypatch):
    """sweep takes the paths SWEEP_PAIRS // walls at a time; a path's contact never depends on the other paths,
    so the steps and the reachable cells are bit-identical to taking all paths at once."""
    def run():
        position, velocity, actions = adversarial_batch(maze)
        steps = [position, velocity]
        for action in actions[:6]:
            position, velocity = step_physics(position, velocity, action, maze.walls)
            steps += [position, velocity]
        return [step.tobytes() for step in steps] + [reachable_cells(maze, bins).tobytes() for bins in (10, 25)]

    monkeypatch.setattr(mazes, "SWEEP_PAIRS", 10**12)
    at_once = run()
    monkeypatch.setattr(mazes, "SWEEP_PAIRS", 97 * len(maze.walls))
    assert run() == at_once


def test_a_start_on_a_wall_or_a_diagonal_wall_is_rejected():
    """Maze data is validated: starts must keep the clearance, walls must be axis-aligned."""
    with pytest.raises(ValueError, match="start"):
        Maze("Bad", [(0.5, 0.0, 0.5, 1.0)], start=(0.5, 0.5), horizon=10)
    with pytest.raises(ValueError, match="axis-aligned"):
        Maze("Bad", [(0.2, 0.2, 0.8, 0.8)], start=(0.1, 0.5), horizon=10)


# ---------------------------------------------------------------- reachability within the horizon
def shortest_paths(maze, n=60, clearance=0.03):
    """BFS tree from the start over nodes (i / n, j / n), 8 neighbours, keeping `clearance` from walls."""
    coordinates = np.arange(n + 1) / n
    nodes = np.stack(np.meshgrid(coordinates, coordinates, indexing="ij"), -1).reshape(-1, 2)
    free = point_segment_distance(nodes[:, None], maze.walls[:, :2], maze.walls[:, 2:]).min(1) >= clearance
    start = tuple(np.rint(np.asarray(maze.start) * n).astype(int))
    parent, queue = {start: None}, deque([start])
    while queue:
        i, j = queue.popleft()
        for di, dj in [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]:
            k = (i + di, j + dj)
            if k in parent or not (0 <= k[0] <= n and 0 <= k[1] <= n) or not free[k[0] * (n + 1) + k[1]]:
                continue
            if segment_distances(np.array([(i, j)]) / n, np.array([k]) / n, maze.walls).min() >= clearance / 2:
                parent[k] = (i, j)
                queue.append(k)
    return parent, n


@pytest.mark.parametrize("maze", MAZES.values(), ids=list(MAZES))
def test_every_open_cell_is_reached_within_the_horizon(maze):
    """Every metric cell not inside an obstacle is reached from the start within the horizon (Section 4.1's
    SC needs every cell visitable): the env is driven along BFS paths to each cell, one target per copy."""
    open_cells = reachable_cells(maze)
    assert open_cells.sum() == {"CenterMaze": 84}.get(maze.name, 100)  # only the obstacle's 4 x 4 cells are shut
    parent, n = shortest_paths(maze)
    targets, paths = [], []
    for cell in zip(*np.nonzero(open_cells)):
        in_cell = [node for node in parent if tuple(np.minimum(np.array(node) * 10 // n, 9)) == cell]
        assert in_cell, f"{maze.name}: no path to cell {cell}"
        node, path = in_cell[len(in_cell) // 2], []
        while node is not None:
            path.append(np.array(node) / n)
            node = parent[node]
        targets.append(cell)
        paths.append([np.asarray(maze.start)] + path[::-1])
    length = max(map(len, paths))
    paths = np.array([path + [path[-1]] * (length - len(path)) for path in paths])  # (B, L, 2)
    arc = np.concatenate([np.zeros((len(paths), 1)), np.linalg.norm(np.diff(paths, axis=1), axis=-1).cumsum(1)], 1)
    envs = PointMazeVectorEnv(num_envs=len(paths), maze=maze)
    observations, _ = envs.reset(seed=0)
    progress, rows = np.zeros(len(paths), dtype=int), np.arange(len(paths))
    reached = np.zeros(len(paths), dtype=bool)
    for _ in range(envs.horizon):
        position, velocity = observations[:, :2].astype(np.float64), observations[:, 2:].astype(np.float64)
        window = np.minimum(progress[:, None] + np.arange(12), length - 1)
        progress = window[rows, np.linalg.norm(paths[rows[:, None], window] - position[:, None], axis=-1).argmin(1)]
        goal = paths[rows, (arc <= arc[rows, progress][:, None] + SPEED_LIMIT).sum(1) - 1]
        wanted = goal - position
        wanted *= np.minimum(1.0, SPEED_LIMIT / np.maximum(np.linalg.norm(wanted, axis=1, keepdims=True), 1e-12))
        observations, _, _, _, infos = envs.step(np.clip(wanted - velocity, -0.1, 0.1))
        cell = np.minimum((infos.get("final_obs", observations)[:, :2] * 10).astype(int), 9)
        reached |= (cell == np.array(targets)).all(1)
    missed = np.array(targets)[~reached].tolist()
    assert reached.all(), f"{maze.name}: cells {missed} not reached in {envs.horizon} steps"


# ---------------------------------------------------------------- gymnasium API
@pytest.mark.parametrize("env_id", IDS)
def test_gym_make_and_make_vec_give_the_maze_envs(env_id):
    """`gym.make` and `gym.make_vec` build each maze; walls are (K, 4); make_vec is the native batched env."""
    env = gym.make(env_id)
    walls = env.unwrapped.walls
    assert walls.ndim == 2 and walls.shape[1] == 4 and walls.dtype == np.float64
    check_env(env.unwrapped, skip_render_check=True)
    envs = gym.make_vec(env_id, num_envs=5)
    assert isinstance(envs, PointMazeVectorEnv) and envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    observations, _ = envs.reset(seed=0)
    assert observations.shape == (5, 4) and envs.observation_space.contains(observations)
    assert envs.step(envs.action_space.sample())[0].shape == (5, 4)


def test_importing_twice_registers_once():
    """Re-importing mazes keeps one registration per id, without gymnasium's override warning."""
    code = ("import importlib, warnings, mazes; warnings.simplefilter('error'); importlib.reload(mazes); "
            "import gymnasium as gym; gym.make('DoorMaze-v0')")
    subprocess.run([sys.executable, "-c", code], cwd=Path(mazes.__file__).parent, check=True)


@settings(deadline=None, max_examples=40)
@given(st.sampled_from(list(MAZES)), st.lists(st.lists(any_action, min_size=3, max_size=3), min_size=1, max_size=25))
def test_batched_env_matches_single_envs_step_for_step_across_autoreset(name, actions):
    """The native vector env equals gymnasium's SyncVectorEnv (SAME_STEP) over single envs, autoresets included."""
    batched = PointMazeVectorEnv(num_envs=3, maze=name, horizon=7)
    single = SyncVectorEnv([lambda: PointMazeEnv(name, horizon=7)] * 3, autoreset_mode=AutoresetMode.SAME_STEP)
    assert np.array_equal(batched.reset(seed=1)[0], single.reset(seed=1)[0])
    for action in np.array(actions, dtype=np.float32):
        ours, theirs = batched.step(action), single.step(action)
        for mine, reference in zip(ours[:4], theirs[:4]):
            assert np.array_equal(mine, reference)
        assert batched.observation_space.contains(ours[0])
        assert ("_final_obs" in ours[4]) == ("_final_obs" in theirs[4])
        if "_final_obs" in theirs[4]:
            assert np.array_equal(ours[4]["_final_obs"], theirs[4]["_final_obs"])
            assert np.array_equal(ours[4]["final_obs"], np.stack(theirs[4]["final_obs"]))


def test_reset_starts_every_episode_at_the_start_at_rest():
    """Assumption 4: a deterministic start state, (start, zero velocity), whatever the seed."""
    for name, maze in MAZES.items():
        for seed in (0, 1):
            observation, _ = PointMazeEnv(name).reset(seed=seed)
            np.testing.assert_array_equal(observation, np.float32([*maze.start, 0, 0]))


def test_bad_actions_and_unknown_mazes_raise_clear_errors():
    """Bad input fails loudly: NaN, inf or wrong-shaped actions, unknown maze names."""
    env, envs = PointMazeEnv(), PointMazeVectorEnv(num_envs=2)
    env.reset()
    envs.reset()
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="finite"):
            env.step(bad)
        with pytest.raises(ValueError, match="finite"):
            envs.step([[0.0, 0.0], bad])
    for bad in ([0.0], [0.0, 0.0, 0.0], [[0.0, 0.0]]):
        with pytest.raises(ValueError, match="shape"):
            env.step(bad)
    with pytest.raises(ValueError, match="shape"):
        envs.step([[0.0, 0.0]])
    with pytest.raises(ValueError, match="DoorMaze, CenterMaze, 4RoomMaze, 9RoomMaze"):
        PointMazeEnv("MiddleMaze")
    with pytest.raises(ValueError, match="known mazes"):
        PointMazeVectorEnv(maze="MiddleMaze")


# ---------------------------------------------------------------- metrics
@pytest.mark.parametrize("bins", [10, 50, 200])
@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_cells_of_truncates_positions_times_bins_in_their_own_dtype_even_on_cell_edges(dtype, bins):
    """cells_of(p, bins) == min(int(p * bins), bins - 1), p * bins rounded in p's dtype: the same integers as each
    caller's own binning (float64 in the metrics, float32 training positions), cell edges 0.1, ..., 1.0 included."""
    edges = np.arange(11) / 10
    corners = np.stack(np.meshgrid(edges, edges, indexing="ij"), -1).reshape(-1, 2)
    random = np.random.default_rng(bins).uniform(0, 1, (2000, 2))
    positions = np.concatenate([corners, np.nextafter(corners, 0), np.nextafter(corners, 1), random]).astype(dtype)
    positions = np.clip(positions, 0, 1)
    expected = np.minimum((positions * bins).astype(np.int64), bins - 1)
    cells = mazes.cells_of(positions, bins)
    assert cells.dtype == np.int64 and np.array_equal(cells, expected)
    assert np.array_equal(mazes.cells_of(positions[:12].reshape(4, 3, 2), bins), expected[:12].reshape(4, 3, 2))
    if dtype == np.float32:  # rounding p * bins in float64 instead would move some edge positions to another cell
        assert not np.array_equal(cells, np.minimum((positions.astype(np.float64) * bins).astype(np.int64), bins - 1))


positions = st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1)), min_size=1, max_size=12)
skills = st.lists(positions, min_size=1, max_size=6).map(lambda s: [np.array(p) for p in s])


@examples
@given(skills, st.integers(1, 12), st.randoms(use_true_random=False), positions)
def test_state_coverage_is_a_share_invariant_to_skill_order_and_never_drops_when_adding(skills, bins, random, extra):
    """SC, the share of cells visited by at least one skill, is in [0, 1], order-free, and monotone."""
    coverage = state_coverage(skills, bins)
    assert 0 <= coverage <= 1
    shuffled = random.sample(skills, len(skills))
    assert state_coverage(shuffled, bins) == coverage
    assert state_coverage(skills + [np.array(extra)], bins) >= coverage
    grown = [np.concatenate([skills[0], extra])] + skills[1:]
    assert state_coverage(grown, bins) >= coverage


@examples
@given(skills, st.integers(1, 12), st.randoms(use_true_random=False))
def test_mutual_information_lies_between_zero_and_log_n_and_ignores_skill_order(skills, bins, random):
    """I(S; Z) with uniform p(z) is bounded by 0 and H(Z) = log N."""
    information = mutual_information(skills, bins)
    assert -1e-12 <= information <= np.log(len(skills)) + 1e-12
    assert np.isclose(mutual_information(random.sample(skills, len(skills)), bins), information, rtol=0, atol=1e-12)


@examples
@given(positions, st.lists(st.integers(1, 4), min_size=1, max_size=6), st.integers(1, 12))
def test_mutual_information_is_zero_when_all_skills_share_one_distribution(base, repeats, bins):
    """Skills with the same p(s|z) carry no information about s, even with different numbers of positions."""
    skills = [np.repeat(np.array(base), k, axis=0) for k in repeats]
    assert np.isclose(mutual_information(skills, bins), 0.0, rtol=0, atol=1e-12)


@examples
@given(st.integers(1, 10), st.permutations(range(100)), st.lists(st.integers(1, 5), min_size=20, max_size=20))
def test_mutual_information_is_log_n_when_skills_visit_disjoint_cells(n, cells, counts):
    """Disjoint skills: s determines z, so I(S; Z) = H(Z) = log N whatever each skill's own distribution."""
    centres = (np.array([divmod(cell, 10) for cell in cells]) + 0.5) / 10
    skills = [np.repeat(centres[2 * i:2 * i + 2], counts[2 * i:2 * i + 2], axis=0) for i in range(n)]
    assert np.isclose(mutual_information(skills, 10), np.log(n), rtol=0, atol=1e-12)


def test_metrics_equal_hand_computed_values():
    """SC and MI on a 2 x 2 grid, worked out by hand (Section 4.1's formulas)."""
    skill_a = np.array([(0.1, 0.1), (0.1, 0.1), (0.9, 0.1)])  # cells (0, 0), (0, 0), (1, 0)
    skill_b = np.array([(0.9, 0.1), (1.0, 1.0)])  # cells (1, 0), (1, 1): 1.0 falls in the last cell
    assert state_coverage([skill_a, skill_b], bins=2) == 3 / 4
    open_cells = np.array([[True, False], [True, True]])  # cell (0, 1) shut
    assert state_coverage([skill_a, skill_b], bins=2, cells=open_cells) == 1.0
    assert state_coverage([skill_a], bins=2, cells=open_cells) == 2 / 3
    h_s = -(1 / 3 * np.log(1 / 3) + 5 / 12 * np.log(5 / 12) + 1 / 4 * np.log(1 / 4))  # p(s) = (1/3, 0, 5/12, 1/4)
    h_a, h_b = -(2 / 3 * np.log(2 / 3) + 1 / 3 * np.log(1 / 3)), np.log(2)
    assert np.isclose(mutual_information([skill_a, skill_b], bins=2), h_s - (h_a + h_b) / 2, rtol=0, atol=1e-12)


def test_metrics_reject_bad_inputs():
    """Metric inputs are validated with clear errors."""
    good = np.array([(0.5, 0.5)])
    for bad, message in [([], "none"), ([np.zeros((3,))], "shape"), ([np.zeros((0, 2))], "shape"),
                         ([np.array([(np.nan, 0.5)])], r"\[0, 1\]"), ([np.array([(1.5, 0.5)])], r"\[0, 1\]"),
                         ([np.array([(-0.1, 0.5)])], r"\[0, 1\]")]:
        for metric in (state_coverage, mutual_information):
            with pytest.raises(ValueError, match=message):
                metric(bad)
    with pytest.raises(ValueError, match="bins"):
        mutual_information([good], bins=0)
    with pytest.raises(ValueError, match="mask"):
        state_coverage([good], bins=10, cells=np.ones((9, 9), dtype=bool))


# ---------------------------------------------------------------- plot and CLI
def test_plot_skills_draws_the_walls_and_one_colour_per_skill(tmp_path):
    """Figure 4's left columns: every trajectory a line, one colour per skill, walls drawn."""
    trajectories = [[np.random.default_rng(skill).uniform(0.1, 0.4, (50, 2)) for _ in range(3)] for skill in range(4)]
    ax = plot_skills("DoorMaze", trajectories, path=tmp_path / "door.png", title="random")
    lines = ax.collections[:4]
    assert [len(collection.get_segments()) for collection in lines] == [3, 3, 3, 3]
    assert len({tuple(collection.get_colors()[0]) for collection in lines}) == 4
    assert len(ax.collections[4].get_segments()) == len(MAZES["DoorMaze"].walls)
    assert (tmp_path / "door.png").stat().st_size > 0


def test_cli_draws_all_four_mazes_and_prints_their_metrics(tmp_path, capsys):
    """`python mazes.py --plot out.png`: four panels of random rollouts, SC and MI printed per maze."""
    mazes.main(mazes.Args(plot=str(tmp_path / "mazes.png"), rollouts=2))
    printed = capsys.readouterr().out
    assert all(name in printed for name in MAZES) and (tmp_path / "mazes.png").stat().st_size > 0


@pytest.mark.parametrize("argv, named", [
    (["--num-skills", "0"], "--num-skills 0 must be in [2, 1000]"),
    (["--rollouts", "1000000000000"], "--rollouts 1000000000000 in [1, 1000]"),
    (["--bias", "nan"], "--bias nan must be in [0, 0.1]"),
    (["--plot", "no-such-folder/mazes.png"], "--plot 'no-such-folder/mazes.png' must be a .png file"),
    (["--num-skills", "abc"], "--num-skills"),
], ids=["no skills", "rollouts beyond memory", "NaN bias", "no folder", "not a number"])
def test_cli_refuses_a_bad_value_in_one_line_before_any_rollout(tmp_path, argv, named):
    """`python mazes.py` with a value it cannot draw: one line naming it, exit status 2, no traceback, no figure."""
    done = subprocess.run([sys.executable, str(Path(__file__).resolve().parents[1] / "mazes.py"), *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    [line] = done.stderr.strip().splitlines()
    assert line.startswith("mazes.py: error:") and named in line and list(tmp_path.iterdir()) == []
