"""The README's and docs' result tables, in Markdown, from the studies' results files alone (no run folders): what
a fresh clone prints is what the docs show.

    python studies/tables.py navigation                       # Figure 4: SC and MI with 95% intervals over seeds
    python studies/tables.py navigation --improvement         # ReST's probability of improvement, per maze
    python studies/tables.py navigation --file results/navigation_10M.json
    python studies/tables.py navigation --file results/navigation_10M.json --against results/navigation.json
                                                              # both budgets side by side, on the same seeds
    python studies/tables.py locomotion                       # Figure 6: x coverage and mean max |x| per robot,
                                                              # a table per budget and rest.py flags in the file
    python studies/tables.py halfcheetah                      # the HalfCheetah tests: every arm beside its controls
    python studies/tables.py sensitivity                      # ReST's and DIAYN's 3 x 3 grids per maze, and the claim

A cell is the mean over seeds with its 95% percentile-bootstrap interval (studies/plumbing/stats.py); bold marks the
highest mean of a column; a cell of fewer seeds than the most in its table says how many it has.
"""

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import tyro

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import rest  # noqa: E402
from studies.halfcheetah import TESTS  # noqa: E402
from studies.navigation import LABELS  # noqa: E402
from studies.plumbing.stats import interval  # noqa: E402

MAZE_ORDER = ("DoorMaze", "CenterMaze", "4RoomMaze", "9RoomMaze")
METRICS = {"state_coverage": ("SC", 2), "mutual_information": ("MI (nats)", 2)}


@dataclass
class Args:
    study: tyro.conf.Positional[Literal["navigation", "locomotion", "halfcheetah", "sensitivity"]]
    """which results file's table: navigation, locomotion, halfcheetah or sensitivity (results/<study>.json)"""
    file: Optional[str] = None
    """another results file of the same study (e.g. results/navigation_10M.json)"""
    improvement: bool = False
    """navigation: ReST's probability of improvement over each algorithm (share of seed pairs it wins) instead"""
    against: Optional[str] = None
    """navigation: a results file of another budget (e.g. results/navigation.json), shown beside --file's on --file's
    seeds"""


def cell(stats, digits, best):
    low, high = stats["ci95"]
    mean = f"{stats['mean']:.{digits}f}"
    return f"{f'**{mean}**' if best else mean} [{low:.{digits}f}, {high:.{digits}f}]"


def fewer_seeds(seeds, most):
    """What a cell of fewer seeds than its table's most (a study under way) adds: how many it has."""
    return f" ({seeds} seed{'s' * (seeds > 1)})" if seeds < most else ""


def markdown(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def maze_order(table):
    """The mazes of an aggregates table in the paper's order, any other after them by name."""
    return [m for m in MAZE_ORDER if m in table] + sorted(set(table) - set(MAZE_ORDER))


def metric_table(table, columns, metric):
    """Rows algorithms, one column per key of `columns` (each a dict algorithm -> its aggregate cell), each cell
    mean [95% interval] over seeds, the best mean of a column in bold."""
    algos = [a for a in LABELS if any(a in table[c] for c in columns)]
    name, digits = METRICS[metric]
    best = {c: max((table[c][a][metric]["mean"] for a in table[c]), default=None) for c in columns}
    most = max(len(table[c][a][metric]["per_seed"]) for c in columns for a in table[c])

    def text(c, a):  # a cell of fewer seeds than the table's most (a study under way) says how many it has
        stats = table[c][a][metric]
        return cell(stats, digits, stats["mean"] == best[c]) + fewer_seeds(len(stats["per_seed"]), most)

    rows = [[LABELS[a]] + [text(c, a) if a in table[c] else "" for c in columns] for a in algos]
    return markdown([name] + list(columns), rows)


def navigation_table(report, metric):
    """One metric of Figure 4: rows algorithms, columns mazes, each cell mean [95% interval] over seeds."""
    table = report["aggregates"]
    return metric_table(table, maze_order(table), metric)


def improvement_table(report):
    """P(ReST > it) in SC and in MI, per maze and algorithm: 1 = ReST higher in every seed pair, 0.5 = a coin toss."""
    table = report["aggregates"]
    mazes = maze_order(table)
    algos = [a for a in LABELS if a != "rest" and any(a in table[m] and "rest" in table[m] for m in mazes)]
    rows = [[LABELS[a]] + [" / ".join(f"{table[m][a][metric]['rest_improvement_probability']:.2f}"
                                      for metric in METRICS) if a in table[m] and "rest" in table[m] else ""
                           for m in mazes] for a in algos]
    return markdown(["P(ReST > it), SC / MI"] + mazes, rows)


def millions(steps):
    return f"{steps / 1e6:g}M"


def budget_table(report, other, metric):
    """One metric at two budgets: per maze of `report`, a column of `other`'s runs and one of `report`'s, each cell
    mean [95% interval] over the seeds of `report`'s cell alone (so both columns are of the same seeds); a cell
    missing one of those seeds is left empty."""
    table = report["aggregates"]
    budgets = sorted([(other["total_timesteps"], other["aggregates"]), (report["total_timesteps"], table)],
                     key=lambda budget: budget[0])

    def same_seeds(m, a, aggregates):  # `aggregates`' cell of maze m, algorithm a, on `table`'s seeds of it
        seeds = table[m][a][metric]["per_seed"]
        per_seed = aggregates.get(m, {}).get(a, {}).get(metric, {}).get("per_seed", {})
        return {metric: interval([per_seed[s] for s in seeds])} if set(seeds) <= set(per_seed) else None

    columns = {}
    for m in maze_order(table):
        for steps, aggregates in budgets:
            found = {a: same_seeds(m, a, aggregates) for a in table[m]}
            columns[f"{m}, {millions(steps)}"] = {a: c for a, c in found.items() if c is not None}
    return metric_table(columns, columns, metric)


def locomotion_table(summary):
    """Per robot and algorithm of one setting's summary: x coverage (1 m cells), and x-y coverage where a robot has
    a y, and mean max |x|, with intervals; forward/backward/in place."""
    planar = not any("xy_coverage" in c for per_algo in summary.values() for c in per_algo.values())
    rows = []
    for env_id, per_algo in summary.items():
        best = {metric: max(c[metric]["mean"] for c in per_algo.values() if metric in c)
                for metric in ("x_coverage", "xy_coverage") if any(metric in c for c in per_algo.values())}
        for algo, c in per_algo.items():
            xy = [] if planar else [cell(c["xy_coverage"], 1, c["xy_coverage"]["mean"] == best["xy_coverage"])
                                    if "xy_coverage" in c else "-"]
            rows.append([env_id, LABELS[algo], cell(c["x_coverage"], 1, c["x_coverage"]["mean"] == best["x_coverage"]),
                         *xy, cell(c["mean_max_abs_x"], 2, False),
                         f"{c['forward']} / {c['backward']} / {c['in_place']}", str(len(c["x_coverage"]["per_seed"]))])
    return markdown(["robot", "algorithm", "x coverage (cells)", *([] if planar else ["x-y coverage (cells)"]),
                     "mean max \\|x\\| (m)", "forward / backward / in place", "seeds"], rows)


def locomotion_tables(report):
    """One table per setting of the file (budget and rest.py flags), rest.py's MuJoCo defaults first, each under a
    line naming its setting; a file without `summaries` has one table, of its `summary`."""
    if "summaries" not in report:
        return locomotion_table(report["summary"])
    tables = []
    for setting in report["summaries"]:
        flags = f", rest.py {setting['rest_args']}" if setting["rest_args"] else ""
        tables.append(f"{setting['total_timesteps']:,} env steps{flags}\n\n{locomotion_table(setting['summary'])}")
    return "\n\n".join(tables)


def halfcheetah_table(report):
    """Per test of the HalfCheetah study, each arm (what it changes) and, below it, the controls it is read against:
    the locomotion study's runs of the same seeds on the unchanged robot."""
    def numbers(c):
        return [cell(c["x_coverage"], 1, False), cell(c["mean_max_abs_x"], 2, False),
                f"{c['forward']} / {c['backward']} / {c['in_place']}", ", ".join(map(str, c["seeds"]))]

    rows = []
    for test, entry in report["summary"].items():
        for arm, c in entry["arms"].items():
            env_id, algo, flags, steps = TESTS[test][0][arm]
            budget = "" if steps == 1_000_000 else f", {steps / 1e6:g}M env steps"
            rows.append([test, " ".join([LABELS[algo], *flags]) + budget, env_id, *numbers(c)])
        for algo, c in entry["controls"].items():
            rows.append([test, f"control: {LABELS[algo]}", entry["control_env"], *numbers(c)])
    return markdown(["test", "arm", "robot", "x coverage (cells)", "mean max \\|x\\| (m)",
                     "forward / backward / in place", "seeds"], rows)


def sensitivity_tables(report):
    """Per maze and grid of the sensitivity study, its 3 x 3 cells as a table (rows the grid's first setting, columns
    its second), each cell SC and MI with their intervals over seeds, the default setting's cell in bold; per maze the
    claim: how many of ReST's cells have a mean SC above DIAYN's best cell's mean and above its interval's upper end."""
    most = max(len(c["state_coverage"]["per_seed"]) for per_grid in report["cells"].values()
               for grid_cells in per_grid.values() for c in grid_cells)
    parts = []
    for maze, per_grid in report["cells"].items():
        for grid, grid_cells in per_grid.items():
            spec = report["grids"][grid]
            row, column = spec["rows"], spec["columns"]
            found = {(c[row], c[column]): c for c in grid_cells}

            def text(c, default):
                numbers = "; ".join(cell(c[metric], 2, False) for metric in METRICS)
                seeds = len(c["state_coverage"]["per_seed"])
                return (f"**{numbers}**" if default else numbers) + fewer_seeds(seeds, most)

            rows = [[f"{row} {r:g}"] + [text(found[r, k], (r, k) == (rest.PRESETS["maze"][row],
                                                                                  rest.PRESETS["maze"][column]))
                                        if (r, k) in found else "" for k in spec["column_values"]]
                    for r in spec["row_values"]]
            header = [f"{maze}, {LABELS[grid]}: SC; MI (nats)"] + [f"{column} {k:g}" for k in spec["column_values"]]
            parts.append(markdown(header, rows))
        if maze in report["claim"]:
            reading = report["claim"][maze]
            best, count = reading["diayn_best"], reading["rest_cells"]
            sc = best["state_coverage"]
            where = ", ".join(f"{name} {best[name]:g}" for name in (report["grids"]["diayn"]["rows"],
                                                                     report["grids"]["diayn"]["columns"]))
            parts.append(f"{maze}: DIAYN's best cell ({where}) has SC {sc['mean']:.2f} [{sc['ci95'][0]:.2f}, "
                         f"{sc['ci95'][1]:.2f}]; ReST's cells above its mean: "
                         f"{round(reading['share_above_mean'] * count)} of {count}, above its upper end: "
                         f"{round(reading['share_above_upper'] * count)} of {count}.")
    return "\n\n".join(parts)


def read(path, flag):
    """A results file's report, or one line naming the bad file and exit status 2."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as error:
        print(f"tables.py: error: {flag} {path!r}: {error}", file=sys.stderr)
        sys.exit(2)


def main(args):
    report = read(args.file or f"results/{args.study}.json", "--file")
    if args.study == "locomotion":
        print(locomotion_tables(report))
    elif args.study == "halfcheetah":
        print(halfcheetah_table(report))
    elif args.study == "sensitivity":
        seeds = sorted({int(seed) for per_grid in report["cells"].values() for grid_cells in per_grid.values()
                        for c in grid_cells for seed in c["state_coverage"]["per_seed"]})  # those the cells are of
        print(f"{report['total_timesteps']:,} env steps, seeds {seeds}; bold: rest.py's maze default\n")
        print(sensitivity_tables(report))
    elif args.improvement:
        print(improvement_table(report))
    else:
        seeds = sorted({run["seed"] for run in report["runs"] if run["total_timesteps"] == report["total_timesteps"]})
        if args.against:
            other = read(args.against, "--against")
            print(f"{millions(other['total_timesteps'])} ({args.against}) and {millions(report['total_timesteps'])} "
                  f"env steps, seeds {seeds}\n")
            sc, mi = (budget_table(report, other, metric) for metric in METRICS)
        else:
            print(f"{report['total_timesteps']:,} env steps, seeds {seeds}\n")
            sc, mi = (navigation_table(report, metric) for metric in METRICS)
        print(sc + "\n\n" + mi)


if __name__ == "__main__":
    main(tyro.cli(Args))
