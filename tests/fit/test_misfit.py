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
