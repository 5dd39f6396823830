r"""Animations of the dehydration and rehydration paths (GIF with Pillow, MP4 with ffmpeg).

Each frame is the equilibrium the anther reaches on the path at one value of λ0⁺ — both
locules (the wall and its mirror image across the symmetry line $x = 0$), coloured by case
as in Fig. 2 (I green, II red, III blue) — beside the path's trace of $y$ at the symmetry
line against λ0⁺ (Fig. 2b), drawn as it goes: dehydration solid, rehydration dashed, so the
hysteresis loop between the snap-through and the fold appears as the film runs. The jumps
(snap-through I → II, opening II → III, closing III → II, the fold II → I) are held for a few
frames with a caption, because a jump happens between two frames and is otherwise missed.

Frames are sampled uniformly in λ0⁺ with the transitions inserted (just before and just after
each), so the jumps are shown at the right hydration whatever the frame count.
"""

from __future__ import annotations

import math
import os
import time
from typing import NamedTuple

import numpy as np

from ..analysis.equilibrium import equilibrium
from ..errors import InputError, ParameterError
from ..model.params import AntherParams
from .walls import CASE_COLOURS
from ..analysis.transitions import transitions as _transitions

#: Default hydration range: Fig. 2a's sweep.
LAMBDA_RANGE = (0.56, 1.9)
#: Frames a jump is held for.
HOLD = 6
_EPS = 1e-6


class Frame(NamedTuple):
    """One frame: the path it is on, λ0⁺, the case, the wall (x, y in L0 units), y at the
    symmetry line, and a caption ("" or the jump that has just happened)."""

    path: str
    lambda_plus: float
    case: str
    x: np.ndarray
    y: np.ndarray
    y_symmetry: float
    caption: str


def _lambdas(lo, hi, n, events, descending):
    lams = set(np.round(np.linspace(lo, hi, n), 10).tolist())
    for lam in events:
        if math.isfinite(lam) and lo + 2 * _EPS < lam < hi - 2 * _EPS:
            lams.update((lam - _EPS, lam + _EPS))
    return sorted(lams, reverse=descending)


_JUMPS = {
    ("dehydration", "I", "II"): "snap-through: I → II",
    ("dehydration", "II", "III"): "the anther opens: II → III",
    ("rehydration", "III", "II"): "the walls close: III → II",
    ("rehydration", "II", "I"): "fold: jumps back to I",
}


def path_frames(
    params: AntherParams | None = None,
    *,
    path: str = "both",
    frames: int = 60,
    lambda_range: tuple = LAMBDA_RANGE,
    transitions=None,
    n_points: int = 121,
    hold: int = HOLD,
) -> list:
    r"""The frames of the dehydration and/or rehydration path (no drawing).

    **Arguments:**

    - `params`: an [`antherjax.AntherParams`][] (default: the lily preset of Fig. 2).
    - `path`: `"dehydration"` (λ0⁺ falling from the wet end), `"rehydration"` (rising from
      the dry end) or `"both"` (one after the other: the hysteresis loop).
    - `frames`: frames per path, before the transitions are inserted and the jumps held.
    - `lambda_range`: `(dry, wet)` ends of the sweep.
    - `transitions`: precomputed [`antherjax.transitions`][] of `params` (computed if omitted).
    - `n_points`: points per wall; `hold`: frames each jump is held for.

    **Returns:** a list of [`antherjax.plots.animation.Frame`][].
    """
    params = AntherParams.lily() if params is None else params
    if path not in ("dehydration", "rehydration", "both"):
        raise ParameterError(f"path must be dehydration, rehydration or both, got {path!r}")
    if not (isinstance(frames, int) and frames >= 2):
        raise ParameterError(f"frames must be an integer >= 2, got {frames!r}")
    lo, hi = (float(v) for v in lambda_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise ParameterError(f"lambda range must be 0 < dry < wet, got {lambda_range!r}")
    tr = _transitions(params) if transitions is None else transitions
    events = [float(tr.opening), float(tr.snap_through), float(tr.fold), float(tr.release)]
    paths = ("dehydration", "rehydration") if path == "both" else (path,)
    out = []
    for p in paths:
        prev = None
        for lam in _lambdas(lo, hi, frames, events, descending=p == "dehydration"):
            eq = equilibrium(params, lam, path=p, transitions=tr)
            shape = eq.shape(n_points)
            caption = _JUMPS.get((p, prev, eq.case), "") if prev is not None else ""
            frame = Frame(p, float(lam), eq.case, np.asarray(shape.x), np.asarray(shape.y),
                          float(eq.y_symmetry), caption)
            out.extend([frame] * (hold if caption else 1))
            prev = eq.case
    return out


def animate(
    out: str,
    params: AntherParams | None = None,
    *,
    path: str = "both",
    frames: int = 40,
    fps: float = 12.0,
    lambda_range: tuple = LAMBDA_RANGE,
    transitions=None,
    dpi: int = 80,
    title: str | None = None,
    progress=None,
) -> dict:
    r"""Write an animation of the dehydration and/or rehydration path to `out`.

    **Arguments:**

    - `out`: the file to write: `.gif` (Pillow, always available) or `.mp4` (needs `ffmpeg`
      on the PATH).
    - `params`, `path`, `frames`, `lambda_range`, `transitions`: as
      [`antherjax.plots.animation.path_frames`][].
    - `fps`: frames per second; `dpi`: resolution; `title`: figure title.
    - `progress`: optional callable receiving progress messages.

    **Returns:** a dict with `out`, `frames` (count), `events` (the captions in order, with
    their λ0⁺) and `seconds` (wall time).
    """
    import matplotlib.pyplot as plt
    from matplotlib import animation

    say = progress or (lambda msg: None)
    suffix = os.path.splitext(out)[1].lower()
    if suffix not in (".gif", ".mp4"):
        raise InputError(f"cannot write {out!r}: the animation file must end in .gif or .mp4")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise InputError("writing .mp4 needs ffmpeg on the PATH (not found); write a .gif instead")
    if not (isinstance(fps, (int, float)) and math.isfinite(fps) and fps > 0):
        raise ParameterError(f"fps must be a positive number, got {fps!r}")
    start = time.perf_counter()
    params = AntherParams.lily() if params is None else params
    seq = path_frames(params, path=path, frames=frames, lambda_range=lambda_range,
                      transitions=transitions)
    say(f"{len(seq)} frames computed in {time.perf_counter() - start:.1f} s")

    xs = np.concatenate([f.x for f in seq])
    ys = np.concatenate([f.y for f in seq])
    x0 = float(params.x0)
    xmax = max(float(np.max(np.abs(xs))), x0) * 1.08
    ylo, yhi = min(float(np.min(ys)), 0.0), float(np.max(ys))
    pad = 0.06 * (yhi - ylo)
    fig, (ax, ax_b) = plt.subplots(1, 2, figsize=(10, 4.6),
                                   gridspec_kw=dict(width_ratios=[1.1, 1]))
    ax.set_xlim(-xmax, xmax)
    ax.set_ylim(ylo - pad, yhi + pad)
    ax.set_aspect("equal")
    ax.axvline(0.0, color="0.75", lw=0.7, ls=":")
    ax.plot([-x0, x0], [0.0, 0.0], color="0.3", lw=3, solid_capstyle="butt")
    ax.set_xlabel("x / L0")
    ax.set_ylabel("y / L0")
    (wall,) = ax.plot([], [], lw=2.2)
    (mirror,) = ax.plot([], [], lw=2.2)
    label = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=10)
    caption = ax.set_title(" ", fontsize=12, fontweight="bold", color="0.15")
    lo, hi = (float(v) for v in lambda_range)
    ax_b.set_xlim(hi + 0.02 * (hi - lo), lo - 0.02 * (hi - lo))  # dehydration runs left → right
    ysym = np.array([f.y_symmetry for f in seq])
    span = float(np.ptp(ysym)) or 1.0
    ax_b.set_ylim(float(np.min(ysym)) - 0.08 * span, float(np.max(ysym)) + 0.08 * span)
    ax_b.set_xlabel("λ0⁺ (falls as the epidermis dehydrates)")
    ax_b.set_ylabel("y at the symmetry line / L0")
    traces = {
        p: ax_b.plot([], [], color="k", lw=1.2, ls="-" if p == "dehydration" else "--",
                     label=p)[0]
        for p in ("dehydration", "rehydration")
    }
    (marker,) = ax_b.plot([], [], "o", ms=8, mec="k")
    ax_b.legend(loc="upper right", fontsize=8)
    fig.suptitle(title or "Anther wall on the dehydration and rehydration paths", fontsize=11)
    fig.tight_layout()

    def draw(i):
        f = seq[i]
        colour = CASE_COLOURS[f.case]
        wall.set_data(f.x, f.y)
        mirror.set_data(-f.x, f.y)
        wall.set_color(colour)
        mirror.set_color(colour)
        label.set_text(f"{f.path}\nλ0⁺ = {f.lambda_plus:.3f}   case {f.case}")
        caption.set_text(f.caption)
        for p, line in traces.items():
            done = [g for g in seq[: i + 1] if g.path == p]
            line.set_data([g.lambda_plus for g in done], [g.y_symmetry for g in done])
        marker.set_data([f.lambda_plus], [f.y_symmetry])
        marker.set_color(colour)
        marker.set_markeredgecolor("k")
        return wall, mirror, label, caption, marker, *traces.values()

    anim = animation.FuncAnimation(fig, draw, frames=len(seq), blit=False)
    writer = (animation.PillowWriter(fps=fps) if suffix == ".gif"
              else animation.FFMpegWriter(fps=fps))
    directory = os.path.dirname(os.path.abspath(out))
    os.makedirs(directory, exist_ok=True)
    t_write = time.perf_counter()
    last = [t_write]

    def tick(i, n):
        now = time.perf_counter()
        if now - last[0] > 2.0 or i + 1 == n:
            say(f"writing frame {i + 1}/{n}")
            last[0] = now

    anim.save(out, writer=writer, dpi=dpi, progress_callback=tick)
    plt.close(fig)
    events = []
    for f in seq:
        if f.caption and (not events or events[-1]["caption"] != f.caption
                          or events[-1]["path"] != f.path):
            events.append({"path": f.path, "caption": f.caption, "lambda_plus": f.lambda_plus})
    seconds = time.perf_counter() - start
    say(f"wrote {out} ({len(seq)} frames, {seconds:.1f} s)")
    return {"out": out, "frames": len(seq), "events": events, "seconds": seconds}
