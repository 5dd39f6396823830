"""The phase diagram of phenotypes: which (thickening f, epidermal stiffening S) open within
the normal range of hydration ([`antherjax.phase_diagram`][] computes it; this draws it)."""

from __future__ import annotations

import numpy as np

from ..analysis.phenotype import PhaseDiagram, phase_diagram
from .target import write

#: Phenotypes marked on the phase diagram: (label, f, S).
MARKS = (
    ("wild type", 1.0, 1.0),
    ("myb26 / nst1nst2\n(f = 0.5)", 0.5, 1.0),
    ("MYB26 OE\n(S = 2)", 1.0, 2.0),
)
#: Colour of each verdict code (−1 undetermined, 0 fails, 1 partly opens, 2 opens).
COLOURS = {-1: "0.85", 0: "#d9534f", 1: "#f0ad4e", 2: "#5cb85c"}


def plot_phase_diagram(diagram: PhaseDiagram | None = None, *, ax=None, marks=MARKS,
                       out: str | None = None):
    """Categorical map of the verdicts (log S axis), the opening-threshold contours, and the
    marked phenotypes.

    **Arguments:**

    - `diagram`: a [`antherjax.PhaseDiagram`][] (default `phase_diagram()`, the cell-scale
      route on its default grid).
    - `ax`: matplotlib Axes to draw into (default a new figure).
    - `marks`: phenotypes to mark, as (label, f, S); default `MARKS`.
    - `out`: optional file name to save the figure (150 dpi).

    **Returns:** the matplotlib Figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    diagram = phase_diagram() if diagram is None else diagram
    if ax is None:
        fig, ax = plt.subplots(figsize=(7.2, 5.4))
    else:
        fig = ax.figure
    f, s = diagram.thickening, diagram.epidermal_stiffening
    # Smooth rendering of the verdicts from the continuous fields behind them (the codes
    # themselves are cell-by-cell): margin < 0 fails; else mouth < min_mouth partly opens.
    ax.set_facecolor(COLOURS[2])
    big = 1e9
    mouth = np.where(np.isfinite(diagram.mouth), diagram.mouth, big)
    if np.any(mouth < diagram.min_mouth):
        ax.contourf(f, s, mouth, levels=[-big, diagram.min_mouth], colors=[COLOURS[1]])
    margin = np.where(np.isnan(diagram.margin), big, np.minimum(diagram.margin, big))
    if np.any(margin < 0):
        ax.contourf(f, s, margin, levels=[-big, 0.0], colors=[COLOURS[0]])
    if np.any(diagram.code < 0):
        ax.contourf(f, s, (diagram.code < 0).astype(float), levels=[0.5, 1.5],
                    colors=[COLOURS[-1]])
    finite = np.where(np.isfinite(diagram.opening), diagram.opening, np.nan)
    cs = ax.contour(f, s, finite, levels=[1.1, 1.2, 1.4, 1.5, 1.7, 1.9], colors="k",
                    linewidths=0.6, alpha=0.6)
    ax.clabel(cs, fmt="%g", fontsize=7, inline=True)
    for label, fx, sy in marks:
        ax.plot([fx], [sy], "o", ms=7, mfc="white", mec="k", mew=1.4, zorder=5)
        ax.annotate(label, (fx, sy), xytext=(7, 5), textcoords="offset points", fontsize=8,
                    zorder=6, bbox=dict(fc="white", ec="none", alpha=0.75, pad=1.2))
    ax.set_yscale("log")
    ticks = [t for t in (0.125, 0.25, 0.5, 1, 2, 4, 8, 16, 32) if s.min() <= t <= s.max()]
    ax.set_yticks(ticks, [f"{t:g}" for t in ticks])
    ax.yaxis.set_minor_formatter(plt.NullFormatter())
    ax.set_xlim(f.min(), f.max())
    ax.set_ylim(s.min(), s.max())
    ax.set_xlabel("endothecial thickening fraction f")
    ax.set_ylabel("epidermal stiffening factor S")
    dry, wet = diagram.normal_range
    ax.set_title(f"Does the anther open in the normal range λ0⁺ ∈ [{dry:g}, {wet:g}]? "
                 f"({diagram.route})", fontsize=10)
    present = sorted(set(np.unique(diagram.code)) | {0, 1, 2})
    names = {-1: "undetermined", 0: "fails to open", 1: "partly opens", 2: "opens"}
    handles = [Patch(color=COLOURS[c], label=names[c]) for c in present if c in names]
    handles.append(Line2D([], [], color="k", lw=0.6, alpha=0.6,
                          label="opening threshold λ_open"))
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    fig.tight_layout()
    write(fig, out or None)
    return fig
