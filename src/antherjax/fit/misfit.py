r"""The misfit of one outline: its preparation and its weighted point-to-wall residual.

The outline (µm, any placement) is centred, scaled by L0 and mapped into the model frame by
a rigid motion (rotation φ, translation t) fitted jointly with the free model parameters. The
residual of each traced point is its *signed distance to the model wall* (a polyline of
`n_model` points, [`antherjax.fit.curve.case_wall`][]), in µm, times the square root of its
weight: its share of the outline's length (`weights="arclength"`), so densely clicked stretches
do not dominate. Point-to-curve distances need no point correspondences, so an outline that
covers only part of the wall is fitted by the part it covers. Outlines are padded to a multiple
of 32 points (weight 0) so that batches of similar sizes share one compilation.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import ParameterError
from .curve import CaseState, WallSpec, case_wall, sensitivity
from .free import FreeMap
from .geometry import signed_distance, to_model_frame
from .outline import Outline, validate_points

#: Residual of a point where the equilibrium solve failed (per unit weight): large and constant,
#: so Levenberg–Marquardt rejects the step; a residual this large marks a failed solve.
FAILED_RESIDUAL = 1e3


# ----------------------------------------------------------------------------- the outline
def outline_points(outline, mirror: bool = False) -> np.ndarray:
    """The outline's points (n, 2) in µm (validated; x → −x when `mirror`)."""
    xy = np.asarray(outline.xy) if isinstance(outline, Outline) else validate_points(outline)
    if mirror:
        xy = xy * np.array([-1.0, 1.0])
    return xy


def point_weights(xy, mode: str) -> np.ndarray:
    """Per-point weights (mean 1): `"arclength"` (each point's share of the outline's length)
    or `"uniform"`."""
    if mode == "uniform":
        return np.ones(len(xy))
    if mode != "arclength":
        raise ParameterError(f"weights must be 'arclength' or 'uniform', got {mode!r}")
    seg = np.hypot(*np.diff(xy, axis=0).T)
    w = np.zeros(len(xy))
    w[:-1] += 0.5 * seg
    w[1:] += 0.5 * seg
    return w / w.mean()


def padded_size(n: int, block: int = 32) -> int:
    """Points after padding n to a multiple of `block` (at least one block)."""
    return max(block, int(math.ceil(n / block)) * block)


class Problem(NamedTuple):
    """Host-side description of one outline's fit (padded to `len(data)` points)."""

    data: np.ndarray  # centred, in L0 units (mirrored if asked)
    centre: np.ndarray  # µm
    sw: np.ndarray  # square roots of the weights (0 on padding)
    n: int  # real points


def prepare(outline, L0_um: float, mirror: bool, weights: str, n_pad: int) -> Problem:
    xy = outline_points(outline, mirror)
    centre = xy.mean(0)
    data = (xy - centre) / L0_um
    w = point_weights(xy, weights)
    pad = n_pad - len(xy)
    data = np.concatenate([data, np.repeat(data[-1:], pad, 0)])
    sw = np.concatenate([np.sqrt(w), np.zeros(pad)])
    return Problem(data, centre, sw, len(xy))


def rms(r, prob: Problem) -> float:
    """RMS misfit (µm) of the outline's real points from the weighted residual `r`."""
    return float(np.sqrt(np.mean((r[: prob.n] / prob.sw[: prob.n]) ** 2)))


# ----------------------------------------------------------------------------- the residual
class MisfitSpec(NamedTuple):
    """The static part of a residual: the forced case's wall and the free-parameter map."""

    wall: WallSpec
    free: FreeMap


class ResidualArgs(NamedTuple):
    """The array part of a residual (a pytree): packed parameters that are not free
    (`p_base`), the Newton anchor (`p_anchor`, `u_anchor`), the data and the weights.
    `sens` (∂u/∂p at the anchor) is filled in by [`anchored`][antherjax.fit.misfit.anchored]."""

    p_base: jax.Array
    p_anchor: jax.Array
    u_anchor: jax.Array
    data: jax.Array
    sw: jax.Array
    L0_um: float
    sens: jax.Array | None = None

    @classmethod
    def of(cls, p_base, p_anchor, u_anchor, prob: Problem, L0_um: float) -> "ResidualArgs":
        return cls(jnp.asarray(p_base), jnp.asarray(p_anchor), jnp.asarray(u_anchor),
                   jnp.asarray(prob.data), jnp.asarray(prob.sw), float(L0_um))


class Residual(NamedTuple):
    """A residual evaluation with what it computed on the way (the `aux` of the Jacobian)."""

    r: jax.Array  # weighted signed distances (µm)
    x: jax.Array  # the model wall
    y: jax.Array
    state: CaseState
    ok: jax.Array  # the equilibrium solve converged and r is finite


def anchored(args: ResidualArgs, spec: MisfitSpec) -> ResidualArgs:
    """`args` with the anchor's sensitivity ∂u/∂p (traceable; zeros for case III)."""
    sens = sensitivity(args.p_anchor, args.u_anchor, spec.wall)
    u_anchor = jnp.zeros(3) if spec.wall.case == 3 else args.u_anchor
    return args._replace(u_anchor=u_anchor, sens=sens)


def residual_aux(z, args: ResidualArgs, spec: MisfitSpec):
    """(r, `Residual`) at the fit coordinates z, for anchored `args`."""
    p, rot, t = spec.free.unpack(z, args.p_base)
    cx, cy, state, ok = case_wall(p, args.p_anchor, args.u_anchor, args.sens, spec.wall)
    r = args.sw * signed_distance(to_model_frame(args.data, rot, t), cx, cy) * args.L0_um
    ok = ok & jnp.all(jnp.isfinite(r))
    # A failed Newton solve gives a large constant misfit: Levenberg–Marquardt rejects the step.
    r = jnp.where(ok, r, FAILED_RESIDUAL * jnp.maximum(args.sw, 1e-3))
    return r, Residual(r, cx, cy, state, ok)


def residual(z, args: ResidualArgs, spec: MisfitSpec):
    return residual_aux(z, args, spec)[0]


@functools.partial(jax.jit, static_argnums=2)
def jacobian(z, args: ResidualArgs, spec: MisfitSpec):
    """The residual Jacobian at z (forward mode, through the Newton solve) and the
    `Residual` there."""
    return jax.jacfwd(residual_aux, has_aux=True)(z, anchored(args, spec), spec)
