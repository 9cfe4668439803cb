"""The paper's navigation results (Figures 1 and 4, Section 4.1): ReST against DIAYN, DIAYN-i, DADS,
DADS-i and the ablation no paper has (ReST's Eq. 7 reward, trained in parallel), on the four mazes.

Each run is `rest.py` in its own process (one per core, OMP_NUM_THREADS=1), in
runs/navigation/<maze>/<algo>/<seed>, with its log in stdout.log there. rest.py evaluates the model
after every second round (eval_history.jsonl) and the converged one 3 times (SC from 1 rollout per skill,
MI from 20: eval.json's `*_repeats`); this script takes each seed's mean of those 3 and reports, per
maze and algorithm, the per-seed values, their mean with a 95% bootstrap interval over seeds, and
ReST's probability of improvement over every other algorithm (the share of seed pairs it wins).

    python studies/navigation.py                                   # the whole study: 4 mazes x 6 algos x 5 seeds
    python studies/navigation.py --mazes DoorMaze --skip-existing  # one maze; reuse finished runs
    python studies/navigation.py --maze-files my_maze.json         # your own maze beside the four
    python studies/navigation.py --ray-address auto                # every run as a task on a Ray cluster

Like rest.py it works in the current directory (run it from the repository root): runs under
./runs/navigation, and in ./results:
    navigation.json              every run's numbers, the aggregates, the budget, the wall time
    navigation.png               Figure 4's right columns: SC and MI per algorithm and maze
    navigation_curves.png        SC and MI against env steps, per maze and algorithm (mean, 95% interval)
    <maze>.png                   Figure 4's left columns: 20 rollouts of every skill, per algorithm (first seed)
    exploration_degradation.png  Figure 1 on DoorMaze (when rest and diayn are among --algos)
"""

import json
import os
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
import torch
import tyro

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import mazes  # noqa: E402
import rest  # noqa: E402
import runs  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.stats import interval, probability_of_improvement  # noqa: E402

# The compared algorithms: rest.py's skill-discovery rows, the ablation no paper has last
ALGOS = tuple(sorted((name for name in rest.ALGORITHMS if name != "ppo"), key=lambda name: name == "rest-parallel"))
LABELS = {name: rest.ALGORITHMS[name].label for name in ALGOS}
MazeName = Literal["DoorMaze", "CenterMaze", "4RoomMaze", "9RoomMaze"]
AlgoName = Literal[ALGOS]


@dataclass
class Args(runner.Options):
    mazes: tuple[MazeName, ...] = tuple(mazes.MAZES)
    """mazes to run"""
    algos: tuple[AlgoName, ...] = ALGOS
    """algorithms to run: rest (ReST), diayn / dads (one skill-conditioned network), diayn-i / dads-i
    (one network per skill), rest-parallel (Eq. 7 reward, parallel schedule)"""
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    """seeds of every maze x algorithm (the paper: 3)"""
    total_timesteps: int = rest.PRESETS["maze"]["total_timesteps"]
    """environment steps of every run, every algorithm alike (rest.py's maze default)"""
    maze_files: tuple[str, ...] = ()
    """your own mazes, JSON files (mazes.load_maze), run beside --mazes under their own names"""
    name: str = "navigation"
    """the results file, results/<name>.json, and the prefix of the figures of another name (e.g.
    --name navigation_10M --total-timesteps 10000000 keeps the default study's files)"""


# ----------------------------------------------------------------------------- the study's runs
def run_dir(maze, algo, seed, name="navigation"):
    """A run's folder: runs/<the study's --name>/<maze>/<algo>/<seed>."""
    return os.path.join("runs", name, maze, algo, str(seed))


def file_mazes(files):
    """name -> (path, Maze) of the --maze-files."""
    return {maze.name: (path, maze) for path, maze in ((path, mazes.load_maze(path)) for path in files)}


def maze_command(env_id, algo, seed, total_timesteps, directory, *flags):
    """The rest.py command that trains and evaluates a maze run in directory (its folder under ./runs), evaluating
    after every second round; flags: further rest.py flags (another study's settings)."""
    return [str(ROOT / "rest.py"), "--env-id", env_id, "--algo", algo, "--seed", str(seed),
            "--run-name", os.path.relpath(directory, "runs"), "--total-timesteps", str(total_timesteps),
            "--eval-every-rounds", "2", *flags]


def job(maze, algo, seed, args, env_id=None):
    directory = run_dir(maze, algo, seed, args.name)
    return runner.Job(f"{maze} {algo} seed {seed}", dict(maze=maze, algo=algo, seed=seed),
                      dict(maze=maze, algo=algo, seed=seed, total_timesteps=args.total_timesteps), directory,
                      maze_command(env_id or f"{maze}-v0", algo, seed, args.total_timesteps, directory))


def read_eval(directory):
    with open(os.path.join(directory, "eval.json")) as f:
        return json.load(f)


def entry_of(job, finished):
    """A finished run's line in the results file: what ran, its evaluation, and every evaluation of its training."""
    result = read_eval(job.run_dir)
    return dict(job.key, run_dir=job.run_dir, rest_py=finished["rest_py"], env_steps=result["env_steps"],
                train_seconds=runs.training_seconds(job.run_dir),
                **{key: result[key] for key in ("state_coverage", "mutual_information", "state_coverage_repeats",
                                                "mutual_information_repeats")},
                history=read_history(job.run_dir))


def study(args):
    """The navigation study's results file and entries (runner.Study)."""
    return runner.Study("navigation", os.path.join("results", f"{args.name}.json"), entry_of,
                        partial(report_of, args=args),
                        lambda e: f"SC {e['state_coverage']:.2f} MI {e['mutual_information']:.2f}",
                        recorded=lambda e: "history" in e and "total_timesteps" in e)


def report_of(runs, previous, args, **extra):
    """results/<name>.json: the runs of this budget aggregated, every recorded run listed. What only a study's end
    writes (Figure 1's shares, the workers, the wall time) is kept from the file it replaces, of the same budget,
    until a study's end writes it anew: a run recorded on its own, or a study's end without the run folders of
    Figure 1, does not drop it."""
    here = [r for r in runs if r["total_timesteps"] == args.total_timesteps]
    report = dict(total_timesteps=args.total_timesteps, seeds=sorted({r["seed"] for r in here}),
                  metrics="SC: 1 rollout per skill, MI: 20, each 3 times per model, 10 x 10 cells; a seed's "
                          "value: the mean of its 3; over seeds: mean and 95% percentile-bootstrap interval; "
                          "rest_improvement_probability: share of seed pairs in which ReST's value is higher; "
                          "curves: the same at every evaluation of training",
                  train_seconds_total=sum(r["train_seconds"] for r in here),
                  aggregates=aggregate(here), curves=curves(here), **extra)
    kept = previous if previous.get("total_timesteps") == args.total_timesteps else {}
    report.update({key: value for key, value in kept.items() if key not in report and key != "runs"})
    report["runs"] = sorted(runs, key=lambda r: (r["total_timesteps"], r["seed"], r["maze"], ALGOS.index(r["algo"])
                                                 if r["algo"] in ALGOS else 0))
    return report


# ----------------------------------------------------------------------------- aggregation
def aggregate(runs):
    """Per maze and algorithm, SC and MI: each seed's mean over its 3 evaluations (per_seed), their mean and 95%
    bootstrap interval over seeds; and per maze ReST's probability of improvement over each other algorithm."""
    table = {}
    for run in runs:
        table.setdefault(run["maze"], {}).setdefault(run["algo"], []).append(run)
    for per_algo in table.values():
        for algo, runs_here in per_algo.items():
            cell = {}
            for metric in ("state_coverage", "mutual_information"):
                seeds = {str(run["seed"]): float(np.mean(run[f"{metric}_repeats"])) for run in runs_here}
                cell[metric] = dict(interval(list(seeds.values())), per_seed=seeds)
            per_algo[algo] = cell
        if "rest" in per_algo:
            for metric in ("state_coverage", "mutual_information"):
                ours = list(per_algo["rest"][metric]["per_seed"].values())
                for algo, cell in per_algo.items():
                    if algo != "rest":
                        cell[metric]["rest_improvement_probability"] = probability_of_improvement(
                            ours, list(cell[metric]["per_seed"].values()))
    return table


def read_history(directory):
    """Every evaluation of a run's training (eval_history.jsonl): env steps and the SC and MI repeats."""
    with open(os.path.join(directory, "eval_history.jsonl")) as f:
        return [{key: line[key] for key in ("env_steps", "state_coverage_repeats", "mutual_information_repeats")}
                for line in map(json.loads, f)]


def curves(runs):
    """SC and MI against env steps: per maze and algorithm, the steps of every evaluation and at each the mean
    and 95% bootstrap interval over the seeds (each seed's value the mean of its evaluation's repeats)."""
    table = {}
    for run in runs:
        table.setdefault(run["maze"], {}).setdefault(run["algo"], []).append(run["history"])
    for per_algo in table.values():
        for algo, histories in per_algo.items():
            steps = sorted(set.intersection(*({line["env_steps"] for line in h} for h in histories)))
            per_algo[algo] = dict(env_steps=steps, **{metric: [interval([
                np.mean(next(line for line in h if line["env_steps"] == step)[f"{metric}_repeats"])
                for h in histories]) for step in steps] for metric in ("state_coverage", "mutual_information")})
    return table


# ----------------------------------------------------------------------------- converged skills
def converged_trajectories(directory, rollouts=20):
    """`rollouts` episodes of every skill of a run's converged model: per skill a list of (T+1, 2)
    positions. The actions are drawn as rest.py's evaluation draws them, so these are the rollouts
    of its first evaluation (whose first rollout per skill gave state_coverage_repeats[0])."""
    args, training, views = rest.load_run(directory)
    generator = torch.Generator().manual_seed(rest.seed_of(args, "evaluation actions"))
    trajectories, _ = rest.rollout_skills(args, training, views, rollouts, generator)
    return [[path[:, :2] for path in skill] for skill in trajectories]


# ----------------------------------------------------------------------------- figures
def plot_metrics(table, algos, path):
    """Figure 4's right columns: one row per maze, SC and MI bars per algorithm (the mean over seeds), error
    bars its 95% bootstrap interval, each seed's value as a dot."""
    names = list(table)
    fig, axes = plt.subplots(len(names), 2, figsize=(9, 2.6 * len(names)), squeeze=False,
                             layout="constrained")
    for row, maze in zip(axes, names):
        present = [a for a in algos if a in table[maze]]
        for ax, metric, label in zip(row, ("state_coverage", "mutual_information"), ("SC", "MI (nats)")):
            cells = [table[maze][a][metric] for a in present]
            x = np.arange(len(present))
            errors = np.array([[c["mean"] - c["ci95"][0], c["ci95"][1] - c["mean"]] for c in cells]).T
            ax.bar(x, [c["mean"] for c in cells], yerr=errors, capsize=3,
                   color=[f"C{list(ALGOS).index(a)}" for a in present])
            for k, c in enumerate(cells):
                seeds = list(c["per_seed"].values())
                ax.plot(np.full(len(seeds), k), seeds, "k.", markersize=4)
            ax.set_xticks(x, [LABELS[a] for a in present], rotation=30, ha="right", fontsize=8)
            ax.set(ylabel=label, title=f"{maze}: {label}")
        row[0].set_ylim(0, 1)
        row[1].set_ylim(0, np.log(rest.Args.num_skills))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_curves(table, algos, path):
    """SC and MI against env steps, one row per maze: the mean over seeds, shaded its 95% bootstrap interval."""
    fig, axes = plt.subplots(len(table), 2, figsize=(9, 2.6 * len(table)), squeeze=False, layout="constrained")
    for row, (maze, per_algo) in zip(axes, table.items()):
        for ax, metric, label in zip(row, ("state_coverage", "mutual_information"), ("SC", "MI (nats)")):
            for algo in (a for a in algos if a in per_algo):
                steps, points = np.array(per_algo[algo]["env_steps"]) / 1e6, per_algo[algo][metric]
                colour = f"C{list(ALGOS).index(algo)}"
                ax.plot(steps, [p["mean"] for p in points], color=colour, label=LABELS[algo], lw=1.2)
                ax.fill_between(steps, [p["ci95"][0] for p in points], [p["ci95"][1] for p in points],
                                color=colour, alpha=0.2, lw=0)
            ax.set(xlabel="env steps (millions)", ylabel=label, title=f"{maze}: {label}")
    axes[0][1].legend(fontsize=7, loc="lower right")
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_maze_skills(maze, algos, seed, results, path):
    """Figure 4's left columns for one maze (a Maze): every algorithm's converged skills, 20 rollouts each."""
    fig, axes = plt.subplots(1, len(algos), figsize=(3 * len(algos), 3.4), squeeze=False,
                             layout="constrained")
    for ax, algo in zip(axes[0], algos):
        result = results[algo]
        mazes.plot_skills(maze, converged_trajectories(result["run_dir"]), ax=ax,
                          title=f"{LABELS[algo]}\nSC {result['state_coverage_repeats'][0]:.2f}  "
                                f"MI {result['mutual_information_repeats'][0]:.2f}")
    fig.suptitle(f"{maze.name}, seed {seed}: 10 skills x 20 rollouts", fontsize=10)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def right_room_share(counts):
    """Share of DoorMaze's right-room cells (x > 0.5) that a [bins, bins] (x, y) count grid visits."""
    bins = counts.shape[0]
    return float((counts[bins // 2:] > 0).mean())


def position_counts(trajectories, bins):
    positions = np.concatenate([path for skill in trajectories for path in skill])
    cells = mazes.cells_of(positions, bins)
    counts = np.zeros((bins, bins), np.int64)
    np.add.at(counts, (cells[:, 0], cells[:, 1]), 1)
    return counts


def exploration_degradation(seeds, path, name="navigation", kept=None):
    """Figure 1 on DoorMaze: (a) where DIAYN's skills went during training, (b) DIAYN's converged skills,
    (c) ReST's converged skills, with the share of the right room each visits, on rest.py's 50 x 50
    training-visitation grid and on the 10 x 10 metric grid, for `seeds` (their run folders are here).
    `kept`: the shares recorded before; their other seeds stay, and the means are over all. The figure draws
    the lowest seed; where a kept seed is lower (its folders gone), the figure is left as it is."""
    fine, coarse = rest.VISITATION_BINS, mazes.DEFAULT_BINS
    shares = {key: {seed: share for seed, share in (kept or {}).get(key, {}).items() if not seed.startswith("mean")}
              for key in ("diayn_training", "diayn_converged", "rest_converged")}
    drawn = {}
    for seed in seeds:
        visitation = np.load(os.path.join(run_dir("DoorMaze", "diayn", seed, name), "training_visitation.npy"))
        total = visitation.sum(0)
        shares["diayn_training"][str(seed)] = dict(
            cells_50=right_room_share(total),
            cells_10=right_room_share(total.reshape(coarse, fine // coarse, coarse, fine // coarse).sum((1, 3))))
        for algo in ("diayn", "rest"):
            trajectories = converged_trajectories(run_dir("DoorMaze", algo, seed, name))
            shares[f"{algo}_converged"][str(seed)] = dict(
                cells_50=right_room_share(position_counts(trajectories, fine)),
                cells_10=right_room_share(position_counts(trajectories, coarse)))
            if seed == seeds[0]:
                drawn[algo] = trajectories
        if seed == seeds[0]:
            drawn["visitation"] = visitation
    measured = sorted(int(seed) for seed in shares["rest_converged"])
    for key in shares:
        shares[key] = {str(s): shares[key][str(s)] for s in measured}
        for grid in ("cells_50", "cells_10"):
            shares[key][f"mean_{grid}"] = float(np.mean([shares[key][str(s)][grid] for s in measured]))
    if measured[0] < seeds[0]:
        return shares

    seed, first = seeds[0], str(seeds[0])
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 4.1), layout="constrained")
    visitation = drawn["visitation"]  # [skill, x cell, y cell]
    colours = np.array([matplotlib.colors.to_rgb(f"C{i % 10}") for i in range(len(visitation))])
    total = visitation.sum(0)
    image = np.ones((fine, fine, 4))
    image[..., :3] = colours[visitation.argmax(0)]  # each cell in the colour of the skill that went there most
    image[..., 3] = np.where(total > 0, 0.3 + 0.7 * np.log1p(total) / np.log1p(total.max()), 0.0)
    axes[0].imshow(image.transpose(1, 0, 2), origin="lower", extent=(0, 1, 0, 1), interpolation="nearest")
    panels = [("(a) DIAYN during training", [], shares["diayn_training"][first]),
              ("(b) DIAYN converged", drawn["diayn"], shares["diayn_converged"][first]),
              ("(c) ReST converged", drawn["rest"], shares["rest_converged"][first])]
    for ax, (title, trajectories, share) in zip(axes, panels):
        mazes.plot_skills("DoorMaze", trajectories, ax=ax,
                          title=f"{title}\nright room: {share['cells_50']:.0%} of 50x50 cells, "
                                f"{share['cells_10']:.0%} of 10x10")
        ax.title.set_fontsize(9)
    fig.suptitle(f"DoorMaze, seed {seed}: (a) every training step, each cell in its most frequent skill's colour; "
                 "(b), (c) 10 skills x 20 rollouts", fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return shares


# ----------------------------------------------------------------------------- main
def main(args):
    start = time.time()
    try:
        files = file_mazes(args.maze_files)
    except ValueError as error:
        print(f"navigation.py: error: --maze-files {error}", file=sys.stderr)
        sys.exit(2)
    layouts = {**{name: mazes.MAZES[name] for name in args.mazes}, **{name: maze for name, (_, maze) in files.items()}}
    # seed after seed: a study stopped early has every maze and algorithm at its first seeds
    jobs = [job(maze, algo, seed, args, files[maze][0] if maze in files else None)
            for seed in args.seeds for maze in layouts for algo in args.algos]
    print(f"{len(jobs)} runs of {args.total_timesteps:,} env steps, {runner.where(args)}", flush=True)
    navigation = study(args)
    with runner.holding(navigation.results):
        runs, failed = runner.run(navigation, jobs, args)
        report = dict(workers=args.workers, failed=failed,
                      reused=[dict(maze=r["maze"], algo=r["algo"], seed=r["seed"]) for r in runs if r["reused"]])
        table = aggregate(runs)
        versions = sorted({run["rest_py"] for run in runs}, key=str)
        if len(versions) > 1:
            print(f"warning: the runs were started with {len(versions)} versions of rest.py (git blob ids, "
                  f"None: not recorded): {versions}", file=sys.stderr)
        prefix = "" if args.name == "navigation" else f"{args.name}_"
        if table:
            plot_metrics(table, args.algos, f"results/{args.name}.png")
            plot_curves(curves(runs), args.algos, f"results/{args.name}_curves.png")
        first_seed = args.seeds[0]
        for maze in table:
            finished = {r["algo"]: r for r in runs if r["maze"] == maze and r["seed"] == first_seed
                        and os.path.isfile(os.path.join(r["run_dir"], "checkpoint.pt"))}  # a fresh clone has none
            algos = [a for a in args.algos if a in finished]
            if algos:
                plot_maze_skills(layouts[maze], algos, first_seed, finished, f"results/{prefix}{maze}.png")
        done = {(r["maze"], r["algo"], r["seed"]) for r in runs}
        seeds = [s for s in args.seeds if all(("DoorMaze", algo, s) in done and os.path.isfile(os.path.join(
            run_dir("DoorMaze", algo, s, args.name), "training_visitation.npy")) for algo in ("diayn", "rest"))]
        if seeds:
            previous = runner.read_results(navigation.results)
            kept = previous.get("exploration_degradation") if previous.get("total_timesteps") == \
                args.total_timesteps else None
            report["exploration_degradation"] = exploration_degradation(
                seeds, f"results/{prefix}exploration_degradation.png", args.name, kept=kept)
        report["wall_seconds"] = time.time() - start
        report = runner.finish(navigation, jobs, runs, **report)

    print(f"\n{'maze':<12}{'algorithm':<16}{'SC [95% interval]':>24}{'MI (nats) [95% interval]':>28}"
          f"{'seeds':>6}{'P(ReST > it), SC':>18}")
    for maze, per_algo in table.items():
        for algo in args.algos:
            if algo in per_algo:
                sc, mi = per_algo[algo]["state_coverage"], per_algo[algo]["mutual_information"]
                better = sc.get("rest_improvement_probability")
                print(f"{maze:<12}{LABELS[algo]:<16}{sc['mean']:>8.3f} [{sc['ci95'][0]:.3f}, {sc['ci95'][1]:.3f}]"
                      f"{mi['mean']:>12.3f} [{mi['ci95'][0]:.3f}, {mi['ci95'][1]:.3f}]{len(sc['per_seed']):>6}"
                      + (f"{better:>18.2f}" if better is not None else ""))
    if "exploration_degradation" in report:
        shares = report["exploration_degradation"]  # drawn now, or kept from the file where the folders are gone
        drawn = [int(seed) for seed in shares["rest_converged"] if not seed.startswith("mean")]
        print("\nDoorMaze right room (x > 0.5) visited, mean over seeds "
              f"{drawn}, 50x50 / 10x10 cells: " + ", ".join(
                  f"{key.replace('_', ' ')} {shares[key]['mean_cells_50']:.2f} / {shares[key]['mean_cells_10']:.2f}"
                  for key in shares))
    reused = sum(run["reused"] for run in runs)
    print(f"\nwall time {report['wall_seconds']:.0f}s for {len(jobs)} runs ({reused} reused, {runner.where(args)}); "
          f"the runs' training times sum to {report['train_seconds_total']:.0f}s")
    print(f"wrote {navigation.results}, results/{args.name}.png, results/{args.name}_curves.png and the skill "
          "figures")
    runner.exit_if_failed(failed)


if __name__ == "__main__":
    main(tyro.cli(Args))
