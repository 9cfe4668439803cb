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
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import band, plt, save  # noqa: E402
from studies.plumbing.stats import cell, interval  # noqa: E402


@dataclass
class Args(runner.Options):
    env_id: str = "Hopper-v4"
    sources: tuple[str, ...] = ("rest", "diayn")
    """algorithms whose best skill is fine-tuned, from results/checkpoints/<env>__<algo>"""
    seeds: tuple[int, ...] = (1, 2, 3)
    total_timesteps: int = 409_600
    """env steps of every run (200 PPO iterations of 2,048)"""
    checkpoints: str = "results/checkpoints"


def best_skill(folder):
    """The skill with the highest gym return in a run's eval.json (3 rollouts each)."""
    return int(np.argmax(runner.evaluation(folder)["episodic_return"]))


def source_folder(method, args):
    """The saved run whose best skill `method` fine-tunes (None for scratch): <--checkpoints>/<env>__<method>."""
    return None if method == "scratch" else os.path.join(args.checkpoints, f"{args.env_id}__{method}")


def source_id(folder):
    """Which saved run a source is: the sha1 of its checkpoint file, so that a source saved again (another
    --checkpoints, or checkpoints shipped anew) is another run's start, never mistaken for the one fine-tuned before."""
    return runner.file_digest(os.path.join(folder, "checkpoint.pt"))


def job(method, seed, args):
    """One run; method: 'scratch' or a source algorithm, whose best skill the run starts from. Its key and folder
    name the source's checkpoint (source_id): runs/finetune/<env>/<method>+<its first 8 hex digits>/<seed>."""
    source = source_folder(method, args)
    skill, checkpoint = (None, None) if source is None else (best_skill(source), source_id(source))
    directory = os.path.join("runs", "finetune", args.env_id, method if source is None else
                             f"{method}+{checkpoint[:8]}", str(seed))
    return runner.Job(f"{method} seed {seed}", dict(method=method, seed=seed),
                      dict(env_id=args.env_id, method=method, seed=seed, total_timesteps=args.total_timesteps,
                           init_skill=skill, source_checkpoint=checkpoint), directory,
                      [str(runner.ROOT / "rest.py"), "--env-id", args.env_id, "--algo", "ppo", "--seed", str(seed),
                       "--total-timesteps", str(args.total_timesteps), "--eval-every-rounds", "2",
                       "--runs-dir", os.path.dirname(directory), "--run-name", os.path.basename(directory),
                       *([] if source is None else ["--init-from", source, "--init-skill", str(skill)])])


def entry_of(job, finished):
    """A run's line in the results file: what ran and its return at every evaluation."""
    with open(os.path.join(job.run_dir, "eval_history.jsonl")) as f:
        history = [json.loads(line) for line in f]
    return dict(job.key, training_code=finished["training_code"], env_steps=[h["env_steps"] for h in history],
                returns=[float(h["episodic_return"][0]) for h in history])


def results_path(args):
    return os.path.join("results", f"finetune_{args.env_id.split('-')[0].lower()}.json")


def summarise(runs, args):
    """Per method: the final return's per-seed values, mean and 95% interval, and the mean curve with intervals at
    the env steps every seed evaluated, over the runs of this budget from the sources as they are now."""
    table = {}
    for method in ("scratch", *args.sources):
        source = None if method == "scratch" else source_id(source_folder(method, args))
        here = [r for r in runs if r["method"] == method and r["total_timesteps"] == args.total_timesteps
                and r.get("source_checkpoint") == source]  # the runs from today's sources only
        if not here:
            continue
        steps = sorted(set.intersection(*(set(r["env_steps"]) for r in here)))
        table[method] = dict(final_return=interval([r["returns"][-1] for r in here]), env_steps=steps,
                             curve=[interval([r["returns"][r["env_steps"].index(s)] for r in here]) for s in steps],
                             init_skill=here[0]["init_skill"])
    return table


def report_of(runs, previous, args, **extra):
    return dict(metrics="return: gym's, mean of 3 evaluation rollouts of the PPO policy at each evaluation; "
                        "intervals: 95% percentile bootstrap over seeds",
                summary=summarise(runs, args), **extra, runs=sorted(runs, key=lambda r: (r["seed"], r["method"])))


def plot(table, args, path):
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for k, (method, summary) in enumerate(table.items()):
        label = "PPO from scratch" if method == "scratch" else f"from {method}'s skill {summary['init_skill']}"
        band(ax, np.array(summary["env_steps"]) / 1e3, summary["curve"], f"C{k}", label)
    ax.set(xlabel="env steps (thousands)", ylabel="gym return", title=f"PPO on {args.env_id}: a skill as head start")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, path)


def main(args):
    for method in args.sources:
        folder = source_folder(method, args)
        try:  # a finished run's eval.json names its best skill
            best_skill(folder)
        except (ValueError, KeyError, TypeError, IndexError) as error:
            runner.refuse(f"finetune.py: error: no finished run in {folder} ({type(error).__name__}: {error}; python "
                          "studies/locomotion.py makes it)")
    jobs = [job(method, seed, args) for seed in args.seeds for method in ("scratch", *args.sources)]
    finetune = runner.Study("finetune", results_path(args), entry_of, partial(report_of, args=args),
                            lambda entry: f"final return {entry['returns'][-1]:.0f}")
    runs, report = runner.conduct(finetune, jobs, args)
    plot(report["summary"], args, results_path(args)[:-len(".json")] + ".png")
    for method, summary in report["summary"].items():
        print(f"{method:>8}: final return {cell(summary['final_return'], 0)} over seeds "
              f"{summary['final_return']['per_seed']}")
    runner.exit_if_failed(report["failed"])


if __name__ == "__main__":
    main(runner.cli(Args))
