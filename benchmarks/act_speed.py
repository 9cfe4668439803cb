"""Acting in a rollout: torch's Skill.act against rest.py's numpy ActingCopy, side by side.

    python benchmarks/act_speed.py

For the batch sizes rest.py acts on (1 env: CleanRL's MuJoCo settings; 8: rest.py's MuJoCo default;
20: an evaluation; 64: a maze rollout), one skill's action, log-probability and value, drawn with
the same generator, timed interleaved (best of --repeats blocks of --calls calls each), and the
ratio printed. Both must agree to rounding before they are timed.
"""

import argparse
import os
import sys
import time

import gymnasium as gym
import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
import rest  # noqa: E402

CASES = [(1, "Hopper-v4"), (8, "Hopper-v4"), (20, "DoorMaze-v0"), (64, "DoorMaze-v0")]


def one_case(num_envs, env_id, calls, repeats):
    torch.manual_seed(0)
    args = rest.resolve_args(rest.Args(env_id=env_id))
    envs = rest.make_envs(args, 1)
    views = rest.Views(rest.env_family(env_id), envs.single_observation_space)
    dim = views.encode(envs.single_observation_space.sample()[None])[:, views.policy].shape[1]
    state = rest.new_state(args, dim, 2, envs.single_action_space, "cpu")
    envs.close()
    obs, z = torch.rand(num_envs, dim), torch.zeros(num_envs, dtype=torch.int64)
    copy = rest.ActingCopy(args, state["skills"], 0)
    ours = copy.act(obs.numpy(), z.numpy(), torch.Generator().manual_seed(1))
    theirs = rest.act(args, state, obs, z, torch.Generator().manual_seed(1))
    for a, b in zip(ours, theirs):
        assert np.allclose(a, b if isinstance(b, np.ndarray) else b.numpy(), atol=1e-5)
    generator = torch.Generator().manual_seed(2)
    options = {"torch Skill.act": lambda: rest.act(args, state, obs, z, generator),
               "numpy ActingCopy": lambda: copy.act(obs.numpy(), z.numpy(), generator)}
    best = {name: float("inf") for name in options}
    for _ in range(repeats):
        for name, fn in options.items():
            start = time.perf_counter()
            for _ in range(calls):
                fn()
            best[name] = min(best[name], (time.perf_counter() - start) / calls)
    return best


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--calls", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=5)
    options = parser.parse_args()
    torch.set_num_threads(rest.Args.threads)
    print(f"one skill acting, torch threads {rest.Args.threads}; microseconds per call (best of {options.repeats})")
    for num_envs, env_id in CASES:
        best = one_case(num_envs, env_id, options.calls, options.repeats)
        torch_us, numpy_us = (1e6 * best[k] for k in ("torch Skill.act", "numpy ActingCopy"))
        print(f"  {num_envs:3d} envs ({env_id:<11}) torch {torch_us:6.1f}  numpy {numpy_us:6.1f}  "
              f"{torch_us / numpy_us:4.1f}x")
