r"""Plane geometry of the fit: rigid maps, the signed point-to-curve distance, weighted
Kabsch/ICP placement, and the outline's own curvature.

Points are arrays of shape (..., 2). The data→model map is $q = R(\varphi)\,d + t$ with
$R(\varphi)$ the anticlockwise rotation by φ; [`rotate`][antherjax.fit.geometry.rotate] is the
one implementation of $R$, on NumPy (host) and JAX (traced) arrays alike.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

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


def kabsch(w, src, dst):
    """Weighted 2-D Kabsch: rotation angle and translation with R src + t ≈ dst (closed form:
    the angle is atan2 of the weighted cross and dot sums of the centred pairs)."""
    cs, cd = w @ src, w @ dst
    a, b = src - cs, dst - cd
    dot = jnp.sum(w * (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    cross = jnp.sum(w * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    rot = jnp.arctan2(cross, dot)
    return rot, cd - rotate(cs, rot)


@jax.jit
def place_on_curves(data, w, curves):
    """Best rigid placement of one outline on each of a set of model curves, and its misfit.

    Correspondence by arc length under three hypotheses — the outline covers the whole wall,
    starts at the base, ends at the tip — refined by four ICP iterations (nearest model
    vertex); the best hypothesis is kept. `data` (n, 2) centred, in L0 units; `w` (n,) weights
    (0 on padding); `curves` (k, m, 2). **Returns:** weighted mean-square signed distance (k,),
    rotation (k,), translation (k, 2).
    """
    w = w / jnp.sum(w)
    sd = jnp.concatenate([jnp.zeros(1), jnp.cumsum(jnp.hypot(*jnp.diff(data, axis=0).T))])
    total = sd[-1]

    def one_curve(curve):
        sm = jnp.concatenate([jnp.zeros(1),
                              jnp.cumsum(jnp.hypot(*jnp.diff(curve, axis=0).T))])
        length = sm[-1]
        hyps = jnp.stack([sd / total * length, jnp.clip(sd, 0.0, length),
                          jnp.clip(length - (total - sd), 0.0, length)])

        def one_hyp(target):
            m = jnp.stack([jnp.interp(target, sm, curve[:, 0]),
                           jnp.interp(target, sm, curve[:, 1])], -1)

            def icp(placement, _):
                q = to_model_frame(data, *placement)
                d2 = jnp.sum((q[:, None, :] - curve[None]) ** 2, -1)
                return kabsch(w, data, curve[jnp.argmin(d2, axis=1)]), None

            (rot, t), _ = jax.lax.scan(icp, kabsch(w, data, m), None, length=4)
            d = signed_distance(to_model_frame(data, rot, t), curve[:, 0], curve[:, 1])
            return jnp.sum(w * d**2), rot, t

        cost, rot, t = jax.vmap(one_hyp)(hyps)
        j = jnp.argmin(cost)
        return cost[j], rot[j], t[j]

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
