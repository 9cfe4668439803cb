"""Sensitivity to the settings, with equal care for the baseline: ReST's alpha (Eq. 7's temperature) x the RND
target's frequency, and DIAYN's discriminator learning rate x its steps per update, each a 3 x 3 grid around the
algorithm's own maze defaults (rest.PRESETS["maze"]: alpha 1, frequency 3; the discriminator is fitted as ReST's
RND predictors are, at learning rate 3e-3 for 10 full-batch steps per update), on DoorMaze and 9RoomMaze, 3 seeds.

    python studies/sensitivity.py                      # both grids: 2 mazes x 18 cells x 3 seeds, 108 runs
    python studies/sensitivity.py --skip-existing      # go on with a killed study (the results file is enough)
    python studies/sensitivity.py --grids rest --alpha 0.1 1 10 --mazes DoorMaze

The claim it tests: ReST's state coverage is above DIAYN's best setting across most of ReST's grid, not only at the
defaults: per maze, the share of ReST's cells whose mean SC is above the mean SC of DIAYN's best cell, and the share
above the upper end of that cell's 95% interval. Each run is the navigation study's command with the cell's two flags,
in runs/sensitivity/<maze>/<algo>/<cell>/<seed>. In ./results: sensitivity.json (every run as it finishes; per cell
the per-seed values, mean and 95% bootstrap interval; per maze the claim's shares) and sensitivity.png (heat maps of
every cell's mean: rows mazes, columns ReST SC, ReST MI, DIAYN SC, DIAYN MI).
"""

import os
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import rest  # noqa: E402
import runs  # noqa: E402
from studies import navigation  # noqa: E402
from studies.navigation import METRICS  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import plt, save  # noqa: E402
from studies.plumbing.stats import cell, fewer_seeds, markdown  # noqa: E402

# Each grid's two settings, rows then columns, by rest.py's names; the grid runs the algorithm of that name.
GRIDS = {"rest": ("alpha", "rnd_frequency"), "diayn": ("model_learning_rate", "model_steps")}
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
def cells(args):
    """Every cell of the study: (maze, grid, (row value, column value)), each grid's row after row."""
    return [(maze, grid, (row, column)) for maze in args.mazes for grid in args.grids
            for row in getattr(args, GRIDS[grid][0]) for column in getattr(args, GRIDS[grid][1])]


def spec_of(entry):
    """(maze, grid, row value, column value, seed): what a run is, as the study's jobs name it."""
    row, column = GRIDS[entry["algo"]]
    return entry["maze"], entry["algo"], entry[row], entry[column], entry["seed"]


def job(maze, grid, row_value, column_value, seed, args):
    row, column = GRIDS[grid]
    cell_name = f"{row}_{row_value}__{column}_{column_value}"  # the values exactly: a reused folder is of this cell
    directory = os.path.join("runs", "sensitivity", maze, grid, cell_name, str(seed))
    spec = dict(maze=maze, algo=grid, **{row: row_value, column: column_value}, seed=seed)
    flags = [flag for name, value in zip(GRIDS[grid], (row_value, column_value))
             for flag in ("--" + name.replace("_", "-"), str(value))]
    return runner.Job(f"{maze} {navigation.LABELS[grid]} {row} {row_value:g}, {column} {column_value:g} seed {seed}",
                      spec, dict(spec, total_timesteps=args.total_timesteps), directory,
                      navigation.maze_command(f"{maze}-v0", grid, seed, args.total_timesteps, directory, *flags))


def entry_of(job, finished):
    """A finished run's line in RESULTS: the cell, its SC and MI repeats, its training code id, its training time."""
    result = runner.evaluation(job.run_dir)
    return dict(job.key, env_steps=result["env_steps"], state_coverage_repeats=result["state_coverage_repeats"],
                mutual_information_repeats=result["mutual_information_repeats"],
                training_code=finished["training_code"],
                train_seconds=runs.training_seconds(job.run_dir), run_dir=job.run_dir)


def study(args):
    return runner.Study("sensitivity", RESULTS, entry_of, partial(report_of, args=args),
                        lambda e: f"SC {np.mean(e['state_coverage_repeats']):.2f} "
                                  f"MI {np.mean(e['mutual_information_repeats']):.2f}")


# ----------------------------------------------------------------------------- aggregation
def aggregate(runs, args):
    """Per maze and grid, the cells of this study (its values and seeds, at its budget) that have runs: the two
    values, and SC and MI over seeds (navigation.over_seeds)."""
    table = {}
    for maze, grid, values in cells(args):
        here = [r for r in runs if spec_of(r)[:4] == (maze, grid, *values) and r["seed"] in args.seeds
                and r["total_timesteps"] == args.total_timesteps]
        if here:
            table.setdefault(maze, {}).setdefault(grid, []).append(
                dict(zip(GRIDS[grid], values), **navigation.over_seeds(here)))
    return table


def claim(per_grid):
    """The claim on one maze's cells ({"rest": [...], "diayn": [...]} as aggregate gives them): DIAYN's best cell
    by mean SC, and the share of ReST's cells whose mean SC is above that cell's mean, and above its interval's
    upper end."""
    best = max(per_grid["diayn"], key=lambda c: c["state_coverage"]["mean"])
    ours = np.array([c["state_coverage"]["mean"] for c in per_grid["rest"]])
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


# ----------------------------------------------------------------------------- tables (studies/tables.py prints them)
def sensitivity_tables(report):
    """Per maze and grid, its 3 x 3 cells as a table (rows the grid's first setting, columns its second), each cell
    SC and MI with their intervals over seeds, the default setting's cell in bold; per maze the claim: how many of
    ReST's cells have a mean SC above DIAYN's best cell's mean and above its interval's upper end."""
    most = max(len(c["state_coverage"]["per_seed"]) for per_grid in report["cells"].values()
               for grid_cells in per_grid.values() for c in grid_cells)
    parts = []
    for maze, per_grid in report["cells"].items():
        for grid, grid_cells in per_grid.items():
            spec = report["grids"][grid]
            row, column = spec["rows"], spec["columns"]
            found = {(c[row], c[column]): c for c in grid_cells}

            def text(c, default):
                numbers = "; ".join(cell(c[metric], 2) for metric in METRICS)
                return (f"**{numbers}**" if default else numbers) + fewer_seeds(len(c["state_coverage"]["per_seed"]),
                                                                                most)

            default = rest.PRESETS["maze"][row], rest.PRESETS["maze"][column]
            rows = [[f"{row} {r:g}"] + [text(found[r, k], (r, k) == default) if (r, k) in found else ""
                                        for k in spec["column_values"]] for r in spec["row_values"]]
            header = [f"{maze}, {navigation.LABELS[grid]}: SC; MI (nats)"] + [f"{column} {k:g}"
                                                                              for k in spec["column_values"]]
            parts.append(markdown(header, rows))
        if maze in report["claim"]:
            reading = report["claim"][maze]
            best, count, sc = reading["diayn_best"], reading["rest_cells"], reading["diayn_best"]["state_coverage"]
            where = ", ".join(f"{name} {best[name]:g}" for name in GRIDS["diayn"])
            parts.append(f"{maze}: DIAYN's best cell ({where}) has SC {sc['mean']:.2f} [{sc['ci95'][0]:.2f}, "
                         f"{sc['ci95'][1]:.2f}]; ReST's cells above its mean: "
                         f"{round(reading['share_above_mean'] * count)} of {count}, above its upper end: "
                         f"{round(reading['share_above_upper'] * count)} of {count}.")
    return "\n\n".join(parts)


def printed_tables(report):
    """What `studies/tables.py sensitivity` prints: a line of the budget and seeds, then sensitivity_tables."""
    seeds = sorted({int(seed) for per_grid in report["cells"].values() for grid_cells in per_grid.values()
                    for c in grid_cells for seed in c["state_coverage"]["per_seed"]})  # those the cells are of
    return f"{report['total_timesteps']:,} env steps, seeds {seeds}; bold: rest.py's maze default\n\n" + \
        sensitivity_tables(report)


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
            for c in table.get(maze, {}).get(grid, []):
                means[row_values.index(c[row]), column_values.index(c[column])] = c[metric]["mean"]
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
    save(fig, path)


# ----------------------------------------------------------------------------- main
def main(args):
    for maze, grid, values in cells(args):  # a value out of range: rest.py's one-line error, now
        rest.resolve_args(rest.Args(env_id=f"{maze}-v0", algo=grid, total_timesteps=args.total_timesteps,
                                    **dict(zip(GRIDS[grid], values))))
    start = time.time()
    # seed after seed: a study stopped early has every cell at its first seeds
    jobs = [job(maze, grid, *values, seed, args) for seed in args.seeds for maze, grid, values in cells(args)]
    print(f"{len(jobs)} runs of {args.total_timesteps:,} env steps, {runner.where(args)}", flush=True)
    runs, report = runner.conduct(study(args), jobs, args, lambda runs: dict(wall_seconds=time.time() - start))
    if report["cells"]:
        plot_heat_maps(report["cells"], args, "results/sensitivity.png")
        print("\n" + printed_tables(report))
    for maze, reading in report["claim"].items():
        above, above_upper = (round(reading[key] * reading["rest_cells"])
                              for key in ("share_above_mean", "share_above_upper"))
        print(f"{maze}: the claim (ReST's SC above DIAYN's best setting across most of ReST's grid) " + (
            "holds, beyond DIAYN's interval" if above_upper > reading["rest_cells"] / 2 else
            "holds on the means only, not beyond DIAYN's interval" if above > reading["rest_cells"] / 2 else
            "does not hold"))
    print(f"\nwall time {report['wall_seconds']:.0f}s for {len(jobs)} runs ({sum(r['reused'] for r in runs)} reused, "
          f"{runner.where(args)}); wrote {RESULTS}" + (", results/sensitivity.png" if report["cells"] else ""))
    runner.exit_if_failed(report["failed"])


if __name__ == "__main__":
    main(runner.cli(Args))
