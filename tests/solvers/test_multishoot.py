"""Multiple shooting (antherjax.solvers.multishoot) against single shooting, the elastica, and FD."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.solvers import multishoot as ms
import peers
from antherjax.solvers import shooting
from antherjax.solvers.implicit import implicit_root
from antherjax.solvers.numerics import DEFAULT
from helpers import central_difference

K = 4


def _single(params, lam, guess, fn=shooting.case_ii):
    p = jnp.asarray(params.to_vector(lam))
    u, end, _, conv = implicit_root(fn, (params.formulation, DEFAULT), jnp.asarray(guess), p)
    assert float(conv) == 1.0
    return np.asarray(u), np.asarray(end)


def test_case_ii_agrees_with_single_shooting(lily):
    u, end = _single(lily, 1.6, [-1.2, 1.4])
    for vectorise in (True, False):
        sol = ms.solve_case_ii_multiple(lily, 1.6, (-1.2, 1.4), segments=K, vectorise=vectorise)
        assert sol.converged and sol.residual < 1e-10
        assert abs(sol.moment_base - u[0]) < 1e-9 and abs(sol.contact_force - u[1]) < 1e-9
        np.testing.assert_allclose(sol.tip, end, atol=1e-9)
    # MODEL.md §5 reference values
    assert sol.moment_base == pytest.approx(-1.4087, abs=5e-5)
    assert sol.contact_force == pytest.approx(1.6877, abs=5e-5)
    # the nodes are the single-shooting wall at s = k/K
    assert sol.nodes.shape == (K + 1, 4)
    np.testing.assert_allclose(sol.nodes[0], [lily.x0, 0.0, np.pi - lily.theta0, u[0]], atol=1e-12)
    assert np.isfinite(sol.condition_single) and np.isfinite(sol.condition_multiple)


def test_case_ii_agrees_elsewhere():
    params = aj.AntherParams.lily(x0=0.1, phi=20.0)
    u, _ = _single(params, 1.15, [-1.0, 1.0])
    sol = ms.solve_case_ii_multiple(params, 1.15, (-1.0, 1.0), segments=K)
    assert sol.converged
    np.testing.assert_allclose([sol.moment_base, sol.contact_force], u, atol=1e-9)


def test_case_i_agrees_with_single_shooting(lily, lily_transitions):
    b = lily_transitions.branches
    row, sc = np.asarray(b.case_i[4]), float(b.contact[4])  # a sample inside the case I branch
    lam = float(row[2])
    u, _ = _single(lily, lam, [row[0], row[1], sc], fn=shooting.case_i)
    sol = ms.solve_case_i_multiple(lily, lam, u * np.array([1.03, 0.97, 1.0]), segments=K)
    assert sol.converged and 0 < sol.contact_s < 1
    np.testing.assert_allclose([sol.moment_base, sol.contact_force, sol.contact_s], u, atol=1e-9)
    assert abs(sol.tip[2] - 1.5 * np.pi) < 1e-10 and abs(sol.tip[0]) < 1e-10


def test_elastica_limit():
    params = aj.AntherParams.lily(alpha=1e8)
    ref = peers.elastica_case_ii(peers.params(alpha=1e8), 1.6)
    sol = ms.solve_case_ii_multiple(params, 1.6, (-1.2, 1.4), segments=K, with_condition=False)
    assert sol.converged
    # The O(1/α) model difference is ~1e-8 at α = 1e8 (README, Accuracy).
    assert abs(sol.moment_base - ref["m0"]) < 1e-7 and abs(sol.contact_force - ref["F"]) < 1e-7


def test_condition_numbers_match_finite_differences(lily):
    u, _ = _single(lily, 1.6, [-1.2, 1.4])
    p = jnp.asarray(lily.to_vector(1.6))
    static = ("thin", DEFAULT)
    single_res = jax.jit(lambda v: shooting.case_ii(v, p, static)[0])
    fd = central_difference(lambda v: np.asarray(single_res(jnp.asarray(v))), u, 1e-5)
    js = ms.single_jacobian(lily, 1.6, u)
    np.testing.assert_allclose(js, fd, rtol=1e-6, atol=1e-8)
    assert ms.condition_number(js, u) == pytest.approx(ms.condition_number(fd, u), rel=1e-5)

    sol = ms.solve_case_ii_multiple(lily, 1.6, u, segments=K)
    full = np.concatenate([[sol.moment_base, sol.contact_force], sol.nodes[1:-1].reshape(-1)])
    jm = ms.multiple_jacobian(lily, 1.6, full, segments=K)
    multi_res = jax.jit(lambda v: ms.residual(v, p, static, "II", K)[0])
    fd_m = central_difference(lambda v: np.asarray(multi_res(jnp.asarray(v))), full, 1e-5)
    np.testing.assert_allclose(jm, fd_m, rtol=1e-6, atol=1e-8)
    assert sol.condition_multiple == pytest.approx(ms.condition_number(fd_m, full), rel=1e-5)
    assert sol.condition_single == pytest.approx(ms.condition_number(fd, u), rel=1e-5)


def test_fold_is_singular_but_the_integration_is_not(lily, lily_transitions):
    """Near the case II fold both shooting Jacobians become singular (by construction), while
    the integration's own conditioning, κ(Φ(1, 0)), stays O(10)."""
    fold = np.asarray(lily_transitions.branches.fold)
    far = ms.shooting_conditioning(lily, 1.6, _single(lily, 1.6, [-1.2, 1.4])[0], segments=K)
    near = ms.shooting_conditioning(lily, float(fold[2]), fold[:2], segments=K)
    assert near["single"] > 1e3 * far["single"] and near["multiple"] > 1e2 * far["multiple"]
    assert near["sigma_min_single"] < 1e-3
    assert near["transfer"] < 20 and far["transfer"] < 20
