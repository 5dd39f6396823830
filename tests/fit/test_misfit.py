"""The misfit's losses: r̃ = sign(d)·√(2ρ(d)), its influence ψ = ρ' and slope."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from antherjax.errors import ParameterError
from antherjax.fit.misfit import LOSSES, check_loss, influence, robust, slope

D = np.array([-40.0, -7.0, -1e-3, 0.0, 1e-7, 0.5, 3.0, 7.0, 150.0])


@pytest.mark.parametrize("loss", LOSSES)
def test_residual_squares_to_twice_the_loss_and_its_derivatives_agree(loss):
    c = 7.0
    rt = np.asarray(robust(jnp.asarray(D), c, loss))
    grad = np.asarray(jax.vmap(jax.grad(lambda d: robust(d, c, loss)))(jnp.asarray(D)))
    psi = np.asarray(jax.vmap(jax.grad(lambda d: 0.5 * robust(d, c, loss) ** 2))(jnp.asarray(D)))
    assert np.all(np.isfinite(grad)) and np.all(grad > 0)
    np.testing.assert_allclose(psi, influence(D, c, loss), atol=1e-12)
    np.testing.assert_allclose(grad, slope(D, c, loss), atol=1e-12)
    np.testing.assert_allclose(np.sign(rt), np.sign(D))
    # Near zero every loss is least squares.
    np.testing.assert_allclose(rt[2:5], D[2:5], rtol=1e-6)


def test_far_points_lose_influence():
    c = 7.0
    assert influence(150.0, c, "linear") == 150.0
    assert influence(150.0, c, "huber") == pytest.approx(c)
    assert c * 0.99 < influence(150.0, c, "soft_l1") < c
    assert influence(150.0, c, "cauchy") < 0.05 * c  # redescending
    with pytest.raises(ParameterError, match="loss must be one of"):
        check_loss("l2")


@pytest.mark.parametrize("loss", LOSSES)
def test_curvature_is_the_derivative_of_the_influence(loss):
    from antherjax.fit.misfit import curvature

    c, h = 7.0, 1e-6
    d = D[np.abs(np.abs(D) - c) > 1e-3]  # away from Huber's kink
    fd = (influence(d + h, c, loss) - influence(d - h, c, loss)) / (2 * h)
    np.testing.assert_allclose(curvature(d, c, loss), fd, atol=1e-6)


def test_the_loss_given_as_data_is_the_loss_and_its_derivative():
    from antherjax.fit.misfit import robust_of_code

    c = 7.0
    for code, loss in enumerate(LOSSES):
        coded = lambda d: robust_of_code(d, c, jnp.asarray(code))  # noqa: E731
        np.testing.assert_array_equal(coded(jnp.asarray(D)), robust(jnp.asarray(D), c, loss))
        np.testing.assert_array_equal(jax.vmap(jax.grad(coded))(jnp.asarray(D)),
                                      jax.vmap(jax.grad(lambda d: robust(d, c, loss)))(
                                          jnp.asarray(D)))


def test_every_loss_shares_one_compiled_residual_and_keeps_its_own_values(lily,
                                                                          lily_transitions):
    # The compiled fit programs are keyed on their static arguments: with the loss moved into
    # the data, a robust fit's convex start (soft_l1) and its final loss (cauchy) load one
    # Levenberg–Marquardt program and one Jacobian, not two of each; each loss still gives
    # the residual (and Jacobian) it gives as a static argument.
    import antherjax as aj
    from antherjax.fit.casefit import case_specs, make_setup
    from antherjax.fit.library import best_starts, build_library
    from antherjax.fit.misfit import (ResidualArgs, anchored, jacobian, loss_as_data,
                                      padded_size, prepare, residual)
    from antherjax.solvers.numerics import DEFAULT

    L0 = 2000.0
    out, _ = aj.synthetic_outline(lily, 1.6, L0, n=40, rotation=0.4, noise_um=4.0, seed=3,
                                  transitions=lily_transitions)
    xy = np.asarray(out.xy).copy()
    xy[[5, 20]] += 150.0  # two mis-clicks: the losses differ there
    out = aj.Outline(xy)
    setup = make_setup(L0, lily, ("lambda_plus",), ("II",), None)
    prob = prepare(out, L0, False, "uniform", padded_size(len(xy)))
    specs = case_specs(setup, DEFAULT._replace(max_newton=12), 161)
    lib = build_library(lily, setup.tr, None, specs[2].wall)
    start = best_starts(prob, {2: lib}, lily, setup.tr, specs[3].wall, from_curvature=False)[2]
    z = setup.free.pack(start.p, start.rotation, start.translation, L0)
    args = ResidualArgs.of(start.p, start.p, start.u, prob, L0, 10.0)
    statics, rows = set(), []
    for loss in LOSSES:
        spec = specs[2]._replace(loss=loss)
        data_args, data_spec = loss_as_data(args, spec)
        statics.add(data_spec)
        r_data = np.asarray(residual(z, anchored(data_args, data_spec), data_spec))
        r_static = np.asarray(residual(z, anchored(args, spec), spec))
        np.testing.assert_allclose(r_data, r_static, rtol=1e-13, atol=1e-12)
        jac, res = jacobian(z, args, spec)
        np.testing.assert_allclose(np.asarray(res.r), r_static, rtol=1e-13, atol=1e-12)
        rows.append(r_static)
        assert np.all(np.isfinite(np.asarray(jac)))
    assert len(statics) == 1 and data_spec.loss is None
    # The losses are not all the same function of the distances: the mis-clicks tell them apart.
    assert min(np.abs(a - b).max() for i, a in enumerate(rows) for b in rows[i + 1:]) > 1.0
