"""studies/figure5.py: Figure 5's film strips from runs named <env>__<algo>, frames of rest.py's own videos."""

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


def test_strip_takes_frames_at_equal_time_steps_first_and_last_included():
    frames = np.arange(11)[:, None, None, None] * np.ones((11, 4, 6, 3), np.uint8)
    image, picks = figure5.strip(frames, 3, pixels=2)
    assert picks.tolist() == [0, 5, 10] and image.shape == (2, 6, 3)
    assert image[0, ::2, 0].tolist() == [0, 5, 10]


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
