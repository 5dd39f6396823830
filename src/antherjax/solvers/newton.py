r"""Newton's method for shooting, as an optimistix root finder with forward-mode Jacobians.

`optimistix.Newton` builds its Jacobian with `jax.linearize`; through an adaptive `diffrax`
integration (a while loop) the linearised function re-runs the whole integration for every
Jacobian product. Shooting has 1–3 unknowns, so here the residual and its full Jacobian come
from *one* forward-mode pass (`jax.jacfwd(..., has_aux=True)`: the primal integration runs
once, batched with one tangent per unknown) — measured about 1.4–1.7× faster per solve
(`benchmarks/bench_equilibrium.py`). The iteration is plain Newton,

$$u_{k+1} = u_k - J(u_k)^{-1} R(u_k),$$

stopped with optimistix's Cauchy criterion: $|\Delta u| < \mathrm{atol} + \mathrm{rtol}|u|$
and $|R| < \mathrm{atol}$ (max norms).

With `chord=True`, a step that follows a small one ($|\Delta u_{k-1}| \le$ `CHORD_SWITCH`
$(1 + |u|)$) reuses the last Jacobian: $\Delta u_k = J(u_{k-1})^{-1} R(u_k)$, one plain
integration instead of a forward-mode pass with a tangent per unknown (≈ 0.03 ms against
0.13–0.16 ms on a case II wall). Near the root that Jacobian is off by
$O(|\Delta u_{k-1}|)$, so the step, and the termination test on it, change by that relative
amount; the stopping criterion itself is the same. Typically the last of three Newton steps,
the one that only confirms convergence, becomes a chord step. It is a `lax.cond`, which
`vmap` turns into computing both branches: use it only where the solve is not batched.

[`antherjax.solvers.newton.chord_solve`][] is the chord method from the start: every step
reuses one Jacobian $J_0$ given by the caller (e.g. interpolated from a located family),

$$u_{k+1} = u_k - J_0^{-1} R(u_k),$$

one plain integration a step. It converges linearly, at the rate
$\rho \approx \|I - J_0^{-1}J(u^*)\|$, so it stops on the error the rate implies,
$|\Delta u_k|/(1 - \rho_k) < \mathrm{tol}\,(1 + |u_k|)$ with
$\rho_k = |\Delta u_k|/|\Delta u_{k-1}|$, and on $|R(u_k)| < \mathrm{tol}$, and returns
$u_k$ with its own residual and end state. It gives up (for the caller to fall back on
Newton) as soon as a step contracts by less than `CHORD_RATE`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, PyTree


#: A step reuses the last Jacobian (`chord=True`) once the previous step was below this,
#: relative to 1 + |u|: the Jacobian is then within ~1e-4 of the root's, so the chord step
#: loses at most ~4 digits of a Newton step's gain (from ~1e-10 left, nothing that matters).
CHORD_SWITCH = 1e-4


class _State(eqx.Module):
    y_eval: Array
    f: Array
    diff: Array
    jac: Array
    result: optx.RESULTS
    step: Array


class ForwardNewton(optx.AbstractRootFinder):
    """Newton root finder for a 1-D unknown vector whose Jacobian is taken in forward mode.

    **Arguments:**

    - `rtol`, `atol`: termination tolerances (see module docstring).
    - `chord`: reuse the last Jacobian after a small step (see module docstring).
    """

    rtol: float
    atol: float
    norm: Callable = optx.max_norm
    chord: bool = False

    def init(self, fn, y, args, options, f_struct, aux_struct, tags) -> _State:
        del fn, args, options, aux_struct, tags
        return _State(
            y_eval=y,
            f=jnp.full(f_struct.shape, jnp.inf, f_struct.dtype),
            diff=jnp.full_like(y, jnp.inf),
            jac=jnp.zeros(f_struct.shape + y.shape, y.dtype),
            result=optx.RESULTS.successful,
            step=jnp.array(0),
        )

    def step(self, fn, y, args, options, state: _State, tags):
        del options, tags

        def residual(u):
            out, aux = fn(u, args)
            return out, (out, aux)

        def newton():
            jac, (fx, aux) = jax.jacfwd(residual, has_aux=True)(y)
            return jac, fx, aux

        def reuse():
            fx, aux = fn(y, args)
            return state.jac, fx, aux

        if self.chord:
            small = jnp.max(jnp.abs(state.diff) / (1.0 + jnp.abs(y))) <= CHORD_SWITCH
            jac, fx, aux = jax.lax.cond(small, reuse, newton)
        else:
            jac, fx, aux = newton()
        diff = jnp.linalg.solve(jac, fx)
        finite = jnp.all(jnp.isfinite(diff))
        result = optx.RESULTS.where(
            finite, optx.RESULTS.successful, optx.RESULTS.singular
        )
        new_state = _State(y_eval=y, f=fx, diff=diff, jac=jac, result=result,
                           step=state.step + 1)
        return y - diff, new_state, aux

    def terminate(self, fn, y, args, options, state: _State, tags):
        del fn, args, options, tags
        y_small = jnp.max(jnp.abs(state.diff) / (self.atol + self.rtol * jnp.abs(y))) < 1
        f_small = jnp.max(jnp.abs(state.f)) < self.atol
        failed = state.result != optx.RESULTS.successful
        return (y_small & f_small) | failed, state.result

    def postprocess(self, fn, y, aux, args, options, state: _State, tags, result):
        # Return the last iterate whose residual and aux were evaluated, so that the value,
        # the residual (`state.f`) and the aux are mutually consistent; it is within the
        # termination tolerance of the final Newton update.
        return state.y_eval, aux, {}


#: The slowest contraction `chord_solve` accepts, and its most steps: Newton from the same
#: guess costs 2-3 forward-mode passes of ≈ 3-7 plain integrations each, so a chord slower
#: than this would cost more than it saves (interpolated family Jacobians contract by
#: 2e-3-1e-2 a step: 3-6 steps from a family guess).
CHORD_RATE = 0.3
CHORD_STEPS = 10


def chord_solve(fn, u0, args: PyTree[Any], jac, *, tol: float, max_steps: int = CHORD_STEPS):
    r"""The chord iteration $u_{k+1} = u_k - J_0^{-1}R(u_k)$ with the fixed Jacobian `jac`
    (module docstring). A `jac` that is not finite means "no chord": nothing is integrated.

    **Returns:** `(u, residual, aux, ok)`: the iterate $u_k$ whose step met the stopping
    test, with its residual and aux (already evaluated: the test needs $R(u_k)$), and whether
    the test was met within `max_steps` without slowing below `CHORD_RATE`. Its error is at
    most $|\Delta u_k|/(1 - \rho_k) <$ tol $(1 + |u_k|)$, as a Newton iterate's is within tol:
    returning $u_{k+1}$ instead would be ~ρ closer (1e-13) but cost one more integration to
    evaluate it, for digits the integration (error ~1e-11) does not have. A failed chord
    returns its last evaluated iterate, with its residual and aux.
    """
    usable = jnp.all(jnp.isfinite(jac))
    aux_struct = jax.eval_shape(lambda u: fn(u, args)[1], u0)

    def scaled(du, u):
        return jnp.max(jnp.abs(du) / (1.0 + jnp.abs(u)))

    def met(u, du, r, rate):
        return ((rate < 1) & (scaled(du, u) < tol * (1.0 - rate))
                & (jnp.max(jnp.abs(r)) < tol))

    def cond(c):
        return ~c[-1] & (c[5] < max_steps) & usable

    def body(c):
        u, _, du_prev, _, _, k, _, _ = c
        r, aux = fn(u, args)
        du = jnp.linalg.solve(jac, r)
        rate = jnp.where(k > 0, jnp.max(jnp.abs(du)) / jnp.maximum(jnp.max(jnp.abs(du_prev)),
                                                                 1e-300), jnp.inf)
        # The first step has no rate yet (inf): it is never judged slow.
        slow = (k > 0) & (rate > CHORD_RATE)
        bad = ~(jnp.all(jnp.isfinite(du)) & jnp.all(jnp.isfinite(r))) | slow
        return u - du, u, du, r, aux, k + 1, rate, met(u, du, r, rate) | bad

    zeros = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), aux_struct)
    init = (u0, u0, jnp.full_like(u0, jnp.inf), jnp.full(jac.shape[:1], jnp.inf, u0.dtype),
            zeros, jnp.array(0), jnp.array(jnp.inf), jnp.array(False))
    _, u, du, r, aux, k, rate, _ = jax.lax.while_loop(cond, body, init)
    ok = usable & (k > 0) & met(u, du, r, rate)
    return u, r, aux, ok


def newton_solve(fn, u0, args: PyTree[Any], *, tol: float, max_steps: int, chord: bool = False):
    """`optimistix.root_find` with [`antherjax.solvers.newton.ForwardNewton`][]; never throws.

    `fn(u, args) -> (residual, aux)`. Returns the optimistix `Solution`; its `state.f` is the
    residual at `value`, and `aux` the aux there. `chord`: see `ForwardNewton`.
    """
    return optx.root_find(
        fn, ForwardNewton(rtol=tol, atol=tol, chord=chord), u0, args, has_aux=True,
        throw=False, max_steps=max_steps,
    )
