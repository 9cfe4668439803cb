"""studies/figure5.py: Figure 5's film strips from runs named <env>__<algo>, the episodes of rest.py's own videos."""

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
