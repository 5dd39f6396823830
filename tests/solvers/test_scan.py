"""The continuation building blocks: scans, Newton with its Jacobian, extrema along a branch,
the implicit tangent of a root found elsewhere, fixed-step shooting."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from antherjax.solvers import shooting
from antherjax.solvers.implicit import implicit_root
from antherjax.solvers.numerics import DEFAULT, integrate
from antherjax.solvers.scan import (
    FixedStep,
    bracket_root,
    branch_extremum,
    lambda_fixed,
    newton_jacobian,
    refine_extremum,
    rk4_end,
    root_tangent,
    secant_scan,
    tangent_scan,
)


def _circle(u, q, static):
    # x² + y² = 1 with x = q[-1] prescribed: the root is y = sqrt(1 − x²).
    return (u**2 - (1.0 - q[-1] ** 2)), u


def test_secant_scan_follows_a_branch():
    coords = jnp.linspace(0.0, 0.9, 10)
    us, ok = secant_scan(_circle, ("thin", DEFAULT), jnp.zeros(1), coords, jnp.array([1.0]))
    assert bool(ok)
    np.testing.assert_allclose(np.asarray(us[:, 0]), np.sqrt(1 - np.asarray(coords) ** 2),
                               atol=1e-10)


def test_bracket_root_is_the_linear_estimate():
    xs = jnp.array([0.0, 1.0, 2.0])
    values = jnp.array([1.0, 0.5, -0.5])
    assert float(bracket_root(xs, values, 2)) == 1.5


def _branch(u, q, static):
    # a² + b² = 1 with the coordinate c = q[-1] as the last row: a = c, b = sqrt(1 − c²).
    return jnp.stack([u[0] ** 2 + u[1] ** 2 - 1.0, u[0] - q[-1]]), u


def _hump(u, q, static):
    # b = 1 − k (a − a*)², a = c: b is largest at c = a* = q[0], with d²b/dc² = −2k (k = q[1]).
    return jnp.stack([u[1] - 1.0 + q[1] * (u[0] - q[0]) ** 2, u[0] - q[-1]]), u


def test_newton_jacobian_returns_the_jacobian_at_the_root():
    q = jnp.array([0.6])
    u, jac, ok = newton_jacobian(_branch, ("thin", DEFAULT), jnp.array([0.5, 0.9]), q)
    assert bool(ok)
    np.testing.assert_allclose(np.asarray(u), [0.6, 0.8], atol=1e-12)
    np.testing.assert_allclose(np.asarray(jac), [[1.2, 1.6], [1.0, 0.0]], atol=1e-10)


def test_newton_jacobian_reports_failure():
    starved = DEFAULT._replace(max_newton=1)
    _, _, ok = newton_jacobian(_branch, ("thin", starved), jnp.array([0.1, 0.1]), jnp.array([0.6]))
    assert not bool(ok)


def test_newton_jacobian_stops_on_its_predicted_error():
    # From (0.5, 0.9) the steps are 0.11, 1.1e-2, 7.6e-5, 3.6e-9: after the fourth pass the
    # contraction (5e-5) predicts the next step at ~1e-17, so u − Δu is returned unevaluated.
    # Confirming it by a fifth pass, as the evaluated-iterate test alone would, is not needed.
    # With `confirm` (adaptive numerics, and FixedStep(confirm=True)) it takes the fifth.
    q, exact = jnp.array([0.6]), np.array([0.6, 0.8])
    for confirm, fewest in ((False, 4), (True, 5)):
        for passes in (fewest - 1, fewest):
            numerics = FixedStep(newton_tol=1e-10, max_newton=passes, confirm=confirm)
            u, _, ok = newton_jacobian(_branch, ("thin", numerics), jnp.array([0.5, 0.9]), q)
            assert bool(ok) == (passes == fewest)
        np.testing.assert_allclose(np.asarray(u), exact, atol=1e-15)


def test_tangent_scan_follows_a_branch_with_its_tangent():
    coords = jnp.linspace(0.0, 0.9, 10)
    us, dus, jacs, ok = tangent_scan(_branch, ("thin", DEFAULT), jnp.zeros(0), coords,
                               jnp.array([0.0, 1.0]))
    assert bool(ok)
    c = np.asarray(coords)
    np.testing.assert_allclose(np.asarray(us[:, 1]), np.sqrt(1 - c**2), atol=1e-10)
    np.testing.assert_allclose(np.asarray(dus[:, 1]), -c / np.sqrt(1 - c**2), atol=1e-8)
    # ∂R/∂u = [[2a, 2b], [1, 0]] at each sample, for a chord that starts from one.
    exact = np.stack([np.stack([2 * c, 2 * np.sqrt(1 - c**2)], -1),
                      np.broadcast_to([1.0, 0.0], (c.size, 2))], 1)
    np.testing.assert_allclose(np.asarray(jacs), exact, atol=1e-8)


def test_branch_extremum_then_one_step_with_better_numerics():
    # The "cheap" problem peaks at 0.3; the "better" one at 0.3 + 1e-4 with another curvature.
    cheap, better = jnp.array([0.3, 2.0]), jnp.array([0.3001, 2.00002])
    c, u, g_prime, ok = branch_extremum(_hump, ("thin", DEFAULT), cheap, jnp.array(0.25),
                                        jnp.array([0.25, 0.99]), 0.0, 1.0, component=1)
    assert bool(ok) and float(c) == pytest.approx(0.3, abs=1e-9)
    assert float(g_prime) == pytest.approx(-4.0, rel=1e-6)
    u_star, c_star, delta, ok = refine_extremum(_hump, ("thin", DEFAULT), better, c, u, g_prime,
                                                component=1)
    assert bool(ok) and float(delta) == pytest.approx(1e-4, rel=1e-4)
    assert float(c_star) == pytest.approx(0.3001, abs=1e-8)
    np.testing.assert_allclose(np.asarray(u_star), [0.3001, 1.0], atol=1e-8)


def test_root_tangent_is_the_implicit_tangent():
    def y_of(x, via_tangent):
        q = jnp.stack([x])
        if via_tangent:
            u = jnp.array([0.6, 0.8])  # the root at x = 0.6, found "elsewhere"
            return root_tangent(_branch, ("thin", DEFAULT), u, q)[1]
        return implicit_root(_branch, ("thin", DEFAULT), jnp.array([0.5, 0.9]), q)[0][1]

    for via in (True, False):
        slope = jax.grad(lambda x, via=via: y_of(x, via))(0.6)
        assert float(slope) == pytest.approx(-0.75, abs=1e-10)


def test_rk4_matches_the_adaptive_integration():
    import antherjax as aj

    p = jnp.asarray(aj.AntherParams.lily().to_vector(1.7))
    state0 = shooting.initial_state(p, jnp.array(-2.5))
    exact, ok, _ = integrate(state0, p, jnp.array(3.2), jnp.zeros(()), jnp.array(1.0),
                             formulation="thin", numerics=DEFAULT)
    fixed = rk4_end(state0, p, jnp.array(3.2), jnp.array(1.0), "thin", 32)
    assert bool(ok)
    np.testing.assert_allclose(np.asarray(fixed), np.asarray(exact), atol=1e-5)
    assert np.max(np.abs(np.asarray(fixed) - np.asarray(exact))) > 1e-12  # not the same method


def test_fixed_step_case_i_at_lambda_converges_at_fourth_order():
    # The fixed-step root of case I at λ0⁺ = 1.9 against the adaptive one: RK4's error falls
    # 16-fold per halving of the step (measured 15.6 and 15.9).
    import antherjax as aj

    q = jnp.concatenate([jnp.asarray(aj.AntherParams.lily().to_vector(0.0)), jnp.array([1.9])])
    u, _, _, ok = implicit_root(shooting.case_i_at_lambda, ("thin", DEFAULT),
                                jnp.array([-0.7, 5.9, 0.7]), q)
    assert float(ok) == 1.0
    errors = []
    for steps in (16, 32, 64):
        v, _, ok_fixed = newton_jacobian(lambda_fixed, ("thin", FixedStep(steps=steps)), u, q)
        assert bool(ok_fixed)
        errors.append(float(jnp.max(jnp.abs(v - u))))
    assert errors[1] < 1e-4
    for coarse, fine in zip(errors, errors[1:]):
        assert 13.0 < coarse / fine < 19.0
