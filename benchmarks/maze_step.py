"""Env-steps per second of the native batched PointMazeVectorEnv beside gymnasium's SyncVectorEnv over
single PointMazeEnvs: same maze, same number of envs, same random actions, one process on one core.

    python benchmarks/maze_step.py --maze 9RoomMaze --num-envs 64

The two envs take turns, run after run, so that load from other processes hits both alike; each figure
is the median over `repeats` runs, the ratio the median of the runs' ratios.
"""

import os

for variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[variable] = "1"  # one core: set before numpy loads its BLAS

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from mazes import MAZES, PointMazeEnv, PointMazeVectorEnv  # noqa: E402
from runs import fail, parse  # noqa: E402


@dataclass
class Args:
    maze: str = "9RoomMaze"
    """the maze with the most walls is the slowest"""
    num_envs: int = 64
    steps: int = 2000
    """steps of the batched env per timed run (the SyncVectorEnv gets a tenth of them)"""
    repeats: int = 7


def run(envs, actions):
    """Env-steps/s of one pass through `actions` (steps, num_envs, 2)."""
    start = time.perf_counter()
    for action in actions:
        envs.step(action)
    return actions.shape[0] * actions.shape[1] / (time.perf_counter() - start)


def main(args):
    if args.maze not in MAZES or min(args.num_envs, args.repeats) < 1 or args.steps < 10 or args.num_envs > 4096 \
            or args.steps * args.num_envs > 10**8:  # the actions: 8 bytes an env step, at most 800 MB
        fail(f"--maze {args.maze!r} must be one of {', '.join(MAZES)}; --num-envs {args.num_envs} in [1, 4096], "
             f"--repeats {args.repeats} at least 1, --steps {args.steps} at least 10 and --steps x --num-envs at "
             "most 10^8")
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    actions = np.random.default_rng(0).uniform(-0.1, 0.1, (args.steps, args.num_envs, 2)).astype(np.float32)
    batched = PointMazeVectorEnv(args.num_envs, args.maze)
    single = SyncVectorEnv([lambda: PointMazeEnv(args.maze)] * args.num_envs, autoreset_mode=AutoresetMode.SAME_STEP)
    batched.reset(seed=0)
    single.reset(seed=0)
    rates = np.array([(run(batched, actions), run(single, actions[: args.steps // 10])) for _ in range(args.repeats)])
    print(f"{args.maze}, {args.num_envs} envs, one core: median of {args.repeats} interleaved runs (best in brackets)")
    print(f"  PointMazeVectorEnv           {np.median(rates[:, 0]):>10,.0f} env-steps/s  ({rates[:, 0].max():,.0f})")
    print(f"  SyncVectorEnv(PointMazeEnv)  {np.median(rates[:, 1]):>10,.0f} env-steps/s  ({rates[:, 1].max():,.0f})")
    print(f"  ratio                        {np.median(rates[:, 0] / rates[:, 1]):>10.1f}x")


if __name__ == "__main__":
    main(parse(Args, sys.argv[1:], description=__doc__))
