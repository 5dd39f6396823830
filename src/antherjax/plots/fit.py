"""Pictures of fits: a traced outline over its fitted wall, with its residuals (`FitResult.plot`)."""

from __future__ import annotations

import numpy as np

#: The configurations in words (titles).
CASE_WORDS = {"I": "closed, touching the symmetry line before the tip (case I)",
              "II": "closed, the tip touching the symmetry line (case II)",
              "III": "open (case III)"}
#: Parameter names in words (titles).
NAME_WORDS = {"lambda_plus": "hydration λ0⁺", "lambda_minus": "λ0⁻", "phi": "Φ", "beta": "β",
              "alpha": "α", "kappa0": "κ̃0", "x0": "x0", "theta0": "θ0 (rad)",
              "L0": "L0 (µm)"}


def fit_title(res) -> str:
    """What was fitted, in words: the free parameters with their error bars, the case, the
    loss and the misfit."""
    parts = []
    for name in res.names:
        se = res.stderr.get(name)
        parts.append(f"{NAME_WORDS.get(name, name)} = {res.values[name]:.4g}"
                     + (f" ± {se:.2g}" if se is not None else " (not identifiable)"))
    loss = "least squares" if res.loss == "linear" else f"robust ({res.loss}) fit"
    first = "Fitted " + ", ".join(parts) if parts else "Fitted placement only"
    second = (f"{CASE_WORDS.get(res.case, res.case)}; {loss}, rms {res.rms_um:.2g} µm"
              + ("" if res.adequate else "; NOT ADEQUATE (see warnings)"))
    return first + "\n" + second


def plot_fit(res, ax=None, *, title: str | None = None, residual_ax=None):
    """Data over the fitted wall, its mirror image and the symmetry line (µm), the wall's base
    and tip marked and the outliers in another colour; and the residuals along the wall.

    **Arguments:** `res`, an [`antherjax.FitResult`][]; `ax`, matplotlib Axes for the wall (a
    new figure with a residual panel below it if None); `title` (default: what was fitted, in
    words — [`fit_title`][antherjax.plots.fit.fit_title]); `residual_ax`, Axes for the
    residuals when `ax` is given (none drawn if None).

    **Returns:** the wall's Axes.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        fig, (ax, residual_ax) = plt.subplots(
            2, 1, figsize=(6.0, 8.0), gridspec_kw={"height_ratios": [3, 1]})
        fig.subplots_adjust(hspace=0.35)
    ax.plot(*res.wall_um.T, "-", color="C0", lw=2, label=f"fitted wall (case {res.case})")
    ax.plot(*res.mirror_wall_um.T, "-", color="C0", lw=1, alpha=0.35, label="mirror locule")
    ax.plot(*res.symmetry_um.T, "--", color="0.5", lw=1, label="symmetry line")
    out = np.asarray(res.outliers, dtype=int)
    keep = np.setdiff1d(np.arange(len(res.data_um)), out)
    ax.plot(*res.data_um[keep].T, ".", color="C3", ms=4, label="traced outline")
    if out.size:
        ax.plot(*res.data_um[out].T, "x", color="C1", ms=7, mew=1.5,
                label=f"outliers ({out.size})")
    base, tip = res.wall_um[0], res.wall_um[-1]
    ax.plot(*base, "s", color="k", ms=7, label="base (s = 0)")
    ax.plot(*tip, "^", color="k", ms=7, label="tip (s = 1)")
    ax.annotate("base", base, textcoords="offset points", xytext=(6, -12), fontsize=8)
    ax.annotate("tip", tip, textcoords="offset points", xytext=(6, 4), fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x (µm)")
    ax.set_ylabel("y (µm)")
    ax.set_title(fit_title(res) if title is None else title, fontsize=9)
    ax.legend(loc="best", fontsize=7)
    if residual_ax is not None and res.residuals_um is not None:
        s, d = np.asarray(res.foot_s), np.asarray(res.residuals_um)
        residual_ax.axhline(0.0, color="0.5", lw=1)
        residual_ax.plot(s[keep], d[keep], ".", color="C3", ms=4, label="point")
        if out.size:
            residual_ax.plot(s[out], d[out], "x", color="C1", ms=7, mew=1.5, label="outlier")
            lim = 4.0 * max(float(np.max(np.abs(d[keep]))) if keep.size else 1.0, 1e-6)
            residual_ax.set_ylim(-lim, lim)
        residual_ax.set_xlim(0.0, 1.0)
        residual_ax.set_xlabel("position on the wall, base (0) → tip (1)")
        residual_ax.set_ylabel("residual (µm)")
        residual_ax.set_title("signed distance to the fitted wall (+ on its left, walking base → tip)",
                              fontsize=8)
    return ax
