r"""Continuation building blocks: the secant scan, a Newton solve that keeps its Jacobian, a
bracketed root estimate, and fixed-step shooting for cheap branch samples.

A branch is sampled at prescribed values of a coordinate along it (the tip angle on case II,
the contact point on case I; [`antherjax.analysis.branches.locate`][]), each sample a Newton
solve started from the secant extrapolation of the previous two,

$$\hat u_{k+1} = 2u_k - u_{k-1}\quad\text{(equally spaced coordinates)}.$$

**Fixed-step samples.** Samples are only starting guesses and brackets. An adaptive diffrax
solve costs 0.2–0.6 ms per Jacobian here whatever its tolerance — the step-size control and
the while loop dominate a 4-state ODE — while `FIXED_STEP` (classical RK4, 32 equal steps in
a `lax.scan`) costs about 0.04 ms and, the wall being smooth and not stiff, places a sample to
~1e-7 (error $O(h^4)$). Its answers are never final: every boundary that decides a case is
refined with the caller's adaptive numerics, and the refinement checks that the sample was
close ([`antherjax.analysis.branches.locate_fast`][]).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..model import rod
from . import shooting
from .implicit import implicit_root


class FixedStep(NamedTuple):
    """Fixed-step "numerics" for branch samples (the `static[-1]` of their residuals).

    **Arguments:** `steps` (RK4 steps over the wall), `newton_tol`, `max_newton` (as in
    [`antherjax.Numerics`][]; read by [`antherjax.solvers.implicit.implicit_root`][]);
    `confirm`: whether [`antherjax.solvers.scan.newton_jacobian`][] confirms a sample's last
    Newton step by evaluating it (as it does for adaptive numerics), or returns it on its
    predicted error (the default: samples are guesses, good to the RK4 error ~1e-7 at best,
    so the confirming pass buys nothing; their tangents and Jacobians are then those of the
    last evaluated iterate, one step of ≲ 1e-5 away).
    """

    steps: int = 32
    newton_tol: float = 1e-9
    max_newton: int = 20
    unroll: int = 1
    confirm: bool = False


FIXED_STEP = FixedStep()


def rk4_step(f, y, h):
    """One classical RK4 step of y' = f(y) (the fixed-grid integrators share it)."""
    k1 = f(y)
    k2 = f(y + 0.5 * h * k1)
    k3 = f(y + 0.5 * h * k2)
    k4 = f(y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_end(state0, p, nx, scale, formulation: str, steps: int, unroll: int = 1):
    """End state at s = 1 of the rod equations by `steps` classical RK4 steps (no control)."""
    args = (p, nx, jnp.zeros(()), scale)
    h = 1.0 / steps

    def f(y):
        return rod.vector_field(0.0, y, args, formulation)

    def step(y, _):
        return rk4_step(f, y, h), None

    end, _ = jax.lax.scan(step, state0, None, length=steps, unroll=unroll)
    return end


def _shoot_fixed(p, m0, force, scale, static):
    formulation, fixed = static
    return rk4_end(shooting.initial_state(p, m0), p, force, scale, formulation, fixed.steps,
                   fixed.unroll)


def _with_lambda(q, lam):
    return q[: rod.N_PARAMS].at[rod.LAMBDA_PLUS].set(lam)


def tip_angle_fixed(u, q, static):
    """[`antherjax.solvers.shooting.case_ii_at_tip_angle`][] with fixed-step integration:
    unknowns (m0, F, λ0⁺), the tip angle q[8] prescribed; `static = (formulation, FixedStep)`."""
    end = _shoot_fixed(_with_lambda(q, u[2]), u[0], u[1], 1.0, static)
    residual = jnp.concatenate([shooting.boundary_residual("II", end),
                                (end[2] - q[rod.N_PARAMS])[None]])
    return residual, end


def contact_fixed(u, q, static):
    """[`antherjax.solvers.shooting.case_i_at_contact`][] with fixed-step integration:
    unknowns (m0, F, λ0⁺), the contact point s_c = q[8] prescribed."""
    end = _shoot_fixed(_with_lambda(q, u[2]), u[0], u[1], q[rod.N_PARAMS], static)
    return shooting.boundary_residual("I", end), end


def lambda_fixed(u, q, static):
    """[`antherjax.solvers.shooting.case_i_at_lambda`][] with fixed-step integration:
    unknowns (m0, F, s_c), λ0⁺ = q[8] prescribed."""
    end = _shoot_fixed(_with_lambda(q, q[rod.N_PARAMS]), u[0], u[1], u[2], static)
    return shooting.boundary_residual("I", end), end


def newton_jacobian(fn, static, u0, q):
    r"""Newton's method on `fn(u, q, static)[0] = 0` that also returns the Jacobian.

    The iteration of [`antherjax.solvers.newton.ForwardNewton`][] (residual and Jacobian from
    one forward-mode pass), stopped by whichever test is met first:

    - $|\Delta u_k| < \mathrm{tol}(1 + |u_k|)$ and $|R(u_k)| < \mathrm{tol}$: $u_k$ is
      returned, the last iterate whose residual was evaluated;
    - unless the numerics say `confirm` (adaptive [`antherjax.Numerics`][] always do; fixed-step
      samples, `FixedStep`, by default do not): the step's contraction
      $\rho_k = |\Delta u_k|/|\Delta u_{k-1}| < 1/2$ shows Newton in its quadratic regime,
      where $|\Delta u_{k+1}| \approx \rho_k^2|\Delta u_k|$ (Deuflhard's a-posteriori
      estimate); if $\rho_k^2|\Delta u_k|/(1 - \rho_k^2) < \mathrm{tol}(1 + |u_k|)$,
      $u_{k+1} = u_k - \Delta u_k$ is returned unevaluated. On a branch sample that saves the
      confirming pass (3 → 2 on case II, 4 → 3 on case I).

    The Jacobian $\partial_u R$ at the last evaluated iterate comes back too: along a branch
    $R(u, c) = 0$ it gives the tangent $du/dc = -(\partial_u R)^{-1}\partial_c R$ for free,
    e.g. $d\lambda_0^+/d\theta(1)$ on case II, whose zero is the fold. Not differentiated
    (use [`antherjax.solvers.implicit.implicit_root`][] or `root_tangent` for that).

    **Returns:** `(u, jac, converged)`, `converged` a bool.
    """
    numerics = static[-1]
    tol = numerics.newton_tol
    confirm = getattr(numerics, "confirm", True)
    u0 = jax.lax.stop_gradient(u0)
    q = jax.lax.stop_gradient(q)

    def residual(u):
        res = fn(u, q, static)[0]
        return res, res

    def body(carry):
        u, _, _, k, _, _, step_prev = carry
        jac, res = jax.jacfwd(residual, has_aux=True)(u)
        diff = jnp.linalg.solve(jac, res)
        finite = jnp.all(jnp.isfinite(diff)) & jnp.all(jnp.isfinite(res))
        scaled = jnp.max(jnp.abs(diff) / (1.0 + jnp.abs(u)))
        step = jnp.max(jnp.abs(diff))
        small = (scaled < tol) & (jnp.max(jnp.abs(res)) < tol)
        rate = step / jnp.maximum(step_prev, 1e-300)
        predicted = ((not confirm) & (k > 0) & (rate < 0.5)
                     & (rate**2 * scaled < tol * (1.0 - rate**2)))
        stop = small | predicted | ~finite
        u_next = jnp.where(small | ~finite, u, u - diff)
        return u_next, res, jac, k + 1, stop, (small | predicted) & finite, step

    def cond(carry):
        return ~carry[4] & (carry[3] < numerics.max_newton)

    n = u0.shape[0]
    init = (u0, jnp.zeros_like(u0), jnp.eye(n, dtype=u0.dtype), jnp.array(0), jnp.array(False),
            jnp.array(False), jnp.array(jnp.inf, u0.dtype))
    u, _, jac, _, _, ok, _ = jax.lax.while_loop(cond, body, init)
    return u, jac, ok


def root_tangent(fn, static, u, p):
    r"""`u`, a root of `fn(·, p, static)` found by any means, with its implicit tangent.

    The value is `u` itself; under differentiation the tangent is that of the root's family,
    $\dot u = -(\partial_u R)^{-1}\partial_p R\,\dot p$, as for
    [`antherjax.solvers.implicit.implicit_root`][], with the Jacobians materialised in forward
    mode only when a derivative is asked for. So a root can be located cheaply (e.g. the fold
    through the tip-angle parameterisation) yet differentiate exactly like the solution of its
    defining system (the augmented fold system).
    """
    u = jax.lax.stop_gradient(u)
    return _root_tangent(fn, static, u, p)


def _root_tangent_impl(fn, static, u, p):
    return u


_root_tangent = jax.custom_jvp(_root_tangent_impl, nondiff_argnums=(0, 1))


@_root_tangent.defjvp
def _root_tangent_jvp(fn, static, primals, tangents):
    u, p = primals
    _, dp = tangents
    jr_u, jr_p = jax.jacfwd(lambda uu, pp: fn(uu, pp, static)[0], argnums=(0, 1))(u, p)
    return u, -jnp.linalg.solve(jr_u, jr_p @ dp)


def coordinate_tangent(jac):
    r"""$du/dc$ along a branch whose residual's last row is (something) − c, the coordinate:
    $\partial_c R = -e_{\mathrm{last}}$, so $du/dc = (\partial_u R)^{-1} e_{\mathrm{last}}$."""
    e = jnp.zeros(jac.shape[0], jac.dtype).at[-1].set(1.0)
    return jnp.linalg.solve(jac, e)


def branch_extremum(fn, static, q_base, c0, u0, lo, hi, *, component: int = -1,
                    max_iter: int = 12, ctol: float = 1e-11):
    r"""Where the unknown `u[component]` is stationary along a branch, by the secant method.

    The branch is $R(u, c) = 0$ with $c$ the coordinate of `coordinate_tangent` (the last
    entry of the parameter vector `concat(q_base, c)`). Each Newton solve at a trial $c$ also
    gives $g(c) = du_j/dc$ from its Jacobian; the secant iteration on $g$ starts at `c0` (with
    `u0` the solution guess there) and stays in `[lo, hi]`. The curvature $g'$ at the root comes
    from a central difference of $g$ (step 1e-2 of the bracket), accurate to ~1e-6 relative:
    enough to correct the root once more with better numerics (`refine_extremum`).

    **Returns:** `(c, u, g_prime, ok)`.
    """
    span = hi - lo

    def at(c, guess):
        u, jac, ok = newton_jacobian(fn, static, guess, jnp.concatenate([q_base, c[None]]))
        du = coordinate_tangent(jac)
        return u, du, du[component], ok

    ua, dua, ga, oka = at(c0, u0)
    c1 = jnp.clip(c0 + 1e-3 * span, lo, hi)
    ub, dub, gb, okb = at(c1, ua + dua * (c1 - c0))

    def body(carry):
        ca, ga_, cb, gb_, ub_, dub_, ok, it = carry
        slope = (gb_ - ga_) / jnp.where(cb == ca, 1.0, cb - ca)
        cc = cb - gb_ / jnp.where(slope == 0.0, 1.0, slope)
        cc = jnp.clip(jnp.where(jnp.isfinite(cc), cc, cb), lo, hi)
        uc, duc, gc, okc = at(cc, ub_ + dub_ * (cc - cb))
        return cb, gb_, cc, gc, uc, duc, ok & okc, it + 1

    def cond(carry):
        ca, _, cb, _, _, _, ok, it = carry
        return ok & (it < max_iter) & (jnp.abs(cb - ca) > ctol * (1.0 + jnp.abs(cb)))

    init = (c0, ga, c1, gb, ub, dub, (oka & okb), jnp.array(0))
    _, _, c, _, u, du, ok, it = jax.lax.while_loop(cond, body, init)
    h = 1e-2 * span
    _, _, g_plus, ok_p = at(c + h, u + du * h)
    _, _, g_minus, ok_m = at(c - h, u - du * h)
    g_prime = (g_plus - g_minus) / (2.0 * h)
    converged = ok & ok_p & ok_m & (it < max_iter)
    return c, u, g_prime, converged


def refine_extremum(fn, static, q_base, c, u, g_prime, *, component: int = -1):
    r"""One Newton step on $g(c) = du_j/dc = 0$ with better numerics `static`.

    `c, u, g_prime` are the stationary point and the curvature $g'$ found cheaply
    (`branch_extremum`). One solve at $c$ with `static` gives $u$ and $g$ there; with the cheap
    $g'$ the step $\delta = -g/g'$ lands within $|\delta|\cdot$(relative error of $g'$) of the
    true root, and the extremum follows to second order,
    $u^* = u + \dot u\,\delta$, $u_j^* = u_j + g\delta + \tfrac12 g'\delta^2$.

    **Returns:** `(u*, c*, delta, ok)`.
    """
    u_f, jac, ok = newton_jacobian(fn, static, u, jnp.concatenate([q_base, c[None]]))
    du = coordinate_tangent(jac)
    g = du[component]
    delta = -g / jnp.where(g_prime == 0.0, 1.0, g_prime)
    u_star = u_f + du * delta
    u_star = u_star.at[component].set(u_f[component] + g * delta + 0.5 * g_prime * delta**2)
    return u_star, c + delta, delta, ok


def secant_scan(fn, static, q_base, coords, start, *, solve=None):
    """Solve `fn(u, concat(q_base, coord), static)` at each of `coords` in turn (`lax.scan`).

    **Arguments:**

    - `fn`, `static`: a shooting problem as for [`antherjax.solvers.implicit.implicit_root`][];
      its parameter vector is `q_base` followed by the branch coordinate.
    - `coords`: the coordinates, equally spaced (the secant predictor assumes it).
    - `start`: the solution at (or next to) the first coordinate.
    - `solve`: `"newton"` for [`antherjax.solvers.scan.newton_jacobian`][] (no implicit
      tangents: samples that are guesses only), default `implicit_root`.

    **Returns:** `(us, ok)`: the solutions, one row per coordinate, and whether every solve
    converged. After the first failure the remaining rows repeat the last good solution.
    """

    def root(guess, q):
        if solve == "newton":
            u, _, converged = newton_jacobian(fn, static, guess, q)
            return u, converged
        u, _, _, converged = implicit_root(fn, static, guess, q)
        return u, converged > 0

    def step(carry, coord):
        prev, prevprev, ok_so_far, first = carry
        guess = jnp.where(first, prev, 2.0 * prev - prevprev)
        q = jnp.concatenate([q_base, coord[None]])
        u, converged = root(guess, q)
        ok = ok_so_far & converged
        u = jnp.where(ok, u, prev)
        return (u, prev, ok, jnp.array(False)), u

    init = (start, start, jnp.array(True), jnp.array(True))
    (_, _, ok, _), us = jax.lax.scan(step, init, coords)
    return us, ok


def tangent_scan(fn, static, q_base, coords, start):
    r"""`secant_scan` for a branch whose coordinate is the residual's last row (see
    `coordinate_tangent`), with the tangent the Newton Jacobians give for free.

    The predictor is the leapfrog step $\hat u_{k+1} = u_{k-1} + 2h\,\dot u_k$ (error
    $O(h^3)$ against the secant's $O(h^2)$: one Newton iteration fewer per sample on case II),
    Euler's $u_0 + h\dot u_0$ for the first step. Solves are
    [`antherjax.solvers.scan.newton_jacobian`][] (guesses: not differentiated).

    **Returns:** `(us, tangents, jacobians, ok)`: the solutions, $du/dc$ and $\partial_u R$
    at each (a chord iteration with better numerics can start from the last:
    [`antherjax.analysis.branches.locate_fast`][]), and whether every solve converged; after
    the first failure the rows repeat the last good solution.
    """
    h = coords[1] - coords[0]

    def step(carry, coord):
        prev, prevprev, dprev, ok_so_far, k = carry
        guess = jnp.where(k == 0, prev, jnp.where(k == 1, prev + h * dprev,
                                                  prevprev + 2.0 * h * dprev))
        q = jnp.concatenate([q_base, coord[None]])
        u, jac, converged = newton_jacobian(fn, static, guess, q)
        ok = ok_so_far & converged
        du = coordinate_tangent(jac)
        u, du = jnp.where(ok, u, prev), jnp.where(ok, du, dprev)
        return (u, prev, du, ok, k + 1), (u, du, jac)

    init = (start, start, jnp.zeros_like(start), jnp.array(True), jnp.array(0))
    (_, _, _, ok, _), (us, dus, jacs) = jax.lax.scan(step, init, coords)
    return us, dus, jacs, ok


def bracket_root(xs, values, i):
    """Linear root estimate between samples `i - 1` and `i` of `values` (a sign change)."""
    a, b = values[i - 1], values[i]
    w = a / jnp.where(a == b, 1.0, a - b)
    return xs[i - 1] + jnp.clip(w, 0.0, 1.0) * (xs[i] - xs[i - 1])
