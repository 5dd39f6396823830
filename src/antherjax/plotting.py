"""Matplotlib figures of anther-wall configurations (colours as in the paper's Fig. 2)."""

from __future__ import annotations

import numpy as np

#: Paper's colours: case I green, case II red, case III blue.
CASE_COLOURS = {"I": "tab:green", "II": "tab:red", "III": "tab:blue"}


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5, 5))
    return ax


def plot_equilibrium(eq, ax=None, *, mirror: bool = True, n: int = 201, **kwargs):
    """Draw one equilibrium: the wall, and with `mirror` its image across x = 0.

    **Arguments:**

    - `eq`: an [`antherjax.Equilibrium`][].
    - `ax`: matplotlib Axes (a new figure if None).
    - `mirror`: also draw the other locule of the pair.
    - `kwargs`: passed to `Axes.plot` (default colour by case).

    **Returns:** the Axes.
    """
    ax = _axes(ax)
    shape = eq.shape(n)
    x, y = np.asarray(shape.x), np.asarray(shape.y)
    kwargs.setdefault("color", CASE_COLOURS[eq.case])
    kwargs.setdefault("lw", 1.5)
    (line,) = ax.plot(x, y, **kwargs)
    if mirror:
        kwargs.pop("label", None)
        kwargs["color"] = line.get_color()
        ax.plot(-x, y, **kwargs)
    x0 = float(eq.params.x0)
    ax.plot([-x0 if mirror else 0.0, x0], [0.0, 0.0], color="0.3", lw=2.5, solid_capstyle="butt")
    ax.set_aspect("equal")
    ax.set_xlabel("x / L0")
    ax.set_ylabel("y / L0")
    return ax


def plot_configurations(equilibria, ax=None, *, title: str | None = None):
    """Fig. 2a-style panel: a sequence of equilibria, both locules, coloured by case."""
    ax = _axes(ax)
    seen = set()
    for eq in equilibria:
        case = eq.case
        label = f"case {case}" if case not in seen else None
        seen.add(case)
        plot_equilibrium(eq, ax=ax, label=label, lw=1.0)
    ax.axvline(0.0, color="0.7", lw=0.6, ls=":")
    ax.legend(loc="lower right", fontsize=8)
    if title:
        ax.set_title(title)
    return ax
