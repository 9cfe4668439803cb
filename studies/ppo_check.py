"""The PPO check: is the PPO inside rest.py sound? `rest.py --algo ppo` trains one policy on gym's own reward at
CleanRL's `ppo_continuous_action` settings (1 env x 2,048 steps, 32 minibatches, 10 epochs, annealed learning rate,
1M env steps), and its return is set beside the figures CleanRL publishes for the same robots.

    python studies/ppo_check.py                                   # Hopper, HalfCheetah, Walker2d x seeds 1-3
    python studies/ppo_check.py --env-ids HalfCheetah-v4 --seeds 1 --skip-existing

Each run is rest.py in its own process (OMP_NUM_THREADS=1), in runs/ppo_check/<env>__<seed>. A run's training
return is the mean episodic return (charts/episodic_return in its TensorBoard log) of its last 10 PPO iterations,
as CleanRL's figures report the return of training episodes; its evaluation return is rest.py's final evaluation
(3 rollouts, actions sampled). Writes, in ./results, ppo_check.json (each run as soon as it finished; per robot the
per-seed values, mean and 95% bootstrap interval over seeds, and CleanRL's figure) and ppo_check.png (the training
return against env steps, per robot, with CleanRL's mean +- std at 1M steps).
"""

import os
import sys
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import plt, save  # noqa: E402
from studies.plumbing.stats import cell, interval  # noqa: E402

CLEANRL_SETTINGS = ["--algo", "ppo", "--anneal-lr", "--num-envs", "1", "--num-steps", "2048",
                    "--num-minibatches", "32", "--update-epochs", "10"]
# CleanRL's ppo_continuous_action.py, 1M steps, mean +- std over its 3 seeds (CleanRL's benchmark docs)
CLEANRL = {"Hopper-v4": (2383, 272), "HalfCheetah-v4": (1443, 46), "Walker2d-v4": (2288, 572)}
RESULTS = "results/ppo_check.json"


@dataclass
class Args(runner.Options):
    env_ids: tuple[str, ...] = ("Hopper-v4", "HalfCheetah-v4", "Walker2d-v4")
    seeds: tuple[int, ...] = (1, 2, 3)
    total_timesteps: int = 1_000_000
    """env steps of every run (CleanRL's budget)"""


def training_returns(run_dir):
    """(env steps, episodic return) of every PPO iteration, from the run's TensorBoard log (a resumed run's steps
    after its last checkpoint are logged twice, by the stopped process and again: the later value counts)."""
    events = EventAccumulator(run_dir, size_guidance={"scalars": 0})
    events.Reload()
    points = {p.step: p.value for p in events.Scalars("charts/episodic_return")}
    return sorted(points), [points[step] for step in sorted(points)]


def job(env_id, seed, args):
    directory, spec = os.path.join("runs", "ppo_check", f"{env_id}__{seed}"), dict(env_id=env_id, seed=seed)
    return runner.Job(f"{env_id} seed {seed}", spec, dict(spec, total_timesteps=args.total_timesteps), directory,
                      [str(runner.ROOT / "rest.py"), "--env-id", env_id, *CLEANRL_SETTINGS, "--seed", str(seed),
                       "--total-timesteps", str(args.total_timesteps), "--runs-dir", os.path.dirname(directory),
                       "--run-name", os.path.basename(directory)])


def entry_of(job, finished):
    """A run's line in RESULTS: what ran, its training return (the last 10 iterations') and evaluation return."""
    result = runner.evaluation(job.run_dir)
    steps, returns = training_returns(job.run_dir)
    finite = [r for r in returns if np.isfinite(r)]  # an iteration in which no episode ended has none
    return dict(job.key, **finished, command=" ".join(["python", "rest.py", *job.command[1:-4]]),
                training_return=float(np.mean(finite[-10:])), eval_return=float(result["episodic_return"][0]),
                curve=dict(env_steps=steps, returns=[r if np.isfinite(r) else None for r in returns]))


def summarise(runs, args):
    """Per robot: the training and evaluation return's per-seed values, mean and 95% interval; CleanRL's figure."""
    table = {}
    for env_id in dict.fromkeys(r["env_id"] for r in runs):
        here = sorted((r for r in runs if r["env_id"] == env_id and r["total_timesteps"] == args.total_timesteps),
                      key=lambda r: r["seed"])
        if here:
            table[env_id] = dict(seeds=[r["seed"] for r in here],
                                 training_return=interval([r["training_return"] for r in here]),
                                 eval_return=interval([r["eval_return"] for r in here]),
                                 cleanrl=dict(zip(("mean", "std"), CLEANRL[env_id])) if env_id in CLEANRL else None)
    return table


def report_of(runs, previous, args, **extra):
    runs = sorted(runs, key=lambda r: (r["env_id"], r["seed"]))
    return dict(metrics="training_return: mean episodic return of a run's last 10 PPO iterations; eval_return: "
                        "rest.py's final evaluation, 3 rollouts; intervals: 95% percentile bootstrap over seeds; "
                        "cleanrl: CleanRL's ppo_continuous_action at 1M steps, mean and std over 3 seeds",
                summary=summarise(runs, args), **extra, runs=runs)


def plot(runs, table, path):
    fig, axes = plt.subplots(1, len(table), figsize=(4.2 * len(table), 3.4), squeeze=False, layout="constrained")
    for ax, (env_id, robot) in zip(axes[0], table.items()):
        for run in (r for r in runs if r["env_id"] == env_id and r["seed"] in robot["seeds"]):
            steps = np.array(run["curve"]["env_steps"]) / 1e6
            returns = np.array([np.nan if r is None else r for r in run["curve"]["returns"]])
            ax.plot(steps, returns, lw=0.8, label=f"seed {run['seed']}")
        if robot["cleanrl"]:
            mean, std = robot["cleanrl"]["mean"], robot["cleanrl"]["std"]
            ax.errorbar([1.0], [mean], [std], fmt="ks", ms=4, capsize=3, label="CleanRL, 1M steps")
        ax.set(xlabel="env steps (millions)", ylabel="training episodic return", title=env_id)
        ax.legend(fontsize=7)
    save(fig, path)


def main(args):
    jobs = [job(env_id, seed, args) for seed in args.seeds for env_id in args.env_ids]
    check = runner.Study("ppo_check", RESULTS, entry_of, partial(report_of, args=args),
                         lambda entry: f"training return {entry['training_return']:.0f}, "
                                       f"evaluation {entry['eval_return']:.0f}")
    runs, report = runner.conduct(check, jobs, args)
    if report["summary"]:  # none where every run failed: the failures are named below
        plot(report["runs"], report["summary"], RESULTS[:-len(".json")] + ".png")
    for env_id, robot in report["summary"].items():
        reference = f"; CleanRL {robot['cleanrl']['mean']} +- {robot['cleanrl']['std']}" if robot["cleanrl"] else ""
        print(f"{env_id}: training return {cell(robot['training_return'], 0)}, evaluation "
              f"{cell(robot['eval_return'], 0)} over seeds {robot['seeds']}{reference}")
    runner.exit_if_failed(report["failed"])


if __name__ == "__main__":
    main(runner.cli(Args))
