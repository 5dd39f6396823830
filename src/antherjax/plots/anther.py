r"""The whole anther in 3D: both locule walls of every cross-section stacked along its length,
coloured by case (I green, II red, III blue, as Fig. 2), at a few hydrations
([`antherjax.plots.anther.plot_anther`][]), and the film of a dehydrating anther opening from
its tips inwards, then rehydrating ([`antherjax.plots.anther.animate_anther`][]).

Coordinates are physical (mm): $x^* = xL_0^*(z)$ across the anther (the wall and its mirror
image $-x^*$, the other locule of the pair), $y^*$ out of the locule base, $z$ along the
anther. Beside the 3D view, the opening threshold $\lambda_\text{open}(z)$ along the anther
with the hydration as a horizontal line: the anther is open where the line lies below the
curve, and the fronts are where they cross.
"""

from __future__ import annotations

import math
import os
import time

import numpy as np

from ..errors import InputError, ParameterError
from ..model.constants import CASE_NAMES
from .walls import CASE_COLOURS

CASE_LABELS = {"I": "case I (closed, curled)", "II": "case II (closed, tips touching)",
               "III": "case III (open)"}


def _legend_handles():
    from matplotlib.lines import Line2D

    return [Line2D([], [], color=CASE_COLOURS[c], lw=2, label=CASE_LABELS[c])
            for c in ("I", "II", "III")]


def describe(front, lam: float) -> str:
    """A caption: the hydration and how far from each tip the anther is open."""
    left, right = (float(v) for v in front.z_open(lam))
    z0, z1 = float(front.z_mm[0]), float(front.z_mm[-1])
    a, b = left - z0, z1 - right
    if right <= left + 1e-9 and a > 0:
        return f"λ0⁺ = {lam:.3f}: open along its whole length"
    if a <= 1e-9 and b <= 1e-9:
        return f"λ0⁺ = {lam:.3f}: closed"
    if abs(a - b) < 0.005 * (z1 - z0):
        return f"λ0⁺ = {lam:.3f}: open {a:.2f} mm from each tip"
    return f"λ0⁺ = {lam:.3f}: open {a:.2f} mm / {b:.2f} mm from the tips"


def draw_anther(ax, config, *, lw: float = 1.3):
    """Draw one [`antherjax.analysis.anther.AntherConfiguration`][] on a 3D Axes: at each
    station the wall $(x^*, y^*)$ and its mirror $(-x^*, y^*)$ at height $z$, coloured by case,
    and the locule base $[-x_0^*, x_0^*]$ in grey. Returns the Axes."""
    for i, z in enumerate(config.z_mm):
        x, y = config.x_um[i] / 1e3, config.y_um[i] / 1e3
        colour = CASE_COLOURS[CASE_NAMES.get(int(config.case_code[i]), "III")]
        zs = np.full_like(x, z)
        ax.plot(x, zs, y, color=colour, lw=lw)
        ax.plot(-x, zs, y, color=colour, lw=lw)
        x0 = config.x0_um[i] / 1e3
        ax.plot([-x0, x0], [z, z], [0.0, 0.0], color="0.45", lw=0.8)
    ax.plot([0, 0], [config.z_mm[0], config.z_mm[-1]], [0, 0], color="0.7", lw=0.6, ls=":")
    return ax


def _frame_3d(ax, front, limits):
    """Axes limits, a box in proportion (the length shortened to half) and the view: the
    anther lies left to right, seen from slightly above and in front."""
    (xlim, ylim) = limits
    ax.set_xlim(-xlim, xlim)
    ax.set_ylim(front.z_mm[0], front.z_mm[-1])
    ax.set_zlim(*ylim)
    span = front.z_mm[-1] - front.z_mm[0]
    ax.set_box_aspect((2 * xlim, max(0.5 * span, 2 * xlim), ylim[1] - ylim[0]), zoom=1.25)
    tick = float(f"{0.6 * xlim:.1g}")
    ax.set_xticks([-tick, 0.0, tick])
    ax.set_xlabel("x (mm)", labelpad=-8, fontsize=8)
    ax.set_ylabel("z along the anther (mm)", labelpad=-2, fontsize=8)
    ax.set_zlabel("y (mm)", labelpad=-8, fontsize=8)
    ax.tick_params(labelsize=6, pad=-3)
    ax.view_init(elev=25, azim=-35)


def _limits(front, configs):
    xs = np.concatenate([np.abs(c.x_um).ravel() for c in configs] + [front.profile.x0_um])
    ys = np.concatenate([c.y_um.ravel() for c in configs])
    xs, ys = xs[np.isfinite(xs)] / 1e3, ys[np.isfinite(ys)] / 1e3
    return float(xs.max()) * 1.05, (min(0.0, float(ys.min())), float(ys.max()) * 1.05)


def plot_thresholds(front, ax=None, *, lambdas=(), n: int = 201):
    r"""The transitions along the anther: $\lambda_\text{open}(z)$ (the closed form along the
    profile, and the stations as dots), the snap-through and the fold, with horizontal lines
    at the hydrations `lambdas`. Returns the Axes."""
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6, 3))
    z = np.linspace(front.z_mm[0], front.z_mm[-1], n)
    lam_open, _ = front.opening_at(z)
    ax.plot(z, np.where(np.isfinite(lam_open), lam_open, np.nan), color=CASE_COLOURS["III"],
            lw=1.8, label="opening II → III (open below)")
    ax.plot(front.z_mm, front.opening, "o", color=CASE_COLOURS["III"], ms=3)
    ax.plot(front.z_mm, front.snap_through, "-", color=CASE_COLOURS["II"], lw=1.2,
            label="snap-through I → II")
    ax.plot(front.z_mm, front.fold, "--", color=CASE_COLOURS["II"], lw=1.2, label="fold II → I")
    for lam in lambdas:
        ax.axhline(lam, color="k", lw=0.8, ls="-", alpha=0.6)
        ax.annotate(f"{lam:.3f}", (front.z_mm[-1], lam), fontsize=7, va="bottom", ha="right")
    top = [v for v in (*lambdas, *front.snap_through[np.isfinite(front.snap_through)]) if
           math.isfinite(v)]
    finite = lam_open[np.isfinite(lam_open)]
    if finite.size:
        lo = min([float(finite.min())] + list(lambdas)) - 0.05
        hi = max([float(finite.max())] + top) + 0.12
        ax.set_ylim(lo, hi)
    ax.set_xlim(front.z_mm[0], front.z_mm[-1])
    ax.set_xlabel("z along the anther (mm)")
    ax.set_ylabel("λ0⁺")
    ax.legend(fontsize=7, loc="upper center", ncol=3, framealpha=0.9)
    return ax


def plot_anther(front, lambdas=None, *, path: str = "dehydration", n: int = 41,
                title: str | None = None, thresholds: bool = True):
    r"""3D views of an anther at a few hydrations, and its thresholds along $z$.

    **Arguments:**

    - `front`: an [`antherjax.analysis.anther.AntherFront`][].
    - `lambdas`: the hydrations, one 3D panel each (default four: the wet end of
      `front.hydration_range()`, two inside the range where the front moves, the dry end).
    - `path`: the path the configurations are on; `n`: points per wall.
    - `title`: the figure's title; `thresholds`: add the panel of
      [`antherjax.plots.anther.plot_thresholds`][] below.

    **Returns:** the matplotlib Figure.
    """
    import matplotlib.pyplot as plt

    if lambdas is None:
        wet, dry = front.hydration_range()
        op = front.opening[np.isfinite(front.opening)]
        lo, hi = (float(op.min()), float(op.max())) if op.size else (dry, wet)
        lambdas = [wet, hi - 0.3 * (hi - lo), hi - 0.75 * (hi - lo), dry]
    lambdas = [float(v) for v in lambdas]
    if not lambdas:
        raise ParameterError("plot_anther needs at least one hydration")
    configs = front.configurations(lambdas, path=path, n=n)
    k = len(lambdas)
    cols = min(k, 2)
    rows = -(-k // cols)
    fig = plt.figure(figsize=(6.2 * cols, 3.3 * rows + (2.9 if thresholds else 0.6)))
    grid = fig.add_gridspec(rows + (1 if thresholds else 0), cols,
                            height_ratios=[1.15] * rows + ([1] if thresholds else []))
    limits = _limits(front, configs)
    for j, (lam, config) in enumerate(zip(lambdas, configs)):
        ax = fig.add_subplot(grid[j // cols, j % cols], projection="3d")
        draw_anther(ax, config)
        _frame_3d(ax, front, limits)
        ax.set_title(describe(front, lam), fontsize=10, pad=-4)
    height = fig.get_figheight()
    fig.legend(handles=_legend_handles(), loc="upper center", ncol=3, fontsize=9,
               bbox_to_anchor=(0.5, 1.0 - 0.4 / height), frameon=False)
    if thresholds:
        plot_thresholds(front, fig.add_subplot(grid[rows, :]), lambdas=lambdas)
    fig.suptitle(title or f"The anther opening along its length ({path})", fontsize=12)
    fig.subplots_adjust(left=0.05, right=0.98, top=1.0 - 1.0 / height, bottom=0.55 / height,
                        wspace=0.0, hspace=0.16)
    return fig


def film_hydrations(front, frames: int, lambda_range=None, path: str = "both") -> list:
    """`(path, λ0⁺)` of each frame: dehydration wet → dry, then (with `"both"`) rehydration
    dry → wet, each `frames` values evenly spaced."""
    if not (isinstance(frames, int) and frames >= 2):
        raise ParameterError(f"frames must be an integer >= 2, got {frames!r}")
    if path not in ("dehydration", "rehydration", "both"):
        raise ParameterError(f"path must be dehydration, rehydration or both, got {path!r}")
    wet, dry = front.hydration_range() if lambda_range is None else (
        max(lambda_range), min(lambda_range))
    if not (math.isfinite(dry) and math.isfinite(wet) and 0 < dry < wet):
        raise ParameterError(f"lambda range must be 0 < dry < wet, got {lambda_range!r}")
    down = [("dehydration", float(v)) for v in np.linspace(wet, dry, frames)]
    up = [("rehydration", float(v)) for v in np.linspace(dry, wet, frames)]
    return {"dehydration": down, "rehydration": up, "both": down + up}[path]


def animate_anther(front, out: str, *, frames: int = 24, fps: float = 8.0, dpi: int = 80,
                   lambda_range=None, path: str = "both", n: int = 31, title: str | None = None,
                   progress=None) -> dict:
    r"""Write the film of a dehydrating anther opening from its tips inwards (then
    rehydrating) to a GIF (Pillow).

    **Arguments:**

    - `front`: an [`antherjax.analysis.anther.AntherFront`][]; `out`: a `.gif` file.
    - `frames`: frames per path; `fps`, `dpi`: playback and resolution.
    - `lambda_range`: `(dry, wet)` (default `front.hydration_range()`).
    - `path`: `"dehydration"`, `"rehydration"` or `"both"` (default).
    - `n`: points per wall; `title`; `progress`: optional callable receiving messages.

    **Returns:** a dict with `out`, `frames` (count) and `seconds`.
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    say = progress or (lambda msg: None)
    if os.path.splitext(out)[1].lower() != ".gif":
        raise InputError(f"cannot write {out!r}: the anther film must be a .gif")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ParameterError(f"fps must be a positive number, got {fps!r}")
    start = time.perf_counter()
    seq = film_hydrations(front, frames, lambda_range, path)
    configs = []
    for p in ("dehydration", "rehydration"):
        lams = [lam for q, lam in seq if q == p]
        if lams:
            configs += front.configurations(lams, path=p, n=n)
    say(f"{len(seq)} frames computed in {time.perf_counter() - start:.1f} s")
    limits = _limits(front, configs)
    fig = plt.figure(figsize=(10.5, 4.6))
    grid = fig.add_gridspec(1, 2, width_ratios=[1.35, 1])
    ax = fig.add_subplot(grid[0, 0], projection="3d")
    ax_t = fig.add_subplot(grid[0, 1])
    z = np.linspace(front.z_mm[0], front.z_mm[-1], 201)
    lam_open, _ = front.opening_at(z)
    plot_thresholds(front, ax_t, lambdas=())
    ax_t.set_ylim(min(lam for _, lam in seq) - 0.03, max(lam for _, lam in seq) + 0.12)
    (level,) = ax_t.plot([], [], color="k", lw=1.2)
    shade = [None]
    fig.legend(handles=_legend_handles(), loc="lower left", ncol=1, fontsize=7, frameon=False)
    fig.suptitle(title or "A dehydrating, then rehydrating anther", fontsize=11)
    fig.subplots_adjust(left=0.0, right=0.97, bottom=0.12, top=0.86, wspace=0.1)

    def draw(i):
        p, lam = seq[i]
        ax.cla()
        draw_anther(ax, configs[i])
        _frame_3d(ax, front, limits)
        ax.set_title(f"{p}\n{describe(front, lam)}", fontsize=9)
        level.set_data([z[0], z[-1]], [lam, lam])
        if shade[0] is not None:
            shade[0].remove()
        shade[0] = ax_t.fill_between(z, lam, np.where(np.isfinite(lam_open), lam_open, 10.0),
                                     where=lam <= lam_open, color=CASE_COLOURS["III"],
                                     alpha=0.2, lw=0)
        return (level,)

    anim = animation.FuncAnimation(fig, draw, frames=len(seq), blit=False)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    anim.save(out, writer=animation.PillowWriter(fps=fps), dpi=dpi)
    plt.close(fig)
    seconds = time.perf_counter() - start
    say(f"wrote {out} ({len(seq)} frames, {seconds:.1f} s)")
    return {"out": out, "frames": len(seq), "seconds": seconds}
