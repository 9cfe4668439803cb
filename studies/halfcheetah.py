"""Why does DIAYN go as far as ReST on HalfCheetah (the locomotion study) when it stands still on Hopper? Four
explanations, each tested by changing one thing against the locomotion study's own runs (results/locomotion.json,
rest.py's MuJoCo defaults, the same seeds):

    termination  HopperNoTermination-v4 (studies/variants.py), ReST and DIAYN: Hopper whose episodes never end
                 early, as HalfCheetah's never do. If falling (ending a low-reward episode) is what keeps DIAYN's
                 Hopper skills standing, DIAYN's Hopper coverage rises towards ReST's here.
    alpha        ReST on HalfCheetah-v4 at --alpha 1 and --alpha 100 (the default 10): does ReST's lead come back
                 at another temperature of Eq. 7's soft minimum?
    x_view       HalfCheetahXView-v4, ReST and DIAYN: the reward models see x 10 times beside the 17 joint entries.
                 If ReST's RND novelty on HalfCheetah is about gaits more than places, weighing x raises ReST's
                 coverage above DIAYN's.
    budget       ReST and DIAYN on HalfCheetah-v4 for 3M env steps: does a gap open later?

    python studies/halfcheetah.py                                 # every test, seeds 1-3
    python studies/halfcheetah.py --tests termination --seeds 1 --skip-existing

Each run is `python studies/variants.py ...` (rest.py with the variant robots registered) in its own process, in
runs/halfcheetah/<test>/<arm>/<seed>. Each finished run is written at once to results/halfcheetah.json (its
x_coverage, max |x| per skill, forward / backward / in-place counts); per test and arm the per-seed values, mean and
95% bootstrap interval over seeds, beside the same for the control runs of the locomotion study.
"""

import os
import sys
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal


sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import rest  # noqa: E402
from studies.locomotion import summary_cell  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.stats import cell, markdown  # noqa: E402

# test: {arm: (env id, algorithm, further rest.py flags, env steps)}, and the locomotion study's robot it is set beside
TESTS = {
    "termination": ({"rest": ("HopperNoTermination-v4", "rest", (), 1_000_000),
                     "diayn": ("HopperNoTermination-v4", "diayn", (), 1_000_000)}, "Hopper-v4"),
    "alpha": ({"rest_alpha_1": ("HalfCheetah-v4", "rest", ("--alpha", "1"), 1_000_000),
               "rest_alpha_100": ("HalfCheetah-v4", "rest", ("--alpha", "100"), 1_000_000)}, "HalfCheetah-v4"),
    "x_view": ({"rest": ("HalfCheetahXView-v4", "rest", (), 1_000_000),
                "diayn": ("HalfCheetahXView-v4", "diayn", (), 1_000_000)}, "HalfCheetah-v4"),
    "budget": ({"rest_3M": ("HalfCheetah-v4", "rest", (), 3_000_000),
                "diayn_3M": ("HalfCheetah-v4", "diayn", (), 3_000_000)}, "HalfCheetah-v4"),
}
TestName = Literal["termination", "alpha", "x_view", "budget"]
RESULTS = "results/halfcheetah.json"
CONTROLS = "results/locomotion.json"


@dataclass
class Args(runner.Options):
    tests: tuple[TestName, ...] = ("termination", "x_view", "alpha", "budget")
    seeds: tuple[int, ...] = (1, 2, 3)
    scale: float = 1.0
    """multiply every arm's env steps (a quick look: --scale 0.01); entries of other budgets are kept apart"""
    rest_args: str = ""
    """further rest.py flags for every run, as one string (entries of other flags are kept apart)"""


def budget(arm_steps, args):
    return max(1, int(arm_steps * args.scale))


def job(test, arm, seed, args):
    env_id, algo, flags, steps = TESTS[test][0][arm]
    directory, spec = os.path.join("runs", "halfcheetah", test, arm, str(seed)), dict(test=test, arm=arm, seed=seed)
    return runner.Job(f"{test} {arm} {seed}", spec,
                      dict(spec, total_timesteps=budget(steps, args), rest_args=args.rest_args), directory,
                      [str(runner.ROOT / "studies" / "variants.py"), "--env-id", env_id, "--algo", algo, "--seed",
                       str(seed), "--total-timesteps", str(budget(steps, args)), *flags,
                       *runner.flags_of(args.rest_args), "--runs-dir", os.path.dirname(directory), "--run-name",
                       os.path.basename(directory)])


def entry_of(job, finished):
    """A run's line in RESULTS: what ran (its command, its training code id, seconds) and its evaluation."""
    env_id, algo, flags, _ = TESTS[job.spec["test"]][0][job.spec["arm"]]
    result = runner.evaluation(job.run_dir)
    return dict(job.key, env_id=env_id, algo=algo, flags=list(flags), **finished,
                command=" ".join(["python", "studies/variants.py", *job.command[1:-4]]),
                **{key: result[key] for key in ("x_coverage", "max_abs_x", "final_x", "forward", "backward",
                                                "in_place")})


def controls(env_id, seeds, args):
    """The locomotion study's runs of env_id, per algorithm, on these seeds: at the budget and --rest-args the arms
    change nothing else against (rest.py's MuJoCo defaults, scaled as the arms are), trained by this code."""
    runs = [r for r in (runner.read_json(CONTROLS) or {}).get("runs", []) if r["env_id"] == env_id
            and r["rest_args"] == args.rest_args and r["total_timesteps"] == budget(1_000_000, args)
            and r["seed"] in seeds and runner.trained_by_this_code(r.get("training_code"))]
    return {algo: summary_cell([r for r in runs if r["algo"] == algo]) for algo in ("rest", "diayn")
            if any(r["algo"] == algo for r in runs)}


def summarise(runs, args):
    table = {}
    for test in args.tests:
        arms, control_env = TESTS[test]
        cells = {}
        for arm, (_, _, _, steps) in arms.items():
            here = sorted((r for r in runs if (r["test"], r["arm"], r["total_timesteps"], r["rest_args"]) ==
                           (test, arm, budget(steps, args), args.rest_args)), key=lambda r: r["seed"])
            if here:
                cells[arm] = dict(summary_cell(here), total_timesteps=budget(steps, args))
        if cells:
            seeds = sorted({s for c in cells.values() for s in c["seeds"]})
            table[test] = dict(arms=cells, control_env=control_env, controls=controls(control_env, seeds, args))
    return table


def report_of(runs, previous, args, **extra):
    return dict(metrics="x_coverage: distinct 1 m cells of floor(x) over 3 evaluation rollouts of every skill; "
                        "mean_max_abs_x: the mean over skills of max |x|; forward / backward / in place: a skill's "
                        "mean final x > 0.5 m, < -0.5 m, between (all seeds' skills); intervals: 95% percentile "
                        "bootstrap over seeds; controls: the locomotion study's runs (results/locomotion.json)",
                summary=summarise(runs, args), **extra,
                runs=sorted(runs, key=lambda r: (r["test"], r["arm"], r["seed"])))


def halfcheetah_table(report):
    """Per test of the study (studies/tables.py prints it), each arm (what it changes) and, below it, the controls it
    is read against: the locomotion study's runs of the same seeds on the unchanged robot."""
    def numbers(c):
        return [cell(c["x_coverage"], 1), cell(c["mean_max_abs_x"], 2),
                f"{c['forward']} / {c['backward']} / {c['in_place']}", ", ".join(map(str, c["seeds"]))]

    rows = []
    for test, entry in report["summary"].items():
        for arm, c in entry["arms"].items():
            env_id, algo, flags, steps = TESTS[test][0][arm]
            steps = c.get("total_timesteps", steps)  # what the arm ran (--scale)
            budget = "" if steps == 1_000_000 else f", {steps / 1e6:g}M env steps"
            rows.append([test, " ".join([rest.ALGORITHMS[algo].label, *flags]) + budget, env_id, *numbers(c)])
        for algo, c in entry["controls"].items():
            rows.append([test, f"control: {rest.ALGORITHMS[algo].label}", entry["control_env"], *numbers(c)])
    return markdown(["test", "arm", "robot", "x coverage (cells)", "mean max \\|x\\| (m)",
                     "forward / backward / in place", "seeds"], rows)


def main(args):
    if not 0 < args.scale <= 1e3:  # NaN and infinity too
        runner.refuse(f"halfcheetah.py: error: --scale must be in (0, 1000], got {args.scale}")
    # seed after seed, the tests in the order given: a study stopped early has every test at its first seeds
    jobs = [job(test, arm, seed, args) for seed in args.seeds for test in args.tests for arm in TESTS[test][0]]
    print(f"{len(jobs)} runs, {runner.where(args)}", flush=True)
    halfcheetah = runner.Study("halfcheetah", RESULTS, entry_of, partial(report_of, args=args),
                               lambda entry: f"x_coverage {entry['x_coverage']}")
    runs, report = runner.conduct(halfcheetah, jobs, args)
    print("\n" + halfcheetah_table(report) + f"\nwrote {RESULTS}")
    runner.exit_if_failed(report["failed"])


if __name__ == "__main__":
    main(runner.cli(Args))
