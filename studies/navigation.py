"""The paper's navigation results (Figures 1 and 4, Section 4.1): ReST against DIAYN, DIAYN-i, DADS, DADS-i and the
ablation no paper has (ReST's Eq. 7 reward, trained in parallel), on the four mazes. A seed's SC and MI are the
mean of rest.py's 3 final evaluations (eval.json's `*_repeats`); per maze and algorithm the study reports their mean
with a 95% bootstrap interval over seeds and ReST's probability of improvement over every other algorithm.

    python studies/navigation.py                                   # the whole study: 4 mazes x 6 algos x 5 seeds
    python studies/navigation.py --mazes DoorMaze --skip-existing  # one maze; reuse finished runs
    python studies/navigation.py --maze-files my_maze.json         # your own maze beside the four
    python studies/navigation.py --ray-address auto                # every run as a task on a Ray cluster
    python studies/navigation.py --name navigation_authors_rnd --algos rest --rest-args="$AUTHORS_RND"
                                   # ReST with the authors' RND (AUTHORS_RND below), in a results file of its own

Runs go to runs/navigation/<maze>/<algo>/<seed>; in ./results:
    navigation.json              every run's numbers, the aggregates, the budget, the wall time
    navigation.png               Figure 4's right columns: SC and MI per algorithm and maze
    navigation_curves.png        SC and MI against env steps, per maze and algorithm (mean, 95% interval)
    <maze>.png                   Figure 4's left columns: 20 rollouts of every skill, per algorithm (first seed)
    exploration_degradation.png  Figure 1 on DoorMaze (when rest and diayn are among --algos)
"""

import json
import os
import re
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import code_paths  # noqa: E402,F401  (before numpy and torch: their kernels fixed, as in rest.py)

import numpy as np

import mazes  # noqa: E402
import rest  # noqa: E402
import runs  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import band, plt, save  # noqa: E402
from studies.plumbing.stats import cell, fewer_seeds, interval, markdown, probability_of_improvement  # noqa: E402

# The compared algorithms: rest.py's skill-discovery rows, the ablation no paper has last
ALGOS = tuple(sorted((name for name in rest.ALGORITHMS if name != "ppo"), key=lambda name: name == "rest-parallel"))
LABELS = {name: rest.ALGORITHMS[name].label for name in ALGOS}
MazeName = Literal["DoorMaze", "CenterMaze", "4RoomMaze", "9RoomMaze"]
AlgoName = Literal[ALGOS]
METRICS = {"state_coverage": "SC", "mutual_information": "MI (nats)"}
MAZE_ORDER = ("DoorMaze", "CenterMaze", "4RoomMaze", "9RoomMaze")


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
    rest_args: str = ""
    """further rest.py flags for every run, as one string (--rest-args="$AUTHORS_RND"); each entry records them, and
    runs of other flags are other runs, in other folders"""


# what only a study's end writes, kept from the file it replaces until the next study's end (report_of)
KEPT = ("workers", "failed", "reused", "exploration_degradation", "wall_seconds")
# the authors' code's RND (docs/implementation_details.md, rest.py detail 4)
AUTHORS_RND = ("--rnd-target authors --model-hidden 512 --rnd-output-dim 5 --rnd-error mean --model-learning-rate "
               "0.01 --model-steps 80")


# ----------------------------------------------------------------------------- the study's runs
def run_dir(maze, algo, seed, name="navigation", rest_args=""):
    """A run's folder: runs/<the study's --name>/<maze>/<algo>/<seed> (runner.run_dir)."""
    return runner.run_dir(name, maze, algo, seed, rest_args)


def maze_command(env_id, algo, seed, total_timesteps, directory, *flags):
    """The rest.py command that trains and evaluates a maze run in directory (its folder under ./runs), evaluating
    after every second round; flags: further rest.py flags (another study's settings)."""
    return [str(runner.ROOT / "rest.py"), "--env-id", env_id, "--algo", algo, "--seed", str(seed),
            "--run-name", os.path.relpath(directory, "runs"), "--total-timesteps", str(total_timesteps),
            "--eval-every-rounds", "2", *flags]


def maze_file(env_id):
    """The sha1 of a maze file's bytes (None for a built-in maze's id): which maze of its name a run trained on."""
    return runner.file_digest(env_id) if env_id is not None and env_id.endswith(".json") else None


def job(maze, algo, seed, args, env_id=None):
    """One run; its key has the budget and any --rest-args (None: the recorded entries of no further flags). A maze
    file's run folder also names the file's content (maze_file), so an edited maze of the same name trains anew."""
    digest = maze_file(env_id)
    directory = run_dir(maze, algo, seed, args.name, args.rest_args + (f" maze {digest}" if digest else ""))
    spec = dict(maze=maze, algo=algo, seed=seed)
    key = dict(spec, total_timesteps=args.total_timesteps, rest_args=args.rest_args or None)
    return runner.Job(f"{maze} {algo} seed {seed}", spec, key, directory, maze_command(
        env_id or f"{maze}-v0", algo, seed, args.total_timesteps, directory, *runner.flags_of(args.rest_args)))


def entry_of(job, finished):
    """A finished run's line in the results file: what ran, its evaluation, and every evaluation of its training."""
    result, digest = runner.evaluation(job.run_dir), maze_file(job.command[2])  # the command's --env-id
    return dict({key: value for key, value in job.key.items() if value is not None}, run_dir=job.run_dir,
                **({"maze_file": digest} if digest else {}),
                training_code=finished["training_code"], env_steps=result["env_steps"],
                train_seconds=runs.training_seconds(job.run_dir),
                **{key: result[key] for key in ("state_coverage", "mutual_information", "state_coverage_repeats",
                                                "mutual_information_repeats")},
                history=read_history(job.run_dir))


def study(args):
    """The navigation study's results file and entries (runner.Study)."""
    return runner.Study("navigation", os.path.join("results", f"{args.name}.json"), entry_of,
                        partial(report_of, args=args),
                        lambda e: f"SC {e['state_coverage']:.2f} MI {e['mutual_information']:.2f}",
                        recorded=lambda e: "history" in e and "total_timesteps" in e,
                        reusable=lambda job, e: e.get("maze_file") == maze_file(job.command[2]))  # the same maze


def report_of(runs, previous, args, **extra):
    """results/<name>.json: the runs of this budget aggregated, every recorded run listed. What only a study's end
    writes (Figure 1's shares, the workers, the wall time) is kept from the file it replaces, of the same budget,
    until a study's end writes it anew: a run recorded on its own, or a study's end without the run folders of
    Figure 1, does not drop it."""
    here = [r for r in runs if r["total_timesteps"] == args.total_timesteps
            and r.get("rest_args") == (args.rest_args or None)]
    report = dict(total_timesteps=args.total_timesteps, seeds=sorted({r["seed"] for r in here}),
                  **({"rest_args": args.rest_args} if args.rest_args else {}),
                  metrics="SC: 1 rollout per skill, MI: 20, each 3 times per model, 10 x 10 cells; a seed's "
                          "value: the mean of its 3; over seeds: mean and 95% percentile-bootstrap interval; "
                          "rest_improvement_probability: share of seed pairs in which ReST's value is higher; "
                          "curves: the same at every evaluation of training",
                  train_seconds_total=sum(r["train_seconds"] for r in here),
                  aggregates=aggregate(here), curves=curves(here), **extra)
    kept = previous if (previous.get("total_timesteps"), previous.get("rest_args")) == (
        args.total_timesteps, args.rest_args or None) else {}
    report.update({key: kept[key] for key in KEPT if key in kept and key not in report})
    report["runs"] = sorted(runs, key=lambda r: (r["total_timesteps"], r["seed"], r["maze"], ALGOS.index(r["algo"])
                                                 if r["algo"] in ALGOS else 0))
    return report


# ----------------------------------------------------------------------------- aggregation
def over_seeds(runs):
    """SC and MI of runs of one setting: each seed's mean over its 3 evaluations (per_seed), their mean and 95%
    bootstrap interval over seeds."""
    cells = {}
    for metric in METRICS:
        seeds = {str(run["seed"]): float(np.mean(run[f"{metric}_repeats"])) for run in runs}
        cells[metric] = dict(interval(list(seeds.values())), per_seed=seeds)
    return cells


def per_maze_algo(runs, value=lambda run: run):
    """{maze: {algo: [value(run), ...]}} in the runs' order."""
    table = {}
    for run in runs:
        table.setdefault(run["maze"], {}).setdefault(run["algo"], []).append(value(run))
    return table


def aggregate(runs):
    """Per maze and algorithm, SC and MI over seeds (over_seeds); and per maze ReST's probability of improvement
    over each other algorithm."""
    table = {maze: {algo: over_seeds(here) for algo, here in per_algo.items()}
             for maze, per_algo in per_maze_algo(runs).items()}
    for per_algo in table.values():
        for algo, cells in per_algo.items():
            for metric in METRICS:
                if "rest" in per_algo and algo != "rest":
                    cells[metric]["rest_improvement_probability"] = probability_of_improvement(
                        list(per_algo["rest"][metric]["per_seed"].values()), list(cells[metric]["per_seed"].values()))
    return table


def read_history(directory):
    """Every evaluation of a run's training (eval_history.jsonl): env steps and the SC and MI repeats."""
    with open(os.path.join(directory, "eval_history.jsonl")) as f:
        return [{key: line[key] for key in ("env_steps", "state_coverage_repeats", "mutual_information_repeats")}
                for line in map(json.loads, f)]


def curves(runs):
    """SC and MI against env steps: per maze and algorithm, the steps of every evaluation and at each the mean
    and 95% bootstrap interval over the seeds (each seed's value the mean of its evaluation's repeats)."""
    table = per_maze_algo(runs, lambda run: run["history"])
    for per_algo in table.values():
        for algo, histories in per_algo.items():
            steps = sorted(set.intersection(*({line["env_steps"] for line in h} for h in histories)))
            per_algo[algo] = dict(env_steps=steps, **{metric: [interval([
                np.mean(next(line for line in h if line["env_steps"] == step)[f"{metric}_repeats"])
                for h in histories]) for step in steps] for metric in METRICS})
    return table


# ----------------------------------------------------------------------------- tables (studies/tables.py prints them)
def maze_order(table):
    """The mazes of an aggregates table in the paper's order, any other after them by name."""
    return [m for m in MAZE_ORDER if m in table] + sorted(set(table) - set(MAZE_ORDER))


def metric_table(table, columns, metric, labels=LABELS):
    """Rows algorithms (`labels`' keys, in order), one column per key of `columns` (each a dict algorithm -> its
    aggregate cell), each cell mean [95% interval] over seeds, the best mean of a column in bold."""
    algos = [a for a in labels if any(a in table[c] for c in columns)]
    best = {c: max((table[c][a][metric]["mean"] for a in table[c]), default=None) for c in columns}
    most = max(len(table[c][a][metric]["per_seed"]) for c in columns for a in table[c])

    def text(c, a):
        stats = table[c][a][metric]
        return cell(stats, 2, stats["mean"] == best[c]) + fewer_seeds(len(stats["per_seed"]), most)

    rows = [[labels[a]] + [text(c, a) if a in table[c] else "" for c in columns] for a in algos]
    return markdown([METRICS[metric]] + list(columns), rows)


def navigation_table(report, metric):
    """One metric of Figure 4: rows algorithms, columns mazes, each cell mean [95% interval] over seeds."""
    return metric_table(report["aggregates"], maze_order(report["aggregates"]), metric)


def improvement_table(report):
    """P(ReST > it) in SC and in MI, per maze and algorithm: 1 = ReST higher in every seed pair, 0.5 = a coin toss."""
    table = report["aggregates"]
    mazes = maze_order(table)
    algos = [a for a in LABELS if a != "rest" and any(a in table[m] and "rest" in table[m] for m in mazes)]
    rows = [[LABELS[a]] + [" / ".join(f"{table[m][a][metric]['rest_improvement_probability']:.2f}"
                                      for metric in METRICS) if a in table[m] and "rest" in table[m] else ""
                           for m in mazes] for a in algos]
    return markdown(["P(ReST > it), SC / MI"] + mazes, rows)


def networks_table(report):
    """Section 4.1's shared against independent networks: per maze, P(X-i > X) in SC and in MI, the share of seed pairs
    in which the algorithm with a network per skill has the higher value, for DIAYN and DADS."""
    table = report["aggregates"]
    mazes = maze_order(table)

    def text(m, shared):
        pair = [table[m].get(a) for a in (f"{shared}-i", shared)]
        if None in pair:
            return ""
        seeds = {metric: [list(c[metric]["per_seed"].values()) for c in pair] for metric in METRICS}
        return " / ".join(f"{probability_of_improvement(*seeds[metric]):.2f}" for metric in METRICS)
    rows = [[f"{LABELS[a + '-i']} against {LABELS[a]}"] + [text(m, a) for m in mazes] for a in ("diayn", "dads")]
    return markdown(["P(one network per skill > one for all), SC / MI"] + mazes, rows)


def millions(steps):
    return f"{steps / 1e6:g}M"


def on_seeds(aggregates, m, a, metric, seeds):
    """`aggregates`' cell of maze m and algorithm a over `seeds` alone; None where it misses one of them."""
    per_seed = aggregates.get(m, {}).get(a, {}).get(metric, {}).get("per_seed", {})
    return {metric: interval([per_seed[s] for s in seeds])} if set(seeds) <= set(per_seed) else None


def budget_table(report, other, metric):
    """One metric at two budgets: per maze of `report`, a column of `other`'s runs and one of `report`'s, each cell
    mean [95% interval] over the seeds of `report`'s cell alone (so both columns are of the same seeds); a cell
    missing one of those seeds is left empty."""
    table, columns = report["aggregates"], {}
    budgets = sorted([(other["total_timesteps"], other["aggregates"]), (report["total_timesteps"], table)],
                     key=lambda budget: budget[0])
    for m in maze_order(table):
        for steps, aggregates in budgets:
            found = {a: on_seeds(aggregates, m, a, metric, table[m][a][metric]["per_seed"]) for a in table[m]}
            columns[f"{m}, {millions(steps)}"] = {a: c for a, c in found.items() if c is not None}
    return metric_table(columns, columns, metric)


def rnd_table(report, other, metric):
    """ReST with the authors' RND (report: the study with --rest-args "$AUTHORS_RND") beside ReST and DIAYN with
    rest.py's own (other: the navigation study), per maze, every cell over the seeds of report's ReST cell alone; a
    cell of `other` missing one of those seeds is left empty."""
    columns = {}
    for m in maze_order(report["aggregates"]):
        ours = report["aggregates"][m]["rest"]
        found = {a: on_seeds(other["aggregates"], m, a, metric, ours[metric]["per_seed"]) for a in ("rest", "diayn")}
        columns[m] = {"authors": ours, **{a: c for a, c in found.items() if c is not None}}
    return metric_table(columns, columns, metric, {"authors": "ReST, the authors' RND", "rest": "ReST, ours",
                                                   "diayn": "DIAYN"})


def printed_tables(report, improvement=False, other=None, other_path=None, networks=False):
    """What `studies/tables.py navigation` prints: the SC and MI tables (beside `other`'s budget, read from
    other_path, where given) under a line of the budget and seeds, the improvement table, or the networks table."""
    if improvement:
        return improvement_table(report)
    if networks:
        return networks_table(report)
    seeds = sorted({run["seed"] for run in report["runs"] if run["total_timesteps"] == report["total_timesteps"]})
    if other is None:
        head = f"{report['total_timesteps']:,} env steps, seeds {seeds}"
        tables = [navigation_table(report, metric) for metric in METRICS]
    elif report.get("rest_args") == AUTHORS_RND:  # the authors' RND beside ours
        head = f"{report['total_timesteps']:,} env steps, seeds {seeds}; ours: {other_path}"
        tables = [rnd_table(report, other, metric) for metric in METRICS]
    else:
        head = (f"{millions(other['total_timesteps'])} ({other_path}) and {millions(report['total_timesteps'])} "
                f"env steps, seeds {seeds}")
        tables = [budget_table(report, other, metric) for metric in METRICS]
    return "\n\n".join([head, *tables])


# ----------------------------------------------------------------------------- converged skills
def converged_trajectories(directory, rollouts=20):
    """`rollouts` episodes of every skill of a run's converged model, per skill a list of (T+1, 2) positions: the
    rollouts of its first evaluation (whose first rollout per skill gave state_coverage_repeats[0])."""
    return [[path[:, :2] for path in skill] for skill in runner.evaluation_rollouts(directory, rollouts)]


# ----------------------------------------------------------------------------- figures
def maze_rows(table, draw):
    """A figure of one row per maze of `table`, SC left and MI right: draw(ax, maze, metric, label) draws a panel."""
    fig, axes = plt.subplots(len(table), 2, figsize=(9, 2.6 * len(table)), squeeze=False, layout="constrained")
    for row, maze in zip(axes, table):
        for ax, (metric, label) in zip(row, METRICS.items()):
            draw(ax, maze, metric, label)
            ax.set(ylabel=label, title=f"{maze}: {label}")
    return fig, axes


def plot_metrics(table, algos, path):
    """Figure 4's right columns: one row per maze, SC and MI bars per algorithm (the mean over seeds), error
    bars its 95% bootstrap interval, each seed's value as a dot."""
    def draw(ax, maze, metric, label):
        present = [a for a in algos if a in table[maze]]
        cells, x = [table[maze][a][metric] for a in present], np.arange(len(present))
        errors = np.array([[c["mean"] - c["ci95"][0], c["ci95"][1] - c["mean"]] for c in cells]).T
        ax.bar(x, [c["mean"] for c in cells], yerr=errors, capsize=3,
               color=[f"C{list(ALGOS).index(a)}" for a in present])
        for k, c in enumerate(cells):
            ax.plot(np.full(len(c["per_seed"]), k), list(c["per_seed"].values()), "k.", markersize=4)
        ax.set_xticks(x, [LABELS[a] for a in present], rotation=30, ha="right", fontsize=8)
        ax.set_ylim(0, 1 if metric == "state_coverage" else np.log(rest.Args.num_skills))
    save(maze_rows(table, draw)[0], path)


def plot_curves(table, algos, path):
    """SC and MI against env steps, one row per maze: the mean over seeds, shaded its 95% bootstrap interval."""
    def draw(ax, maze, metric, label):
        for algo in (a for a in algos if a in table[maze]):
            steps, points = np.array(table[maze][algo]["env_steps"]) / 1e6, table[maze][algo][metric]
            band(ax, steps, points, f"C{list(ALGOS).index(algo)}", LABELS[algo])
        ax.set(xlabel="env steps (millions)")
    fig, axes = maze_rows(table, draw)
    axes[0][1].legend(fontsize=7, loc="lower right")
    save(fig, path)


def plot_maze_skills(maze, algos, seed, results, path):
    """Figure 4's left columns for one maze (a Maze): every algorithm's converged skills, 20 rollouts each."""
    fig, axes = plt.subplots(1, len(algos), figsize=(3 * len(algos), 3.4), squeeze=False, layout="constrained")
    for ax, algo in zip(axes[0], algos):
        result = results[algo]
        mazes.plot_skills(maze, converged_trajectories(result["run_dir"]), ax=ax,
                          title=f"{LABELS[algo]}\nSC {result['state_coverage_repeats'][0]:.2f}  "
                                f"MI {result['mutual_information_repeats'][0]:.2f}")
    fig.suptitle(f"{maze.name}, seed {seed}: 10 skills x 20 rollouts", fontsize=10)
    save(fig, path)


def right_room_share(counts):
    """Share of DoorMaze's right-room cells (x > 0.5) that a [bins, bins] (x, y) count grid visits."""
    bins = counts.shape[0]
    return float((counts[bins // 2:] > 0).mean())


def position_counts(trajectories, bins):
    cells = mazes.cells_of(np.concatenate([path for skill in trajectories for path in skill]), bins)
    counts = np.zeros((bins, bins), np.int64)
    np.add.at(counts, (cells[:, 0], cells[:, 1]), 1)
    return counts


def exploration_degradation(seeds, path, name="navigation", kept=None):
    """Figure 1 on DoorMaze: (a) where DIAYN's skills went during training, (b) DIAYN's converged skills,
    (c) ReST's converged skills, with the share of the right room each visits, on rest.py's 50 x 50
    training-visitation grid and on the 10 x 10 metric grid, for `seeds` (their run folders are here).
    `kept`: the shares recorded before; their other seeds stay, and the means are over all. The figure draws
    the lowest seed; where a kept seed is lower (its folders gone), the figure is left as it is."""
    fine, grids = rest.VISITATION_BINS, dict(cells_50=rest.VISITATION_BINS, cells_10=mazes.DEFAULT_BINS)
    shares = {key: {seed: share for seed, share in (kept or {}).get(key, {}).items() if not seed.startswith("mean")}
              for key in ("diayn_training", "diayn_converged", "rest_converged")}
    drawn = {}
    for seed in seeds:
        visitation = np.load(os.path.join(run_dir("DoorMaze", "diayn", seed, name), "training_visitation.npy"))
        total = visitation.sum(0)  # summed into each grid's cells
        shares["diayn_training"][str(seed)] = {grid: right_room_share(total.reshape(
            bins, fine // bins, bins, fine // bins).sum((1, 3))) for grid, bins in grids.items()}
        for algo in ("diayn", "rest"):
            trajectories = converged_trajectories(run_dir("DoorMaze", algo, seed, name))
            shares[f"{algo}_converged"][str(seed)] = {grid: right_room_share(position_counts(trajectories, bins))
                                                      for grid, bins in grids.items()}
            drawn.setdefault(algo, trajectories)
        drawn.setdefault("visitation", visitation)
    measured = sorted(int(seed) for seed in shares["rest_converged"])
    for key in shares:
        shares[key] = {str(s): shares[key][str(s)] for s in measured}
        for grid in grids:
            shares[key][f"mean_{grid}"] = float(np.mean([shares[key][str(s)][grid] for s in measured]))
    if measured[0] < seeds[0]:
        return shares

    first = str(seeds[0])
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 4.1), layout="constrained")
    visitation = drawn["visitation"]  # [skill, x cell, y cell]
    colours = np.array([to_rgb(f"C{i % 10}") for i in range(len(visitation))])
    total = visitation.sum(0)
    image = np.ones((fine, fine, 4))
    image[..., :3] = colours[visitation.argmax(0)]  # each cell in the colour of the skill that went there most
    image[..., 3] = np.where(total > 0, 0.3 + 0.7 * np.log1p(total) / np.log1p(total.max()), 0.0)
    axes[0].imshow(image.transpose(1, 0, 2), origin="lower", extent=(0, 1, 0, 1), interpolation="nearest")
    panels = [("(a) DIAYN during training", [], "diayn_training"), ("(b) DIAYN converged", drawn["diayn"],
              "diayn_converged"), ("(c) ReST converged", drawn["rest"], "rest_converged")]
    for ax, (title, trajectories, key) in zip(axes, panels):
        share = shares[key][first]
        mazes.plot_skills("DoorMaze", trajectories, ax=ax, title=f"{title}\nright room: {share['cells_50']:.0%} of "
                                                                 f"50x50 cells, {share['cells_10']:.0%} of 10x10")
        ax.title.set_fontsize(9)
    fig.suptitle(f"DoorMaze, seed {first}: (a) every training step, each cell in its most frequent skill's colour; "
                 "(b), (c) 10 skills x 20 rollouts", fontsize=9)
    save(fig, path)
    return shares


# ----------------------------------------------------------------------------- main
def main(args):
    start = time.time()
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", args.name):  # a file and a folder name, never a path
        runner.refuse(f"navigation.py: error: --name {args.name!r} must be a plain name (letters, digits, '.', '_', "
                      "'-'), for results/<name>.json and runs/<name>/")
    try:
        loaded = [(path, mazes.load_maze(path)) for path in args.maze_files]
    except ValueError as error:
        runner.refuse(f"navigation.py: error: --maze-files {error}")
    files = {maze.name: (path, maze) for path, maze in loaded}
    if len(files) < len(loaded) or set(files) & set(args.mazes):  # a maze's name is its runs' folder
        runner.refuse(f"navigation.py: error: --maze-files: two mazes share a name (of {', '.join(args.maze_files)})")
    layouts = {**{name: mazes.MAZES[name] for name in args.mazes}, **{name: maze for name, (_, maze) in files.items()}}
    # seed after seed: a study stopped early has every maze and algorithm at its first seeds
    jobs = [job(maze, algo, seed, args, files[maze][0] if maze in files else None)
            for seed in args.seeds for maze in layouts for algo in args.algos]
    print(f"{len(jobs)} runs of {args.total_timesteps:,} env steps, {runner.where(args)}", flush=True)
    navigation, prefix = study(args), "" if args.name == "navigation" else f"{args.name}_"
    with runner.holding(navigation.results):
        runs, failed = runner.run(navigation, jobs, args)
        report = dict(workers=args.workers, failed=failed,
                      reused=[dict(maze=r["maze"], algo=r["algo"], seed=r["seed"]) for r in runs if r["reused"]])
        table = aggregate(runs)
        if table:
            plot_metrics(table, args.algos, f"results/{args.name}.png")
            plot_curves(curves(runs), args.algos, f"results/{args.name}_curves.png")
        for maze in table:
            finished = {r["algo"]: r for r in runs if r["maze"] == maze and r["seed"] == args.seeds[0]
                        and os.path.isfile(os.path.join(r["run_dir"], "checkpoint.pt"))}  # a fresh clone has none
            if finished:
                plot_maze_skills(layouts[maze], [a for a in args.algos if a in finished], args.seeds[0], finished,
                                 f"results/{prefix}{maze}.png")
        done = {(r["maze"], r["algo"], r["seed"]) for r in runs}
        seeds = [s for s in args.seeds if all(("DoorMaze", algo, s) in done and os.path.isfile(os.path.join(
            run_dir("DoorMaze", algo, s, args.name), "training_visitation.npy")) for algo in ("diayn", "rest"))]
        if seeds and not args.rest_args:  # Figure 1: the runs of rest.py's own settings
            previous = runner.read_results(navigation.results)
            kept = previous.get("exploration_degradation") if previous.get("total_timesteps") == \
                args.total_timesteps else None
            report["exploration_degradation"] = exploration_degradation(
                seeds, f"results/{prefix}exploration_degradation.png", args.name, kept=kept)
        report = runner.finish(navigation, jobs, runs, **report, wall_seconds=time.time() - start)

    if report["aggregates"]:
        print("\n" + printed_tables(report))
    if "exploration_degradation" in report:
        shares = report["exploration_degradation"]  # drawn now, or kept from the file where the folders are gone
        drawn = [int(seed) for seed in shares["rest_converged"] if not seed.startswith("mean")]
        print(f"\nDoorMaze right room (x > 0.5) visited, mean over seeds {drawn}, 50x50 / 10x10 cells: " + ", ".join(
            f"{key.replace('_', ' ')} {shares[key]['mean_cells_50']:.2f} / {shares[key]['mean_cells_10']:.2f}"
            for key in shares))
    print(f"\nwall time {report['wall_seconds']:.0f}s for {len(jobs)} runs ({sum(r['reused'] for r in runs)} reused, "
          f"{runner.where(args)}); the runs' training times sum to {report['train_seconds_total']:.0f}s")
    print(f"wrote {navigation.results}, results/{args.name}.png, results/{args.name}_curves.png and the skill figures")
    runner.exit_if_failed(failed)


if __name__ == "__main__":
    main(runner.cli(Args))
