"""Training speed against the number of skills N: ReST, DIAYN and DIAYN-i on DoorMaze, side by side in one process.
ReST's reward (Eq. 7) needs every other skill's RND error, so its cost per env step grows with N; the goal is that
ReST at N = 50 keeps at least 60% of its N = 10 speed.

    python benchmarks/skills_sps.py                                    # N = 2 5 10 20 50, 3 algorithms, 2 repeats
    python benchmarks/skills_sps.py --num-skills-list 10 50 --repeats 3

The budget is a fixed number of PPO iterations per skill, not a fixed total: every run spends
N x (--iterations-per-skill + 1) x 3,200 env steps (64 envs x 50 steps per iteration), ReST's initial RND rollout of
each skill and then --iterations-per-skill iterations of each; the baselines spend the same steps, all skills in
every iteration. A fixed total would give a large N less than one round of Algorithm 1 (at N = 50, 400,000 steps are
an initial phase of 40% of them, then 1.5 iterations per skill) and let the initial phase's share change with N;
this way every N trains whole rounds (the default 5: one round of M = 5, every skill one block) and the initial phase
is the same share of every run (1 / 6 of its steps at the default).

Each run is rest.main as rest.py runs it (a checkpoint after every block included), timed with its evaluation taken
out (mujoco_sps.training_rate times the one final evaluation and subtracts it; it runs with 1 rollout, once, to be
short); its speed counts every env step, ReST's initial RND phase included. The runs go repeat after repeat, N after
N, algorithm after algorithm, so that a change of the machine's load hits all alike, after an untimed first run of
each algorithm that pays the process's one-time costs. One torch thread, as rest.py's default.

Prints env-steps/s per N and algorithm (the mean over the repeats) and each algorithm's ratio to its own speed at
N = 10 (at the smallest N where 10 is not in --num-skills-list). Writes, in ./results:
    skills_sps.json   every run's env-steps/s, the means, the ratios, the budgets
    skills_sps.png    env-steps/s against N (log x axis), one line per algorithm, every repeat a dot
"""

import argparse
import contextlib
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import rest  # noqa: E402
from mujoco_sps import training_rate  # noqa: E402  (benchmarks/ is this script's own folder)

ALGOS = {"rest": dict(algo="rest"), "diayn": dict(algo="diayn", skill_nets="shared"),
         "diayn-i": dict(algo="diayn", skill_nets="independent")}
LABELS = {"rest": "ReST", "diayn": "DIAYN", "diayn-i": "DIAYN-i"}
BATCH = rest.PRESETS["maze"]["num_envs"] * rest.PRESETS["maze"]["num_steps"]  # env steps of one PPO iteration
ENV_ID = "DoorMaze-v0"


def budget(num_skills, iterations_per_skill):
    """Env steps of a run: one rollout per skill (ReST's initial RND phase) plus the PPO iterations of every skill."""
    return num_skills * (iterations_per_skill + 1) * BATCH


def rate(algo, num_skills, total_timesteps, seed):
    """env-steps/s of one training run, evaluation excluded; rest.py's progress lines are not printed."""
    with open(os.devnull, "w") as quiet, contextlib.redirect_stdout(quiet):
        return training_rate(rest, ENV_ID, total_timesteps, seed, num_skills=num_skills, eval_rollouts=1,
                             eval_repeats=1, **ALGOS[algo])


def plot(speeds, num_skills_list, path):
    fig, ax = plt.subplots(figsize=(5.5, 3.8), layout="constrained")
    for k, (algo, per_n) in enumerate(speeds.items()):
        ax.plot(num_skills_list, [per_n[str(n)]["mean"] for n in num_skills_list], "o-", color=f"C{k}",
                label=LABELS[algo])
        for n in num_skills_list:
            ax.plot([n] * len(per_n[str(n)]["runs"]), per_n[str(n)]["runs"], ".", color=f"C{k}", alpha=0.5)
    ax.set_xscale("log")
    ax.minorticks_off()  # the ticks are the values of N
    ax.set_xticks(num_skills_list, [str(n) for n in num_skills_list])
    ax.set_ylim(bottom=0)
    ax.set(xlabel="number of skills N", ylabel="env-steps/s (training)", title=f"{ENV_ID}, one torch thread")
    ax.legend()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--num-skills-list", type=int, nargs="+", default=[2, 5, 10, 20, 50], help="the values of N")
    parser.add_argument("--iterations-per-skill", type=int, default=5,
                        help="PPO iterations of every skill per run (a multiple of M = 5 trains whole rounds)")
    parser.add_argument("--repeats", type=int, default=2, help="runs of every N and algorithm, interleaved")
    parser.add_argument("--seed", type=int, default=1)
    options = parser.parse_args()
    if min(options.num_skills_list) < 2 or options.iterations_per_skill < 1 or options.repeats < 1:
        print("skills_sps.py: error: every N must be at least 2, --iterations-per-skill and --repeats at least 1",
              file=sys.stderr)
        sys.exit(2)
    torch.set_num_threads(1)
    ns = options.num_skills_list
    reference = 10 if 10 in ns else min(ns)
    print(f"{ENV_ID}, torch threads 1, {options.iterations_per_skill} PPO iterations per skill, {options.repeats} "
          f"repeats; env steps per run: " + ", ".join(f"N = {n}: {budget(n, options.iterations_per_skill):,}"
                                                       for n in ns), flush=True)
    for algo in ALGOS:  # untimed: the process's one-time costs (imports on first use, allocator warm-up)
        rate(algo, 2, budget(2, 1), options.seed)
    runs = {algo: {n: [] for n in ns} for algo in ALGOS}
    for repeat in range(options.repeats):
        for n in ns:
            for algo in ALGOS:
                runs[algo][n].append(rate(algo, n, budget(n, options.iterations_per_skill), options.seed))
                print(f"  repeat {repeat + 1}, N = {n:>3}, {LABELS[algo]:<8} {runs[algo][n][-1]:>9,.0f} env-steps/s",
                      flush=True)
    speeds = {algo: {str(n): dict(runs=values, mean=float(np.mean(values))) for n, values in per_n.items()}
              for algo, per_n in runs.items()}
    for per_n in speeds.values():
        for cell in per_n.values():
            cell["ratio_to_reference"] = cell["mean"] / per_n[str(reference)]["mean"]

    print(f"\n{'N':>4}" + "".join(f"{LABELS[a] + ' env-steps/s':>22}{'/ N=' + str(reference):>9}" for a in ALGOS))
    for n in ns:
        print(f"{n:>4}" + "".join(f"{speeds[a][str(n)]['mean']:>22,.0f}{speeds[a][str(n)]['ratio_to_reference']:>9.2f}"
                                  for a in ALGOS))
    report = dict(command=" ".join(["python", "benchmarks/skills_sps.py", *sys.argv[1:]]), env_id=ENV_ID,
                  torch_threads=1, iterations_per_skill=options.iterations_per_skill, repeats=options.repeats,
                  seed=options.seed, total_timesteps={str(n): budget(n, options.iterations_per_skill) for n in ns},
                  reference_num_skills=reference,
                  timing="training only: rest.main's wall time less its final evaluation; env steps counted over "
                         "the whole run, ReST's initial RND phase included; mean over repeats",
                  speeds=speeds)
    if 10 in ns and 50 in ns:
        kept = speeds["rest"]["50"]["ratio_to_reference"]
        report["goal"] = dict(rest_50_over_10=kept, at_least=0.6, met=kept >= 0.6)
        print(f"\ngoal: ReST at N = 50 keeps at least 60% of its N = 10 speed: it keeps {kept:.0%}, "
              f"{'met' if kept >= 0.6 else 'not met'}")
    os.makedirs("results", exist_ok=True)
    with open(os.path.join("results", "skills_sps.json"), "w") as f:
        json.dump(report, f, indent=1)
    plot(speeds, ns, os.path.join("results", "skills_sps.png"))
    print("wrote results/skills_sps.json and results/skills_sps.png")
