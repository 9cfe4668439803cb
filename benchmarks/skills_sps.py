"""Training speed against the number of skills N: ReST, DIAYN and DIAYN-i (or any rows of rest.ALGORITHMS) on
DoorMaze, run after run, each in a process of its own. ReST's reward (Eq. 7) needs every other skill's RND error, so
its cost per env step grows with N; the goal is that ReST at N = 50 keeps at least 60% of its N = 10 speed.

    python benchmarks/skills_sps.py                                    # N = 2 5 10 20 50, 3 algorithms, 2 repeats
    python benchmarks/skills_sps.py --num-skills-list 10 50 --repeats 3
    python benchmarks/skills_sps.py --algos rest dads dads-i

The budget is a fixed number of PPO iterations per skill, not a fixed total: every run spends
N x (--iterations-per-skill + 1) x 3,200 env steps (64 envs x 50 steps per iteration), ReST's initial RND rollout of
each skill and then --iterations-per-skill iterations of each; the baselines spend the same steps, all skills in
every iteration. A fixed total would give a large N less than one round of Algorithm 1 (at N = 50, 400,000 steps are
an initial phase of 40% of them, then 1.5 iterations per skill) and let the initial phase's share change with N;
this way every N trains whole rounds (the default 5: one round of M = 5, every skill one block) and the initial phase
is the same share of every run (1 / 6 of its steps at the default).

Each run is rest.main as rest.py runs it (a checkpoint after every block included) in a process of its own that pays
the one-time costs (imports, torch.optim's first step) before its clock starts (train_sps.timed_run), timed with its
evaluation taken out (mujoco_sps.training_rate; it runs with 1 rollout, once, to be short); its speed counts every
env step, ReST's initial RND phase included. The runs go repeat after repeat, N after N, algorithm after algorithm,
so that a change of the machine's load hits all alike. rest.py chooses its torch threads; the report records them.

Prints env-steps/s per N and algorithm (the mean over the repeats) and each algorithm's ratio to its own speed at
N = 10 (at the smallest N where 10 is not in --num-skills-list). Writes, in ./results:
    skills_sps.json   every run's env-steps/s, the means, the ratios, the budgets, the training code and code paths
    skills_sps.png    env-steps/s against N (log x axis), one line per algorithm, every repeat a dot
"""

import json
import os
import shlex
import sys
from dataclasses import dataclass, field

# First, from this script's own folder: train_sps keeps this process's environment for the timed runs, and imports
# rest.py before numpy and torch, as `python rest.py` does.
from train_sps import ROOT, timed_run
from mujoco_sps import training_rate

import matplotlib  # noqa: E402

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import rest  # noqa: E402
import runs  # noqa: E402
from runs import parse, training_code  # noqa: E402

BATCH = rest.PRESETS["maze"]["num_envs"] * rest.PRESETS["maze"]["num_steps"]  # env steps of one PPO iteration
ENV_ID = "DoorMaze-v0"


@dataclass
class Options:
    num_skills_list: list[int] = field(default_factory=lambda: [2, 5, 10, 20, 50])  # the values of N
    algos: list[str] = field(default_factory=lambda: ["rest", "diayn", "diayn-i"])  # rows of rest.ALGORITHMS
    iterations_per_skill: int = 5  # PPO iterations of every skill per run (a multiple of M = 5 trains whole rounds)
    repeats: int = 2  # runs of every N and algorithm, interleaved
    seed: int = 1


def budget(num_skills, iterations_per_skill):
    """Env steps of a run: one rollout per skill (ReST's initial RND phase) plus the PPO iterations of every skill."""
    return num_skills * (iterations_per_skill + 1) * BATCH


def timed(algo, num_skills, total_timesteps, seed):
    """One training run in a process of its own (train_sps.timed_run), its evaluation 1 rollout, once: short."""
    return timed_run(ROOT, shlex.join([
        "--env-id", ENV_ID, "--algo", algo, "--num-skills", str(num_skills), "--total-timesteps", str(total_timesteps),
        "--seed", str(seed), "--eval-rollouts", "1", "--eval-repeats", "1"]))


def fail(message):
    print(f"skills_sps.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def plot(speeds, num_skills_list, threads, path):
    fig, ax = plt.subplots(figsize=(5.5, 3.8), layout="constrained")
    for k, (algo, per_n) in enumerate(speeds.items()):
        ax.plot(num_skills_list, [per_n[str(n)]["mean"] for n in num_skills_list], "o-", color=f"C{k}",
                label=rest.ALGORITHMS[algo].label)
        for n in num_skills_list:
            ax.plot([n] * len(per_n[str(n)]["runs"]), per_n[str(n)]["runs"], ".", color=f"C{k}", alpha=0.5)
    ax.set_xscale("log")
    ax.minorticks_off()  # the ticks are the values of N
    ax.set_xticks(num_skills_list, [str(n) for n in num_skills_list])
    ax.set_ylim(bottom=0)
    ax.set(xlabel="number of skills N", ylabel="env-steps/s (training)",
           title=f"{ENV_ID}, torch threads {threads}")
    ax.legend()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(options):
    takes_n = [name for name, row in rest.ALGORITHMS.items() if row.num_skills is None]  # not PPO's N = 1
    unknown = [algo for algo in options.algos if algo not in takes_n]
    if unknown or not options.algos:
        fail(f"--algos {' '.join(unknown) or '(none given)'}: each must be a row of rest.ALGORITHMS that takes N: "
             f"{', '.join(takes_n)}")
    if not options.num_skills_list or min(options.num_skills_list) < 2 or options.iterations_per_skill < 1 \
            or options.repeats < 1:
        fail("--num-skills-list needs values, every N at least 2; --iterations-per-skill and --repeats at least 1")
    for n in options.num_skills_list:  # an N this rest.py refuses is refused before any run
        for algo in options.algos:
            rest.resolve_args(parse(rest.Args, ["--env-id", ENV_ID, "--algo", algo, "--num-skills", str(n)]))
    ns, algos, labels = options.num_skills_list, options.algos, {a: rest.ALGORITHMS[a].label for a in options.algos}
    reference = 10 if 10 in ns else min(ns)
    print(f"{ENV_ID}, {options.iterations_per_skill} PPO iterations per skill, {options.repeats} repeats; env steps "
          "per run: "
          + ", ".join(f"N = {n}: {budget(n, options.iterations_per_skill):,}" for n in ns), flush=True)
    runs, threads, paths = {algo: {n: [] for n in ns} for algo in algos}, set(), []
    for repeat in range(options.repeats):
        for n in ns:
            for algo in algos:
                run = timed(algo, n, budget(n, options.iterations_per_skill), options.seed)
                runs[algo][n].append(training_rate(run))
                threads.add(run["threads"])
                paths += [run["code_paths"]] if run["code_paths"] not in paths else []
                print(f"  repeat {repeat + 1}, N = {n:>3}, {labels[algo]:<8} {runs[algo][n][-1]:>9,.0f} env-steps/s",
                      flush=True)
    speeds = {algo: {str(n): dict(runs=values, mean=float(np.mean(values))) for n, values in per_n.items()}
              for algo, per_n in runs.items()}
    for per_n in speeds.values():
        for cell in per_n.values():
            cell["ratio_to_reference"] = cell["mean"] / per_n[str(reference)]["mean"]

    threads = threads.pop() if len(threads) == 1 else sorted(threads)  # rest.py sets them: the same in every run
    print(f"\ntorch threads of every run: {threads}")
    print(f"{'N':>4}" + "".join(f"{labels[a] + ' env-steps/s':>22}{'/ N=' + str(reference):>9}" for a in algos))
    for n in ns:
        print(f"{n:>4}" + "".join(f"{speeds[a][str(n)]['mean']:>22,.0f}{speeds[a][str(n)]['ratio_to_reference']:>9.2f}"
                                  for a in algos))
    report = dict(command=shlex.join(["python", "benchmarks/skills_sps.py", *sys.argv[1:]]), env_id=ENV_ID,
                  torch_threads=threads, iterations_per_skill=options.iterations_per_skill,
                  repeats=options.repeats, seed=options.seed,
                  total_timesteps={str(n): budget(n, options.iterations_per_skill) for n in ns},
                  reference_num_skills=reference,
                  timing="training only: rest.main's wall time less its final evaluation, each run in a process of "
                         "its own; env steps counted over the whole run, ReST's initial RND phase included; mean over "
                         "repeats",
                  speeds=speeds, training_code=training_code(),
                  code_paths=paths[0] if len(paths) == 1 else paths)  # every run's (eval.json's), once where alike
    if "rest" in algos and 10 in ns and 50 in ns:
        kept = speeds["rest"]["50"]["ratio_to_reference"]
        report["goal"] = dict(rest_50_over_10=kept, at_least=0.6, met=kept >= 0.6)
        print(f"\ngoal: ReST at N = 50 keeps at least 60% of its N = 10 speed: it keeps {kept:.0%}, "
              f"{'met' if kept >= 0.6 else 'not met'}")
    os.makedirs("results", exist_ok=True)
    with open(os.path.join("results", "skills_sps.json"), "w") as f:
        json.dump(report, f, indent=1)
    plot(speeds, ns, threads, os.path.join("results", "skills_sps.png"))
    print("wrote results/skills_sps.json and results/skills_sps.png")


if __name__ == "__main__":
    main(runs.parse(Options, sys.argv[1:], description=__doc__))
