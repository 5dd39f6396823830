r"""Plane geometry of the fit: rigid maps, the signed point-to-curve distance (to a polyline,
to the smooth spline through it, and to a circular arc in closed form), weighted Kabsch/ICP
placement, and the outline's own curvature.

Points are arrays of shape (..., 2). The data→model map is $q = R(\varphi)\,d + t$ with
$R(\varphi)$ the anticlockwise rotation by φ; [`rotate`][antherjax.fit.geometry.rotate] is the
one implementation of $R$, on NumPy (host) and JAX (traced) arrays alike.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from ..cache import program
from ..model import rod
from .free import array_module


def rotate(xy, angle):
    """Points `xy` (..., 2) rotated anticlockwise by `angle` (radians) about the origin."""
    xp = array_module(xy, angle)
    c, s = xp.cos(angle), xp.sin(angle)
    return xp.stack([c * xy[..., 0] - s * xy[..., 1], s * xy[..., 0] + c * xy[..., 1]], -1)


def to_model_frame(data, rotation, translation):
    """The data→model rigid map: R(rotation) data + translation."""
    return rotate(data, rotation) + translation


def from_model_frame(points, rotation, translation):
    """The inverse of [`to_model_frame`][antherjax.fit.geometry.to_model_frame]."""
    return rotate(points - translation, -rotation)


def signed_distance(q, cx, cy):
    """Signed distance of points q (n, 2) to the polyline (cx, cy); + on the left of it."""
    a = jnp.stack([cx[:-1], cy[:-1]], axis=-1)
    ab = jnp.stack([cx[1:], cy[1:]], axis=-1) - a
    ap = q[:, None, :] - a[None, :, :]
    len2 = jnp.sum(ab * ab, axis=-1)
    t = jnp.sum(ap * ab[None], axis=-1) / len2[None]
    tc = jnp.clip(t, 0.0, 1.0)
    diff = ap - tc[..., None] * ab[None]
    d2 = jnp.sum(diff * diff, axis=-1)
    j = jnp.argmin(jax.lax.stop_gradient(d2), axis=1)
    pick = lambda arr: jnp.take_along_axis(arr, j[:, None], axis=1)[:, 0]  # noqa: E731
    ab_j = ab[j]
    ap_j = jnp.take_along_axis(ap, j[:, None, None], axis=1)[:, 0]
    cross = ab_j[:, 0] * ap_j[:, 1] - ab_j[:, 1] * ap_j[:, 0]
    t_j = pick(t)
    interior = (t_j > 0.0) & (t_j < 1.0)
    perp = cross / jnp.sqrt(len2[j])
    end = jnp.where(cross >= 0, 1.0, -1.0) * jnp.sqrt(pick(d2) + 1e-30)
    return jnp.where(interior, perp, end)


def arc_distance(q, x_start, y_start, theta_start, lam, dtheta, length):
    r"""Signed distance (+ on the left) of points q (n, 2) to the circular arc of
    [`antherjax.model.rod.arc`][] on s ∈ [0, `length`], in closed form: no projection search.

    About the arc's midpoint $P_m$ (tangent $t_m$, left normal $n_m$), with $w = q - P_m$,
    $a = w\cdot t_m$, $b = w\cdot n_m$ and the curvature $\kappa = \theta'/\lambda$, the
    signed distance to the whole circle and the arc length from $P_m$ to the foot are

    $$d = \frac{2b - \kappa(a^2 + b^2)}{1 + \sqrt{(1 - \kappa b)^2 + \kappa^2a^2}},\qquad
      \sigma^* = \frac{\operatorname{atan2}(\kappa a,\ 1 - \kappa b)}{\kappa},$$

    both smooth through κ = 0 (there d = b and σ* = a: a straight wall needs no special case).
    Where |σ*| exceeds half the arc's length λ·`length` the nearest point is the nearer end, and
    d is the distance to it, signed by the side of its tangent, which meets the circle's at the
    arc's ends (C¹ in q and in the arc). Measured from the midpoint, the foot's angle lies in
    (−π, π], so any arc turning through less than 2π is resolved; one turning further covers
    the whole circle, where d is the distance to it."""
    half = 0.5 * length
    xm, ym, thm = rod.arc(x_start, y_start, theta_start, lam, dtheta, half)
    wx, wy = q[:, 0] - xm, q[:, 1] - ym
    c, s = jnp.cos(thm), jnp.sin(thm)
    a, b = c * wx + s * wy, -s * wx + c * wy
    kappa = dtheta / lam
    g = 1.0 - kappa * b
    d_circle = (2.0 * b - kappa * (a * a + b * b)) / (1.0 + jnp.sqrt(g * g + (kappa * a) ** 2
                                                                      + 1e-30))
    # σ* = (a/g)·atan(x)/x with x = κa/g where the foot lies within 45° of the midpoint as
    # seen from the centre (always so as κ → 0); elsewhere |κ|·|w| ≳ 1/2, so κ is far from 0
    # and atan2(κa, g)/κ is safe.
    near = (g > 0) & (jnp.abs(kappa * a) < g)
    x = jnp.where(near, kappa * a / jnp.where(near, g, 1.0), 0.0)
    small = jnp.abs(x) < 1e-4
    x_ = jnp.where(small, 1.0, x)
    atanc = jnp.where(small, 1.0 - x * x / 3.0, jnp.arctan(x_) / x_)
    k_ = jnp.where(near, 1.0, kappa)
    foot = jnp.where(near, a / jnp.where(near, g, 1.0) * atanc, jnp.arctan2(kappa * a, g) / k_)
    inside = jnp.abs(jax.lax.stop_gradient(foot)) <= lam * half
    ends = []
    for s_end in (0.0, length):
        xe, ye, the = rod.arc(x_start, y_start, theta_start, lam, dtheta, s_end)
        rx, ry = q[:, 0] - xe, q[:, 1] - ye
        cross = jnp.cos(the) * ry - jnp.sin(the) * rx
        ends.append(jnp.where(cross >= 0, 1.0, -1.0) * jnp.sqrt(rx * rx + ry * ry + 1e-30))
    d_end = jnp.where(jnp.abs(ends[0]) <= jnp.abs(ends[1]), ends[0], ends[1])
    return jnp.where(inside, d_circle, d_end)


@functools.lru_cache(maxsize=8)
def spline_operator(m: int) -> np.ndarray:
    """The (m, m) matrix that maps m points, knots at unit spacing, to the second derivatives
    of their not-a-knot cubic spline (host side, cached: a constant of the traced code)."""
    a = np.zeros((m, m))
    rhs = np.zeros((m, m))
    for i in range(1, m - 1):
        a[i, i - 1 : i + 2] = (1.0, 4.0, 1.0)
        rhs[i, i - 1 : i + 2] = (6.0, -12.0, 6.0)
    # Not-a-knot: the third derivative is continuous at the second and the penultimate knots.
    a[0, :3] = (1.0, -2.0, 1.0)
    a[-1, -3:] = (1.0, -2.0, 1.0)
    return np.linalg.solve(a, rhs)


def _segment(pts, mom, u):
    """Spline point, first and second derivative at parameters u (one per point)."""
    m = pts.shape[0]
    j = jnp.clip(jnp.floor(u), 0, m - 2).astype(jnp.int32)
    t = (u - j)[:, None]
    p0, p1, m0, m1 = pts[j], pts[j + 1], mom[j], mom[j + 1]
    s = 1.0 - t
    c = s * p0 + t * p1 + ((s**3 - s) * m0 + (t**3 - t) * m1) / 6.0
    dc = p1 - p0 + ((1.0 - 3.0 * s**2) * m0 + (3.0 * t**2 - 1.0) * m1) / 6.0
    ddc = s * m0 + t * m1
    return c, dc, ddc


def curve_distance(q, cx, cy, newton: int = 4):
    r"""Signed distance of points q (n, 2) to the *smooth* wall through the polyline (cx, cy),
    + on its left, and the foot points' curve parameters in [0, 1].

    The wall is the not-a-knot cubic spline through the vertices (C², knots at the vertices);
    each point is projected onto it exactly: from its nearest polyline segment, `newton`
    Newton steps on $(C(u) - q)\cdot C'(u) = 0$. Unlike the polyline distance (whose foot
    jumps between segments, so its curvature in the parameters jumps), the distance is then a
    smooth function of the wall and the point — what observed information by finite
    differences needs. The foot is held fixed under differentiation (its first-order effect
    vanishes at the exact foot); beyond an end the distance is to the end point.
    """
    m = cx.shape[0]
    pts = jnp.stack([cx, cy], -1)
    mom = jnp.asarray(spline_operator(int(m))) @ pts
    qs, ps, ms = (jax.lax.stop_gradient(a) for a in (q, pts, mom))
    a = ps[:-1]
    ab = ps[1:] - a
    ap = qs[:, None, :] - a[None]
    t = jnp.clip(jnp.sum(ap * ab[None], -1) / jnp.sum(ab * ab, -1)[None], 0.0, 1.0)
    d2 = jnp.sum((ap - t[..., None] * ab[None]) ** 2, -1)
    j = jnp.argmin(d2, axis=1)
    u = j + jnp.take_along_axis(t, j[:, None], axis=1)[:, 0]

    def step(u, _):
        c, dc, ddc = _segment(ps, ms, u)
        e = c - qs
        g = jnp.sum(e * dc, -1)
        h = jnp.sum(dc * dc, -1) + jnp.sum(e * ddc, -1)
        h = jnp.where(h > 0, h, jnp.sum(dc * dc, -1))
        return jnp.clip(u - g / h, 0.0, m - 1.0), None

    u, _ = jax.lax.scan(step, u, None, length=newton)
    u = jax.lax.stop_gradient(u)
    c, dc, _ = _segment(pts, mom, u)
    e = q - c
    cross = dc[:, 0] * e[:, 1] - dc[:, 1] * e[:, 0]
    perp = cross / jnp.sqrt(jnp.sum(dc * dc, -1))
    end = jnp.where(cross >= 0, 1.0, -1.0) * jnp.sqrt(jnp.sum(e * e, -1) + 1e-30)
    interior = (u > 0.0) & (u < m - 1.0)
    return jnp.where(interior, perp, end), u / (m - 1.0)


def kabsch(w, src, dst):
    """Weighted 2-D Kabsch: rotation angle and translation with R src + t ≈ dst (closed form:
    the angle is atan2 of the weighted cross and dot sums of the centred pairs)."""
    cs, cd = w @ src, w @ dst
    a, b = src - cs, dst - cd
    dot = jnp.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    cross = jnp.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    rot = jnp.arctan2(cross, dot)
    return rot, cd - rotate(cs, rot)


#: Outline points (spread evenly by index) on which the placement hypotheses are refined and
#: compared; the chosen one is then refined and scored on every point.
HYPOTHESIS_POINTS = 24
#: ICP iterations per hypothesis on those points, and on every point for the chosen one.
HYPOTHESIS_ICP, FINAL_ICP = 4, 2


@program("fit-placement")
def place_on_curves(data, w, curves, as_traced):
    """Best rigid placement of one outline on each of a set of model curves, and its misfit.

    Correspondence by arc length under six hypotheses — the outline covers the whole wall,
    starts at the base, ends at the tip, each for the outline traced base → tip and tip → base
    — each refined by `HYPOTHESIS_ICP` ICP iterations (nearest model vertex) and scored on
    `HYPOTHESIS_POINTS` of the outline's points; the best hypothesis is then refined by
    `FINAL_ICP` iterations and scored on every point (the placement of a point set does not
    depend on its order, so an outline traced the wrong way round is placed as well as the
    right one). Comparing the hypotheses on a subset makes the scan 2–3× cheaper for 64–128
    points; the final full iterations give the same misfit as refining every hypothesis on
    every point. `data` (n, 2) centred, in L0 units; `w` (n,) weights (0 on padding, which
    comes last); `curves` (k, m, 2); `as_traced` (a boolean array) keeps only the three
    hypotheses of the outline traced base → tip. **Returns:** weighted mean-square signed
    distance (k,), rotation (k,), translation (k, 2).
    """
    w = w / jnp.sum(w)
    sd = jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.hypot(*jnp.diff(data, axis=0).T))])
    total = sd[-1]
    used = jnp.sum(w > 0)
    pick = jnp.round(jnp.linspace(0.0, used - 1.0, HYPOTHESIS_POINTS)).astype(int)
    data_few, w_few = data[pick], w[pick] / jnp.sum(w[pick])

    def icp(points, weights, curve):
        def step(placement, _):
            q = to_model_frame(points, *placement)
            d2 = jnp.sum((q[:, None, :] - curve[None]) ** 2, -1)
            return kabsch(weights, points, curve[jnp.argmin(d2, axis=1)]), None

        return step

    def one_curve(curve):
        sm = jnp.concatenate([jnp.zeros(1),
                              jnp.cumsum(jnp.hypot(*jnp.diff(curve, axis=0).T))])
        length = sm[-1]
        back = total - sd  # arc length from the last point: the outline traced tip → base
        hyps = jnp.stack([sd / total * length, jnp.clip(sd, 0.0, length),
                          jnp.clip(length - (total - sd), 0.0, length),
                          back / total * length, jnp.clip(back, 0.0, length),
                          jnp.clip(length - sd, 0.0, length)])

        def one_hyp(target):
            m = jnp.stack([jnp.interp(target, sm, curve[:, 0]),
                           jnp.interp(target, sm, curve[:, 1])], -1)
            (rot, t), _ = jax.lax.scan(icp(data_few, w_few, curve), kabsch(w, data, m), None,
                                       length=HYPOTHESIS_ICP)
            d = signed_distance(to_model_frame(data_few, rot, t), curve[:, 0], curve[:, 1])
            return jnp.sum(w_few * d**2), rot, t

        cost, rot, t = jax.vmap(one_hyp)(hyps)
        j = jnp.argmin(jnp.where(as_traced & (jnp.arange(6) >= 3), jnp.inf, cost))
        (rot, t), _ = jax.lax.scan(icp(data, w, curve), (rot[j], t[j]), None, length=FINAL_ICP)
        d = signed_distance(to_model_frame(data, rot, t), curve[:, 0], curve[:, 1])
        return jnp.sum(w * d**2), rot, t

    return jax.vmap(one_curve)(curves)


def circle_curvature(data):
    """Signed curvature of the circle through the points `data` (n, 2) (algebraic fit;
    anticlockwise from first to last point positive). Host side."""
    x, y = data[:, 0], data[:, 1]
    a = np.stack([x, y, np.ones_like(x)], -1)
    sol, *_ = np.linalg.lstsq(a, x**2 + y**2, rcond=None)
    cx, cy = sol[0] / 2, sol[1] / 2
    r = math.sqrt(max(sol[2] + cx**2 + cy**2, 1e-30))
    d = np.diff(data, axis=0)
    turn = np.sum(d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0])
    return math.copysign(1.0 / r, turn)


def coverage(data, rotation, translation, cx, cy):
    """Fraction of the polyline (cx, cy)'s vertices between the nearest ones to the first and
    last mapped data points (host side): how much of the wall an outline covers."""
    q = to_model_frame(np.asarray(data), float(rotation), np.asarray(translation))
    idx = np.argmin((q[:, None, 0] - cx[None]) ** 2 + (q[:, None, 1] - cy[None]) ** 2, axis=1)
    return float(idx.max() - idx.min()) / (len(cx) - 1)
