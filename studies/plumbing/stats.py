"""Interval estimates over seeds, as rliable-style reporting does: the mean with a 95% percentile-bootstrap
confidence interval, the probability of improvement of one algorithm over another, and their Markdown cells."""

import numpy as np


def bootstrap_ci(values, confidence=0.95, resamples=10_000, seed=0):
    """(mean, low, high): the mean of per-seed values and a percentile-bootstrap interval for it, from `resamples`
    resamples of the seeds with replacement. One seed gives a zero-width interval: it says nothing about spread."""
    values = np.asarray(values, dtype=np.float64)
    if values.ndim != 1 or len(values) == 0 or not np.isfinite(values).all():
        raise ValueError(f"bootstrap_ci needs a non-empty list of finite per-seed values, got {values.tolist()}")
    means = np.random.default_rng(seed).choice(values, (resamples, len(values))).mean(1)
    tail = (1 - confidence) / 2 * 100
    low, high = np.percentile(means, [tail, 100 - tail])
    return float(values.mean()), float(low), float(high)


def probability_of_improvement(a, b):
    """P(X > Y) for X drawn from the per-seed values `a` and Y from `b`, ties counting half: the share of seed pairs
    in which the first algorithm scores higher (0.5: no difference)."""
    a, b = np.asarray(a, dtype=np.float64)[:, None], np.asarray(b, dtype=np.float64)[None, :]
    if a.size == 0 or b.size == 0:
        raise ValueError("probability_of_improvement needs per-seed values of both algorithms")
    return float(((a > b) + 0.5 * (a == b)).mean())


def interval(values):
    """The JSON form of bootstrap_ci: per-seed values, mean and its 95% interval."""
    mean, low, high = bootstrap_ci(values)
    return dict(per_seed=[float(v) for v in values], mean=mean, ci95=[low, high])


# ----------------------------------------------------------------------------- the tables' cells
def cell(stats, digits, best=False):
    """An interval as a table shows it, `mean [low, high]`, the mean in bold where it is the best of its column."""
    low, high = stats["ci95"]
    mean = f"{stats['mean']:.{digits}f}"
    return f"{f'**{mean}**' if best else mean} [{low:.{digits}f}, {high:.{digits}f}]"


def fewer_seeds(seeds, most):
    """What a cell of fewer seeds than its table's most (a study under way) adds: how many it has."""
    return f" ({seeds} seed{'s' * (seeds > 1)})" if seeds < most else ""


def markdown(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])
