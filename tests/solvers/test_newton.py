"""Newton shooting with forward-mode Jacobians, and its chord variant (`chord=True`)."""

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from antherjax.solvers import newton, shooting
from antherjax.solvers.numerics import DEFAULT

STATIC = ("thin", DEFAULT)


def _solve(u0, p, chord, fn=shooting.case_ii):
    sol = newton.newton_solve(lambda u, a: fn(u, a, STATIC), u0, p, tol=DEFAULT.newton_tol,
                              max_steps=DEFAULT.max_newton, chord=chord)
    return sol.value, sol.state.f, sol.stats["num_steps"], sol.result


@pytest.mark.parametrize("lam, guess", [(1.6, (-1.2, 1.4)), (1.45, (-1.0, 0.9)),
                                        (1.6, (-2.0, 2.5))])
def test_chord_converges_to_the_newton_root(lily, lam, guess):
    p = jnp.asarray(lily.to_vector(lam))
    u0 = jnp.asarray(guess)
    u_n, f_n, steps_n, ok_n = jax.jit(lambda u, q: _solve(u, q, False))(u0, p)
    u_c, f_c, steps_c, ok_c = jax.jit(lambda u, q: _solve(u, q, True))(u0, p)
    assert ok_n == ok_c == optx.RESULTS.successful
    # Same stopping criterion at the returned point: residual below the Newton tolerance.
    assert float(jnp.max(jnp.abs(f_c))) < DEFAULT.newton_tol
    np.testing.assert_allclose(np.asarray(u_c), np.asarray(u_n), rtol=1e-12, atol=1e-13)
    # A chord step gains fewer digits than a Newton step: at most one more step.
    assert int(steps_n) <= int(steps_c) <= int(steps_n) + 1


def test_chord_reuses_the_jacobian_near_the_root(lily):
    # Both branches are traced; which one ran shows in the state: after a chord step it holds
    # the Jacobian of the iterate before the last one, not the last one's.
    p = jnp.asarray(lily.to_vector(1.6))
    u0 = jnp.asarray((-1.2, 1.4))
    run = jax.jit(lambda u, q: newton.newton_solve(
        lambda uu, a: shooting.case_ii(uu, a, STATIC), u, q, tol=DEFAULT.newton_tol,
        max_steps=DEFAULT.max_newton, chord=True))
    sol = run(u0, p)
    at_root = jax.jacfwd(lambda u: shooting.case_ii(u, p, STATIC)[0])(sol.value)
    stored = sol.state.jac
    # Stored and fresh Jacobians differ by O(|Δu| of the step before), far above round-off.
    assert float(jnp.max(jnp.abs(stored - at_root))) > 1e-9
    assert float(jnp.max(jnp.abs(stored - at_root) / jnp.abs(at_root))) < 1e-3


def test_chord_under_vmap_gives_each_lane_its_root(lily):
    lams = jnp.array([1.45, 1.55, 1.65])
    ps = jax.vmap(lambda lam: jnp.asarray(lily.to_vector(0.0)).at[7].set(lam))(lams)
    u0 = jnp.asarray((-1.2, 1.4))
    u_c = jax.jit(jax.vmap(lambda q: _solve(u0, q, True)[0]))(ps)
    u_n = jax.jit(jax.vmap(lambda q: _solve(u0, q, False)[0]))(ps)
    np.testing.assert_allclose(np.asarray(u_c), np.asarray(u_n), rtol=1e-12, atol=1e-13)
