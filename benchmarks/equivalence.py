"""Does another rest.py train the same networks as this one? Both from the same seed, a few PPO iterations.

    git show 66d2b5d:rest.py > /tmp/old_rest.py
    python benchmarks/equivalence.py --baseline /tmp/old_rest.py                      # Hopper-v4, --algo ppo, 3 iterations
    python benchmarks/equivalence.py --baseline /tmp/old_rest.py --env-id DoorMaze-v0 --algo rest

A speed-up that only changes rounding (numpy instead of torch for acting, a closed-form log-probability)
leaves every parameter equal to float32 rounding after a few iterations; a change of the algorithm does
not. Prints, per tensor of the first network's state, the largest difference and the largest magnitude.
Over longer runs rounding differences grow (MuJoCo is chaotic): the same seed then follows another,
equally likely trajectory.
"""

import argparse
import os
import sys
import tempfile

import torch

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from train_sps import load_baseline  # noqa: E402  (benchmarks/ is this script's own folder on sys.path)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--baseline", required=True, help="the other rest.py")
    parser.add_argument("--env-id", default="Hopper-v4")
    parser.add_argument("--algo", default="ppo")
    parser.add_argument("--iterations", type=int, default=3, help="PPO iterations after the initial RND phase")
    parser.add_argument("--seed", type=int, default=1)
    options = parser.parse_args()
    flags = dict(num_envs=1, num_steps=2048, num_minibatches=32, update_epochs=10, anneal_lr=True) \
        if options.algo == "ppo" else {}
    states = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, path in (("baseline", options.baseline), ("this", os.path.join(ROOT, "rest.py"))):
            module = load_baseline(path)
            args = module.resolve_args(module.Args(env_id=options.env_id, algo=options.algo, seed=options.seed,
                                                   run_name=os.path.join(folder, name), eval_every_rounds=10**6,
                                                   **flags))
            rounds = 0 if args.algo == "ppo" else args.num_skills  # ReST's initial RND phase
            args.total_timesteps = (options.iterations + rounds) * args.num_envs * args.num_steps
            module.main(args)
            states[name] = torch.load(os.path.join(folder, name, "checkpoint.pt"), weights_only=False)["modules"][0]
    worst = 0.0
    print(f"{options.env_id} --algo {options.algo}, seed {options.seed}, {options.iterations} PPO iterations; "
          "first network, max |this - baseline| and max |value|:")
    for key, value in states["this"].items():
        difference = float((value.double() - states["baseline"][key].double()).abs().max())
        worst = max(worst, difference)
        print(f"  {key:<24} {difference:10.3g} {float(value.double().abs().max()):10.3g}")
    print(f"largest difference {worst:.3g}")
