"""The locomotion study (Section 4.2, Figures 5 and 6): ReST, DIAYN and DADS on MuJoCo robots, robots x
algorithms x seeds at one env-step budget, each run being `rest.py` in its own process.

    python studies/locomotion.py                                   # 3 robots x rest/diayn/dads x seeds 1-3
    python studies/locomotion.py --env-ids Ant-v5 --algos rest diayn --total-timesteps 500000
    python studies/locomotion.py --skip-existing                   # go on with a killed study
    python studies/locomotion.py --ray-address auto                # each run as a task on a Ray cluster

Runs go to runs/locomotion/<env>/<algo>/<seed> (log in stdout.log). Writes, in ./results:
    locomotion.json                every run's eval.json numbers, and per robot and algorithm the mean and 95%
                                   bootstrap interval over seeds of x_coverage (xy_coverage) and the mean max |x|
    figure6.png                    x against time of every skill (x-y robots: y against x), rows robots, columns
                                   algorithms, seed 1 (else the first of --seeds; figure6_<robots>.png for robots
                                   besides the three; none of --rest-args runs, which train in folders of their own,
                                   unless shipped)
    checkpoints/<env>__<algo>/     seed 1's run for evaluation only (networks and normalisers, no
                                   optimiser state): `python rest.py --eval results/checkpoints/Hopper-v4__rest`
"""

import os
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import code_paths  # noqa: E402,F401  (before numpy and torch: their kernels fixed, as in rest.py)

import numpy as np

import rest  # noqa: E402
import runs  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import plt, save  # noqa: E402
from studies.plumbing.stats import cell, interval, markdown  # noqa: E402

ALGOS = tuple(name for name in rest.ALGORITHMS if name != "ppo")


@dataclass
class Args(runner.Options):
    env_ids: tuple[str, ...] = ("Hopper-v4", "HalfCheetah-v4", "Walker2d-v4")
    """MuJoCo locomotion ids rest.py accepts (also Ant-v5, Swimmer-v4, ...: any env taking
    exclude_current_positions_from_observation)"""
    algos: tuple[Literal[ALGOS], ...] = ("rest", "diayn", "dads")
    """algorithms, each a row of rest.py's ALGORITHMS (ReST independent networks, DIAYN / DADS shared)"""
    seeds: tuple[int, ...] = (1, 2, 3)
    total_timesteps: int = rest.PRESETS["mujoco"]["total_timesteps"]
    """environment steps of every run, every algorithm alike (rest.py's MuJoCo default)"""
    rest_args: str = ""
    """further rest.py flags for every run, as one string: --rest-args="--num-skills 4 --alpha 1" """
    ship_checkpoints: bool = False
    """write seed 1's runs to results/checkpoints also at other settings than rest.py's MuJoCo defaults (which
    always do)"""


RESULTS = os.path.join("results", "locomotion.json")
SHIPPED = 1  # the seed whose runs go to results/checkpoints (finetune.py, figure5.py and notebook 03 load them)
METRICS = ("env_steps", "x_coverage", "forward", "backward", "in_place", "max_abs_x", "final_x", "episodic_return")


def run_dir(env_id, algo, seed, rest_args=""):
    """A run's folder: runs/locomotion/<env>/<algo>/<seed> (runner.run_dir: --rest-args' runs in other folders)."""
    return runner.run_dir("locomotion", env_id, algo, seed, rest_args)


def figure_path(args):
    """results/figure6.png for the paper's three robots; another set of robots (Ant-v5) gets its own figure,
    results/figure6_<robots>.png, and leaves the paper's alone."""
    if set(args.env_ids) <= set(Args.env_ids):
        return "results/figure6.png"
    return f"results/figure6_{'_'.join(e.split('-')[0].lower() for e in args.env_ids)}.png"


def ships(args):
    """Whether seed 1's runs go to results/checkpoints (which Figure 6 and notebook 03 load): at rest.py's
    MuJoCo defaults, or when --ship-checkpoints asks for it, so a quick study at other settings never replaces them."""
    return args.ship_checkpoints or (args.total_timesteps == rest.PRESETS["mujoco"]["total_timesteps"]
                                     and not args.rest_args)


def job(env_id, algo, seed, args):
    """One run: robot, algorithm, seed; the same run also has this budget and these further rest.py flags."""
    directory, spec = run_dir(env_id, algo, seed, args.rest_args), dict(env_id=env_id, algo=algo, seed=seed)
    return runner.Job(f"{env_id} {algo} {seed}", spec,
                      dict(spec, total_timesteps=args.total_timesteps, rest_args=args.rest_args), directory,
                      [str(runner.ROOT / "rest.py"), "--env-id", env_id, "--algo", algo, "--seed", str(seed),
                       "--total-timesteps", str(args.total_timesteps), "--runs-dir", os.path.dirname(directory),
                       "--run-name", os.path.basename(directory), *runner.flags_of(args.rest_args)])


def checkpoint_dir(env_id, algo):
    return os.path.join("results", "checkpoints", f"{env_id}__{algo}")


def shipped_matches(entry):
    """Whether results/checkpoints holds this run (its eval.json has the entry's numbers): seed 1's entry is
    reused only with its checkpoint, which Figure 6 and the notebooks load."""
    shipped = runner.evaluation(checkpoint_dir(entry["env_id"], entry["algo"]))
    return shipped is not None and all(shipped.get(metric) == entry[metric] for metric in METRICS)


def study(args):
    def entry_of(job, finished):
        """A run's line in RESULTS: what ran (budget, flags, its training code id, seconds) and its evaluation. The
        seed-1 run of the default study also goes to results/checkpoints, for evaluation."""
        result = runner.evaluation(job.run_dir)
        if job.spec["seed"] == SHIPPED and ships(args):
            runs.copy_for_evaluation(job.run_dir, checkpoint_dir(job.spec["env_id"], job.spec["algo"]))
        return dict(job.key, **finished,
                    **{key: result[key] for key in METRICS + (("xy_coverage",) if "xy_coverage" in result else ())})

    def status(result):
        return (f"x coverage {result['x_coverage']}, max |x| {np.mean(result['max_abs_x']):.2f} m mean, "
                f"{max(result['max_abs_x']):.2f} m best")

    return runner.Study("locomotion", RESULTS, entry_of, partial(report_of, args=args), status,
                        reusable=lambda job, entry: entry["seed"] != SHIPPED or not ships(args)
                        or shipped_matches(entry))


def key(entry):
    """What makes two entries the same run: robot, algorithm, seed, budget and the further rest.py flags."""
    return entry["env_id"], entry["algo"], entry["seed"], entry["total_timesteps"], entry["rest_args"]


def report_of(runs, previous, args, **extra):
    """RESULTS: every run; `summary`, this study's settings (budget and --rest-args) summarised; `summaries`, every
    setting the file holds, each summarised over its own runs, rest.py's MuJoCo defaults first."""
    runs = sorted(runs, key=lambda e: (e["seed"], e["env_id"], list(rest.ALGORITHMS).index(e["algo"])))
    default = (rest.PRESETS["mujoco"]["total_timesteps"], "")
    settings = sorted({key(e)[3:] for e in runs}, key=lambda setting: (setting != default, setting))
    summaries = [dict(total_timesteps=steps, rest_args=flags,
                      summary=summarise([e for e in runs if key(e)[3:] == (steps, flags)]))
                 for steps, flags in settings]
    return dict(metrics="x_coverage: distinct 1 m cells of floor(x) over 3 evaluation rollouts of every skill "
                        "(xy_coverage: of (floor(x), floor(y))); forward / backward / in place: a skill's mean "
                        "final x > 0.5 m, < -0.5 m, between; intervals: 95% percentile bootstrap over seeds",
                summary=summarise([e for e in runs if key(e)[3:] == (args.total_timesteps, args.rest_args)]),
                summaries=summaries, **extra, runs=runs)


def trajectories(directory):
    """The 3 rollouts per skill of rest.py's evaluation, again: per skill a list of (T+1, positions) arrays, x first."""
    run = rest.load_run(directory)
    return [[r[:, :max(run[2].positions, 1)] for r in skill] for skill in runner.evaluation_rollouts(run, 3)]


def summary_cell(runs):
    """x_coverage and the mean max |x| of one robot and algorithm over seeds (per-seed values, mean, 95% interval),
    the forward / backward / in-place counts summed (studies/halfcheetah.py's cells too)."""
    return dict(seeds=[r["seed"] for r in runs], x_coverage=interval([r["x_coverage"] for r in runs]),
                mean_max_abs_x=interval([float(np.mean(r["max_abs_x"])) for r in runs]),
                **{key: int(sum(r[key] for r in runs)) for key in ("forward", "backward", "in_place")})


def summarise(runs):
    """Per robot and algorithm: x_coverage (and xy_coverage), the mean max |x| and the mean gym return, each as
    per-seed values with the mean and its 95% bootstrap interval; the forward / backward / in-place counts summed."""
    table = {}
    for env_id in dict.fromkeys(r["env_id"] for r in runs):
        for algo in rest.ALGORITHMS:
            here = [r for r in runs if r["env_id"] == env_id and r["algo"] == algo]
            if not here:
                continue
            table.setdefault(env_id, {})[algo] = dict(
                summary_cell(here), best_max_abs_x=interval([np.max(r["max_abs_x"]) for r in here]),
                mean_return=interval([np.mean(r["episodic_return"]) for r in here]),
                **({"xy_coverage": interval([r["xy_coverage"] for r in here])}
                   if all("xy_coverage" in r for r in here) else {}))
    return table


# ----------------------------------------------------------------------------- tables (studies/tables.py prints them)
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
            rows.append([env_id, rest.ALGORITHMS[algo].label,
                         cell(c["x_coverage"], 1, c["x_coverage"]["mean"] == best["x_coverage"]), *xy,
                         cell(c["mean_max_abs_x"], 2), f"{c['forward']} / {c['backward']} / {c['in_place']}",
                         str(len(c["x_coverage"]["per_seed"]))])
    return markdown(["robot", "algorithm", "x coverage (cells)", *([] if planar else ["x-y coverage (cells)"]),
                     "mean max \\|x\\| (m)", "forward / backward / in place", "seeds"], rows)


def locomotion_tables(report):
    """One table per setting of the file (budget and rest.py flags), rest.py's MuJoCo defaults first, each under a
    line naming its setting; a file without `summaries` has one table, of its `summary`."""
    if "summaries" not in report:
        return locomotion_table(report["summary"])
    return "\n\n".join(f"{setting['total_timesteps']:,} env steps"
                       + (f", rest.py {setting['rest_args']}" if setting["rest_args"] else "")
                       + f"\n\n{locomotion_table(setting['summary'])}" for setting in report["summaries"])


def plot_figure6(paths, env_ids, algos, seed, path):
    """Rows: robots; columns: algorithms; x against time (x-y robots: y against x), one colour per skill."""
    fig, axes = plt.subplots(len(env_ids), len(algos), figsize=(4.2 * len(algos), 3.0 * len(env_ids)),
                             squeeze=False)
    for row, env_id in enumerate(env_ids):
        for col, algo in enumerate(algos):
            ax = axes[row][col]
            if (env_id, algo) not in paths:
                ax.set_axis_off()
                continue
            for skill, rollouts in enumerate(paths[env_id, algo]):
                for r in rollouts:
                    ax.plot(*(r.T if r.shape[1] > 1 else (r[:, 0],)), color=f"C{skill % 10}", lw=0.8)
            planar = paths[env_id, algo][0][0].shape[1] == 1
            ax.set(xlabel="time step" if planar else "x (m)", ylabel="x (m)" if planar else "y (m)",
                   title=f"{env_id}: {rest.ALGORITHMS[algo].label}")
    fig.suptitle(f"Figure 6: every skill's position, 3 evaluation rollouts each (seed {seed})")
    fig.tight_layout()
    save(fig, path, dpi=90)


def main(args):
    for env_id in args.env_ids:
        rest.resolve_args(rest.Args(env_id=env_id))  # an unknown id: rest.py's one-line error, now
        if rest.env_family(env_id) != "mujoco":
            runner.refuse(f"locomotion.py: error: --env-ids must be MuJoCo locomotion ids, got {env_id!r}")
    start, first = time.time(), SHIPPED if SHIPPED in args.seeds else args.seeds[0]
    # seed after seed: a study stopped early has every robot and algorithm at its first seeds
    jobs = [job(env_id, algo, seed, args) for seed in args.seeds for env_id in args.env_ids for algo in args.algos]
    print(f"{len(jobs)} runs of {args.total_timesteps:,} env steps, {runner.where(args)}", flush=True)

    def figure6(runs):  # Figure 6's runs, while the study holds the results file
        shipped = ships(args) and first == SHIPPED
        folders = {(r["env_id"], r["algo"]): checkpoint_dir(r["env_id"], r["algo"]) if shipped else
                   run_dir(r["env_id"], r["algo"], first) for r in runs
                   if r["seed"] == first and (shipped or not args.rest_args)}
        folders = {pair: f for pair, f in folders.items() if os.path.isfile(os.path.join(f, "checkpoint.pt"))}
        if folders:
            plot_figure6({pair: trajectories(f) for pair, f in folders.items()}, args.env_ids, args.algos, first,
                         figure_path(args))
        return dict(wall_seconds=time.time() - start)
    runs, report = runner.conduct(study(args), jobs, args, figure6)
    print("\n" + locomotion_table(report["summary"]))
    print(f"{len(runs)} runs ({sum(r['reused'] for r in runs)} reused) in {report['wall_seconds'] / 60:.1f} min, "
          f"{runner.where(args)}; wrote results/locomotion.json, {figure_path(args)}"
          + (", results/checkpoints/" if ships(args) else ""))
    runner.exit_if_failed(report["failed"])


if __name__ == "__main__":
    main(runner.cli(Args))
