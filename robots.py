"""The MuJoCo robots' evaluation in rest.py: what it measures of a run's skills and how it draws them, as mazes.py
does for the mazes (state coverage, mutual information, skills.png).

Each skill's 3 evaluation rollouts give, per skill, its largest |x| and its mean final x; over all skills:
x coverage, the distinct 1 m cells of floor(x) visited by all rollouts (far-reaching, counted as in LSD and METRA;
Ant also xy coverage, cells of (x, y)), and how many skills end forward (final x > 0.5 m), backward (< -0.5 m) or in
place. The figure is the paper's Figure 6: x against the time step per rollout (Ant: y against x), a colour a skill.
With --capture-video, one rendered episode of each skill as videos/skill_<i>.mp4.
"""

import os
import sys

import code_paths  # noqa: F401  (before numpy: its kernels fixed, as rest.py's)
import numpy as np
from matplotlib.figure import Figure  # a bare Figure: it never changes the backend of a notebook

from runs import fail

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless MuJoCo rendering for --capture-video (or osmesa)

FORWARD = 0.5  # metres of final x beyond which a skill counts as travelling (forward, or backward below -FORWARD)


def metrics(trajectories, returns, planar):
    """trajectories: per skill its rollouts, each [T + 1, obs] with the position first (x; Ant: x, y); returns: per
    skill its rollouts' gym returns; planar: the position is x alone. eval.json's MuJoCo metrics."""
    x = [[r[:, 0] for r in t] for t in trajectories]
    final_x = [float(np.mean([r[-1] for r in xs])) for xs in x]
    result = dict(max_abs_x=[float(max(np.abs(r).max() for r in xs)) for xs in x], final_x=final_x,
                  episodic_return=[float(np.mean(r)) for r in returns],
                  x_coverage=len({int(c) for xs in x for r in xs for c in np.floor(r)}),
                  forward=sum(f > FORWARD for f in final_x), backward=sum(f < -FORWARD for f in final_x),
                  in_place=sum(abs(f) <= FORWARD for f in final_x))
    if not planar:
        result["xy_coverage"] = len({tuple(c) for t in trajectories for r in t
                                     for c in np.floor(r[:, :2]).astype(int).tolist()})
    return result


def plot_positions(trajectories, planar, title):
    """Figure 6 of a run: every rollout's x against time (planar) or its y against x, one colour per skill."""
    ax = Figure(figsize=(6, 4)).subplots()
    for i, rollouts in enumerate(trajectories):
        for r in rollouts:
            ax.plot(*((r[:, 0],) if planar else r[:, :2].T), color=f"C{i % 10}", lw=1)
    ax.set(xlabel="time step" if planar else "x position", ylabel="x position" if planar else "y position")
    ax.set_title(title)
    return ax


def write_videos(env, folder, episodes):
    """folder/skill_<i>.mp4 for each of `episodes`, a function per skill: record -> the list of record(env) after
    the reset and after every step of one episode (rest.skill_episode), here each frame that env renders."""
    import imageio
    os.makedirs(folder, exist_ok=True)

    def frame(env):
        try:
            return env.render()
        except Exception as error:  # no GL backend: say which setting to change, not GL's traceback
            fail(f"--capture-video could not render {env.spec.id} with MUJOCO_GL="
                 f"{os.environ.get('MUJOCO_GL', '')!r} ({type(error).__name__}: {error}); "
                 "use MUJOCO_GL=egl (libegl1) or MUJOCO_GL=osmesa (libosmesa6)")
    for i, episode in enumerate(episodes):
        imageio.mimwrite(os.path.join(folder, f"skill_{i}.mp4"), episode(frame), fps=env.metadata["render_fps"],
                         macro_block_size=1)
