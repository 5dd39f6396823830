r"""Does the model describe this outline? The checks behind `FitResult.adequate` and
`FitResult.warnings`, the outline's own noise level, the robust scale and the outliers.

All on the host (NumPy), after the fit, from the traced points, their signed distances d (µm)
to the fitted wall and their foot points s ∈ [0, 1] on it:

- **Noise of the outline itself** ([`outline_noise`][antherjax.fit.diagnostics.outline_noise]):
  every 5 consecutive points get a least-squares parabola in their chord's frame (a
  second difference that allows for the wall's curvature and for uneven clicking); its residual
  sum of squares is σ²χ²₂ for tracing noise σ per coordinate, so σ̂² = median / (2 ln 2). The
  median keeps a few mis-clicks from inflating it much.
- **Robust scale and outliers.** s = 1.4826 × median |d| (the MAD of the distances about 0);
  a point is an *outlier* if |d| > `OUTLIER_K` s.
- **Misfit against noise**: s > `NOISE_RATIO` × max(σ̂, floor) (floor `FLOOR_REL` L0*: what the
  model's own wall resolves) means the fitted wall misses the outline by more than its tracing
  noise — a systematic misfit.
- **Smoothness**: σ̂ or s above `ROUGH_REL` of the outline's extent — the points do not follow
  a curve at all (a point cloud, a scrambled order).
- **Length**: the traced length (inliers, thinned and noise-corrected:
  [`traced_length`][antherjax.fit.diagnostics.traced_length]) against the fitted wall's length
  λ·L0* between the first and the last foot point; a ratio outside `LENGTH_RANGE` means wrong
  units or a wrong L0*. And the traced length against the whole wall's: under `MIN_SHARE` of
  it (an outline in mm against an L0* in µm is a speck on the wall, which fits any small
  stretch of it) nothing about the wall is determined.
- **Runs** (Wald–Wolfowitz) of same-signed residuals along the wall (inliers, ordered by s):
  z < −`RUNS_Z` (far fewer runs than random signs give) with s above the floor is a systematic
  misfit.
- **Outliers**: more than `OUTLIER_SHARE` of the points; with plain least squares
  (`robust=False`), any: they pull that fit.
- **Leverage**: a point whose leverage h_i (the hat-matrix diagonal of the robust residuals'
  Jacobian at the fit, [`leverage`][antherjax.fit.diagnostics.leverage]) exceeds
  `LEVERAGE_WARN` fixes a direction of the fit almost alone: an error Δ in it shows in its
  own residual as only (1 − h_i)Δ (to first order) and moves the fit by the rest, so the
  outlier test may not see it. That is what an isolated point does (the demo walls' tip
  point lies 730–880 µm from its neighbour, against a median spacing of 12–15 µm; moved by
  150 µm, λ0⁺ came out 1.726 ± 0.006 for a true 1.6, and the outlier test named its
  neighbours instead). A warning names such a point where it is also `GAP_WARN` times the
  median spacing from its nearer neighbour (then tracing more points near it helps); it
  leaves the fit adequate (the point may be right).
- **Direction**: the foot points run from the tip to the base as the point index grows
  (Spearman correlation < −0.5): the outline was traced tip → base. The fit itself does not
  depend on the order of the points (point-to-curve distances; the starts try both orders), so
  it is fitted the right way round; a warning says so. Where the shape does not tell the ends
  apart (an open wall traced in part is a circular arc) and the traced order fits about as
  well, the fit keeps the file's order instead and warns of the other reading
  ([`antherjax.fit.casefit.as_traced`][], `ORDER_EXCESS`).

`adequate` is true when the fit converged and none of the checks that question the model
(misfit against noise, smoothness, length, runs, outlier share) fired; the direction, the
outliers found, a lone point that fixes the fit and a partial closed wall are reported as
warnings that leave it true.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

#: Outlier threshold, in robust scales s.
OUTLIER_K = 4.0
#: Misfit against noise: s above this many times the outline's own noise level.
NOISE_RATIO = 2.0
#: Noise floor, relative to L0* (µm per µm of wall): below it misfit is numerical.
FLOOR_REL = 1e-4
#: Noise or misfit above this fraction of the outline's extent: not a traced curve.
ROUGH_REL = 0.05
#: Plausible range of traced length / fitted wall length over the traced stretch.
LENGTH_RANGE = (0.8, 1.25)
#: Smallest traced length, as a share of the whole fitted wall's length λ·L0*.
MIN_SHARE = 0.05
#: Runs test: a z-score below −RUNS_Z is a systematic misfit.
RUNS_Z = 3.0
#: Largest share of outliers for an adequate fit.
OUTLIER_SHARE = 0.2
#: Robust scale from the median absolute distance.
MAD = 1.4826
#: Leverage above which a point fixes a direction of the fit almost alone; it is named where
#: it is also `GAP_WARN` times the outline's median spacing from its nearer neighbour. Why
#: both: leverage is a first-order measure. The closed demo wall's first point has 0.947 at
#: the usual spacing, yet moved by 150 µm it was caught as an outlier, λ0⁺ unmoved; its
#: isolated tip point (0.969) was not, and λ0⁺ moved by 20 error bars. Evenly clicked
#: synthetic walls (60 points, whole or from s = 0.25) have none above 0.65.
LEVERAGE_WARN = 0.9
GAP_WARN = 5.0
# How a robust point fit treats the points it names as outliers; the posterior, which leaves
# them out of its likelihood, says so instead.
DOWN_WEIGHTED = "; mis-clicks? they are down-weighted by the robust loss"


def outline_noise(xy) -> float:
    """Tracing noise σ̂ (µm, per coordinate) from the outline alone: the median residual of
    local parabolas through every 5 consecutive points (see the module docstring)."""
    xy = np.asarray(xy, dtype=float)
    if len(xy) < 5:
        return math.nan
    idx = np.arange(len(xy) - 4)[:, None] + np.arange(5)[None]
    win = xy[idx]  # (k, 5, 2)
    chord = win[:, -1] - win[:, 0]
    norm = np.linalg.norm(chord, axis=1)
    ok = norm > 0
    e = chord[ok] / norm[ok, None]
    c = win[ok] - win[ok].mean(1, keepdims=True)
    u = np.einsum("kpi,ki->kp", c, e)
    v = c[..., 1] * e[:, None, 0] - c[..., 0] * e[:, None, 1]
    scale = np.maximum(np.abs(u).max(1, keepdims=True), 1e-300)
    us = u / scale
    a = np.stack([np.ones_like(us), us, us**2], -1)  # (k, 5, 3)
    ata = np.einsum("kpi,kpj->kij", a, a) + 1e-12 * np.eye(3)
    atb = np.einsum("kpi,kp->ki", a, v)
    sol = np.linalg.solve(ata, atb[..., None])[..., 0]
    rss = np.sum((v - np.einsum("kpi,ki->kp", a, sol)) ** 2, axis=1)
    if not len(rss):
        return math.nan
    return float(math.sqrt(np.median(rss) / (2.0 * math.log(2.0))))


def robust_scale(d) -> float:
    """s = 1.4826 × median |d| (µm)."""
    d = np.asarray(d, dtype=float)
    return float(MAD * np.median(np.abs(d))) if len(d) else math.nan


def traced_length(xy, noise: float) -> float:
    """Polyline length of `xy` (µm) less the part that tracing noise `noise` adds: the points
    are thinned to a stride that makes the chords at least 5 noise levels long, and a chord of
    length h between points with noise σ, on average √(h² + 2σ²) long across the wall, is
    shortened accordingly."""
    xy = np.asarray(xy, dtype=float)
    noise = noise if math.isfinite(noise) else 0.0
    if len(xy) < 2:
        return 0.0
    gap = median_spacing(xy)
    stride = max(1, int(math.ceil(5.0 * noise / gap))) if gap > 0 else 1
    keep = np.unique(np.concatenate([np.arange(0, len(xy), stride), [len(xy) - 1]]))
    seg2 = np.sum(np.diff(xy[keep], axis=0) ** 2, axis=1)
    return float(np.sum(np.sqrt(np.maximum(seg2 - 2.0 * noise**2, 0.25 * seg2))))


def runs_z(signs) -> float:
    """Wald–Wolfowitz runs test of a ±1 sequence: (runs − expected) / sd (0 if undefined)."""
    signs = np.asarray(signs)
    n_pos, n_neg = int(np.sum(signs > 0)), int(np.sum(signs <= 0))
    n = n_pos + n_neg
    if n_pos == 0 or n_neg == 0 or n < 3:
        return 0.0
    runs = 1 + int(np.sum(np.diff(signs > 0) != 0))
    mean = 2.0 * n_pos * n_neg / n + 1.0
    var = (mean - 1.0) * (mean - 2.0) / (n - 1.0)
    return float((runs - mean) / math.sqrt(var)) if var > 0 else 0.0


def spearman(a, b) -> float:
    """Rank correlation of two sequences."""
    ra = np.argsort(np.argsort(a)).astype(float)
    rb = np.argsort(np.argsort(b)).astype(float)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = math.sqrt(float(np.sum(ra**2) * np.sum(rb**2)))
    return float(np.sum(ra * rb) / den) if den > 0 else 0.0


def wall_length_between(x, y, L0_um, s0, s1) -> float:
    """Length (µm) of the model wall (model frame points at equally spaced s) between s0, s1."""
    seg = np.hypot(np.diff(x), np.diff(y)) * L0_um
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.linspace(0.0, 1.0, len(x))
    return float(np.interp(s1, s, cum) - np.interp(s0, s, cum))


def leverage(jac) -> np.ndarray:
    r"""Each row's leverage $h_i = [J (J^\top J)^{+} J^\top]_{ii}$ for the Jacobian `jac`
    (rows, p) of the residuals in the fit's coordinates, by SVD (the columns' numerical span;
    0 ≤ h_i ≤ 1, Σ h_i = the rank). With a robust loss, pass the Jacobian of its residuals r̃:
    a point it down-weights then has a small leverage. $1 - h_i$ is how much of an error in
    point i its own residual shows (∂r_i/∂y_i for least squares)."""
    jac = np.asarray(jac, dtype=float)
    if jac.size == 0 or not np.all(np.isfinite(jac)):
        return np.zeros(jac.shape[0])
    u, sv, _ = np.linalg.svd(jac, full_matrices=False)
    keep = sv > 1e-10 * (sv[0] if sv.size else 0.0)
    return np.sum(u[:, keep] ** 2, axis=1)


def median_spacing(xy) -> float:
    """The median distance (µm) between consecutive points (nan for fewer than two)."""
    xy = np.asarray(xy, dtype=float)
    return float(np.median(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else math.nan


def neighbour_gaps(xy) -> np.ndarray:
    """Each point's distance (µm) to its nearer neighbour in the traced order (nan for a lone
    point)."""
    step = np.hypot(*np.diff(np.asarray(xy, dtype=float), axis=0).T)
    pad = np.full(1, np.nan)
    return np.fmin(np.concatenate([pad, step]), np.concatenate([step, pad]))


class Diagnostics(NamedTuple):
    """What the checks found (µm where a length)."""

    noise_um: float  # σ̂ of the outline itself
    scale_um: float  # robust scale s of the distances
    outliers: tuple  # 0-based indices of the outline's points
    length_ratio: float  # traced length / fitted wall length over the traced stretch
    runs_z: float
    reversed: bool  # traced tip → base
    adequate: bool
    warnings: tuple  # sentences
    leverage_max: float = math.nan  # the largest point's leverage (nan: not computed)

    def to_dict(self) -> dict:
        return {"noise_um": self.noise_um, "scale_um": self.scale_um,
                "length_ratio": self.length_ratio, "runs_z": self.runs_z,
                "reversed": self.reversed,
                "leverage_max": None if math.isnan(self.leverage_max) else self.leverage_max}


def diagnose(xy, d, foot, x, y, L0_um, *, converged: bool, L0_given: float | None = None,
             L0_free: bool = False, robust: bool = True, lev=None) -> Diagnostics:
    """Run the checks of the module docstring on a fitted outline: `xy` (n, 2) its points
    (µm), `d`, `foot` their distances (µm) and foot points, (`x`, `y`) the fitted wall (model
    frame), `L0_um` the wall length used; `L0_given` its start when it was fitted; `robust`
    whether the fit's loss down-weights outliers (with plain least squares they pull the fit,
    so any outlier makes it inadequate); `lev` the points' leverage
    ([`leverage`][antherjax.fit.diagnostics.leverage]), or None to skip that check."""
    xy, d, foot = np.asarray(xy, float), np.asarray(d, float), np.asarray(foot, float)
    n = len(xy)
    noise = outline_noise(xy)
    scale = robust_scale(d)
    floor = FLOOR_REL * L0_um
    outl = np.flatnonzero(np.abs(d) > OUTLIER_K * max(scale, floor))
    inl = np.setdiff1d(np.arange(n), outl)
    warnings, bad = [], []
    if outl.size:
        named = (f"{outl.size} of {n} points are outliers (more than {OUTLIER_K:g} robust "
                 f"scales, {OUTLIER_K * max(scale, floor):.3g} um, off the wall): points "
                 f"{', '.join(str(int(i)) for i in outl[:12])}"
                 + (" ..." if outl.size > 12 else ""))
        if robust:
            warnings.append(named + DOWN_WEIGHTED)
        else:
            bad.append(named + "; mis-clicks? they pull this least-squares fit: refit with a "
                       "robust loss (the default, cauchy)")
    if outl.size > OUTLIER_SHARE * n:
        bad.append(f"{outl.size / n:.0%} of the points are outliers (more than "
                   f"{OUTLIER_SHARE:.0%}): the model does not describe most of this outline")
    extent = float(np.max(np.ptp(xy, axis=0)))
    ref_noise = max(noise, floor) if math.isfinite(noise) else floor
    if max(noise if math.isfinite(noise) else 0.0, scale) > ROUGH_REL * extent:
        bad.append(f"the points do not follow a smooth curve (noise {noise:.3g} um, misfit "
                   f"{scale:.3g} um, against an extent of {extent:.3g} um): a point cloud or "
                   "points out of order?")
    elif scale > NOISE_RATIO * ref_noise:
        bad.append(f"the misfit ({scale:.3g} um, robust) is {scale / ref_noise:.1f} times the "
                   f"tracing noise estimated from the outline itself ({noise:.3g} um): the "
                   "fitted wall misses the outline systematically (another case, other fixed "
                   "parameters, or not this model)")
    order = inl[np.argsort(foot[inl])] if inl.size else inl
    z_runs = runs_z(np.sign(d[order])) if order.size else 0.0
    if z_runs < -RUNS_Z and scale > floor:
        bad.append(f"the residuals have long runs of one sign along the wall (runs test "
                   f"z = {z_runs:.1f}): a systematic misfit")
    s0, s1 = (float(foot[inl].min()), float(foot[inl].max())) if inl.size else (0.0, 1.0)
    wall_len = wall_length_between(x, y, L0_um, s0, s1)
    traced = traced_length(xy[inl], noise) if inl.size > 1 else 0.0
    ratio = traced / wall_len if wall_len > 0 else math.inf
    lo, hi = LENGTH_RANGE
    if not lo <= ratio <= hi:
        hint = ("the outline is longer than the wall it is fitted to" if ratio > hi else
                "the outline is shorter than the wall it is fitted to")
        bad.append(f"{hint}: traced length {traced:.4g} um against {wall_len:.4g} um of the "
                   f"fitted wall (lambda x L0 over the traced stretch; ratio {ratio:.2f}, "
                   f"expected {lo:g}-{hi:g}): wrong units or a wrong L0?")
    whole = wall_length_between(x, y, L0_um, 0.0, 1.0)
    if whole > 0 and traced < MIN_SHARE * whole:
        bad.append(f"the outline is {traced:.3g} um long, {traced / whole:.1%} of the "
                   f"{whole:.4g} um wall it is fitted to (under {MIN_SHARE:.0%}): wrong units "
                   "(mm or pixels read as um?) or a wrong L0?")
    rev = inl.size >= 3 and spearman(inl, foot[inl]) < -0.5
    if rev:
        warnings.append("the outline runs from the tip to the base (the convention is base to "
                        "tip); it was fitted the right way round (the order of the points does "
                        "not change the fit)")
    lev_max = math.nan
    if lev is not None and len(lev) >= n:
        lev = np.asarray(lev[:n], dtype=float)
        lev_max = float(np.max(lev)) if n else math.nan
        gaps = neighbour_gaps(xy)
        spacing = median_spacing(xy)
        lone = np.flatnonzero((lev > LEVERAGE_WARN) & (gaps > GAP_WARN * spacing))
        for i in lone[:3]:
            h = float(lev[i])
            warnings.append(
                f"point {int(i)} fixes a direction of the fit almost alone (leverage {h:.3f}): "
                f"an error there shows as only {1 - h:.1%} of itself in its residual and moves "
                f"the fit by the rest, so the outlier test may not see it; it lies "
                f"{gaps[i]:.3g} um from its nearer neighbour (median spacing "
                f"{spacing:.3g} um): check it, or trace more points near it")
    if L0_free and L0_given is not None and not 0.5 < L0_um / L0_given < 2.0:
        warnings.append(f"the fitted L0 ({L0_um:.4g} um) is far from its start ({L0_given:.4g} "
                        "um): check the start value and the units")
    if not converged:
        bad.append("the fit did not converge")
    return Diagnostics(noise, scale, tuple(int(i) for i in outl), ratio, z_runs, bool(rev),
                       not bad, tuple(bad + warnings), lev_max)
