"""Natural-parameter continuation with a secant predictor, and a bracketed root estimate.

Both are the building blocks of locating the closed family
([`antherjax.analysis.branches.locate`][]): a branch is sampled at prescribed values of a
coordinate along it (the tip angle on case II, the contact point on case I), each sample a
Newton solve started from the secant extrapolation of the previous two,

$$\\hat u_{k+1} = 2u_k - u_{k-1}\\quad\\text{(equally spaced coordinates)}.$$
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from .implicit import implicit_root


def secant_scan(fn, static, q_base, coords, start):
    """Solve `fn(u, concat(q_base, coord), static)` at each of `coords` in turn (`lax.scan`).

    **Arguments:**

    - `fn`, `static`: a shooting problem as for [`antherjax.solvers.implicit.implicit_root`][];
      its parameter vector is `q_base` followed by the branch coordinate.
    - `coords`: the coordinates, equally spaced (the secant predictor assumes it).
    - `start`: the solution at (or next to) the first coordinate.

    **Returns:** `(us, ok)`: the solutions, one row per coordinate, and whether every solve
    converged. After the first failure the remaining rows repeat the last good solution.
    """

    def step(carry, coord):
        prev, prevprev, ok_so_far, first = carry
        guess = jnp.where(first, prev, 2.0 * prev - prevprev)
        q = jnp.concatenate([q_base, coord[None]])
        u, _, _, converged = implicit_root(fn, static, guess, q)
        ok = ok_so_far & (converged > 0)
        u = jnp.where(ok, u, prev)
        return (u, prev, ok, jnp.array(False)), u

    init = (start, start, jnp.array(True), jnp.array(True))
    (_, _, ok, _), us = jax.lax.scan(step, init, coords)
    return us, ok


def bracket_root(xs, values, i):
    """Linear root estimate between samples `i - 1` and `i` of `values` (a sign change)."""
    a, b = values[i - 1], values[i]
    w = a / jnp.where(a == b, 1.0, a - b)
    return xs[i - 1] + jnp.clip(w, 0.0, 1.0) * (xs[i] - xs[i - 1])
