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
                                   algorithms, the first seed (figure6_<robots>.png for robots besides the three)
    checkpoints/<env>__<algo>/     the first seed's run for evaluation only (networks and normalisers, no
                                   optimiser state): `python rest.py --eval results/checkpoints/Hopper-v4__rest`
"""

import json
import os
import shlex
import shutil
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
import torch
import tyro

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import rest  # noqa: E402
from runs import write_atomically  # noqa: E402
from studies import cluster  # noqa: E402
from studies.runner import (finished_and_failed, print_failure, reporting, rest_version,  # noqa: E402
                            run_jobs, start_or_resume, train)
from studies.stats import interval  # noqa: E402


@dataclass
class Args:
    env_ids: tuple[str, ...] = ("Hopper-v4", "HalfCheetah-v4", "Walker2d-v4")
    """MuJoCo locomotion ids rest.py accepts (also Ant-v5, Swimmer-v4, ...: any env taking
    exclude_current_positions_from_observation)"""
    algos: tuple[Literal["rest", "diayn", "dads"], ...] = ("rest", "diayn", "dads")
    """algorithms, each with rest.py's default networks (ReST independent, DIAYN / DADS shared)"""
    seeds: tuple[int, ...] = (1, 2, 3)
    total_timesteps: int = rest.PRESETS["mujoco"]["total_timesteps"]
    """environment steps of every run, every algorithm alike (rest.py's MuJoCo default)"""
    workers: int = 2
    """runs at once, one process per core"""
    skip_existing: bool = False
    """reuse runs that finished (their rest.py exited 0 after this budget); a run a stopped study left unfinished
    goes on from its last checkpoint; others start afresh"""
    rest_args: str = ""
    """further rest.py flags for every run, as one string: --rest-args="--num-skills 4 --alpha 1" """
    ship_checkpoints: bool = False
    """write the first seed's runs to results/checkpoints also at other settings than rest.py's MuJoCo defaults
    (which always do)"""
    ray_address: Optional[str] = None
    """run every run as a task on this Ray cluster (its head's host:port, or auto) instead of --workers
    local processes; the run folders, results and figures are those of a local study (docs/cluster.md)"""
    ray_node_ip: Optional[str] = None
    """this machine's address in the Ray cluster, where Ray cannot tell it (several interfaces, loopback)"""
    ray_cpus_per_run: int = 1
    """CPUs each run's Ray task asks for (and its torch threads); a run with --cuda in --rest-args asks for a GPU"""


RESULTS = os.path.join("results", "locomotion.json")
METRICS = ("env_steps", "x_coverage", "forward", "backward", "in_place", "max_abs_x", "final_x", "episodic_return")
results_lock = threading.Lock()  # the runs finishing in parallel threads each add their entry to RESULTS


def run_dir(env_id, algo, seed):
    return os.path.join("runs", "locomotion", env_id, algo, str(seed))


def saved_entries():
    """The runs recorded in results/locomotion.json so far (each written as soon as it finished)."""
    if not os.path.isfile(RESULTS):
        return []
    with open(RESULTS) as f:
        return json.load(f)["runs"]


def key(entry):
    """What makes two entries the same run: robot, algorithm, seed, budget and the further rest.py flags."""
    return entry["env_id"], entry["algo"], entry["seed"], entry["total_timesteps"], entry["rest_args"]


def figure_path(args):
    """results/figure6.png for the paper's three robots; another set of robots (Ant-v5) gets its own figure,
    results/figure6_<robots>.png, and leaves the paper's alone."""
    if set(args.env_ids) <= set(Args.env_ids):
        return "results/figure6.png"
    return f"results/figure6_{'_'.join(e.split('-')[0].lower() for e in args.env_ids)}.png"


def ships(args):
    """Whether the first seed's runs go to results/checkpoints (which Figure 6 and notebook 03 load): at rest.py's
    MuJoCo defaults, or when --ship-checkpoints asks for it, so a quick study at other settings never replaces them."""
    return args.ship_checkpoints or (args.total_timesteps == rest.PRESETS["mujoco"]["total_timesteps"]
                                     and not args.rest_args)


def finished_run(spec, args):
    """With --skip-existing, a run that finished with this budget and these flags: (its entry in RESULTS, False),
    the first seed's only where its checkpoint is in results/checkpoints; or (its entry from its run folder's
    finished.json and eval.json, True); else (None, False)."""
    if not args.skip_existing:
        return None, False
    for entry in saved_entries():
        if key(entry) == (*spec, args.total_timesteps, args.rest_args) and (
                spec[2] != args.seeds[0] or not ships(args) or shipped_matches(entry)):
            return entry, False
    path = os.path.join(run_dir(*spec), "finished.json")
    if not os.path.isfile(path):
        return None, False
    with open(path) as f:
        finished = json.load(f)
    if (finished["total_timesteps"], finished["rest_args"]) != (args.total_timesteps, args.rest_args):
        return None, False
    with open(os.path.join(run_dir(*spec), "eval.json")) as f:
        return entry_of(spec, json.load(f), finished), True


def shipped_matches(entry):
    """Whether results/checkpoints holds this run (its eval.json has the entry's numbers): the first seed's entry is
    reused only with its checkpoint, which Figure 6 and the notebooks load."""
    path = os.path.join(checkpoint_dir(entry["env_id"], entry["algo"]), "eval.json")
    if not os.path.isfile(path):
        return False
    with open(path) as f:
        shipped = json.load(f)
    return all(shipped.get(metric) == entry[metric] for metric in METRICS)


def entry_of(spec, result, finished):
    """A run's line in RESULTS: what ran (budget, flags, rest.py's blob id, seconds) and its evaluation."""
    return dict(env_id=spec[0], algo=spec[1], seed=spec[2], **finished,
                **{key: result[key] for key in METRICS + (("xy_coverage",) if "xy_coverage" in result else ())})


def record(entry, args, in_folder):
    """Add a finished run to RESULTS at once (a killed study keeps it), its summary recomputed. in_folder: the run
    is in its run folder (trained now, or found finished there); then the first seed's run of the default study
    also goes to results/checkpoints for evaluation."""
    spec = (entry["env_id"], entry["algo"], entry["seed"])
    if in_folder and entry["seed"] == args.seeds[0] and ships(args):
        export_for_evaluation(run_dir(*spec), checkpoint_dir(*spec[:2]))
    with results_lock:
        write_report([e for e in saved_entries() if key(e) != key(entry)] + [entry], args)


def checkpoint_dir(env_id, algo):
    return os.path.join("results", "checkpoints", f"{env_id}__{algo}")


def write_report(runs, args, **extra):
    """RESULTS: every run; `summary`, this study's settings (budget and --rest-args) summarised; `summaries`, every
    setting the file holds, each summarised over its own runs, rest.py's MuJoCo defaults first."""
    runs = sorted(runs, key=lambda e: (e["seed"], e["env_id"], ("rest", "diayn", "dads").index(e["algo"])))
    default = (rest.PRESETS["mujoco"]["total_timesteps"], "")
    settings = sorted({key(e)[3:] for e in runs}, key=lambda setting: (setting != default, setting))
    summaries = [dict(total_timesteps=steps, rest_args=flags,
                      summary=summarise([e for e in runs if key(e)[3:] == (steps, flags)]))
                 for steps, flags in settings]
    report = dict(command=" ".join(["python", "studies/locomotion.py", *sys.argv[1:]]),
                  rest_py_versions=sorted({e["rest_py"] for e in runs}),
                  metrics="x_coverage: distinct 1 m cells of floor(x) over 3 evaluation rollouts of every skill "
                          "(xy_coverage: of (floor(x), floor(y))); forward / backward / in place: a skill's mean "
                          "final x > 0.5 m, < -0.5 m, between; intervals: 95% percentile bootstrap over seeds",
                  summary=summarise([e for e in runs if key(e)[3:] == (args.total_timesteps, args.rest_args)]),
                  summaries=summaries, **extra, runs=runs)
    os.makedirs("results", exist_ok=True)
    text = json.dumps(report, indent=1).encode()
    write_atomically(RESULTS, lambda f: f.write(text))
    return report


def start_afresh(spec, args):
    """Empty the run's folder (runner.start_or_resume, never resuming); return the rest.py command that trains and
    evaluates the run (a Ray task's)."""
    return start_or_resume(command_of(spec, args), run_dir(*spec), False)


def command_of(spec, args):
    """The rest.py command that trains and evaluates the run in its folder."""
    env_id, algo, seed = spec
    directory = run_dir(*spec)
    return [sys.executable, str(ROOT / "rest.py"), "--env-id", env_id, "--algo", algo, "--seed", str(seed),
            "--total-timesteps", str(args.total_timesteps), "--runs-dir", os.path.dirname(directory),
            "--run-name", os.path.basename(directory), *shlex.split(args.rest_args)]


def ended(spec, code, args, seconds, resumed=False):
    """The run's entry (and finished.json recording how it ran, in its folder), or None if it failed, its log's end
    printed. resumed: the run went on from a stopped study's checkpoint, and `seconds` counts from there."""
    directory = run_dir(*spec)
    if code != 0:
        return print_failure(" ".join(map(str, spec)), code, directory)
    finished = dict(total_timesteps=args.total_timesteps, rest_args=args.rest_args, seconds=seconds,
                    rest_py=rest_version(), **({"resumed": True} if resumed else {}))
    with open(os.path.join(directory, "finished.json"), "w") as f:
        json.dump(finished, f)
    with open(os.path.join(directory, "eval.json")) as f:
        entry = entry_of(spec, json.load(f), finished)
    record(entry, args, in_folder=True)
    return entry


def run_one(spec, args):
    """(the run's entry or None if it failed, whether a finished run was reused)."""
    result, in_folder = finished_run(spec, args)
    if result is not None:
        record(result, args, in_folder)  # a run found in its folder only: into RESULTS now
        return result, True
    command, start = start_or_resume(command_of(spec, args), run_dir(*spec), args.skip_existing), time.time()
    code = train(command, run_dir(*spec))
    return ended(spec, code, args, time.time() - start, resumed="--resume" in command), False


def run_on_ray(jobs, args):
    """--ray-address: every run not reused is a Ray task (studies/cluster.py), its files written back into its
    run folder. Returns (entry or None, reused) per job, as run_one does; a run Ray lost is None."""
    results = []
    for spec in jobs:
        entry, in_folder = finished_run(spec, args)
        if entry is not None:
            record(entry, args, in_folder)
        results.append((entry, True))
    fresh = [k for k, (result, _) in enumerate(results) if result is None]
    runs = []
    for k in fresh:
        command = start_afresh(jobs[k], args)
        if "--threads" not in shlex.split(args.rest_args):
            command += ["--threads", str(args.ray_cpus_per_run)]
        runs.append((run_dir(*jobs[k]), command))
    for index, code, node, seconds in cluster.run_on_ray(runs, args.ray_address, args.ray_node_ip,
                                                         args.ray_cpus_per_run):
        spec = jobs[fresh[index]]
        if code is None:
            print(f"LOST {' '.join(map(str, spec))} on the Ray cluster: {node}", flush=True)
        results[fresh[index]] = (None if code is None else ended(spec, code, args, seconds), False)
        print(status_line(spec, results[fresh[index]][0], f"{seconds:.0f}s on {node}"), end="", flush=True)
    return results


def status_line(spec, result, took):
    status = "failed" if result is None else (f"x coverage {result['x_coverage']}, max |x| "
                                              f"{np.mean(result['max_abs_x']):.2f} m mean, "
                                              f"{max(result['max_abs_x']):.2f} m best")
    return f"{' '.join(map(str, spec))}: {status} ({took})\n"  # one write per line


def trajectories(directory):
    """The 3 rollouts per skill of rest.py's evaluation, again (same checkpoint, same seeded generator): per skill
    a list of (T+1, positions) arrays, x first."""
    args, training, views = rest.load_run(directory)
    generator = torch.Generator().manual_seed(rest.seed_of(args, "evaluation actions"))
    rollouts, _ = rest.rollout_skills(args, training, views, 3, generator)
    return [[r[:, :max(views.positions, 1)] for r in skill] for skill in rollouts]


def export_for_evaluation(directory, target):
    """The checkpoint without optimiser states: all `--eval` and the notebooks need, a few MB."""
    payload = torch.load(os.path.join(directory, "checkpoint.pt"), map_location="cpu", weights_only=False)
    payload["optimizers"] = []
    os.makedirs(target, exist_ok=True)
    torch.save(payload, os.path.join(target, "checkpoint.pt"))
    shutil.copy(os.path.join(directory, "eval.json"), os.path.join(target, "eval.json"))


def summarise(runs):
    """Per robot and algorithm: x_coverage (and xy_coverage), the mean max |x| and the mean gym return, each as
    per-seed values with the mean and its 95% bootstrap interval; the forward / backward / in-place counts summed."""
    table = {}
    for env_id in dict.fromkeys(r["env_id"] for r in runs):
        for algo in ("rest", "diayn", "dads"):
            here = [r for r in runs if r["env_id"] == env_id and r["algo"] == algo]
            if not here:
                continue
            cell = dict(seeds=[r["seed"] for r in here],
                        x_coverage=interval([r["x_coverage"] for r in here]),
                        mean_max_abs_x=interval([np.mean(r["max_abs_x"]) for r in here]),
                        best_max_abs_x=interval([np.max(r["max_abs_x"]) for r in here]),
                        mean_return=interval([np.mean(r["episodic_return"]) for r in here]),
                        **{key: int(sum(r[key] for r in here)) for key in ("forward", "backward", "in_place")})
            if all("xy_coverage" in r for r in here):
                cell["xy_coverage"] = interval([r["xy_coverage"] for r in here])
            table.setdefault(env_id, {})[algo] = cell
    return table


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
                   title=f"{env_id}: {rest_label(algo)}")
    fig.suptitle(f"Figure 6: every skill's position, 3 evaluation rollouts each (seed {seed})")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def rest_label(algo):
    return {"rest": "ReST", "diayn": "DIAYN", "dads": "DADS"}[algo]


def main(args):
    for env_id in args.env_ids:
        rest.resolve_args(rest.Args(env_id=env_id))  # an unknown id: rest.py's one-line error, now
        if rest.env_family(env_id) != "mujoco":
            sys.exit(f"locomotion.py: --env-ids must be MuJoCo locomotion ids, got {env_id!r}")
    start = time.time()
    # seed after seed: a study stopped early has every robot and algorithm at its first seeds
    jobs = [(env_id, algo, seed) for seed in args.seeds for env_id in args.env_ids for algo in args.algos]
    where = f"on the Ray cluster at {args.ray_address}" if args.ray_address else f"{args.workers} at a time"
    print(f"{len(jobs)} runs of {args.total_timesteps:,} env steps, {where}", flush=True)

    if args.ray_address is None:
        results = run_jobs(jobs, reporting(lambda spec: run_one(spec, args), status_line), args.workers)
    else:
        results = run_on_ray(jobs, args)
    runs, failed = finished_and_failed(jobs, results, ("env_id", "algo", "seed"))
    first = args.seeds[0]
    folders = {(r["env_id"], r["algo"]): checkpoint_dir(r["env_id"], r["algo"]) if ships(args) else
               run_dir(r["env_id"], r["algo"], first) for r in runs if r["seed"] == first}  # Figure 6's runs
    folders = {pair: f for pair, f in folders.items() if os.path.isfile(os.path.join(f, "checkpoint.pt"))}
    if folders:
        plot_figure6({pair: trajectories(f) for pair, f in folders.items()}, args.env_ids, args.algos, first,
                     figure_path(args))
    with results_lock:  # every run recorded so far, these and any of other robots or seeds
        this = {(*spec, args.total_timesteps, args.rest_args) for spec in jobs}
        others = [e for e in saved_entries() if key(e) not in this]
        report = write_report(others + [{k: v for k, v in r.items() if k != "reused"} for r in runs], args,
                              wall_seconds=time.time() - start, failed=failed)
    table, versions = report["summary"], report["rest_py_versions"]
    print(f"\n{'robot':<16}{'algorithm':<10}{'x coverage (cells)':>26}{'mean max |x| (m)':>26}  fwd/back/in place")
    for env_id, per_algo in table.items():
        for algo, cell in per_algo.items():
            cov, far = cell["x_coverage"], cell["mean_max_abs_x"]
            print(f"{env_id:<16}{rest_label(algo):<10}{cov['mean']:>8.1f} "
                  f"[{cov['ci95'][0]:5.1f}, {cov['ci95'][1]:5.1f}]{far['mean']:>14.2f} "
                  f"[{far['ci95'][0]:5.2f}, {far['ci95'][1]:5.2f}]"
                  f"  {cell['forward']}/{cell['backward']}/{cell['in_place']}")
    if len(versions) > 1:
        print(f"warning: the runs were trained by {len(versions)} versions of rest.py: {versions}", file=sys.stderr)
    print(f"{len(runs)} runs ({sum(r['reused'] for r in runs)} reused) in {report['wall_seconds'] / 60:.1f} min, "
          f"{where}; wrote results/locomotion.json, {figure_path(args)}"
          + (", results/checkpoints/" if ships(args) else ""))
    if failed:
        print(f"{len(failed)} runs failed: {failed}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main(tyro.cli(Args))
