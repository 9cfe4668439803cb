"""Figure 5: film strips of skills on the MuJoCo robots, from the evaluation-only checkpoints that
studies/locomotion.py ships in results/checkpoints (or any folder of runs named <env>__<algo>).

    python studies/figure5.py                                  # Hopper-v4, HalfCheetah-v4, Walker2d-v4
    python studies/figure5.py --env-ids Hopper-v4 --frames 8
    python studies/figure5.py --no-strips                      # what the skills do, no rendering (no GL needed)

For each robot, the ReST skills that differ most (the one ending furthest forward, the one ending furthest
backward, and the one whose final x is the median of the rest) and, for contrast, the DIAYN skill that goes
furthest (max |x|), each a row of frames at equal time steps of one episode. The episode is the one
`rest.py --eval RUN --capture-video` records (videos/skill_<i>.mp4: its seeds, its action noise); only the
frames drawn are rendered. Needs a headless GL
backend (MUJOCO_GL=egl or osmesa). Writes results/figure5_<robot>.png.

What Figure 5's caption names (running, flipped running, backflip, dashing), measured: every skill's 3 evaluation
rollouts (the ones of its eval.json, runner.evaluation_rollouts) of every run there (ReST, DIAYN, DADS), each given
the first of BEHAVIOURS it shows (behaviour). Writes results/figure5.json (every rollout's measures; the
robots it holds that --env-ids leaves out are kept) and prints per robot how many rollouts, of which skills, show each (`python studies/tables.py figure5` prints it from the file).
"""

import os
import sys
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import code_paths  # noqa: E402  (before numpy and torch: their kernels fixed, as in rest.py)

import gymnasium as gym
import numpy as np
import torch

import rest  # noqa: E402  (first: it sets MUJOCO_GL, which mujoco reads when imported)
import mujoco  # noqa: E402
from studies.plumbing.figures import plt, save  # noqa: E402
from studies.plumbing.runner import cli, evaluation, evaluation_rollouts, load_json, refuse, write_json  # noqa: E402
from studies.plumbing.stats import markdown  # noqa: E402

# What a rollout does, the first that holds (docs/implementation_details.md, the studies' own choices 7). The pitch is
# the torso's angle (the planar robots' third coordinate, rooty: positive tips it forward, nose or top down).
BEHAVIOURS = ("backflip", "front flip", "travels upside down", "travels forward", "travels backward", "dash",
              "in place")
TRAVEL = 2.0  # metres from its start at the end: a rollout that travels (the caption's running, flipped running)
DASH = 1.0  # a dash covers at least this many metres at this many metres per second, and ends before half the limit
ALGOS = ("rest", "diayn", "dads")  # the algorithms whose runs are measured, where --checkpoints has them


@dataclass
class Args:
    env_ids: tuple[str, ...] = ("Hopper-v4", "HalfCheetah-v4", "Walker2d-v4")
    checkpoints: str = "results/checkpoints"
    """folder of evaluation-only runs named <env>__<algo> (studies/locomotion.py writes them)"""
    frames: int = 7
    """frames per strip, at equal time steps from the first to the last of the episode"""
    pixels: int = 160
    """height and width of each frame in the figure"""
    strips: bool = True
    """draw the film strips (a GL backend); without, only what the skills do (results/figure5.json)"""
    output: str = "results/figure5.json"
    """where every rollout's measures go"""


def chosen_skills(result):
    """The skills that differ most by where they end: furthest forward, furthest backward, and the median of
    the others by final x (in that order, without repeats)."""
    final = np.array(result["final_x"])
    order = list(np.argsort(final))
    chosen = [int(order[-1]), int(order[0])]
    rest_of = [int(i) for i in order if i not in chosen]
    return chosen + ([rest_of[len(rest_of) // 2]] if rest_of else [])


@torch.no_grad()
def episode_states(run_dir, skills):
    """The physics state (qpos, qvel) at every step of each chosen skill's episode in `rest.py --eval RUN
    --capture-video` (videos/skill_<i>.mp4): the same seeds and action noise as rest.record_videos, every skill
    stepped in order (the one noise generator runs on through them), nothing rendered.
    Returns the env (render_mode rgb_array) and {skill: [(qpos, qvel), ...]}."""
    args, training, views = rest.load_run(run_dir)
    generator = torch.Generator().manual_seed(rest.seed_of(args, "video actions"))
    env = gym.make(args.env_id, render_mode="rgb_array", **{rest.POSITIONS: False})
    data = env.unwrapped.data
    paths = [rest.skill_episode(args, training, views, env, i, generator, lambda env: (data.qpos.copy(),
                                                                                         data.qvel.copy()))
             for i in range(args.num_skills)]  # every skill in order: the one generator runs on through them
    return env, {i: paths[i] for i in skills}


def rendered(env, states, picks, pixels=None):
    """The frames [len(picks), H, W, 3] of the states at the picked steps: with pixels, pixels x pixels from a side
    camera that follows the torso (gymnasium's v4 robots render from a camera that stays put, so a skill that goes
    far walks out of the picture); without, env.render()'s own frames, those of rest.py's videos."""
    physics = env.unwrapped
    if pixels is not None:
        renderer, camera = mujoco.Renderer(physics.model, pixels, pixels), mujoco.MjvCamera()
        camera.type, camera.trackbodyid = mujoco.mjtCamera.mjCAMERA_TRACKING, 1
        camera.distance, camera.elevation, camera.azimuth = 3.0, -10.0, 90.0
    frames = []
    for t in picks:
        physics.set_state(*states[t])
        if pixels is None:
            frames.append(env.render())
        else:
            renderer.update_scene(physics.data, camera=camera)
            frames.append(renderer.render().copy())
    if pixels is not None:
        renderer.close()
    return np.stack(frames)


def draw(env_id, args):
    rows = []
    for algo in ("rest", "diayn"):
        run_dir = os.path.join(args.checkpoints, f"{env_id}__{algo}")
        if not os.path.isfile(os.path.join(run_dir, "checkpoint.pt")):
            print(f"figure5.py: no {run_dir}; its strip is left out", file=sys.stderr)
            continue
        result = evaluation(run_dir)
        skills = chosen_skills(result) if algo == "rest" else [int(np.argmax(result["max_abs_x"]))]
        env, states = episode_states(run_dir, skills)
        for skill in skills:
            picks = np.linspace(0, len(states[skill]) - 1, args.frames).round().astype(int)
            image = np.concatenate(rendered(env, states[skill], picks, args.pixels), axis=1)
            xs = [states[skill][t][0][0] for t in picks]
            label = (f"{'ReST' if algo == 'rest' else 'DIAYN'} skill {skill} (its evaluation: final x "
                     f"{result['final_x'][skill]:+.1f} m, max |x| {result['max_abs_x'][skill]:.1f} m; the frames: "
                     "its video episode)")
            rows.append((label, image, picks, xs))
        env.close()
    if not rows:
        refuse(f"figure5.py: error: no checkpoints of {env_id} in {args.checkpoints}")
    fig, axes = plt.subplots(len(rows), 1, figsize=(args.frames * 1.3, len(rows) * 1.75), squeeze=False)
    for ax, (label, image, picks, xs) in zip(axes[:, 0], rows):
        ax.imshow(image)
        ax.set_xticks([(k + 0.5) * args.pixels for k in range(len(picks))],
                      [f"t={t}\nx={x:+.1f} m" for t, x in zip(picks, xs)], fontsize=7)
        ax.set_yticks([])
        ax.set_title(label, fontsize=8, loc="left")
    fig.suptitle(f"Figure 5 on {env_id}: one episode per skill, {args.frames} frames at equal time steps, the camera "
                 "following the torso", fontsize=9)
    fig.tight_layout()
    path = os.path.join("results", f"figure5_{env_id.split('-')[0].lower()}.png")
    os.makedirs("results", exist_ok=True)
    save(fig, path)
    print(f"wrote {path}: {', '.join(label for label, *_ in rows)}")
    return path


def behaviour(path, dt, time_limit):
    """One rollout's measures ([T+1, obs], x first and the pitch third, as rest.py's MuJoCo rollouts keep them) and
    its behaviour: a full backward turn of the torso (nose up and over) or a full forward one; TRAVEL metres or more
    upside down (|pitch| past 90 degrees) most of the time; TRAVEL metres or more forward or backward in an episode
    of at least half the time limit; a dash (DASH); else in place."""
    x, pitch = path[:, 0], path[:, 2]
    steps, turned, distance = len(path) - 1, (pitch - pitch[0]) / (2 * np.pi), float(x[-1] - x[0])
    measures = dict(distance=distance, steps=steps, speed=distance / (steps * dt),
                    backward_turns=max(0.0, float(-turned.min())), forward_turns=max(0.0, float(turned.max())),
                    flipped=float(np.mean(np.cos(pitch) < 0)))
    shows = (measures["backward_turns"] >= 1, measures["forward_turns"] >= 1,
             abs(distance) >= TRAVEL and measures["flipped"] > 0.5,
             distance >= TRAVEL and steps >= time_limit / 2, distance <= -TRAVEL and steps >= time_limit / 2,
             abs(distance) >= DASH and abs(measures["speed"]) >= DASH and steps < time_limit / 2, True)
    return dict(measures, behaviour=BEHAVIOURS[shows.index(True)])


def behaviours(run_dir):
    """Per skill, the behaviour of each of its 3 evaluation rollouts; and the env's time step, time limit and the
    pitch beyond which its episodes end (gymnasium's healthy_angle_range; None: they never end by falling). None for
    a robot whose third coordinate is not the torso's pitch (rooty), as Ant's and Swimmer's are not."""
    args, training, views = rest.load_run(run_dir)
    env = gym.make(args.env_id)
    physics, limit = env.unwrapped, env.spec.max_episode_steps
    if physics.model.njnt < 3 or physics.model.joint(2).name != "rooty":  # Ant, Swimmer: no torso pitch there
        env.close()
        return None
    rollouts = evaluation_rollouts((args, training, views), 3)
    env.close()
    ends = getattr(physics, "_healthy_angle_range", None) if getattr(physics, "_terminate_when_unhealthy", 0) else None
    return dict(dt=physics.dt, time_limit=limit, ends_beyond_pitch=list(ends) if ends else None,
                skills=[[behaviour(path, physics.dt, limit) for path in skill] for skill in rollouts])


def behaviour_table(env_id, runs):
    """Per behaviour, per algorithm: its rollouts of all (and the skills they are of) that show it."""
    def cell(run, name):
        skills = [i for i, skill in enumerate(run["skills"]) if any(r["behaviour"] == name for r in skill)]
        count = sum(r["behaviour"] == name for skill in run["skills"] for r in skill)
        total = sum(map(len, run["skills"]))
        return f"{count}/{total}" + (f" (skill{'s' * (len(skills) > 1)} {', '.join(map(str, skills))})" if skills
                                     else "")
    return markdown([env_id] + [rest.ALGORITHMS[a].label for a in runs],
                    [[name] + [cell(run, name) for run in runs.values()] for name in BEHAVIOURS])


def printed_tables(report):
    """What `studies/tables.py figure5` prints: a behaviour table per robot."""
    return "\n\n".join(behaviour_table(env_id, runs) for env_id, runs in report["robots"].items())


def measured_before(args):
    """--output's report's robots, in its order, where it is a report of the same --checkpoints (else none)."""
    try:
        kept = load_json(args.output) if os.path.lexists(args.output) else {}
    except (OSError, ValueError) as error:
        refuse(f"figure5.py: error: --output {args.output!r} cannot be read as a results file ({error})")
    same = isinstance(kept, dict) and kept.get("checkpoints") == args.checkpoints and isinstance(kept.get("robots"),
                                                                                                 dict)
    return kept["robots"] if same else {}


def main(args):
    if not (2 <= args.frames <= 100 and 16 <= args.pixels <= 2048):
        refuse(f"figure5.py: error: --frames {args.frames} must be in [2, 100], --pixels {args.pixels} in [16, 2048]")
    before = measured_before(args)  # a file that is not a results file stops the script before it measures
    report = dict(checkpoints=args.checkpoints, thresholds=dict(travel=TRAVEL, dash=DASH), robots={})
    for env_id in args.env_ids:
        found = {algo: os.path.join(args.checkpoints, f"{env_id}__{algo}") for algo in ALGOS}
        report["robots"][env_id] = {algo: behaviours(folder) for algo, folder in found.items()
                                    if os.path.isfile(os.path.join(folder, "checkpoint.pt"))}
    report["robots"] = {env_id: runs for env_id, runs in report["robots"].items() if runs}
    drawn = list(report["robots"])
    for env_id in [env_id for env_id, runs in report["robots"].items() if None in runs.values()]:
        print(f"figure5.py: {env_id} has no torso pitch (rooty) to tell its behaviours by; its strips only")
        del report["robots"][env_id]
    if not drawn:
        refuse(f"figure5.py: error: --checkpoints {args.checkpoints!r} holds no run of {', '.join(args.env_ids)} "
               "(folders <env>__<algo> with a checkpoint.pt)")
    if report["robots"]:
        report["robots"] = {**{env_id: report["robots"].get(env_id, runs) for env_id, runs in before.items()
                               if env_id not in args.env_ids or env_id in report["robots"]},
                            **report["robots"]}  # the robots not measured now stay, in the file's order
        write_json(args.output, dict(report, code_paths=code_paths.in_use()))
        print(printed_tables(report) + f"\nwrote {args.output}")
    return [draw(env_id, args) for env_id in drawn] if args.strips else []


if __name__ == "__main__":
    main(cli(Args))
