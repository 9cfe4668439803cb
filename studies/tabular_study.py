"""Beyond the paper's one example: how often does ReST cover more states than parallel training?

Sections 3.1-3.2 argue with a single 2x2 world. This study runs the same exact tabular model
(gridworld.py: perfect discriminator for the parallel paradigm, perfect RND and Eq. 7 for ReST, exact
best responses, ties keep the incumbent) on many random small worlds. The first rollouts are random
walks with uniform actions, as Algorithm 1 starts every skill as a copy of one random policy; both
paradigms start from the same first rollouts. Coverage is the paper's state coverage, over all states.

    python studies/tabular_study.py                 # the default study: 2,000 worlds per family
    python studies/tabular_study.py --worlds 100    # 100 per family

Prints one table row per family of worlds and saves a histogram of the coverage gain (ReST minus
parallel, in states) to results/tabular_study.png and the figures to results/tabular_study.json.
"""

import itertools
import math
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
import code_paths  # noqa: E402  (before numpy: its kernels fixed, as in rest.py)
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from gridworld import MOVES, GridWorld, actions_to_path, train_parallel, train_rest  # noqa: E402
from runs import git_blob  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import plt, save  # noqa: E402


# Families of worlds: (name, rows, cols, num_skills, horizons, chance of a wall on each edge, start or None = random).
FAMILIES = (
    ("2x2, N=2, H=2, every first-rollout pair", 2, 2, 2, (2,), 0.0, 0),
    ("3x3, N=3, H=3-5, start corner", 3, 3, 3, (3, 4, 5), 0.0, 0),
    ("3x3, N=3, H=3-5, start centre", 3, 3, 3, (3, 4, 5), 0.0, 4),
    ("3x3 random walls, N=3, H=3-5", 3, 3, 3, (3, 4, 5), 0.25, None),
    ("4x4 random walls, N=4, H=4-6", 4, 4, 4, (4, 5, 6), 0.25, None),
)


def random_world(rng, rows, cols, horizons, wall_chance, start):
    """A grid whose every edge between neighbouring cells is walled with probability `wall_chance`."""
    n = rows * cols
    edges = [(s, s + 1) for s in range(n) if (s + 1) % cols] + [(s, s + cols) for s in range(n - cols)]
    walls = frozenset(edge for edge in edges if rng.random() < wall_chance)
    start = int(rng.integers(n)) if start is None else start
    return GridWorld(rows, cols, start, int(rng.choice(horizons)), walls)


def random_rollout(rng, world):
    """A first rollout of a uniformly random policy over stay, up, down, left, right."""
    return actions_to_path(world, rng.integers(0, len(MOVES), size=world.horizon))


def cases(family, num_worlds, rng):
    """(world, first rollouts) pairs: every pair of first rollouts for the paper's 2x2 world, random ones otherwise."""
    name, rows, cols, num_skills, horizons, wall_chance, start = family
    if (rows, cols, num_skills, horizons, wall_chance) == (2, 2, 2, (2,), 0.0):
        world = GridWorld()
        paths = [tuple(int(s) for s in p) for p in world.legal_paths]
        return [(world, list(pair)) for pair in itertools.product(paths, repeat=2)]
    worlds = [random_world(rng, rows, cols, horizons, wall_chance, start) for _ in range(num_worlds)]
    return [(world, [random_rollout(rng, world) for _ in range(num_skills)]) for world in worlds]


def study(family, num_worlds, rng, alpha, hard_min, max_rounds):
    """Run both paradigms from the same first rollouts on each world; return per-world outcomes."""
    outcomes = []
    for world, init in cases(family, num_worlds, rng):
        parallel = train_parallel(world, init, max_rounds)
        rest = train_rest(world, init, alpha, hard_min=hard_min, max_rounds=max_rounds)
        outcomes.append({
            "n_states": world.n_states,
            "parallel": parallel.coverage, "rest": rest.coverage,
            "gain": round((rest.coverage - parallel.coverage) * world.n_states),  # in states
            "parallel_converged": parallel.status == "converged", "rest_converged": rest.status == "converged",
            "parallel_rounds": parallel.rounds, "rest_rounds": rest.rounds,
        })
    return outcomes


def summarise(outcomes):
    gain = np.array([o["gain"] for o in outcomes])
    return {
        "worlds": len(outcomes),
        "rest_more": float(np.mean(gain > 0)), "tie": float(np.mean(gain == 0)),
        "parallel_more": float(np.mean(gain < 0)),
        "coverage_parallel": float(np.mean([o["parallel"] for o in outcomes])),
        "coverage_rest": float(np.mean([o["rest"] for o in outcomes])),
        "mean_gain_states": float(gain.mean()), "max_gain_states": int(gain.max()), "max_loss_states": int(-gain.min()),
        "parallel_not_converged": int(sum(not o["parallel_converged"] for o in outcomes)),
        "rest_not_converged": int(sum(not o["rest_converged"] for o in outcomes)),
        "mean_rounds_parallel": float(np.mean([o["parallel_rounds"] for o in outcomes])),
        "mean_rounds_rest": float(np.mean([o["rest_rounds"] for o in outcomes])),
    }


@dataclass
class Args:
    worlds: int = 2000
    """random worlds per family (the 2x2 family is exhaustive)"""
    seed: int = 0
    """seed of the worlds and first rollouts"""
    alpha: float = 1.0
    """temperature of Eq. 7"""
    hard_min: bool = False
    """ReST with Eq. 6's hard minimum instead of Eq. 7"""
    max_rounds: int = 100
    """rounds before a run counts as not converged"""
    out: str = str(ROOT / "results" / "tabular_study.png")
    """histogram PNG (its numbers beside it as .json)"""


def main(args):
    bad = [f"--{name.replace('_', '-')} {value} (must be {rule})" for name, value, rule, ok in (
        ("worlds", args.worlds, "at least 1", args.worlds >= 1),
        ("alpha", args.alpha, "positive and finite", 0 < args.alpha < math.inf),
        ("max_rounds", args.max_rounds, "at least 1", args.max_rounds >= 1),
        ("seed", args.seed, "at least 0", args.seed >= 0)) if not ok]
    if bad:
        runner.refuse(f"tabular_study.py: error: {bad[0]}")

    rng, started = np.random.default_rng(args.seed), time.time()
    results = {family[0]: study(family, args.worlds, rng, args.alpha, args.hard_min, args.max_rounds)
               for family in FAMILIES}
    summaries = {name: summarise(outcomes) for name, outcomes in results.items()}

    reward = "Eq. 6 (hard min)" if args.hard_min else f"Eq. 7, alpha {args.alpha:g}"
    print(f"ReST ({reward}, r = 1) against parallel training (Eq. 3), seed {args.seed}. SC = mean state coverage;")
    print("gain = ReST's coverage minus parallel's, in states; 'no fixed point' = cycles or max rounds, par / ReST")
    columns = ("worlds", "n", "ReST more", "tie", "par. more", "SC par.", "SC ReST", "mean gain", "max +/-",
               "no fixed point", "mean rounds")
    widths = (42, 6, 10, 7, 10, 8, 8, 10, 8, 15, 13)
    print("".join(f"{c:<{w}}" if i == 0 else f"{c:>{w}}" for i, (c, w) in enumerate(zip(columns, widths))))
    for name, s in summaries.items():
        cells = (name, s["worlds"], f"{s['rest_more']:.1%}", f"{s['tie']:.1%}", f"{s['parallel_more']:.1%}",
                 f"{s['coverage_parallel']:.3f}", f"{s['coverage_rest']:.3f}", f"{s['mean_gain_states']:+.2f}",
                 f"+{s['max_gain_states']}/-{s['max_loss_states']}",
                 f"{s['parallel_not_converged']} / {s['rest_not_converged']}",
                 f"{s['mean_rounds_parallel']:.2f} / {s['mean_rounds_rest']:.2f}")
        print("".join(f"{c:<{w}}" if i == 0 else f"{c:>{w}}" for i, (c, w) in enumerate(zip(cells, widths))))
    print(f"({time.time() - started:.0f} s)")

    figure, axes = plt.subplots(1, len(results), figsize=(3.2 * len(results), 3.0), sharey=True)
    for axis, (name, outcomes) in zip(axes, results.items()):
        gains, counts = np.unique([o["gain"] for o in outcomes], return_counts=True)
        colours = ["tab:red" if g < 0 else "tab:gray" if g == 0 else "tab:green" for g in gains]
        axis.bar(gains, counts / len(outcomes), width=0.9, color=colours, edgecolor="black")
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
        axis.set_title(name.replace(", ", "\n", 1), fontsize=8)
        axis.set_xlabel("ReST coverage minus parallel (states)", fontsize=8)
    axes[0].set_ylabel("share of worlds")
    figure.suptitle(f"Exact tabular ReST ({reward}) vs parallel training, seed {args.seed}", fontsize=9)
    figure.tight_layout()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save(figure, out, dpi=120)
    settings = {key: value for key, value in asdict(args).items() if key != "out"}
    # the code that computed it: gridworld.py's git blob id, and the CPU code paths in use
    runner.write_json(str(out.with_suffix(".json")), {"args": settings, "gridworld_py": git_blob(
        ROOT / "gridworld.py"), "code_paths": code_paths.in_use(), "families": summaries})
    print(f"saved {out} and {out.with_suffix('.json')}")


if __name__ == "__main__":
    main(runner.cli(Args, description=__doc__.split("\n\n")[0]))
