"""How close rest.py's ReST training on MuJoCo comes to the physics' own speed, and against another version of rest.py.

    python benchmarks/mujoco_sps.py                          # Hopper-v4, N = 10, 61,440 env steps per run
    python benchmarks/mujoco_sps.py --env-id Walker2d-v4 --total-timesteps 81920
    python benchmarks/mujoco_sps.py --baseline HEAD~1        # and against that git revision's rest.py

Prints, measured one after the other:
  raw        the env stepped with random actions, one env, nothing else (the physical limit of one env), before
             and after the training runs (the machine's load may change between)
  cleanrl    ReST at CleanRL's PPO settings: 1 env, 2048 steps, 32 minibatches, 10 epochs
  defaults   ReST at rest.py's own MuJoCo defaults (rest.PRESETS["mujoco"])

and each training rate as a ratio to the raw rate. With --baseline, runs at rest.py's defaults then alternate between
that git revision's rest.py (its own whole tree, so its own runs.py and mazes.py) and this one (baseline, this, this,
baseline, ...), --repeats times each, and this rest.py's speed over the baseline's is printed: the mean over the
alternating pairs, with its standard deviation and range (--baseline-flags: how the baseline spells the same run).
Then the cost of stepping 8 envs: gymnasium's SyncVectorEnv (same-step autoreset, what rest.py uses) against 8 bare
envs stepped in a loop.

Every training run is a process of its own that pays the one-time costs (imports, torch.optim's first step) before
its clock starts (train_sps.timed_run). A training rate counts every env step of the run (the initial RND phase
included) over its wall time less its final evaluation (the same for every setting, and not training).
"""

import shlex
import sys
import tempfile
import time
from dataclasses import dataclass
from typing import Annotated, Optional

# First, from this script's own folder: train_sps keeps this process's environment for the timed runs, and imports
# rest.py before numpy and torch, as `python rest.py` does.
from train_sps import ROOT, baseline_tree, print_ratio, side_by_side, timed_run

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import rest  # noqa: E402
import runs  # noqa: E402
from runs import unset  # noqa: E402

CLEANRL = dict(num_envs=1, num_steps=2048, num_minibatches=32, update_epochs=10)


@dataclass
class Options:
    env_id: str = "Hopper-v4"
    num_skills: int = 10  # N
    total_timesteps: int = 61_440  # env steps of every training run, the initial RND phase included
    seed: int = 1
    baseline: Annotated[Optional[str], unset("none", "REVISION")] = None
    """a git revision whose rest.py is timed side by side with this one"""
    baseline_flags: Annotated[Optional[str], unset(
        "this run's --env-id, --algo rest, --num-skills, --total-timesteps and --seed", "FLAGS")] = None
    """the same run in the baseline's rest.py flags, one quoted string"""
    repeats: int = 2  # runs of each version, alternating, with --baseline


def raw_rate(env_id, steps, seed):
    env = gym.make(env_id, exclude_current_positions_from_observation=False)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    seconds = time.perf_counter() - start
    env.close()
    return steps / seconds


def vector_rates(env_id, num_envs, steps, seed, repeats=5):
    """env-steps/s of num_envs envs with random actions: SyncVectorEnv, and bare gym.make envs in a loop."""
    from gymnasium.vector import AutoresetMode
    kwargs = {"exclude_current_positions_from_observation": False}
    space = gym.make(env_id, **kwargs).action_space
    space.seed(seed)
    actions = [np.stack([space.sample() for _ in range(num_envs)]) for _ in range(steps)]
    sync = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync",
                        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP}, **kwargs)
    bare = [gym.make(env_id, **kwargs) for _ in range(num_envs)]

    def bare_step(action):
        for env, a in zip(bare, action):
            if any(env.step(a)[2:4]):
                env.reset()
    options = (("SyncVectorEnv", sync.reset, sync.step),
               ("bare envs", lambda seed: [e.reset(seed=seed) for e in bare], bare_step))
    for _, reset, _ in options:
        reset(seed=seed)
    rates = {name: 0.0 for name, _, _ in options}
    for _ in range(repeats):  # interleaved, best of `repeats`: the least disturbed by other load
        for name, _, step in options:
            start = time.perf_counter()
            for action in actions:
                step(action)
            rates[name] = max(rates[name], steps * num_envs / (time.perf_counter() - start))
    return rates


def training_rate(run):
    """env-steps/s of one timed run (train_sps.timed_run), its evaluation's time taken out."""
    return run["env_steps"] / (run["wall"] - run["evaluation"])


def main(options):
    words = ["--env-id", options.env_id, "--algo", "rest", "--num-skills", str(options.num_skills),
             "--total-timesteps", str(options.total_timesteps), "--seed", str(options.seed)]
    flags = shlex.join(words)
    cleanrl_flags = shlex.join(words + [word for key, value in CLEANRL.items()
                                        for word in (f"--{key.replace('_', '-')}", str(value))])
    defaults = {key: rest.PRESETS["mujoco"][key] for key in CLEANRL}
    with tempfile.TemporaryDirectory() as work:
        tree = baseline_tree(options.baseline, work) if options.baseline else None  # a bad revision fails first
        raw = raw_rate(options.env_id, 20_000, options.seed)
        cleanrl = training_rate(timed_run(ROOT, cleanrl_flags))
        own_run = timed_run(ROOT, flags)
        own = training_rate(own_run)
        raw_after = raw_rate(options.env_id, 20_000, options.seed)  # the machine's load may have changed
        raw, raw_before = float(np.mean([raw, raw_after])), raw
        print(f"{options.env_id}, N = {options.num_skills}, {options.total_timesteps:,} env steps per training run, "
              f"torch threads {own_run['threads']}")
        print(f"  raw env, random actions     {raw:8,.0f} env-steps/s  (before {raw_before:,.0f}, "
              f"after {raw_after:,.0f})")
        print(f"  ReST, CleanRL settings      {cleanrl:8,.0f} env-steps/s  {cleanrl / raw:.3f} of raw   {CLEANRL}")
        print(f"  ReST, rest.py defaults      {own:8,.0f} env-steps/s  {own / raw:.3f} of raw   {defaults}", flush=True)
        if tree:
            print(f"against {options.baseline}'s rest.py at rest.py's defaults, each run in a process of its own"
                  + (f" (baseline: {options.baseline_flags})" if options.baseline_flags else ""), flush=True)
            print_ratio(options.baseline, side_by_side(tree, flags, options.baseline_flags or flags, options.repeats,
                                                       training_rate))
    rates = vector_rates(options.env_id, 8, 500, options.seed)
    print("  8 envs, random actions: " + ", ".join(f"{name} {rate:,.0f}" for name, rate in rates.items()) +
          f" env-steps/s; SyncVectorEnv / bare time {rates['bare envs'] / rates['SyncVectorEnv']:.2f}x")


if __name__ == "__main__":
    main(runs.parse(Options, sys.argv[1:], description=__doc__))
