"""Figure 5: film strips of skills on the MuJoCo robots, from the evaluation-only checkpoints that
studies/locomotion.py ships in results/checkpoints (or any folder of runs named <env>__<algo>).

    python studies/figure5.py                                  # Hopper-v4, HalfCheetah-v4, Walker2d-v4
    python studies/figure5.py --env-ids Hopper-v4 --frames 8

For each robot, the ReST skills that differ most (the one ending furthest forward, the one ending furthest
backward, and the one whose final x is the median of the rest) and, for contrast, the DIAYN skill that goes
furthest (max |x|), each a row of frames at equal time steps of one episode. The frames are those of
`rest.py --eval RUN --capture-video` (videos/skill_<i>.mp4: one episode per skill, its own seeds), so the
strip shows exactly what rest.py renders. Needs a headless GL backend (MUJOCO_GL=egl or osmesa). Writes
results/figure5_<robot>.png.
"""

import json
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import imageio.v3 as iio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import tyro  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@dataclass
class Args:
    env_ids: tuple[str, ...] = ("Hopper-v4", "HalfCheetah-v4", "Walker2d-v4")
    checkpoints: str = "results/checkpoints"
    """folder of evaluation-only runs named <env>__<algo> (studies/locomotion.py writes them)"""
    frames: int = 7
    """frames per strip, at equal time steps from the first to the last of the episode"""
    pixels: int = 160
    """height and width of each frame in the figure"""


def chosen_skills(result):
    """The skills that differ most by where they end: furthest forward, furthest backward, and the median of
    the others by final x (in that order, without repeats)."""
    final = np.array(result["final_x"])
    order = list(np.argsort(final))
    chosen = [int(order[-1]), int(order[0])]
    rest_of = [int(i) for i in order if i not in chosen]
    return chosen + ([rest_of[len(rest_of) // 2]] if rest_of else [])


def rendered_episodes(run_dir, workdir):
    """Every skill's rendered episode, as rest.py records it: {skill: frames [T, H, W, 3]}."""
    copy = os.path.join(workdir, os.path.basename(run_dir))
    os.makedirs(copy)
    for name in ("checkpoint.pt", "eval.json"):
        shutil.copy(os.path.join(run_dir, name), copy)
    done = subprocess.run([sys.executable, str(ROOT / "rest.py"), "--eval", copy, "--capture-video"],
                          capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"figure5.py: rest.py --eval {run_dir} --capture-video failed:\n{done.stderr[-2000:]}")
    folder = os.path.join(copy, "videos")
    return {int(name[len("skill_"):-len(".mp4")]): iio.imread(os.path.join(folder, name))
            for name in os.listdir(folder) if name.endswith(".mp4")}


def strip(frames, count, pixels):
    """`count` frames at equal time steps, each resized to pixels x pixels (nearest), side by side."""
    picks = np.linspace(0, len(frames) - 1, count).round().astype(int)
    rows = np.linspace(0, frames.shape[1] - 1, pixels).round().astype(int)
    cols = np.linspace(0, frames.shape[2] - 1, pixels).round().astype(int)
    return np.concatenate([frames[t][rows][:, cols] for t in picks], axis=1), picks


def draw(env_id, args, workdir):
    rows = []
    for algo in ("rest", "diayn"):
        run_dir = os.path.join(args.checkpoints, f"{env_id}__{algo}")
        if not os.path.isfile(os.path.join(run_dir, "checkpoint.pt")):
            print(f"figure5.py: no {run_dir}; its strip is left out", file=sys.stderr)
            continue
        with open(os.path.join(run_dir, "eval.json")) as f:
            result = json.load(f)
        skills = chosen_skills(result) if algo == "rest" else [int(np.argmax(result["max_abs_x"]))]
        episodes = rendered_episodes(run_dir, workdir)
        for skill in skills:
            image, picks = strip(episodes[skill], args.frames, args.pixels)
            label = (f"{'ReST' if algo == 'rest' else 'DIAYN'} skill {skill} (its evaluation: final x "
                     f"{result['final_x'][skill]:+.1f} m, max |x| {result['max_abs_x'][skill]:.1f} m; the frames: "
                     "one video episode)")
            rows.append((label, image, picks))
    if not rows:
        sys.exit(f"figure5.py: no checkpoints of {env_id} in {args.checkpoints}")
    fig, axes = plt.subplots(len(rows), 1, figsize=(args.frames * 1.3, len(rows) * 1.55), squeeze=False)
    for ax, (label, image, picks) in zip(axes[:, 0], rows):
        ax.imshow(image)
        ax.set_xticks([(k + 0.5) * args.pixels for k in range(len(picks))], [f"t={t}" for t in picks], fontsize=7)
        ax.set_yticks([])
        ax.set_title(label, fontsize=8, loc="left")
    fig.suptitle(f"Figure 5 on {env_id}: one episode per skill, {args.frames} frames at equal time steps",
                 fontsize=9)
    fig.tight_layout()
    path = os.path.join("results", f"figure5_{env_id.split('-')[0].lower()}.png")
    os.makedirs("results", exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}: {', '.join(label for label, _, _ in rows)}")
    return path


def main(args):
    with tempfile.TemporaryDirectory() as workdir:
        return [draw(env_id, args, workdir) for env_id in args.env_ids]


if __name__ == "__main__":
    main(tyro.cli(Args))
