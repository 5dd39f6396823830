"""Newton shooting with forward-mode Jacobians, and its chord variant (`chord=True`)."""

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
import pytest

from antherjax.solvers import newton, shooting
from antherjax.solvers.numerics import DEFAULT, Numerics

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


def _chord(u0, p, jac, fn=shooting.case_ii):
    return jax.jit(lambda u, q, j: newton.chord_solve(lambda uu, a: fn(uu, a, STATIC), u, q, j,
                                                      tol=DEFAULT.newton_tol))(u0, p, jac)


def _root(lam, lily, tol=1e-14):
    p = jnp.asarray(lily.to_vector(lam))
    static = ("thin", Numerics(newton_tol=tol))
    sol = newton.newton_solve(lambda u, a: shooting.case_ii(u, a, static), jnp.asarray(
        (-1.2, 1.4)), p, tol=tol, max_steps=DEFAULT.max_newton)
    return p, sol.value


def test_the_chord_from_a_neighbours_jacobian_reaches_the_root_within_newtons_tolerance(lily):
    """The Jacobian of the root at λ0⁺ = 1.55 starts the solve at 1.6 from a guess 1e-2 off:
    the chord converges to the root Newton finds at 1e-14, within the Newton tolerance, and
    returns that iterate's own residual and aux."""
    p_near, u_near = _root(1.55, lily)
    jac = jax.jacfwd(lambda u: shooting.case_ii(u, p_near, STATIC)[0])(u_near)
    p, u_star = _root(1.6, lily)
    u, r, aux, ok = _chord(u_star + jnp.array([1e-2, -1e-2]), p, jac)
    assert bool(ok)
    # The steps from the iterate returned sum to at most |Δu_k| / (1 - rate) < tol (1 + |u|).
    bound = DEFAULT.newton_tol * (1 + np.abs(np.asarray(u_star)))
    assert np.all(np.abs(np.asarray(u - u_star)) < bound)
    # Its residual and aux are its own.
    res, end = shooting.case_ii(u, p, STATIC)
    np.testing.assert_array_equal(np.asarray(r), np.asarray(res))
    np.testing.assert_array_equal(np.asarray(aux), np.asarray(end))
    assert float(jnp.max(jnp.abs(r))) < DEFAULT.newton_tol


def test_a_chord_that_would_crawl_gives_up_and_a_nan_jacobian_integrates_nothing(lily):
    p, u_star = _root(1.6, lily)
    jac = jax.jacfwd(lambda u: shooting.case_ii(u, p, STATIC)[0])(u_star)
    u0 = u_star + jnp.array([1e-3, -1e-3])
    # J0 = J/0.6 contracts by 0.4 a step: slower than CHORD_RATE, so it gives up (Newton's turn).
    assert newton.CHORD_RATE < 0.4
    assert not bool(_chord(u0, p, jac / 0.6)[3])
    # The exact Jacobian at the root contracts quadratically fast: accepted.
    assert bool(_chord(u0, p, jac)[3])
    u, r, aux, ok = _chord(u0, p, jnp.full((2, 2), jnp.nan))
    assert not bool(ok)
    assert np.array_equal(np.asarray(u), np.asarray(u0)) and np.all(np.isinf(np.asarray(r)))
