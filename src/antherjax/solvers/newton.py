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
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, PyTree


class _State(eqx.Module):
    y_eval: Array
    f: Array
    diff: Array
    result: optx.RESULTS
    step: Array


class ForwardNewton(optx.AbstractRootFinder):
    """Newton root finder for a 1-D unknown vector whose Jacobian is taken in forward mode.

    **Arguments:**

    - `rtol`, `atol`: termination tolerances (see module docstring).
    """

    rtol: float
    atol: float
    norm: Callable = optx.max_norm

    def init(self, fn, y, args, options, f_struct, aux_struct, tags) -> _State:
        del fn, args, options, aux_struct, tags
        return _State(
            y_eval=y,
            f=jnp.full(f_struct.shape, jnp.inf, f_struct.dtype),
            diff=jnp.full_like(y, jnp.inf),
            result=optx.RESULTS.successful,
            step=jnp.array(0),
        )

    def step(self, fn, y, args, options, state: _State, tags):
        del options, tags

        def residual(u):
            out, aux = fn(u, args)
            return out, (out, aux)

        jac, (fx, aux) = jax.jacfwd(residual, has_aux=True)(y)
        diff = jnp.linalg.solve(jac, fx)
        finite = jnp.all(jnp.isfinite(diff))
        result = optx.RESULTS.where(
            finite, optx.RESULTS.successful, optx.RESULTS.singular
        )
        new_state = _State(y_eval=y, f=fx, diff=diff, result=result, step=state.step + 1)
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


def newton_solve(fn, u0, args: PyTree[Any], *, tol: float, max_steps: int):
    """`optimistix.root_find` with [`antherjax.solvers.newton.ForwardNewton`][]; never throws.

    `fn(u, args) -> (residual, aux)`. Returns the optimistix `Solution`; its `state.f` is the
    residual at `value`, and `aux` the aux there.
    """
    return optx.root_find(
        fn, ForwardNewton(rtol=tol, atol=tol), u0, args, has_aux=True, throw=False,
        max_steps=max_steps,
    )
