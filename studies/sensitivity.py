"""Sensitivity to the settings, with equal care for the baseline: ReST's alpha (Eq. 7's temperature) x the RND
target's frequency, and DIAYN's discriminator learning rate x its steps per update, each a 3 x 3 grid around the
algorithm's own maze defaults (rest.PRESETS["maze"]: alpha 1, frequency 3; the discriminator is fitted as ReST's
RND predictors are, at learning rate 3e-3 for 10 full-batch steps per update), on DoorMaze and 9RoomMaze, 3 seeds.

    python studies/sensitivity.py                      # both grids: 2 mazes x 18 cells x 3 seeds, 108 runs
    python studies/sensitivity.py --skip-existing      # go on with a killed study (the results file is enough)
    python studies/sensitivity.py --grids rest --alpha 0.1 1 10 --mazes DoorMaze

The claim it tests: ReST's state coverage is above DIAYN's best setting across most of ReST's grid, not only at the
defaults. It prints, per maze, the share of ReST's cells whose mean SC is above the mean SC of DIAYN's best cell,
and the share above the upper end of that cell's 95% interval.

Each run is `rest.py` in its own process, the navigation study's command with the cell's two flags (the same
budget, evaluation and metrics as the navigation study; DIAYN with one shared network), in
runs/sensitivity/<maze>/<algo>/<cell>/<seed> with its log in stdout.log there. In ./results:
    sensitivity.json  every run, written as it finishes (maze, algorithm, its two values, seed, SC and MI of its 3
                      evaluations, env steps, rest.py's blob id); per cell of this study the per-seed values (each
                      the mean of the 3), their mean and 95% bootstrap interval over seeds; per maze the claim's shares
    sensitivity.png   heat maps of every cell's mean: rows mazes, columns ReST SC, ReST MI, DIAYN SC, DIAYN MI
"""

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
import tyro

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import rest  # noqa: E402
import runs  # noqa: E402
from studies import navigation  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.stats import interval  # noqa: E402

# Each grid's two settings, rows then columns, by rest.py's names; the grid runs the algorithm of that name.
GRIDS = {"rest": ("alpha", "rnd_frequency"), "diayn": ("model_learning_rate", "model_steps")}
METRICS = {"state_coverage": "SC", "mutual_information": "MI (nats)"}
RESULTS = os.path.join("results", "sensitivity.json")


@dataclass
class Args(runner.Options):
    mazes: tuple[navigation.MazeName, ...] = ("DoorMaze", "9RoomMaze")
    """mazes to run"""
    grids: tuple[Literal["rest", "diayn"], ...] = ("rest", "diayn")
    """grids to run: rest (ReST, --alpha x --rnd-frequency), diayn (DIAYN, --model-learning-rate x --model-steps)"""
    alpha: tuple[float, ...] = (0.3, 1.0, 3.0)
    """ReST's rows: rest.py's --alpha, the temperature of Eq. 7's soft minimum (its maze default 1)"""
    rnd_frequency: tuple[float, ...] = (1.0, 3.0, 10.0)
    """ReST's columns: rest.py's --rnd-frequency, the scale of the RND target's input weights (its maze default 3)"""
    model_learning_rate: tuple[float, ...] = (1e-3, 3e-3, 1e-2)
    """DIAYN's rows: rest.py's --model-learning-rate, the discriminator's Adam learning rate (its maze default 3e-3)"""
    model_steps: tuple[int, ...] = (3, 10, 30)
    """DIAYN's columns: rest.py's --model-steps, the discriminator's steps per update (its maze default 10)"""
    seeds: tuple[int, ...] = (1, 2, 3)
    """seeds of every cell"""
    total_timesteps: int = rest.PRESETS["maze"]["total_timesteps"]
    """environment steps of every run, both algorithms alike (rest.py's maze default)"""


# ----------------------------------------------------------------------------- the study's runs
def cells(grid, args):
    """The grid's (row value, column value) pairs, row after row."""
    rows, columns = (getattr(args, name) for name in GRIDS[grid])
    return [(row, column) for row in rows for column in columns]


def spec_of(entry):
    """(maze, grid, row value, column value, seed): what a run is, as the study's jobs name it."""
    row, column = GRIDS[entry["algo"]]
    return entry["maze"], entry["algo"], entry[row], entry[column], entry["seed"]


def job(maze, grid, row_value, column_value, seed, args):
    row, column = GRIDS[grid]
    cell = f"{row}_{row_value}__{column}_{column_value}"  # the values exactly: a reused folder is of this cell
    directory = os.path.join("runs", "sensitivity", maze, grid, cell, str(seed))
    spec = dict(maze=maze, algo=grid, **{row: row_value, column: column_value}, seed=seed)
    flags = [flag for name, value in zip(GRIDS[grid], (row_value, column_value))
             for flag in ("--" + name.replace("_", "-"), str(value))]
    return runner.Job(f"{maze} {setting(grid, row_value, column_value)} seed {seed}", spec,
                      dict(spec, total_timesteps=args.total_timesteps), directory,
                      navigation.maze_command(f"{maze}-v0", grid, seed, args.total_timesteps, directory, *flags))


def entry_of(job, finished):
    """A finished run's line in RESULTS: the cell, its SC and MI repeats, rest.py's blob id, its training time."""
    result = navigation.read_eval(job.run_dir)
    return dict(job.key, env_steps=result["env_steps"], state_coverage_repeats=result["state_coverage_repeats"],
                mutual_information_repeats=result["mutual_information_repeats"], rest_py=finished["rest_py"],
                train_seconds=runs.training_seconds(job.run_dir), run_dir=job.run_dir)


def study(args):
    return runner.Study("sensitivity", RESULTS, entry_of, partial(report_of, args=args),
                        lambda e: f"SC {np.mean(e['state_coverage_repeats']):.2f} "
                                  f"MI {np.mean(e['mutual_information_repeats']):.2f}")


def setting(grid, row_value, column_value, label=True):
    row, column = GRIDS[grid]
    return f"{navigation.LABELS[grid] + ' ' if label else ''}{row} {row_value:g}, {column} {column_value:g}"


# ----------------------------------------------------------------------------- aggregation
def aggregate(runs, args):
    """Per maze and grid, the cells of this study (its values and seeds, at its budget) that have runs: the two
    values, and SC and MI as each seed's mean over its 3 evaluations (per_seed), their mean and 95% bootstrap
    interval over the seeds."""
    table = {}
    for maze in args.mazes:
        for grid in args.grids:
            row, column = GRIDS[grid]
            for values in cells(grid, args):
                here = [r for r in runs if spec_of(r)[:4] == (maze, grid, *values) and r["seed"] in args.seeds
                        and r["total_timesteps"] == args.total_timesteps]
                if not here:
                    continue
                cell = {row: values[0], column: values[1]}
                for metric in METRICS:
                    seeds = {str(r["seed"]): float(np.mean(r[f"{metric}_repeats"])) for r in here}
                    cell[metric] = dict(interval(list(seeds.values())), per_seed=seeds)
                table.setdefault(maze, {}).setdefault(grid, []).append(cell)
    return table


def claim(per_grid):
    """The claim on one maze's cells ({"rest": [...], "diayn": [...]} as aggregate gives them): DIAYN's best cell
    by mean SC, and the share of ReST's cells whose mean SC is above that cell's mean, and above its interval's
    upper end."""
    best = max(per_grid["diayn"], key=lambda cell: cell["state_coverage"]["mean"])
    ours = np.array([cell["state_coverage"]["mean"] for cell in per_grid["rest"]])
    return dict(diayn_best=best, rest_cells=len(ours),
                share_above_mean=float(np.mean(ours > best["state_coverage"]["mean"])),
                share_above_upper=float(np.mean(ours > best["state_coverage"]["ci95"][1])))


def report_of(runs, previous, args, **extra):
    """RESULTS: every run, this study's cells and, where a maze has both grids, the claim."""
    runs = sorted(runs, key=lambda e: (e["seed"], e["maze"], list(GRIDS).index(e["algo"]), spec_of(e)[2:4]))
    table = aggregate(runs, args)
    return dict(total_timesteps=args.total_timesteps, seeds=list(args.seeds),
                grids={grid: dict(rows=GRIDS[grid][0], row_values=list(getattr(args, GRIDS[grid][0])),
                                  columns=GRIDS[grid][1], column_values=list(getattr(args, GRIDS[grid][1])))
                       for grid in args.grids},
                metrics="SC: 1 rollout per skill, MI: 20, each 3 times per model, 10 x 10 cells; a seed's value: "
                        "the mean of its 3; per cell: mean and 95% percentile-bootstrap interval over seeds; "
                        "claim: share of ReST's cells whose mean SC is above DIAYN's best cell's mean SC "
                        "(share_above_mean) and above that cell's interval's upper end (share_above_upper)",
                cells=table, claim={maze: claim(per_grid) for maze, per_grid in table.items()
                                    if {"rest", "diayn"} <= per_grid.keys()},
                **extra, runs=runs)


# ----------------------------------------------------------------------------- figure
def plot_heat_maps(table, args, path):
    """Rows: mazes; columns: each grid's SC and MI; every cell's mean over seeds as colour and number, on one scale
    per metric (SC 0 to 1, MI 0 to log N) so that the algorithms' panels compare; rest.py's default outlined."""
    columns = [(grid, metric) for grid in args.grids for metric in METRICS]
    fig, axes = plt.subplots(len(args.mazes), len(columns), figsize=(3.3 * len(columns), 3.0 * len(args.mazes)),
                             squeeze=False, layout="constrained")
    for row_axes, maze in zip(axes, args.mazes):
        for ax, (grid, metric) in zip(row_axes, columns):
            row, column = GRIDS[grid]
            row_values, column_values = getattr(args, row), getattr(args, column)
            means = np.full((len(row_values), len(column_values)), np.nan)
            for cell in table.get(maze, {}).get(grid, []):
                means[row_values.index(cell[row]), column_values.index(cell[column])] = cell[metric]["mean"]
            top = 1.0 if metric == "state_coverage" else np.log(rest.Args.num_skills)
            ax.imshow(means, vmin=0, vmax=top, cmap="viridis", origin="lower", aspect="auto")
            for (i, j), value in np.ndenumerate(means):
                if np.isfinite(value):
                    ax.text(j, i, f"{value:.2f}", ha="center", va="center", fontsize=8,
                            color="white" if value < top / 2 else "black")
            defaults = rest.PRESETS["maze"][row], rest.PRESETS["maze"][column]
            if defaults[0] in row_values and defaults[1] in column_values:
                corner = column_values.index(defaults[1]) - 0.5, row_values.index(defaults[0]) - 0.5
                ax.add_patch(plt.Rectangle(corner, 1, 1, fill=False, edgecolor="red", lw=1.5, clip_on=False))
            ax.set_xticks(range(len(column_values)), [f"{v:g}" for v in column_values])
            ax.set_yticks(range(len(row_values)), [f"{v:g}" for v in row_values])
            ax.set(xlabel=column, ylabel=row, title=f"{maze}: {navigation.LABELS[grid]} {METRICS[metric]}")
    fig.suptitle(f"mean over seeds {list(args.seeds)}, {args.total_timesteps:,} env steps; red: rest.py's default",
                 fontsize=9)
    fig.savefig(path, dpi=100)
    plt.close(fig)


# ----------------------------------------------------------------------------- main
def main(args):
    for maze in args.mazes:  # a value out of range: rest.py's one-line error, now
        for grid in args.grids:
            for values in cells(grid, args):
                rest.resolve_args(rest.Args(env_id=f"{maze}-v0", algo=grid, total_timesteps=args.total_timesteps,
                                            **dict(zip(GRIDS[grid], values))))
    start = time.time()
    # seed after seed: a study stopped early has every cell at its first seeds
    jobs = [job(maze, grid, *values, seed, args) for seed in args.seeds for maze in args.mazes for grid in args.grids
            for values in cells(grid, args)]
    print(f"{len(jobs)} runs of {args.total_timesteps:,} env steps, {runner.where(args)}", flush=True)
    sensitivity = study(args)
    with runner.holding(RESULTS):
        runs, failed = runner.run(sensitivity, jobs, args)
        report = runner.finish(sensitivity, jobs, runs, wall_seconds=time.time() - start, failed=failed)
    table = report["cells"]
    if table:
        plot_heat_maps(table, args, "results/sensitivity.png")

    print(f"\n{'maze':<12}{'setting':<48}{'SC [95% interval]':>23}{'MI (nats) [95% interval]':>27}{'seeds':>6}")
    for maze, per_grid in table.items():
        for grid, grid_cells in per_grid.items():
            for cell in grid_cells:
                sc, mi = cell["state_coverage"], cell["mutual_information"]
                print(f"{maze:<12}{setting(grid, *(cell[name] for name in GRIDS[grid])):<48}"
                      f"{sc['mean']:>8.3f} [{sc['ci95'][0]:.3f}, {sc['ci95'][1]:.3f}]"
                      f"{mi['mean']:>12.3f} [{mi['ci95'][0]:.3f}, {mi['ci95'][1]:.3f}]{len(sc['per_seed']):>6}")
    print("\nThe claim: ReST's SC is above DIAYN's best setting across most of ReST's grid.")
    for maze, reading in report["claim"].items():
        best, count = reading["diayn_best"], reading["rest_cells"]
        sc = best["state_coverage"]
        above, above_upper = (round(reading[key] * count) for key in ("share_above_mean", "share_above_upper"))
        verdict = ("holds, beyond DIAYN's interval" if above_upper > count / 2 else
                   "holds on the means only, not beyond DIAYN's interval" if above > count / 2 else "does not hold")
        where = setting("diayn", *(best[name] for name in GRIDS["diayn"]), label=False)
        print(f"{maze}: DIAYN's best cell ({where}) has SC {sc['mean']:.3f} [{sc['ci95'][0]:.3f}, "
              f"{sc['ci95'][1]:.3f}]; ReST's cells above its mean: {above} of {count} "
              f"({reading['share_above_mean']:.0%}), above its upper end: {above_upper} of {count} "
              f"({reading['share_above_upper']:.0%}); the claim {verdict}")
    versions = report["rest_py_versions"]
    if len(versions) > 1:
        print(f"warning: the runs were started with {len(versions)} versions of rest.py (git blob ids, "
              f"None: not recorded): {versions}", file=sys.stderr)
    reused = sum(run["reused"] for run in runs)
    print(f"\nwall time {report['wall_seconds']:.0f}s for {len(jobs)} runs ({reused} reused, {runner.where(args)}); "
          "wrote results/sensitivity.json" + (", results/sensitivity.png" if table else ""))
    runner.exit_if_failed(failed)


if __name__ == "__main__":
    main(tyro.cli(Args))
