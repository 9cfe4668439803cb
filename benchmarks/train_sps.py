"""End-to-end training speed of rest.py, where its time goes, and against another version of rest.py.

    python benchmarks/train_sps.py                                   # ReST, N = 10, DoorMaze, 400k env steps
    python benchmarks/train_sps.py --algo diayn                      # any row of rest.ALGORITHMS
    python benchmarks/train_sps.py --baseline HEAD~1 --repeats 3     # against that git revision's rest.py
    python benchmarks/train_sps.py --env-id Hopper-v4 --algo ppo --total-timesteps 40960 \\
        --flags="--num-envs 1 --num-steps 2048 --num-minibatches 32 --update-epochs 10" --baseline HEAD~1
    python benchmarks/train_sps.py --algo diayn-i --baseline REVISION \\
        --baseline-flags="--env-id DoorMaze-v0 --algo diayn --skill-nets independent --total-timesteps 400000"

Prints env-steps/s over one whole run of this rest.py (the initial RND phase, the final evaluation and the checkpoints
included) and the share of its wall time spent in the rollouts (collect_rollout), the PPO iterations (ppo_iteration:
the time-limit bootstrap, GAE and the updates), the reward model's fits (the fit of the row's RewardModel), the
evaluation (evaluate) and the rest (the rewards and their scaling, checkpoints, logging). Then three ways of computing
every skill's RND error on one batch (Eq. 7 needs all N): a Python loop over the N pairs (what rest.py does),
torch.func.vmap over the stacked pairs, and one batched matrix product per layer over the stacked weights; all three
must agree.

With --baseline, the same run is then timed with that git revision's rest.py (its own whole tree, so its own runs.py
and mazes.py) and with this one, alternately (baseline, this, this, baseline, ...), --repeats times each. Every timed
run is a process of its own that pays the one-time costs (imports, torch.optim's first step, which imports
torch._dynamo) before it starts its clock around main(). --baseline-flags says how the baseline spells the same run
where its flags differ from this rest.py's (above: DIAYN-i as `--algo diayn --skill-nets independent`). Prints every
run's env-steps/s and this rest.py's speed over the baseline's: the mean over the alternating pairs, with its standard
deviation and range.
"""

import json
import os
import shlex
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Annotated, Optional
from unittest import mock

# Every timed run starts from the environment this process was started with: rest.py (or what it imports) may set
# variables for its own process when it loads, and each version of it sets its own.
ENVIRONMENT = dict(os.environ)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import rest  # noqa: E402
import runs  # noqa: E402  (before numpy and torch, as in `python rest.py`)
import numpy as np  # noqa: E402
import torch  # noqa: E402
from runs import parse, unset  # noqa: E402
from studies.plumbing.runner import flags_of  # noqa: E402

# One timed run in a process of its own: the rest.py of the tree in argv[1] with its own command line (argv[2:]).
# Prints, as its last line, the run's env steps, the wall seconds of main(), the seconds of its evaluations in them,
# the torch threads it ran with and its numerical code paths (eval.json's; None for a rest.py that records none).
CHILD = """
import json, os, sys, time
folder = sys.argv[1]
sys.path.insert(0, folder)
sys.argv = [os.path.join(folder, "rest.py"), *sys.argv[2:]]
import rest
import torch.utils.tensorboard  # noqa: F401  (main imports it on first use)
args = rest.tyro.cli(rest.Args)
warm = rest.torch.zeros(1, requires_grad=True)
warm.grad = rest.torch.zeros(1)
rest.torch.optim.Adam([warm]).step()  # torch.optim's first step imports torch._dynamo: before the clock
evaluation, evaluate = [0.0], rest.evaluate

def timed_evaluate(*args, **kwargs):
    start = time.perf_counter()
    try:
        return evaluate(*args, **kwargs)
    finally:
        evaluation[0] += time.perf_counter() - start

rest.evaluate = timed_evaluate
start = time.perf_counter()
result = rest.main(args)
wall = time.perf_counter() - start
print(json.dumps(dict(env_steps=result["env_steps"], wall=wall, evaluation=evaluation[0],
                      threads=rest.torch.get_num_threads(), code_paths=result.get("code_paths"))))
"""


# The parts of a run whose wall time the split reports, by the rest.py function (or method) that does each.
PARTS = ("rollouts (collect_rollout)", "PPO iterations (ppo_iteration)", "reward-model fits (reward_model.fit)",
         "evaluation (evaluate)")


@dataclass
class Options:
    algo: str = "rest"  # a row of rest.ALGORITHMS
    env_id: str = "DoorMaze-v0"
    num_skills: int = 10  # N
    total_timesteps: int = 400_000  # env steps of every run, ReST's initial RND phase included
    seed: int = 1
    baseline: Annotated[Optional[str], unset("none", "REVISION")] = None
    """a git revision whose rest.py is timed side by side with this one"""
    baseline_flags: Annotated[Optional[str], unset(
        "this run's --env-id, --algo, --num-skills, --total-timesteps, --seed and --flags", "FLAGS")] = None
    """the same run in the baseline's rest.py flags, one quoted string"""
    repeats: int = 2  # runs of each version, alternating, with --baseline
    flags: str = ""  # further rest.py flags of every run (of both versions), one quoted string


def warm_up():
    """The one-time costs a process pays inside its first training run: torch.optim's first step, TensorBoard."""
    import torch.utils.tensorboard  # noqa: F401
    parameter = torch.zeros(1, requires_grad=True)
    parameter.grad = torch.zeros(1)
    torch.optim.Adam([parameter]).step()


def training_split(args):
    """env steps and wall time of rest.main(args) in this process, and the seconds spent in each part (the initial
    RND phase's rollouts and fits included)."""
    seconds, (rollouts, ppo, fits, evaluation) = dict.fromkeys(PARTS, 0.0), PARTS

    def timed(part, function):
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                seconds[part] += time.perf_counter() - start
        return wrapper

    def new_training_state(*args, **kwargs):  # the fit of whichever RewardModel the algorithm's row names
        training = original_new_training_state(*args, **kwargs)
        training.reward_model.fit = timed(fits, training.reward_model.fit)
        return training

    original_new_training_state = rest.new_training_state
    with mock.patch.multiple(rest, new_training_state=new_training_state,
                             collect_rollout=timed(rollouts, rest.collect_rollout),
                             ppo_iteration=timed(ppo, rest.ppo_iteration),
                             evaluate=timed(evaluation, rest.evaluate)):
        start = time.perf_counter()
        result = rest.main(args)
        wall = time.perf_counter() - start
    return result["env_steps"], wall, seconds


def baseline_tree(revision, folder):
    """The whole tree of git revision `revision`, extracted into `folder`."""
    archive = subprocess.run(["git", "-C", ROOT, "archive", revision], capture_output=True)
    if archive.returncode:  # refused as rest.py refuses a value: one line, exit status 2
        print(f"{os.path.basename(sys.argv[0])}: error: --baseline {revision!r}: "
              f"{archive.stderr.decode().strip().splitlines()[-1]}", file=sys.stderr)
        sys.exit(2)
    subprocess.run(["tar", "-x", "-C", folder], input=archive.stdout, check=True)
    return folder


def timed_run(folder, flags):
    """One training run of the rest.py in `folder` with rest.py flags `flags` (a string), in a process of its own,
    evaluated only at its end: its env_steps, wall (seconds of main()), evaluation (seconds of it in evaluate) and
    threads (torch's)."""
    with tempfile.TemporaryDirectory() as runs:
        ran = subprocess.run([sys.executable, "-c", CHILD, folder, *shlex.split(flags), "--runs-dir", runs,
                              "--run-name", "run", "--eval-every-rounds", "1000000"], capture_output=True, text=True,
                             env=ENVIRONMENT)
    if ran.returncode:
        sys.exit(f"{ran.stderr[-2000:]}\n{os.path.basename(sys.argv[0])}: error: the run {flags!r} of {folder} "
                 "failed (above)")
    return json.loads(ran.stdout.splitlines()[-1])


def side_by_side(tree, flags, baseline_flags, repeats, speed):
    """env-steps/s (speed(timed_run)) of `repeats` runs each of this rest.py and of the one in `tree`, alternating
    which goes first, so that a change of the machine's load hits both alike."""
    speeds = {"this": [], "baseline": []}
    sides = (("baseline", tree, baseline_flags), ("this", ROOT, flags))
    for repeat in range(repeats):
        for side, folder, side_flags in (sides if repeat % 2 == 0 else sides[::-1]):
            speeds[side].append(speed(timed_run(folder, side_flags)))
            print(f"  repeat {repeat + 1}, {side:<8} {speeds[side][-1]:>9,.0f} env-steps/s", flush=True)
    return speeds


def print_ratio(revision, speeds):
    """This rest.py's speed over the baseline's, pair by pair: the mean, its standard deviation and range."""
    ratios = np.array(speeds["this"]) / np.array(speeds["baseline"])
    print(f"  this rest.py / {revision}'s: {ratios.mean():.3f}x +- {ratios.std():.3f} (mean +- std over "
          f"{len(ratios)} alternating pairs; {ratios.min():.3f}x to {ratios.max():.3f}x)")


def stacked_bmm_errors(rnds, obs):
    """Every pair's error with each layer of the N pairs as one batched matrix product."""
    def layer(x, pick):  # x [N, B, in] -> [N, B, out], layer pick(rnd) of every pair
        weight = torch.stack([pick(rnd).weight for rnd in rnds]).transpose(1, 2)
        return torch.baddbmm(torch.stack([pick(rnd).bias for rnd in rnds])[:, None], x, weight)
    x = torch.stack([rnd.obs_rms.normalize(obs, clip=5.0) for rnd in rnds])
    target = layer(layer(x, lambda rnd: rnd.target_in).sin(), lambda rnd: rnd.target_out)
    hidden = layer(layer(x, lambda rnd: rnd.predictor[0]).relu(), lambda rnd: rnd.predictor[2]).relu()
    return ((layer(hidden, lambda rnd: rnd.predictor[4]) - target) ** 2).sum(-1)


def error_options(num_skills, batch, repeats=50):
    rnds = [rest.RNDPair(2, 64, 16, 3.0, "sum") for _ in range(num_skills)]
    obs = torch.rand(batch, 2)
    wrapped = [_ErrorOf(r) for r in rnds]
    params, buffers = torch.func.stack_module_state(wrapped)

    def vmapped():
        return torch.vmap(lambda p, b: torch.func.functional_call(wrapped[0], (p, b), (obs,)))(params, buffers)

    options = {"loop over N pairs (rest.py)": lambda: torch.stack([r.rnd_error(obs) for r in rnds]),
               "torch.func.vmap": vmapped,
               "stacked bmm": lambda: stacked_bmm_errors(rnds, obs)}
    reference = torch.stack([r.rnd_error(obs) for r in rnds])
    timings = {name: float("inf") for name in options}
    with torch.no_grad():
        for name, fn in options.items():
            assert torch.allclose(fn(), reference, rtol=1e-4, atol=1e-5), name
        for _ in range(repeats):  # interleaved, best of `repeats`: the least disturbed by other load
            for name, fn in options.items():
                start = time.perf_counter()
                fn()
                timings[name] = min(timings[name], time.perf_counter() - start)
    return timings


class _ErrorOf(torch.nn.Module):
    """A module whose forward is an RND pair's error, for functional_call under vmap."""

    def __init__(self, rnd):
        super().__init__()
        self.rnd = rnd

    def forward(self, obs):
        return self.rnd.rnd_error(obs)


def main(options):
    flags = shlex.join(["--env-id", options.env_id, "--algo", options.algo, "--num-skills", str(options.num_skills),
                        "--total-timesteps", str(options.total_timesteps), "--seed", str(options.seed),
                        *flags_of(options.flags, "--flags")])
    flags_of(options.baseline_flags or "", "--baseline-flags")  # quoting only: its values are the baseline's
    with tempfile.TemporaryDirectory() as work:
        tree = baseline_tree(options.baseline, work) if options.baseline else None  # a bad revision fails first
        with tempfile.TemporaryDirectory() as runs:
            args = parse(rest.Args, [*shlex.split(flags), "--runs-dir", runs, "--run-name", "run",
                                     "--eval-every-rounds", "1000000"])
            label = rest.algorithm(rest.resolve_args(args)).label  # an unknown --algo fails here, in one line
            print(f"{label} on {options.env_id}, {options.total_timesteps:,} env steps: {flags}", flush=True)
            warm_up()
            env_steps, wall, seconds = training_split(args)
        print(f"end to end: {env_steps / wall:,.0f} env-steps/s ({wall:.1f} s; torch threads "
              f"{torch.get_num_threads()})")
        seconds["the rest (rewards, checkpoints, logging)"] = wall - sum(seconds.values())
        for part, spent in seconds.items():
            print(f"  {part:<40} {spent:7.2f} s  {100 * spent / wall:5.1f}% of wall")
        if tree:
            print(f"against {options.baseline}'s rest.py, each run in a process of its own"
                  + (f" (baseline: {options.baseline_flags})" if options.baseline_flags else ""), flush=True)
            speeds = side_by_side(tree, flags, options.baseline_flags or flags, options.repeats,
                                  lambda run: run["env_steps"] / run["wall"])
            print_ratio(options.baseline, speeds)
    print(f"every skill's RND error on one rollout (N = {options.num_skills}, 3200 states):")
    for name, seconds in error_options(options.num_skills, 3200).items():
        print(f"  {name:<28} {1000 * seconds:6.2f} ms")


if __name__ == "__main__":
    main(runs.parse(Options, sys.argv[1:], description=__doc__))
