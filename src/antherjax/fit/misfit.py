r"""The misfit of one outline: its preparation and its weighted point-to-wall residual.

The outline (µm, any placement) is centred, scaled by L0 and mapped into the model frame by
a rigid motion (rotation φ, translation t) fitted jointly with the free model parameters (and
L0* itself when it is free). The distance of each traced point is its *signed distance to the
model wall* — the smooth spline through the `n_model` wall points of
[`antherjax.fit.curve.case_wall`][], projected onto exactly
([`antherjax.fit.geometry.curve_distance`][]) — in µm. Its residual is that distance passed
through the loss ([`robust`][antherjax.fit.misfit.robust]: $\tilde r = \operatorname{sign}(d)
\sqrt{2\rho(d)}$, so that $\sum \tilde r^2 = 2\sum\rho$ and Levenberg–Marquardt minimises the
robust cost), times the square root of the point's weight: 1 for every click by default
(`weights="uniform"`: the tracing noise is independent per click), or its share of the
outline's length (`weights="arclength"`), so that densely clicked stretches do not dominate. Point-to-curve distances
need no point correspondences, so an outline that covers only part of the wall is fitted by the
part it covers. Outlines are padded to a multiple of 32 points (weight 0) so that batches of
similar sizes share one compilation.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..cache import program, to_device
from ..errors import ParameterError
from .curve import CaseState, WallSpec, case_wall, sensitivity
from .free import FreeMap
from .geometry import curve_distance, to_model_frame
from .outline import Outline, validate_points

#: Residual of a point where the equilibrium solve failed (per unit weight): large and constant,
#: so Levenberg–Marquardt rejects the step; a residual this large marks a failed solve.
FAILED_RESIDUAL = 1e3
#: The losses: ρ(d) on a distance d (µm) with scale c; "linear" is plain least squares.
LOSSES = ("linear", "soft_l1", "huber", "cauchy")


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


# ----------------------------------------------------------------------------- the loss
def check_loss(loss: str) -> str:
    if loss not in LOSSES:
        raise ParameterError(f"loss must be one of {', '.join(LOSSES)}, got {loss!r}")
    return loss


def _ratio(x2, small, exact, series, xp=jnp):
    """`exact(x2)`, or its series where x2 is tiny (gradient-safe double where)."""
    tiny = x2 < small
    return xp.where(tiny, series(x2), exact(xp.where(tiny, 1.0, x2)))


def robust(d, scale, loss: str, xp=jnp):
    r"""Signed residual $\tilde r = d\,g(d^2/c^2)$ with $\tilde r^2 = 2\rho(d)$ (traceable;
    smooth in d except Huber's kink of ρ'' at |d| = c).

    - `"linear"`: $\rho = d^2/2$;
    - `"soft_l1"` (pseudo-Huber): $\rho = c^2(\sqrt{1 + d^2/c^2} - 1)$ — quadratic for
      |d| ≪ c, linear (bounded influence c) for |d| ≫ c;
    - `"huber"`: $\rho = d^2/2$ for |d| ≤ c, $c|d| - c^2/2$ beyond;
    - `"cauchy"`: $\rho = \tfrac{c^2}{2}\log(1 + d^2/c^2)$ (redescending: far points lose their
      influence altogether; not convex).

    `xp`: the array module (`numpy` on the host: eager `jax.numpy` would load one small
    compiled program per operation).
    """
    if loss == "linear":
        return d
    x2 = (d / scale) ** 2
    if loss == "soft_l1":
        g = xp.sqrt(2.0 / (1.0 + xp.sqrt(1.0 + x2)))
    elif loss == "huber":
        g = _ratio(x2, 1.0, lambda v: xp.sqrt((2.0 * xp.sqrt(v) - 1.0) / v),
                   lambda v: xp.ones_like(v), xp)
    else:
        g = _ratio(x2, 1e-6, lambda v: xp.sqrt(xp.log1p(v) / v),
                   lambda v: 1.0 - v / 4.0, xp)
    return d * g


def robust_of_code(d, scale, code):
    """[`antherjax.fit.misfit.robust`][] with the loss given as data, its index in `LOSSES`
    (traceable): every loss is evaluated and one kept, so one compiled residual serves them
    all (a robust fit's convex start and its final loss load one program, not two)."""
    return jnp.select([code == i for i in range(len(LOSSES))],
                      [robust(d, scale, loss) for loss in LOSSES])


def influence(d, scale, loss: str) -> np.ndarray:
    """ψ(d) = ρ'(d) (host side): what the sandwich covariance and the outlier weights use."""
    d = np.asarray(d, dtype=float)
    if loss == "linear":
        return d
    x2 = (d / scale) ** 2
    if loss == "soft_l1":
        return d / np.sqrt(1.0 + x2)
    if loss == "huber":
        return np.clip(d, -scale, scale)
    return d / (1.0 + x2)


def curvature(d, scale, loss: str) -> np.ndarray:
    """ψ'(d) = ρ''(d) (host side)."""
    d = np.asarray(d, dtype=float)
    if loss == "linear":
        return np.ones_like(d)
    x2 = (d / scale) ** 2
    if loss == "soft_l1":
        return (1.0 + x2) ** -1.5
    if loss == "huber":
        return (x2 <= 1.0).astype(float)
    return (1.0 - x2) / (1.0 + x2) ** 2


def slope(d, scale, loss: str) -> np.ndarray:
    """d r̃ / d d = ψ(d) / r̃(d) (host side; > 0): turns the Jacobian of the robust residual
    into that of the plain distances."""
    d = np.asarray(d, dtype=float)
    if loss == "linear":
        return np.ones_like(d)
    rt = robust(d, float(scale), loss, xp=np)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = influence(d, scale, loss) / rt
    return np.where(np.abs(d) > 1e-12 * scale, out, 1.0)


# ----------------------------------------------------------------------------- the residual
class MisfitSpec(NamedTuple):
    """The static part of a residual: the forced case's wall, the free-parameter map and the
    loss (one of `LOSSES`, or None where it is data: `ResidualArgs.loss_code`)."""

    wall: WallSpec
    free: FreeMap
    loss: str | None = "linear"


class ResidualArgs(NamedTuple):
    """The array part of a residual (a pytree): packed parameters that are not free
    (`p_base`), the Newton anchor (`p_anchor`, `u_anchor`), the data (in units of `L0_um`)
    and the weights, the loss scale (µm; unused by the linear loss). `sens` (∂u/∂p at the
    anchor) is filled in by [`anchored`][antherjax.fit.misfit.anchored], `loss_code` by
    [`loss_as_data`][antherjax.fit.misfit.loss_as_data]."""

    p_base: jax.Array
    p_anchor: jax.Array
    u_anchor: jax.Array
    data: jax.Array
    sw: jax.Array
    L0_um: float
    scale: float = 1.0
    sens: jax.Array | None = None
    loss_code: jax.Array | None = None

    @classmethod
    def of(cls, p_base, p_anchor, u_anchor, prob: Problem, L0_um: float,
           scale: float = 1.0) -> "ResidualArgs":
        return cls(to_device(p_base), to_device(p_anchor), to_device(u_anchor),
                   to_device(prob.data), to_device(prob.sw), float(L0_um), float(scale))


class Residual(NamedTuple):
    """A residual evaluation with what it computed on the way (the `aux` of the Jacobian)."""

    r: jax.Array  # weighted residuals (µm): sqrt(w) r̃(d)
    x: jax.Array  # the model wall (model frame, L0 units)
    y: jax.Array
    state: CaseState
    ok: jax.Array  # the equilibrium solve converged and r is finite
    d: jax.Array  # signed distances (µm), unweighted
    foot: jax.Array  # the foot points' reference arc length s on the wall, in [0, 1]
    L0_um: jax.Array  # the wall length used (fitted when free)


def loss_as_data(args: ResidualArgs, spec: MisfitSpec) -> tuple[ResidualArgs, MisfitSpec]:
    """`(args, spec)` with the loss moved from the static `spec` into `args` (its index in
    `LOSSES`): the compiled programs are keyed on their static arguments, and the loss is the
    only part of a robust fit's start (`soft_l1`) and finish (`cauchy`) that differs."""
    if spec.loss is None:
        return args, spec
    return (args._replace(loss_code=np.int64(LOSSES.index(spec.loss))),
            spec._replace(loss=None))


def anchored(args: ResidualArgs, spec: MisfitSpec) -> ResidualArgs:
    """`args` with the anchor's sensitivity ∂u/∂p (traceable; zeros for case III)."""
    sens = sensitivity(args.p_anchor, args.u_anchor, spec.wall)
    u_anchor = jnp.zeros(3) if spec.wall.case == 3 else args.u_anchor
    return args._replace(u_anchor=u_anchor, sens=sens)


def residual_aux(z, args: ResidualArgs, spec: MisfitSpec):
    """(r, `Residual`) at the fit coordinates z, for anchored `args`."""
    p, rot, t = spec.free.unpack(z, args.p_base)
    L0 = jnp.asarray(spec.free.length(z, args.L0_um), dtype=float)
    cx, cy, state, ok = case_wall(p, args.p_anchor, args.u_anchor, args.sens, spec.wall)
    data = args.data * (args.L0_um / L0) if spec.free.has_length else args.data
    dist, foot = curve_distance(to_model_frame(data, rot, t), cx, cy)
    d = dist * L0
    r = args.sw * (robust(d, args.scale, spec.loss) if spec.loss is not None
                   else robust_of_code(d, args.scale, args.loss_code))
    ok = ok & jnp.all(jnp.isfinite(r))
    # A failed Newton solve gives a large constant misfit: Levenberg–Marquardt rejects the step.
    r = jnp.where(ok, r, FAILED_RESIDUAL * jnp.maximum(args.sw, 1e-3))
    return r, Residual(r, cx, cy, state, ok, d, foot, L0)


def residual(z, args: ResidualArgs, spec: MisfitSpec):
    return residual_aux(z, args, spec)[0]


# checks="nan": the only run-time check is diffrax's on the save points, a fixed increasing
# grid here (antherjax.cache.Program).
@program("fit-jacobian", static_argnums=(2,), checks="nan")
def _jacobian(z, args: ResidualArgs, spec: MisfitSpec):
    return jax.jacfwd(residual_aux, has_aux=True)(z, anchored(args, spec), spec)


def jacobian(z, args: ResidualArgs, spec: MisfitSpec):
    """The residual Jacobian at z (forward mode, through the Newton solve) and the
    `Residual` there (one compiled program for every loss)."""
    return _jacobian(z, *loss_as_data(args, spec))
