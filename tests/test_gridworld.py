"""Properties of gridworld.py, the exact tabular model of Sections 3.1-3.2 of the ReST paper.

Each test's name is the property; its docstring names the paper statement it checks. Checks on
random worlds recompute rewards and best responses by brute force from the grid geometry, not
through gridworld.py's own neighbours, legal_paths or best_response.
"""

import contextlib
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import gridworld  # noqa: E402
from gridworld import (  # noqa: E402
    PAPER_INIT, GridWorld, GridWorldEnv, actions_to_path, best_response, check_paths, parallel_reward,
    path_to_actions, rest_reward, soft_min_reward, train_parallel, train_rest,
)

SCRIPT = Path(gridworld.__file__)
RANDOM = settings(max_examples=150, deadline=None)


# ---------------------------------------------------------------------------------------------------
# Random worlds and an independent brute force
# ---------------------------------------------------------------------------------------------------
@st.composite
def worlds_and_paths(draw, max_horizon=4):
    """A grid up to 3x3 with random walls and start, horizon 1..max_horizon, and 2-4 random first rollouts."""
    rows, cols = draw(st.integers(1, 3)), draw(st.integers(1, 3))
    n = rows * cols
    edges = [(s, s + 1) for s in range(n) if (s + 1) % cols] + [(s, s + cols) for s in range(n - cols)]
    walls = draw(st.sets(st.sampled_from(edges))) if edges else set()
    world = GridWorld(rows, cols, draw(st.integers(0, n - 1)), draw(st.integers(1, max_horizon)), frozenset(walls))
    num_skills = draw(st.integers(2, 4))
    actions = st.lists(st.integers(0, 4), min_size=world.horizon, max_size=world.horizon)
    return world, [actions_to_path(world, draw(actions)) for _ in range(num_skills)]


def one_step(world, a, b):
    """Stay, or a 4-neighbour move that crosses no wall, straight from the geometry."""
    manhattan = abs(a // world.cols - b // world.cols) + abs(a % world.cols - b % world.cols)
    return a == b or (manhattan == 1 and (min(a, b), max(a, b)) not in world.walls)


def brute_force_paths(world):
    """Every legal path, enumerated independently of GridWorld.legal_paths."""
    paths = [(world.start,)]
    for _ in range(world.horizon):
        paths = [p + (b,) for p in paths for b in range(world.n_states) if one_step(world, p[-1], b)]
    return paths


def brute_force_return(reward, path):
    return sum(float(reward[s]) for s in path[1:])


def is_best_response(world, reward, path):
    """Whether `path` is legal and no legal path earns more than it (up to float noise)."""
    best = max(brute_force_return(reward, p) for p in brute_force_paths(world))
    legal = path[0] == world.start and all(one_step(world, a, b) for a, b in zip(path, path[1:]))
    return legal and brute_force_return(reward, path) >= best - 1e-9 * max(1.0, abs(best))


def eq3_reward(world, paths):
    """Eq. 3 written out state by state: log(count_z(s) / sum_k count_k(s)) + log N, 0 where nobody went."""
    reward = np.zeros((len(paths), world.n_states))
    for s in range(world.n_states):
        counts = [path.count(s) for path in paths]
        for z, count in enumerate(counts):
            reward[z, s] = 0.0 if sum(counts) == 0 else (
                -math.inf if count == 0 else math.log(count / sum(counts)) + math.log(len(paths)))
    return reward


def eq7_reward(world, paths, skill, alpha, rnd_error):
    """Eq. 7 over Eq. 8 written out: -log(mean over other skills j of exp(-alpha * e_j(s)))."""
    others = [path for j, path in enumerate(paths) if j != skill]
    return np.array([
        -math.log(sum(math.exp(-alpha * (0.0 if s in path else rnd_error)) for path in others) / len(others))
        for s in range(world.n_states)])


# ---------------------------------------------------------------------------------------------------
# The paper's example, exactly
# ---------------------------------------------------------------------------------------------------
def test_parallel_ends_on_022_and_011_covering_three_states():
    """Sec. 3.1: parallel training with a perfect discriminator converges to {0,2,2}, {0,1,1}; state 3 is lost."""
    result = train_parallel(GridWorld(), PAPER_INIT)
    assert result.status == "converged"
    assert result.skills == ((0, 2, 2), (0, 1, 1))
    assert result.coverage == 0.75


def test_discriminator_splits_state_3_evenly_so_it_pays_nothing():
    """Sec. 3.1: q(z1|3) = q(z2|3) = 0.5 after the first rollouts, which gives 0 reward for both skills."""
    reward = parallel_reward(GridWorld(), PAPER_INIT)
    assert np.allclose(np.exp(reward[:, 3] - np.log(2)), [0.5, 0.5])
    assert reward[0, 3] == reward[1, 3] == 0.0


def test_rest_ends_on_022_and_013_covering_every_state():
    """Sec. 3.2: ReST with a perfect RND converges to {0,2,2}, {0,1,3}; the 2x2 world is fully covered."""
    result = train_rest(GridWorld(), PAPER_INIT)
    assert result.status == "converged"
    assert result.skills == ((0, 2, 2), (0, 1, 3))
    assert result.coverage == 1.0


def test_rest_with_hard_minimum_ends_the_same_way():
    """Sec. 3.2 argues with 'reward r' per novel state, which is Eq. 6's hard minimum: same result."""
    result = train_rest(GridWorld(), PAPER_INIT, hard_min=True)
    assert result.skills == ((0, 2, 2), (0, 1, 3))
    assert result.coverage == 1.0


def test_rest_first_round_pays_r_exactly_where_the_paper_says():
    """Sec. 3.2: skill 1 gets r at state 2 and 0 at 1, 3; after its RND refit, skill 2 gets r at 1, 3 and 0 at 2."""
    first_round = train_rest(GridWorld(), PAPER_INIT, rnd_error=0.7, hard_min=True).history[0]
    assert np.allclose(first_round.reward[0], [0.0, 0.0, 0.7, 0.0])
    assert np.allclose(first_round.reward[1], [0.0, 0.7, 0.0, 0.7])


def test_skill_2_stays_on_013_because_ties_keep_the_incumbent():
    """Sec. 3.2: 'the initial skill 2 is already the optimal policy': {0,1,1} earns as much, yet {0,1,3} stays."""
    reward = rest_reward(GridWorld(), [(0, 2, 2), (0, 1, 3)], skill=1)
    assert math.isclose(sum(reward[[1, 1]]), sum(reward[[1, 3]]))
    assert best_response(GridWorld(), reward, (0, 1, 3)) == (0, 1, 3)
    assert best_response(GridWorld(), reward, (0, 0, 0)) == (0, 1, 1)  # otherwise lexicographically smallest


def test_cli_json_gives_both_results_of_the_paper():
    """Sec. 3.1-3.2: `python gridworld.py --json` prints {0,2,2},{0,1,1} (3/4) and {0,2,2},{0,1,3} (4/4)."""
    completed = subprocess.run([sys.executable, str(SCRIPT), "--json"], capture_output=True, text=True, check=True)
    result = json.loads(completed.stdout)
    assert result["parallel"]["skills"] == [[0, 2, 2], [0, 1, 1]] and result["parallel"]["coverage"] == 0.75
    assert result["rest"]["skills"] == [[0, 2, 2], [0, 1, 3]] and result["rest"]["coverage"] == 1.0
    assert result["parallel"]["status"] == result["rest"]["status"] == "converged"


def test_cli_table_shows_rewards_round_by_round_and_both_outcomes(capsys):
    """Figure 2: the printed example names the initial and converged skills of both paradigms."""
    gridworld.main([])
    out = capsys.readouterr().out
    assert "skill 1 {0,2,3}, skill 2 {0,1,3}" in out
    assert "skill 1 {0,2,2}, skill 2 {0,1,1}; coverage 3/4" in out
    assert "skill 1 {0,2,2}, skill 2 {0,1,3}; coverage 4/4" in out
    assert "-inf" in out  # the discriminator's log 0 for a state only the other skill visited


# ---------------------------------------------------------------------------------------------------
# Both paradigms end at fixed points of their own reward
# ---------------------------------------------------------------------------------------------------
@RANDOM
@given(worlds_and_paths())
def test_parallel_result_is_a_best_response_for_every_skill(case):
    """Sec. 3.1: the converged skills each maximise Eq. 3 under the discriminator of their own visitation."""
    world, init = case
    result = train_parallel(world, init)
    if result.status == "converged":
        reward = eq3_reward(world, result.skills)
        assert all(is_best_response(world, reward[z], path) for z, path in enumerate(result.skills))


@RANDOM
@given(worlds_and_paths(), st.sampled_from([0.3, 1.0, 10.0]), st.booleans())
def test_rest_result_is_a_best_response_for_every_skill(case, alpha, hard_min):
    """Sec. 3.2: at convergence every skill maximises Eq. 7 (or Eq. 6) given the other skills' final RNDs."""
    world, init = case
    result = train_rest(world, init, alpha=alpha, hard_min=hard_min)
    if result.status == "converged":
        for skill, path in enumerate(result.skills):
            if hard_min:
                reward = np.array([0.0 if any(s in p for j, p in enumerate(result.skills) if j != skill) else 1.0
                                   for s in range(world.n_states)])
            else:
                reward = eq7_reward(world, result.skills, skill, alpha, 1.0)
            assert is_best_response(world, reward, path)


@RANDOM
@given(worlds_and_paths(), st.data())
def test_best_response_matches_brute_force_and_keeps_tied_incumbents(case, data):
    """Sec. 3.2: best responses are exact, and a path already optimal is kept ('already the optimal policy')."""
    world, paths = case
    reward = np.array(data.draw(st.lists(st.sampled_from([0.0, 0.5, 1.0, -1.0]), min_size=world.n_states,
                                         max_size=world.n_states)))
    response = best_response(world, reward, paths[0])
    assert is_best_response(world, reward, response)
    if is_best_response(world, reward, paths[0]):
        assert response == paths[0]


def test_rest_can_cycle_and_the_cycle_is_reported():
    """Beyond the paper: sequential best responses need not converge; a repeated set of paths is a cycle."""
    world = GridWorld(4, 4, 13, 5, frozenset({(0, 1), (0, 4), (11, 15), (1, 5), (3, 7)}))
    init = [(13, 13, 13, 13, 13, 9), (13, 13, 13, 13, 13, 13), (13, 14, 14, 10, 9, 9),
            (13, 13, 13, 14, 15, 15), (13, 12, 12, 12, 12, 12), (13, 13, 14, 14, 14, 15)]
    result = train_rest(world, init)
    assert (result.status, result.cycle_length) == ("cycle", 4)
    assert result.history[-1].paths == result.history[-1 - result.cycle_length].paths


# ---------------------------------------------------------------------------------------------------
# The perfect discriminator (Eq. 3)
# ---------------------------------------------------------------------------------------------------
@RANDOM
@given(worlds_and_paths())
def test_parallel_reward_is_eq3_of_the_visitation_posterior(case):
    """Eq. 3 with q(z|s) = p(z|s): log(count_z(s) / sum_k count_k(s)) - log(1/N), and 0 where no skill went."""
    world, paths = case
    assert np.array_equal(np.isinf(parallel_reward(world, paths)), np.isinf(eq3_reward(world, paths)))
    finite = np.isfinite(eq3_reward(world, paths))
    assert np.allclose(parallel_reward(world, paths)[finite], eq3_reward(world, paths)[finite])


@RANDOM
@given(worlds_and_paths())
def test_parallel_state_visited_equally_often_by_every_skill_earns_zero(case):
    """Sec. 3.1: where q(z|s) = p(z) (state 3 in the example, or a state nobody visited) the reward is 0."""
    world, paths = case
    reward = parallel_reward(world, paths)
    for s in range(world.n_states):
        if len({path.count(s) for path in paths}) == 1:
            assert np.all(np.abs(reward[:, s]) < 1e-12)


def test_parallel_shared_state_visited_unequally_does_not_earn_zero():
    """Sec. 3.1 read with care: 'visited by every skill' pays 0 only if visited equally often; here 2 pays skill 1."""
    reward = parallel_reward(GridWorld(), [(0, 2, 2), (0, 2, 3)])
    assert reward[0, 2] == pytest.approx(math.log(4 / 3)) and reward[1, 2] == pytest.approx(math.log(2 / 3))


@RANDOM
@given(worlds_and_paths())
def test_parallel_reward_is_positive_exactly_where_a_skill_visits_more_than_its_share(case):
    """Sec. 3.1: the MI reward favours states visited mostly by the skill itself (p(z_k|s_0) > p(z_k|s_1))."""
    world, paths = case
    reward, counts = parallel_reward(world, paths), gridworld.visitation_counts(world, paths)
    share = counts - counts.mean(axis=0)
    assert np.array_equal(reward > 1e-12, share > 0) and np.array_equal(reward < -1e-12, share < 0)


@RANDOM
@given(worlds_and_paths())
def test_parallel_posterior_sums_to_one_at_every_state(case):
    """q(z|s) = p(z|s) is a distribution over skills: mean_z exp(reward) = sum_z q(z|s) = 1."""
    world, paths = case
    assert np.allclose(np.exp(parallel_reward(world, paths)).mean(axis=0), 1.0)


# ---------------------------------------------------------------------------------------------------
# The perfect RND and ReST's reward (Eq. 6, 7, 8)
# ---------------------------------------------------------------------------------------------------
@RANDOM
@given(worlds_and_paths(), st.floats(0.05, 20.0), st.floats(0.05, 5.0))
def test_rest_reward_is_eq7_over_eq8(case, alpha, rnd_error):
    """Eq. 7 over the perfect RND of Eq. 8, written out term by term."""
    world, paths = case
    for skill in range(len(paths)):
        assert np.allclose(rest_reward(world, paths, skill, alpha, rnd_error),
                           eq7_reward(world, paths, skill, alpha, rnd_error), rtol=1e-12, atol=1e-12)


@RANDOM
@given(worlds_and_paths(), st.data(), st.booleans())
def test_rest_reward_never_depends_on_the_skills_own_rnd(case, data, hard_min):
    """Eq. 6-7: the minimum runs over j != i, so skill i's own path (its RND) cannot change its reward."""
    world, paths = case
    skill = data.draw(st.integers(0, len(paths) - 1))
    other_path = actions_to_path(world, data.draw(st.lists(st.integers(0, 4), min_size=world.horizon,
                                                            max_size=world.horizon)))
    moved = [other_path if j == skill else path for j, path in enumerate(paths)]
    assert np.array_equal(rest_reward(world, paths, skill, 2.0, 1.0, hard_min),
                          rest_reward(world, moved, skill, 2.0, 1.0, hard_min))


@RANDOM
@given(worlds_and_paths(), st.sampled_from([0.5, 1.0, 10.0]), st.booleans())
def test_rest_pays_nothing_at_the_start_and_most_where_no_other_skill_went(case, alpha, hard_min):
    """Eq. 7-8: the start is on every RND's path (reward 0); a state novel to all others pays alpha*r (Eq. 6: r)."""
    world, paths = case
    for skill in range(len(paths)):
        reward = rest_reward(world, paths, skill, alpha, 1.0, hard_min)
        novel = [s for s in range(world.n_states) if not any(s in p for j, p in enumerate(paths) if j != skill)]
        assert reward[world.start] == 0.0
        assert np.allclose(reward[novel], 1.0 if hard_min else alpha)
        assert np.all(reward <= (1.0 if hard_min else alpha) + 1e-12)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 50.0), min_size=1, max_size=7), st.floats(0.01, 100.0))
def test_soft_min_lies_between_alpha_min_and_alpha_min_plus_log_of_others(errors, alpha):
    """Eq. 7 against Eq. 6: alpha*min_j e_j <= r_i <= alpha*min_j e_j + log(N-1), and r_i <= alpha*mean_j e_j."""
    reward = float(soft_min_reward(np.array(errors), alpha))
    lowest, tolerance = alpha * min(errors), 1e-9 * max(1.0, alpha * max(errors))
    assert lowest - tolerance <= reward <= lowest + math.log(len(errors)) + tolerance
    assert reward <= alpha * float(np.mean(errors)) + tolerance  # Jensen: mean of exp >= exp of mean


def test_soft_min_upper_bound_log_of_others_is_approached():
    """Eq. 7: the log(N-1) gap is tight: one other skill knows the state, the rest find it very novel."""
    reward = float(soft_min_reward(np.array([0.0, 1e3, 1e3, 1e3]), alpha=1.0))
    assert reward == pytest.approx(math.log(4))


def test_soft_min_stays_finite_when_alpha_times_error_is_huge():
    """Eq. 7 computed as a log-sum-exp: exp(-alpha*e) underflowing to 0 must not turn the reward into inf."""
    reward = float(soft_min_reward(np.array([1e4, 2e4]), alpha=10.0))
    assert reward == pytest.approx(1e5 - math.log(0.5), rel=1e-12)


# ---------------------------------------------------------------------------------------------------
# The world and its gymnasium environment
# ---------------------------------------------------------------------------------------------------
@RANDOM
@given(worlds_and_paths())
def test_legal_paths_are_exactly_the_legal_sequences_in_lexicographic_order(case):
    """Sec. 3.1's actions: go to an adjacent state or stay; a path is start plus `horizon` such moves."""
    world, _ = case
    paths = [tuple(int(s) for s in row) for row in world.legal_paths]
    assert paths == sorted(brute_force_paths(world))
    assert all(world.is_legal(p) for p in paths)


@RANDOM
@given(worlds_and_paths(), st.sampled_from(["index", "onehot"]))
def test_env_replaying_a_path_walks_exactly_that_path(case, observation):
    """The gymnasium world is the tabular one: a path's actions reproduce it, truncated at the horizon only."""
    world, paths = case
    env = GridWorldEnv(world.rows, world.cols, world.horizon, world.start, world.walls, observation)
    for path in paths:
        assert actions_to_path(world, path_to_actions(world, path)) == path
        obs, info = env.reset(seed=0)
        visited = [info["state"]]
        for t, action in enumerate(path_to_actions(world, path), start=1):
            obs, reward, terminated, truncated, info = env.step(action)
            visited.append(info["state"])
            assert reward == 0.0 and not terminated and truncated == (t == world.horizon)
            assert (obs == info["state"]) if observation == "index" else (int(np.argmax(obs)) == info["state"])
        assert tuple(visited) == path


@pytest.mark.parametrize("observation", ["index", "onehot"])
def test_registered_envs_pass_gymnasiums_checker(observation):
    """The paper's 2x2 world as GridWorld2x2-v0, any other grid as GridWorld-v0, both valid gymnasium envs."""
    paper = gym.make("GridWorld2x2-v0", observation=observation)
    assert paper.unwrapped.world == GridWorld()
    check_env(paper.unwrapped)
    other = gym.make("GridWorld-v0", rows=3, cols=3, horizon=4, start=4, walls=[(4, 5)], observation=observation)
    check_env(other.unwrapped)
    other.reset(seed=0)
    assert other.unwrapped.state == 4 and other.step(4)[-1]["state"] == 4  # 'right' from 4 hits the wall


# ---------------------------------------------------------------------------------------------------
# Bad input: one line, exit status 2, no traceback
# ---------------------------------------------------------------------------------------------------
BAD_ARGUMENTS = {
    "does not begin at the start": ["--init", "1,3,3;0,1,3"],
    "not a legal move": ["--init", "0,3,3;0,1,3"],
    "horizon 2 needs 3": ["--init", "0,2;0,1"],
    "at least 2 skills": ["--init", "0,2,3"],
    "out of range": ["--init", "0,2,9;0,1,3"],
    "malformed --init": ["--init", "0,a,3;0,1,3"],
    "alpha must be positive": ["--alpha", "0"],
    "RND error r must be positive": ["--rnd-error", "-1"],
    "--init is required": ["--rows", "3"],
    "start state 7 is out of range": ["--start", "7"],
    "not between two neighbouring cells": ["--walls", "0-3"],
    "malformed --walls": ["--walls", "0-1,5"],
    "invalid int value": ["--horizon", "two"],
}


@pytest.mark.parametrize("expected, argv", BAD_ARGUMENTS.items(), ids=list(BAD_ARGUMENTS))
def test_bad_input_exits_2_with_one_line_naming_the_problem(expected, argv, capsys):
    """The CLI's error paths: a clear one-line message and exit status 2, never an exception."""
    with pytest.raises(SystemExit) as exit_info:
        gridworld.main(argv)
    err = capsys.readouterr().err
    assert exit_info.value.code == 2
    assert err.count("\n") == 1 and expected in err


def test_bad_input_from_the_shell_prints_no_traceback():
    """The CLI's error paths, as a user sees them: exit status 2, one stderr line, no 'Traceback'."""
    completed = subprocess.run([sys.executable, str(SCRIPT), "--init", "0,3,3;0,1,3"], capture_output=True, text=True)
    assert completed.returncode == 2
    assert completed.stderr.count("\n") == 1 and "Traceback" not in completed.stderr


def test_check_paths_accepts_the_papers_first_rollouts():
    """Sec. 3.1: {0,2,3} and {0,1,3} are legal first rollouts of the 2x2 world."""
    assert check_paths(GridWorld(), [[0, 2, 3], [0, 1, 3]]) == PAPER_INIT


# ---------------------------------------------------------------------------------------------------
# Bounds: a bad value fails at once, naming its flag, its value and the valid range
# ---------------------------------------------------------------------------------------------------
STAYS_41 = ",".join(["0"] * 41)  # a legal 40-move first rollout of any grid: stay at 0 throughout
OUT_OF_BOUNDS = {  # id: (argv, flag, value, valid range), as the one stderr line must show them
    "alpha nan": (["--alpha", "nan"], "--alpha", "nan", "0 < alpha <= 1e+150"),
    "alpha inf": (["--alpha", "inf"], "--alpha", "inf", "0 < alpha <= 1e+150"),
    "alpha over MAX_ALPHA_OR_R": (["--alpha", "1e200"], "--alpha", "1e+200", "0 < alpha <= 1e+150"),
    "rnd-error nan": (["--rnd-error", "nan"], "--rnd-error", "nan", "0 < r <= 1e+150"),
    "rnd-error inf": (["--rnd-error", "inf"], "--rnd-error", "inf", "0 < r <= 1e+150"),
    "rnd-error over MAX_ALPHA_OR_R": (["--rnd-error", "1e200"], "--rnd-error", "1e+200", "0 < r <= 1e+150"),
    "huge grid": (["--rows", "100000", "--cols", "100000"], "--rows/--cols", "100000x100000",
                  f"at most MAX_STATES = {gridworld.MAX_STATES:,}"),
    "huge grid with init": (["--rows", "100000", "--cols", "100000", "--init", "0,0,0;0,1,1"], "--rows/--cols",
                            "100000x100000", f"at most MAX_STATES = {gridworld.MAX_STATES:,}"),
    "path count explodes": (["--rows", "30", "--cols", "30", "--horizon", "40"], "--horizon", "horizon 40",
                            "horizon 1..9"),
    "path count explodes with init": (["--rows", "30", "--cols", "30", "--horizon", "40", "--init",
                                       f"{STAYS_41};{STAYS_41}"], "--horizon", "horizon 40", "horizon 1..9"),
    "horizon over MAX_HORIZON": (["--rows", "1", "--cols", "1", "--horizon", "1000"], "--horizon", "horizon 1000",
                                 f"1..{gridworld.MAX_HORIZON}"),
    "horizon 0": (["--horizon", "0"], "--horizon", "got 0", "at least 1"),
    "max-rounds 0": (["--max-rounds", "0"], "--max-rounds", "got 0", "at least 1"),
    "max-rounds negative": (["--max-rounds", "-3"], "--max-rounds", "got -3", "at least 1"),
    "start negative": (["--start", "-1"], "--start", "start state -1", "0..3"),
    "start past the last state": (["--start", "4"], "--start", "start state 4", "0..3"),
}


@pytest.mark.parametrize("argv, flag, value, valid", OUT_OF_BOUNDS.values(), ids=list(OUT_OF_BOUNDS))
def test_out_of_bounds_value_fails_at_once_with_one_line_naming_flag_value_and_range(argv, flag, value, valid,
                                                                                      capsys, monkeypatch):
    """The module docstring's bounds: outside them, one stderr line naming flag, value and range, exit 2, before
    any path is listed or any table is built (listing them fails the test here)."""
    def listed(self):
        raise AssertionError("the paths were listed before the value was refused")

    monkeypatch.setattr(gridworld.GridWorld, "legal_paths", property(listed))
    with pytest.raises(SystemExit) as exit_info:
        gridworld.main(argv)
    captured = capsys.readouterr()
    assert exit_info.value.code == 2 and captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.startswith("gridworld.py: error: ")
    assert flag in captured.err and value in captured.err and valid in captured.err
    assert "Traceback" not in captured.err


ISSUE_18 = ["alpha nan", "alpha inf", "rnd-error nan", "rnd-error inf", "huge grid", "path count explodes"]


@pytest.mark.parametrize("case", ISSUE_18)
def test_issue_18_inputs_from_the_shell_exit_2_with_one_line_and_no_traceback(case):
    """As a user types it: no IndexError or MemoryError, one stderr line naming the flag, exit status 2."""
    argv, flag, value, _ = OUT_OF_BOUNDS[case]
    completed = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True, timeout=30)
    assert completed.returncode == 2 and completed.stdout == ""
    assert completed.stderr.count("\n") == 1 and flag in completed.stderr and value in completed.stderr
    assert "Traceback" not in completed.stderr


def test_cli_line_is_the_library_message_after_the_flag(capsys):
    """One message for one bound: the CLI prints the ValueError that GridWorld raises, after 'argument FLAG: '."""
    with pytest.raises(ValueError) as library:
        GridWorld(100000, 100000)
    with pytest.raises(SystemExit):
        gridworld.main(["--rows", "100000", "--cols", "100000"])
    assert capsys.readouterr().err == f"gridworld.py: error: argument --rows/--cols: {library.value}\n"


@pytest.mark.parametrize("alpha, rnd_error", [(math.nan, 1.0), (math.inf, 1.0), (0.0, 1.0), (-1.0, 1.0), (1e151, 1.0),
                                              (1.0, math.nan), (1.0, math.inf), (1.0, 0.0), (1.0, 1e151)])
@pytest.mark.parametrize("hard_min", [False, True])
def test_library_rejects_alpha_and_r_outside_bounds_before_any_round(alpha, rnd_error, hard_min):
    """Eq. 7-8 need 0 < alpha, r <= MAX_ALPHA_OR_R: train_rest and rest_reward raise ValueError, not IndexError."""
    with pytest.raises(ValueError, match="must be"):
        train_rest(GridWorld(), PAPER_INIT, alpha=alpha, rnd_error=rnd_error, hard_min=hard_min)
    with pytest.raises(ValueError, match="must be"):
        rest_reward(GridWorld(), PAPER_INIT, 0, alpha, rnd_error, hard_min)


def exit_status(argv):
    """gridworld.main's exit status (0 if it returns), its output swallowed."""
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        try:
            gridworld.main(argv)
        except SystemExit as exit_info:
            return exit_info.code
    return 0


@settings(max_examples=60, deadline=None)
@given(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e-300, 1e150, 1e151, 1e308])),
       st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e-300, 1e150, 1e151])))
def test_cli_and_library_accept_exactly_the_same_alpha_and_r(alpha, rnd_error):
    """Eq. 7-8's bounds are stated once: `gridworld.py --alpha A --rnd-error R` runs iff train_rest accepts A, R."""
    try:
        train_rest(GridWorld(), PAPER_INIT, alpha=alpha, rnd_error=rnd_error)
        library_accepts = True
    except ValueError:
        library_accepts = False
    assert (exit_status(["--json", f"--alpha={alpha!r}", f"--rnd-error={rnd_error!r}"]) == 0) == library_accepts


def test_grid_size_is_bounded_by_max_states_in_the_world_and_its_env():
    """The bound on rows * cols: 32x32 = MAX_STATES is a world, one state more is a ValueError, for gym.make too."""
    assert GridWorld(32, 32).n_states == gridworld.MAX_STATES
    with pytest.raises(ValueError, match="MAX_STATES"):
        GridWorld(1, gridworld.MAX_STATES + 1)
    with pytest.raises(ValueError, match="MAX_STATES"):
        gym.make("GridWorld-v0", rows=100000, cols=100000, horizon=2)


def test_too_many_paths_fail_before_they_are_listed_and_the_offered_horizon_fits(monkeypatch):
    """The bound on paths: counted, not listed (counting asks for a few thousand neighbour lists; listing over a
    million paths would ask for a million, which fails the test here); the message's largest horizon has
    <= MAX_PATHS paths, one more not."""
    original, calls = GridWorld.neighbours, []

    def counted(self, state):
        calls.append(state)
        assert len(calls) < 100_000, "the paths were listed, not counted"
        return original(self, state)

    with monkeypatch.context() as patch:
        patch.setattr(GridWorld, "neighbours", counted)
        with pytest.raises(ValueError, match=r"horizon 1\.\.9 here") as too_many:
            GridWorld(30, 30, 0, 40).num_paths
        assert "over 1,000,000 legal paths" in str(too_many.value)
        assert GridWorld(30, 30, 0, 9).num_paths <= gridworld.MAX_PATHS
        with pytest.raises(ValueError, match=r"1\.\.9 here"):
            GridWorld(30, 30, 0, 10).num_paths
        with pytest.raises(ValueError, match="legal paths"):
            train_parallel(GridWorld(30, 30, 0, 40), [tuple([0] * 41), tuple([0] * 41)])
        with pytest.raises(ValueError, match="legal paths"):
            train_rest(GridWorld(30, 30, 0, 40), [tuple([0] * 41), tuple([0] * 41)])
    with pytest.raises(ValueError, match="MAX_HORIZON"):
        GridWorld(1, 1, 0, gridworld.MAX_HORIZON + 1).legal_paths
    assert GridWorld(1, 1, 0, gridworld.MAX_HORIZON).legal_paths.shape == (1, gridworld.MAX_HORIZON + 1)


@RANDOM
@given(worlds_and_paths(max_horizon=5))
def test_counted_paths_are_the_listed_paths(case):
    """Sec. 3.1's paths, counted move by move without listing them, number exactly the legal sequences."""
    world, _ = case
    assert world.num_paths == len(world.legal_paths) == len(brute_force_paths(world))
