"""What the studies' figures share: matplotlib without a display, a figure saved and closed, a curve with its band."""

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt  # noqa: E402

__all__ = ["band", "plt", "save"]


def save(fig, path, dpi=100):
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def band(ax, steps, points, colour, label):
    """A curve of intervals (stats.interval's): the mean as a line, shaded its 95% interval."""
    ax.plot(steps, [p["mean"] for p in points], color=colour, label=label, lw=1.2)
    ax.fill_between(steps, [p["ci95"][0] for p in points], [p["ci95"][1] for p in points], color=colour, alpha=0.2,
                    lw=0)
