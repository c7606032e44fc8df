"""The figure of a run's smallest distance between bodies over time, with the margin (docs/collision.md)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .monitor import CollisionRecord  # noqa: E402

__all__ = ["figure_distance"]


def figure_distance(record: CollisionRecord, title: str = ""):
    """Smallest distance d [m] over all pairs against t [s], the margin d_safe and contact (d = 0) as lines.

    Instants whose avoidance rows the solver gave up are marked. Returns the matplotlib figure.
    """
    fig, ax = plt.subplots(figsize=(8, 3.2))
    ax.plot(record.t, record.distance, lw=1.0, label="smallest distance over all pairs")
    ax.axhline(record.margin, color="tab:orange", ls="--", lw=1, label=f"margin d_safe = {record.margin:g} m")
    ax.axhline(0.0, color="k", lw=0.8, label="contact (d = 0)")
    given = np.flatnonzero(record.given_up > 0)
    if given.size:
        ax.plot(record.t[given], record.distance[given], "rx", ms=4, label="rows given up")
    if len(record.t) and record.pair_names:
        i = int(np.argmin(record.distance))
        ax.plot([record.t[i]], [record.distance[i]], "o", color="tab:red", ms=5,
                label=f"min {record.distance[i]:.4g} m ({record.pair_names[int(record.pair[i])]})")  # fmt: skip
    ax.set_xlabel("t [s]")
    ax.set_ylabel("d [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
