"""Gradients of equilibria by implicit differentiation, against central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from helpers import central_difference

NOMINAL = np.array([1000.0, 0.2, 5.0, 0.0, 1.0, 1 / 3, 2 * np.pi / 3])
# Steps scaled to each quantity; α enters only through 1/α, so its step is large.
STEPS = np.array([1.0, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5, 1e-5])


def _outputs(transitions, path="dehydration"):
    def f(v):
        params = aj.AntherParams(*[v[i] for i in range(7)])
        eq = aj.equilibrium(params, v[7], path=path, transitions=transitions)
        return jnp.stack([eq.contact_force, eq.moment_base, eq.contact_s, eq.y_symmetry])

    return f


def _check(f, v, rows):
    jac_fwd = np.asarray(jax.jacfwd(f)(jnp.asarray(v)))[rows]
    jac_rev = np.asarray(jax.jacrev(f)(jnp.asarray(v)))[rows]
    fd = central_difference(lambda x: np.asarray(f(jnp.asarray(x)))[rows], v, STEPS)
    scale = np.max(np.abs(fd), axis=1, keepdims=True)
    np.testing.assert_allclose(jac_fwd / scale, fd / scale, atol=2e-6)
    np.testing.assert_allclose(jac_rev, jac_fwd, rtol=1e-10, atol=1e-12 * scale.max())
    return jac_fwd


@pytest.mark.parametrize(
    "lam, path, rows, matters",
    [
        (1.6, "dehydration", [0, 1, 3], [1, 2, 3, 4, 5, 6, 7]),  # case II: F, m(0), y(1)
        (1.8, "dehydration", [0, 1, 2, 3], [1, 2, 3, 4, 5, 6, 7]),  # case I: F, m(0), s_c, y
        (1.75, "rehydration", [0, 1, 3], [1, 2, 3, 4, 5, 6, 7]),  # case II, hysteresis window
        # Case III (closed form): y(1) of a free arc does not depend on where the base is (x0).
        (1.2, "dehydration", [3], [1, 2, 3, 4, 6, 7]),
    ],
)
def test_equilibrium_gradients_match_finite_differences(lily_transitions, lam, path, rows, matters):
    f = _outputs(lily_transitions, path)
    v = np.concatenate([NOMINAL, [lam]])
    jac = _check(f, v, rows)
    # A gradient of all zeros where the physics says a parameter matters would mean the
    # derivative was silently cut.
    assert np.all(np.abs(jac).max(axis=0)[matters] > 1e-3)


def test_grad_of_a_scalar_through_the_constructor(lily_transitions):
    def force(phi):
        return aj.equilibrium(aj.AntherParams.lily(phi=phi), 1.6, transitions=lily_transitions).contact_force

    g = float(jax.grad(force)(5.0))
    h = 1e-5
    fd = (float(force(5.0 + h)) - float(force(5.0 - h))) / (2 * h)
    assert g == pytest.approx(fd, rel=1e-6)


def test_shape_gradients(lily_transitions):
    weights = jnp.linspace(0.0, 1.0, 41)

    def moment_of_shape(v):
        params = aj.AntherParams(*[v[i] for i in range(7)])
        eq = aj.equilibrium(params, v[7], transitions=lily_transitions)
        sh = eq.shape(41)
        return jnp.stack([jnp.sum(weights * sh.x), jnp.sum(weights * sh.y), jnp.sum(sh.moment)])

    v = np.concatenate([NOMINAL, [1.6]])
    _check(moment_of_shape, v, [0, 1, 2])


@pytest.mark.slow
def test_offset_formulation_gradients():
    params = aj.AntherParams.lily(formulation="offset")
    tr = aj.transitions(params)

    def f(v):
        p = aj.AntherParams(*[v[i] for i in range(7)], formulation="offset")
        eq = aj.equilibrium(p, v[7], transitions=tr)
        return jnp.stack([eq.contact_force, eq.moment_base, eq.y_symmetry])

    _check(f, np.concatenate([NOMINAL, [1.5]]), [0, 1, 2])
