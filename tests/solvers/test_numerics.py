import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import antherjax as aj
from antherjax.solvers import numerics, shooting


def _end(p, m0, force, settings):
    """The case II shooting end state (through `numerics.integrate`), a function of m0."""
    return shooting.case_ii(jnp.stack([m0, jnp.asarray(force, float)]), p, ("thin", settings))[1]


def test_an_integration_is_traced_once_per_process(monkeypatch):
    """Two different programs (the end state, and its forward-mode Jacobian inside a vmap) with
    the same settings trace the diffrax solve once: the trace is what a first call pays for."""
    traced = []
    real = diffrax.diffeqsolve

    def counting(*args, **kwargs):
        traced.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(diffrax, "diffeqsolve", counting)
    # Settings no other test uses, so that this test's first program really traces.
    settings = numerics.Numerics(rtol=3.21e-9, atol=3.21e-9)
    p = aj.AntherParams.lily().to_vector(1.6)
    end = jax.jit(lambda m0: _end(p, m0, 0.8, settings))(1.0)
    assert len(traced) == 1
    jac = jax.jit(jax.vmap(jax.jacfwd(lambda m0: _end(p, m0, 0.8, settings))))(jnp.array([1.0, 1.1]))
    assert len(traced) == 1
    # The reused trace computes the same thing: its Jacobian matches central differences.
    h = 1e-6
    fd = (np.asarray(_end(p, 1.0 + h, 0.8, settings)) - np.asarray(_end(p, 1.0 - h, 0.8, settings))) / (2 * h)
    np.testing.assert_allclose(np.asarray(jac[0]), fd, rtol=1e-5, atol=1e-7)
    assert np.all(np.isfinite(np.asarray(end)))


def test_unknown_solver_is_named():
    p = aj.AntherParams.lily().to_vector(1.6)
    with pytest.raises(ValueError, match="unknown solver 'rk45'"):
        _end(p, 1.0, 0.8, numerics.Numerics(solver="rk45"))
