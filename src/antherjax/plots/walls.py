"""Matplotlib figures of anther-wall configurations (colours as in the paper's Fig. 2)."""

from __future__ import annotations

import math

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


def _arrow(ax, lam, y, colour, ls, frac=0.5, offset=0.0):
    """An arrowhead along a polyline at fraction `frac` of its points, shifted by `offset` in y
    (the rehydration arrows run beside the curve, as the paper's dashed arrows do)."""
    lam, y = np.asarray(lam), np.asarray(y) + offset
    if len(lam) < 3:
        return
    i = int(np.clip(frac * (len(lam) - 1), 0, len(lam) - 2))
    ax.annotate(
        "", xy=(lam[i + 1], y[i + 1]), xytext=(lam[i], y[i]),
        arrowprops=dict(arrowstyle="-|>", color=colour, lw=1.0, ls=ls, mutation_scale=14),
    )


def plot_bifurcation(diagram, ax=None, *, paths: bool = True, colours=None, grey: bool = False,
                     label_prefix: str = ""):
    """Fig. 2b: y at the symmetry line against λ0⁺.

    Stable branches solid, unstable dashed, a colour per case (I green, II red, III blue);
    with `paths`, black arrows for the dehydration path (solid) and the rehydration path
    (dashed), and the jumps at the snap-through and the fold. `grey` draws every branch in grey
    (the wild-type reference of Fig. 3).

    **Returns:** the Axes.
    """
    ax = _axes(ax)
    colours = dict(CASE_COLOURS if colours is None else colours)
    if grey:
        colours = {k: "0.65" for k in colours}
    for case, branch in diagram.branches.items():
        lam, y, stable = branch.lambda_plus, branch.y_symmetry, branch.stable
        if case == "III":
            # Two pieces: open (below the opening) and coiled (above the release).
            gap = np.where(np.diff(lam) > 0.05)[0]
            lam, y = np.insert(lam, gap + 1, np.nan), np.insert(y, gap + 1, np.nan)
            ax.plot(lam, y, color=colours[case], lw=1.8, label=f"{label_prefix}case III")
            continue
        for mask, ls, tag in ((stable, "-", ""), (~stable, "--", " (unstable)")):
            if not np.any(mask):
                continue
            # Keep the curve connected where stability changes (shared end point).
            idx = np.where(mask)[0]
            idx = np.unique(np.clip(np.concatenate([idx, idx + 1]), 0, len(lam) - 1))
            idx = idx[mask[idx] | np.roll(mask, 1)[idx]]
            ax.plot(lam[idx], y[idx], color=colours[case], ls=ls, lw=1.8,
                    label=f"{label_prefix}case {case}{tag}")
    if paths and not grey:
        for seg_lam, seg_y, case in diagram.dehydration_path():
            if case == "jump":
                ax.annotate("", xy=(seg_lam[1], seg_y[1]), xytext=(seg_lam[0], seg_y[0]),
                            arrowprops=dict(arrowstyle="-|>", color="k", lw=1.0))
            else:
                _arrow(ax, seg_lam, seg_y, "k", "-")
        for seg_lam, seg_y, case in diagram.rehydration_path():
            if case == "jump":
                ax.annotate("", xy=(seg_lam[1], seg_y[1]), xytext=(seg_lam[0], seg_y[0]),
                            arrowprops=dict(arrowstyle="-|>", color="k", lw=1.0, ls="--"))
            else:
                _arrow(ax, seg_lam, seg_y, "k", "--", frac=0.6, offset=-0.04)
    hi, lo = diagram.lambda_range
    ax.set_xlim(lo, hi)
    ax.set_xlabel("λ0⁺ (epidermal resting stretch; falls with dehydration)")
    ax.set_ylabel("y at the symmetry line / L0")
    return ax


def plot_transitions(transitions, ax=None):
    """Mark the transitions on a λ0⁺ axis: a labelled vertical line at each of the opening,
    snap-through, fold (dashed) and release that exists.

    **Arguments:** `transitions`, an [`antherjax.Transitions`][]; `ax`, matplotlib Axes (a
    new figure if None).

    **Returns:** the Axes.
    """
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 1.8))
    styles = {"opening": "tab:blue", "snap_through": "tab:red", "fold": "tab:red",
              "release": "tab:green"}
    for name, colour in styles.items():
        value = float(getattr(transitions, name))
        if math.isfinite(value):
            ax.axvline(value, color=colour, ls="--" if name == "fold" else "-", lw=1.2)
            ax.annotate(f"{name.replace('_', '-')}\n{value:.4f}", (value, 0.5),
                        xycoords=("data", "axes fraction"), fontsize=7, ha="center",
                        bbox=dict(fc="w", ec="none", alpha=0.8))
    ax.set_yticks([])
    ax.set_xlabel("λ0⁺")
    return ax
