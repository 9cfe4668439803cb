"""studies/figure5.py: Figure 5's film strips from runs named <env>__<algo>, the episodes of rest.py's own videos."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import rest
from tests.test_locomotion import gl_backend_works, tiny_args

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "studies"))
import figure5  # noqa: E402


def test_chosen_skills_are_the_furthest_forward_the_furthest_backward_and_the_median_of_the_rest():
    assert figure5.chosen_skills(dict(final_x=[0.1, 5.0, -3.0, 0.4, 2.0])) == [1, 2, 3]
    assert figure5.chosen_skills(dict(final_x=[1.0, -1.0])) == [0, 1]


@pytest.mark.skipif(not gl_backend_works(), reason="no headless GL backend (MUJOCO_GL=egl or osmesa)")
def test_the_strip_s_episode_is_the_one_rest_py_records_as_its_video(tmp_path):
    """The strips show the episodes of `rest.py --capture-video` (same seeds, same action noise): each
    skill's episode ends at the same step as its video, and its frames, rendered from the kept physics states with
    the video's camera, are the video's frames (up to the mp4's compression), the last closer to the video's last
    than to its first."""
    import imageio.v3 as iio
    rest.main(tiny_args(tmp_path, "Hopper-v4", num_skills=2, capture_video=True))
    run_dir = tmp_path / "Hopper-v4"
    env, states = figure5.episode_states(run_dir, [0, 1])
    for skill in (0, 1):
        video = iio.imread(run_dir / "videos" / f"skill_{skill}.mp4").astype(np.float64)
        assert len(states[skill]) == len(video) > 2
        picks = [0, len(video) // 2, len(video) - 1]
        ours = figure5.rendered(env, states[skill], picks).astype(np.float64)
        assert ours.shape == video[picks].shape
        errors = np.abs(ours - video[picks]).mean(axis=(1, 2, 3))
        assert errors.max() < 4.0  # mp4 compression: about 3 of 255
        assert np.abs(ours[-1] - video[-1]).mean() < np.abs(ours[-1] - video[0]).mean()
    env.close()


@pytest.mark.skipif(not gl_backend_works(), reason="no headless GL backend (MUJOCO_GL=egl or osmesa)")
def test_figure5_draws_a_strip_per_chosen_skill_from_rendered_episodes(tmp_path):
    for algo in ("rest", "diayn"):
        rest.main(tiny_args(tmp_path / "checkpoints", "Hopper-v4", algo=algo, num_skills=3,
                            run_name=f"Hopper-v4__{algo}"))
    done = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "figure5.py"), "--env-ids", "Hopper-v4",
                           "--checkpoints", str(tmp_path / "checkpoints"), "--frames", "3", "--pixels", "48"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (tmp_path / "results" / "figure5_hopper.png").stat().st_size > 5_000
    assert done.stdout.count("ReST skill") == 3 and done.stdout.count("DIAYN skill") == 1


def rollout(x, pitch):
    """A rollout as rest.py's MuJoCo rollouts keep it: x first, the height second, the pitch third."""
    x, pitch = np.broadcast_arrays(np.asarray(x, float), np.asarray(pitch, float))
    return np.stack([x, np.ones_like(x), pitch, np.zeros_like(x)], 1)


def test_each_behaviour_is_named_from_the_rollout_s_x_and_pitch():
    T, dt = 1000, 0.05
    line = np.linspace(0, 1, T + 1)
    kinds = {
        "backflip": rollout(3 * line, -2.1 * np.pi * line),  # nose up and over, once
        "front flip": rollout(0 * line, 2.05 * np.pi * line),
        "travels upside down": rollout(-5 * line, np.pi + 0 * line),
        "travels forward": rollout(5 * line, 0.1 + 0 * line),
        "travels backward": rollout(-2.5 * line, 0 * line),
        "dash": rollout(np.linspace(0, 1.5, 21), 0),  # 1.5 m in 20 steps (1 s), then it fell
        "in place": rollout(1.9 * line, 0.5 * np.sin(20 * line)),
    }
    assert set(kinds) == set(figure5.BEHAVIOURS)
    for kind, path in kinds.items():
        assert figure5.behaviour(path, dt, T)["behaviour"] == kind, kind
    slow = figure5.behaviour(rollout(np.linspace(0, 1.5, 201), 0), dt, T)  # 1.5 m in 10 s: no dash
    assert slow["behaviour"] == "in place" and slow["speed"] == 1.5 / (200 * dt)
    measured = figure5.behaviour(kinds["backflip"], dt, T)
    assert measured["backward_turns"] == 2.1 / 2 and measured["forward_turns"] == 0 and measured["distance"] == 3.0
    assert figure5.behaviour(kinds["travels upside down"], dt, T)["flipped"] == 1.0


def test_the_shipped_behaviours_are_those_of_the_rollouts_eval_json_measured():
    """results/figure5.json's Hopper ReST entry is what its shipped checkpoint gives now: the rollouts are eval.json's
    (their mean final x is its final_x), and none tilts past the 0.2 rad beyond which a Hopper episode ends, so no
    Hopper skill can flip."""
    folder = os.path.join(ROOT, "results", "checkpoints", "Hopper-v4__rest")
    measured = figure5.behaviours(folder)
    with open(os.path.join(folder, "eval.json")) as f:
        final_x = json.load(f)["final_x"]
    args, training, views = rest.load_run(folder)
    paths = figure5.evaluation_rollouts((args, training, views), 3)
    assert [float(np.mean([p[-1, 0] for p in skill])) for skill in paths] == final_x
    assert [[r["distance"] for r in skill] for skill in measured["skills"]] == [
        [float(p[-1, 0] - p[0, 0]) for p in skill] for skill in paths]
    assert measured["ends_beyond_pitch"] == [-0.2, 0.2] and measured["time_limit"] == 1000
    assert max(np.abs(p[:, 2]).max() for skill in paths for p in skill) <= 0.2 + 0.05  # the step that ended it
    with open(os.path.join(ROOT, "results", "figure5.json")) as f:
        shipped = json.load(f)
    assert shipped["robots"]["Hopper-v4"]["rest"] == measured
    assert set(shipped["robots"]) == {"Hopper-v4", "HalfCheetah-v4", "Walker2d-v4"}
    assert all(set(runs) == {"rest", "diayn", "dads"} for runs in shipped["robots"].values())


def test_without_strips_the_script_writes_the_behaviours_and_prints_their_table(tmp_path):
    rest.main(tiny_args(tmp_path / "checkpoints", "Hopper-v4", algo="rest", num_skills=2,
                        run_name="Hopper-v4__rest"))
    done = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "figure5.py"), "--env-ids", "Hopper-v4",
                           "Walker2d-v4", "--checkpoints", str(tmp_path / "checkpoints"), "--no-strips",
                           "--output", str(tmp_path / "figure5.json")], cwd=tmp_path, capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads((tmp_path / "figure5.json").read_text())
    assert list(report["robots"]) == ["Hopper-v4"]  # no Walker2d run there
    assert [len(skill) for skill in report["robots"]["Hopper-v4"]["rest"]["skills"]] == [3, 3]
    assert "| Hopper-v4 | ReST |" in done.stdout and not (tmp_path / "results").exists()
    empty = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "figure5.py"), "--checkpoints",
                            str(tmp_path / "none"), "--no-strips"], cwd=tmp_path, capture_output=True, text=True)
    assert empty.returncode == 2 and len(empty.stderr.strip().splitlines()) == 1 and "none" in empty.stderr


def test_measuring_one_robot_again_keeps_the_others_in_the_results_file(tmp_path, monkeypatch):
    """--env-ids Hopper-v4 --no-strips on a copy of results/figure5.json measures Hopper again (the same numbers:
    the shipped checkpoints, seeded) and keeps HalfCheetah's and Walker2d's entries as they were; a results file of
    other checkpoints is not mixed in, and an unreadable one is refused in one line."""
    with open(os.path.join(ROOT, "results", "figure5.json")) as f:
        shipped = json.load(f)
    output = tmp_path / "figure5.json"
    output.write_text(json.dumps(shipped))
    monkeypatch.chdir(ROOT)  # the file's --checkpoints, results/checkpoints, is relative
    checkpoints = shipped["checkpoints"]
    figure5.main(figure5.Args(env_ids=("Hopper-v4",), checkpoints=checkpoints, strips=False, output=str(output)))
    again = json.loads(output.read_text())
    assert list(again["robots"]) == list(shipped["robots"]) == ["Hopper-v4", "HalfCheetah-v4", "Walker2d-v4"]
    assert again["robots"] == {env_id: shipped["robots"][env_id] for env_id in again["robots"]}
    output.write_text(json.dumps(dict(shipped, checkpoints="elsewhere")))
    figure5.main(figure5.Args(env_ids=("Hopper-v4",), checkpoints=checkpoints, strips=False, output=str(output)))
    assert list(json.loads(output.read_text())["robots"]) == ["Hopper-v4"]
    output.write_text("{not json")
    done = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "figure5.py"), "--env-ids", "Hopper-v4",
                           "--checkpoints", checkpoints, "--no-strips", "--output", str(output)], cwd=ROOT,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and "--output" in done.stderr


def test_a_robot_without_a_torso_pitch_gets_no_behaviours(tmp_path):
    """Swimmer's (and Ant's) third coordinate is not rooty: behaviours says so (None) instead of reading it as one."""
    rest.main(tiny_args(tmp_path, "Swimmer-v4", num_skills=2, run_name="Swimmer-v4__rest"))
    assert figure5.behaviours(tmp_path / "Swimmer-v4__rest") is None
