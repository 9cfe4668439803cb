"""Skills as a head start (DIAYN's fine-tuning experiment): PPO on Hopper's own reward, started from the skill with
the highest gym return of a finished run, against PPO from scratch, at one env-step budget and over seeds.

    python studies/finetune.py                     # ReST's and DIAYN's best Hopper skill, and scratch, seeds 1-3
    python studies/finetune.py --skip-existing     # go on with a killed study

Each run is `rest.py --env-id Hopper-v4 --algo ppo [--init-from RUN --init-skill K] --seed S` in its own process
(rest.py's MuJoCo PPO defaults otherwise: 8 envs x 256 steps per iteration, 10 epochs, 8 minibatches), so it starts
from exactly the saved skill: its policy, value network and observation normaliser (rest.py's init_from_skill).
The sources are the locomotion study's seed-1 runs in results/checkpoints; K is the skill with the highest
episodic_return in its eval.json. The seeds are the fine-tuning's (PPO's noise and the envs), the source stays.
Every run evaluates after every second round (10 PPO iterations, 20,480 env steps; 3 rollouts) into its
eval_history.jsonl: the return against env steps. Writes, in ./results, finetune_<env>.json (each run as soon as it
finished: its curve and final return; per method the final return's per-seed values, mean and 95% bootstrap
interval) and finetune_<env>.png (the mean curve per method, shaded its interval).
"""

import json
import os
import sys
import threading
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import tyro  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from runs import write_atomically  # noqa: E402
from studies.runner import rest_version, run_in_folder, run_jobs  # noqa: E402
from studies.stats import interval  # noqa: E402


@dataclass
class Args:
    env_id: str = "Hopper-v4"
    sources: tuple[str, ...] = ("rest", "diayn")
    """algorithms whose best skill is fine-tuned, from results/checkpoints/<env>__<algo>"""
    seeds: tuple[int, ...] = (1, 2, 3)
    total_timesteps: int = 409_600
    """env steps of every run (200 PPO iterations of 2,048)"""
    checkpoints: str = "results/checkpoints"
    workers: int = 2
    """runs at once, one process per core"""
    skip_existing: bool = False
    """reuse runs of these settings in the results file (a killed study goes on)"""


results_lock = threading.Lock()  # runs finishing in parallel threads each add their entry


def best_skill(folder):
    """The skill with the highest gym return in a run's eval.json (3 rollouts each)."""
    with open(os.path.join(folder, "eval.json")) as f:
        return int(np.argmax(json.load(f)["episodic_return"]))


def command(method, seed, args, run_dir):
    """The rest.py command of one run; method: 'scratch' or a source algorithm."""
    flags = [] if method == "scratch" else [
        "--init-from", os.path.join(args.checkpoints, f"{args.env_id}__{method}"),
        "--init-skill", str(best_skill(os.path.join(args.checkpoints, f"{args.env_id}__{method}")))]
    return [sys.executable, str(ROOT / "rest.py"), "--env-id", args.env_id, "--algo", "ppo", "--seed", str(seed),
            "--total-timesteps", str(args.total_timesteps), "--eval-every-rounds", "2",
            "--runs-dir", os.path.dirname(run_dir), "--run-name", os.path.basename(run_dir), *flags]


def results_path(args):
    return os.path.join("results", f"finetune_{args.env_id.split('-')[0].lower()}.json")


def saved_entries(args):
    if not os.path.isfile(results_path(args)):
        return []
    with open(results_path(args)) as f:
        return json.load(f)["runs"]


def settings(method, seed, args):
    """What makes two runs the same run: a reused entry must match all of it."""
    source = None if method == "scratch" else os.path.join(args.checkpoints, f"{args.env_id}__{method}")
    return dict(env_id=args.env_id, method=method, seed=seed, total_timesteps=args.total_timesteps,
                init_skill=None if source is None else best_skill(source))


def run_one(method, seed, args):
    """(the run's entry or None if it failed, whether it was reused)."""
    wanted = settings(method, seed, args)
    if args.skip_existing:
        for entry in saved_entries(args):
            if all(entry[key] == value for key, value in wanted.items()):
                return entry, True
    run_dir = os.path.join("runs", "finetune", args.env_id, method, str(seed))
    if run_in_folder(command(method, seed, args, run_dir), run_dir, f"{method} seed {seed}",
                     args.skip_existing) is None:
        return None, False
    with open(os.path.join(run_dir, "eval_history.jsonl")) as f:
        history = [json.loads(line) for line in f]
    entry = dict(wanted, rest_py=rest_version(), env_steps=[h["env_steps"] for h in history],
                 returns=[float(h["episodic_return"][0]) for h in history])
    with results_lock:
        runs = [e for e in saved_entries(args) if not all(e[k] == v for k, v in wanted.items())] + [entry]
        write_report(runs, args)
    return entry, False


def summarise(runs, args):
    """Per method: the final return's per-seed values, mean and 95% interval, and the mean curve with intervals at
    the env steps every seed evaluated."""
    table = {}
    for method in ("scratch", *args.sources):
        here = [r for r in runs if r["method"] == method and r["total_timesteps"] == args.total_timesteps]
        if not here:
            continue
        steps = sorted(set.intersection(*(set(r["env_steps"]) for r in here)))
        table[method] = dict(final_return=interval([r["returns"][-1] for r in here]), env_steps=steps,
                             curve=[interval([r["returns"][r["env_steps"].index(s)] for r in here]) for s in steps],
                             init_skill=here[0]["init_skill"])
    return table


def write_report(runs, args):
    report = dict(command=" ".join(["python", "studies/finetune.py", *sys.argv[1:]]),
                  metrics="return: gym's, mean of 3 evaluation rollouts of the PPO policy at each evaluation; "
                          "intervals: 95% percentile bootstrap over seeds",
                  summary=summarise(runs, args), runs=sorted(runs, key=lambda r: (r["seed"], r["method"])))
    os.makedirs("results", exist_ok=True)
    text = json.dumps(report, indent=1).encode()
    write_atomically(results_path(args), lambda f: f.write(text))
    return report


def plot(table, args, path):
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for k, (method, cell) in enumerate(table.items()):
        steps = np.array(cell["env_steps"]) / 1e3
        label = "PPO from scratch" if method == "scratch" else f"from {method}'s skill {cell['init_skill']}"
        ax.plot(steps, [p["mean"] for p in cell["curve"]], color=f"C{k}", label=label)
        ax.fill_between(steps, [p["ci95"][0] for p in cell["curve"]], [p["ci95"][1] for p in cell["curve"]],
                        color=f"C{k}", alpha=0.2, lw=0)
    ax.set(xlabel="env steps (thousands)", ylabel="gym return", title=f"PPO on {args.env_id}: a skill as head start")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(args):
    for method in args.sources:
        folder = os.path.join(args.checkpoints, f"{args.env_id}__{method}")
        if not os.path.isfile(os.path.join(folder, "eval.json")):
            sys.exit(f"finetune.py: no finished run in {folder} (python studies/locomotion.py makes it)")
    jobs = [(method, seed) for seed in args.seeds for method in ("scratch", *args.sources)]

    def job(spec):
        entry, reused = run_one(*spec, args)
        status = "failed" if entry is None else f"final return {entry['returns'][-1]:.0f}"
        print(f"{spec[0]} seed {spec[1]}: {status}{' (reused)' if reused else ''}", flush=True)
        return entry

    entries = run_jobs(jobs, job, args.workers)
    with results_lock:
        report = write_report(saved_entries(args), args)
    plot(report["summary"], args, results_path(args)[:-len(".json")] + ".png")
    for method, cell in report["summary"].items():
        final = cell["final_return"]
        print(f"{method:>8}: final return {final['mean']:.0f} [{final['ci95'][0]:.0f}, {final['ci95'][1]:.0f}] "
              f"over seeds {final['per_seed']}")
    if any(entry is None for entry in entries):
        sys.exit(1)


if __name__ == "__main__":
    main(tyro.cli(Args))
