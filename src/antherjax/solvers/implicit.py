r"""Newton shooting with implicit differentiation through a materialised Jacobian.

A shooting problem is a function `fn(u, p, static) -> (residual, outputs)`: `u` are the
Newton unknowns (e.g. m(0) and F), `p` the packed parameters, `outputs` whatever else the
same integration produces (e.g. the end state). The solution map $u^*(p)$,
$R(u^*(p), p) = 0$, has the tangent

$$\dot u = -\left(\partial_u R\right)^{-1}\partial_p R\,\dot p,\qquad
  \dot o = \partial_u o\,\dot u + \partial_p o\,\dot p .$$

Why not optimistix's `ImplicitAdjoint` directly: it transposes the residual's Jacobian
operator, which would reverse-differentiate the integration; the fastest way to get Newton
Jacobians from diffrax is `ForwardMode`, which cannot be reversed. Here the (small: 2–4 rows,
≤ 13 columns) Jacobians are materialised in forward mode at the solution, so the tangent rule
above is a plain matrix product — linear in $\dot p$ and hence transposable. `jax.grad`,
`jax.jacfwd`, `jax.jacrev` and `jax.vmap` all work on the result.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import optimistix as optx

from .newton import CHORD_STEPS, chord_solve, newton_solve


def implicit_root(fn, static, u0, p, *, chord: bool = False, jac0=None, fallback: bool = True):
    r"""Solve `fn(u, p, static)[0] = 0` for `u` by Newton's method from `u0`.

    **Arguments:**

    - `fn`: module-level function `fn(u, p, static) -> (residual, outputs)` (hashable, so
      that repeated calls reuse one compilation).
    - `static`: hashable settings; `static.numerics` (a [`antherjax.Numerics`][])
      must be its last element.
    - `u0`: initial guess (not differentiated).
    - `p`: parameters, differentiated through implicitly.
    - `chord`: reuse the last Jacobian after a small Newton step
      ([`antherjax.solvers.newton.ForwardNewton`][]); for solves that are not `vmap`ped.
    - `jac0`: an approximation of $\partial_u R$ at the root (not differentiated; e.g.
      interpolated from a located family), or None. Given, the solve first runs the chord
      iteration with it ([`antherjax.solvers.newton.chord_solve`][]: one plain integration a
      step) and only if that stops short falls back on Newton from `u0`, so the root found
      from `u0` is the same; a `jac0` with a NaN skips the chord. For solves that are not
      `vmap`ped (the fallback is a `lax.cond`).
    - `fallback`: with `jac0`, whether Newton runs where the chord stops short. A caller on
      the host that reads `converged` anyway may rather run Newton in a second program
      (`fallback=False`): XLA's CPU runtime runs a program with the untaken Newton branch
      ≈ 0.2 ms slower than the chord alone (wild type, case II: 0.33 against 0.16 ms,
      `benchmarks/bench_case_program.py`; an integration costs ≈ 0.05-0.07 ms).

    **Returns:** `(u, outputs, residual, converged)`; `converged` is a float 0/1 that is 1
    only if the chord or Newton reported success and every residual and output is finite.
    """
    if jac0 is None:
        return _implicit_root(fn, static, chord, u0, p)
    return _implicit_root_from(fn, static, chord, fallback, u0, p, jax.lax.stop_gradient(jac0))


def _newton(fn, static, chord, u0, p):
    numerics = static[-1]
    sol = newton_solve(
        lambda u, args: fn(u, args, static), u0, p,
        tol=numerics.newton_tol, max_steps=numerics.max_newton, chord=chord,
    )
    return sol.value, sol.aux, sol.state.f, sol.result == optx.RESULTS.successful


def _checked(u, out, res, ok):
    finite = jnp.all(jnp.isfinite(u)) & jnp.all(jnp.isfinite(res)) & jnp.all(jnp.isfinite(out))
    return u, out, res, (ok & finite).astype(u.dtype)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _implicit_root(fn, static, chord, u0, p):
    return _checked(*_newton(fn, static, chord, jax.lax.stop_gradient(u0), p))


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2, 3))
def _implicit_root_from(fn, static, chord, fallback, u0, p, jac0):
    numerics = static[-1]
    u0 = jax.lax.stop_gradient(u0)
    # `max_newton` caps the chord too: a starved solve (max_newton=1) must still fail.
    u, res, out, ok = chord_solve(lambda u, args: fn(u, args, static), u0, p, jac0,
                                  tol=numerics.newton_tol,
                                  max_steps=min(CHORD_STEPS, numerics.max_newton))
    if not fallback:
        return _checked(u, out, res, ok)
    return _checked(*jax.lax.cond(ok, lambda: (u, out, res, ok),
                                  lambda: _newton(fn, static, chord, u0, p)))


def _tangent(solve, fn, static, primals, tangents):
    p, dp = primals[1], tangents[1]
    u, out, res, converged = solve(*primals)
    (jr_u, jr_p), (jo_u, jo_p) = jax.jacfwd(
        lambda uu, pp: fn(uu, pp, static), argnums=(0, 1)
    )(u, p)
    du = -jnp.linalg.solve(jr_u, jr_p @ dp)
    dout = jo_u @ du + jo_p @ dp
    # The residual is zero along the solution family, so its tangent is too.
    return (u, out, res, converged), (du, dout, jnp.zeros_like(res), jnp.zeros_like(converged))


@_implicit_root.defjvp
def _implicit_root_jvp(fn, static, chord, primals, tangents):
    return _tangent(lambda u0, p: _implicit_root(fn, static, chord, u0, p), fn, static,
                    primals, tangents)


@_implicit_root_from.defjvp
def _implicit_root_from_jvp(fn, static, chord, fallback, primals, tangents):
    return _tangent(
        lambda u0, p, jac0: _implicit_root_from(fn, static, chord, fallback, u0, p, jac0),
        fn, static, primals, tangents)
