"""rest.py on MuJoCo locomotion (Section 4.2): smoke runs, what the policy and the RND see, checkpoints."""

import json
import os
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch

import rest
from cli import refused, refused_in_process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def tiny_args(tmp_path, env_id, **overrides):
    fields = dict(env_id=env_id, num_skills=2, epochs_per_skill=1, num_envs=1, num_steps=128, num_minibatches=4,
                  update_epochs=2, model_steps=3, total_timesteps=128 * 5, runs_dir=str(tmp_path), run_name=env_id)
    fields.update(overrides)
    return rest.Args(**fields)


@pytest.mark.parametrize("env_id", ["Hopper-v4", "HalfCheetah-v4", "Walker2d-v4"])
def test_locomotion_trains_and_evaluates_with_figure_6(tmp_path, env_id):
    """Section 4.2 / Figure 6: ReST runs on gym's Hopper, HalfCheetah and Walker2d and reports x over time per skill."""
    args = tiny_args(tmp_path, env_id)
    result = rest.main(args)
    run_dir = os.path.join(args.runs_dir, args.run_name)
    assert len(result["max_abs_x"]) == len(result["final_x"]) == args.num_skills
    assert all(np.isfinite(result["max_abs_x"]))
    assert os.path.isfile(os.path.join(run_dir, "x_position.png"))
    with open(os.path.join(run_dir, "eval.json")) as f:
        assert json.load(f) == result


@pytest.mark.parametrize("env_id, positions", [("Hopper-v4", 1), ("Ant-v5", 2), ("Swimmer-v4", 2)])
def test_policy_never_sees_the_position_while_the_rnd_does(tmp_path, env_id, positions):
    """The authors' code: the RND sees the position (x; Ant and Swimmer: x and y), the policy does not, or no skill
    is rewarded for going far. One rule for every env taking exclude_current_positions_from_observation."""
    args = rest.resolve_args(tiny_args(tmp_path, env_id))
    envs, views, training = rest.setup(args, 1, torch.device("cpu"))
    obs, _ = envs.reset(seed=0)
    obs = torch.as_tensor(views.encode(obs))
    unobserved = gym.make(env_id).observation_space.shape[0]  # gymnasium's default leaves the position out
    assert views.positions == positions and obs.shape[1] == unobserved + positions
    assert views.policy_dim == unobserved and views.model_dim == unobserved + positions
    skill, rnd = training.skills[0], training.reward_model.networks[0]
    for axis in range(positions):
        moved = obs.clone()
        moved[:, axis] += 3.0  # the robot 3 m further along this axis, all else equal
        with torch.no_grad():
            assert torch.equal(rest.act(args, training.skills, obs[:, views.policy], torch.zeros(1, dtype=torch.long),
                                        greedy=True)[0],
                               rest.act(args, training.skills, moved[:, views.policy],
                                        torch.zeros(1, dtype=torch.long), greedy=True)[0])
            assert torch.equal(skill.value(obs[:, views.policy]), skill.value(moved[:, views.policy]))
            assert not torch.equal(rnd.rnd_error(obs[:, views.model]), rnd.rnd_error(moved[:, views.model]))


def test_checkpoint_keeps_normalisers_so_eval_reproduces_training_numbers(tmp_path):
    """A known failure of PPO code: saved models lose the observation normaliser. --eval must give eval.json again."""
    args = tiny_args(tmp_path, "Hopper-v4")
    trained = rest.main(args)
    payload = torch.load(os.path.join(args.runs_dir, args.run_name, "checkpoint.pt"), weights_only=False)
    assert payload["modules"][0]["obs_rms.count"] > 1  # the normaliser did learn and was saved
    assert rest.main(rest.Args(eval=os.path.join(args.runs_dir, args.run_name))) == trained


def test_ppo_trains_one_policy_on_the_environment_reward(tmp_path, monkeypatch):
    """--algo ppo, the check of the PPO inside: one policy, and the rewards its updates see (before the return
    normaliser) are exactly the env's rewards of each rollout."""
    rollouts, rewards = [], []
    collect, scale = rest.collect_rollout, rest.scale_rewards
    monkeypatch.setattr(rest, "collect_rollout", lambda *a: rollouts.append(collect(*a)) or rollouts[-1])
    monkeypatch.setattr(rest, "scale_rewards", lambda args, skills, reward, *rest_of: rewards.append(reward.clone())
                        or scale(args, skills, reward, *rest_of))
    result = rest.main(tiny_args(tmp_path, "Hopper-v4", algo="ppo", num_skills=7))
    assert result["algo"] == "ppo" and len(result["episodic_return"]) == 1
    assert len(rewards) == len(rollouts) > 0
    for rollout, reward in zip(rollouts, rewards):
        assert torch.equal(reward, rollout.env_rewards.to(reward.dtype)) and reward.std() > 0


def gl_backend_works():
    import gymnasium as gym
    try:
        env = gym.make("Hopper-v4", render_mode="rgb_array")
        env.reset(seed=0)
        env.render()
        env.close()
        return True
    except Exception:
        return False


@pytest.mark.skipif(not gl_backend_works(), reason="no headless GL backend (MUJOCO_GL=egl or osmesa)")
def test_capture_video_writes_one_mp4_per_skill_and_leaves_eval_unchanged(tmp_path):
    """--capture-video: one rendered episode per skill; the evaluation's numbers are the same with and without it."""
    import imageio.v3 as iio
    args = tiny_args(tmp_path, "Hopper-v4")
    trained = rest.main(args)
    run_dir = os.path.join(args.runs_dir, args.run_name)
    assert rest.main(rest.Args(eval=run_dir, capture_video=True)) == trained
    for i in range(args.num_skills):
        frames = iio.imread(os.path.join(run_dir, "videos", f"skill_{i}.mp4"))
        assert frames.ndim == 4 and frames.shape[0] >= 2 and frames.shape[-1] == 3
        assert frames.std() > 10  # a rendered scene, not a blank frame


def test_capture_video_is_refused_where_nothing_is_rendered(tmp_path, capsys):
    """A maze has no renderer: one clear line naming the flag, exit status 2."""
    line = refused(capsys, rest.resolve_args, rest.Args(env_id="DoorMaze-v0", capture_video=True))
    assert "--capture-video" in line and "DoorMaze-v0" in line, line


@pytest.mark.parametrize("algo", ["rest", "diayn"])
def test_shipped_hopper_checkpoints_evaluate_to_their_eval_json(tmp_path, algo):
    """The evaluation-only runs in results/checkpoints (notebook 03 loads them) load and evaluate to their shipped
    eval.json, bit for bit: the fixed code paths make 1,000 MuJoCo steps of every skill the same on every AVX2 CPU,
    Intel or AMD (eval.json names the CPU it ran on; the numbers are what must agree)."""
    shipped = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "results", "checkpoints",
                           f"Hopper-v4__{algo}")
    copy = tmp_path / algo
    copy.mkdir()
    for name in ("checkpoint.pt", "eval.json"):
        shutil.copyfile(os.path.join(shipped, name), copy / name)
    with open(copy / "eval.json") as f:
        saved = json.load(f)
    assert saved["env_steps"] == 999_424 and len(saved["max_abs_x"]) == 10
    first = rest.main(rest.Args(eval=str(copy)))
    assert rest.main(rest.Args(eval=str(copy))) == first

    def numbers(result):  # all but the name of the CPU that evaluated it
        return {**result, "code_paths": {k: v for k, v in result["code_paths"].items() if k != "cpu"}}
    assert numbers(first) == numbers(saved)


def test_x_coverage_counts_the_distinct_1m_cells_the_evaluation_rollouts_visit(tmp_path):
    """LSD/METRA's coverage: each rollout moves < 1 m per step from x = 0, so the cells visited by all
    rollouts are every cell from the lowest x to the highest; the skills end forward, backward or in place."""
    args = tiny_args(tmp_path, "HalfCheetah-v4", num_skills=3)
    result = rest.main(args)
    saved, training, views = rest.load_run(os.path.join(args.runs_dir, args.run_name))
    trajectories, _ = rest.rollout_skills(saved, training, views, 3,
                                          torch.Generator().manual_seed(rest.seed_of(saved, "evaluation actions")))
    x = np.concatenate([r[:, 0] for skill in trajectories for r in skill])
    assert result["x_coverage"] == int(np.floor(x.max()) - np.floor(x.min())) + 1
    final = np.array(result["final_x"])
    assert (result["forward"], result["backward"], result["in_place"]) == (
        (final > 0.5).sum(), (final < -0.5).sum(), (np.abs(final) <= 0.5).sum())
    assert result["forward"] + result["backward"] + result["in_place"] == args.num_skills
    assert "xy_coverage" not in result  # a planar robot has no y


def test_ant_trains_with_x_and_y_hidden_from_the_policy_and_reports_xy_coverage(tmp_path):
    """Beyond the paper: Ant-v5 through the same rule; the x-y cells of all rollouts are counted."""
    args = tiny_args(tmp_path, "Ant-v5", num_steps=64, total_timesteps=64 * 4)
    result = rest.main(args)
    assert 1 <= result["xy_coverage"] <= result["x_coverage"] * 1000
    assert result["xy_coverage"] >= result["x_coverage"]  # every x cell is seen with at least one y cell
    assert os.path.isfile(os.path.join(args.runs_dir, args.run_name, "x_position.png"))


@pytest.mark.parametrize("env_id, words", [
    ("CartPole-v1", ["CartPole-v1", "exclude_current_positions_from_observation"]),
    ("NoSuchRobot-v9", ["NoSuchRobot-v9", "DoorMaze-v0", "Hopper-v4"])])
def test_an_env_without_the_position_switch_is_refused_in_one_line(tmp_path, env_id, words):
    """An env whose constructor cannot hide the position from the policy (or no env at all) gets one line
    and exit status 2."""
    done = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--env-id", env_id], capture_output=True,
                          text=True, cwd=tmp_path, timeout=120)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert all(word in done.stderr for word in words)


@pytest.mark.parametrize("algo", ["rest", "diayn"])
def test_init_from_starts_ppo_from_exactly_the_saved_skill(tmp_path, algo):
    """--init-from RUN --init-skill K gives PPO skill K's policy, value and normaliser: its first actions
    (sampled with one seeded generator, and the mode) and values are the skill's. DIAYN's shared network has its
    one-hot skill input folded into the first layers."""
    source = tiny_args(tmp_path, "Hopper-v4", algo=algo, num_skills=3, run_name="source")
    rest.main(source)
    folder = os.path.join(source.runs_dir, "source")
    saved, skills, views = rest.load_run(folder)
    args = rest.resolve_args(tiny_args(tmp_path, "Hopper-v4", algo="ppo", init_from=folder, init_skill=2,
                                       run_name="ppo"))
    envs, ppo_views, ppo = rest.setup(args, 4, torch.device("cpu"))
    rest.init_from_skill(args, ppo)
    obs = torch.as_tensor(ppo_views.encode(envs.reset(seed=3)[0])[:, ppo_views.policy])
    for greedy in (True, False):
        own = rest.act(saved, skills.skills, obs, torch.full((4,), 2), torch.Generator().manual_seed(7), greedy)
        started = rest.act(args, ppo.skills, obs, torch.zeros(4, dtype=torch.long),
                           torch.Generator().manual_seed(7), greedy)
        for a, b in zip(own, started):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-5)
    mode = {k: rest.act(saved, skills.skills, obs, torch.full((4,), k), greedy=True)[0] for k in (0, 2)}
    started = rest.act(args, ppo.skills, obs, torch.zeros(4, dtype=torch.long), greedy=True)[0]
    np.testing.assert_allclose(np.asarray(started), np.asarray(mode[2]), rtol=1e-5, atol=1e-5)  # skill 2's mode,
    assert not torch.allclose(started, mode[0], rtol=1e-3, atol=1e-4)  # which skill 0's is not: the check can fail
    result = rest.main(tiny_args(tmp_path, "Hopper-v4", algo="ppo", init_from=folder, init_skill=2, run_name="run"))
    assert len(result["episodic_return"]) == 1  # the fine-tuning trains and evaluates


def test_init_from_refuses_what_does_not_fit(tmp_path, capsys, monkeypatch):
    """--init-from only for --algo ppo, and only a skill the run has, of the same env and width."""
    source = tiny_args(tmp_path, "Hopper-v4", num_skills=2, run_name="source")
    rest.main(source)
    folder = os.path.join(source.runs_dir, "source")
    for flags, word in ((["--algo", "rest"], "--algo rest"), (["--algo", "ppo", "--init-skill", "2"], "--init-skill 2"),
                        (["--algo", "ppo", "--env-id", "Walker2d-v4"], "Walker2d-v4"),
                        (["--algo", "ppo", "--hidden", "32"], "--hidden 32")):
        argv = ["--env-id", "Hopper-v4", "--init-from", folder, "--runs-dir", str(tmp_path), *flags]
        assert word in refused_in_process(capsys, monkeypatch, *argv, before="train")  # the command, in-process


def test_loading_a_run_leaves_the_callers_random_state_and_the_x_figure_draws_lines(tmp_path):
    """A loaded run (--init-from, the studies) never replaces the caller's random states with the saved run's: the
    caller's seed still drives what follows (a fine-tuning's noise); rest.py's Figure 6 (x_position.png) has lines."""
    import matplotlib.image
    args = tiny_args(tmp_path, "Hopper-v4", num_skills=3)
    rest.main(args)
    folder = os.path.join(args.runs_dir, args.run_name)
    after = []
    for seed in (1, 2, 1):
        torch.manual_seed(seed)
        rest.load_run(folder)  # builds the networks (drawing their initial weights), then loads the saved ones
        after.append(torch.get_rng_state())
    saved = torch.load(os.path.join(folder, "checkpoint.pt"), weights_only=False)["rng"]["torch"]
    assert torch.equal(after[0], after[2]) and not torch.equal(after[0], after[1])  # the caller's seed decides
    assert not torch.equal(after[0], saved)
    image = matplotlib.image.imread(os.path.join(folder, "x_position.png"))[..., :3]
    coloured = (image.max(-1) - image.min(-1)) > 0.2  # not white, black or grey: a skill's line
    assert coloured.sum() > 200
