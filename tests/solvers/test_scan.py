"""The secant scan and the bracketed root estimate."""

import jax.numpy as jnp
import numpy as np

from antherjax.solvers.numerics import DEFAULT
from antherjax.solvers.scan import bracket_root, secant_scan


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
