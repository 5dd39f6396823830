"""The paper's figures from first principles: Fig. 2a, 2b and 3 (S4 and S5 are in
`antherjax.plots.supplementary`, the phase diagram in `antherjax.plots.phase`).
`antherjax figures --out DIR` writes them all."""

from __future__ import annotations

import os

import jax.numpy as jnp
import numpy as np

from ..analysis.continuation import BifurcationDiagram, continuation
from ..analysis.equilibrium import Equilibrium, equilibrium
from ..model.constants import NORMAL_RANGE
from ..model.params import AntherParams
from .phase import plot_phase_diagram
from .supplementary import figure_s4, figure_s5
from .target import write
from .walls import plot_bifurcation, plot_configurations, plot_equilibrium


def _pyplot():
    # The backend is the caller's choice (the CLI selects Agg; Jupyter its inline backend).
    import matplotlib.pyplot as plt

    return plt


def case_ii_equilibrium(diagram: BifurcationDiagram, index: int) -> Equilibrium:
    """The case II equilibrium at point `index` of the diagram's case II branch (for shapes)."""
    b = diagram.branches["II"]
    return Equilibrium(
        params=diagram.params,
        lambda_plus=jnp.asarray(b.lambda_plus[index]),
        case_code=jnp.asarray(2),
        moment_base=jnp.asarray(b.moment_base[index]),
        contact_force=jnp.asarray(b.contact_force[index]),
        contact_s=jnp.asarray(1.0),
        y_symmetry=jnp.asarray(b.y_symmetry[index]),
        tip=jnp.array([0.0, b.y_symmetry[index], 0.0, 0.0]),
        stable=jnp.asarray(bool(b.stable[index])),
        result=jnp.asarray(0),
    )


def figure_2a(params: AntherParams | None = None, diagram: BifurcationDiagram | None = None,
              *, n_shapes: int = 14, out: str | None = None):
    """Fig. 2a: configurations along dehydration (λ0⁺ = 1.9 → 0.56), both locules.

    Left: the closed configurations (case I green, case II red) with, in grey, the case II
    solutions of the hysteresis window that a dehydrating anther does not attain (solid stable,
    dashed unstable). Right: the open configurations (case III, blue).

    **Returns:** the matplotlib Figure.
    """
    plt = _pyplot()
    params = AntherParams.lily() if params is None else params
    diagram = continuation(params) if diagram is None else diagram
    tr = diagram.transitions
    hi, lo = diagram.lambda_range
    fig, (ax_c, ax_o) = plt.subplots(1, 2, figsize=(11, 5.2))
    b2 = diagram.branches["II"]
    snap, fold = float(tr.snap_through), float(tr.fold)
    # Unattained case II: stable ones above the snap-through, and the unstable ones.
    grey = np.where(((b2.lambda_plus > snap) & b2.stable) | ~b2.stable)[0]
    for i in grey[:: max(1, len(grey) // 6)]:
        eq = case_ii_equilibrium(diagram, int(i))
        plot_equilibrium(eq, ax=ax_c, color="0.7", lw=0.9, ls="-" if eq.stable else "--")
    closed = np.linspace(hi, float(tr.opening) + 1e-3, n_shapes // 2)
    opened = np.linspace(float(tr.opening) - 1e-3, lo, n_shapes // 2)
    plot_configurations([equilibrium(params, lam, transitions=tr) for lam in closed], ax=ax_c,
                        title=f"closed: λ0⁺ = {hi:g} → {float(tr.opening):.2f}")
    plot_configurations([equilibrium(params, lam, transitions=tr) for lam in opened], ax=ax_o,
                        title=f"open: λ0⁺ = {float(tr.opening):.2f} → {lo:g}")
    ax_c.plot([], [], color="0.7", label="case II, not attained")
    ax_c.legend(loc="lower right", fontsize=8)
    fig.suptitle("Fig. 2a — configurations as the epidermis dehydrates "
                 f"(snap-through at {snap:.3f}, fold at {fold:.3f})")
    fig.tight_layout()
    write(fig, out or None)
    return fig


def figure_2b(params: AntherParams | None = None, diagram: BifurcationDiagram | None = None,
              *, out: str | None = None):
    """Fig. 2b: y at the symmetry line against λ0⁺, stability and the two paths.

    **Returns:** the matplotlib Figure.
    """
    plt = _pyplot()
    diagram = continuation(AntherParams.lily() if params is None else params) if diagram is None else diagram
    fig, ax = plt.subplots(figsize=(7.5, 5))
    plot_bifurcation(diagram, ax=ax)
    for name, (lam, y) in diagram.events.items():
        if np.isfinite(y) and lam <= diagram.lambda_range[0]:
            ax.plot([lam], [y], "ko", ms=3)
            ax.annotate(f"{name.replace('_', '-')}\n{lam:.3f}", (lam, y), fontsize=7,
                        xytext=(4, -18 if name == "snap_through" else 6), textcoords="offset points")
    ax.plot([], [], "k-", label="dehydration path")
    ax.plot([], [], "k--", label="rehydration path")
    ax.legend(fontsize=8, loc="lower center")
    ax.set_title("Fig. 2b — wild type: closed I, snap to II, open III; hysteresis")
    fig.tight_layout()
    write(fig, out or None)
    return fig


def figure_3(wild_type: BifurcationDiagram | None = None, mutant: BifurcationDiagram | None = None,
             *, normal_range=NORMAL_RANGE, out: str | None = None):
    """Fig. 3: the mutant (β = 0.4, Φ = 10) against the wild type (grey), with a shaded normal
    range of hydration; an anther whose opening lies outside it fails to open.

    **Returns:** the matplotlib Figure.
    """
    plt = _pyplot()
    wild_type = continuation(AntherParams.lily()) if wild_type is None else wild_type
    mutant = continuation(AntherParams.mutant()) if mutant is None else mutant
    fig, ax = plt.subplots(figsize=(7.5, 5))
    ax.axvspan(*normal_range, color="gold", alpha=0.18, lw=0, label="normal range (speculated)")
    plot_bifurcation(wild_type, ax=ax, grey=True, paths=False, label_prefix="wild type ")
    plot_bifurcation(mutant, ax=ax, paths=True, label_prefix="mutant ")
    for d, name in ((wild_type, "wild type"), (mutant, "mutant")):
        lam, y = d.events["opening"]
        ax.plot([lam], [y], "ko", ms=3)
        left = name == "mutant"
        ax.annotate(f"{name} opens\n{lam:.3f}", (lam, y), fontsize=7,
                    xytext=(-8 if left else 8, 8), textcoords="offset points",
                    ha="right" if left else "left")
    handles, labels = ax.get_legend_handles_labels()
    keep = [i for i, l in enumerate(labels) if "unstable" not in l]
    ax.legend([handles[i] for i in keep], [labels[i] for i in keep], fontsize=7, loc="lower center",
              ncol=2)
    ax.set_title("Fig. 3 — larger Φ squashes the curves towards λ0⁺ = 1")
    fig.tight_layout()
    write(fig, out or None)
    return fig


def write_all(out_dir: str, *, progress=print) -> list[str]:
    """Write every figure as PNG into `out_dir`; returns the paths."""
    plt = _pyplot()
    os.makedirs(out_dir, exist_ok=True)
    paths = []

    def save(name, make):
        path = os.path.join(out_dir, name)
        fig = make(path)
        plt.close(fig)
        paths.append(path)
        progress(f"wrote {path}")

    wt = continuation(AntherParams.lily())
    mut = continuation(AntherParams.mutant())
    save("fig2a_configurations.png", lambda p: figure_2a(diagram=wt, out=p))
    save("fig2b_bifurcation.png", lambda p: figure_2b(diagram=wt, out=p))
    save("fig3_mutant.png", lambda p: figure_3(wt, mut, out=p))
    save("figS4_stresses.png", lambda p: figure_s4(out=p))
    save("figS5_opening_vs_length.png", lambda p: figure_s5(out=p))
    save("phase_diagram.png", lambda p: plot_phase_diagram(out=p))
    return paths
