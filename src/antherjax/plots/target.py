"""Where a result's `.plot()` draws: on Axes the user gives, or on a new figure that is
also written to a file when the first argument is a file name (`res.plot("fit.png")`)."""

from __future__ import annotations

import os


def axes_and_path(ax):
    """Split `.plot()`'s first argument into (Axes or None, file name or None)."""
    if isinstance(ax, (str, os.PathLike)):
        return None, os.fspath(ax)
    return ax, None


def write(drawn, path: str | None):
    """Write the figure of `drawn` (Axes or Figure) to `path`, if one was given; returns
    `drawn`."""
    if path is not None:
        fig = getattr(drawn, "figure", drawn)
        fig.savefig(path, dpi=150, bbox_inches="tight")
    return drawn
