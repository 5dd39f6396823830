r"""The supplementary figures of Nelson et al. (2012): Fig. S4 (stresses and strains of the
Fig. 2 configurations) and Fig. S5 (the opening hydration against the wall length $L_0^*$).

The quantities drawn, and the assumptions of Notes S3, are computed and documented in
[`antherjax.analysis.stresses`][]; this module only draws them.
"""

from __future__ import annotations

import math
import warnings
from typing import Sequence

import numpy as np

from ..analysis.equilibrium import equilibrium
from ..analysis.stresses import (
    min_closing_length, opening_vs_length, physical_params, wall_stresses,
)
from ..analysis.transitions import transitions
from ..errors import ConvergenceError
from ..model.constants import LILY_L0, LILY_X0
from ..model.params import AntherParams
from .walls import CASE_COLOURS

#: λ0⁺ values of Fig. S4 (dehydration path of Fig. 2): cases I, I, I, II, II, II, III, III
#: for the wild type (snap-through 1.679, opening 1.400).
FIG_S4_LAMBDAS = (1.9, 1.8, 1.7, 1.65, 1.55, 1.42, 1.1, 0.56)


# --------------------------------------------------------------------------- Fig. S4
def _new_figure(figsize):
    # A pyplot-free Figure: no global state, nothing leaks when called in a loop.
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained")


def figure_s4(
    params: AntherParams | None = None,
    lambdas: Sequence[float] | None = None,
    *,
    path: str = "dehydration",
    n: int = 201,
    out=None,
):
    r"""Fig. S4: stresses and strains associated with the configurations of Fig. 2.

    For each $\lambda_0^+$ the equilibrium reached along `path` is solved (all with one shared
    [`antherjax.transitions`][] call) and three panels are drawn against the reference arc
    length $s$ (0 at the locule base, 1 at the tip):

    1. endothecial tension $T^- = \alpha(\lambda - \lambda_0^-)$, force per unit anther length
       scaled on $D^*/L_0^{*2}$ (0.5 N m⁻¹ for the lily). Since $\alpha \gg 1$ it is almost
       uniform: $T^- = [N\cdot t + \alpha\beta(\lambda_0^+ - \lambda_0^-)]/(1+\beta)$, dominated
       by the layer mismatch; the contact force adds only $F\cos\theta/(1+\beta)$.
    2. epidermal strain relative to its resting length, $\lambda^+/\lambda_0^+ - 1$
       (dimensionless; negative = compressed below its hydrated resting length).
    3. bending moment $m$, scaled on $D^*/L_0^*$ (1 mN for the lily); zero on unloaded
       parts (case III, and beyond the contact point $s_c$ in case I).

    One curve per $\lambda_0^+$, coloured by case (I green, II red, III blue), from dark to light
    in the order given within each case. A $\lambda_0^+$ whose solve fails is skipped with a `RuntimeWarning`.

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][]; default the wild type of Fig. 2
      (`AntherParams.lily()`: α = 1000, β = 0.2, Φ = 5, x0 = 1/3, θ0 = 2π/3).
    - `lambdas`: the $\lambda_0^+$ values; default `FIG_S4_LAMBDAS` (1.9 → 0.56, cases I, II
      and III of the wild type).
    - `path`: `"dehydration"` (default, as the arrows of Fig. 2b) or `"rehydration"`.
    - `n`: samples along the wall.
    - `out`: optional file name; the figure is saved there (e.g. PNG) at 150 dpi.

    **Returns:** a `matplotlib.figure.Figure` with three axes.
    """
    default_params = params is None
    if default_params:
        params = AntherParams.lily()
    if lambdas is None:
        lambdas = FIG_S4_LAMBDAS
    tr = transitions(params)
    results = []
    for lam in lambdas:
        try:
            eq = equilibrium(params, float(lam), path=path, transitions=tr)
        except ConvergenceError as err:
            warnings.warn(f"figure_s4: skipped lambda_plus={lam:g}: {err}", RuntimeWarning,
                          stacklevel=2)
            continue
        results.append(wall_stresses(eq, n))

    fig = _new_figure((7.0, 8.6))
    axes = fig.subplots(3, 1, sharex=True)
    shades = _case_shades([r.case for r in results])
    for r, colour in zip(results, shades):
        label = f"{r.lambda_plus:.2f}  (case {r.case})"
        axes[0].plot(r.s, r.endothecial_tension, color=colour, lw=1.4, label=label)
        axes[1].plot(r.s, r.epidermal_strain, color=colour, lw=1.4)
        axes[2].plot(r.s, r.moment, color=colour, lw=1.4)
        if r.case == "I":
            # Contact point: beyond it the wall is an unloaded arc.
            axes[2].plot([r.contact_s], [0.0], "o", ms=3.5, color=colour)

    scale_f = " (lily: × 0.5 N m⁻¹)" if default_params else ""
    scale_m = " (lily: × 1 mN)" if default_params else ""
    axes[0].set_ylabel("endothecial tension\n" r"$\alpha(\lambda-\lambda_0^-)$" "\n"
                       rf"[$D^*/L_0^{{*2}}$]{scale_f}", fontsize=9)
    axes[1].set_ylabel("epidermal strain\n" r"$\lambda/\lambda_0^+ - 1$" "\n[dimensionless]",
                       fontsize=9)
    axes[2].set_ylabel("bending moment $m$\n" rf"[$D^*/L_0^*$]{scale_m}", fontsize=9)
    axes[2].set_xlabel("reference arc length $s$ (0: locule base, 1: tip)")
    titles = ("(a) endothecial tension", "(b) epidermal strain", "(c) bending moment")
    for ax, title in zip(axes, titles):
        ax.axhline(0.0, color="0.6", lw=0.6, ls=":")
        ax.set_title(title, loc="left", fontsize=9)
        ax.set_xlim(0.0, 1.0)
    axes[2].text(0.99, 0.04, "●  contact point $s_c$ (case I)", transform=axes[2].transAxes,
                 ha="right", va="bottom", fontsize=7.5, color="0.3")
    axes[1].text(0.99, 0.5, "> 0: stretched beyond its resting length\n"
                 "< 0: compressed below it", transform=axes[1].transAxes, ha="right",
                 va="center", fontsize=7.5, color="0.3")
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncol=4,
               fontsize=8, title=rf"$\lambda_0^+$ ({path} path; colour = case)",
               title_fontsize=8.5, frameon=False)
    fig.suptitle("Fig. S4 — stresses and strains of the Fig. 2 configurations", fontsize=11)
    if out is not None:
        fig.savefig(out, dpi=150)
    return fig


def _case_shades(cases):
    """Colour per curve: the case colour, from dark (first in a case) to light."""
    from matplotlib.colors import to_rgb

    counts = {c: cases.count(c) for c in set(cases)}
    seen = {c: 0 for c in counts}
    shades = []
    for c in cases:
        k, total = seen[c], counts[c]
        seen[c] += 1
        base = np.array(to_rgb(CASE_COLOURS[c]))
        # Mix with black (first) to white (last) by up to 35 % either way.
        w = 0.0 if total == 1 else -0.35 + 0.7 * k / (total - 1)
        colour = base * (1 + w) if w < 0 else base + (1 - base) * w
        shades.append(tuple(np.clip(colour, 0.0, 1.0)))
    return shades


# --------------------------------------------------------------------------- Fig. S5
def figure_s5(L0_values_m=None, *, out=None, **physical):
    r"""Fig. S5: critical hydration $\lambda_0^+$ for opening against the wall length $L_0^*$.

    Top panel: the opening threshold of [`antherjax.analysis.stresses.opening_vs_length`][]
    against $L_0^*$ (mm), with the lily's $L_0^* = 2$ mm marked and the range of walls too
    short to close at any hydration (below `min_closing_length`) shaded. A wall whose opening
    threshold is larger opens earlier, i.e. with less epidermal dehydration. Bottom panel:
    the dimensionless groups that change with $L_0^*$, relative to their values at 2 mm, on
    log-log axes: $\alpha \propto L_0^{*2}$, $\Phi \propto L_0^*$, $x_0 \propto 1/L_0^*$
    ($\beta$ is constant). Skipped (non-converged) lengths are left out with a warning.

    **Arguments:**

    - `L0_values_m`: wall lengths (m); default 41 values from just above the closing
      threshold (≈ 1.01 mm) to 4 mm.
    - `out`: optional file name to save the figure (150 dpi).
    - `physical`: overrides of `x0_m`, `h_m`, `D`, `k_plus`, `k_minus`, `theta0`
      (defaults: the lily, $k^{-*} = 500$, $k^{+*} = 100$ N m⁻¹).

    **Returns:** a `matplotlib.figure.Figure` with two axes.
    """
    L_min = min_closing_length(**physical)
    if L0_values_m is None:
        start = L_min * 1.003 if math.isfinite(L_min) else 1.05e-3
        # Denser near the threshold, where the curve is steepest.
        L0_values_m = start + (4.0e-3 - start) * np.linspace(0.0, 1.0, 41) ** 1.6
    import matplotlib.ticker

    res = opening_vs_length(L0_values_m, **physical)
    ref = physical_params(LILY_L0, **physical)
    try:
        lily_open = float(transitions(ref).opening)
    except ConvergenceError:
        lily_open = float("nan")
    mm = res.L0_m * 1e3
    ok = res.converged
    x0_mm = physical.get("x0_m", LILY_X0) * 1e3
    x_lo = max(x0_mm * 1.04, min(float(mm.min()), 0.7) - 0.05)
    x_hi = float(mm.max()) + 0.05

    fig = _new_figure((6.4, 7.6))
    ax, ax2 = fig.subplots(2, 1, sharex=True, height_ratios=(3, 2))
    ax.plot(mm[ok], res.opening[ok], "-", color=CASE_COLOURS["III"], lw=1.8,
            label="opening (case II → III)")
    if math.isfinite(L_min):
        for a in (ax, ax2):
            a.axvspan(x_lo, L_min * 1e3, color="0.9", lw=0)
            a.axvline(L_min * 1e3, color="0.6", lw=0.8, ls="--")
        ax.text(x_lo + 0.03, 1.03, "no closed state\nat any $\\lambda_0^+$:\nwall too short\n"
                f"to reach the\nsymmetry line\n($L_0^*$ < {L_min * 1e3:.3g} mm)",
                fontsize=7.5, va="bottom", color="0.3")
    ax.plot([2.0], [lily_open], "o", color="k", ms=6, zorder=5)
    ax.annotate(f"lily, $L_0^*$ = 2 mm\n$\\lambda_0^+$ = {lily_open:.3f}",
                xy=(2.0, lily_open), xytext=(2.35, lily_open + 0.22), fontsize=8.5,
                arrowprops=dict(arrowstyle="-", color="0.3", lw=0.8))
    ax.annotate("", xy=(3.45, 1.55), xytext=(3.45, 1.25),
                arrowprops=dict(arrowstyle="->", color="0.4", lw=1.0))
    ax.text(3.5, 1.40, "opens with less\ndehydration", fontsize=7.5, color="0.3", va="center")
    ax.set_ylabel(r"critical $\lambda_0^+$ for opening")
    ax.set_xlim(x_lo, x_hi)
    top = float(np.nanmax(res.opening)) + 0.05 if ok.any() else 2.3
    ax.set_ylim(1.0, max(2.3, top))
    ax.legend(loc="upper right", fontsize=8, frameon=False)
    ax.set_title(r"Fig. S5 — opening threshold against wall length $L_0^*$ "
                 f"($x_0^*$ = {x0_mm:.3g} mm fixed)", fontsize=10)

    # The groups are defined for every L0* > x0*, closed state or not: draw them on a fine grid.
    grid = np.linspace(x_lo, x_hi, 200) * 1e-3
    groups = [physical_params(float(L), **physical) for L in grid]
    gmm = grid * 1e3
    rel = {k: np.array([float(getattr(g, k)) for g in groups]) / float(getattr(ref, k))
           for k in ("alpha", "phi", "x0", "beta")}
    ax2.plot(gmm, rel["alpha"], color="tab:purple", lw=1.6,
             label=rf"$\alpha/{float(ref.alpha):.4g}$  ($\propto L_0^{{*2}}$)")
    ax2.plot(gmm, rel["phi"], color="tab:orange", lw=1.6,
             label=rf"$\Phi/{float(ref.phi):.3g}$  ($\propto L_0^*$)")
    ax2.plot(gmm, rel["x0"], color="tab:brown", lw=1.6,
             label=rf"$x_0/{float(ref.x0):.3g}$  ($\propto 1/L_0^*$)")
    ax2.plot(gmm, rel["beta"], color="0.5", lw=1.2, ls="--",
             label=rf"$\beta/{float(ref.beta):.3g}$  (fixed)")
    ax2.set_yscale("log")
    ticks = [0.125, 0.25, 0.5, 1.0, 2.0, 4.0]
    ax2.set_yticks(ticks, [f"{t:g}" for t in ticks])
    ax2.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax2.set_ylim(0.1, 5.0)
    ax2.axvline(2.0, color="k", lw=0.6, ls=":")
    ax2.set_ylabel("group / its value at 2 mm")
    ax2.set_xlabel(r"wall length $L_0^*$ (mm)")
    ax2.legend(loc="lower right", fontsize=8, frameon=False, ncol=2)
    ax2.set_title("dimensionless groups that change with $L_0^*$ "
                  r"($k^{-*}$, $k^{+*}$, $D^*$, $h^*$, $x_0^*$ fixed)", loc="left", fontsize=9)
    if out is not None:
        fig.savefig(out, dpi=150)
    return fig
