r"""The fixed-case likelihood of one outline, cheap enough for NUTS: [`FastWall`][antherjax.fit.likelihood.FastWall],
[`log_likelihood`][antherjax.fit.likelihood.log_likelihood] and the log density of the
posterior's unconstrained position.

A posterior needs tens of thousands of log-density gradients. Through the fit's wall
([`antherjax.fit.curve.case_wall`][]: adaptive Dopri5 at 10⁻¹¹ inside an optimistix Newton
loop, then the wall integrated again) and the polyline distance one gradient for 2 chains
cost 13 ms on this CPU (measured; mostly loop and gather overhead at these sizes). Here:

- the closed cases' shooting problem is integrated with **classical RK4 on a fixed grid** of
  `n_steps` steps (`jax.lax.scan`), whose trajectory *is* the wall (case I: on τ = s/s_c,
  then the free tail beyond s_c, a circular arc in closed form); case III is the closed-form
  arc. No step-size switching, so the log density and its gradient are consistent, as
  Hamiltonian Monte Carlo needs;
- Newton ([`newton_root`][antherjax.fit.likelihood.newton_root]) runs until its step is small
  from the first-order guess u_a + S(p − p_a) of the nearest anchor (the point fit's, and
  exact equilibria along the λ0⁺–Φ ridge: [`nearest_anchor`][antherjax.fit.likelihood.nearest_anchor]),
  its Jacobian by forward differences ([`loop_jacobian`][antherjax.fit.likelihood.loop_jacobian])
  and its later steps chord steps that reuse it (`CHORD_BELOW`), plus one first-order
  correction, with closed-form 2×2/3×3 solves, and an implicit tangent (not a differentiated
  loop) from one forward-mode pass along the unknowns and the free parameters alone
  (`FastWall.varies`);
- each point's distance is its exact projection onto the cubic Hermite curve through the RK4
  nodes ([`curve_distance`][antherjax.fit.likelihood.curve_distance]): smooth in the
  parameters (no polyline kinks), and only the foot's segment carries tangents; on case
  III's free arc it is the exact distance to the arc in closed form
  ([`antherjax.fit.geometry.arc_distance`][]), with no projection search: the open demo
  wall's log-density gradient 31 → 18 µs (one-off probe, 2026-12-21).

The wall is within ~10⁻⁶ L0 of the adaptive one (`wall_error`), and
[`antherjax.sample_posterior`][] re-evaluates the exact likelihood at a subset of the draws.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..cache import program
from ..model import rod
from ..solvers import shooting
from ..solvers.numerics import Numerics
from ..solvers.scan import rk4_step
from .curve import WallSpec, case_wall
from .free import FreeMap
from .geometry import arc_distance, signed_distance, to_model_frame

#: Newton on the fixed-grid problem ([`newton_root`][antherjax.fit.likelihood.newton_root]):
#: full steps from the anchor's first-order guess until a step is below `NEWTON_STOP` (at most
#: `max_newton`), then a first-order correction, accepted while that last correction is below
#: `newton_tol` (so the error left, O(tol²), is far below rounding of the distances). Case
#: III's closed-form wall ignores it.
FAST_NUMERICS = Numerics(newton_tol=1e-6, max_newton=12)
#: A Newton step below this ends the loop: the next (the final evaluation's correction) is
#: then ≈ C·1e-10, and the error after it O(1e-20). Why a loop and not a fixed count: the
#: first-order guess's error grows as |p − p_a|², and with 3 fixed steps (before 2026-12-19)
#: the solve failed 0.25–0.35 in λ0⁺ along the demo walls' λ0⁺–Φ ridge from the point fit
#: (0.1–0.15 on the curled wall), inside the posterior's reach: the log density fell to −∞
#: there, truncating the posterior and counting as divergences.
NEWTON_STOP = 1e-5
#: Newton's later steps are chord steps (the Jacobian ∂_u R of the last fresh evaluation,
#: the residual alone at the new iterate) while the last step was below `CHORD_BELOW` and at
#: most `CHORD_RATE` of the one before: there a chord step contracts the error by ≈ C·|Δu|
#: (≤ 1e-2), and it costs a primal pass (≈ 3 µs on this CPU) instead of a pass with the
#: Jacobian's tangents (≈ 25–40 µs; since the loop's Jacobian is taken by differences,
#: `loop_jacobian`, len(u) + 1 primal passes). From the anchors' first-order guess (error
#: ≈ 1e-3) the solve is one Newton step and one chord step, then the final evaluation: the
#: posterior's log-density gradient is 1.35–1.49× faster on the curled demo wall (case I, three
#: unknowns), 1.06–1.13× on the case II walls, with values within 5e-12 and gradients within
#: 8e-7 (relative) of plain Newton at 600 draws (`benchmarks/bench_chord.py`, 2026-12-21);
#: 1.02–1.05× since the loop's Jacobian is a difference one (a cheaper step to save).
#: A step that contracts less than `CHORD_RATE` takes a fresh Jacobian
#: again, so the loop never stalls on a stale one (near a fold, far from the anchor).
CHORD_BELOW = 1e-2
#: The least contraction a chord step must show (its step over the one before) for the next
#: step to be a chord step too; a slower one takes a fresh Jacobian.
CHORD_RATE = 0.1
#: Segments of the free tail of a case I wall (s_c → 1; a circular arc, exact in closed form).
TAIL_SEGMENTS = 8
#: RK4 steps unrolled per loop iteration (XLA fuses an unrolled stretch into few kernels).
UNROLL = 1


class FastWall(NamedTuple):
    """Static description of the fixed-grid wall (hashable)."""

    case: int  # 1, 2, 3
    formulation: str = "thin"
    n_steps: int = 16
    numerics: Numerics = FAST_NUMERICS
    opens: bool = False  # case II opens to case III where its contact force is negative
    #: The packed-vector entries the density varies (the free parameters'), or None for all:
    #: the implicit tangent's last pass then carries len(u) + len(varies) tangents instead
    #: of len(u) + N_PARAMS, and the other entries are held fixed (not differentiated).
    varies: tuple | None = None


def rk4_path(state0, p, force, scale, formulation, n_steps):
    """States (n_steps + 1, 4) of the rod from `state0` on τ ∈ [0, 1] by classical RK4 on
    `n_steps` equal steps (`scale` as in [`antherjax.model.rod.vector_field`][])."""
    h = 1.0 / n_steps
    args = (p, force, jnp.zeros(()), scale)

    def f(y):
        return rod.vector_field(0.0, y, args, formulation)

    def step(y, _):
        y = rk4_step(f, y, h)
        return y, y

    _, ys = jax.lax.scan(step, state0, None, length=n_steps, unroll=UNROLL)
    return jnp.concatenate([state0[None], ys], axis=0)


def shoot_path(u, p, static):
    """The closed cases' shooting residual on the fixed grid, with the whole loaded path as
    its output: `fn(u, p, static)` for `implicit_root`; `static = (case, formulation, n_steps,
    numerics)`."""
    case, formulation, n_steps, _ = static
    scale = u[2] if case == 1 else jnp.ones(())
    path = rk4_path(shooting.initial_state(p, u[0]), p, u[1], scale, formulation, n_steps)
    return shooting.boundary_residual("I" if case == 1 else "II", path[-1]), path


def small_solve(a, b):
    """a⁻¹ b for a 2×2 or 3×3 `a` in closed form (adjugate over determinant): at these sizes
    LAPACK's call overhead was most of a Newton step on this CPU. `b` is (n,) or (n, m)."""
    if a.shape[0] == 2:
        det = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
        adj = jnp.array([[a[1, 1], -a[0, 1]], [-a[1, 0], a[0, 0]]])
    else:
        c0, c1, c2 = a[:, 0], a[:, 1], a[:, 2]
        adj = jnp.stack([jnp.cross(c1, c2), jnp.cross(c2, c0), jnp.cross(c0, c1)])
        det = jnp.dot(c0, adj[0])
    return (adj @ b) / det


def _twice(out):
    """`(out, out)`: a function's value as its own `jacfwd` aux (one evaluation for both)."""
    return out, out


def value_and_jac_u(u, p, static):
    """(residual, path) of `shoot_path` and their Jacobians in u: one pass, len(u) tangents.
    The forward-mode reference that the loop's difference Jacobian (`loop_jacobian`) replaced
    and is checked against (tests, `benchmarks/bench_chord.py`)."""
    jac, val = jax.jacfwd(lambda uu: _twice(shoot_path(uu, p, static)),
                          has_aux=True)(u)
    return val, jac


#: Relative step of the loop's difference Jacobian (`loop_jacobian`).
FD_STEP = 1e-7


def loop_jacobian(u, p, static):
    """(R, ∂_u R) of the fixed-grid residual for Newton's loop, ∂_u R by forward differences
    (steps `FD_STEP`·max(1, |uᵢ|), one primal pass each). Its relative error, ≈ 5e-8 on the
    demo walls, only slows Newton's contraction to ≈ 1e-7 a step; the implicit tangent takes
    the exact Jacobian from the final pass (forward mode). Why not forward mode here too: a
    pass with len(u) tangents cost 28–45 µs on this CPU, len(u) + 1 primal passes 10–13 µs
    (one pass ≈ 3 µs; batched under `vmap` instead, 10–22 µs)."""
    h = FD_STEP * jnp.maximum(1.0, jnp.abs(u))
    r0 = shoot_path(u, p, static)[0]
    cols = []
    for i in range(u.shape[0]):
        ui = u.at[i].add(h[i])
        cols.append((shoot_path(ui, p, static)[0] - r0) / (ui[i] - u[i]))  # the step as stored
    return r0, jnp.stack(cols, 1)


def _newton_solve(static, varies, u0, p):
    """Newton steps from `u0` until one is below `NEWTON_STOP` (at most `max_newton`; a NaN
    step ends the loop too; chord steps once they are small and contracting, `CHORD_BELOW`),
    then the last evaluation with its Jacobians in both u and p (one pass; in p only along
    the entries `varies`, all where None):
    ((r, path), ((∂_u r, ∂_p r), (∂_u path, ∂_p path)), u)."""
    def more(carry):
        _, size, _, k, _ = carry
        return (size > NEWTON_STOP) & (k < static[-1].max_newton)

    def fresh(u, _):
        return loop_jacobian(u, p, static)

    def chord(u, jr):
        return shoot_path(u, p, static)[0], jr

    def step(carry):
        u, size, before, k, jr = carry
        stale = (size > CHORD_BELOW) | (size > CHORD_RATE * before)
        r, jr = jax.lax.cond(stale, fresh, chord, u, jr)
        du = small_solve(jr, r)
        return u - du, jnp.max(jnp.abs(du)), size, k + 1, jr

    inf = jnp.asarray(jnp.inf, u0.dtype)
    u, _, _, _, _ = jax.lax.while_loop(
        more, step, (u0, inf, inf, 0, jnp.eye(u0.shape[0], dtype=u0.dtype)))
    idx = entries(varies, p.shape[0])

    def at(uu, w):  # p moved along its entries `idx` only
        return _twice(shoot_path(uu, p.at[idx].add(w), static))

    jac, val = jax.jacfwd(at, argnums=(0, 1), has_aux=True)(u, jnp.zeros(len(idx), p.dtype))
    return val, jac, u


def entries(varies, n: int) -> np.ndarray:
    """The packed-vector indices `varies` (`FastWall.varies`; None: all `n`)."""
    return np.arange(n) if varies is None else np.asarray(varies, dtype=np.intp)


def hold_fixed(p, varies):
    """`p` with its entries outside `varies` (None: none) cut from differentiation: what
    [`newton_root`][antherjax.fit.likelihood.newton_root] assumes of its `p` tangent."""
    if varies is None:
        return p
    idx = entries(varies, p.shape[0])
    return jax.lax.stop_gradient(p).at[idx].set(p[idx])


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1))
def newton_root(static, varies, u0, p):
    """The fixed-grid equilibrium from the guess `u0` (not differentiated): Newton steps until
    one is below `NEWTON_STOP` (a while loop: each chain runs in its own thread, so no chain
    waits for another's iterations), then one more Newton correction applied to first
    order, u + δ and path + ∂path/∂u δ with δ = −(∂_u R)⁻¹ R, whose error is O(|δ|²) and so
    needs no further integration. **Returns:** (u, path, |δ|_max); the caller accepts the
    solve where |δ| is small. The tangent is the implicit one, u̇ = −(∂_u R)⁻¹ ∂_p R ṗ (as
    [`antherjax.solvers.implicit.implicit_root`][]; its optimistix loop cost ~7 ms a
    gradient here), linear in ṗ and so transposable. Its Jacobians are those of the last
    Newton evaluation, taken in the same pass as the correction (before it, at a distance
    |δ| ≲ 10⁻⁶ from the root, so the tangent's relative error is O(|δ|)): a separate pass at
    the corrected root cost ≈ 10 % of every posterior gradient (measured). With `varies`
    (a tuple of packed-vector indices) the tangent is taken along those entries of ṗ alone:
    pass a `p` whose other entries are [`hold_fixed`][antherjax.fit.likelihood.hold_fixed]."""
    val, jac, u = _newton_solve(static, varies, jax.lax.stop_gradient(u0), p)
    return _corrected(val, jac, u)


def _corrected(val, jac, u):
    """The first-order Newton correction of `_newton_solve`'s result: (u, path, |δ|_max)."""
    (r, path), ((jr, _), (jpath, _)) = val, jac
    delta = -small_solve(jr, r)
    return u + delta, path + jnp.tensordot(jpath, delta, axes=1), jnp.max(jnp.abs(delta))


@newton_root.defjvp
def _newton_root_jvp(static, varies, primals, tangents):
    u0, p = primals
    _, dp = tangents
    val, jac, u = _newton_solve(static, varies, jax.lax.stop_gradient(u0), p)
    out = _corrected(val, jac, u)
    dp = dp[entries(varies, dp.shape[0])]
    (jr_u, jr_p), (jo_u, jo_p) = jac
    du = -small_solve(jr_u, jr_p @ dp)
    dpath = jnp.tensordot(jo_u, du, axes=1) + jnp.tensordot(jo_p, dp, axes=1)
    return out, (du, dpath, jnp.zeros_like(out[2]))


class Curve(NamedTuple):
    """A wall as a cubic Hermite curve: `nodes` (K + 1, 2) and, per segment, the end
    tangents `m0`, `m1` (K, 2) scaled to the segment's parameter t ∈ [0, 1]."""

    nodes: jax.Array
    m0: jax.Array
    m1: jax.Array


def _hermite(c: Curve, i, t):
    """Point, first and second t-derivative of segment(s) `i` at `t`."""
    y0, y1, m0, m1 = c.nodes[i], c.nodes[i + 1], c.m0[i], c.m1[i]
    t = t[..., None]
    p = ((2 * t**3 - 3 * t**2 + 1) * y0 + (t**3 - 2 * t**2 + t) * m0
         + (-2 * t**3 + 3 * t**2) * y1 + (t**3 - t**2) * m1)
    d1 = (6 * t**2 - 6 * t) * y0 + (3 * t**2 - 4 * t + 1) * m0 + (-6 * t**2 + 6 * t) * y1 \
        + (3 * t**2 - 2 * t) * m1
    d2 = (12 * t - 6) * y0 + (6 * t - 4) * m0 + (-12 * t + 6) * y1 + (6 * t - 2) * m1
    return p, d1, d2


def curve_points(c: Curve, sub: int):
    """(x, y) at `sub` equal steps of t per segment, and the last node (plots, checks)."""
    k = c.m0.shape[0]
    i = jnp.repeat(jnp.arange(k), sub)
    t = jnp.tile(jnp.arange(sub) / sub, k)
    pts = jnp.concatenate([_hermite(c, i, t)[0], c.nodes[-1:]])
    return pts[:, 0], pts[:, 1]


def curve_distance(q, c: Curve, newton: int = 3):
    """Signed distance of points q (n, 2) to the curve (+ on its left), by exact projection:
    the nearest node's two segments, Newton on (P(t) − q)·P'(t) = 0 from the chord's
    projection, the nearer foot kept. The foot t* is found without tangents: at the foot
    ∂d/∂t = 0, so the derivative at fixed t* is the exact one (and the misfit is smooth in the
    parameters, with no polyline kinks)."""
    c0 = Curve(*(jax.lax.stop_gradient(v) for v in c))
    q0 = jax.lax.stop_gradient(q)
    k = c.m0.shape[0]
    near = jnp.argmin(jnp.sum((q0[:, None, :] - c0.nodes[None]) ** 2, -1), axis=1)
    segs = jnp.stack([jnp.clip(near - 1, 0, k - 1), jnp.clip(near, 0, k - 1)], axis=1)
    qq = jnp.broadcast_to(q0[:, None, :], segs.shape + (2,))
    a, b = c0.nodes[segs], c0.nodes[segs + 1]
    t = jnp.clip(jnp.sum((qq - a) * (b - a), -1) / jnp.sum((b - a) ** 2, -1), 0.0, 1.0)
    for _ in range(newton):
        p, d1, d2 = _hermite(c0, segs, t)
        g = jnp.sum((p - qq) * d1, -1)
        dg = jnp.sum(d1 * d1, -1) + jnp.sum((p - qq) * d2, -1)
        t = jnp.clip(t - g / jnp.where(dg > 0, dg, jnp.inf), 0.0, 1.0)
    p, _, _ = _hermite(c0, segs, t)
    pick = jnp.argmin(jnp.sum((p - qq) ** 2, -1), axis=1)
    seg = jnp.take_along_axis(segs, pick[:, None], 1)[:, 0]
    tt = jax.lax.stop_gradient(jnp.take_along_axis(t, pick[:, None], 1)[:, 0])
    foot, tangent, _ = _hermite(c, seg, tt)
    r = q - foot
    cross = tangent[:, 0] * r[:, 1] - tangent[:, 1] * r[:, 0]
    return jnp.where(cross >= 0, 1.0, -1.0) * jnp.sqrt(jnp.sum(r * r, -1) + 1e-30)


def arc_curve(x0, y0, theta0, lam, dtheta, length, k):
    """A circular arc (closed form, [`antherjax.model.rod.arc`][]) as a `Curve` of k segments."""
    s = length * jnp.arange(k + 1) / k
    x, y, th = rod.arc(x0, y0, theta0, lam, dtheta, s)
    m = (length / k) * lam * jnp.stack([jnp.cos(th), jnp.sin(th)], -1)
    return Curve(jnp.stack([x, y], -1), m[:-1], m[1:])


class WallOut(NamedTuple):
    """A fixed-grid wall: its curve, the equilibrium's unknowns, whether it is valid, and
    whether it is case II opened to the free arc (`FastWall.opens`)."""

    curve: Curve
    u: jax.Array  # (m0, F[, s_c]); zeros in case III
    ok: jax.Array  # converged, finite and admissible
    opened: jax.Array


def fast_wall(p, p_anchor, u_anchor, sens, spec: FastWall) -> WallOut:
    """The wall of `spec.case` at packed parameters `p` (traceable, differentiable in `p`)."""
    case = spec.case
    lam_f, dth_f = rod.free_state(p, spec.formulation)
    if case == 3:
        curve, ok = open_arc(p, spec)
        return WallOut(curve, jnp.zeros(3), ok, jnp.zeros((), bool))
    guess = u_anchor + sens @ (jax.lax.stop_gradient(p) - p_anchor)
    static = (case, spec.formulation, spec.n_steps, spec.numerics)
    u, path, delta = newton_root(static, spec.varies, guess, hold_fixed(p, spec.varies))
    scale = u[2] if case == 1 else jnp.ones(())
    args = (p, u[1], jnp.zeros(()), scale)
    slope = jax.vmap(lambda y: rod.vector_field(0.0, y, args, spec.formulation))(path)
    m = slope[:, :2] / spec.n_steps
    curve = Curve(path[:, :2], m[:-1], m[1:])
    min_x = jnp.min(path[:, 0])
    contact_s, tip = jnp.ones(()), path[-1, 2]
    if case == 1:
        contact_s = u[2]
        tail = arc_curve(path[-1, 0], path[-1, 1], path[-1, 2], lam_f, dth_f, 1.0 - contact_s,
                         TAIL_SEGMENTS)
        curve = Curve(jnp.concatenate([curve.nodes, tail.nodes[1:]]),
                      jnp.concatenate([curve.m0, tail.m0]), jnp.concatenate([curve.m1, tail.m1]))
        min_x = jnp.minimum(min_x, rod.arc_min_x(path[-1, 0], path[-1, 2], lam_f, dth_f,
                                                 1.0 - contact_s))
    bad = shooting.inadmissibility(case, u[1], contact_s, tip, min_x)
    converged = delta < spec.numerics.newton_tol
    ok = converged & (bad == 0) & jnp.all(jnp.isfinite(curve.nodes))
    opened = jnp.zeros((), bool)
    if case == 2 and spec.opens:
        arc, arc_ok = open_arc(p, spec)
        opened = converged & (u[1] < 0.0) & arc_ok
        curve = jax.tree_util.tree_map(lambda a, b: jnp.where(opened, b, a), curve, arc)
        ok = ok | opened
    return WallOut(curve, u, ok, opened)


def open_arc(p, spec):
    """The free arc of case III on `spec.n_steps` segments, and whether it is admissible."""
    lam_f, dth_f = rod.free_state(p, spec.formulation)
    curve = arc_curve(p[rod.X0], jnp.zeros(()), rod.clamp_angle(p), lam_f, dth_f, 1.0,
                      spec.n_steps)
    return curve, arc_admissible(p, lam_f, dth_f) & jnp.all(jnp.isfinite(curve.nodes))


def arc_admissible(p, lam_f, dth_f):
    """Whether the free arc of `p` (final stretch and turning `lam_f`, `dth_f`) is an
    admissible case III wall: its tip angle and least x (MODEL.md §3)."""
    min_x = rod.arc_min_x(p[rod.X0], rod.clamp_angle(p), lam_f, dth_f, 1.0)
    bad = shooting.inadmissibility(3, jnp.zeros(()), jnp.array(jnp.nan),
                                   rod.clamp_angle(p) + dth_f, min_x)
    return bad == 0


class Data(NamedTuple):
    """An outline for the likelihood (arrays; a pytree): centred points in L0 units, their
    weights (mean 1 over the real points, 0 on padding), L0 and the noise scale (µm)."""

    points: jax.Array
    weights: jax.Array
    L0_um: jax.Array
    sigma_um: jax.Array


def nearest_anchor(anchor, p):
    """The Newton anchor (p_a, u_a, S) nearest to `p` in λ0⁺ among `anchor`'s stacked rows
    (K, …): the posterior's anchors lie along the λ0⁺–Φ ridge
    ([`antherjax.fit.ridge.ridge_anchors`][]), because the first-order guess u_a + S(p − p_a)
    from the point fit alone is too far off 0.3 down the ridge for Newton to converge. Which
    anchor is chosen changes where Newton starts, not the root it converges to, so the log
    density stays smooth (the choice is not differentiated)."""
    p_a, u_a, sens = anchor
    k = jnp.argmin(jnp.abs(p_a[:, rod.LAMBDA_PLUS] - jax.lax.stop_gradient(p[rod.LAMBDA_PLUS])))
    return p_a[k], u_a[k], sens[k]


def distances_um(z, free: FreeMap, p_base, anchor, data: Data, spec):
    """Signed point-to-wall distances (µm) at fit coordinates z (free parameters on the
    `FreeMap` scale, then rotation, tx, ty), and whether the wall is valid. `spec` is a
    `FastWall` (fixed grid) or a `WallSpec` (the fit's adaptive wall, for checks)."""
    p, rot, t = free.unpack(z, p_base)
    p_anchor, u_anchor, sens = nearest_anchor(anchor, p)
    if isinstance(spec, FastWall):
        q = to_model_frame(data.points, rot, t)
        if spec.case == 3:  # the free arc: its distance in closed form, no curve built
            lam_f, dth_f = rod.free_state(p, spec.formulation)
            d = arc_distance(q, p[rod.X0], jnp.zeros(()), rod.clamp_angle(p), lam_f, dth_f, 1.0)
            ok = arc_admissible(p, lam_f, dth_f)
        else:
            w = fast_wall(p, p_anchor, u_anchor, sens, spec)
            d, ok = curve_distance(q, w.curve), w.ok
        d = d * data.L0_um
        return d, ok & jnp.all(jnp.isfinite(d))
    cx, cy, state, ok = case_wall(p, p_anchor, u_anchor, sens, spec)
    bad = shooting.inadmissibility(spec.case, state.contact_force, state.contact_s,
                                   state.tip_angle, state.min_x)
    good = ok & (bad == 0)
    if spec.case == 2 and spec.opens:
        ax, ay, arc, _ = case_wall(p, p_anchor, u_anchor, sens, spec._replace(case=3))
        arc_bad = shooting.inadmissibility(3, arc.contact_force, arc.contact_s, arc.tip_angle,
                                           arc.min_x)
        opened = ok & (state.contact_force < 0.0) & (arc_bad == 0)
        cx, cy = jnp.where(opened, ax, cx), jnp.where(opened, ay, cy)
        good = good | opened
    d = signed_distance(to_model_frame(data.points, rot, t), cx, cy) * data.L0_um
    return d, good & jnp.all(jnp.isfinite(d))


def log_likelihood(z, free: FreeMap, p_base, anchor, data: Data, spec):
    """Gaussian log-likelihood of the signed distances, up to a constant:
    −½ Σ wᵢ dᵢ² / σ²; −∞ where the forced case has no admissible equilibrium."""
    d, ok = distances_um(z, free, p_base, anchor, data, spec)
    ll = -0.5 * jnp.sum(data.weights * jnp.where(ok, d, 0.0) ** 2) / data.sigma_um**2
    return jnp.where(ok, ll, -jnp.inf)


@functools.partial(jax.jit, static_argnums=(1, 5))
def wall_error(p, spec: FastWall, p_anchor, u_anchor, sens, exact: WallSpec):
    """Largest distance (L0 units) of the fixed-grid wall's points from the adaptive wall at `p`."""
    x, y = curve_points(fast_wall(p, p_anchor, u_anchor, sens, spec).curve, 8)
    cx, cy, _, _ = case_wall(p, p_anchor, u_anchor, sens, exact)
    return jnp.max(jnp.abs(signed_distance(jnp.stack([x, y], -1), cx, cy)))


# ----------------------------------------------------------------------------- the density
class Target(NamedTuple):
    """The array part of the log density (a pytree)."""

    p_base: jax.Array
    anchor: tuple  # (p_anchor, u_anchor, sens), stacked (K, …): see nearest_anchor
    data: Data
    offset: jax.Array
    width: jax.Array


def to_z(theta, target: Target, k: int):
    """Fit coordinates (free map scale, then placement) of the unconstrained position."""
    z_free = target.offset + target.width * jax.nn.sigmoid(theta[:k])
    return jnp.concatenate([z_free, theta[k:]])


def from_z(z, offset, width, k):
    """Inverse of [`to_z`][antherjax.fit.likelihood.to_z] (host)."""
    q = (np.asarray(z[:k]) - offset) / width
    return np.concatenate([np.log(q) - np.log1p(-q), np.asarray(z[k:])])


def log_density_value(theta, target: Target, free: FreeMap, spec):
    k = free.size
    y = theta[:k]
    log_jac = jnp.sum(-jax.nn.softplus(-y) - jax.nn.softplus(y))
    return log_likelihood(to_z(theta, target, k), free, target.p_base, target.anchor,
                          target.data, spec) + log_jac


def make_log_density(target: Target, free: FreeMap, spec):
    """The log density as a function of the position alone, with its gradient taken in
    forward mode (k + 3 tangents through the implicit solve) behind a `custom_vjp`, so that
    BlackJAX's `value_and_grad` costs one forward pass and a failed solve gives −∞ and a zero
    gradient instead of NaNs."""

    def value(theta):
        return log_density_value(theta, target, free, spec)

    def value_and_grad(theta):
        grad, v = jax.jacfwd(lambda th: _twice(value(th)), has_aux=True)(theta)
        good = jnp.isfinite(v) & jnp.all(jnp.isfinite(grad))
        return jnp.where(good, v, -jnp.inf), jnp.where(good, grad, 0.0)

    @jax.custom_vjp
    def logdensity(theta):
        return value_and_grad(theta)[0]

    def fwd(theta):
        v, g = value_and_grad(theta)
        return v, g

    def bwd(g, ct):
        return (ct * g,)

    logdensity.defvjp(fwd, bwd)
    return logdensity, value_and_grad


@program("posterior-value-and-grad", static_argnums=(2, 3))
def value_and_grad_batch(thetas, target, free, spec):
    _, vg = make_log_density(target, free, spec)
    return jax.vmap(vg)(thetas)


@program("posterior-log-likelihood", static_argnums=(2, 3), checks="nan")
def ll_batch(zs, target, free, spec):
    """Log-likelihood of each fit-coordinate row of `zs` on the wall `spec`. Exported with the
    exact wall's run-time checks as NaN (a solve that fails gives NaN, not an error): its
    callers keep only finite values, or refuse a NaN with a one-line error."""
    return jax.vmap(lambda z: log_likelihood(z, free, target.p_base, target.anchor, target.data,
                                             spec))(zs)


@program("posterior-opened", static_argnums=(2, 3))
def opened_batch(zs, target, free, spec):
    """Whether the fixed-grid wall at each fit-coordinate row of `zs` is case II opened to
    the free arc (`spec.opens`, where case II's contact force is negative)."""

    def one(z):
        p, _, _ = free.unpack(z, target.p_base)
        return fast_wall(p, *nearest_anchor(target.anchor, p), spec).opened

    return jax.vmap(one)(zs)


@program("posterior-laplace", static_argnums=(2, 3))
def gauss_newton_precision(theta, target, free, spec):
    """Gauss–Newton approximation JᵀJ of the log density's negative Hessian at `theta`, plus
    the exact curvature of the prior's logit Jacobian. J (the weighted distances over σ, in
    forward mode through the implicit solve) is smooth where finite differences of the
    gradient are not: the point-to-polyline distances have kinks."""
    k = free.size

    def scaled(th):
        d, _ = distances_um(to_z(th, target, k), free, target.p_base, target.anchor,
                            target.data, spec)
        return jnp.sqrt(target.data.weights) * d / target.data.sigma_um

    jac = jax.jacfwd(scaled)(theta)
    s = jax.nn.sigmoid(theta[:k])
    prior = jnp.concatenate([2.0 * s * (1.0 - s), jnp.zeros(theta.shape[0] - k)])
    return jac.T @ jac + jnp.diag(prior)
