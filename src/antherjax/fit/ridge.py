r"""The λ0⁺–Φ ridge of a posterior: the sampler's coordinates (the ridge straightened, then
whitened) and the Newton anchors along it.

A wall's shape fixes its curvature κ̃0 + Φ(λ0⁺ − λ0⁻)/(1 + β) far better than Φ and λ0⁺
apart, so with both free the posterior is a long, narrow ridge on which

$$m = \log\Phi + \log|\lambda_0^+ - \lambda_0^-| - \log(1 + \beta)$$

is nearly constant (on the curled and open demo walls m varies by sd 0.003–0.007 while λ0⁺
ranges over 0.2–0.5; measured on their posterior draws). In the sampler's logit coordinates θ
([`antherjax.fit.likelihood.to_z`][]) that ridge is curved, and no constant metric follows
a curved ridge: the adapted step size is set by its narrow width where it bends, and NUTS
needs 30–330 leapfrog steps a draw to travel its length.

So the chains run in φ = S(θ): in the (λ0⁺, Φ) plane of θ a rotation by 45°,
a = (θ_λ − sθ_Φ)/√2 and b = (θ_λ + sθ_Φ)/√2 (s = sign(λ0⁺ − λ0⁻) at the point fit), then a
shear,

$$\varphi_\lambda = a,\qquad \varphi_\Phi = b - G(a),$$

where G(a) is b on the ridge through the point fit (m = m₀) at a and at θ's other coordinates
([`ridge_b`][antherjax.fit.ridge.ridge_b]); every other entry is unchanged. Both steps have
unit |Jacobian| whatever G is, so the posterior density is the same function, with no
Jacobian term: only the geometry the sampler meets changes, and the ridge becomes the
straight line φ_Φ ≈ 0. Then φ = φ₀ + Lη, L the Cholesky factor of the point fit's Laplace
covariance carried to φ (JΣJᵀ, J = ∂S/∂θ at θ₀): the chains' η is O(1) in every direction
(see [`antherjax.fit.chains.whitened`][]).

Why rotated: along the ridge θ_λ rises and sθ_Φ falls, so a runs monotonically along all of
it, from −∞ where it leaves Φ's prior to +∞ where it leaves λ0⁺'s, and both ends are the
logit's smooth exponential tails. A shear of θ_Φ over θ_λ alone (the chains' coordinates
until 2026-12-20) must follow the ridge's θ_Φ up to +∞ at the λ0⁺ where it reaches Φ's upper
bound: there the map's slope had no bound, and the end of the partial demo wall's posterior
was a log barrier in φ_λ, 10⁻³ wide, against a funnel in φ_Φ 250× wider than at the fit.
Its divergent trajectories ended there (Φ held at 50, λ0⁺ below the ridge's end, log density
10³–10⁵ below the draws').

The placement is slid along the outline's arc as well ([`slide`][antherjax.fit.ridge.slide]):
an outline that covers only part of the wall slides along it, a rotation about the centre of
curvature that the (rotation, tx, ty) placement sees as a thin curved sheet.

The shear is off (S = identity) unless λ0⁺ and Φ are both free, and where the point fit has
λ0⁺ = λ0⁻.

**Newton anchors along the ridge** ([`ridge_anchors`][antherjax.fit.ridge.ridge_anchors]).
The likelihood's Newton solve starts from a first-order guess u_a + S(p − p_a) about an
anchor equilibrium; about the point fit alone that guess was too far off 0.3–0.4 down the
ridge (the partial demo wall's posterior reaches 0.4 below its fit), and Newton diverged
there although the case has an admissible equilibrium: the log density fell to −∞, which
cut the posterior off and made half the transitions divergent. So the anchors are exact
equilibria along the ridge, continued from the fit in steps of `ANCHOR_STEP` in λ0⁺, and each
solve starts from the nearest ([`antherjax.fit.likelihood.nearest_anchor`][]). And because
the check at draws cannot see such a cut (it re-solves points inside it), the posterior asks
[`solver_edges`][antherjax.fit.ridge.solver_edges] whether its λ0⁺ range ends where an
independent `aj.equilibrium` still finds the case. [`prior_edges`][antherjax.fit.ridge.prior_edges] names
an end where the ridge runs out of Φ's prior instead.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..analysis.equilibrium import equilibrium
from ..cache import program
from ..model.params import FIELDS
from ..solvers import shooting
from .curve import WallSpec, case_wall, sensitivity
from .free import NAMES, FreeMap, array_module
from .geometry import rotate
from .likelihood import Target, fast_wall, from_z, nearest_anchor, to_z

_SQRT2 = 2.0 ** 0.5
_PHI, _BETA, _LMINUS, _LPLUS = (NAMES.index(n) for n in ("phi", "beta", "lambda_minus",
                                                          "lambda_plus"))


class Frame(NamedTuple):
    """The map from the chains' η to the position θ (a pytree, see the module docstring)."""

    phi0: jax.Array  # S(θ₀)
    chol: jax.Array  # L, the Cholesky factor of the Laplace covariance in φ
    m0: jax.Array  # m at the point fit
    side: jax.Array  # sign(λ0⁺ − λ0⁻) at the point fit; 0 turns the shear off
    pivot: jax.Array  # (r₀, t₀ − C): the slide along the outline's arc; t₀ − C = 0 turns it off


def sheared(free: FreeMap) -> bool:
    """Whether the shear applies: λ0⁺ and Φ both free."""
    return "lambda_plus" in free.names and "phi" in free.names


def log_curvature(p):
    """(m, sign(λ0⁺ − λ0⁻)) of a packed parameter vector p (NumPy or JAX; traceable)."""
    xp = array_module(p)
    d = p[_LPLUS] - p[_LMINUS]
    return xp.log(p[_PHI]) + xp.log(xp.abs(d)) - xp.log1p(p[_BETA]), xp.sign(d)


def log_phi_on_ridge(p, m, d):
    """log Φ on the ridge m at d = sign · (λ0⁺ − λ0⁻) > 0, with p's β (NumPy or JAX)."""
    xp = array_module(p, d)
    return m + xp.log1p(p[_BETA]) - xp.log(d)


def ridge_log_curvature(theta, target: Target, free: FreeMap):
    """(m, sign(λ0⁺ − λ0⁻)) at the position θ (traceable)."""
    return log_curvature(free.set(target.p_base, to_z(theta, target, free.size)))


#: Bisection steps, then Newton steps, of the ridge's parameter w in [`ridge_b`][]: straight-line
#: code (a loop's per-iteration overhead on CPU would cost more than its arithmetic).
BISECTIONS, NEWTONS = 12, 5
#: w's range (λ0⁺ = λ_a + (λ_b − λ_a)σ(w)): σ(±30) ≈ 10⁻¹³; beyond it the ridge is continued
#: along its tangent, where the posterior has no mass.
RIDGE_W = 30.0
_TINY = 1e-300


class RidgeEnds(NamedTuple):
    """The ridge m = m₀ at one β and λ0⁻ ([`ridge_ends`][antherjax.fit.ridge.ridge_ends])."""

    up: jax.Array  # Φ falls with λ0⁺ (side > 0)
    lm: jax.Array  # λ0⁻
    lam_lo: jax.Array  # λ0⁺'s prior bounds
    lam_hi: jax.Array
    d_min: jax.Array  # d = side·(λ0⁺ − λ0⁻) at Φ's upper prior bound
    d_max: jax.Array  # ... and at its lower one
    lam_a: jax.Array  # the λ0⁺ interval in which λ0⁺ and Φ are both inside their priors
    lam_b: jax.Array
    delta: jax.Array  # its length (at least 1e-12 λ0⁺'s upper bound)


def ridge_ends(p, target: Target, free: FreeMap, m0, side) -> RidgeEnds:
    """What the ridge m = m₀ is at p's β and λ0⁻, whatever point of it (traceable): whether
    Φ falls with λ0⁺ (side > 0), λ0⁻, λ0⁺'s prior bounds, d = side·(λ0⁺ − λ0⁻) at Φ's upper
    and lower prior bounds, and the interval (λ_a, λ_b) of λ0⁺ in which both λ0⁺ and
    Φ = e^{m₀}(1 + β)/d are inside their priors, with its length Δ: a
    [`RidgeEnds`][antherjax.fit.ridge.RidgeEnds]."""
    kl, kp = free.names.index("lambda_plus"), free.names.index("phi")
    lam_lo = jnp.exp(target.offset[kl])
    lam_hi = jnp.exp(target.offset[kl] + target.width[kl])
    c = jnp.exp(m0 + jnp.log1p(p[_BETA]))
    d_min = c / jnp.exp(target.offset[kp] + target.width[kp])  # Φ at its upper bound
    d_max = c / jnp.exp(target.offset[kp])
    lm = p[_LMINUS]
    up = side > 0
    lam_a = jnp.maximum(lam_lo, jnp.where(up, lm + d_min, lm - d_max))
    lam_b = jnp.minimum(lam_hi, jnp.where(up, lm + d_max, lm - d_min))
    delta = jnp.maximum(lam_b - lam_a, 1e-12 * lam_hi)
    return RidgeEnds(up, lm, lam_lo, lam_hi, d_min, d_max, lam_a, lam_b, delta)


def ridge_logits(w, ends):
    """(θ_λ, θ_Φ) of the point of the ridge `ends`
    ([`ridge_ends`][antherjax.fit.ridge.ridge_ends]) at parameter w (traceable):
    λ0⁺ = λ_a + Δσ(w) = λ_b − Δσ(−w). Each logit is log(gap to its lower bound) − log(gap to
    its upper bound), the gaps written from whichever end is near, so that w = ±30 keeps full
    precision."""
    up, lm, lam_lo, lam_hi, d_min, d_max, lam_a, lam_b, delta = ends
    e_lo, e_hi = delta * jax.nn.sigmoid(w), delta * jax.nn.sigmoid(-w)
    pos = lambda x: jnp.maximum(x, _TINY)  # noqa: E731
    theta_l = (jnp.log(pos(jnp.log1p(pos((lam_a - lam_lo) + e_lo) / lam_lo)))
               - jnp.log(pos(-jnp.log1p(-pos((lam_hi - lam_b) + e_hi) / lam_hi))))
    above_min = jnp.where(up, (lam_a - lm - d_min) + e_lo, (lm - d_min - lam_b) + e_hi)
    below_max = jnp.where(up, (lm + d_max - lam_b) + e_hi, (lam_a - lm + d_max) + e_lo)
    gap_hi = jnp.log1p(pos(above_min) / d_min)  # log Φ_max − log Φ
    gap_lo = -jnp.log1p(-pos(below_max) / d_max)  # log Φ − log Φ_min
    return theta_l, jnp.log(pos(gap_lo)) - jnp.log(pos(gap_hi))


def ridge_b(a, p, target: Target, free: FreeMap, m0, side):
    """G(a): b on the ridge at a, in the rotated coordinates a = (θ_λ − sθ_Φ)/√2,
    b = (θ_λ + sθ_Φ)/√2, s = `side` (traceable; β and λ0⁻ from `p`).

    a is monotone along the ridge, from −∞ where it leaves Φ's prior (or λ0⁺'s lower bound)
    to +∞ where it leaves λ0⁺'s upper bound (or Φ's lower bound): w solves a(w) = a by
    bisection on ±`RIDGE_W`, then Newton, with a and the ridge held fixed (no derivative is
    carried through the search); G is then the first-order value about that w,
    b(w) + b'(w)/a'(w)·(a − a(w)), which is exact at the root, carries the implicit
    derivative, and continues the ridge along its tangent past ±`RIDGE_W`."""
    s = jnp.where(side < 0, -1.0, 1.0)
    ends = ridge_ends(p, target, free, m0, side)

    def ab(w, ends):
        tl, tp = ridge_logits(w, ends)
        return jnp.stack([tl - s * tp, tl + s * tp]) / _SQRT2

    fixed = jax.tree_util.tree_map(jax.lax.stop_gradient, ends)
    a_ = jax.lax.stop_gradient(a)
    lo, hi = jnp.asarray(-RIDGE_W, dtype=float), jnp.asarray(RIDGE_W, dtype=float)
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        below = ab(mid, fixed)[0] < a_
        lo, hi = jnp.where(below, mid, lo), jnp.where(below, hi, mid)
    w = 0.5 * (lo + hi)
    for _ in range(NEWTONS):
        val, slope = jax.jvp(lambda v: ab(v, fixed)[0], (w,), (jnp.ones_like(w),))
        w = jnp.clip(w - (val - a_) / slope, lo, hi)
    val, slope = jax.jvp(lambda v: ab(v, ends), (w,), (jnp.ones_like(w),))
    return val[1] + slope[1] / slope[0] * (a - val[0])


def shear(theta, frame_or_m0, target: Target, free: FreeMap, inverse: bool = False):
    r"""S(θ) (or S⁻¹(φ) with `inverse`); `frame_or_m0` a `Frame` or (m₀, side).

    $$\varphi_\lambda = a = (\theta_\lambda - s\theta_\Phi)/\sqrt2,\qquad
      \varphi_\Phi = b - G(a),\quad b = (\theta_\lambda + s\theta_\Phi)/\sqrt2,$$

    a rotation (or a reflection, s = −1) then a shear: unit |Jacobian|. Every other entry is
    unchanged; G reads only β and λ0⁻ from them ([`ridge_b`][antherjax.fit.ridge.ridge_b])."""
    if not sheared(free):
        return theta
    m0, side = ((frame_or_m0.m0, frame_or_m0.side) if isinstance(frame_or_m0, Frame)
                else frame_or_m0)
    kl, kp = free.names.index("lambda_plus"), free.names.index("phi")
    p = free.set(target.p_base, to_z(theta, target, free.size))
    s = jnp.where(side < 0, -1.0, 1.0)
    if inverse:
        a = theta[kl]
        b = theta[kp] + ridge_b(a, p, target, free, m0, side)
        out = theta.at[kl].set((a + b) / _SQRT2).at[kp].set(s * (b - a) / _SQRT2)
    else:
        a = (theta[kl] - s * theta[kp]) / _SQRT2
        b = (theta[kl] + s * theta[kp]) / _SQRT2
        out = theta.at[kl].set(a).at[kp].set(b - ridge_b(a, p, target, free, m0, side))
    return jnp.where(side != 0, out, theta)


#: The slide is off where the outline's best-fitting circle has a radius above this (in L0):
#: such an outline is nearly straight, and sliding along it is a translation, which the
#: linear whitening already follows.
SLIDE_MAX_RADIUS = 5.0


def outline_pivot(theta0, target: Target, k: int) -> np.ndarray:
    """(r₀, t₀ − C) of the slide at the point fit θ₀ (host): its rotation r₀ and translation
    t₀, and C the centre of the circle that best fits the outline's points placed in the
    model frame (Kåsa's algebraic fit: |q|² = 2C·q + c by least squares). Lever 0 where the
    fit is degenerate or its radius is above `SLIDE_MAX_RADIUS`."""
    theta0 = np.asarray(theta0, dtype=float)
    r0, t0 = theta0[k], theta0[k + 1:k + 3]
    x = np.asarray(target.data.points)[np.asarray(target.data.weights) > 0]
    q = np.asarray(rotate(x, r0)) + t0
    a = np.column_stack([2.0 * q, np.ones(len(q))])
    sol, _, rank, _ = np.linalg.lstsq(a, np.sum(q * q, axis=1), rcond=None)
    centre = sol[:2]
    radius2 = sol[2] + centre @ centre
    lever = t0 - centre
    if rank < 3 or not np.isfinite(radius2) or radius2 > SLIDE_MAX_RADIUS ** 2:
        lever = np.zeros(2)
    return np.concatenate([[r0], lever])


def slide(theta, pivot, k: int, inverse: bool = False):
    r"""The slide of the placement along the outline's arc: the translation less what a
    rotation about the arc's centre C brings with it,

    $$\varphi_t = \theta_t - \big(R(\theta_r - r_0) - I\big)(t_0 - C),$$

    (with `inverse`, θ_t = φ_t + the same term; θ_r = φ_r), a unit-Jacobian shear.

    Why: an outline that covers only part of the wall can slide along it, and a slide is a
    rotation about the centre of curvature, not about the outline's centroid, which the
    placement rotates about: in (rotation, tx, ty) the posterior is a thin curved sheet,
    which no constant metric follows (the partial demo wall: rotation sd 0.08 rad, ty sd
    0.056 L0, of which 0.019 is left about the slide; docs/fitting.md, (6))."""
    dr = theta[k] - pivot[0]
    lever = pivot[1:3]
    move = rotate(lever, dr) - lever
    return theta.at[k + 1:k + 3].add(move if inverse else -move)


def position(eta, frame: Frame, target: Target, free: FreeMap):
    """θ of the chains' coordinates η: S⁻¹(φ₀ + Lη) (traceable; unit-determinant up to L)."""
    phi = slide(frame.phi0 + frame.chol @ eta, frame.pivot, free.size, inverse=True)
    return shear(phi, frame, target, free, inverse=True)


@program("posterior-positions", static_argnums=(3,))
def positions(etas, frame: Frame, target: Target, free: FreeMap):
    """θ of each row of `etas` (see [`position`][antherjax.fit.ridge.position])."""
    return jax.vmap(lambda eta: position(eta, frame, target, free))(etas)


@program("posterior-shear", static_argnums=(3,))
def _shear_at(theta0, pivot, target: Target, free: FreeMap):
    if sheared(free):
        m0, side = ridge_log_curvature(theta0, target, free)
    else:
        m0, side = jnp.zeros(()), jnp.zeros(())
    fwd = lambda th: slide(shear(th, (m0, side), target, free), pivot, free.size)  # noqa: E731
    return fwd(theta0), jax.jacfwd(fwd)(theta0), m0, side


def make_frame(theta0, cov, target: Target, free: FreeMap) -> Frame:
    """The frame at the point fit θ₀ with its Laplace covariance `cov` (in θ) (host)."""
    pivot = outline_pivot(theta0, target, free.size)
    phi0, jac, m0, side = _shear_at(jnp.asarray(theta0, dtype=float), jnp.asarray(pivot),
                                    target, free)
    jac = np.asarray(jac)
    cov_phi = jac @ np.asarray(cov) @ jac.T
    chol = np.linalg.cholesky(0.5 * (cov_phi + cov_phi.T))
    return Frame(phi0, jnp.asarray(chol), m0, side, jnp.asarray(pivot))


def step_along_ridge(z, target: Target, free: FreeMap, d_lambda: float) -> np.ndarray:
    """Fit coordinates `z` moved by `d_lambda` in λ0⁺ along the ridge through them (m, the
    other free parameters and the placement kept; host). Past λ0⁻ the Φ entry is NaN."""
    z = np.array(z, dtype=float)
    p = np.asarray(free.set(np.asarray(target.p_base), z))
    m, side = log_curvature(p)
    lam = p[_LPLUS] + d_lambda
    with np.errstate(divide="ignore", invalid="ignore"):
        z[free.names.index("lambda_plus")] = np.log(lam)
        z[free.names.index("phi")] = log_phi_on_ridge(p, m, side * (lam - p[_LMINUS]))
    return z


def along_ridge(theta, target: Target, free: FreeMap, d_lambda: float) -> np.ndarray:
    """The position θ moved by `d_lambda` in λ0⁺ along the ridge through it
    ([`step_along_ridge`][antherjax.fit.ridge.step_along_ridge] in θ; host). Outside Φ's
    prior interval the result's Φ entry is not finite."""
    z = step_along_ridge(np.asarray(to_z(jnp.asarray(theta), target, free.size)), target,
                         free, d_lambda)
    return from_z(z, np.asarray(target.offset), np.asarray(target.width), free.size)


# ----------------------------------------------------------------------------- anchors
#: Newton anchors along the ridge: this many rows (a fixed shape, so one compiled program
#: serves every outline and prior), spaced `ANCHOR_STEP` in λ0⁺ or wider where the prior
#: is wider than (ANCHORS − 1)·ANCHOR_STEP.
ANCHORS = 48
ANCHOR_STEP = 0.04
#: The anchors go this factor beyond Φ's prior interval: the posterior's ridge is not exactly
#: m₀'s (on the partial demo wall it reaches λ0⁺ 1.06 at Φ ≈ 42, where m₀'s has Φ ≈ 60).
PHI_MARGIN = 2.0


# checks="nan": exported (equinox's run-time checks cannot be serialised as errors; without
# this every process traced and compiled it again, ≈ 5 s); a failed solve's NaN is `good`
# False, which ends the continuation.
@program("posterior-anchor", static_argnums=(4,), checks="nan")
def anchor_step(p, p_a, u_a, sens_a, spec: WallSpec):
    """The exact equilibrium of `spec.case` at `p` from the anchor (p_a, u_a, S_a): (u, S at
    p, admissible and converged)."""
    _, _, st, ok = case_wall(p, p_a, u_a, sens_a, spec)
    u = jnp.stack([st.moment_base, st.contact_force] + ([st.contact_s] if spec.case == 1 else []))
    bad = shooting.inadmissibility(spec.case, st.contact_force, st.contact_s, st.tip_angle,
                                   st.min_x)
    good = ok & (bad == 0) & jnp.all(jnp.isfinite(u))
    return u, sensitivity(p, jnp.where(good, u, u_a), spec), good


def ridge_anchors(p_fit, u_fit, sens_fit, spec: WallSpec, free: FreeMap, lam_range,
                  phi_range):
    """Newton anchors (p, u, S) stacked (`ANCHORS`, …): the point fit's, and exact equilibria
    along the ridge m = m₀ through it (Φ = e^{m₀}(1 + β)/|λ0⁺ − λ0⁻|), continued from the
    fit in steps of `ANCHOR_STEP` in λ0⁺ each way until λ0⁺'s prior `lam_range` ends, Φ
    leaves `phi_range` widened by `PHI_MARGIN`, or the case has no admissible equilibrium;
    the rows left over repeat the fit's. Only the fit's when λ0⁺ and Φ are not both free, in
    case III (a closed form, no Newton), or where the fit has λ0⁺ = λ0⁻ (host)."""
    p_fit, u_fit, sens_fit = (np.asarray(a, dtype=float) for a in (p_fit, u_fit, sens_fit))
    rows = [(p_fit, u_fit, sens_fit)]
    m0, side = log_curvature(p_fit)
    if sheared(free) and spec.case != 3 and side != 0:
        lo, hi = lam_range
        step = max(ANCHOR_STEP, (hi - lo) / (ANCHORS - 1))
        for sign in (-1.0, 1.0):
            prev = rows[0]
            lam = p_fit[_LPLUS]
            while len(rows) < ANCHORS:
                lam = lam + sign * step
                d = side * (lam - p_fit[_LMINUS])
                if not lo < lam < hi or d <= 0:
                    break
                phi = float(np.exp(log_phi_on_ridge(p_fit, m0, d)))
                if not phi_range[0] / PHI_MARGIN < phi < phi_range[1] * PHI_MARGIN:
                    break
                p = prev[0].copy()
                p[_LPLUS], p[_PHI] = lam, phi
                u, sens, good = anchor_step(jnp.asarray(p), *(jnp.asarray(a) for a in prev),
                                            spec)
                if not bool(good):
                    break
                prev = (p, np.asarray(u), np.asarray(sens))
                rows.append(prev)
    rows += [rows[0]] * (ANCHORS - len(rows))
    return tuple(jnp.asarray(np.stack(a)) for a in zip(*rows))


# ----------------------------------------------------------------------------- edges
#: How far past the posterior's extreme λ0⁺ draws, along the ridge through each, the check
#: for a solver edge ([`solver_edges`][antherjax.fit.ridge.solver_edges]) looks.
EDGE_STEP = 0.02
#: Relative agreement of the likelihood's unknowns with `aj.equilibrium`'s there (the fixed
#: grid's own error is ~1e-6).
EDGE_TOL = 1e-3


def extreme_steps(zs, free: FreeMap):
    """(end, row, step) for the edge checks: the draws (rows of `zs`) with the least and the
    greatest λ0⁺, each with a step of `EDGE_STEP` beyond it."""
    i_lam = free.names.index("lambda_plus")
    return (("lower", int(np.argmin(zs[:, i_lam])), -EDGE_STEP),
            ("upper", int(np.argmax(zs[:, i_lam])), EDGE_STEP))


def prior_position(z, target: Target, k: int) -> np.ndarray:
    """Where the `k` free entries of fit coordinates `z` lie in their prior intervals: 0 and 1
    at the bounds, outside [0, 1] beyond them, NaN where undefined."""
    with np.errstate(invalid="ignore"):
        return (np.asarray(z[:k]) - np.asarray(target.offset)) / np.asarray(target.width)


@program("posterior-edge-probe", static_argnums=(2,))
def probe_wall(p, anchor, spec):
    """The likelihood's fixed-grid equilibrium at `p`, as the posterior solves it: (u, ok)."""
    w = fast_wall(p, *nearest_anchor(anchor, p), spec)
    return w.u, w.ok


def solver_edges(zs, target: Target, free: FreeMap, spec, params, case: str) -> list:
    """Ends of the posterior's λ0⁺ range set by the solver, not by the model (host).

    At the draws (rows of `zs`, fit coordinates) with the least and the greatest λ0⁺, a step
    of `EDGE_STEP` further along the ridge through each (inside the prior): where
    [`antherjax.equilibrium`][] (its own solver and case choice, along either path) finds an
    admissible equilibrium of `case` there but the likelihood's fixed-grid solve (`spec`, a
    `FastWall`) fails or converges to other unknowns (m0, F[, s_c]) — a wrong root gives a
    finite log-likelihood hundreds of thousands below the draws' — the posterior was cut off
    by the solver. The check at draws cannot see that: it re-solves points inside the cut.
    **Returns:** one sentence per such end (none in case III, a closed form, or unless λ0⁺
    and Φ are both free)."""
    zs = np.asarray(zs)
    if not sheared(free) or case == "III" or len(zs) == 0:
        return []
    i_lam = free.names.index("lambda_plus")
    notes = []
    for end, row, step in extreme_steps(zs, free):
        z = step_along_ridge(zs[row], target, free, step)
        q = prior_position(z, target, free.size)
        if not np.all((q > 0) & (q < 1)):
            continue  # beyond the prior
        p = np.asarray(free.set(np.asarray(target.p_base), z))
        par = params.replace(**{n: float(p[i]) for i, n in enumerate(FIELDS)})
        lam = float(p[_LPLUS])
        for path in ("dehydration", "rehydration"):
            eq = equilibrium(par, lam, path=path, throw=False)
            if int(eq.result) != 0 or eq.case != case:
                continue
            want = [eq.moment_base, eq.contact_force] + ([eq.contact_s] if case == "I" else [])
            want = np.array([float(v) for v in want])
            u, ok = probe_wall(jnp.asarray(p), target.anchor, spec)
            u = np.asarray(u)[:len(want)]
            if bool(ok) and np.all(np.abs(u - want) <= EDGE_TOL * (1.0 + np.abs(want))):
                break  # the likelihood goes on there: the posterior thins out by itself
            notes.append(
                f"the posterior's {end} end in lambda_plus ({float(np.exp(zs[row, i_lam])):.3g}) "
                f"is where the likelihood's Newton solve fails, not the model: case {case} "
                f"has an admissible equilibrium at lambda_plus = {lam:.3g} beyond it; the "
                "tail there is cut off")
            break
    return notes


def prior_edges(zs, target: Target, free: FreeMap) -> list:
    """Ends of the posterior's λ0⁺ range set by Φ's prior (host).

    At the draws (rows of `zs`, fit coordinates) with the least and the greatest λ0⁺, a step
    of `EDGE_STEP` further along the ridge through each: where that takes Φ out of its prior
    interval while λ0⁺ stays inside its own, the range ends because the ridge reaches a bound
    of Φ's prior, not because the outline bounds λ0⁺ there. On the partial demo wall, whose
    shape does not bound λ0⁺ from below, Φ's upper bound 50 ends it at λ0⁺ ≈ 1.05 (case II
    goes on below; `fitting/posterior_geometry.py`); a wider Φ prior moves that end. λ0⁺'s
    own bounds are reported by the posterior's quantile check. **Returns:** one sentence per
    such end ([] unless λ0⁺ and Φ are both free)."""
    zs = np.asarray(zs)
    if not sheared(free) or len(zs) == 0:
        return []
    i_lam, i_phi = free.names.index("lambda_plus"), free.names.index("phi")
    off, wid = np.asarray(target.offset), np.asarray(target.width)
    notes = []
    for end, row, step in extreme_steps(zs, free):
        q = prior_position(step_along_ridge(zs[row], target, free, step), target, free.size)
        if not 0.0 <= q[i_lam] <= 1.0:
            continue  # λ0⁺'s own prior ends there (or λ0⁺ ≤ 0)
        if not (q[i_phi] < 0.0 or q[i_phi] > 1.0):
            continue  # inside Φ's prior, or past λ0⁻, where the ridge has no Φ
        p_lam = float(np.exp(zs[row, i_lam]))
        bound = float(np.exp(off[i_phi] + wid[i_phi] * (q[i_phi] > 1.0)))
        notes.append(
            f"the posterior's {end} end in lambda_plus ({p_lam:.3g}) is where its "
            f"lambda_plus-phi ridge reaches phi's prior bound ({bound:.3g}): phi's prior, not "
            "the outline, ends it there; a wider phi prior (--prior phi=LOW:HIGH) moves it")
    return notes
