"""The tail every study in `fitting/` writes: how uncertain a spread of replicates is, and the
Markdown report itself."""

from __future__ import annotations

import os

import numpy as np


def spread_uncertainty(replicates: int) -> str:
    """The relative uncertainty of a standard deviation from `replicates` draws, ≈ 1/√(2n)."""
    return f"±{1 / np.sqrt(2 * replicates):.0%}"


def write_markdown(path: str, lines: list[str]) -> None:
    """Write `lines` to `path` (its folder created if needed)."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as fh:
        fh.write("\n".join(lines) + "\n")
