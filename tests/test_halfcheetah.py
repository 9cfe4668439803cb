"""studies/variants.py's robots and studies/halfcheetah.py, the tests of why DIAYN goes far on HalfCheetah."""

import json
import os
import subprocess
import sys

import gymnasium as gym
import numpy as np

import rest
import runs
from studies import halfcheetah, variants  # noqa: F401  (variants registers the robots)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = ("--rest-args=--num-skills 2 --num-envs 1 --num-steps 128 --num-minibatches 4 --update-epochs 2 "
        "--model-steps 3 --epochs-per-skill 1")


def fallen_step(env_id):
    """One step of a Hopper laid on the floor (torso height 0.3 m): (terminated, truncated)."""
    env = gym.make(env_id)
    env.reset(seed=0)
    qpos, qvel = env.unwrapped.init_qpos.copy(), env.unwrapped.init_qvel.copy()
    qpos[1] = 0.3
    env.unwrapped.set_state(qpos, qvel)
    return env.step(np.zeros(env.action_space.shape))[2:4]


def test_hopper_without_termination_keeps_a_fallen_hopper_s_episode_going_to_the_time_limit():
    assert fallen_step("Hopper-v4") == (True, False)
    assert fallen_step("HopperNoTermination-v4") == (False, False)
    assert gym.spec("HopperNoTermination-v4").max_episode_steps == gym.spec("Hopper-v4").max_episode_steps
    assert rest.env_family("HopperNoTermination-v4") == "mujoco"


def test_the_x_view_variant_gives_the_reward_models_x_ten_times_and_the_policy_halfcheetah_s_observation():
    plain = gym.make("HalfCheetah-v4", exclude_current_positions_from_observation=False)
    ours = gym.make("HalfCheetahXView-v4", exclude_current_positions_from_observation=False)
    for env in (plain, ours):
        env.reset(seed=3)
    action = np.linspace(-1, 1, 6)
    for _ in range(20):  # the cheetah moves: x is not zero
        a, b = plain.step(action)[0], ours.step(action)[0]
    views = rest.Views("HalfCheetahXView-v4", ours.observation_space)
    assert views.positions == variants.X_COPIES == 10 and b.shape == (27,)
    assert np.allclose(b[:10], a[0]) and abs(a[0]) > 0.01
    assert np.allclose(b[views.policy], a[rest.Views("HalfCheetah-v4", plain.observation_space).policy])
    assert np.allclose(b[views.model][10:], a[1:])


def test_the_study_runs_each_test_s_arms_records_them_at_once_and_reuses_them(tmp_path):
    argv = [sys.executable, os.path.join(ROOT, "studies", "halfcheetah.py"), "--tests", "termination", "x_view",
            "--seeds", "1", "--scale", "0.00064", TINY]

    def study(*extra):
        done = subprocess.run(argv + list(extra), cwd=tmp_path, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, done.stdout + done.stderr
        with open(tmp_path / "results" / "halfcheetah.json") as f:
            return json.load(f), done.stdout

    # the locomotion study's runs the arms are read against: only those of the arms' budget (1M, scaled) and
    # --rest-args, trained by this code, are controls
    control = dict(env_id="Hopper-v4", algo="rest", seed=1, total_timesteps=640, rest_args=TINY.split("=", 1)[1],
                   training_code=runs.training_code(), x_coverage=3, max_abs_x=[1.0, 2.0], forward=1, backward=0,
                   in_place=1)
    others = [dict(control, total_timesteps=1_000_000, x_coverage=9), dict(control, rest_args="", x_coverage=9),
              dict(control, training_code="0" * 40, x_coverage=9)]
    os.makedirs(tmp_path / "results")
    (tmp_path / "results" / "locomotion.json").write_text(json.dumps(dict(runs=[control, *others])))
    report, _ = study()
    assert report["summary"]["termination"]["controls"]["rest"]["x_coverage"]["per_seed"] == [3]
    assert report["summary"]["termination"]["arms"]["rest"]["total_timesteps"] == 640
    assert "ReST, 0.00064M env steps" in halfcheetah.halfcheetah_table(report)  # the budget the arm ran
    assert [(r["test"], r["arm"], r["env_id"], r["total_timesteps"]) for r in report["runs"]] == [
        ("termination", "diayn", "HopperNoTermination-v4", 640), ("termination", "rest", "HopperNoTermination-v4", 640),
        ("x_view", "diayn", "HalfCheetahXView-v4", 640), ("x_view", "rest", "HalfCheetahXView-v4", 640)]
    for run in report["runs"]:
        with open(tmp_path / "runs" / "halfcheetah" / run["test"] / run["arm"] / "1" / "eval.json") as f:
            result = json.load(f)
        assert run["x_coverage"] == result["x_coverage"] and run["max_abs_x"] == result["max_abs_x"]
        assert result["algo"] == run["algo"] and len(result["max_abs_x"]) == 2  # the flags of --rest-args
    cell = report["summary"]["x_view"]["arms"]["rest"]
    assert cell["x_coverage"]["per_seed"] == [next(r["x_coverage"] for r in report["runs"]
                                                   if (r["test"], r["arm"]) == ("x_view", "rest"))]
    assert report["summary"]["termination"]["control_env"] == "Hopper-v4"
    again, out = study("--skip-existing")
    assert out.count("(reused)") == 4 and again["runs"] == report["runs"]
