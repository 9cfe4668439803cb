"""Tests of studies/downstream.py: the goal task (success, reward, time limit, goals, far goals), the controller's
skills run as they run alone, the zero-learning baseline, and a tiny study that is killed and goes on."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import torch
import tyro

from cli import refused_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
spec = importlib.util.spec_from_file_location("downstream", os.path.join(ROOT, "studies", "downstream.py"))
downstream = importlib.util.module_from_spec(spec)
spec.loader.exec_module(downstream)
mazes, rest, runner = downstream.mazes, downstream.rest, downstream.runner

DOOR = mazes.MAZES["DoorMaze"]
FAR = (0.95, 0.95)  # further from DoorMaze's start (0.25, 0.5) than 7 steps of at most 0.1 reach


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A DoorMaze ReST run of 3 skills with a tiny budget (tests/test_rest.py's small_args)."""
    runs_dir = tmp_path_factory.mktemp("runs")
    rest.main(rest.Args(env_id="DoorMaze-v0", num_skills=3, epochs_per_skill=2, num_envs=8, num_steps=25,
                        num_minibatches=2, update_epochs=2, model_steps=5, total_timesteps=8 * 25 * 13,
                        eval_rollouts=3, eval_repeats=2, eval_every_rounds=1, runs_dir=str(runs_dir), run_name="run"))
    return str(runs_dir / "run")


# ----------------------------------------------------------------------------- the goal task
def test_a_step_ending_within_the_radius_gives_reward_one_and_terminates_one_outside_gives_zero():
    """The task: reward 1 and the episode's end within RADIUS = 0.05 of the goal after a step, else 0."""
    start = np.array(DOOR.start)
    envs = downstream.GoalMazes(2, DOOR, 50, goals=[start + (0.04, 0), start + (0.06, 0)])
    envs.reset()
    obs, reward, terminated, truncated, infos = envs.step(np.zeros((2, 2)))  # at rest: the mass stays at the start
    assert reward.tolist() == [1.0, 0.0] and terminated.tolist() == [True, False] and not truncated.any()
    assert infos["_final_obs"].tolist() == [True, False]
    np.testing.assert_allclose(infos["final_obs"][0, :2], start)
    np.testing.assert_allclose(obs[:, 4:], [start + (0.04, 0), start + (0.06, 0)], rtol=1e-6)  # the same goals
    assert envs.env_steps == 2


def test_an_episode_is_truncated_at_the_time_limit_and_not_before():
    """The task: an episode that never reaches its goal ends after the time limit, and the next one starts anew."""
    envs = downstream.GoalMazes(3, DOOR, 5, goals=[FAR] * 3)
    envs.reset()
    ends = [envs.step(np.full((3, 2), 0.1))[3].tolist() for _ in range(10)]
    assert ends == [[False] * 3] * 4 + [[True] * 3] + [[False] * 3] * 4 + [[True] * 3]
    assert envs.env_steps == 30


def test_training_goals_are_reachable_cell_centres_drawn_from_the_seed():
    """The task: each episode's goal is drawn uniformly among the reachable cells' centres, from a seeded generator."""
    maze = mazes.MAZES["CenterMaze"]  # its obstacle's cells are unreachable
    goals = [downstream.GoalMazes(2000, maze, 50, seed=seed).reset()[:, 4:] for seed in (3, 3, 4)]
    centres = {tuple(c) for c in np.float32(downstream.goal_cells(maze)).tolist()}
    assert {tuple(g) for g in goals[0].tolist()} == centres  # 2,000 draws meet every one of the 84 centres
    assert len(centres) == mazes.reachable_cells(maze).sum() < 100
    assert np.array_equal(goals[0], goals[1]) and not np.array_equal(goals[0], goals[2])


def test_far_goals_are_two_or_more_rooms_from_the_start_s_room():
    """The rooms rule: |column| + |row| between rooms on the maze's grid of rooms, far from 2 on."""
    nine = mazes.MAZES["9RoomMaze"]
    assert downstream.far_goals(nine, [(0.5, 0.5), (0.5, 0.15), (0.15, 0.85), (0.85, 0.85)]).tolist() == [
        True, False, True, True]
    assert downstream.far_goals(mazes.MAZES["4RoomMaze"], [(0.75, 0.75), (0.75, 0.25)]).tolist() == [True, False]
    assert not downstream.far_goals(DOOR, [(0.95, 0.95)]).any()  # two rooms: none is two away


# ----------------------------------------------------------------------------- the controller's skills
def skills_alone(args, training, chosen, steps, seed):
    """Every env stepping its chosen skill in mazes.PointMazeVectorEnv, with rest.act and a seeded generator."""
    envs, generator = mazes.PointMazeVectorEnv(len(chosen), maze=DOOR), torch.Generator().manual_seed(seed)
    obs = envs.reset()[0]
    for _ in range(steps):
        obs = envs.step(rest.act(args, training.skills, torch.as_tensor(obs), torch.as_tensor(chosen), generator)[3])[0]
    return obs


def test_a_controller_step_runs_each_chosen_skill_for_k_steps_as_it_runs_alone(tiny_run):
    """The controller: its action k runs frozen skill k's own policy for K env steps, every one counted."""
    args, training, _ = rest.load_run(tiny_run)
    chosen, K = np.arange(6) % 3, 7
    options = downstream.SkillOptions(downstream.GoalMazes(6, DOOR, 50, goals=[FAR] * 6), args, training.skills, K,
                                      torch.Generator().manual_seed(5))
    options.reset()
    obs, reward, terminated, truncated, _ = options.step(chosen)
    assert np.array_equal(obs[:, :4], skills_alone(args, training, chosen, K, seed=5))
    assert options.env_steps == 6 * K and not reward.any() and not (terminated | truncated).any()
    assert not np.array_equal(obs[:, :4], skills_alone(args, training, (chosen + 1) % 3, K, seed=5))


def test_a_controller_step_stops_where_its_episode_ends_and_counts_only_the_steps_taken(tiny_run):
    """The budget counts every env step a skill takes, and none after its episode's end."""
    args, training, _ = rest.load_run(tiny_run)
    goal_envs = downstream.GoalMazes(6, DOOR, 5, goals=[FAR] * 6)
    options = downstream.SkillOptions(goal_envs, args, training.skills, 7, torch.Generator().manual_seed(5))
    options.reset()
    goal_envs.step(np.zeros((6, 2)), active=np.arange(6) < 3)  # the first three episodes are 2 steps older
    obs, _, terminated, truncated, infos = options.step(np.zeros(6, int))
    assert truncated.all() and not terminated.any()
    assert goal_envs.env_steps == 3 * 2 + 3 * 3 + 3 * 5
    np.testing.assert_allclose(obs[:, :4], [[*DOOR.start, 0, 0]] * 6, rtol=1e-6)  # every episode started anew
    alone = skills_alone(args, training, np.zeros(6, int), 5, seed=5)
    assert np.array_equal(infos["final_obs"][3:, :4], alone[3:])  # the full-length episodes' last states


# ----------------------------------------------------------------------------- the zero-learning baseline
def test_zero_learning_counts_a_goal_some_skill_passes_within_the_radius_after_a_step():
    """Zero learning: a goal is reached when one skill's rollout passes within 0.05 of it; the start does not count."""
    start = (0.25, 0.5)
    trajectories = [np.array([start, (0.3, 0.5), (0.4, 0.5)]), np.array([start, (0.25, 0.6)])]
    goals = [(0.4, 0.54), (0.25, 0.64), (0.25, 0.46), (0.9, 0.9)]  # the third is 0.04 from the start only
    assert downstream.reached_by_any(trajectories, goals).tolist() == [True, True, False, False]


def test_zero_learning_uses_the_rollouts_of_rest_py_s_evaluation(tiny_run):
    """Zero learning: one rollout per skill, drawn as rest.py's evaluation draws them (its seeded generator)."""
    args, training, views = rest.load_run(tiny_run)
    generator = torch.Generator().manual_seed(rest.seed_of(args, "evaluation actions"))
    trajectories, _ = rest.rollout_skills(args, training, views, 1, generator)
    grid = np.stack(np.meshgrid(*[(np.arange(40) + 0.5) / 40] * 2), -1).reshape(-1, 2)  # 1,600 goals over the maze
    reached = downstream.zero_learning(args, training, views, grid)
    assert np.array_equal(reached, downstream.reached_by_any([rollouts[0] for rollouts in trajectories], grid))
    assert 0 < reached.sum() < len(grid)


# ----------------------------------------------------------------------------- the study
def read(path):
    with open(path) as f:
        return json.load(f)


def without_times(entries):
    return {key: {k: v for k, v in entry.items() if k != "train_seconds"} for key, entry in entries.items()}


def test_a_killed_study_keeps_its_finished_entries_and_goes_on_to_the_same_results(tiny_run, tmp_path, monkeypatch):
    """The study: each method x seed is a runner job, written as it finishes with the code that trained it, two at a
    time with --workers 2; --skip-existing reuses those, computes the rest, and trains again an entry without its
    training code id (an older study's)."""
    flags = ["--runs", f"tiny={tiny_run}", "--seeds", "1", "--total-timesteps", "600", "--num-envs", "8",
             "--controller-steps", "3", "--flat-steps", "25", "--eval-every", "300"]
    (tmp_path / "through").mkdir()
    monkeypatch.chdir(tmp_path / "through")
    downstream.main(tyro.cli(downstream.Args, args=flags + ["--workers", "2"]))
    through = read("results/downstream_DoorMaze.json")
    assert os.path.getsize("results/downstream_DoorMaze.png") > 0
    assert set(through["entries"]) == {"tiny/1", "untrained/1", "flat/1"}
    assert set(through["aggregates"]) == {"tiny", "untrained", "flat"}
    for entry in through["entries"].values():
        iteration = 8 * (25 if entry["method"] == "flat" else 3 * 10)  # at most this many env steps
        assert 600 <= entry["env_steps"] < 600 + iteration and [p["env_steps"] for p in entry["curve"]][0] == 0
        assert len(entry["curve"]) == 3 and 0 <= entry["success"] <= 1 and entry["far_success"] is None
        assert entry["training_code"] == runner.training_code(extra=("studies/downstream.py",))  # its own PPO too
        assert entry["code_paths"]["MKL_CBWR"] == "COMPATIBLE" and entry["code_paths"]["torch_threads"] == 1
    assert 0 <= through["entries"]["tiny/1"]["any_skill_success"] <= 1 and through["failed"] == []

    train, calls = subprocess.run, []

    def killed_at_flat(command, **kwargs):  # each job's process, the third one killed
        calls.append(command[command.index("--one-run") + 2])
        if calls[-1] == "flat" and len(calls) == 3:
            raise KeyboardInterrupt
        return train(command, **kwargs)
    monkeypatch.setattr(runner.subprocess, "run", killed_at_flat)
    (tmp_path / "killed").mkdir()
    monkeypatch.chdir(tmp_path / "killed")
    with pytest.raises(KeyboardInterrupt):
        downstream.main(tyro.cli(downstream.Args, args=flags + ["--workers", "1"]))
    assert set(read("results/downstream_DoorMaze.json")["entries"]) == {"tiny/1", "untrained/1"}
    downstream.main(tyro.cli(downstream.Args, args=flags + ["--skip-existing"]))
    assert calls == ["tiny", "untrained", "flat", "flat"]
    resumed = read("results/downstream_DoorMaze.json")
    assert without_times(resumed["entries"]) == without_times(through["entries"])
    del resumed["entries"]["untrained/1"]["training_code"]  # as an older study recorded it, in a fresh clone
    with open("results/downstream_DoorMaze.json", "w") as f:
        json.dump(resumed, f)
    shutil.rmtree(os.path.join("runs", "downstream", "DoorMaze", "untrained"))
    downstream.main(tyro.cli(downstream.Args, args=flags + ["--skip-existing"]))
    assert calls[4:] == ["untrained"]
    downstream.main(tyro.cli(downstream.Args, args=flags + ["--skip-existing", "--k", "5", "--workers", "1"]))
    assert calls[5:] == ["tiny", "untrained", "flat"]  # other settings: trained again


def test_navigation_skills_are_trained_where_missing_recorded_and_then_reused(tmp_path, monkeypatch, capsys):
    """--navigation: the skills are the navigation study's run of that budget (here not the default one: the study
    --name navigation_0.0384M); where its folder holds none, the run is trained as studies/navigation.py trains it
    and recorded in that study's results file, results/navigation.json untouched; an entry of the downstream file is
    reused without the folder (a fresh clone). A run trained again where the navigation file has it already (a
    fresh clone's entries without their folders) leaves the entry recorded first, and says how the two differ."""
    flags = ["--mazes", "DoorMaze", "--navigation", "rest", "--navigation-timesteps", "38400", "--seeds", "1",
             "--total-timesteps", "600", "--num-envs", "8", "--controller-steps", "3", "--flat-steps", "25",
             "--eval-every", "300"]
    monkeypatch.chdir(tmp_path)
    downstream.main(tyro.cli(downstream.Args, args=flags))
    folder = os.path.join("runs", "navigation_0.0384M", "DoorMaze", "rest", "1")
    assert os.path.isfile(os.path.join(folder, "checkpoint.pt")) and not os.path.exists("results/navigation.json")
    [recorded] = read("results/navigation_0.0384M.json")["runs"]
    assert (recorded["maze"], recorded["algo"], recorded["seed"], recorded["total_timesteps"]) == (
        "DoorMaze", "rest", 1, 38400)
    with open(os.path.join(folder, "eval.json")) as f:
        assert recorded["state_coverage_repeats"] == json.load(f)["state_coverage_repeats"]
    first = read("results/downstream_DoorMaze.json")["entries"]
    assert first["rest/1"]["skills"] == folder and set(first) == {"rest/1", "untrained/1", "flat/1"}
    os.rename("runs", "gone")
    downstream.main(tyro.cli(downstream.Args, args=flags + ["--skip-existing"]))
    assert not os.path.exists("runs") and without_times(read("results/downstream_DoorMaze.json")["entries"]) == \
        without_times(first)
    report = read("results/navigation_0.0384M.json")
    report["runs"][0]["state_coverage_repeats"] = [0.01] * 3  # as the same seed trained on another CPU may end
    with open("results/navigation_0.0384M.json", "w") as f:
        json.dump(report, f)
    capsys.readouterr()
    downstream.main(tyro.cli(downstream.Args, args=flags))
    assert os.path.isfile(os.path.join(folder, "checkpoint.pt"))  # trained again for its skills
    [kept] = read("results/navigation_0.0384M.json")["runs"]
    assert kept["state_coverage_repeats"] == [0.01] * 3
    assert "DoorMaze rest seed 1: trained again for its skills" in capsys.readouterr().out


@pytest.mark.parametrize("argv, named", [
    (["--runs", "rest"], "'rest' must be name=folder"),
    (["--runs", "rest=nowhere/{seed}"], "'nowhere/1' holds no finished run"),
    (["--mazes", "DoorMaze", "--k", "0"], "--k"),
    ([], "give --runs name=folder"),
], ids=["no folder", "no run there", "k of 0", "nothing to compare"])
def test_a_bad_runs_spec_or_setting_is_refused_in_one_line_naming_it(tmp_path, argv, named):
    done = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "downstream.py"), *argv], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert named in refused_cli(done)
    assert not (tmp_path / "results").exists() and not (tmp_path / "runs").exists()
